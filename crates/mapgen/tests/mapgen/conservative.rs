//! Continuous-space conservativeness (issue 2 point 3, docs/design.md §1–2): for random
//! points p and random q in the box of half-width δ around p, the bilinear height
//! M(q) of the *stored* heights never exceeds the dilation at p's nearest texel and
//! never falls below the erosion there, for every δ channel, border, encoding and a
//! non-square map. Also checks the radius is tight where it matters: with R − 1 the
//! bound fails somewhere (so the test can fail).

use mapgen::{build, read_bundle, Border, BuildOptions, Bundle, Format};
use proptest::prelude::*;

fn lerp(a: f32, b: f32, f: f32) -> f32 {
    a + (b - a) * f
}

/// docs/design.md §1, in f32 as the GPU does it.
fn bilinear(h: &[f32], w: usize, ht: usize, b: Border, s: f32, t: f32) -> f32 {
    let x = s * w as f32 - 0.5;
    let y = t * ht as f32 - 0.5;
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let (i0, j0) = (x0 as i64, y0 as i64);
    let at = |i: i64, j: i64| h[b.resolve(j, ht) * w + b.resolve(i, w)];
    lerp(
        lerp(at(i0, j0), at(i0 + 1, j0), fx),
        lerp(at(i0, j0 + 1), at(i0 + 1, j0 + 1), fx),
        fy,
    )
}

fn nearest(w: usize, ht: usize, b: Border, s: f32, t: f32) -> usize {
    let i = b.resolve((s * w as f32).floor() as i64, w);
    let j = b.resolve((t * ht as f32).floor() as i64, ht);
    j * w + i
}

fn rough_png(path: &std::path::Path, w: u32, h: u32, seed: u64) {
    let mut s = seed | 1;
    // spiky: mostly low with rare tall texels, the hardest case for the margin
    let data: Vec<u16> = (0..w * h)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            if s.is_multiple_of(17) {
                60000 + (s >> 40) as u16 % 5000
            } else {
                (s >> 45) as u16 % 20000
            }
        })
        .collect();
    let f = std::fs::File::create(path).unwrap();
    let mut e = png::Encoder::new(f, w, h);
    e.set_color(png::ColorType::Grayscale);
    e.set_depth(png::BitDepth::Sixteen);
    let bytes: Vec<u8> = data.iter().flat_map(|v| v.to_be_bytes()).collect();
    e.write_header().unwrap().write_image_data(&bytes).unwrap();
}

struct Case {
    b: Bundle,
    _dir: tempfile::TempDir,
}

fn make(format: Format, border: Border, w: u32, h: u32, seed: u64) -> Case {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("in.png");
    rough_png(&input, w, h, seed);
    let out = dir.path().join("b");
    let mut opts = BuildOptions::default();
    opts.format = format;
    opts.border = border;
    opts.deltas = vec![1.0 / 32.0, 0.07, 1.0 / 8.0, 0.3];
    build(&input, &out, &opts, &|_| {}).unwrap();
    Case {
        b: read_bundle(&out).unwrap(),
        _dir: dir,
    }
}

fn cases() -> &'static Vec<Case> {
    static C: std::sync::OnceLock<Vec<Case>> = std::sync::OnceLock::new();
    C.get_or_init(|| {
        let mut v = Vec::new();
        for (k, format) in [Format::Png8, Format::Png16, Format::Exr16, Format::Exr32]
            .into_iter()
            .enumerate()
        {
            for border in [Border::Wrap, Border::Clamp] {
                v.push(make(format, border, 45, 29, k as u64 * 7 + 1));
            }
        }
        v
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]
    #[test]
    fn zones_bound_the_bilinear_surface(case in 0usize..8, ps in 0.0f32..1.0, pt in 0.0f32..1.0,
                                         us in prop::collection::vec(-1.0f32..=1.0, 64),
                                         ut in prop::collection::vec(-1.0f32..=1.0, 64)) {
        let c = &cases()[case];
        let b = &c.b;
        let (w, h) = (b.maps.width, b.maps.height);
        let heights = b.maps.heights.as_ref().unwrap();
        let dil = b.maps.dilation.as_ref().unwrap();
        let ero = b.maps.erosion.as_ref().unwrap();
        let k = nearest(w, h, b.maps.border, ps, pt);
        for (ch, &delta) in dil.deltas_f64.iter().enumerate() {
            let d = delta as f32;
            // random points, plus the box's corners and edge midpoints
            let mut offs: Vec<(f32, f32)> = us.iter().zip(&ut).map(|(a, b)| (*a, *b)).collect();
            for a in [-1.0f32, 0.0, 1.0] { for bb in [-1.0f32, 0.0, 1.0] { offs.push((a, bb)); } }
            for (a, bb) in offs {
                let (qs, qt) = (ps + a * d, pt + bb * d);
                let m = bilinear(heights, w, h, b.maps.border, qs, qt);
                prop_assert!(m <= dil.texels[k][ch], "M({qs},{qt})={m} > D={} δ={delta} {:?}", dil.texels[k][ch], b.maps.border);
                prop_assert!(m >= ero.texels[k][ch], "M({qs},{qt})={m} < E={} δ={delta} {:?}", ero.texels[k][ch], b.maps.border);
            }
        }
    }
}

/// The margin is needed: filtering with R − 1 instead of R lets a box point see a
/// taller bilinear height than the (too small) dilation somewhere on a spiky map.
#[test]
fn smaller_radius_breaks_the_bound() {
    let c = &cases()[1]; // png16, clamp
    let b = &c.b;
    let (w, h) = (b.maps.width, b.maps.height);
    let heights = b.maps.heights.as_ref().unwrap();
    let delta = 0.07f32;
    let r = mapgen::radius(delta as f64, w);
    let rt = mapgen::radius(delta as f64, h);
    let (small, _) = mapgen::max_min_2d(heights, w, h, r - 1, rt - 1, b.maps.border);
    let mut broken = 0;
    for j in 0..h {
        for i in 0..w {
            // p at the texel's corner, q at the far corner of its box
            for (ps, pt) in [
                (i as f32 / w as f32, j as f32 / h as f32),
                (
                    (i + 1) as f32 / w as f32 - 1e-6,
                    (j + 1) as f32 / h as f32 - 1e-6,
                ),
            ] {
                for (a, bb) in [
                    (-1.0f32, -1.0f32),
                    (1.0, 1.0),
                    (-1.0, 1.0),
                    (1.0, -1.0),
                    (1.0, 0.0),
                    (-1.0, 0.0),
                    (0.0, 1.0),
                    (0.0, -1.0),
                ] {
                    let m = bilinear(
                        heights,
                        w,
                        h,
                        b.maps.border,
                        ps + a * delta,
                        pt + bb * delta,
                    );
                    if m > small[nearest(w, h, b.maps.border, ps, pt)] {
                        broken += 1;
                    }
                }
            }
        }
    }
    assert!(
        broken > 0,
        "R-1 never broke the bound; the test would not detect a too-small radius"
    );
}
