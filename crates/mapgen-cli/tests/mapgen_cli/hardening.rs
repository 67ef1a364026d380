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
        (
            "delta",
            "\"delta\": 0.03125",
            "\"delta\": 0.0625",
            "manifest.json",
        ),
        ("depth0", "\"depth\": 0.05", "\"depth\": 0.0", "depth"),
        ("depthtiny", "\"depth\": 0.05", "\"depth\": 1e-300", "depth"),
        ("depthhuge", "\"depth\": 0.05", "\"depth\": 1e300", "depth"),
        (
            "kind",
            "\"kind\": \"dilation\"",
            "\"kind\": \"erosion\"",
            "twice",
        ),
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

#[test]
fn absurd_arguments_are_usage_errors() {
    let d = tempfile::tempdir().unwrap();
    let src = d.path().join("a.png");
    write_png8(&src, 8, 8);
    let out = d.path().join("o");
    for (args, want) in [
        (
            vec!["build", "--threads", "100000"],
            "--threads 100000 must lie in 1..=1024",
        ),
        (vec!["build", "--threads", "0"], "--threads 0"),
        (vec!["build", "--max-bytes", "0"], "--max-bytes"),
        (vec!["build", "--max-bytes", "4X"], "unknown unit"),
        (vec!["build", "--depth", "1e-300"], "depth"),
        (vec!["build", "--depth", "0"], "depth"),
        (vec!["build", "--depth", "nan"], "depth"),
        (vec!["build", "--depth", "x"], "--depth"),
        // Negative numbers reach the checks (no `unexpected argument '-1'`).
        (
            vec!["build", "--depth", "-0.05"],
            "depth -0.05 must be a positive",
        ),
        (
            vec!["build", "--threads", "-1"],
            "invalid value '-1' for '--threads",
        ),
        (
            vec!["build", "--max-bytes", "-1"],
            "`-1` is not a byte count",
        ),
        (
            vec!["build", "--fill-nonfinite", "-inf"],
            "--fill-nonfinite `-inf`",
        ),
        // HI − LO overflows: every height would be 0.
        (vec!["build", "--range=-1e308:1e308"], "too wide"),
        (vec!["build", "--range", "-1e308:1e308"], "too wide"),
        (vec!["build", "--range", "1"], "LO:HI"),
        (vec!["build", "--range", "2:1"], "LO < HI"),
        (vec!["build", "--range", "nan:1"], "LO < HI"),
        (vec!["build", "--range", "-inf:1"], "LO < HI"),
        (vec!["build", "--range", "a:1"], "not a number"),
        (vec!["build", "--maps", "bogus"], "bogus"),
        (vec!["build", "--maps", ""], "unknown map"),
        (vec!["build", "--deltas", "0"], "(0, 1]"),
        (vec!["build", "--deltas", "2"], "(0, 1]"),
        (vec!["build", "--deltas", "x"], "x"),
        (vec!["build", "--deltas", "1/32,1/16,1/8,1/4,1/2"], "4"),
        (vec!["build", "--format", "bogus"], "bogus"),
        (vec!["build", "--border", "bogus"], "bogus"),
        (vec!["build", "--normal-method", "bogus"], "bogus"),
        (vec!["build", "--normal-convention", "bogus"], "bogus"),
        (vec!["build", "--fill-nonfinite", "inf"], "--fill-nonfinite"),
        (vec!["build", "--max-pixels", "0"], "--max-pixels"),
        (
            vec!["build", "--max-pixels", "-1"],
            "invalid value '-1' for '--max-pixels",
        ),
        (vec!["build", "--max-bytes", "99999999T"], "--max-bytes"),
        (vec!["build", "--threads", "x"], "--threads"),
        (vec!["build", "--no-such-flag"], "--no-such-flag"),
    ] {
        let o = mapgen()
            .args(&args)
            .arg("-o")
            .arg(&out)
            .arg(&src)
            .output()
            .unwrap();
        usage_error(&o, &args, want);
        assert!(!out.exists());
    }
    for (args, want) in [
        (vec!["bench", "--size", "100000"], "--size 100000"),
        (vec!["bench", "--size", "0"], "--size 0"),
        (vec!["bench", "--threads", "100000"], "--threads"),
        (vec!["bench", "--deltas", "0"], "(0, 1]"),
        (vec!["bench", "--max-bytes", "0"], "--max-bytes"),
        (
            vec!["bench", "--size", "-5"],
            "invalid value '-5' for '--size",
        ),
        (
            vec!["bench", "--reps", "-1"],
            "invalid value '-1' for '--reps",
        ),
        (vec!["build"], "required"),
        (vec!["build", "a.png"], "--out"),
        (vec!["info"], "required"),
        (vec!["bogus"], "bogus"),
    ] {
        let o = mapgen().args(&args).output().unwrap();
        usage_error(&o, &args, want);
    }
    // `mapgen` alone prints the help (several lines) on stderr, exit 2.
    let o = mapgen().output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("Usage: mapgen <COMMAND>"));
    // Two inputs that would write the same bundle.
    let sub = d.path().join("sub");
    std::fs::create_dir(&sub).unwrap();
    let twin = sub.join("a.png");
    write_png8(&twin, 8, 8);
    let o = mapgen()
        .args(["build", "-q", "-o"])
        .arg(&out)
        .arg(&src)
        .arg(&twin)
        .output()
        .unwrap();
    usage_error(&o, &["build", "a.png", "sub/a.png"], "would both write");
    assert!(!out.exists());
}

