//! The `mapview` binary on a real bundle (testdata/brick.png through
//! `mapgen::build`): every method writes a PNG and a hits EXR with all
//! channels; a bad bundle path is a one-line error naming it.

use std::path::{Path, PathBuf};
use std::process::Command;

fn brick_bundle(dir: &Path) -> PathBuf {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../testdata/brick.png");
    let out = dir.join("brick");
    let opts = mapgen::BuildOptions::default();
    mapgen::build(&src, &out, &opts, &|_| {}).expect("mapgen builds the brick bundle");
    out
}

#[test]
fn every_method_writes_png_and_hits_exr() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = brick_bundle(tmp.path());
    for method in ["linear", "relief", "pom", "zones", "exact"] {
        let png = tmp.path().join(format!("{method}.png"));
        let exr = tmp.path().join(format!("{method}.exr"));
        let out = Command::new(env!("CARGO_BIN_EXE_mapview"))
            .arg(&dir)
            .args(["--backend", "cpu", "--method", method])
            .args(["--size", "48x32", "--angle", "60", "-o"])
            .arg(&png)
            .arg("--hits")
            .arg(&exr)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{method}: {err}");
        assert!(!err.contains("capped"), "{method}: {err}");
        assert!(!err.contains(": 0 of "), "{method} hit nothing: {err}");
        let img = exr::prelude::read_all_flat_layers_from_file(&exr).unwrap();
        assert_eq!(img.layer_data[0].channel_data.list.len(), 11);
        assert!(std::fs::metadata(&png).unwrap().len() > 100);
    }
    // A bad bundle path is a one-line error naming it.
    let missing = tmp.path().join("missing");
    let out = Command::new(env!("CARGO_BIN_EXE_mapview"))
        .arg(&missing)
        .args(["-o", "x.png", "--backend", "cpu"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("missing"), "{err}");
}

/// `-o` and `--hits` are written aside and renamed into place (issue 9 §4):
/// when the write fails (here: a file-size limit far below the image's size,
/// as a full disk would), an earlier valid output is left byte for byte.
#[cfg(target_os = "linux")]
#[test]
fn a_failed_write_keeps_the_earlier_outputs() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = brick_bundle(tmp.path());
    let png = tmp.path().join("view.png");
    let exr = tmp.path().join("hits.exr");
    std::fs::write(&png, b"an earlier, valid view").unwrap();
    std::fs::write(&exr, b"an earlier, valid hits file").unwrap();
    // ulimit -f counts 512-byte blocks; SIGXFSZ is ignored so the write fails
    // with EFBIG instead of killing the process.
    let script = format!(
        "trap '' XFSZ; ulimit -f 8; exec '{}' '{}' --backend cpu --size 256x256 -o '{}' --hits '{}'",
        env!("CARGO_BIN_EXE_mapview"),
        dir.display(),
        png.display(),
        exr.display()
    );
    let out = Command::new("sh").arg("-c").arg(&script).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "the write should have failed: {err}");
    assert_eq!(
        std::fs::read(&png).unwrap(),
        b"an earlier, valid view",
        "{err}"
    );
    assert_eq!(
        std::fs::read(&exr).unwrap(),
        b"an earlier, valid hits file",
        "{err}"
    );
    let left: Vec<String> = std::fs::read_dir(tmp.path())
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("tmp"))
        .collect();
    assert!(left.is_empty(), "temporaries left: {left:?}");
}
