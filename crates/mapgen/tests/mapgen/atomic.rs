//! Issue 9 §5: replacing a bundle loses nothing. Only an empty directory or
//! exactly a bundle of ours is replaced, checked again right before the swap;
//! stale temporary directories of killed runs are cleaned up, and only those.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

use mapgen::{build, verify_bundle, BuildOptions, Stage};

fn write_png8(path: &Path, w: u32, h: u32) {
    let data: Vec<u8> = (0..w * h).map(|k| (k * 31 % 253) as u8).collect();
    let f = std::fs::File::create(path).unwrap();
    let mut e = png::Encoder::new(f, w, h);
    e.set_color(png::ColorType::Grayscale);
    e.set_depth(png::BitDepth::Eight);
    e.write_header().unwrap().write_image_data(&data).unwrap();
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// Runs `f` once, from the first map-written progress tick (mid-build).
fn during_build(f: impl Fn() + Sync) -> impl Fn(Stage) + Sync {
    let done = AtomicBool::new(false);
    move |s| {
        if s == Stage::Written && !done.swap(true, Ordering::SeqCst) {
            f();
        }
    }
}

#[test]
fn directory_created_at_the_output_during_a_build_is_kept() {
    let d = tempfile::tempdir().unwrap();
    let src = d.path().join("a.png");
    write_png8(&src, 16, 12);
    let out = d.path().join("b");
    let p = during_build(|| {
        std::fs::create_dir(&out).unwrap();
        std::fs::write(out.join("precious.txt"), b"keep me").unwrap();
    });
    let e = build(&src, &out, &BuildOptions::default(), &p).unwrap_err();
    assert!(e.to_string().contains("not a mapgen bundle"), "{e}");
    assert_eq!(std::fs::read(out.join("precious.txt")).unwrap(), b"keep me");
    assert_eq!(names(d.path()), vec!["a.png", "b"]);
}

#[test]
fn file_added_to_an_empty_output_during_a_build_is_kept() {
    let d = tempfile::tempdir().unwrap();
    let src = d.path().join("a.png");
    write_png8(&src, 16, 12);
    let out = d.path().join("b");
    std::fs::create_dir(&out).unwrap();
    let p = during_build(|| std::fs::write(out.join("precious.txt"), b"keep me").unwrap());
    assert!(build(&src, &out, &BuildOptions::default(), &p).is_err());
    assert_eq!(names(&out), vec!["precious.txt"]);
    assert_eq!(names(d.path()), vec!["a.png", "b"]);
    // Still empty: replaced.
    std::fs::remove_file(out.join("precious.txt")).unwrap();
    build(&src, &out, &BuildOptions::default(), &|_| {}).unwrap();
    verify_bundle(&out).unwrap();
}

#[test]
fn a_bundle_with_files_a_user_added_is_not_replaced() {
    let d = tempfile::tempdir().unwrap();
    let src = d.path().join("a.png");
    write_png8(&src, 16, 12);
    let out = d.path().join("b");
    build(&src, &out, &BuildOptions::default(), &|_| {}).unwrap();
    let before = names(&out);
    std::fs::write(out.join("notes.txt"), b"mine").unwrap();
    let e = build(&src, &out, &BuildOptions::default(), &|_| {}).unwrap_err();
    assert_eq!(e.category(), "bad-params", "{e}");
    assert!(e.to_string().contains("notes.txt"), "{e}");
    assert_eq!(std::fs::read(out.join("notes.txt")).unwrap(), b"mine");
    // Added during the rebuild: the rebuild is refused right before the swap.
    std::fs::remove_file(out.join("notes.txt")).unwrap();
    let p = during_build(|| std::fs::write(out.join("late.txt"), b"mine too").unwrap());
    let e = build(&src, &out, &BuildOptions::default(), &p).unwrap_err();
    assert!(e.to_string().contains("late.txt"), "{e}");
    assert_eq!(std::fs::read(out.join("late.txt")).unwrap(), b"mine too");
    std::fs::remove_file(out.join("late.txt")).unwrap();
    assert_eq!(names(&out), before);
    verify_bundle(&out).unwrap();
    assert_eq!(names(d.path()), vec!["a.png", "b"]);
}

#[test]
fn stale_temporary_directories_of_dead_runs_are_removed_and_only_those() {
    let d = tempfile::tempdir().unwrap();
    let src = d.path().join("a.png");
    write_png8(&src, 16, 12);
    let out = d.path().join("b");
    let me = std::process::id();
    let stale = [".b.mapgen-tmp-999999999-0", ".b.mapgen-old-999999998-3"];
    let keep = [
        format!(".b.mapgen-tmp-{me}-77"),        // a live process (this one)
        ".c.mapgen-tmp-999999999-0".to_string(), // another output's
        ".b.mapgen-kept-999999999-0".to_string(), // kept user files
        ".b.mapgen-tmp-x-0".to_string(),         // not our naming
    ];
    for n in stale
        .iter()
        .map(|s| s.to_string())
        .chain(keep.iter().cloned())
    {
        std::fs::create_dir(d.path().join(&n)).unwrap();
        std::fs::write(d.path().join(&n).join("f"), b"x").unwrap();
    }
    build(&src, &out, &BuildOptions::default(), &|_| {}).unwrap();
    let mut want: Vec<String> = keep.to_vec();
    want.extend(["a.png".to_string(), "b".to_string()]);
    want.sort();
    assert_eq!(names(d.path()), want);
}