/// Exit 2, stdout empty, exactly one `error: …` line on stderr containing `want`.
fn usage_error(o: &Output, args: &[&str], want: &str) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "{args:?}: not one line: {err}");
    assert!(lines[0].starts_with("error: "), "{args:?}: {err}");
    assert!(err.contains(want), "{args:?}: expected `{want}` in {err}");
    assert!(o.stdout.is_empty(), "{args:?}");
}

/// A 2×2 gray float TIFF with values in [-1, 1].
fn write_tiff32_signed(path: &Path) {
    let img = mapgen::MapImage {
        width: 2,
        height: 2,
        channels: 1,
        samples: mapgen::Samples::F32(vec![-1.0, -0.25, 0.5, 1.0]),
    };
    mapgen::write_map(path, mapgen::Format::Tiff32, &img).unwrap();
}

#[test]
fn negative_range_needs_no_equals_sign() {
    let d = tempfile::tempdir().unwrap();
    let src = d.path().join("signed.tiff");
    write_tiff32_signed(&src);
    for range in [["--range", "-1:1"], ["--range", "-1.5:-0.5e-0"]] {
        let out = d.path().join(format!("b{}", range[1].len()));
        let o = mapgen()
            .args(["build", "-q"])
            .args(range)
            .arg("-o")
            .arg(&out)
            .arg(&src)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        if range[1] == "-1:1" {
            assert_eq!(o.status.code(), Some(0), "{range:?}: {err}");
            let m: serde_json::Value =
                serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
            let vm = &m["source"]["value_mapping"];
            assert_eq!(
                (vm["lo"].as_f64(), vm["hi"].as_f64()),
                (Some(-1.0), Some(1.0))
            );
        } else {
            // Parsed (not "unexpected argument"), then refused by the data.
            assert_eq!(o.status.code(), Some(1), "{range:?}: {err}");
            assert!(err.contains("outside --range -1.5:-0.5"), "{err}");
        }
    }
}

/// A minimal little-endian TIFF, 2×2 RGB 8-bit, uncompressed, with
/// PlanarConfiguration 2: three strips, one per colour plane.
fn planar_tiff() -> Vec<u8> {
    let mut b = b"II*\0".to_vec();
    b.extend_from_slice(&8u32.to_le_bytes()); // first IFD
    const N: u16 = 10;
    let after_ifd = 8 + 2 + 12 * N as u32 + 4; // 134
    let (bps_at, offs_at, counts_at) = (after_ifd, after_ifd + 6, after_ifd + 18);
    let data_at = after_ifd + 30;
    // (tag, type: 3 SHORT / 4 LONG, count, value or offset)
    let entries: [(u16, u16, u32, u32); N as usize] = [
        (256, 3, 1, 2),         // ImageWidth
        (257, 3, 1, 2),         // ImageLength
        (258, 3, 3, bps_at),    // BitsPerSample 8, 8, 8
        (259, 3, 1, 1),         // Compression: none
        (262, 3, 1, 2),         // PhotometricInterpretation: RGB
        (273, 4, 3, offs_at),   // StripOffsets
        (277, 3, 1, 3),         // SamplesPerPixel
        (278, 3, 1, 2),         // RowsPerStrip
        (279, 4, 3, counts_at), // StripByteCounts
        (284, 3, 1, 2),         // PlanarConfiguration: planar
    ];
    b.extend_from_slice(&N.to_le_bytes());
    for (tag, ty, count, value) in entries {
        b.extend_from_slice(&tag.to_le_bytes());
        b.extend_from_slice(&ty.to_le_bytes());
        b.extend_from_slice(&count.to_le_bytes());
        b.extend_from_slice(&value.to_le_bytes());
    }
    b.extend_from_slice(&0u32.to_le_bytes()); // no next IFD
    assert_eq!(b.len() as u32, bps_at);
    for _ in 0..3 {
        b.extend_from_slice(&8u16.to_le_bytes());
    }
    for p in 0..3 {
        b.extend_from_slice(&(data_at + 4 * p).to_le_bytes());
    }
    for _ in 0..3 {
        b.extend_from_slice(&4u32.to_le_bytes());
    }
    assert_eq!(b.len() as u32, data_at);
    b.extend_from_slice(&[10, 20, 30, 40, 50, 60, 70, 80, 90, 100, 110, 120]);
    b
}

