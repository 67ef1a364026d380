//! Issue 9, the viewer's side (docs/hardening.md, "Viewer"): absurd or
//! malformed flags are usage errors (exit 2, one line) checked before any
//! work; failures are one line `mapview: error: …` (exit 1) even with
//! `RUST_BACKTRACE=1`; outputs may not overwrite the bundle or carry a
//! foreign extension; negative values parse without `=`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn brick_bundle(dir: &Path) -> PathBuf {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../testdata/brick.png");
    let out = dir.join("brick");
    let opts = mapgen::BuildOptions::default();
    mapgen::build(&src, &out, &opts, &|_| {}).expect("mapgen builds the brick bundle");
    out
}

/// Runs mapview on `bundle` with `args` (CPU, a small image unless `args`
/// says otherwise), with `RUST_BACKTRACE=1` so a backtrace would show.
fn mapview(bundle: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mapview"))
        .arg(bundle)
        .args(args)
        .env("RUST_BACKTRACE", "1")
        .output()
        .unwrap()
}

/// Exit code `code` and exactly one line on stderr, which contains `needle`.
fn one_line(out: &Output, code: i32, needle: &str, case: &str) -> String {
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(code), "{case}: {err}");
    assert_eq!(
        err.trim_end().lines().count(),
        1,
        "{case}: not one line: {err}"
    );
    assert!(
        err.contains(needle),
        "{case}: expected `{needle}` in: {err}"
    );
    err
}

#[test]
fn absurd_and_malformed_flags_are_one_line_usage_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let b = brick_bundle(tmp.path());
    let png = tmp.path().join("x.png");
    let png = png.to_str().unwrap();
    let cases: &[(&[&str], &str)] = &[
        (&["--samples", "0"], "samples"),
        (&["--refine", "33"], "refine"),
        (&["--skips", "65"], "skips"),
        (&["--size", "axb"], "--size"),
        (&["--size", "0x4"], "--size"),
        (&["--size", "16384x16384", "--backend", "cpu"], "2^26"),
        (&["--size", "16384x16384"], "2^26"),
        (&["--size", "100000x1"], "--size"),
        (&["--frames", "1000000000"], "--frames"),
        (&["--frames", "0"], "--frames"),
        (&["--fov", "0"], "field of view"),
        (&["--fov", "180"], "field of view"),
        (&["--fov", "1e-30"], "field of view"),
        (&["--distance", "0"], "distance"),
        (&["--distance", "1e-30"], "distance"),
        (&["--distance", "1e30"], "distance"),
        (&["--angle", "-30"], "angle"),
        (&["--angle", "200"], "angle"),
        (&["--depth", "0"], "--depth"),
        (&["--depth", "-0.05"], "--depth"),
        (&["--depth", "1e300"], "--depth"),
        (&["--depth", "1e-40"], "--depth"),
        (&["--depth", "1e38"], "overflow"),
        (&["--light", "0,0,0"], "--light"),
        (&["--look-at", "1,2,3"], "--look-at"),
        (&["--look-at", "0.5,-0.5,0.5,0.5,-0.5,0.5"], "coincide"),
        (&["--look-at", "1e30,0,0,0.5,-0.5,0"], "distance"),
    ];
    for (args, needle) in cases {
        let mut v = vec!["-o", png];
        if !args.contains(&"--backend") {
            v.extend(["--backend", "cpu"]);
        }
        if !args.contains(&"--size") {
            v.extend(["--size", "16x16"]);
        }
        v.extend_from_slice(args);
        let out = mapview(&b, &v);
        let err = one_line(&out, 2, needle, &format!("{args:?}"));
        assert!(err.starts_with("error: "), "{args:?}: {err}");
        assert!(
            !err.contains("coincide") || *needle == "coincide",
            "{args:?}: {err}"
        );
        assert!(
            !std::path::Path::new(png).exists(),
            "{args:?} wrote an image"
        );
    }
}

