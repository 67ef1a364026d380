//! Issue 9 §6: fuzz-style tests of every decoder (PNG, TIFF, OpenEXR) and of the
//! bundle reader. Each test starts from small valid files it writes itself and
//! mutates them with proptest: bit flips at random offsets, truncation at random
//! lengths, header fields (PNG chunk lengths and IHDR fields, TIFF IFD entries,
//! EXR attribute sizes, windows, channel fields and offset-table entries)
//! overwritten with extreme values (0, 1, 2^31 − 1, 2^32 − 1, …), chunks or
//! attributes duplicated or removed; for bundles also manifest.json's values
//! (sizes, δ, radii, depth, kinds, file names such as `../x` or absolute paths,
//! huge `bytes`) and the map files (with `bytes`/`sha256` updated, so the
//! decoder is reached).
//!
//! The property: the reader returns `Err` with a one-line message naming the
//! file, or `Ok` with data that passes the invariants (sizes match, every value
//! finite, heights in [0, 1], zones ordered around the heights) — and never
//! panics (each case runs under `std::panic::catch_unwind`).
//!
//! Memory: each `#[test]` here re-executes its own test binary
//! (`std::env::current_exe()` with `--exact fuzz::NAME --nocapture`) with
//! `SAFEZONE_FUZZ_CHILD=1` under `sh -c 'ulimit -v …'` (an address-space limit of
//! 1 GiB, `MALLOC_ARENA_MAX=1`, 2 rayon threads), so an allocation bomb aborts
//! the child and fails the test instead of exhausting the machine. The child runs
//! the cases; the parent only checks that the child passed. Decoding uses a byte
//! budget of 16 MiB (`DecodeOptions::max_bytes`), far below the limit: a decoder
//! that honours its budget cannot reach it. The bundle reader has no option
//! (a map's decode is bounded by the manifest's size, at most 4 GiB), so its
//! seeds are small and the limit catches any allocation the manifest's numbers
//! would drive.
//!
//! Cases: 256 per test by default (the whole module takes a few seconds);
//! `SAFEZONE_FUZZ_CASES=N` runs N. proptest's failure persistence keeps failing
//! seeds in `crates/mapgen/tests/proptest-regressions/fuzz.txt` (committed).

use std::io::Cursor;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::process::Command;

use mapgen::{
    read_bundle, verify_bundle, write_bundle, write_map, BuildOptions, DecodeOptions, Fill, Format,
    Heightfield, MapImage, MapKind, Samples,
};
use proptest::prelude::*;
use proptest::test_runner::{Config, FileFailurePersistence, TestCaseError, TestRunner};
use serde_json::{json, Value};

/// Set in the re-executed child, which then runs the cases.
const CHILD_ENV: &str = "SAFEZONE_FUZZ_CHILD";
/// Number of cases per test (default [`DEFAULT_CASES`]).
const CASES_ENV: &str = "SAFEZONE_FUZZ_CASES";
const DEFAULT_CASES: u32 = 256;
/// Address-space limit of the child, KiB (1 GiB).
const AS_LIMIT_KIB: u64 = 1 << 20;
/// Decoder byte budget in the child.
const BUDGET: u64 = 16 << 20;

fn cases() -> u32 {
    match std::env::var(CASES_ENV) {
        Ok(s) => s
            .parse()
            .unwrap_or_else(|_| panic!("{CASES_ENV}={s} is not a count")),
        Err(_) => DEFAULT_CASES,
    }
}

/// In the child: runs `body`. Otherwise re-executes this test (`name`, its path in
/// the test binary) under the address-space limit and checks it passed.
fn in_child(name: &str, body: fn()) {
    if std::env::var_os(CHILD_ENV).is_some() {
        body();
        return;
    }
    let out = child(name);
    let so = String::from_utf8_lossy(&out.stdout);
    let se = String::from_utf8_lossy(&out.stderr);
    let tail = |s: &str| s[s.len().saturating_sub(6000)..].to_string();
    assert!(
        out.status.success() && so.contains("1 passed"),
        "child `{name}` under ulimit -v {AS_LIMIT_KIB} failed ({:?})\nstdout:\n{}\nstderr:\n{}",
        out.status,
        tail(&so),
        tail(&se)
    );
}

/// Runs test `name` of this binary in a child under the address-space limit.
fn child(name: &str) -> std::process::Output {
    let exe = std::env::current_exe().unwrap();
    Command::new("sh")
        .arg("-c")
        .arg(format!("ulimit -v {AS_LIMIT_KIB} && exec \"$0\" \"$@\""))
        .arg(&exe)
        .args(["--exact", name, "--nocapture", "--test-threads", "1"])
        .env(CHILD_ENV, "1")
        .env("MALLOC_ARENA_MAX", "1")
        .env("RAYON_NUM_THREADS", "2")
        .output()
        .unwrap()
}

/// The harness itself: a child that allocates 2 GiB dies under the limit (so an
/// allocation bomb in a decoder fails its test instead of the machine).
#[test]
fn the_address_space_limit_stops_an_allocation_bomb() {
    if std::env::var_os(CHILD_ENV).is_some() {
        let v = vec![1u8; 2 << 30];
        std::hint::black_box(&v);
        return;
    }
    let out = child("fuzz::the_address_space_limit_stops_an_allocation_bomb");
    let se = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{se}");
    assert!(
        se.contains("memory allocation of 2147483648 bytes failed"),
        "{se}"
    );
}

fn runner() -> TestRunner {
    TestRunner::new(Config {
        cases: cases(),
        failure_persistence: Some(Box::new(FileFailurePersistence::SourceParallel(
            "proptest-regressions",
        ))),
        source_file: Some(file!()),
        ..Config::default()
    })
}

/// Outcomes of a run: `accepted`, or an error with its digits and the
/// directory removed (`x.png: invalid PNG: …`), and how often each occurred.
#[derive(Default)]
struct Tally(std::cell::RefCell<std::collections::BTreeMap<String, usize>>);

impl Tally {
    fn add(&self, outcome: &str, dir: &str) {
        let s: String = outcome
            .replace(dir, "")
            .chars()
            .filter(|c| !c.is_ascii_digit())
            .take(70)
            .collect();
        *self.0.borrow_mut().entry(s).or_default() += 1;
    }

    /// Prints the outcomes (the child's stdout) and checks that the mutations
    /// both reached an accepted file and a refusal: a run whose every case is
    /// refused (or accepted) exercises nothing.
    fn report(&self, what: &str) {
        let t = self.0.borrow();
        let total: usize = t.values().sum();
        println!("{what}: {total} cases, {} outcomes", t.len());
        let mut v: Vec<_> = t.iter().collect();
        v.sort_by(|a, b| b.1.cmp(a.1));
        for (k, n) in v.iter().take(25) {
            println!("  {n:6}  {k}");
        }
        if total >= 100 {
            let ok = t.get("accepted").copied().unwrap_or(0);
            assert!(ok > 0 && ok < total, "{what}: {ok} of {total} accepted");
        }
    }
}