#[test]
fn planar_tiff_is_refused_with_a_clear_error() {
    let d = tempfile::tempdir().unwrap();
    let src = d.path().join("planar.tiff");
    std::fs::write(&src, planar_tiff()).unwrap();
    let o = mapgen()
        .args(["build", "-q", "-o"])
        .arg(d.path().join("o"))
        .arg(&src)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    let first = err.lines().next().unwrap();
    assert!(
        first.starts_with("error: ")
            && first.contains("planar.tiff: planar TIFF (PlanarConfiguration 2")
            && first.contains("not supported"),
        "{err}"
    );
    assert!(!d.path().join("o").exists());
}

#[test]
fn fifo_input_fails_with_one_line() {
    let d = tempfile::tempdir().unwrap();
    let f = d.path().join("pipe.png");
    assert!(Command::new("mkfifo").arg(&f).status().unwrap().success());
    let o = mapgen()
        .args(["build", "-q", "-o"])
        .arg(d.path().join("o"))
        .arg(&f)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.lines().next().unwrap().contains("pipe.png: is a FIFO"),
        "{err}"
    );
}

/// zlib stream of `n_runs · 258 + 1` zero bytes (fixed Huffman: one literal 0,
/// then `<258, 1>` copies), built without inflating anything.
fn zlib_zeros(n_runs: usize) -> (Vec<u8>, u64) {
    struct Bits {
        out: Vec<u8>,
        acc: u64,
        n: u32,
    }
    impl Bits {
        fn put(&mut self, v: u64, n: u32) {
            self.acc |= v << self.n;
            self.n += n;
            while self.n >= 8 {
                self.out.push(self.acc as u8);
                self.acc >>= 8;
                self.n -= 8;
            }
        }
        /// A Huffman code, most significant bit first.
        fn code(&mut self, c: u64, n: u32) {
            for i in (0..n).rev() {
                self.put((c >> i) & 1, 1);
            }
        }
    }
    let mut b = Bits {
        out: vec![0x78, 0x01],
        acc: 0,
        n: 0,
    };
    b.put(1, 1); // BFINAL
    b.put(1, 2); // fixed Huffman
    b.code(0b0011_0000, 8); // literal 0
    for _ in 0..n_runs {
        b.code(0b1100_0101, 8); // length 258 (code 285)
        b.code(0, 5); // distance 1
    }
    b.code(0, 7); // end of block
    if b.n > 0 {
        b.out.push(b.acc as u8);
    }
    let len = n_runs as u64 * 258 + 1;
    let adler = ((len % 65521) << 16) | 1;
    b.out.extend_from_slice(&(adler as u32).to_be_bytes());
    (b.out, len)
}

