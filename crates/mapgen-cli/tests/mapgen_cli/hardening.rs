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
    ] {
        let o = mapgen()
            .args(&args)
            .arg("-o")
            .arg(&out)
            .arg(&src)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: expected `{want}` in {err}");
        assert!(!out.exists());
    }
    for (args, want) in [
        (vec!["bench", "--size", "100000"], "--size 100000"),
        (vec!["bench", "--size", "0"], "--size 0"),
        (vec!["bench", "--threads", "100000"], "--threads"),
    ] {
        let o = mapgen().args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: expected `{want}` in {err}");
    }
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