/// Runs `f` catching a panic as a test failure naming `what`.
fn no_panic<T>(what: &str, f: impl FnOnce() -> T) -> Result<T, TestCaseError> {
    catch_unwind(AssertUnwindSafe(f)).map_err(|p| {
        let msg = p
            .downcast_ref::<String>()
            .cloned()
            .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_default();
        TestCaseError::fail(format!("{what} panicked: {msg}"))
    })
}

// ---------------------------------------------------------------------------
// Seeds

/// A field of `w × h` pseudo-random values in [0, 1].
fn noise(w: usize, h: usize, c: usize, seed: u32) -> Vec<f32> {
    let mut s = seed | 1;
    (0..w * h * c)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 17;
            s ^= s << 5;
            (s >> 8) as f32 / (1u32 << 24) as f32
        })
        .collect()
}

fn map_bytes(format: Format, w: usize, h: usize, c: usize, seed: u32) -> Vec<u8> {
    let v = noise(w, h, c, seed);
    let samples = match format {
        Format::Png8 | Format::Tiff8 => Samples::U8(v.iter().map(|x| (x * 255.0) as u8).collect()),
        Format::Png16 | Format::Tiff16 => {
            Samples::U16(v.iter().map(|x| (x * 65535.0) as u16).collect())
        }
        Format::Exr16 => Samples::F16(v.iter().map(|&x| half::f16::from_f32(x)).collect()),
        _ => Samples::F32(v),
    };
    let img = MapImage {
        width: w,
        height: h,
        channels: c,
        samples,
    };
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join(format!("seed.{}", format.extension()));
    write_map(&p, format, &img).unwrap();
    std::fs::read(p).unwrap()
}

fn png_seeds() -> Vec<Vec<u8>> {
    let mut v = vec![
        map_bytes(Format::Png8, 9, 7, 1, 1),
        map_bytes(Format::Png8, 6, 5, 3, 2),
        map_bytes(Format::Png8, 5, 4, 4, 3),
        map_bytes(Format::Png16, 9, 7, 1, 4),
        map_bytes(Format::Png16, 6, 5, 2, 5),
        map_bytes(Format::Png16, 5, 4, 4, 6),
    ];
    // Palette, 4-bit gray and 8-bit RGB, through the png crate.
    let enc = |w: u32, h: u32, ct, depth, data: &[u8], palette: Option<Vec<u8>>| {
        let mut out = Vec::new();
        let mut e = png::Encoder::new(&mut out, w, h);
        e.set_color(ct);
        e.set_depth(depth);
        if let Some(p) = palette {
            e.set_palette(p);
        }
        e.write_header().unwrap().write_image_data(data).unwrap();
        out
    };
    let idx: Vec<u8> = (0..8 * 6).map(|k| (k % 3) as u8).collect();
    v.push(enc(
        8,
        6,
        png::ColorType::Indexed,
        png::BitDepth::Eight,
        &idx,
        Some(vec![0, 0, 0, 128, 128, 128, 255, 255, 255]),
    ));
    let g4: Vec<u8> = (0..4 * 6).map(|k| (k * 37) as u8).collect();
    v.push(enc(
        8,
        6,
        png::ColorType::Grayscale,
        png::BitDepth::Four,
        &g4,
        None,
    ));
    let rgb: Vec<u8> = (0..9 * 7 * 3).map(|k| (k * 11) as u8).collect();
    v.push(enc(
        9,
        7,
        png::ColorType::Rgb,
        png::BitDepth::Eight,
        &rgb,
        None,
    ));
    v
}

fn tiff_seeds() -> Vec<Vec<u8>> {
    use tiff::encoder::{colortype as ct, TiffEncoder};
    let mut v = vec![
        map_bytes(Format::Tiff8, 9, 7, 1, 1),
        map_bytes(Format::Tiff8, 5, 4, 4, 2),
        map_bytes(Format::Tiff16, 9, 7, 1, 3),
        map_bytes(Format::Tiff16, 6, 5, 3, 4),
        map_bytes(Format::Tiff32, 9, 7, 1, 5),
        map_bytes(Format::Tiff32, 5, 4, 2, 6),
    ];
    // Uncompressed (the encoder's default), one image each.
    let (w, h) = (7u32, 5u32);
    let n = (w * h) as usize;
    let mut c = Cursor::new(Vec::new());
    let g8: Vec<u8> = (0..n).map(|k| (k * 7) as u8).collect();
    TiffEncoder::new(&mut c)
        .unwrap()
        .write_image::<ct::Gray8>(w, h, &g8)
        .unwrap();
    v.push(c.into_inner());
    let mut c = Cursor::new(Vec::new());
    let r16: Vec<u16> = (0..n * 3).map(|k| (k * 999) as u16).collect();
    TiffEncoder::new(&mut c)
        .unwrap()
        .write_image::<ct::RGB16>(w, h, &r16)
        .unwrap();
    v.push(c.into_inner());
    let mut c = Cursor::new(Vec::new());
    let f32s = noise(w as usize, h as usize, 1, 9);
    TiffEncoder::new(&mut c)
        .unwrap()
        .write_image::<ct::Gray32Float>(w, h, &f32s)
        .unwrap();
    v.push(c.into_inner());
    v
}

fn exr_bytes(
    w: usize,
    h: usize,
    names: &[&str],
    half: bool,
    compression: exr::compression::Compression,
    tiles: bool,
) -> Vec<u8> {
    use exr::prelude::*;
    let list: SmallVec<[AnyChannel<FlatSamples>; 4]> = names
        .iter()
        .enumerate()
        .map(|(c, n)| {
            let v = noise(w, h, 1, c as u32 + 11);
            let data = if half {
                FlatSamples::F16(v.iter().map(|&x| f16::from_f32(x)).collect())
            } else {
                FlatSamples::F32(v)
            };
            AnyChannel::new(*n, data)
        })
        .collect();
    let blocks = if tiles {
        Blocks::Tiles(Vec2(4, 4))
    } else {
        Blocks::ScanLines
    };
    let encoding = exr::image::Encoding {
        compression,
        blocks,
        line_order: LineOrder::Increasing,
    };
    let layer = Layer::new(
        (w, h),
        LayerAttributes::default(),
        encoding,
        AnyChannels::sort(list),
    );
    let mut c = Cursor::new(Vec::new());
    Image::from_layer(layer)
        .write()
        .non_parallel()
        .to_buffered(&mut c)
        .unwrap();
    c.into_inner()
}

fn exr_seeds() -> Vec<Vec<u8>> {
    use exr::compression::Compression as C;
    vec![
        map_bytes(Format::Exr16, 9, 7, 1, 1),
        map_bytes(Format::Exr32, 6, 5, 4, 2),
        exr_bytes(9, 7, &["Y"], false, C::Uncompressed, false),
        exr_bytes(6, 5, &["R", "G", "B"], true, C::ZIP1, false),
        exr_bytes(20, 18, &["R", "G", "B", "A"], true, C::ZIP16, false),
        exr_bytes(8, 8, &["Z", "height"], false, C::PIZ, false),
        exr_bytes(9, 7, &["R", "G"], true, C::RLE, true),
    ]
}

// ---------------------------------------------------------------------------
// Structure of the seeds: header fields and chunks the mutations aim at

