//! Every supported input format decodes to the expected heights, and every bad
//! input fails with a one-line error naming the file, of the right category.

use std::path::{Path, PathBuf};

use sha2::Digest;

use mapgen::manifest::{MappingKind, SampleType};
use mapgen::{DecodeOptions, Fill, Heightfield, MapgenError};

fn png(path: &Path, w: u32, h: u32, color: png::ColorType, depth: png::BitDepth, data: &[u8]) {
    let f = std::fs::File::create(path).unwrap();
    let mut e = png::Encoder::new(f, w, h);
    e.set_color(color);
    e.set_depth(depth);
    let mut wr = e.write_header().unwrap();
    wr.write_image_data(data).unwrap();
}

fn exr(path: &Path, w: usize, h: usize, chans: Vec<(&str, exr::prelude::FlatSamples)>) {
    use exr::prelude::*;
    let list: SmallVec<[AnyChannel<FlatSamples>; 4]> = chans
        .into_iter()
        .map(|(n, d)| AnyChannel::new(n, d))
        .collect();
    let layer = Layer::new(
        (w, h),
        LayerAttributes::default(),
        Encoding::UNCOMPRESSED,
        AnyChannels::sort(list),
    );
    Image::from_layer(layer).write().to_file(path).unwrap();
}

fn opts() -> DecodeOptions {
    DecodeOptions::default()
}

/// Default options with `f` applied (`DecodeOptions` is `#[non_exhaustive]`).
fn with(f: impl FnOnce(&mut DecodeOptions)) -> DecodeOptions {
    let mut o = opts();
    f(&mut o);
    o
}

fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

#[test]
fn png_gray_8_and_16() {
    let d = tmp();
    let p = d.path().join("g8.png");
    png(
        &p,
        3,
        2,
        png::ColorType::Grayscale,
        png::BitDepth::Eight,
        &[0, 51, 255, 1, 2, 3],
    );
    let hf = Heightfield::from_file(&p, &opts()).unwrap();
    assert_eq!((hf.width(), hf.height()), (3, 2));
    assert_eq!(
        hf.heights().to_vec(),
        vec![0.0, 0.2, 1.0, 1.0 / 255.0, 2.0 / 255.0, 3.0 / 255.0]
    );
    assert_eq!(hf.source().unwrap().sample_type, SampleType::U8);
    assert_eq!(hf.source().unwrap().channel, "gray");
    assert_eq!(hf.source().unwrap().value_mapping.kind, MappingKind::Unorm);
    let p = d.path().join("g16.png");
    let v: Vec<u16> = vec![0, 65535, 1000, 30000];
    png(
        &p,
        2,
        2,
        png::ColorType::Grayscale,
        png::BitDepth::Sixteen,
        &v.iter().flat_map(|x| x.to_be_bytes()).collect::<Vec<_>>(),
    );
    let hf = Heightfield::from_file(&p, &opts()).unwrap();
    let expect: Vec<f32> = v.iter().map(|&x| (x as f64 / 65535.0) as f32).collect();
    assert_eq!(hf.heights().to_vec(), expect);
    assert_eq!(hf.source().unwrap().sample_type, SampleType::U16);
    // sha256 of the file
    let sha: String = sha2::Sha256::digest(std::fs::read(&p).unwrap())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    assert_eq!(hf.source().unwrap().sha256, sha);
}

