//! Bundles from memory (`view::load_surface_from`, for an engine's
//! asset system): the same surface as from the directory, and the same
//! checks — a corrupt or missing file is an error naming it under the label.

use std::collections::BTreeMap;
use std::path::PathBuf;

use view::{load_surface_from, load_surface_with, LoadOptions};

fn bundle() -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("b");
    let brick = concat!(env!("CARGO_MANIFEST_DIR"), "/../../testdata/brick.png");
    let mut opts = mapgen::BuildOptions::default();
    opts.validate().unwrap();
    mapgen::build(brick.as_ref(), &out, &opts, &|_| {}).unwrap();
    (dir, out)
}

fn files(dir: &std::path::Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (
                e.file_name().into_string().unwrap(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect()
}

#[test]
fn a_bundle_in_memory_is_the_bundle_on_disk() {
    let (_tmp, out) = bundle();
    let opts = LoadOptions::default();
    let disk = load_surface_with(&out, &opts).unwrap();
    let src = mapgen::MemorySource {
        label: "assets/brick".into(),
        files: files(&out),
    };
    let mem = load_surface_from(&src, &opts).unwrap();
    assert_eq!((mem.width, mem.height), (disk.width, disk.height));
    assert_eq!(mem.heights, disk.heights);
    assert_eq!(mem.normals, disk.normals);
    assert_eq!(mem.depth, disk.depth);
    assert_eq!(
        mem.dilation.as_ref().map(|z| z.texels.clone()),
        disk.dilation.as_ref().map(|z| z.texels.clone())
    );
}

#[test]
fn a_corrupt_or_missing_file_in_memory_is_named() {
    let (_tmp, out) = bundle();
    let mut f = files(&out);
    let name = f
        .keys()
        .find(|k| k.starts_with("dilation"))
        .cloned()
        .expect("a dilation map");
    let bytes = f.get_mut(&name).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x55;
    let src = mapgen::MemorySource {
        label: "assets/brick".into(),
        files: f.clone(),
    };
    let e = load_surface_from(&src, &LoadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains(&format!("assets/brick/{name}")), "{e}");
    f.remove(&name);
    let src = mapgen::MemorySource {
        label: "assets/brick".into(),
        files: f,
    };
    let e = load_surface_from(&src, &LoadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains(&name), "{e}");
}