/// A header field: offset, width in bytes, big-endian.
#[derive(Debug, Clone, Copy)]
struct Field {
    at: usize,
    len: usize,
    be: bool,
}

/// Where a seed's fields and chunks lie.
#[derive(Debug, Clone, Default)]
struct Layout {
    fields: Vec<Field>,
    /// Byte ranges that can be duplicated or removed (PNG chunks, EXR attributes).
    chunks: Vec<(usize, usize)>,
}

fn u32_at(b: &[u8], at: usize, be: bool) -> Option<u32> {
    let s: [u8; 4] = b.get(at..at + 4)?.try_into().ok()?;
    Some(if be {
        u32::from_be_bytes(s)
    } else {
        u32::from_le_bytes(s)
    })
}

fn png_layout(b: &[u8]) -> Layout {
    let mut l = Layout::default();
    let mut at = 8;
    while let Some(len) = u32_at(b, at, true) {
        let end = at + 12 + len as usize;
        l.fields.push(Field {
            at,
            len: 4,
            be: true,
        });
        if b.get(at + 4..at + 8) == Some(b"IHDR") {
            let d = at + 8;
            l.fields.push(Field {
                at: d,
                len: 4,
                be: true,
            }); // width
            l.fields.push(Field {
                at: d + 4,
                len: 4,
                be: true,
            }); // height
            for k in 8..13 {
                // depth, colour type, compression, filter, interlace
                l.fields.push(Field {
                    at: d + k,
                    len: 1,
                    be: true,
                });
            }
        }
        l.chunks.push((at, end.min(b.len())));
        if end > b.len() {
            break;
        }
        at = end;
    }
    l
}

fn tiff_layout(b: &[u8]) -> Layout {
    let mut l = Layout::default();
    let be = b.starts_with(b"MM");
    l.fields.push(Field { at: 4, len: 4, be });
    let Some(ifd) = u32_at(b, 4, be) else {
        return l;
    };
    let ifd = ifd as usize;
    l.fields.push(Field {
        at: ifd,
        len: 2,
        be,
    });
    let Some(n) = b.get(ifd..ifd + 2).map(|s| {
        if be {
            u16::from_be_bytes([s[0], s[1]])
        } else {
            u16::from_le_bytes([s[0], s[1]])
        }
    }) else {
        return l;
    };
    for k in 0..n as usize {
        let e = ifd + 2 + 12 * k;
        l.fields.push(Field { at: e, len: 2, be }); // tag
        l.fields.push(Field {
            at: e + 2,
            len: 2,
            be,
        }); // type
        l.fields.push(Field {
            at: e + 4,
            len: 4,
            be,
        }); // count
        l.fields.push(Field {
            at: e + 8,
            len: 4,
            be,
        }); // value or offset
        l.fields.push(Field {
            at: e + 8,
            len: 2,
            be,
        }); // a SHORT value
            // Out-of-line arrays (strip offsets and byte counts, bits per sample):
            // their first words.
        if let (Some(count), Some(off)) = (u32_at(b, e + 4, be), u32_at(b, e + 8, be)) {
            if count > 1 && (off as usize) < b.len() {
                for j in 0..count.min(4) as usize {
                    l.fields.push(Field {
                        at: off as usize + 4 * j,
                        len: 4,
                        be,
                    });
                }
            }
        }
    }
    l.fields.push(Field {
        at: ifd + 2 + 12 * n as usize,
        len: 4,
        be,
    }); // next IFD
    l
}

fn exr_layout(b: &[u8]) -> Layout {
    let mut l = Layout::default();
    l.fields.push(Field {
        at: 4,
        len: 4,
        be: false,
    }); // version and flags
    let cstr = |at: usize| -> Option<(String, usize)> {
        let end = at + b.get(at..)?.iter().position(|&c| c == 0)?;
        Some((String::from_utf8_lossy(&b[at..end]).into_owned(), end + 1))
    };
    let mut at = 8;
    let mut chunks = 0usize;
    loop {
        let Some((name, next)) = cstr(at) else {
            return l;
        };
        if name.is_empty() {
            at = next;
            break;
        }
        let Some((ty, next)) = cstr(next) else {
            return l;
        };
        let Some(size) = u32_at(b, next, false) else {
            return l;
        };
        let value = next + 4;
        let end = value + size as usize;
        l.fields.push(Field {
            at: next,
            len: 4,
            be: false,
        });
        match ty.as_str() {
            "chlist" => {
                let mut c = value;
                while let Some((cn, after)) = cstr(c) {
                    if cn.is_empty() || after + 16 > end {
                        break;
                    }
                    l.fields.push(Field {
                        at: after,
                        len: 4,
                        be: false,
                    }); // pixel type
                    l.fields.push(Field {
                        at: after + 4,
                        len: 1,
                        be: false,
                    }); // pLinear
                    l.fields.push(Field {
                        at: after + 8,
                        len: 4,
                        be: false,
                    }); // x sampling
                    l.fields.push(Field {
                        at: after + 12,
                        len: 4,
                        be: false,
                    }); // y sampling
                    c = after + 16;
                }
            }
            _ => {
                for j in 0..(size as usize / 4).min(8) {
                    l.fields.push(Field {
                        at: value + 4 * j,
                        len: 4,
                        be: false,
                    });
                }
                if size % 4 != 0 {
                    l.fields.push(Field {
                        at: value,
                        len: 1,
                        be: false,
                    });
                }
            }
        }
        if name == "dataWindow" {
            // ymin, ymax → number of scan-line blocks (an upper bound for tiles).
            if let (Some(y0), Some(y1)) =
                (u32_at(b, value + 4, false), u32_at(b, value + 12, false))
            {
                chunks = (y1 as i32 - y0 as i32 + 1).max(0) as usize;
            }
        }
        l.chunks.push((at, end.min(b.len())));
        at = end;
    }
    // The offset table: u64 per chunk.
    for j in 0..chunks.min(32) {
        if at + 8 * j + 8 <= b.len() {
            l.fields.push(Field {
                at: at + 8 * j,
                len: 8,
                be: false,
            });
            l.fields.push(Field {
                at: at + 8 * j,
                len: 4,
                be: false,
            });
        }
    }
    l
}

