//! Atomic writes, determinism across thread counts, and the CLI's contract
//! (exit codes, multi-input failures, info verification).

use std::path::Path;

use mapgen::{build, read_bundle, verify_bundle, BuildOptions, Format};

fn noop(_: mapgen::Stage) {}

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
    // 1. failure after all files were written, right before the swap: the unit
    //    test `bundle::tests::failure_before_the_swap_keeps_the_previous_bundle`.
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
    let mut exr16 = BuildOptions::default();
    exr16.format = Format::Exr16;
    let m = build(&b, &out, &exr16, &noop).unwrap();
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
            let mut opts = BuildOptions::default();
            opts.format = format;
            pool.install(|| build(&a, &out, &opts, &noop)).unwrap();
            dir_bytes(&out)
        };
        let one = run(1, &format!("t1-{}", format.name()));
        let two = run(2, &format!("t2-{}", format.name()));
        let three = run(3, &format!("t3-{}", format.name()));
        assert_eq!(one, two, "{format:?}");
        assert_eq!(one, three, "{format:?}");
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
