//! KTX2 bundles (issue 11 item 1) in `mapview`: a bundle built from
//! `testdata/brick.png` as KTX2 (plain and Zstandard, with its mip chain)
//! stores the same unorm16 values as the PNG16 bundle of the same source, so
//! it renders to the same PNG bytes, on the CPU and on the GPU, with the zone,
//! maximum-mipmap and cone marchers (their `maxmip` and `cone` maps are one
//! KTX2 level each). The mip levels are read and checked by the loader but not
//! used (nor uploaded) by the view without `--lod`.

use std::path::{Path, PathBuf};
use std::process::Command;

fn bundle(dir: &Path, name: &str, format: mapgen::Format, zstd: bool) -> PathBuf {
    let out = dir.join(name);
    let input = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../testdata/brick.png"
    ));
    let mut opts = mapgen::BuildOptions::default();
    opts.format = format;
    opts.mips = format.is_ktx2();
    opts.ktx2_zstd = zstd;
    opts.maps
        .extend([mapgen::MapKind::MaxMip, mapgen::MapKind::Cone]);
    mapgen::build(input, &out, &opts, &|_| {}).unwrap();
    out
}

fn render(b: &Path, backend: &str, method: &str, png: &Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_mapview"))
        .arg(b)
        .args([
            "--method",
            method,
            "--size",
            "96x64",
            "--angle",
            "40",
            "--samples",
            "30",
            "--refine",
            "2",
            "--backend",
            backend,
            "-o",
        ])
        .arg(png)
        .output()
        .unwrap()
}

fn same_image_from_every_bundle(backend: &str) -> Option<()> {
    let dir = tempfile::tempdir().unwrap();
    let reference = bundle(dir.path(), "png16", mapgen::Format::Png16, false);
    let ktx2: Vec<(bool, PathBuf)> = [false, true]
        .into_iter()
        .map(|zstd| {
            let b = bundle(
                dir.path(),
                &format!("ktx2-{zstd}"),
                mapgen::Format::Ktx2,
                zstd,
            );
            let read = mapgen::read_bundle(&b).unwrap();
            assert_eq!(
                read.maps.mips.len() + 1,
                mapgen::mip_levels(512, 512) as usize
            );
            assert!(read.maps.maxmip.is_some() && read.maps.cone.is_some());
            (zstd, b)
        })
        .collect();
    for method in ["zones", "maxmip", "cone"] {
        let want_png = dir.path().join(format!("png16-{method}.png"));
        let out = render(&reference, backend, method, &want_png);
        let err = String::from_utf8_lossy(&out.stderr);
        if !out.status.success()
            && err.contains("no GPU adapter")
            && std::env::var("SAFEZONE_REQUIRE_GPU").map_or(true, |v| v != "1")
        {
            eprintln!("skipped: no adapter");
            return None;
        }
        assert!(out.status.success(), "{err}");
        let want = std::fs::read(&want_png).unwrap();
        for (zstd, b) in &ktx2 {
            let png = dir.path().join(format!("ktx2-{zstd}-{method}.png"));
            let out = render(b, backend, method, &png);
            assert!(
                out.status.success(),
                "{}",
                String::from_utf8_lossy(&out.stderr)
            );
            assert!(
                std::fs::read(&png).unwrap() == want,
                "{backend} {method}: the KTX2 bundle (zstd {zstd}) renders differently from the PNG16 bundle"
            );
        }
    }
    Some(())
}

#[test]
fn ktx2_bundle_renders_as_the_png16_bundle_on_the_cpu() {
    same_image_from_every_bundle("cpu").expect("the CPU backend always runs");
}

#[test]
#[cfg_attr(
    not(safezone_gpu),
    ignore = "no Vulkan driver found at build time (see crates/mapview/build.rs)"
)]
fn ktx2_bundle_renders_as_the_png16_bundle_on_the_gpu() {
    same_image_from_every_bundle("gpu");
}