/// KTX2 (the shape mapgen writes, `mapgen::ktx2`'s module docs): every
/// header word (vkFormat … levelCount, supercompressionScheme, the section
/// index), every level index entry's byteOffset, byteLength and
/// uncompressedByteLength (u64), every word of the DFD and each KVD entry's
/// length word; chunks are the DFD, each KVD entry and each level's data.
fn ktx2_layout(b: &[u8]) -> Layout {
    let mut l = Layout::default();
    let le = |at: usize, len: usize| Field { at, len, be: false };
    for at in (12..64).step_by(4) {
        l.fields.push(le(at, 4));
    }
    l.fields.push(le(64, 8));
    l.fields.push(le(72, 8));
    let levels = u32_at(b, 40, false).unwrap_or(0).max(1) as usize;
    for k in 0..levels {
        let at = 80 + 24 * k;
        if at + 24 > b.len() {
            break;
        }
        for f in 0..3 {
            l.fields.push(le(at + 8 * f, 8));
        }
        let off = u64::from_le_bytes(b[at..at + 8].try_into().unwrap()) as usize;
        let len = u64::from_le_bytes(b[at + 8..at + 16].try_into().unwrap()) as usize;
        if off < b.len() && len > 0 {
            l.chunks.push((off, off.saturating_add(len).min(b.len())));
        }
    }
    let (dfd, dfd_len) = (
        u32_at(b, 48, false).unwrap_or(0) as usize,
        u32_at(b, 52, false).unwrap_or(0) as usize,
    );
    if dfd.saturating_add(dfd_len) <= b.len() {
        for at in (dfd..dfd + dfd_len).step_by(4) {
            l.fields.push(le(at, 4));
        }
        l.chunks.push((dfd, dfd + dfd_len));
    }
    let (kvd, kvd_len) = (
        u32_at(b, 56, false).unwrap_or(0) as usize,
        u32_at(b, 60, false).unwrap_or(0) as usize,
    );
    let mut at = kvd;
    while at + 4 <= kvd.saturating_add(kvd_len).min(b.len()) {
        let n = u32_at(b, at, false).unwrap() as usize;
        l.fields.push(le(at, 4));
        let end = (at + 4 + n).next_multiple_of(4).min(b.len());
        l.chunks.push((at, end));
        if n == 0 {
            break;
        }
        at = end;
    }
    l
}

fn layout(b: &[u8]) -> Layout {
    if b.starts_with(&mapgen::ktx2::IDENTIFIER) {
        ktx2_layout(b)
    } else if b.starts_with(b"\x89PNG") {
        png_layout(b)
    } else if b.starts_with(b"II") || b.starts_with(b"MM") {
        tiff_layout(b)
    } else {
        exr_layout(b)
    }
}

// ---------------------------------------------------------------------------
// Mutations

/// Values a header field is overwritten with (truncated to its width).
const EXTREMES: [u64; 14] = [
    0,
    1,
    2,
    3,
    0x7f,
    0xff,
    0xffff,
    0x8000,
    (1 << 31) - 1,
    1 << 31,
    (1 << 32) - 1,
    1 << 32,
    i64::MAX as u64,
    u64::MAX,
];

#[derive(Debug, Clone)]
enum Mutation {
    /// Flip bit `bit` of the byte at `at % len`.
    Flip { at: usize, bit: u8 },
    /// Keep the first `at % (len + 1)` bytes.
    Truncate { at: usize },
    /// Overwrite field `field % fields` with `EXTREMES[value]` or a random value.
    Field {
        field: usize,
        value: usize,
        random: u64,
    },
    /// Overwrite `bytes` at `at % len`.
    Bytes { at: usize, bytes: Vec<u8> },
    /// Duplicate chunk `chunk % chunks` in place.
    DupChunk { chunk: usize },
    /// Remove chunk `chunk % chunks`.
    DropChunk { chunk: usize },
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        3 => (any::<usize>(), 0u8..8).prop_map(|(at, bit)| Mutation::Flip { at, bit }),
        2 => any::<usize>().prop_map(|at| Mutation::Truncate { at }),
        5 => (any::<usize>(), 0..EXTREMES.len() + 1, any::<u64>())
            .prop_map(|(field, value, random)| Mutation::Field { field, value, random }),
        1 => (any::<usize>(), proptest::collection::vec(any::<u8>(), 1..9))
            .prop_map(|(at, bytes)| Mutation::Bytes { at, bytes }),
        1 => any::<usize>().prop_map(|chunk| Mutation::DupChunk { chunk }),
        1 => any::<usize>().prop_map(|chunk| Mutation::DropChunk { chunk }),
    ]
}

/// A case: which seed, 1 to 3 mutations, whether to fix PNG CRCs afterwards (so
/// mutated fields reach the decoder instead of failing the CRC check).
fn case() -> impl Strategy<Value = (usize, Vec<Mutation>, bool)> {
    (
        any::<usize>(),
        proptest::collection::vec(mutation(), 1..4),
        any::<bool>(),
    )
}

/// Applies `m` to `b`, whose layout (from the unmutated seed) is `l`.
fn apply(b: &mut Vec<u8>, l: &Layout, m: &Mutation) {
    match m {
        Mutation::Flip { at, bit } => {
            if !b.is_empty() {
                let n = b.len();
                b[at % n] ^= 1 << bit;
            }
        }
        Mutation::Truncate { at } => {
            let n = b.len();
            b.truncate(at % (n + 1));
        }
        Mutation::Field {
            field,
            value,
            random,
        } => {
            if l.fields.is_empty() {
                return;
            }
            let f = l.fields[field % l.fields.len()];
            let v = EXTREMES.get(*value).copied().unwrap_or(*random);
            let bytes = if f.be {
                v.to_be_bytes()[8 - f.len..].to_vec()
            } else {
                v.to_le_bytes()[..f.len].to_vec()
            };
            if let Some(s) = b.get_mut(f.at..f.at + f.len) {
                s.copy_from_slice(&bytes);
            }
        }
        Mutation::Bytes { at, bytes } => {
            if !b.is_empty() {
                let at = at % b.len();
                let end = (at + bytes.len()).min(b.len());
                b[at..end].copy_from_slice(&bytes[..end - at]);
            }
        }
        Mutation::DupChunk { chunk } | Mutation::DropChunk { chunk } => {
            if l.chunks.is_empty() {
                return;
            }
            let (s, e) = l.chunks[chunk % l.chunks.len()];
            if e > b.len() || s >= e {
                return;
            }
            if matches!(m, Mutation::DupChunk { .. }) {
                let c = b[s..e].to_vec();
                b.splice(e..e, c);
            } else {
                b.drain(s..e);
            }
        }
    }
}