#[test]
fn png_rgb_rgba_channels_and_invert() {
    let d = tmp();
    let p = d.path().join("rgba.png");
    // one pixel: r=255 g=0 b=51 a=102
    png(
        &p,
        1,
        1,
        png::ColorType::Rgba,
        png::BitDepth::Eight,
        &[255, 0, 51, 102],
    );
    let get = |ch: Option<&str>, invert: bool| {
        let o = with(|o| {
            o.channel = ch.map(String::from);
            o.invert = invert;
        });
        Heightfield::from_file(&p, &o)
            .map(|h| (h.heights()[0], h.source().unwrap().channel.clone()))
    };
    assert_eq!(get(Some("r"), false).unwrap(), (1.0, "r".into()));
    assert_eq!(get(Some("g"), false).unwrap(), (0.0, "g".into()));
    assert_eq!(get(Some("b"), false).unwrap(), (0.2, "b".into()));
    assert_eq!(get(Some("a"), false).unwrap(), (0.4, "a".into()));
    let (l, name) = get(None, false).unwrap();
    assert_eq!(name, "luma");
    assert!((l as f64 - (0.2126 + 0.0722 * 0.2)).abs() < 1e-6);
    assert_eq!(get(Some("luma"), false).unwrap().0, l);
    assert!((get(Some("r"), true).unwrap().0 - 0.0).abs() < 1e-7);
    let o = with(|o| {
        o.channel = Some("g".into());
        o.invert = true;
    });
    let hf = Heightfield::from_file(&p, &o).unwrap();
    assert_eq!(hf.heights()[0], 1.0);
    assert!(hf.source().unwrap().invert);
    assert_eq!(
        (
            hf.source().unwrap().value_mapping.lo,
            hf.source().unwrap().value_mapping.hi
        ),
        (1.0, 0.0)
    );
    // a channel the image lacks
    let e = get(Some("gray"), false).unwrap_err();
    assert!(matches!(e, MapgenError::BadParams { .. }), "{e}");
    let p3 = d.path().join("rgb16.png");
    let px: Vec<u16> = vec![0, 65535, 0];
    png(
        &p3,
        1,
        1,
        png::ColorType::Rgb,
        png::BitDepth::Sixteen,
        &px.iter().flat_map(|x| x.to_be_bytes()).collect::<Vec<_>>(),
    );
    let o = with(|o| {
        o.channel = Some("g".into());
    });
    assert_eq!(Heightfield::from_file(&p3, &o).unwrap().heights()[0], 1.0);
}

#[test]
fn tiff_8_16_32f() {
    use tiff::encoder::{colortype, TiffEncoder};
    let d = tmp();
    let p = d.path().join("a.tiff");
    TiffEncoder::new(std::fs::File::create(&p).unwrap())
        .unwrap()
        .write_image::<colortype::Gray8>(2, 1, &[0u8, 255])
        .unwrap();
    assert_eq!(
        Heightfield::from_file(&p, &opts())
            .unwrap()
            .heights()
            .to_vec(),
        vec![0.0, 1.0]
    );
    let p = d.path().join("b.tif");
    TiffEncoder::new(std::fs::File::create(&p).unwrap())
        .unwrap()
        .write_image::<colortype::Gray16>(2, 1, &[65535u16, 13107])
        .unwrap();
    assert_eq!(
        Heightfield::from_file(&p, &opts())
            .unwrap()
            .heights()
            .to_vec(),
        vec![1.0, 0.2]
    );
    let p = d.path().join("c.tiff");
    TiffEncoder::new(std::fs::File::create(&p).unwrap())
        .unwrap()
        .write_image::<colortype::Gray32Float>(4, 1, &[10.0f32, 20.0, 15.0, 12.5])
        .unwrap();
    let hf = Heightfield::from_file(&p, &opts()).unwrap();
    assert_eq!(hf.heights().to_vec(), vec![0.0, 1.0, 0.5, 0.25]);
    assert_eq!(hf.source().unwrap().sample_type, SampleType::F32);
    assert_eq!(
        (
            hf.source().unwrap().value_mapping.lo,
            hf.source().unwrap().value_mapping.hi
        ),
        (10.0, 20.0)
    );
    let o = with(|o| {
        o.range = Some((0.0, 40.0));
    });
    assert_eq!(
        Heightfield::from_file(&p, &o).unwrap().heights().to_vec(),
        vec![0.25, 0.5, 0.375, 0.3125]
    );
    let o = with(|o| {
        o.range = Some((11.0, 40.0));
    });
    let e = Heightfield::from_file(&p, &o).unwrap_err();
    assert!(
        matches!(e, MapgenError::BadData { .. }) && e.to_string().contains("outside `range`"),
        "{e}"
    );
    // --range on integer samples is a parameter error
    let p8 = d.path().join("a.tiff");
    let e = Heightfield::from_file(&p8, &o).unwrap_err();
    assert!(matches!(e, MapgenError::BadParams { .. }), "{e}");
}