fn crc32(data: &[u8]) -> u32 {
    let mut c = 0xffff_ffffu32;
    for &x in data {
        c ^= x as u32;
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

#[test]
fn png_with_an_inflating_iccp_chunk_is_built_in_little_memory() {
    // A 64×64 PNG whose iCCP profile inflates to ~1.5 GB, built under a 768 MB
    // address-space limit: the profile must be skipped, not decompressed.
    let d = tempfile::tempdir().unwrap();
    let plain = d.path().join("plain.png");
    write_png8(&plain, 64, 64);
    let png = std::fs::read(&plain).unwrap();
    let (z, inflated) = zlib_zeros(6_000_000);
    assert!(inflated > 1_500_000_000);
    let mut data = b"icc\0\0".to_vec();
    data.extend_from_slice(&z);
    let mut chunk = (data.len() as u32).to_be_bytes().to_vec();
    let mut typed = b"iCCP".to_vec();
    typed.extend_from_slice(&data);
    chunk.extend_from_slice(&typed);
    chunk.extend_from_slice(&crc32(&typed).to_be_bytes());
    let mut bomb = png[..33].to_vec(); // signature + IHDR
    bomb.extend_from_slice(&chunk);
    bomb.extend_from_slice(&png[33..]);
    let src = d.path().join("iccp.png");
    std::fs::write(&src, &bomb).unwrap();
    let out = d.path().join("o");
    let o = Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 786432 && exec \"$0\" build -q --threads 1 -o \"$1\" \"$2\"")
        .arg(env!("CARGO_BIN_EXE_mapgen"))
        .arg(&out)
        .arg(&src)
        .env("MALLOC_ARENA_MAX", "1")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(out.join("manifest.json").is_file());
}

// ---- Issue 21 (docs/hardening.md, round 3) ----

fn sha(b: &[u8]) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(b)
        .iter()
        .map(|x| format!("{x:02x}"))
        .collect()
}

/// A one-map (height-normal) bundle in `format` written from a 1×1 field,
/// whose map file is then replaced by `craft(the file written)` = (the new
/// file, for KTX2 the level's stored bytes) claiming `w × h` (the manifest's
/// sizes and hashes updated).
fn crafted_bundle(
    dir: &Path,
    name: &str,
    format: mapgen::Format,
    (w, h): (u32, u32),
    craft: impl FnOnce(Vec<u8>) -> (Vec<u8>, Option<Vec<u8>>),
) -> std::path::PathBuf {
    let b = dir.join(name);
    let hf = mapgen::Heightfield::from_samples(1, 1, vec![0.5]).unwrap();
    let mut o = mapgen::BuildOptions::default();
    o.maps = vec![mapgen::MapKind::HeightNormal];
    o.format = format;
    o.ktx2_zstd = format.is_ktx2();
    o.mips = format.is_ktx2();
    mapgen::write_bundle(hf, &b, &o, &|_| {}).unwrap();
    let p = b.join("manifest.json");
    let mut m: serde_json::Value = serde_json::from_slice(&std::fs::read(&p).unwrap()).unwrap();
    m["width"] = w.into();
    m["height"] = h.into();
    let e = &mut m["maps"][0];
    let fp = b.join(e["file"].as_str().unwrap());
    let (file, level0) = craft(std::fs::read(&fp).unwrap());
    let (file, level0) = (&file[..], level0.as_deref());
    std::fs::write(&fp, file).unwrap();
    e["bytes"] = file.len().into();
    e["sha256"] = sha(file).into();
    if let Some(l) = e
        .get_mut("levels")
        .and_then(|l| l.as_array_mut())
        .and_then(|l| l.first_mut())
    {
        let d = level0.unwrap_or(file);
        l["bytes"] = d.len().into();
        l["sha256"] = sha(d).into();
        l["width"] = w.into();
        l["height"] = h.into();
    }
    std::fs::write(&p, serde_json::to_vec_pretty(&m).unwrap()).unwrap();
    b
}

/// `mapgen info B` under a 1 GiB address-space limit.
fn info_in_1g(b: &Path, extra: &[&str]) -> Output {
    Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 1048576 && exec \"$0\" info \"$@\"")
        .arg(env!("CARGO_BIN_EXE_mapgen"))
        .arg(b)
        .args(extra)
        .env("MALLOC_ARENA_MAX", "1")
        .output()
        .unwrap()
}