/// Recomputes the CRC of every whole PNG chunk.
fn fix_png_crcs(b: &mut [u8]) {
    if !b.starts_with(b"\x89PNG") {
        return;
    }
    let mut at = 8;
    while let Some(len) = u32_at(b, at, true) {
        let end = at + 12 + len as usize;
        if end > b.len() {
            return;
        }
        let crc = crc32(&b[at + 4..end - 4]);
        b[end - 4..end].copy_from_slice(&crc.to_be_bytes());
        at = end;
    }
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

fn mutate(seeds: &[(Vec<u8>, Layout)], pick: usize, ms: &[Mutation], fix: bool) -> Vec<u8> {
    let (seed, l) = &seeds[pick % seeds.len()];
    let mut b = seed.clone();
    for m in ms {
        apply(&mut b, l, m);
    }
    if fix {
        fix_png_crcs(&mut b);
    }
    b
}

// ---------------------------------------------------------------------------
// Decoders

/// A message is one line and names `file`.
fn clear_error(e: &mapgen::MapgenError, file: &str) -> Result<(), TestCaseError> {
    let s = e.to_string();
    prop_assert!(!s.contains('\n'), "multi-line error: {s:?}");
    prop_assert!(s.contains(file), "error does not name {file}: {s}");
    Ok(())
}

fn heightfield_ok(hf: &Heightfield) -> Result<(), TestCaseError> {
    let (w, h) = (hf.width(), hf.height());
    prop_assert!(w > 0 && h > 0);
    prop_assert_eq!(hf.heights().len(), w * h);
    prop_assert!(
        hf.heights()
            .iter()
            .all(|v| v.is_finite() && (0.0..=1.0).contains(v)),
        "height outside [0, 1]"
    );
    let s = hf.source().expect("a decoded file records its source");
    prop_assert_eq!((s.width as usize, s.height as usize), (w, h));
    Ok(())
}

/// Every valid seed decodes (so the mutations start from something the decoder
/// accepts), then mutated copies are decoded `cases()` times.
fn fuzz_decoder(ext: &str, seeds: Vec<Vec<u8>>) {
    let dir = tempfile::tempdir().unwrap();
    let file = format!("case.{ext}");
    let path = dir.path().join(&file);
    let mut opts = DecodeOptions::default();
    opts.max_bytes = BUDGET;
    opts.fill = Some(Fill::Min);
    let seeds: Vec<(Vec<u8>, Layout)> = seeds
        .into_iter()
        .map(|b| {
            let l = layout(&b);
            assert!(!l.fields.is_empty(), "no fields found in a {ext} seed");
            (b, l)
        })
        .collect();
    for (b, _) in &seeds {
        std::fs::write(&path, b).unwrap();
        let hf = Heightfield::from_file(&path, &opts).expect("a valid seed decodes");
        assert!(hf.width() > 0);
    }
    let tally = Tally::default();
    let dir_s = format!("{}/", dir.path().display());
    runner()
        .run(&case(), |(pick, ms, fix)| {
            let b = mutate(&seeds, pick, &ms, fix);
            std::fs::write(&path, &b).unwrap();
            match no_panic("Heightfield::from_file", || {
                Heightfield::from_file(&path, &opts)
            })? {
                Ok(hf) => {
                    tally.add("accepted", "");
                    heightfield_ok(&hf)
                }
                Err(e) => {
                    tally.add(&e.to_string(), &dir_s);
                    clear_error(&e, &file)
                }
            }
        })
        .unwrap();
    tally.report(ext);
}

fn png_cases() {
    fuzz_decoder("png", png_seeds());
}

fn tiff_cases() {
    fuzz_decoder("tiff", tiff_seeds());
}

fn exr_cases() {
    fuzz_decoder("exr", exr_seeds());
}

#[test]
fn png_decoder() {
    in_child("fuzz::png_decoder", png_cases);
}

#[test]
fn tiff_decoder() {
    in_child("fuzz::tiff_decoder", tiff_cases);
}

#[test]
fn exr_decoder() {
    in_child("fuzz::exr_decoder", exr_cases);
}

// ---------------------------------------------------------------------------
// The bundle reader

/// Small bundles: the default png16 one, a clamped tiff32 one with 2 δ, an exr16
/// one, and a png8 dilation-only one.
fn bundle_seeds(root: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let variants: [(Format, &[MapKind], &[f64], mapgen::Border); 4] = [
        (
            Format::Png16,
            &[MapKind::HeightNormal, MapKind::Dilation, MapKind::Erosion],
            &mapgen::DEFAULT_DELTAS,
            mapgen::Border::Wrap,
        ),
        (
            Format::Tiff32,
            &[MapKind::HeightNormal, MapKind::Dilation, MapKind::Erosion],
            &[0.125, 0.25],
            mapgen::Border::Clamp,
        ),
        (
            Format::Exr16,
            &[MapKind::HeightNormal, MapKind::Erosion],
            &[0.0625],
            mapgen::Border::Wrap,
        ),
        (
            Format::Png8,
            &[MapKind::Dilation],
            &[0.0625, 0.5],
            mapgen::Border::Clamp,
        ),
    ];
    for (k, (format, maps, deltas, border)) in variants.into_iter().enumerate() {
        let (w, h) = (12 + k, 10);
        let hf = Heightfield::from_samples(w, h, noise(w, h, 1, k as u32 + 1)).unwrap();
        let mut o = BuildOptions::default();
        o.format = format;
        o.maps = maps.to_vec();
        o.deltas = deltas.to_vec();
        o.border = border;
        let dir = root.join(format!("seed{k}"));
        write_bundle(hf, &dir, &o, &|_| {}).unwrap();
        read_bundle(&dir).expect("a valid seed bundle reads");
        out.push(dir);
    }
    out
}

/// Replacement values for manifest fields.
fn json_values() -> Vec<Value> {
    vec![
        json!(0),
        json!(-1),
        json!(1),
        json!(2),
        json!(0.5),
        json!(-0.0),
        json!(1e-300),
        json!(1e308),
        json!(-1e308),
        json!(2147483647),
        json!(4294967295u64),
        json!(4294967296u64),
        json!(u64::MAX),
        json!(i64::MIN),
        json!(""),
        json!("../x"),
        json!("/etc/passwd"),
        json!("."),
        json!(".."),
        json!("manifest.json"),
        json!("height_normal.png"),
        json!("dilation.png"),
        json!("erosion.png"),
        json!("dilation.tiff"),
        json!("png8"),
        json!("exr32"),
        json!("tiff16"),
        json!("unorm8"),
        json!("f16"),
        json!("dilation"),
        json!("erosion"),
        json!("height-normal"),
        json!("clamp"),
        json!("x".repeat(300)),
        json!(null),
        json!(true),
        json!([]),
        json!({}),
        json!([1, 2]),
        json!([4294967295u64, 0]),
    ]
}

/// Pointers (RFC 6901) to every node of `v`.
fn pointers(v: &Value, at: String, out: &mut Vec<String>) {
    match v {
        Value::Object(m) => {
            for (k, c) in m {
                pointers(c, format!("{at}/{k}"), out);
            }
        }
        Value::Array(a) => {
            for (i, c) in a.iter().enumerate() {
                pointers(c, format!("{at}/{i}"), out);
            }
        }
        _ => {}
    }
    out.push(at);
}

#[derive(Debug, Clone)]
enum BundleMutation {
    /// Set manifest node `node` to `json_values()[value]`; with `same_type`,
    /// to a value of the node's own JSON type where one is listed (a number for
    /// a number, a string for a string), so that it passes the schema and
    /// reaches the checks behind it.
    Set {
        node: usize,
        value: usize,
        same_type: bool,
    },
    /// Remove manifest node `node` (an object key or array element).
    Remove { node: usize },
    /// Duplicate array element or copy one node over another.
    Copy { from: usize, to: usize },
    /// Byte-level mutation of manifest.json's text.
    Text(Mutation),
    /// Mutate map file `map`; with `rehash`, update its `bytes` and `sha256`.
    Map {
        map: usize,
        ms: Vec<Mutation>,
        fix: bool,
        rehash: bool,
    },
    /// A structural edit of a KTX2 map file's level index (`Ktx2Edit`), its
    /// `bytes` and `sha256` updated.
    Ktx2 { map: usize, edit: Ktx2Edit },
}

/// Level-index edits a field overwrite rarely makes: entries copied over or
/// swapped with others (overlapping, out-of-order or shared level ranges), a
/// level's byteLength and uncompressedByteLength exchanged or set equal, the
/// levelCount moved by one, a level's bytes replaced by another's.
#[derive(Debug, Clone)]
enum Ktx2Edit {
    CopyEntry { from: usize, to: usize },
    SwapEntries { a: usize, b: usize },
    LengthIsUncompressed { level: usize },
    UncompressedIsLength { level: usize },
    LevelCount { up: bool },
    CopyData { from: usize, to: usize },
}

fn ktx2_edit() -> impl Strategy<Value = Ktx2Edit> {
    prop_oneof![
        (any::<usize>(), any::<usize>()).prop_map(|(from, to)| Ktx2Edit::CopyEntry { from, to }),
        (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Ktx2Edit::SwapEntries { a, b }),
        any::<usize>().prop_map(|level| Ktx2Edit::LengthIsUncompressed { level }),
        any::<usize>().prop_map(|level| Ktx2Edit::UncompressedIsLength { level }),
        any::<bool>().prop_map(|up| Ktx2Edit::LevelCount { up }),
        (any::<usize>(), any::<usize>()).prop_map(|(from, to)| Ktx2Edit::CopyData { from, to }),
    ]
}

/// Applies `e` to KTX2 bytes `b` (nothing where the index is unreadable).
fn apply_ktx2(b: &mut [u8], e: &Ktx2Edit) {
    let Some(levels) = u32_at(b, 40, false).map(|n| n.clamp(1, 16) as usize) else {
        return;
    };
    if b.len() < 80 + 24 * levels {
        return;
    }
    let entry = |k: usize| 80 + 24 * (k % levels);
    let get = |b: &[u8], at: usize| u64::from_le_bytes(b[at..at + 8].try_into().unwrap());
    let set = |b: &mut [u8], at: usize, v: u64| b[at..at + 8].copy_from_slice(&v.to_le_bytes());
    match *e {
        Ktx2Edit::CopyEntry { from, to } => {
            let (f, t) = (entry(from), entry(to));
            b.copy_within(f..f + 24, t);
        }
        Ktx2Edit::SwapEntries { a, b: c } => {
            let (x, y) = (entry(a), entry(c));
            let tmp: Vec<u8> = b[x..x + 24].to_vec();
            b.copy_within(y..y + 24, x);
            b[y..y + 24].copy_from_slice(&tmp);
        }
        Ktx2Edit::LengthIsUncompressed { level } => {
            let at = entry(level);
            let u = get(b, at + 16);
            set(b, at + 8, u);
        }
        Ktx2Edit::UncompressedIsLength { level } => {
            let at = entry(level);
            let l = get(b, at + 8);
            set(b, at + 16, l);
        }
        Ktx2Edit::LevelCount { up } => {
            let n = levels as u32;
            let n = if up { n + 1 } else { n.saturating_sub(1) };
            b[40..44].copy_from_slice(&n.to_le_bytes());
        }
        Ktx2Edit::CopyData { from, to } => {
            let (f, t) = (entry(from), entry(to));
            let (fo, fl) = (get(b, f) as usize, get(b, f + 8) as usize);
            let (to_, tl) = (get(b, t) as usize, get(b, t + 8) as usize);
            let n = fl.min(tl);
            if fo.saturating_add(n) <= b.len() && to_.saturating_add(n) <= b.len() {
                b.copy_within(fo..fo + n, to_);
            }
        }
    }
}

fn bundle_mutation() -> impl Strategy<Value = BundleMutation> {
    prop_oneof![
        6 => (any::<usize>(), any::<usize>(), proptest::bool::weighted(0.8))
            .prop_map(|(node, value, same_type)| BundleMutation::Set { node, value, same_type }),
        1 => any::<usize>().prop_map(|node| BundleMutation::Remove { node }),
        1 => (any::<usize>(), any::<usize>())
            .prop_map(|(from, to)| BundleMutation::Copy { from, to }),
        1 => mutation().prop_map(BundleMutation::Text),
        4 => (
            any::<usize>(),
            proptest::collection::vec(mutation(), 1..3),
            any::<bool>(),
            proptest::bool::weighted(0.8)
        )
            .prop_map(|(map, ms, fix, rehash)| BundleMutation::Map { map, ms, fix, rehash }),
    ]
}

fn sha256_hex(b: &[u8]) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(b)
        .iter()
        .map(|x| format!("{x:02x}"))
        .collect()
}

