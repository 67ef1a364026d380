//! Makes `testdata/brick_albedo.png`, the albedo of the material preview, from
//! the brick height map, deterministically: texels below a height threshold
//! (0.41: this map's bricks lie at about 0.37–0.41, its joints rise to 0.75; a higher threshold joins bricks through low spots of the joints) are
//! brick, the rest mortar; every brick (a 4-connected component of brick
//! texels, wrapping at the borders like the bundle) gets its own clay colour
//! from a hash of its first texel, shaded a little with the height; mortar is
//! a warm grey. 8-bit sRGB RGB.
//!
//! `cargo run -p safezone-view --example brick_albedo -- testdata/brick.png testdata/brick_albedo.png`

use std::collections::VecDeque;

fn hash(mut x: u64) -> u64 {
    // SplitMix64 finalizer.
    x = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    x = (x ^ (x >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    x ^ (x >> 31)
}

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let input = args.next().unwrap_or_else(|| "testdata/brick.png".into());
    let output = args
        .next()
        .unwrap_or_else(|| "testdata/brick_albedo.png".into());
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&input)?));
    let mut reader = dec.read_info()?;
    let mut buf = vec![0u8; reader.output_buffer_size().unwrap_or(0)];
    let info = reader.next_frame(&mut buf)?;
    anyhow::ensure!(
        info.color_type == png::ColorType::Grayscale && info.bit_depth == png::BitDepth::Eight,
        "{input}: expected an 8-bit grey PNG"
    );
    let (w, h) = (info.width as usize, info.height as usize);
    let hs: Vec<f32> = buf[..w * h].iter().map(|&v| v as f32 / 255.0).collect();
    let brick: Vec<bool> = hs.iter().map(|&v| v < 0.41).collect();
    // Label the bricks.
    let mut label = vec![usize::MAX; w * h];
    let mut colour = Vec::new();
    for start in 0..w * h {
        if !brick[start] || label[start] != usize::MAX {
            continue;
        }
        let id = colour.len();
        let r = hash(start as u64);
        let u = |k: u32| ((r >> (k * 16)) & 0xffff) as f32 / 65535.0;
        // Clay: red-brown with varying lightness and a little hue shift.
        let light = 0.75 + 0.35 * u(0);
        colour.push([
            (0.62 + 0.12 * u(1)) * light,
            (0.30 + 0.08 * u(2)) * light,
            (0.20 + 0.06 * u(1)) * light,
        ]);
        let mut q = VecDeque::from([start]);
        label[start] = id;
        while let Some(k) = q.pop_front() {
            let (i, j) = (k % w, k / w);
            for (di, dj) in [(1, 0), (w - 1, 0), (0, 1), (0, h - 1)] {
                let n = (j + dj) % h * w + (i + di) % w;
                if brick[n] && label[n] == usize::MAX {
                    label[n] = id;
                    q.push_back(n);
                }
            }
        }
    }
    let mut rgb = Vec::with_capacity(w * h * 3);
    for k in 0..w * h {
        let shade = 0.8 + 0.5 * hs[k];
        let c = if brick[k] {
            colour[label[k]]
        } else {
            [0.60, 0.57, 0.52]
        };
        for v in c {
            rgb.push(((v * shade).clamp(0.0, 1.0) * 255.0).round() as u8);
        }
    }
    let f = std::io::BufWriter::new(std::fs::File::create(&output)?);
    let mut e = png::Encoder::new(f, w as u32, h as u32);
    e.set_color(png::ColorType::Rgb);
    e.set_depth(png::BitDepth::Eight);
    e.write_header()?.write_image_data(&rgb)?;
    println!("wrote {output}: {w}x{h}, {} bricks", colour.len());
    Ok(())
}