/// Two small files that decode to gigabytes: a 64 KiB height-normal KTX2 of
/// 16384² (Zstandard RLE blocks of zeros: 2 GiB of samples, 4 GiB as f32)
/// and a 16384² RGBA16 PNG with a short IDAT (1.3 MB). Refused from the manifest with
/// one line naming it and `--max-bytes`, under a 1 GiB address-space limit
/// (before: "memory allocation of 4294967296 bytes failed", abort).
#[test]
fn info_refuses_bundles_that_decode_to_gigabytes_in_little_memory() {
    let d = tempfile::tempdir().unwrap();
    let n = 16384u32;
    // Zstandard frame: no content size, 128 KiB window, RLE blocks of 0.
    let mut frame = vec![0x28, 0xB5, 0x2F, 0xFD, 0x00, 0x38];
    let mut left = n as u64 * n as u64 * 8;
    while left > 0 {
        let size = left.min(128 << 10);
        left -= size;
        let hdr = ((size as u32) << 3) | 2 | u32::from(left == 0);
        frame.extend(&hdr.to_le_bytes()[..3]);
        frame.push(0);
    }
    let kb = crafted_bundle(d.path(), "ktx2", mapgen::Format::Ktx2, (n, n), |mut k| {
        let off = u64::from_le_bytes(k[80..88].try_into().unwrap()) as usize;
        k.truncate(off);
        k.extend_from_slice(&frame);
        k[20..24].copy_from_slice(&n.to_le_bytes());
        k[24..28].copy_from_slice(&n.to_le_bytes());
        k[88..96].copy_from_slice(&(frame.len() as u64).to_le_bytes());
        k[96..104].copy_from_slice(&(n as u64 * n as u64 * 8).to_le_bytes());
        (k, Some(frame.clone()))
    });
    // PNG: signature, IHDR 16384² RGBA 16-bit, an IDAT of 2 MB of zeros, IEND.
    let chunk = |t: &[u8], data: &[u8]| {
        let mut typed = t.to_vec();
        typed.extend_from_slice(data);
        let mut c = (data.len() as u32).to_be_bytes().to_vec();
        c.extend_from_slice(&typed);
        c.extend_from_slice(&crc32(&typed).to_be_bytes());
        c
    };
    let mut ihdr = n.to_be_bytes().to_vec();
    ihdr.extend(n.to_be_bytes());
    ihdr.extend([16, 6, 0, 0, 0]);
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    png.extend(chunk(b"IHDR", &ihdr));
    png.extend(chunk(b"IDAT", &zlib_zeros(800_000).0));
    png.extend(chunk(b"IEND", b""));
    let pb = crafted_bundle(d.path(), "png", mapgen::Format::Png16, (n, n), |_| {
        (png, None)
    });
    for b in [&kb, &pb] {
        let o = info_in_1g(b, &[]);
        fails_with(&o, 1, "raise --max-bytes");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains("manifest.json"), "{err}");
    }
    // An honest bundle passes in the same limit; `--max-bytes` below its
    // estimate refuses it.
    let ok = bundle(d.path());
    let o = info_in_1g(&ok, &[]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    fails_with(
        &info_in_1g(&ok, &["--max-bytes", "1K"]),
        1,
        "raise --max-bytes",
    );
}

/// Runs mapgen with `args` under GNU time and returns its exit code, peak
/// resident set (bytes) and stderr. Not `wait4` on our own child: a child
/// spawned (vfork + exec) from this large, multi-threaded test process starts
/// with this process's high-water mark in its `ru_maxrss`; GNU time forks
/// from its own small image.
fn peak_rss(args: &[std::ffi::OsString], dir: &Path) -> (i32, u64, String) {
    let time = Path::new("/usr/bin/time");
    assert!(
        time.is_file(),
        "this test measures peak RSS with GNU time at /usr/bin/time"
    );
    let rss = dir.join(format!("rss-{}", std::process::id()));
    let o = Command::new(time)
        .arg("-f")
        .arg("%M")
        .arg("-o")
        .arg(&rss)
        .arg(env!("CARGO_BIN_EXE_mapgen"))
        .args(args)
        .output()
        .unwrap();
    let kib: u64 = std::fs::read_to_string(&rss)
        .unwrap()
        .lines()
        .last()
        .and_then(|l| l.trim().parse().ok())
        .expect("GNU time's %M");
    let err = String::from_utf8_lossy(&o.stderr)
        .lines()
        .filter(|l| !l.starts_with("Command exited with non-zero status"))
        .collect::<Vec<_>>()
        .join("\n");
    (o.status.code().unwrap_or(-1), kib * 1024, err)
}

/// A `w × h` RGBA 16-bit PNG of a smooth field (the input shape of the
/// issue's 4096² case).
fn write_png_rgba16(path: &Path, w: u32, h: u32) {
    let mut data = Vec::with_capacity((w * h * 8) as usize);
    for j in 0..h {
        for i in 0..w {
            let v =
                (32768.0 + 20000.0 * ((i as f32) * 0.05).sin() * ((j as f32) * 0.03).cos()) as u16;
            for c in [v, v / 2, v / 3, 65535] {
                data.extend(c.to_be_bytes());
            }
        }
    }
    let f = std::fs::File::create(path).unwrap();
    let mut e = png::Encoder::new(f, w, h);
    e.set_color(png::ColorType::Rgba);
    e.set_depth(png::BitDepth::Sixteen);
    e.write_header().unwrap().write_image_data(&data).unwrap();
}