/// Applies `m` to the bundle in `dir` (manifest text `text`, kept in sync).
fn apply_bundle(dir: &Path, text: &mut Vec<u8>, m: &BundleMutation) {
    let Ok(mut v) = serde_json::from_slice::<Value>(text) else {
        if let BundleMutation::Text(t) = m {
            apply(text, &Layout::default(), t);
        }
        return;
    };
    let mut ptrs = Vec::new();
    pointers(&v, String::new(), &mut ptrs);
    let ptr = |k: usize| ptrs[k % ptrs.len()].clone();
    match m {
        BundleMutation::Set {
            node,
            value,
            same_type,
        } => {
            let all = json_values();
            if let Some(n) = v.pointer_mut(&ptr(*node)) {
                let kind = std::mem::discriminant(n);
                let same: Vec<&Value> = all
                    .iter()
                    .filter(|c| std::mem::discriminant(*c) == kind)
                    .collect();
                *n = if *same_type && !same.is_empty() {
                    same[value % same.len()].clone()
                } else {
                    all[value % all.len()].clone()
                };
            }
        }
        BundleMutation::Remove { node } => {
            let p = ptr(*node);
            if let Some((parent, key)) = p.rsplit_once('/') {
                match v.pointer_mut(parent) {
                    Some(Value::Object(o)) => {
                        o.remove(key);
                    }
                    Some(Value::Array(a)) => {
                        if let Ok(i) = key.parse::<usize>() {
                            if i < a.len() {
                                a.remove(i);
                            }
                        }
                    }
                    _ => {}
                }
            }
        }
        BundleMutation::Copy { from, to } => {
            let src = v.pointer(&ptr(*from)).cloned();
            let dst = ptr(*to);
            if let Some(src) = src {
                match v.pointer_mut(&dst) {
                    Some(Value::Array(a)) => a.push(src), // duplicate into an array
                    Some(n) => *n = src,
                    None => {}
                }
            }
        }
        BundleMutation::Text(t) => {
            apply(text, &Layout::default(), t);
            return;
        }
        BundleMutation::Map {
            map,
            ms,
            fix,
            rehash,
        } => {
            let Some(Value::Array(maps)) = v.get_mut("maps") else {
                return;
            };
            if maps.is_empty() {
                return;
            }
            let n = maps.len();
            let e = &mut maps[map % n];
            let Some(file) = e.get("file").and_then(|f| f.as_str()).map(str::to_owned) else {
                return;
            };
            if file.contains('/') || file.is_empty() || file.starts_with('.') {
                return;
            }
            let p = dir.join(&file);
            let Ok(orig) = std::fs::read(&p) else { return };
            let l = layout(&orig);
            let seeds = [(orig, l)];
            let b = mutate(&seeds, 0, ms, *fix);
            std::fs::write(&p, &b).unwrap();
            if *rehash {
                e["bytes"] = json!(b.len());
                e["sha256"] = json!(sha256_hex(&b));
            }
        }
        BundleMutation::Ktx2 { map, edit } => {
            let Some(Value::Array(maps)) = v.get_mut("maps") else {
                return;
            };
            if maps.is_empty() {
                return;
            }
            let n = maps.len();
            let e = &mut maps[map % n];
            let Some(file) = e.get("file").and_then(|f| f.as_str()).map(str::to_owned) else {
                return;
            };
            if file.contains('/') || file.is_empty() || file.starts_with('.') {
                return;
            }
            let p = dir.join(&file);
            let Ok(mut b) = std::fs::read(&p) else { return };
            apply_ktx2(&mut b, edit);
            std::fs::write(&p, &b).unwrap();
            e["bytes"] = json!(b.len());
            e["sha256"] = json!(sha256_hex(&b));
        }
    }
    *text = serde_json::to_vec_pretty(&v).unwrap();
}

