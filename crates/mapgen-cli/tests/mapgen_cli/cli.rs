//! The `mapgen` binary as a user runs it: exit codes, several inputs with one failing, `info`.

use std::path::{Path, PathBuf};
use std::process::Command;

use mapgen::read_bundle;

fn write_png8(path: &Path, w: u32, h: u32, seed: u32) {
    let mut s = seed | 1;
    let data: Vec<u8> = (0..w * h)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 17;
            s ^= s << 5;
            (s >> 24) as u8
        })
        .collect();
    let f = std::fs::File::create(path).unwrap();
    let mut e = png::Encoder::new(f, w, h);
    e.set_color(png::ColorType::Grayscale);
    e.set_depth(png::BitDepth::Eight);
    e.write_header().unwrap().write_image_data(&data).unwrap();
}

fn mapgen() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mapgen"))
}

#[test]
fn cli_exit_codes_multi_input_and_info() {
    let d = tempfile::tempdir().unwrap();
    let a = d.path().join("a.png");
    let b = d.path().join("b.png");
    write_png8(&a, 30, 20, 5);
    write_png8(&b, 20, 30, 6);
    let bad = d.path().join("bad.png");
    std::fs::write(&bad, b"\x89PNG\r\n\x1a\nbroken").unwrap();
    let out = d.path().join("out");
    // single input
    let st = mapgen()
        .args(["build", "-q", "-o"])
        .arg(&out)
        .arg(&a)
        .status()
        .unwrap();
    assert_eq!(st.code(), Some(0));
    let o = mapgen().arg("info").arg(&out).output().unwrap();
    assert_eq!(o.status.code(), Some(0));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("30x20") && text.contains("verified"),
        "{text}"
    );
    // several inputs, one failing: the others are still built, exit 1, error names the file
    let many = d.path().join("many");
    let o = mapgen()
        .args([
            "build",
            "-q",
            "--maps",
            "dilation",
            "--deltas",
            "1/8",
            "--threads",
            "2",
            "-o",
        ])
        .arg(&many)
        .args([&a, &bad, &b])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("bad.png") && err.contains("1 of 3 inputs failed"),
        "{err}"
    );
    for name in ["a", "b"] {
        let bundle = read_bundle(&many.join(name)).unwrap();
        assert!(bundle.maps.heights.is_none() && bundle.maps.erosion.is_none());
        assert_eq!(bundle.maps.dilation.unwrap().deltas, vec![0.125]);
    }
    assert!(!many.join("bad").exists());
    // usage errors: exit 2
    for args in [
        vec!["build", "-o", "x"],
        vec!["build", "--deltas", "0", "-o", "x", "a.png"],
        vec![
            "build",
            "--deltas",
            "1/2,1/3,1/4,1/5,1/6",
            "-o",
            "x",
            "a.png",
        ],
        vec!["build", "--maps", "bogus", "-o", "x", "a.png"],
        vec!["build", "--format", "jpeg", "-o", "x", "a.png"],
        vec!["build", "--range", "3:1", "-o", "x", "a.png"],
        vec!["build", "--fill-nonfinite", "nan", "-o", "x", "a.png"],
        vec!["frobnicate"],
    ] {
        let o = mapgen().current_dir(d.path()).args(&args).output().unwrap();
        assert_eq!(
            o.status.code(),
            Some(2),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    // info on a tampered bundle: exit 1
    let m = mapgen::read_manifest(&out).unwrap();
    std::fs::write(out.join(&m.maps[0].file), b"garbage").unwrap();
    let o = mapgen().arg("info").arg(&out).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    // a depth map shipped in testdata builds with --invert and records it
    let depth: PathBuf = [
        env!("CARGO_MANIFEST_DIR"),
        "..",
        "..",
        "testdata",
        "cube_depth.png",
    ]
    .iter()
    .collect();
    if depth.exists() {
        let cube = d.path().join("cube");
        let st = mapgen()
            .args(["build", "-q", "--invert", "--border", "clamp", "-o"])
            .arg(&cube)
            .arg(&depth)
            .status()
            .unwrap();
        assert_eq!(st.code(), Some(0));
        let m = mapgen::read_manifest(&cube).unwrap();
        assert!(m.source.as_ref().unwrap().invert);
    }
}

/// `--maps …,maxmip` builds the maximum pyramid (and only then); `info`
/// lists and verifies it.
#[test]
fn maps_maxmip_builds_the_pyramid_only_when_listed() {
    let d = tempfile::tempdir().unwrap();
    let a = d.path().join("a.png");
    write_png8(&a, 13, 7, 9);
    for (maps, want) in [
        ("height-normal,dilation,erosion,maxmip", true),
        ("height-normal,dilation,erosion", false),
    ] {
        let out = d.path().join(if want { "with" } else { "without" });
        let st = mapgen()
            .args([
                "build",
                a.to_str().unwrap(),
                "-o",
                out.to_str().unwrap(),
                "--quiet",
                "--maps",
                maps,
            ])
            .status()
            .unwrap();
        assert!(st.success(), "{maps}");
        let b = read_bundle(&out).unwrap();
        assert_eq!(b.maps.maxmip.is_some(), want, "{maps}");
        let info = mapgen()
            .args(["info", out.to_str().unwrap()])
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&info.stdout);
        assert!(info.status.success(), "{text}");
        assert_eq!(text.contains("maxmip.png"), want, "{text}");
    }
}