/// `--max-bytes` counts every map, level and encoder buffer the options ask
/// for: over a matrix of options on a 512² RGBA16 PNG the build's peak RSS
/// (above the same build's on a 1×1 input) stays within the estimate
/// (`mapgen::build_bytes_needed` plus the decoder's 8 bytes per pixel), a
/// budget one byte below it is refused before decoding, and one at it builds.
/// (Before: `--max-bytes 770M --format exr32 --mips` with all five maps on
/// 4096² was accepted and peaked at 1.87 GB.)
#[test]
fn max_bytes_bounds_the_peak_of_a_build() {
    let d = tempfile::tempdir().unwrap();
    let n = 512u32;
    let (big, tiny) = (d.path().join("big.png"), d.path().join("tiny.png"));
    write_png_rgba16(&big, n, n);
    write_png_rgba16(&tiny, 1, 1);
    let all = "height-normal,dilation,erosion,maxmip,cone";
    let matrix: [(&str, &[&str]); 6] = [
        ("exr32", &["--format", "exr32", "--mips", "--maps", all]),
        (
            "ktx2-f32 zstd",
            &["--format", "ktx2-f32", "--ktx2-zstd", "--maps", all],
        ),
        ("png16", &[]),
        ("tiff32 mips", &["--format", "tiff32", "--mips"]),
        (
            "ktx2 hn,cone",
            &["--format", "ktx2", "--maps", "height-normal,cone"],
        ),
        (
            "exr16 zones",
            &["--format", "exr16", "--maps", "dilation,erosion"],
        ),
    ];
    for (name, args) in matrix {
        let run = |input: &Path, out: &str, max: Option<u64>| {
            let mut a: Vec<std::ffi::OsString> = ["build", "-q", "--threads", "2"]
                .iter()
                .chain(args)
                .map(|s| s.into())
                .collect();
            if let Some(m) = max {
                a.push("--max-bytes".into());
                a.push(m.to_string().into());
            }
            a.push("-o".into());
            a.push(d.path().join(out).into());
            a.push(input.into());
            peak_rss(&a, d.path())
        };
        // The estimate the build checks, from its own error one byte below.
        let (code, _, err) = run(&big, "probe", Some(1 << 20));
        assert_eq!(code, 1, "{name}: {err}");
        let mib: u64 = err
            .split(" needs ")
            .nth(1)
            .and_then(|s| s.split(' ').next())
            .and_then(|s| s.parse().ok())
            .unwrap_or_else(|| panic!("{name}: {err}"));
        let (c0, base, e0) = run(&tiny, &format!("t-{name}"), None);
        assert_eq!(c0, 0, "{e0}");
        let (c1, peak, e1) = run(&big, &format!("b-{name}"), None);
        assert_eq!(c1, 0, "{e1}");
        let used = peak.saturating_sub(base);
        eprintln!(
            "{name}: peak {} MiB above a 1x1 build's {} MiB; estimate {mib} MiB",
            used >> 20,
            base >> 20
        );
        assert!(
            used <= mib << 20,
            "{name}: {used} bytes used, estimate {mib} MiB"
        );
        // A budget just below the estimate is refused; at it, built.
        let (c2, _, e2) = run(&big, &format!("lo-{name}"), Some((mib - 1) << 20));
        assert_eq!(c2, 1, "{name}: {e2}");
        assert!(e2.contains("raise --max-bytes"), "{e2}");
        let (c3, _, e3) = run(&big, &format!("hi-{name}"), Some((mib + 1) << 20));
        assert_eq!(c3, 0, "{name}: {e3}");
    }
}