fn copy_dir(from: &Path, to: &Path) {
    let _ = std::fs::remove_dir_all(to);
    std::fs::create_dir(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
    }
}

/// What an accepted bundle must satisfy.
fn bundle_ok(b: &mapgen::Bundle) -> Result<(), TestCaseError> {
    let m = &b.manifest;
    prop_assert_eq!(
        (b.maps.width, b.maps.height),
        (m.width as usize, m.height as usize)
    );
    let n = b.maps.width * b.maps.height;
    prop_assert!(b.maps.depth.is_finite() && b.maps.depth > 0.0);
    if let Some(hs) = &b.maps.heights {
        prop_assert_eq!(hs.len(), n);
        prop_assert!(hs.iter().all(|h| h.is_finite() && (0.0..=1.0).contains(h)));
    }
    if let Some(ns) = &b.maps.normals {
        prop_assert_eq!(ns.len(), n);
        prop_assert!(ns.iter().flatten().all(|x| x.is_finite()));
    }
    for (z, up) in [(&b.maps.dilation, true), (&b.maps.erosion, false)] {
        let Some(z) = z else { continue };
        prop_assert_eq!((z.width, z.height), (b.maps.width, b.maps.height));
        prop_assert_eq!(z.texels.len(), n);
        let c = z.channels();
        prop_assert!((1..=4).contains(&c));
        prop_assert!(z.deltas_f64.iter().all(|d| *d > 0.0 && *d <= 1.0));
        for (k, t) in z.texels.iter().enumerate() {
            prop_assert!(t[..c].iter().all(|x| x.is_finite()), "texel {k}");
            if let Some(hs) = &b.maps.heights {
                let ordered = t[..c]
                    .iter()
                    .all(|&x| if up { x >= hs[k] } else { x <= hs[k] });
                prop_assert!(ordered, "texel {k} not ordered around its height");
            }
        }
    }
    Ok(())
}

fn bundle_cases() {
    let root = tempfile::tempdir().unwrap();
    let seeds = bundle_seeds(root.path());
    let work = root.path().join("case");
    let work_s = work.display().to_string();
    let tally = Tally::default();
    runner()
        .run(
            &(
                any::<usize>(),
                proptest::collection::vec(bundle_mutation(), 1..4),
            ),
            |(pick, ms)| {
                copy_dir(&seeds[pick % seeds.len()], &work);
                let mp = work.join("manifest.json");
                let mut text = std::fs::read(&mp).unwrap();
                for m in &ms {
                    apply_bundle(&work, &mut text, m);
                }
                std::fs::write(&mp, &text).unwrap();
                let r = no_panic("read_bundle", || read_bundle(&work))?;
                let v = no_panic("verify_bundle", || verify_bundle(&work))?;
                match r {
                    Ok(b) => {
                        tally.add("accepted", "");
                        prop_assert!(v.is_ok(), "verify_bundle refused what read_bundle read");
                        bundle_ok(&b)
                    }
                    Err(e) => {
                        let s = e.to_string();
                        tally.add(&s, &format!("{work_s}/"));
                        prop_assert!(!s.contains('\n'), "multi-line error: {s:?}");
                        prop_assert!(s.starts_with(&work_s), "error names no bundle file: {s}");
                        let vs = v.err().map(|e| e.to_string());
                        prop_assert_eq!(vs.as_deref(), Some(s.as_str()));
                        Ok(())
                    }
                }
            },
        )
        .unwrap();
    tally.report("bundle");
}

#[test]
fn bundle_reader() {
    in_child("fuzz::bundle_reader", bundle_cases);
}

/// Multi-level KTX2 bundles (`--mips`): unorm8 with Zstandard and all three
/// zone/height maps, f32 uncompressed with maxmip and cone, unorm16 with
/// Zstandard and maxmip, f16 uncompressed with wrap borders.
fn ktx2_bundle_seeds(root: &Path) -> Vec<PathBuf> {
    use MapKind::*;
    let variants: [(Format, &[MapKind], bool, mapgen::Border); 4] = [
        (
            Format::Ktx2Unorm8,
            &[HeightNormal, Dilation, Erosion],
            true,
            mapgen::Border::Clamp,
        ),
        (
            Format::Ktx2F32,
            &[HeightNormal, Dilation, MaxMip, Cone],
            false,
            mapgen::Border::Clamp,
        ),
        (
            Format::Ktx2,
            &[HeightNormal, Erosion, MaxMip],
            true,
            mapgen::Border::Wrap,
        ),
        (
            Format::Ktx2F16,
            &[HeightNormal, Dilation, Erosion, Cone],
            false,
            mapgen::Border::Wrap,
        ),
    ];
    let mut out = Vec::new();
    for (k, (format, maps, zstd, border)) in variants.into_iter().enumerate() {
        let (w, h) = (9 + k, 7);
        let hf = Heightfield::from_samples(w, h, noise(w, h, 1, k as u32 + 11)).unwrap();
        let mut o = BuildOptions::default();
        o.format = format;
        o.maps = maps.to_vec();
        o.deltas = vec![0.125, 0.5];
        o.border = border;
        o.mips = true;
        o.ktx2_zstd = zstd;
        let dir = root.join(format!("kseed{k}"));
        write_bundle(hf, &dir, &o, &|_| {}).unwrap();
        let b = read_bundle(&dir).expect("a valid KTX2 seed bundle reads");
        assert!(!b.maps.mips.is_empty(), "a KTX2 seed has mip levels");
        out.push(dir);
    }
    out
}

/// Mutations of a KTX2 bundle: mostly of its map files (header, level index,
/// DFD and KVD fields, level data; rehashed so the KTX2 reader is reached),
/// level-index edits, and manifest values (its `levels` included).
fn ktx2_bundle_mutation() -> impl Strategy<Value = BundleMutation> {
    prop_oneof![
        6 => (
            any::<usize>(),
            proptest::collection::vec(mutation(), 1..3),
            proptest::bool::weighted(0.9)
        )
            .prop_map(|(map, ms, rehash)| BundleMutation::Map { map, ms, fix: false, rehash }),
        3 => (any::<usize>(), ktx2_edit()).prop_map(|(map, edit)| BundleMutation::Ktx2 { map, edit }),
        2 => (any::<usize>(), any::<usize>(), proptest::bool::weighted(0.8))
            .prop_map(|(node, value, same_type)| BundleMutation::Set { node, value, same_type }),
    ]
}

