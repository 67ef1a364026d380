//! `mapview BUNDLE --mesh NAME|FILE` (docs/meshes.md): every built-in shape and
//! every marcher render on the CPU with hits, the mesh hits EXR has its
//! channels, bad `--mesh`/`--uv-scale` values and unsupported combinations
//! are one-line usage errors (exit 2), a bad glTF file is a one-line error
//! naming it (exit 1).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn brick_bundle(dir: &Path) -> PathBuf {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../testdata/brick.png");
    let out = dir.join("brick");
    mapgen::build(&src, &out, &mapgen::BuildOptions::default(), &|_| {}).expect("builds");
    out
}

fn mapview(bundle: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mapview"))
        .arg(bundle)
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn shapes_render_with_every_marcher_and_write_mesh_hits() {
    let tmp = tempfile::tempdir().unwrap();
    let b = brick_bundle(tmp.path());
    for (shape, method) in [
        ("sphere", "zones"),
        ("torus", "relief"),
        ("cube", "pom"),
        ("cylinder", "linear"),
        ("plane", "exact"),
    ] {
        let png = tmp.path().join(format!("{shape}.png"));
        let exr = tmp.path().join(format!("{shape}.exr"));
        let out = mapview(
            &b,
            &[
                "--mesh",
                shape,
                "--method",
                method,
                "--backend",
                "auto",
                "--size",
                "40x32",
                "--angle",
                "50",
                "--distance",
                "2.2",
                "-o",
                png.to_str().unwrap(),
                "--hits",
                exr.to_str().unwrap(),
            ],
        );
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{shape}: {err}");
        assert!(!err.contains(": 0 of "), "{shape} hit nothing: {err}");
        let img = exr::prelude::read_all_flat_layers_from_file(&exr).unwrap();
        assert_eq!(
            img.layer_data[0].channel_data.list.len(),
            view::hits_exr::MESH_CHANNELS.len()
        );
        assert!(std::fs::metadata(&png).unwrap().len() > 100);
    }
}

#[test]
fn bad_mesh_flags_are_one_line_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let b = brick_bundle(tmp.path());
    let o = tmp.path().join("x.png");
    let o = o.to_str().unwrap();
    for (args, code, needle) in [
        (vec!["--mesh", "teapot"], 2, "unknown mesh `teapot`"),
        (vec!["--mesh", "sphere", "--uv-scale", "0"], 2, "--uv-scale"),
        (
            vec!["--mesh", "sphere", "--uv-scale", "nan"],
            2,
            "--uv-scale",
        ),
        (
            vec!["--mesh", "sphere", "--backend", "gpu"],
            2,
            "not supported with meshes yet",
        ),
        (vec!["--uv-scale", "2"], 2, "--mesh"),
        (vec!["--mesh", "missing.glb"], 1, "missing.glb"),
    ] {
        let mut a = args.clone();
        a.extend(["--size", "16x16", "-o", o]);
        let out = mapview(&b, &a);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(code), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
    }
}

/// The real sample model (`testdata/meshes/BoxTextured.glb`, SOURCES.md)
/// renders from the command line, and its hits cover the box: at a corner
/// view three faces and their two hard edges are in the picture.
#[test]
fn the_sample_glb_renders() {
    let tmp = tempfile::tempdir().unwrap();
    let b = brick_bundle(tmp.path());
    let glb = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../testdata/meshes/BoxTextured.glb");
    let png = tmp.path().join("box.png");
    let exr = tmp.path().join("box.exr");
    let out = mapview(
        &b,
        &[
            "--mesh",
            glb.to_str().unwrap(),
            "--size",
            "48x48",
            "--angle",
            "55",
            "--azimuth",
            "45",
            "--distance",
            "2.4",
            "-o",
            png.to_str().unwrap(),
            "--hits",
            exr.to_str().unwrap(),
        ],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let img = exr::prelude::read_all_flat_layers_from_file(&exr).unwrap();
    let layer = &img.layer_data[0];
    let tri = layer
        .channel_data
        .list
        .iter()
        .find(|c| c.name.to_string() == "triangle")
        .expect("a triangle channel");
    let mut seen = std::collections::BTreeSet::new();
    for k in 0..48 * 48 {
        let v = tri.sample_data.value_by_flat_index(k).to_f32();
        if v.is_finite() && v >= 0.0 {
            seen.insert(v as u32);
        }
    }
    assert!(
        seen.len() >= 6,
        "only triangles {seen:?} visible: three faces expected"
    );
}
