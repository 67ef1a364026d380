//! Mip chains (issue 11 item 2, docs/design.md §9): every level's dilation
//! bounds from above, and its erosion from below, the bilinear surface
//! reconstructed from the *stored height level it is used with*, over the box of
//! every point in each zone texel. The oracle computes the exact extrema of that
//! surface over each box (a bilinear patch is linear along each axis, so its
//! extrema over a rectangle lie at the rectangle's corners: evaluating the
//! surface at the box corners and at every texel-centre line crossing the box is
//! exact) and knows nothing of window radii. Random maps (1×1, 1×N, odd,
//! non-power-of-two; both borders; 8/16-bit/half/float), single spikes at block
//! borders and checkerboards; and a negative control: the "maximum of the
//! children's zone texels" chain, which the design shows is not enough, is
//! caught by the same oracle.

use mapgen::{
    compute_maps, mip_levels, mip_size, requantize, Border, BuildOptions, Encoding, Format,
    Heightfield, MapKind, Maps, Rounding,
};
use proptest::prelude::*;

/// docs/design.md §1 in f64 (exact for the oracle: a convex combination of the
/// taps, never above the largest).
fn surface(h: &[f32], w: usize, ht: usize, b: Border, s: f64, t: f64) -> f64 {
    let x = s * w as f64 - 0.5;
    let y = t * ht as f64 - 0.5;
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let (i0, j0) = (x0 as i64, y0 as i64);
    let at = |i: i64, j: i64| h[b.resolve(j, ht) * w + b.resolve(i, w)] as f64;
    let top = at(i0, j0) + (at(i0 + 1, j0) - at(i0, j0)) * fx;
    let bot = at(i0, j0 + 1) + (at(i0 + 1, j0 + 1) - at(i0, j0 + 1)) * fx;
    top + (bot - top) * fy
}

/// `a`, `b` and every texel-centre coordinate `(k + 0.5)/n` strictly between.
fn breaks(a: f64, b: f64, n: usize) -> Vec<f64> {
    let mut v = vec![a, b];
    let first = (a * n as f64 - 0.5).floor() as i64;
    let last = (b * n as f64 - 0.5).ceil() as i64;
    for k in first..=last {
        let c = (k as f64 + 0.5) / n as f64;
        if a < c && c < b {
            v.push(c);
        }
    }
    v
}

/// Exact (max, min) of the surface over `[s0, s1] × [t0, t1]`.
#[allow(clippy::too_many_arguments)]
fn box_extrema(
    h: &[f32],
    w: usize,
    ht: usize,
    b: Border,
    s0: f64,
    s1: f64,
    t0: f64,
    t1: f64,
) -> (f64, f64) {
    let (ss, ts) = (breaks(s0, s1, w), breaks(t0, t1, ht));
    let (mut mx, mut mn) = (f64::NEG_INFINITY, f64::INFINITY);
    for &t in &ts {
        for &s in &ss {
            let v = surface(h, w, ht, b, s, t);
            mx = mx.max(v);
            mn = mn.min(v);
        }
    }
    (mx, mn)
}

/// The first zone texel of `level` that fails to bound the level's surface:
/// `(level, i, j, channel, stored, exact extremum)`.
type Violation = (usize, usize, usize, usize, f32, f64);

/// Checks one level's zone maps against its stored heights, `dil`/`ero` given
/// as `texels[j * w + i][c]` with box half-widths `deltas`.
fn check_level(
    level: usize,
    maps: &Maps,
    dil: Option<&[[f32; 4]]>,
    ero: Option<&[[f32; 4]]>,
    deltas: &[f64],
) -> Option<Violation> {
    let (w, h) = (maps.width, maps.height);
    let hs = maps.heights.as_ref().expect("heights");
    for j in 0..h {
        for i in 0..w {
            for (c, &d) in deltas.iter().enumerate() {
                let (mx, mn) = box_extrema(
                    hs,
                    w,
                    h,
                    maps.border,
                    i as f64 / w as f64 - d,
                    (i + 1) as f64 / w as f64 + d,
                    j as f64 / h as f64 - d,
                    (j + 1) as f64 / h as f64 + d,
                );
                if let Some(z) = dil {
                    let v = z[j * w + i][c];
                    if (v as f64) < mx {
                        return Some((level, i, j, c, v, mx));
                    }
                }
                if let Some(z) = ero {
                    let v = z[j * w + i][c];
                    if (v as f64) > mn {
                        return Some((level, i, j, c, v, mn));
                    }
                }
            }
        }
    }
    None
}

fn options(format: Format, border: Border, deltas: Vec<f64>) -> BuildOptions {
    let mut o = BuildOptions::default();
    o.format = format;
    o.border = border;
    o.deltas = deltas;
    o.mips = true;
    o
}

/// Every level of `maps` (level 0 and its `mips`) checked by the oracle.
fn check_all(maps: &Maps, deltas: &[f64]) -> Option<Violation> {
    std::iter::once(maps)
        .chain(&maps.mips)
        .enumerate()
        .find_map(|(k, m)| {
            check_level(
                k,
                m,
                m.dilation.as_ref().map(|z| z.texels.as_slice()),
                m.erosion.as_ref().map(|z| z.texels.as_slice()),
                deltas,
            )
        })
}

