//! Issue 21 §5: albedo and roughness files follow the heightmap reader's
//! rules — regular files only (a FIFO is refused, not waited on), the memory
//! budget checked from the header before decoding, ancillary chunks that
//! inflate (iCCP) skipped.

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use view::Material;

use view::low_level::shade::MATERIAL_BYTES_PER_TEXEL;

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

fn chunk(kind: &[u8; 4], data: &[u8]) -> Vec<u8> {
    let mut out = (data.len() as u32).to_be_bytes().to_vec();
    let mut typed = kind.to_vec();
    typed.extend_from_slice(data);
    out.extend_from_slice(&typed);
    out.extend_from_slice(&crc32(&typed).to_be_bytes());
    out
}

fn write_rgb8(path: &Path, w: u32, h: u32) {
    let data: Vec<u8> = (0..w * h * 3).map(|k| (k * 37 % 251) as u8).collect();
    let f = std::fs::File::create(path).unwrap();
    let mut e = png::Encoder::new(f, w, h);
    e.set_color(png::ColorType::Rgb);
    e.set_depth(png::BitDepth::Eight);
    e.write_header().unwrap().write_image_data(&data).unwrap();
}

/// A zlib stream of `n_runs` × 258 + 1 zeros (fixed Huffman, distance 1).
fn zlib_zeros(n_runs: usize) -> Vec<u8> {
    let mut out = vec![0x78u8, 0x01];
    let (mut acc, mut n) = (0u64, 0u32);
    let mut put = |out: &mut Vec<u8>, v: u64, bits: u32| {
        acc |= v << n;
        n += bits;
        while n >= 8 {
            out.push(acc as u8);
            acc >>= 8;
            n -= 8;
        }
    };
    let code =
        |out: &mut Vec<u8>, put: &mut dyn FnMut(&mut Vec<u8>, u64, u32), c: u64, bits: u32| {
            for i in (0..bits).rev() {
                put(out, (c >> i) & 1, 1);
            }
        };
    put(&mut out, 1, 1);
    put(&mut out, 1, 2);
    code(&mut out, &mut put, 0b0011_0000, 8);
    for _ in 0..n_runs {
        code(&mut out, &mut put, 0b1100_0101, 8);
        code(&mut out, &mut put, 0, 5);
    }
    code(&mut out, &mut put, 0, 7);
    put(&mut out, 0, 7); // flush
    let len = n_runs as u64 * 258 + 1;
    let adler = ((len % 65521) << 16) | 1;
    out.extend_from_slice(&(adler as u32).to_be_bytes());
    out
}

/// A PNG header claiming `w × h` RGBA16 with a short IDAT.
fn header_only(path: &Path, w: u32, h: u32) {
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = w.to_be_bytes().to_vec();
    ihdr.extend_from_slice(&h.to_be_bytes());
    ihdr.extend_from_slice(&[16, 6, 0, 0, 0]);
    out.extend(chunk(b"IHDR", &ihdr));
    out.extend(chunk(b"IDAT", &zlib_zeros(1000)));
    out.extend(chunk(b"IEND", &[]));
    std::fs::write(path, out).unwrap();
}

fn in_thread<T: Send + 'static>(what: &str, f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(Duration::from_secs(30))
        .unwrap_or_else(|_| panic!("{what}: no answer in 30 s (hangs)"))
}

#[test]
fn a_fifo_albedo_or_roughness_is_refused_not_waited_on() {
    let tmp = tempfile::tempdir().unwrap();
    let fifo = tmp.path().join("fifo.png");
    assert!(Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    let good = tmp.path().join("a.png");
    write_rgb8(&good, 8, 8);
    let (f1, f2, g2) = (fifo.clone(), fifo.clone(), good.clone());
    let e = in_thread("FIFO albedo", move || Material::from_png(&f1, None))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("fifo.png") && e.contains("FIFO") && !e.contains('\n'),
        "{e}"
    );
    let e = in_thread("FIFO roughness", move || Material::from_png(&g2, Some(&f2)))
        .unwrap_err()
        .to_string();
    assert!(e.contains("fifo.png") && e.contains("FIFO"), "{e}");
    let e = Material::from_png(tmp.path(), None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("directory"), "{e}");
}

fn budget_body() {
    let tmp = tempfile::tempdir().unwrap();
    // 16384² RGBA16 claimed by a 4 KB file: 6 GiB before the first texel.
    let big = tmp.path().join("big.png");
    header_only(&big, 16384, 16384);
    let e = Material::from_png(&big, None).unwrap_err().to_string();
    assert!(
        e.contains("big.png") && e.contains("budget") && e.contains("16384x16384"),
        "{e}"
    );
    // The same as a roughness map of a small albedo: refused by size first.
    let a = tmp.path().join("a.png");
    write_rgb8(&a, 64, 64);
    let e = Material::from_png(&a, Some(&big)).unwrap_err().to_string();
    assert!(e.contains("big.png"), "{e}");
    // Exactly at the budget / one byte below (64² RGB8: 16 B kept + 3 decoded per texel).
    let need = 64 * 64 * (MATERIAL_BYTES_PER_TEXEL + 3);
    Material::from_png_with(&a, None, need).unwrap();
    let e = Material::from_png_with(&a, None, need - 1)
        .unwrap_err()
        .to_string();
    assert!(e.contains("a.png") && e.contains("budget"), "{e}");
    // An iCCP inflating to 1.5 GB is skipped (the child runs under 1 GiB of address space).
    let png = std::fs::read(&a).unwrap();
    let mut data = b"icc\0\0".to_vec();
    data.extend_from_slice(&zlib_zeros(6_000_000));
    let mut bomb = png[..33].to_vec();
    bomb.extend(chunk(b"iCCP", &data));
    bomb.extend_from_slice(&png[33..]);
    let ic = tmp.path().join("iccp.png");
    std::fs::write(&ic, bomb).unwrap();
    let m = Material::from_png(&ic, Some(&ic)).unwrap();
    assert_eq!((m.width, m.height), (64, 64));
    println!("material budget: ok");
}

/// Re-executes the test binary under `ulimit -v` 1 GiB for `name`.
#[test]
fn material_images_are_budgeted_before_decoding() {
    if std::env::var_os("SAFEZONE_FUZZ_CHILD").is_some() {
        budget_body();
        return;
    }
    let name = "material_inputs::material_images_are_budgeted_before_decoding";
    let out = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "ulimit -v 1048576 && exec \"$0\" --exact {name} --nocapture --test-threads 1"
        ))
        .arg(std::env::current_exe().unwrap())
        .env("SAFEZONE_FUZZ_CHILD", "1")
        .env("MALLOC_ARENA_MAX", "1")
        .output()
        .unwrap();
    let so = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && so.contains("1 passed"),
        "child under ulimit -v 1 GiB failed ({:?}):\n{so}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
}
