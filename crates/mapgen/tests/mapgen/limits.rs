//! Issue 9 §3–4: bounded, regular-file reads and decoder budgets. Nothing here
//! allocates more than a few megabytes: budgets are checked by their errors.

use std::path::{Path, PathBuf};

use mapgen::{read_bundle, verify_bundle, write_bundle, BuildOptions, DecodeOptions, Heightfield};

fn good(dir: &Path) -> PathBuf {
    let out = dir.join("b");
    let v: Vec<f32> = (0..24 * 20).map(|k| (k % 7) as f32 / 7.0).collect();
    let hf = Heightfield::from_samples(24, 20, v).unwrap();
    write_bundle(hf, &out, &BuildOptions::default(), &|_| {}).unwrap();
    out
}

/// Both readers refuse with one line containing `want` and not containing `not`.
fn refused(b: &Path, want: &str, not: &str) {
    for e in [read_bundle(b).unwrap_err(), verify_bundle(b).unwrap_err()] {
        let s = e.to_string();
        assert!(s.contains(want), "expected `{want}` in: {s}");
        assert!(!s.contains(not), "`{not}` leaked into: {s}");
        assert!(!s.contains('\n'), "{s}");
    }
}

#[test]
fn map_symlinked_to_dev_zero_is_refused_unread() {
    let d = tempfile::tempdir().unwrap();
    let b = good(d.path());
    let f = b.join("dilation.png");
    std::fs::remove_file(&f).unwrap();
    std::os::unix::fs::symlink("/dev/zero", &f).unwrap();
    refused(
        &b,
        "dilation.png: is a symbolic link, not a regular file",
        "/dev/zero",
    );
}

#[test]
fn symlink_to_another_file_does_not_leak_its_size() {
    let d = tempfile::tempdir().unwrap();
    let b = good(d.path());
    let secret = d.path().join("secret.bin");
    std::fs::write(&secret, vec![7u8; 123_457]).unwrap();
    let f = b.join("erosion.png");
    std::fs::remove_file(&f).unwrap();
    std::os::unix::fs::symlink(&secret, &f).unwrap();
    refused(&b, "symbolic link", "123457");
    // The manifest itself must be a regular file too.
    let m = b.join("manifest.json");
    let real = d.path().join("m.json");
    std::fs::rename(&m, &real).unwrap();
    std::os::unix::fs::symlink(&real, &m).unwrap();
    refused(&b, "manifest.json: is a symbolic link", "m.json");
}

fn mkfifo(p: &Path) {
    let st = std::process::Command::new("mkfifo")
        .arg(p)
        .status()
        .unwrap();
    assert!(st.success());
}

#[test]
fn fifo_in_a_bundle_does_not_block() {
    let d = tempfile::tempdir().unwrap();
    let b = good(d.path());
    let f = b.join("height_normal.png");
    std::fs::remove_file(&f).unwrap();
    mkfifo(&f);
    refused(&b, "height_normal.png: is a FIFO, not a regular file", "\n");
}

#[test]
fn fifo_as_input_does_not_block() {
    let d = tempfile::tempdir().unwrap();
    let f = d.path().join("in.png");
    mkfifo(&f);
    let e = Heightfield::from_file(&f, &DecodeOptions::default()).unwrap_err();
    assert!(e.to_string().contains("in.png: is a FIFO"), "{e}");
}

#[test]
fn map_longer_than_declared_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let b = good(d.path());
    let f = b.join("erosion.png");
    let mut data = std::fs::read(&f).unwrap();
    data.extend_from_slice(&[0u8; 4096]);
    std::fs::write(&f, &data).unwrap();
    for e in [read_bundle(&b).unwrap_err(), verify_bundle(&b).unwrap_err()] {
        assert_eq!(e.category(), "bad-data", "{e}");
        assert!(e.to_string().contains("erosion.png"), "{e}");
    }
}

/// A single-part scanline OpenEXR header with `n` half channels over `w × h`
/// and a zeroed offset table, but no pixel data (the 44 KB file).
fn exr_header_only(path: &Path, n: usize, w: i32, h: i32) {
    fn attr(out: &mut Vec<u8>, name: &str, ty: &str, value: &[u8]) {
        out.extend_from_slice(name.as_bytes());
        out.push(0);
        out.extend_from_slice(ty.as_bytes());
        out.push(0);
        out.extend_from_slice(&(value.len() as i32).to_le_bytes());
        out.extend_from_slice(value);
    }
    let mut v = vec![0x76, 0x2f, 0x31, 0x01, 2, 0, 0, 0];
    let mut ch = Vec::new();
    for k in 0..n {
        ch.extend_from_slice(format!("c{k:05}").as_bytes());
        ch.push(0);
        ch.extend_from_slice(&1i32.to_le_bytes()); // HALF
        ch.extend_from_slice(&[0, 0, 0, 0]); // pLinear, reserved
        ch.extend_from_slice(&1i32.to_le_bytes());
        ch.extend_from_slice(&1i32.to_le_bytes());
    }
    ch.push(0);
    attr(&mut v, "channels", "chlist", &ch);
    attr(&mut v, "compression", "compression", &[0]);
    let mut bx = Vec::new();
    for x in [0, 0, w - 1, h - 1] {
        bx.extend_from_slice(&x.to_le_bytes());
    }
    attr(&mut v, "dataWindow", "box2i", &bx);
    attr(&mut v, "displayWindow", "box2i", &bx);
    attr(&mut v, "lineOrder", "lineOrder", &[0]);
    attr(&mut v, "pixelAspectRatio", "float", &1f32.to_le_bytes());
    let mut c2 = 0f32.to_le_bytes().to_vec();
    c2.extend_from_slice(&0f32.to_le_bytes());
    attr(&mut v, "screenWindowCenter", "v2f", &c2);
    attr(&mut v, "screenWindowWidth", "float", &1f32.to_le_bytes());
    v.push(0);
    v.extend(std::iter::repeat_n(0u8, 8 * h as usize));
    std::fs::write(path, v).unwrap();
}