/// The chain's shape: every level present with its size, zone radii of that size.
fn check_shape(maps: &Maps, w: usize, h: usize) {
    assert_eq!(maps.mips.len() + 1, mip_levels(w, h) as usize);
    for (k, m) in std::iter::once(maps).chain(&maps.mips).enumerate() {
        let (lw, lh) = mip_size(w, h, k as u32);
        assert_eq!((m.width, m.height), (lw, lh), "level {k}");
        assert!(k == 0 || m.mips.is_empty());
        for z in [&m.dilation, &m.erosion].into_iter().flatten() {
            assert_eq!((z.width, z.height), (lw, lh));
            for (c, r) in z.radii.iter().enumerate() {
                let want = [
                    mapgen::radius(z.deltas_f64[c], lw) as u32,
                    mapgen::radius(z.deltas_f64[c], lh) as u32,
                ];
                assert_eq!(*r, want, "level {k} radii");
            }
        }
    }
}

fn xorshift(seed: u64) -> impl FnMut() -> u64 {
    let mut s = seed | 1;
    move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        s
    }
}

/// Random heights of one of three kinds: noise, sparse spikes, checkerboard.
fn field(w: usize, h: usize, kind: u8, seed: u64) -> Vec<f32> {
    let mut r = xorshift(seed);
    (0..w * h)
        .map(|k| match kind {
            0 => (r() >> 11) as f32 / (1u64 << 53) as f32,
            1 => {
                if r().is_multiple_of(13) {
                    1.0
                } else {
                    0.1 * ((r() >> 40) as f32 / (1u64 << 24) as f32)
                }
            }
            _ => {
                let p = 1 + (seed as usize % 3);
                if ((k % w) / p + (k / w) / p).is_multiple_of(2) {
                    0.9
                } else {
                    0.05
                }
            }
        })
        .collect()
}

const FORMATS: [Format; 4] = [Format::Png8, Format::Png16, Format::Exr16, Format::Exr32];

proptest! {
    #![proptest_config(ProptestConfig { cases: 40, ..ProptestConfig::default() })]

    /// Every level of random maps bounds its own reconstructed surface.
    #[test]
    fn every_level_bounds_its_surface(
        w in 1usize..=29,
        h in 1usize..=29,
        kind in 0u8..3,
        seed in any::<u64>(),
        clamp in any::<bool>(),
        f in 0usize..4,
        d0 in 0.001f64..0.5,
        d1 in 0.001f64..0.5,
        two in any::<bool>(),
    ) {
        let border = if clamp { Border::Clamp } else { Border::Wrap };
        let deltas = if two { vec![d0.min(d1), d0.max(d1)] } else { vec![d0] };
        let hf = Heightfield::from_samples(w, h, field(w, h, kind, seed)).unwrap();
        let maps = compute_maps(&hf, &options(FORMATS[f], border, deltas.clone())).unwrap();
        check_shape(&maps, w, h);
        prop_assert_eq!(check_all(&maps, &deltas), None);
    }
}

/// Level k's stored heights are the quantized mean of level k − 1's children
/// (docs/design.md §9), folded at odd edges; normals have unit length (up to
/// their quantization) and point up; zone-only builds get the same zone levels.
#[test]
fn heights_are_quantized_means_of_children() {
    for (w, h) in [(1, 1), (1, 9), (7, 1), (13, 6), (16, 16), (9, 5)] {
        for format in FORMATS {
            let enc = format.encoding();
            let hf = Heightfield::from_samples(w, h, field(w, h, 0, (w * 31 + h) as u64)).unwrap();
            let opts = options(format, Border::Wrap, vec![0.1]);
            let maps = compute_maps(&hf, &opts).unwrap();
            let mut prev = maps.heights.clone().unwrap();
            let (mut pw, mut ph) = (w, h);
            for (k, m) in maps.mips.iter().enumerate() {
                let (lw, lh) = (m.width, m.height);
                // Independent of mapgen's `children`: texel i takes the range
                // [2i, 2i + 2), widened to the end on the last texel.
                let span = |n_prev: usize, n: usize, i: usize| {
                    if n_prev == 1 {
                        (0, 1)
                    } else if i == n - 1 {
                        (2 * i, n_prev)
                    } else {
                        (2 * i, 2 * i + 2)
                    }
                };
                let got = m.heights.as_ref().unwrap();
                for j in 0..lh {
                    for i in 0..lw {
                        let (s0, s1) = span(pw, lw, i);
                        let (t0, t1) = span(ph, lh, j);
                        let mut sum = 0f64;
                        for y in t0..t1 {
                            for x in s0..s1 {
                                sum += prev[y * pw + x] as f64;
                            }
                        }
                        let mean = (sum / ((s1 - s0) * (t1 - t0)) as f64) as f32;
                        let want = requantize(enc, mean, Rounding::Nearest);
                        assert_eq!(
                            got[j * lw + i],
                            want,
                            "{format:?} {w}x{h} level {} ({i},{j})",
                            k + 1
                        );
                    }
                }
                let tol = match enc {
                    Encoding::Unorm8 => 0.02,
                    Encoding::F16 => 4e-3,
                    _ => 1e-4,
                };
                for n in m.normals.as_ref().unwrap() {
                    let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
                    assert!(
                        (l - 1.0).abs() < tol && n[2] > 0.0,
                        "{format:?} normal {n:?}"
                    );
                }
                prev = got.clone();
                (pw, ph) = (lw, lh);
            }
            let mut zo = opts.clone();
            zo.maps = vec![MapKind::Dilation, MapKind::Erosion];
            let zones = compute_maps(&hf, &zo).unwrap();
            for (a, b) in zones.mips.iter().zip(&maps.mips) {
                assert_eq!(a.dilation, b.dilation);
                assert_eq!(a.erosion, b.erosion);
                assert!(a.heights.is_none());
            }
        }
    }
}

