//! Atomic writes, determinism across thread counts, and the CLI's contract
//! (exit codes, multi-input failures, info verification).

use std::path::{Path, PathBuf};
use std::process::Command;

use mapgen::bundle::{build, read_bundle, verify_bundle, BuildOptions};
use mapgen::encode::Format;

fn noop(_: mapgen::bundle::Stage) {}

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

fn dir_bytes(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}

fn siblings(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn failed_build_keeps_previous_bundle_and_leaves_no_temp() {
    let d = tempfile::tempdir().unwrap();
    let a = d.path().join("a.png");
    let b = d.path().join("b.png");
    write_png8(&a, 40, 30, 1);
    write_png8(&b, 40, 30, 2);
    let out = d.path().join("bundle");
    build(&a, &out, &BuildOptions::default(), &noop).unwrap();
    let before = dir_bytes(&out);
    // 1. failure after all files were written, right before the swap
    let opts = BuildOptions {
        fail_before_swap: true,
        ..Default::default()
    };
    assert!(build(&b, &out, &opts, &noop).is_err());
    assert_eq!(dir_bytes(&out), before);
    assert_eq!(siblings(d.path()), vec!["a.png", "b.png", "bundle"]);
    // 2. failure while decoding (corrupt input)
    let bad = d.path().join("bad.png");
    std::fs::write(&bad, &std::fs::read(&b).unwrap()[..100]).unwrap();
    assert!(build(&bad, &out, &BuildOptions::default(), &noop).is_err());
    assert_eq!(dir_bytes(&out), before);
    assert_eq!(
        siblings(d.path()),
        vec!["a.png", "b.png", "bad.png", "bundle"]
    );
    // 3. a successful rebuild replaces it completely, again without leftovers
    let m = build(
        &b,
        &out,
        &BuildOptions {
            format: Format::Exr16,
            ..Default::default()
        },
        &noop,
    )
    .unwrap();
    assert_ne!(dir_bytes(&out), before);
    assert_eq!(verify_bundle(&out).unwrap(), m);
    assert_eq!(
        siblings(d.path()),
        vec!["a.png", "b.png", "bad.png", "bundle"]
    );
    // 4. a directory that is not a bundle is never replaced
    let other = d.path().join("other");
    std::fs::create_dir(&other).unwrap();
    std::fs::write(other.join("precious.txt"), b"keep me").unwrap();
    let e = build(&a, &other, &BuildOptions::default(), &noop).unwrap_err();
    assert_eq!(e.category(), "bad-params", "{e}");
    assert_eq!(
        std::fs::read(other.join("precious.txt")).unwrap(),
        b"keep me"
    );
    // 5. an output that cannot be written (its parent is a file)
    let e = build(&a, &a.join("sub"), &BuildOptions::default(), &noop).unwrap_err();
    assert!(e.to_string().contains("a.png"), "{e}");
}

#[test]
fn tampered_bundle_is_rejected() {
    let d = tempfile::tempdir().unwrap();
    let a = d.path().join("a.png");
    write_png8(&a, 20, 20, 3);
    let out = d.path().join("bundle");
    let m = build(&a, &out, &BuildOptions::default(), &noop).unwrap();
    let f = out.join(&m.maps[1].file);
    let mut bytes = std::fs::read(&f).unwrap();
    let n = bytes.len();
    bytes[n - 20] ^= 1;
    std::fs::write(&f, &bytes).unwrap();
    for e in [
        verify_bundle(&out).unwrap_err(),
        read_bundle(&out).unwrap_err(),
    ] {
        assert_eq!(e.category(), "bad-data");
        assert!(e.to_string().contains(&m.maps[1].file), "{e}");
    }
}

#[test]
fn same_bytes_with_one_and_two_threads() {
    let d = tempfile::tempdir().unwrap();
    let a = d.path().join("a.png");
    write_png8(&a, 203, 157, 4); // odd sizes: partial strips and row blocks
    for format in [Format::Png16, Format::Exr16, Format::Tiff32] {
        let run = |threads: usize, name: &str| {
            let out = d.path().join(name);
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                build(
                    &a,
                    &out,
                    &BuildOptions {
                        format,
                        ..Default::default()
                    },
                    &noop,
                )
            })
            .unwrap();
            dir_bytes(&out)
        };
        let one = run(1, &format!("t1-{}", format.name()));
        let two = run(2, &format!("t2-{}", format.name()));
        let three = run(3, &format!("t3-{}", format.name()));
        assert_eq!(one, two, "{format:?}");
        assert_eq!(one, three, "{format:?}");
    }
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
        assert!(bundle.heights.is_none() && bundle.erosion.is_none());
        assert_eq!(bundle.dilation.unwrap().deltas, vec![0.125]);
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
    let m = mapgen::bundle::read_manifest(&out).unwrap();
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
        let m = mapgen::bundle::read_manifest(&cube).unwrap();
        assert!(m.source.invert);
    }
}

#[test]
fn missing_parents_of_the_output_are_created() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a.png");
    write_png8(&a, 9, 7, 3);
    let out = dir.path().join("x").join("y").join("bundle");
    build(&a, &out, &BuildOptions::default(), &noop).unwrap();
    verify_bundle(&out).unwrap();
    assert_eq!(siblings(out.parent().unwrap()), vec!["bundle".to_string()]);
}
