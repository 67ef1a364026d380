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