/// Single spikes next to every block border of every level (texels `2^k·m − 1`
/// and `2^k·m`), on an odd, non-square map, both borders, 8 and 16 bits; and
/// checkerboards of period 1, 2 and 4.
#[test]
fn adversarial_spikes_and_checkerboards() {
    let (w, h) = (23usize, 13usize);
    let deltas = vec![1.0 / 64.0, 1.0 / 16.0, 0.2];
    let mut cols: Vec<usize> = Vec::new();
    for k in 1..5 {
        let b = 1usize << k;
        let mut m = b;
        while m < w {
            cols.extend([m - 1, m]);
            m += b;
        }
    }
    cols.extend([0, w - 1]);
    cols.sort();
    cols.dedup();
    for border in [Border::Wrap, Border::Clamp] {
        for format in [Format::Png8, Format::Png16] {
            let opts = options(format, border, deltas.clone());
            for (n, &i) in cols.iter().enumerate() {
                let j = [0, 1, 2, 3, 4, 7, 8, 11, 12][n % 9];
                let mut v = vec![0.2f32; w * h];
                v[j * w + i] = 1.0;
                let maps =
                    compute_maps(&Heightfield::from_samples(w, h, v).unwrap(), &opts).unwrap();
                assert_eq!(
                    check_all(&maps, &deltas),
                    None,
                    "spike ({i},{j}) {border:?} {format:?}"
                );
                let mut v = vec![0.8f32; w * h];
                v[j * w + i] = 0.0;
                let maps =
                    compute_maps(&Heightfield::from_samples(w, h, v).unwrap(), &opts).unwrap();
                assert_eq!(
                    check_all(&maps, &deltas),
                    None,
                    "pit ({i},{j}) {border:?} {format:?}"
                );
            }
            for p in [1, 2, 4] {
                let v = (0..w * h)
                    .map(|k| {
                        if ((k % w) / p + (k / w) / p).is_multiple_of(2) {
                            1.0
                        } else {
                            0.0
                        }
                    })
                    .collect();
                let maps =
                    compute_maps(&Heightfield::from_samples(w, h, v).unwrap(), &opts).unwrap();
                assert_eq!(
                    check_all(&maps, &deltas),
                    None,
                    "checkerboard {p} {border:?}"
                );
            }
        }
    }
}

/// The naive chain — level k's dilation the maximum of its children's level
/// k − 1 dilation texels (rounded up: already representable here) — does not
/// bound the level-k surface (docs/design.md §9): a spike two texels beyond
/// a child's window still lifts the averaged level-k heights inside the box.
/// The oracle must see it (so the oracle can fail), and the real chain passes.
#[test]
fn max_of_children_is_not_enough() {
    // δ·W_1 = 1/4: R_1 = 1 needs level-0 texels 2i − 2 … 2i + 3, the children's
    // windows (R_0 = 1) reach only 2i − 1 … 2i + 2.
    let (w, h) = (16usize, 16usize);
    let deltas = vec![1.0 / 32.0];
    let mut found = false;
    for border in [Border::Wrap, Border::Clamp] {
        for i in 0..w {
            let mut v = vec![0.0f32; w * h];
            v[7 * w + i] = 1.0;
            let opts = options(Format::Exr32, border, deltas.clone());
            let maps = compute_maps(&Heightfield::from_samples(w, h, v).unwrap(), &opts).unwrap();
            assert_eq!(check_all(&maps, &deltas), None);
            let l0 = maps.dilation.as_ref().unwrap();
            let l1 = &maps.mips[0];
            let (lw, lh) = (l1.width, l1.height);
            let naive: Vec<[f32; 4]> = (0..lw * lh)
                .map(|k| {
                    let (x, y) = (k % lw, k / lw);
                    let mut m = f32::NEG_INFINITY;
                    for cy in 2 * y..2 * y + 2 {
                        for cx in 2 * x..2 * x + 2 {
                            m = m.max(l0.texels[cy * w + cx][0]);
                        }
                    }
                    [m, 0.0, 0.0, 0.0]
                })
                .collect();
            found |= check_level(1, l1, Some(&naive), None, &deltas).is_some();
        }
    }
    assert!(found, "the oracle never caught the max-of-children chain");
}