#[test]
fn exr_with_thousands_of_channels_is_refused_before_allocating() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("many.exr");
    exr_header_only(&p, 2000, 4096, 4096);
    assert!(std::fs::metadata(&p).unwrap().len() < 100_000);
    let e = Heightfield::from_file(&p, &DecodeOptions::default()).unwrap_err();
    let s = e.to_string();
    assert_eq!(e.category(), "limits", "{s}");
    assert!(
        s.contains("many.exr") && s.contains("4000 decoded bytes per pixel"),
        "{s}"
    );
    assert!(s.contains("raise `max_bytes`"), "{s}");
}

fn png_gray8(path: &Path, w: u32, h: u32) {
    let f = std::fs::File::create(path).unwrap();
    let mut e = png::Encoder::new(f, w, h);
    e.set_color(png::ColorType::Grayscale);
    e.set_depth(png::BitDepth::Eight);
    let data: Vec<u8> = (0..w * h).map(|k| k as u8).collect();
    e.write_header().unwrap().write_image_data(&data).unwrap();
}

#[test]
fn byte_budget_counts_the_build_working_set() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("a.png");
    png_gray8(&p, 64, 64);
    let per_px = 1 + mapgen::BUILD_BYTES_PER_PIXEL;
    let mut o = DecodeOptions::default();
    o.max_bytes = 64 * 64 * per_px;
    Heightfield::from_file(&p, &o).expect("exactly at the budget");
    o.max_bytes -= 1;
    let e = Heightfield::from_file(&p, &o).unwrap_err();
    assert_eq!(e.category(), "limits", "{e}");
    assert!(
        e.to_string().contains("a.png") && e.to_string().contains("raise `max_bytes`"),
        "{e}"
    );
    // The file itself is bounded too.
    o.max_bytes = 10;
    let e = Heightfield::from_file(&p, &o).unwrap_err();
    assert!(
        e.to_string().contains("more than `max_bytes` allows"),
        "{e}"
    );
}

#[test]
fn default_budget_refuses_a_16384_square_bomb_header() {
    // 16384² 8-bit gray: 2^28 pixels passes --max-pixels, but the build's
    // working set (~41 B/pixel, 11 GB) does not fit the default 4 GiB.
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("bomb.tif");
    tiff_header_only(&p, 16384, 16384);
    let e = Heightfield::from_file(&p, &DecodeOptions::default()).unwrap_err();
    assert_eq!(e.category(), "limits", "{e}");
    assert!(e.to_string().contains("raise `max_bytes`"), "{e}");
}

/// A little-endian baseline TIFF header, 8-bit gray `w × h`, one uncompressed
/// strip whose data is missing.
fn tiff_header_only(path: &Path, w: u32, h: u32) {
    let mut v = b"II*\0".to_vec();
    v.extend_from_slice(&8u32.to_le_bytes());
    let tags: [(u16, u16, u32); 9] = [
        (256, 4, w),     // ImageWidth
        (257, 4, h),     // ImageLength
        (258, 3, 8),     // BitsPerSample
        (259, 3, 1),     // Compression: none
        (262, 3, 1),     // Photometric: BlackIsZero
        (273, 4, 200),   // StripOffsets
        (277, 3, 1),     // SamplesPerPixel
        (278, 4, h),     // RowsPerStrip
        (279, 4, w * h), // StripByteCounts
    ];
    v.extend_from_slice(&(tags.len() as u16).to_le_bytes());
    for (tag, ty, val) in tags {
        v.extend_from_slice(&tag.to_le_bytes());
        v.extend_from_slice(&ty.to_le_bytes());
        v.extend_from_slice(&1u32.to_le_bytes());
        if ty == 3 {
            v.extend_from_slice(&(val as u16).to_le_bytes());
            v.extend_from_slice(&[0, 0]);
        } else {
            v.extend_from_slice(&val.to_le_bytes());
        }
    }
    v.extend_from_slice(&0u32.to_le_bytes());
    v.resize(256, 0);
    std::fs::write(path, v).unwrap();
}