#[test]
fn exr_half_float_named_channels() {
    use exr::prelude::FlatSamples;
    use half::f16;
    let d = tmp();
    let p = d.path().join("h.exr");
    exr(
        &p,
        2,
        1,
        vec![(
            "Y",
            FlatSamples::F16(vec![f16::from_f32(1.0), f16::from_f32(3.0)]),
        )],
    );
    let hf = Heightfield::from_file(&p, &opts()).unwrap();
    assert_eq!(hf.heights().to_vec(), vec![0.0, 1.0]);
    assert_eq!(hf.source().unwrap().sample_type, SampleType::F16);
    assert_eq!(hf.source().unwrap().channel, "Y");
    let p = d.path().join("f.exr");
    exr(
        &p,
        3,
        1,
        vec![
            ("depth", FlatSamples::F32(vec![0.0, 2.0, 4.0])),
            ("R", FlatSamples::F32(vec![5.0, 6.0, 7.0])),
        ],
    );
    // default: R first (colour channels come first)
    let hf = Heightfield::from_file(&p, &opts()).unwrap();
    assert_eq!(
        (hf.heights().to_vec(), hf.source().unwrap().channel.clone()),
        (vec![0.0, 0.5, 1.0], "R".to_string())
    );
    let o = with(|o| {
        o.channel = Some("depth".into());
        o.invert = true;
    });
    let hf = Heightfield::from_file(&p, &o).unwrap();
    assert_eq!(hf.heights().to_vec(), vec![1.0, 0.5, 0.0]);
    assert_eq!(hf.source().unwrap().value_mapping.lo, 4.0);
}

#[test]
fn nonfinite_rejected_or_filled() {
    use tiff::encoder::{colortype, TiffEncoder};
    let d = tmp();
    let p = d.path().join("nan.tiff");
    TiffEncoder::new(std::fs::File::create(&p).unwrap())
        .unwrap()
        .write_image::<colortype::Gray32Float>(4, 1, &[1.0f32, f32::NAN, 3.0, f32::INFINITY])
        .unwrap();
    let e = Heightfield::from_file(&p, &opts()).unwrap_err();
    let msg = e.to_string();
    assert!(
        matches!(e, MapgenError::BadData { .. })
            && msg.contains("nan.tiff")
            && msg.contains("2 non-finite"),
        "{msg}"
    );
    let fill = |f| {
        Heightfield::from_file(
            &p,
            &with(|o| {
                o.fill = Some(f);
            }),
        )
        .unwrap()
    };
    let hf = fill(Fill::Min);
    assert_eq!(hf.heights().to_vec(), vec![0.0, 0.0, 1.0, 0.0]);
    let rec = hf.source().unwrap().nonfinite_fill.unwrap();
    assert_eq!((rec.value, rec.count), (1.0, 2));
    assert_eq!(fill(Fill::Max).heights().to_vec(), vec![0.0, 1.0, 1.0, 1.0]);
    assert_eq!(
        fill(Fill::Value(5.0)).heights().to_vec(),
        vec![0.0, 1.0, 0.5, 1.0]
    );
    // the same with EXR half infinities
    let pe = d.path().join("inf.exr");
    exr(
        &pe,
        2,
        1,
        vec![(
            "Y",
            exr::prelude::FlatSamples::F16(vec![half::f16::INFINITY, half::f16::ONE]),
        )],
    );
    assert!(matches!(
        Heightfield::from_file(&pe, &opts()).unwrap_err(),
        MapgenError::BadData { .. }
    ));
}

fn assert_one_line_naming(e: &MapgenError, file: &Path) {
    let s = e.to_string();
    assert!(!s.contains('\n'), "multi-line error: {s}");
    assert!(
        s.contains(&file.display().to_string()),
        "error does not name {}: {s}",
        file.display()
    );
}

