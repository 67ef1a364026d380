//! `mapview --method cone`: renders on the CPU and the GPU from a bundle built
//! with `--maps …,cone` (same per-pixel hit/miss on both), and a bundle
//! without a cone map fails with one line telling how to rebuild it.

use std::path::{Path, PathBuf};
use std::process::Command;

fn require_gpu() -> bool {
    std::env::var("SAFEZONE_REQUIRE_GPU").is_ok_and(|v| v == "1")
}

fn bundle(dir: &Path, cone: bool) -> PathBuf {
    let out = dir.join(if cone { "cone.bundle" } else { "plain.bundle" });
    let input = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../testdata/brick.png"
    ));
    let mut opts = mapgen::BuildOptions::default();
    opts.maps = vec![mapgen::MapKind::HeightNormal];
    if cone {
        opts.maps.push(mapgen::MapKind::Cone);
    }
    opts.validate().unwrap();
    mapgen::build(input, &out, &opts, &|_| {}).unwrap();
    out
}

fn mapview(b: &Path, extra: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_mapview"))
        .arg(b)
        .args(["--size", "64x48", "--angle", "50", "--method", "cone"])
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn a_bundle_without_a_cone_map_is_a_one_line_error() {
    let dir = tempfile::tempdir().unwrap();
    let b = bundle(dir.path(), false);
    let png = dir.path().join("x.png");
    for backend in ["cpu", "gpu", "auto"] {
        let out = mapview(&b, &["--backend", backend, "-o", png.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{backend}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{backend}: {err}");
        assert!(
            err.contains("needs a cone map") && err.contains("--maps height-normal,cone"),
            "{backend}: {err}"
        );
        assert!(!png.exists());
    }
}

#[test]
fn cone_renders_on_the_cpu() {
    let dir = tempfile::tempdir().unwrap();
    let b = bundle(dir.path(), true);
    let png = dir.path().join("c.png");
    let out = mapview(&b, &["--backend", "cpu", "-o", png.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(png.exists());
}

#[test]
#[cfg_attr(
    not(safezone_gpu),
    ignore = "no Vulkan driver found at build time (see crates/mapview/build.rs)"
)]
fn cone_renders_on_the_gpu_with_the_cpus_hits() {
    let dir = tempfile::tempdir().unwrap();
    let b = bundle(dir.path(), true);
    let (gexr, cexr) = (dir.path().join("g.exr"), dir.path().join("c.exr"));
    let png = dir.path().join("x.png");
    let out = mapview(
        &b,
        &[
            "--backend",
            "gpu",
            "-o",
            png.to_str().unwrap(),
            "--hits",
            gexr.to_str().unwrap(),
        ],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    if !out.status.success() && err.contains("no GPU adapter") && !require_gpu() {
        eprintln!("skipped: no adapter");
        return;
    }
    assert!(out.status.success(), "{err}");
    let out = mapview(
        &b,
        &[
            "--backend",
            "cpu",
            "-o",
            png.to_str().unwrap(),
            "--hits",
            cexr.to_str().unwrap(),
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let alpha = |p: &Path| -> Vec<bool> {
        let img = exr::prelude::read_first_flat_layer_from_file(p).unwrap();
        let ch = img
            .layer_data
            .channel_data
            .list
            .iter()
            .find(|c| c.name.to_string() == "alpha")
            .expect("alpha channel");
        (0..ch.sample_data.len())
            .map(|i| ch.sample_data.value_by_flat_index(i).to_f32().is_nan())
            .collect()
    };
    let (g, c) = (alpha(&gexr), alpha(&cexr));
    assert_eq!(g.len(), c.len());
    let differ = g.iter().zip(&c).filter(|(a, b)| a != b).count();
    assert!(
        differ * 1000 <= g.len(),
        "hit/miss differs on {differ} of {} px",
        g.len()
    );
    let hits = c.iter().filter(|m| !**m).count();
    assert!(hits > g.len() / 10, "only {hits} of {} px hit", g.len());
}
