//! `--lod` from the command line: a bundle built with `--mips` renders with
//! it on the CPU (coarser levels at a distance change the image, a close
//! view at bias 0 does not); one without mips is a one-line error naming the
//! bundle; methods without levels are usage errors (exit 2).

use std::path::Path;
use std::process::Command;

fn bundle(dir: &Path, mips: bool) -> std::path::PathBuf {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../testdata/brick.png");
    let out = dir.join(if mips { "with" } else { "without" });
    let mut opts = mapgen::BuildOptions::default();
    opts.mips = mips;
    mapgen::build(&src, &out, &opts, &|_| {}).unwrap();
    out
}

fn run(dir: &Path, png: &Path, extra: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_mapview"))
        .arg(dir)
        .args(["--backend", "cpu", "--size", "48x40", "--angle", "40"])
        .args(extra)
        .arg("-o")
        .arg(png)
        .output()
        .unwrap()
}

#[test]
fn lod_renders_with_mips_and_refuses_a_bundle_without() {
    let tmp = tempfile::tempdir().unwrap();
    let with = bundle(tmp.path(), true);
    let without = bundle(tmp.path(), false);
    let (a, b) = (tmp.path().join("a.png"), tmp.path().join("b.png"));
    let far = ["--distance", "8"];
    let out = run(&with, &a, &far);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = run(&with, &b, &[&far[..], &["--lod"]].concat());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_ne!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());

    let out = run(&without, &a, &["--lod"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(
        err.contains(&without.display().to_string()) && err.contains("--mips"),
        "{err}"
    );

    for m in ["maxmip", "cone", "exact"] {
        let out = run(&with, &a, &["--lod", "--method", m]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{m}: {err}");
        assert!(err.contains("--lod"), "{m}: {err}");
    }
}