#[test]
fn negative_values_parse_without_equals() {
    let tmp = tempfile::tempdir().unwrap();
    let b = brick_bundle(tmp.path());
    let png = tmp.path().join("x.png");
    let png = png.to_str().unwrap();
    for args in [
        &["--azimuth", "-45", "--angle", "30"][..],
        &["--look-at", "-1,-1,1,0.5,-0.5,0"],
        &["--light", "-1,0,1"],
        &["--look-at", "-0.5,-0.5,1,0.5,-0.5,0", "--light", "-1,-1,1"],
    ] {
        let mut v = vec!["--backend", "cpu", "--size", "16x16", "-o", png];
        v.extend_from_slice(args);
        let out = mapview(&b, &v);
        assert!(
            out.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    // A negative angle parses and is refused for its range, not as a flag.
    let out = mapview(&b, &["--angle", "-30", "-o", png]);
    let err = one_line(&out, 2, "[0, 180]", "--angle -30");
    assert!(!err.contains("unexpected argument"), "{err}");
}

#[test]
fn outputs_inside_the_bundle_or_with_foreign_extensions_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let b = brick_bundle(tmp.path());
    let map = b.join("height_normal.png");
    let before = std::fs::read(&map).unwrap();
    let inside = map.to_str().unwrap().to_string();
    let via_dots = format!("{}/../brick/view.png", b.display());
    let hits_inside = b.join("hits.exr").to_str().unwrap().to_string();
    let png = tmp.path().join("x.png").to_str().unwrap().to_string();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["-o", &inside], "inside the bundle"),
        (vec!["-o", &via_dots], "inside the bundle"),
        (
            vec!["-o", &png, "--hits", &hits_inside],
            "inside the bundle",
        ),
        (vec!["-o", "x.jpg"], ".png"),
        (vec!["-o", "x"], ".png"),
        (vec!["-o", &png, "--hits", "h.png"], ".exr"),
        (
            vec!["--window", "--screenshot", &inside],
            "inside the bundle",
        ),
        (vec!["--window", "--screenshot", "s.bmp"], ".png"),
    ];
    for (args, needle) in &cases {
        let mut v = vec!["--backend", "cpu", "--size", "16x16"];
        v.extend_from_slice(args);
        let out = mapview(&b, &v);
        one_line(&out, 2, needle, &format!("{args:?}"));
    }
    assert_eq!(
        std::fs::read(&map).unwrap(),
        before,
        "the bundle's map changed"
    );
    assert!(!b.join("view.png").exists());
    // The bundle itself as the working directory: a bare name is inside it.
    let out = Command::new(env!("CARGO_BIN_EXE_mapview"))
        .current_dir(&b)
        .args([
            ".",
            "--backend",
            "cpu",
            "--size",
            "16x16",
            "-o",
            "height_normal.png",
        ])
        .output()
        .unwrap();
    one_line(&out, 2, "inside the bundle", "cwd = bundle");
    assert_eq!(
        std::fs::read(&map).unwrap(),
        before,
        "the bundle's map changed"
    );
    // Upper-case extensions are extensions too.
    let up = tmp.path().join("X.PNG");
    let out = mapview(
        &b,
        &[
            "--backend",
            "cpu",
            "--size",
            "16x16",
            "-o",
            up.to_str().unwrap(),
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn failures_are_one_line_without_a_backtrace() {
    let tmp = tempfile::tempdir().unwrap();
    let missing = tmp.path().join("missing");
    let png = tmp.path().join("x.png");
    let out = mapview(&missing, &["--backend", "cpu", "-o", png.to_str().unwrap()]);
    let err = one_line(&out, 1, "missing", "missing bundle");
    assert!(err.starts_with("mapview: error: "), "{err}");
    // A bundle whose manifest is not JSON: the file and the reason, one line.
    let b = brick_bundle(tmp.path());
    std::fs::write(b.join("manifest.json"), b"{ not json").unwrap();
    let out = mapview(&b, &["--backend", "cpu", "-o", png.to_str().unwrap()]);
    let err = one_line(&out, 1, "manifest.json", "bad manifest");
    assert!(err.starts_with("mapview: error: "), "{err}");
    // The report subcommand's failures too.
    let out = Command::new(env!("CARGO_BIN_EXE_mapview"))
        .args(["report"])
        .arg(&missing)
        .arg("-o")
        .arg(tmp.path().join("rep"))
        .env("RUST_BACKTRACE", "1")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        !err.contains("Stack backtrace") && !err.contains("Caused by"),
        "{err}"
    );
}

/// Issue 21 item 1, the viewer's side: the read is budgeted from the
/// manifest before any map is decoded (`--max-bytes`, default 4G as
/// mapgen's); a bundle over the budget is one line naming it, the quad and
/// the mesh paths alike, and an absurd budget is a usage error.
#[test]
fn the_read_budget_refuses_before_decoding() {
    let tmp = tempfile::tempdir().unwrap();
    let b = brick_bundle(tmp.path());
    let png = tmp.path().join("x.png");
    let png = png.to_str().unwrap();
    let base = ["--backend", "cpu", "--size", "8x8", "-o", png];
    let ok = mapview(&b, &base);
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    for extra in [
        &["--max-bytes", "64K"][..],
        &["--max-bytes", "64K", "--mesh", "sphere"],
    ] {
        let args: Vec<&str> = base.iter().copied().chain(extra.iter().copied()).collect();
        let err = one_line(&mapview(&b, &args), 1, "budget", "over the budget");
        assert!(err.contains("brick"), "names the bundle: {err}");
        // The library names the field (`max_bytes`); the viewer its flag.
        assert!(
            err.contains("raise --max-bytes") && !err.contains("max_bytes"),
            "{err}"
        );
    }
    for bad in ["0", "-1", "12Q", "huge"] {
        let args: Vec<&str> = base.iter().copied().chain(["--max-bytes", bad]).collect();
        let out = mapview(&b, &args);
        assert_eq!(out.status.code(), Some(2), "--max-bytes {bad}");
    }
}

/// Issue 21, smaller items: `--samples` above the per-ray cap, a negative
/// `--roughness`, `--shadows hard|soft` and `--albedo`/`--roughness` with
/// `--mesh` (silently ignored or with a wrong hint before): one-line usage
/// errors, exit 2; clap's own errors are one line too.
#[test]
fn mesh_only_flags_samples_cap_and_negative_roughness_are_one_line_usage_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let b = brick_bundle(tmp.path());
    let png = tmp.path().join("x.png");
    let png = png.to_str().unwrap();
    let a = tmp.path().join("a.png");
    std::fs::copy(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../testdata/brick.png"),
        &a,
    )
    .unwrap();
    let a = a.to_str().unwrap();
    let cases: &[(&[&str], &str)] = &[
        (
            &["--samples", "1e9"],
            "--samples 1000000000: must lie in (0, 4096]",
        ),
        (&["--samples", "4097"], "--samples"),
        (&["--roughness", "-1"], "--roughness -1"),
        (&["--roughness", "-0.5", "--albedo", a], "--roughness -0.5"),
        (
            &["--mesh", "sphere", "--shadows", "hard"],
            "--shadows hard is not supported with --mesh",
        ),
        (
            &["--mesh", "sphere", "--shadows", "soft"],
            "--shadows soft is not supported with --mesh",
        ),
        (
            &["--mesh", "sphere", "--albedo", a],
            "--albedo is not supported with --mesh",
        ),
        (
            &["--mesh", "sphere", "--roughness", "0.5"],
            "--roughness is not supported with --mesh",
        ),
        (&["--bogus-flag"], "--bogus-flag"),
    ];
    for (extra, needle) in cases {
        let args: Vec<&str> = ["--backend", "cpu", "--size", "8x8", "-o", png]
            .into_iter()
            .chain(extra.iter().copied())
            .collect();
        let err = one_line(&mapview(&b, &args), 2, needle, &format!("{extra:?}"));
        assert!(!err.contains("use --backend cpu"), "{extra:?}: {err}");
    }
    // At the cap and `--shadows off` with a mesh still render.
    for extra in [
        &["--samples", "4096"][..],
        &["--mesh", "cube", "--shadows", "off"],
    ] {
        let args: Vec<&str> = ["--backend", "cpu", "--size", "8x8", "-o", png]
            .into_iter()
            .chain(extra.iter().copied())
            .collect();
        let out = mapview(&b, &args);
        assert!(
            out.status.success(),
            "{extra:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}