/// Issue 21 §12, "a test measures peak RSS against the estimate over the
/// option matrix": on a 1024² RGBA16 PNG (where the estimate, tens to
/// hundreds of MiB, dominates the process's few MiB of fixed overhead),
/// every case's whole-process peak RSS (one fresh child per case, measured
/// by GNU time: a `wait4` of a child spawned from this test process reports
/// at least this process's own peak, since Linux carries the spawning
/// process's high-water mark into the child's `ru_maxrss` across `exec`, so
/// cases would mix with whatever the tests beside it hold) is at most the
/// estimate `mapgen build --max-bytes` checks (read from its
/// refusal at `--max-bytes 4M`, above the input file's size). Prints the table docs/hardening.md quotes.
#[test]
fn peak_rss_stays_within_the_build_estimate_over_the_option_matrix() {
    // GNU time measures the peak; scripts/test-full installs it (package
    // `time`) and, with SAFEZONE_REQUIRE_GPU=1 (the full suite), its absence
    // fails instead of skipping.
    if !Path::new("/usr/bin/time").is_file() {
        assert!(
            std::env::var("SAFEZONE_REQUIRE_GPU").as_deref() != Ok("1"),
            "the full suite measures peak RSS with GNU time at /usr/bin/time (package `time`)"
        );
        eprintln!("skipped: no GNU time at /usr/bin/time (package `time`)");
        return;
    }
    let d = tempfile::tempdir().unwrap();
    let n = 1024u32;
    let input = d.path().join("in1024.png");
    write_png_rgba16(&input, n, n);
    let all = "height-normal,dilation,erosion,maxmip,cone";
    // Cone maps cost about 9 s each at this size on two contended cores:
    // two cases carry them (the exr32 set, and the one that found
    // the missing fixed overhead); the others cover formats and levels.
    let matrix: &[(&str, &[&str])] = &[
        ("png16 (default maps)", &[]),
        ("png16 --mips", &["--mips"]),
        (
            "exr16 dilation,erosion",
            &["--format", "exr16", "--maps", "dilation,erosion"],
        ),
        ("tiff32 --mips", &["--format", "tiff32", "--mips"]),
        ("ktx2 --mips", &["--format", "ktx2", "--mips"]),
        (
            "ktx2-f32 zstd --mips hn,dil,ero,maxmip",
            &[
                "--format",
                "ktx2-f32",
                "--ktx2-zstd",
                "--mips",
                "--maps",
                "height-normal,dilation,erosion,maxmip",
            ],
        ),
        (
            "exr32 --mips all five",
            &["--format", "exr32", "--mips", "--maps", all],
        ),
        (
            "ktx2-f16 --mips hn,cone",
            &[
                "--format",
                "ktx2-f16",
                "--mips",
                "--maps",
                "height-normal,cone",
            ],
        ),
    ];
    let mut table = Vec::new();
    let mut over = Vec::new();
    for (k, (name, args)) in matrix.iter().enumerate() {
        let run = |max: Option<&str>, out: &str| {
            let mut a: Vec<std::ffi::OsString> = ["build", "-q", "--threads", "2"]
                .iter()
                .chain(args.iter())
                .map(|s| s.into())
                .collect();
            if let Some(m) = max {
                a.push("--max-bytes".into());
                a.push(m.into());
            }
            a.push("-o".into());
            a.push(d.path().join(out).into());
            a.push(input.clone().into());
            peak_rss(&a, d.path())
        };
        let (code, _, err) = run(Some("4M"), &format!("probe{k}"));
        assert_eq!(code, 1, "{name}: {err}");
        let mib: u64 = err
            .split(" needs ")
            .nth(1)
            .and_then(|s| s.split(' ').next())
            .and_then(|s| s.parse().ok())
            .unwrap_or_else(|| panic!("{name}: no estimate in {err}"));
        let started = std::time::Instant::now();
        let (code, peak, err) = run(None, &format!("b{k}"));
        assert_eq!(code, 0, "{name}: {err}");
        let secs = started.elapsed().as_secs_f64();
        let _ = std::fs::remove_dir_all(d.path().join(format!("b{k}")));
        let peak_mib = peak as f64 / (1u64 << 20) as f64;
        let line = format!(
            "| {name} | {mib} | {peak_mib:.1} | {:.2} | {secs:.1} s |",
            peak_mib / mib as f64
        );
        eprintln!("{line}");
        table.push(line);
        if peak > mib << 20 {
            over.push(format!(
                "{name}: peak {peak_mib:.1} MiB > estimate {mib} MiB"
            ));
        }
    }
    eprintln!("| case (1024² RGBA16 PNG, --threads 2) | estimate MiB | peak RSS MiB | peak/estimate | time |");
    for l in &table {
        eprintln!("{l}");
    }
    assert!(over.is_empty(), "peak RSS above the estimate: {over:?}");
}

/// A failed build: exit 1, `error: …` with `want` on the first line, then
/// the count of failed inputs.
fn build_fails_with(o: &Output, want: &str) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 2, "{err}");
    assert!(
        lines[0].starts_with("error: ") && lines[0].contains(want),
        "expected `{want}` in: {err}"
    );
    assert_eq!(lines[1], "1 of 1 inputs failed", "{err}");
}

