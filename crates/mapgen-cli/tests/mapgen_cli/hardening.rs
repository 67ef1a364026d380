//! Issue 9 as a user meets it through the binary: a bundle edited after the
//! build is refused by `mapgen info` (exit 1, one line naming the file).

use std::path::Path;
use std::process::{Command, Output};

fn mapgen() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mapgen"))
}

fn write_png8(path: &Path, w: u32, h: u32) {
    let data: Vec<u8> = (0..w * h).map(|k| (k * 37 % 251) as u8).collect();
    let f = std::fs::File::create(path).unwrap();
    let mut e = png::Encoder::new(f, w, h);
    e.set_color(png::ColorType::Grayscale);
    e.set_depth(png::BitDepth::Eight);
    e.write_header().unwrap().write_image_data(&data).unwrap();
}

/// A built bundle in `dir/b` from a 20×16 PNG.
fn bundle(dir: &Path) -> std::path::PathBuf {
    let src = dir.join("a.png");
    write_png8(&src, 20, 16);
    let out = dir.join("b");
    let st = mapgen()
        .args(["build", "-q", "-o"])
        .arg(&out)
        .arg(&src)
        .status()
        .unwrap();
    assert_eq!(st.code(), Some(0));
    out
}

/// Exit 1 and exactly one `error: …` line on stderr containing `want`.
fn fails_with(o: &Output, code: i32, want: &str) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(code), "{err}");
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(lines[0].starts_with("error: "), "{err}");
    assert!(lines[0].contains(want), "expected `{want}` in: {err}");
}

fn edit(b: &Path, from: &str, to: &str) {
    let p = b.join("manifest.json");
    let s = std::fs::read_to_string(&p).unwrap();
    assert!(s.contains(from), "{from} not in manifest");
    std::fs::write(&p, s.replacen(from, to, 1)).unwrap();
}

#[test]
fn info_refuses_edited_manifests() {
    let d = tempfile::tempdir().unwrap();
    for (name, from, to, want) in [
        ("delta", "\"delta\": 0.03125", "\"delta\": 0.0625", "manifest.json"),
        ("depth0", "\"depth\": 0.05", "\"depth\": 0.0", "depth"),
        ("depthtiny", "\"depth\": 0.05", "\"depth\": 1e-300", "depth"),
        ("depthhuge", "\"depth\": 0.05", "\"depth\": 1e300", "depth"),
        ("kind", "\"kind\": \"dilation\"", "\"kind\": \"erosion\"", "twice"),
    ] {
        let sub = d.path().join(name);
        std::fs::create_dir(&sub).unwrap();
        let b = bundle(&sub);
        let ok = mapgen().arg("info").arg(&b).output().unwrap();
        assert_eq!(ok.status.code(), Some(0));
        edit(&b, from, to);
        let o = mapgen().arg("info").arg(&b).output().unwrap();
        fails_with(&o, 1, want);
        assert!(String::from_utf8_lossy(&o.stdout).is_empty());
    }
}