/// Cases of [`ktx2_bundle_reader`]: at least 2000 (`SAFEZONE_FUZZ_CASES`
/// raises it).
fn ktx2_bundle_cases() {
    // In memory where there is a tmpfs: each case copies a bundle.
    let shm = Path::new("/dev/shm");
    let root = if shm.is_dir() {
        tempfile::tempdir_in(shm).unwrap()
    } else {
        tempfile::tempdir().unwrap()
    };
    let seeds = ktx2_bundle_seeds(root.path());
    let work = root.path().join("case");
    let work_s = work.display().to_string();
    let tally = Tally::default();
    let mut config = runner().config().clone();
    config.cases = cases().max(2000);
    let mut runner = TestRunner::new_with_rng(
        config,
        proptest::test_runner::TestRng::from_seed(
            proptest::test_runner::RngAlgorithm::ChaCha,
            &[21; 32],
        ),
    );
    runner
        .run(
            &(
                any::<usize>(),
                proptest::collection::vec(ktx2_bundle_mutation(), 1..4),
            ),
            |(pick, ms)| {
                copy_dir(&seeds[pick % seeds.len()], &work);
                let mp = work.join("manifest.json");
                let mut text = std::fs::read(&mp).unwrap();
                for m in &ms {
                    apply_bundle(&work, &mut text, m);
                }
                std::fs::write(&mp, &text).unwrap();
                let r = no_panic("read_bundle", || read_bundle(&work))?;
                let v = no_panic("verify_bundle", || verify_bundle(&work))?;
                match r {
                    Ok(b) => {
                        tally.add("accepted", "");
                        prop_assert!(v.is_ok(), "verify_bundle refused what read_bundle read");
                        bundle_ok(&b)
                    }
                    Err(e) => {
                        let s = e.to_string();
                        tally.add(&s, &format!("{work_s}/"));
                        prop_assert!(!s.contains('\n'), "multi-line error: {s:?}");
                        prop_assert!(s.starts_with(&work_s), "error names no bundle file: {s}");
                        let vs = v.err().map(|e| e.to_string());
                        prop_assert_eq!(vs.as_deref(), Some(s.as_str()));
                        Ok(())
                    }
                }
            },
        )
        .unwrap();
    tally.report("ktx2 bundle");
}

/// Issue 21: seeded, deterministic mutations of multi-level KTX2 bundles
/// read through the bundle reader (2000 cases by default, in a child under
/// the address-space limit).
#[test]
fn ktx2_bundle_reader() {
    in_child("fuzz::ktx2_bundle_reader", ktx2_bundle_cases);
}

// ---------------------------------------------------------------------------
// Defects the fuzzing found, kept as plain regression tests

/// Offset of the first IFD entry with `tag` in a little-endian classic TIFF.
fn tiff_entry(b: &[u8], tag: u16) -> usize {
    let ifd = u32_at(b, 4, false).unwrap() as usize;
    let n = u16::from_le_bytes([b[ifd], b[ifd + 1]]) as usize;
    (0..n)
        .map(|k| ifd + 2 + 12 * k)
        .find(|&e| u16::from_le_bytes([b[e], b[e + 1]]) == tag)
        .unwrap_or_else(|| panic!("no tag {tag}"))
}

/// A SampleFormat entry with a count of 0 made tiff 0.10 index an empty list
/// (panic, `index out of bounds: the len is 0`); tiff 0.11 refuses it.
#[test]
fn tiff_with_an_empty_sample_format_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("empty-format.tiff");
    let mut b = map_bytes(Format::Tiff32, 9, 7, 1, 5);
    let e = tiff_entry(&b, 339); // SampleFormat
    b[e + 4..e + 8].copy_from_slice(&0u32.to_le_bytes());
    std::fs::write(&p, &b).unwrap();
    let r = catch_unwind(|| Heightfield::from_file(&p, &DecodeOptions::default()));
    let e = r.expect("no panic").expect_err("refused");
    let s = e.to_string();
    assert!(
        s.starts_with(&p.display().to_string()) && s.contains("TIFF"),
        "{s}"
    );
    assert!(!s.contains('\n'), "{s}");
}

/// A float map may hold any value; NaN passed every ordering check, and a
/// bundle without zone maps had no check on its heights at all.
#[test]
fn bundle_map_samples_outside_zero_one_are_refused() {
    let d = tempfile::tempdir().unwrap();
    for (name, texel, channel, value, want) in [
        (
            "nan_height",
            1,
            3,
            f32::NAN,
            "texel (1, 0) channel 3 is NaN",
        ),
        ("big_height", 5, 3, 1.5, "texel (5, 0) channel 3 is 1.5"),
        (
            "neg_normal",
            12,
            0,
            -0.25,
            "texel (0, 1) channel 0 is -0.25",
        ),
        (
            "inf_normal",
            13,
            2,
            f32::INFINITY,
            "texel (1, 1) channel 2 is inf",
        ),
    ] {
        let b = d.path().join(name);
        let hf = Heightfield::from_samples(12, 10, noise(12, 10, 1, 3)).unwrap();
        let mut o = BuildOptions::default();
        o.format = Format::Tiff32;
        o.maps = vec![MapKind::HeightNormal];
        write_bundle(hf, &b, &o, &|_| {}).unwrap();
        read_bundle(&b).expect("the unedited bundle reads");
        // Rewrite the map with one sample changed, and its size and hash.
        let p = b.join("height_normal.tiff");
        let mut s: Vec<f32> = read_bundle(&b)
            .unwrap()
            .maps
            .normals
            .unwrap()
            .iter()
            .zip(read_bundle(&b).unwrap().maps.heights.unwrap())
            .flat_map(|(n, h)| {
                [
                    (n[0] + 1.0) / 2.0,
                    (n[1] + 1.0) / 2.0,
                    (n[2] + 1.0) / 2.0,
                    h,
                ]
            })
            .collect();
        s[4 * texel + channel] = value;
        let img = MapImage {
            width: 12,
            height: 10,
            channels: 4,
            samples: Samples::F32(s),
        };
        write_map(&p, Format::Tiff32, &img).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        let mp = b.join("manifest.json");
        let mut m: Value = serde_json::from_slice(&std::fs::read(&mp).unwrap()).unwrap();
        m["maps"][0]["bytes"] = json!(bytes.len());
        m["maps"][0]["sha256"] = json!(sha256_hex(&bytes));
        std::fs::write(&mp, serde_json::to_vec_pretty(&m).unwrap()).unwrap();
        for e in [read_bundle(&b).unwrap_err(), verify_bundle(&b).unwrap_err()] {
            let e = e.to_string();
            assert!(e.starts_with(&p.display().to_string()), "{e}");
            assert!(e.contains(want), "{name}: expected `{want}` in {e}");
        }
    }
}