/// An OpenEXR header (no offset table, no data) declaring `w × h` with
/// `n` half channels, uncompressed scan lines: a file of a few hundred bytes.
fn exr_header_only(w: i32, h: i32, n: usize) -> Vec<u8> {
    let mut v = vec![0x76, 0x2f, 0x31, 0x01, 2, 0, 0, 0];
    let mut attr = |name: &str, ty: &str, data: &[u8]| {
        v.extend(name.as_bytes());
        v.push(0);
        v.extend(ty.as_bytes());
        v.push(0);
        v.extend((data.len() as i32).to_le_bytes());
        v.extend(data);
    };
    let mut ch = Vec::new();
    for c in 0..n {
        ch.extend(format!("C{c:02}").as_bytes());
        ch.push(0);
        ch.extend(1i32.to_le_bytes()); // half
        ch.extend([0, 0, 0, 0]); // pLinear, reserved
        ch.extend(1i32.to_le_bytes());
        ch.extend(1i32.to_le_bytes());
    }
    ch.push(0);
    attr("channels", "chlist", &ch);
    attr("compression", "compression", &[0]);
    let bx: Vec<u8> = [0, 0, w - 1, h - 1]
        .iter()
        .flat_map(|x: &i32| x.to_le_bytes())
        .collect();
    attr("dataWindow", "box2i", &bx);
    attr("displayWindow", "box2i", &bx);
    attr("lineOrder", "lineOrder", &[0]);
    attr("pixelAspectRatio", "float", &1f32.to_le_bytes());
    attr("screenWindowCenter", "v2f", &[0; 8]);
    attr("screenWindowWidth", "float", &1f32.to_le_bytes());
    v.push(0);
    v
}

/// Issue 21 §6: `--depth` outside the viewer's [1e-6, 10000]; an EXR header
/// of 4096² × 32 half channels in under 1 KB (1 GiB of channels) under a
/// 512 MiB address-space limit; control characters in file names.
#[test]
fn depths_the_viewer_refuses_tiny_exr_bombs_and_control_characters() {
    let d = tempfile::tempdir().unwrap();
    let src = d.path().join("a.png");
    write_png8(&src, 8, 8);
    for depth in ["3.4e38", "1e5", "1e-7", "10000.5"] {
        let o = mapgen()
            .args(["build", "-q", "--depth", depth, "-o"])
            .arg(d.path().join("x"))
            .arg(&src)
            .output()
            .unwrap();
        fails_with(&o, 2, "[1e-6, 10000]");
    }
    for depth in ["1e-6", "10000"] {
        let o = mapgen()
            .args(["build", "-q", "--depth", depth, "-o"])
            .arg(d.path().join(format!("ok{depth}")))
            .arg(&src)
            .output()
            .unwrap();
        assert_eq!(
            o.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    let exr = exr_header_only(4096, 4096, 32);
    assert!(exr.len() < 1024, "{}", exr.len());
    let e = d.path().join("bomb.exr");
    std::fs::write(&e, &exr).unwrap();
    let o = Command::new("sh")
        .arg("-c")
        // A budget that lets the header through: the chunk table refuses it.
        .arg(
            "ulimit -v 524288 && exec \"$0\" build -q --threads 1 --max-bytes 64G -o \"$1\" \"$2\"",
        )
        .arg(env!("CARGO_BIN_EXE_mapgen"))
        .arg(d.path().join("eo"))
        .arg(&e)
        .env("MALLOC_ARENA_MAX", "1")
        .output()
        .unwrap();
    build_fails_with(
        &o,
        "bomb.exr: invalid OpenEXR: the header declares 4096 chunks",
    );
    // A NUL byte in a manifest's file name, an escape sequence in an input's.
    let b = bundle(d.path());
    edit(
        &b,
        "\"file\": \"height_normal.png\"",
        "\"file\": \"height\\u0000normal.png\"",
    );
    let o = mapgen().arg("info").arg(&b).output().unwrap();
    assert!(!o.stderr.contains(&0), "raw NUL in: {:?}", o.stderr);
    fails_with(&o, 1, "height\\0normal.png");
    let o = mapgen()
        .args(["build", "-q", "-o"])
        .arg(d.path().join("y"))
        .arg(d.path().join("x\u{1b}[31mred.png"))
        .output()
        .unwrap();
    assert!(!o.stderr.contains(&0x1b), "raw ESC in: {:?}", o.stderr);
    build_fails_with(&o, "x\\u{1b}[31mred.png: cannot read input");
}