#[test]
fn bad_inputs_fail_cleanly() {
    let d = tmp();
    let good = d.path().join("good.png");
    let data: Vec<u8> = (0..64 * 64).map(|k| (k % 251) as u8).collect();
    png(
        &good,
        64,
        64,
        png::ColorType::Grayscale,
        png::BitDepth::Eight,
        &data,
    );
    let bytes = std::fs::read(&good).unwrap();
    let mut cases: Vec<(PathBuf, &str)> = Vec::new();
    let mut put = |name: &str, b: &[u8], cat: &'static str| {
        let p = d.path().join(name);
        std::fs::write(&p, b).unwrap();
        cases.push((p, cat));
    };
    put("truncated.png", &bytes[..bytes.len() / 2], "bad-data");
    put("header-only.png", &bytes[..20], "bad-data");
    let mut corrupt = bytes.clone();
    let mid = corrupt.len() / 2;
    for b in &mut corrupt[mid..mid + 16] {
        *b ^= 0x5a;
    }
    put("corrupt.png", &corrupt, "bad-data");
    put("empty.png", b"", "bad-data");
    put("text.png", b"this is not an image at all", "bad-data");
    // zero width PNG: a valid signature and IHDR chunk with width 0 (CRC fixed up)
    let mut zero = bytes[..33].to_vec();
    zero[16..20].copy_from_slice(&0u32.to_be_bytes());
    let crc = crc32(&zero[12..29]);
    zero[29..33].copy_from_slice(&crc.to_be_bytes());
    zero.extend_from_slice(&bytes[33..]);
    put("zero.png", &zero, "bad-data");
    // unsupported sample types: 64-bit float TIFF, u32 EXR
    {
        use tiff::encoder::{colortype, TiffEncoder};
        let p = d.path().join("f64.tiff");
        TiffEncoder::new(std::fs::File::create(&p).unwrap())
            .unwrap()
            .write_image::<colortype::Gray64Float>(2, 2, &[0.0f64; 4])
            .unwrap();
        cases.push((p, "bad-data"));
        let p = d.path().join("u32.exr");
        exr(
            &p,
            2,
            2,
            vec![("Y", exr::prelude::FlatSamples::U32(vec![1; 4]))],
        );
        cases.push((p, "bad-data"));
    }
    cases.push((d.path().join("missing.png"), "io"));
    for (p, cat) in &cases {
        let e = Heightfield::from_file(p, &opts()).unwrap_err();
        assert_eq!(e.category(), *cat, "{}: {e}", p.display());
        assert_one_line_naming(&e, p);
    }
    // over the pixel limit: refused from the header
    let o = with(|o| {
        o.max_pixels = 64 * 64 - 1;
    });
    let e = Heightfield::from_file(&good, &o).unwrap_err();
    assert_eq!(e.category(), "limits", "{e}");
    assert_one_line_naming(&e, &good);
    assert!(Heightfield::from_file(
        &good,
        &with(|o| {
            o.max_pixels = 64 * 64;
        })
    )
    .is_ok());
    // a huge declared size in a tiny file is refused before any allocation
    let mut huge = bytes[..33].to_vec();
    huge[16..20].copy_from_slice(&100_000u32.to_be_bytes());
    huge[20..24].copy_from_slice(&100_000u32.to_be_bytes());
    let crc = crc32(&huge[12..29]);
    huge[29..33].copy_from_slice(&crc.to_be_bytes());
    huge.extend_from_slice(&bytes[33..]);
    let p = d.path().join("huge.png");
    std::fs::write(&p, &huge).unwrap();
    assert_eq!(
        Heightfield::from_file(&p, &opts()).unwrap_err().category(),
        "limits"
    );
}

/// CRC-32 (PNG chunk checksum), bitwise.
fn crc32(data: &[u8]) -> u32 {
    let mut c = 0xffff_ffffu32;
    for &b in data {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xedb8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}
