//! Shared test helpers for the marcher tests: random maps, brute-force zone
//! maps, rays including the stiff ones, and an f64 referee of `f(α)` along a ray.
//!
//! The referee splits the ray at every crossing of a bilinear cell boundary
//! (`s·W − 0.5` or `t·H − 0.5` integral). Inside one piece `M` is a single
//! bilinear patch, so `f(α) = z(α) − M` is a quadratic in `α`: its minimum
//! and maximum over the piece are at an end or at the vertex, and its first
//! root can be bracketed on a monotone sub-interval and bisected in f64. This
//! is a brute-force oracle (no hierarchy), independent of the marchers.
#![allow(dead_code)]
// Modulo tests read like the maps they build; `!(a >= b)` is NaN-aware on purpose.
#![allow(
    clippy::manual_is_multiple_of,
    clippy::neg_cmp_op_on_partial_ord,
    clippy::needless_range_loop
)]

use proptest::prelude::*;
use view::{Border, PrismRay, Surface, ZoneMap};

/// The f64 ray `E + α·d` with the f32 `E`, `d` promoted exactly.
fn at64(ray: &PrismRay, a: f64) -> [f64; 3] {
    [
        ray.entry[0] as f64 + a * ray.dir[0] as f64,
        ray.entry[1] as f64 + a * ray.dir[1] as f64,
        ray.entry[2] as f64 + a * ray.dir[2] as f64,
    ]
}

fn texel64(s: &Surface, i: i64, j: i64) -> f64 {
    s.texel(i, j) as f64
}

/// `f` in f64 on the patch of cell `(i0, j0)`.
fn f_cell(s: &Surface, ray: &PrismRay, a: f64, i0: i64, j0: i64) -> f64 {
    let p = at64(ray, a);
    let fx = p[0] * s.width as f64 - 0.5 - i0 as f64;
    let fy = p[1] * s.height as f64 - 0.5 - j0 as f64;
    let h00 = texel64(s, i0, j0);
    let h10 = texel64(s, i0 + 1, j0);
    let h01 = texel64(s, i0, j0 + 1);
    let h11 = texel64(s, i0 + 1, j0 + 1);
    let m = h00 * (1.0 - fx) * (1.0 - fy)
        + h10 * fx * (1.0 - fy)
        + h01 * (1.0 - fx) * fy
        + h11 * fx * fy;
    p[2] - m
}

/// `f(α)` in f64 (cell chosen by floor, as the bilinear definition does).
pub fn f64_at(s: &Surface, ray: &PrismRay, a: f64) -> f64 {
    let p = at64(ray, a);
    let i0 = (p[0] * s.width as f64 - 0.5).floor() as i64;
    let j0 = (p[1] * s.height as f64 - 0.5).floor() as i64;
    f_cell(s, ray, a, i0, j0)
}

/// One piece `[a, b]` of the ray inside one bilinear cell, with the sub-split
/// at the quadratic's vertex when it lies inside: every returned interval is
/// monotone for `f`.
fn monotone_pieces(s: &Surface, ray: &PrismRay, a: f64, b: f64) -> Vec<(f64, f64, i64, i64)> {
    let mut cuts = vec![a, b];
    let dims = [s.width as f64, s.height as f64];
    for ax in 0..2 {
        let d = ray.dir[ax] as f64;
        if d == 0.0 {
            continue;
        }
        let xa = at64(ray, a)[ax] * dims[ax] - 0.5;
        let xb = at64(ray, b)[ax] * dims[ax] - 0.5;
        let (lo, hi) = if xa < xb { (xa, xb) } else { (xb, xa) };
        let mut n = lo.ceil();
        while n <= hi {
            let al = ((n + 0.5) / dims[ax] - ray.entry[ax] as f64) / d;
            if al > a && al < b {
                cuts.push(al);
            }
            n += 1.0;
        }
    }
    cuts.sort_by(|x, y| x.partial_cmp(y).unwrap());
    cuts.dedup();
    let mut out = Vec::new();
    for w in cuts.windows(2) {
        let (u, v) = (w[0], w[1]);
        let mid = 0.5 * (u + v);
        let p = at64(ray, mid);
        let i0 = (p[0] * dims[0] - 0.5).floor() as i64;
        let j0 = (p[1] * dims[1] - 0.5).floor() as i64;
        // Quadratic coefficient of α² and α¹ of f on this patch.
        let h00 = texel64(s, i0, j0);
        let h10 = texel64(s, i0 + 1, j0);
        let h01 = texel64(s, i0, j0 + 1);
        let h11 = texel64(s, i0 + 1, j0 + 1);
        let dd = h00 - h10 - h01 + h11;
        let qx = ray.dir[0] as f64 * dims[0];
        let qy = ray.dir[1] as f64 * dims[1];
        let px = ray.entry[0] as f64 * dims[0] - 0.5 - i0 as f64;
        let py = ray.entry[1] as f64 * dims[1] - 0.5 - j0 as f64;
        let c2 = -dd * qx * qy;
        let c1 =
            ray.dir[2] as f64 - ((h10 - h00) * qx + (h01 - h00) * qy + dd * (px * qy + py * qx));
        let mut pts = vec![u];
        if c2 != 0.0 {
            let vtx = -c1 / (2.0 * c2);
            if vtx > u && vtx < v {
                pts.push(vtx);
            }
        }
        pts.push(v);
        for q in pts.windows(2) {
            out.push((q[0], q[1], i0, j0));
        }
    }
    out
}

/// `(min f, max f)` over `[a, b]` in f64 (exact up to f64 rounding).
pub fn f_range(s: &Surface, ray: &PrismRay, a: f64, b: f64) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    if !(b >= a) {
        return (lo, hi);
    }
    if b == a {
        let v = f64_at(s, ray, a);
        return (v, v);
    }
    for (u, v, i0, j0) in monotone_pieces(s, ray, a, b) {
        for x in [u, v] {
            let f = f_cell(s, ray, x, i0, j0);
            lo = lo.min(f);
            hi = hi.max(f);
        }
    }
    (lo, hi)
}

/// First `α ∈ [0, α_X]` with `f(α) ≤ 0` in f64, or `None`; `None` also when
/// `f(0) < 0` (entered below: a miss by design §6).
pub fn first_hit(s: &Surface, ray: &PrismRay) -> Option<f64> {
    let end = ray.alpha_exit as f64;
    let f0 = f64_at(s, ray, 0.0);
    if f0 < 0.0 {
        return None;
    }
    if f0 == 0.0 {
        return Some(0.0);
    }
    if end == 0.0 {
        return None;
    }
    for (u, v, i0, j0) in monotone_pieces(s, ray, 0.0, end) {
        let fu = f_cell(s, ray, u, i0, j0);
        if fu <= 0.0 {
            return Some(u);
        }
        let fv = f_cell(s, ray, v, i0, j0);
        if fv <= 0.0 {
            let (mut lo, mut hi) = (u, v);
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if !(mid > lo && mid < hi) {
                    break;
                }
                if f_cell(s, ray, mid, i0, j0) <= 0.0 {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            return Some(hi);
        }
    }
    None
}

/// Brute-force zone map: max (dilation) or min (erosion) of the stored
/// heights over the window `[i − R_s, i + R_s] × [j − R_t, j + R_t]`,
/// `R = ceil(δN + 0.5)` per axis (design §2), border by the surface's mode.
pub fn brute_zone(s: &Surface, deltas: &[f32], dilation: bool) -> ZoneMap {
    let mut texels = vec![[0.0f32; 4]; s.width * s.height];
    for (c, &d) in deltas.iter().enumerate() {
        let rs = (d as f64 * s.width as f64 + 0.5).ceil() as i64;
        let rt = (d as f64 * s.height as f64 + 0.5).ceil() as i64;
        for j in 0..s.height as i64 {
            for i in 0..s.width as i64 {
                let mut v = if dilation {
                    f32::NEG_INFINITY
                } else {
                    f32::INFINITY
                };
                for dj in -rt..=rt {
                    for di in -rs..=rs {
                        let h = s.texel(i + di, j + dj);
                        v = if dilation { v.max(h) } else { v.min(h) };
                    }
                }
                texels[j as usize * s.width + i as usize][c] = v;
            }
        }
    }
    ZoneMap::new(s.width, s.height, deltas, texels).expect("valid zone map")
}

/// Adds brute-force dilation and erosion maps with `deltas` to `s`.
pub fn with_zones(mut s: Surface, deltas: &[f32]) -> Surface {
    s.dilation = Some(brute_zone(&s, deltas, true));
    s.erosion = Some(brute_zone(&s, deltas, false));
    s
}

/// Map families for the property tests.
#[derive(Debug, Clone, Copy)]
pub enum Family {
    Noise,
    Spikes,
    Ridges,
    Cliff,
    Flat,
    Checker,
}

/// A random stored height map (`w × h` texels), values on the unorm8 grid
/// half the time (so ties with zone values and ray heights happen).
pub fn map_strategy() -> impl Strategy<Value = Surface> {
    (
        1usize..=20,
        1usize..=20,
        0u8..6,
        any::<bool>(),
        any::<bool>(),
        proptest::collection::vec(0.0f32..=1.0, 400),
        proptest::collection::vec(any::<u32>(), 8),
    )
        .prop_map(|(w, h, fam, wrap, quant, vals, ints)| {
            let fam = [
                Family::Noise,
                Family::Spikes,
                Family::Ridges,
                Family::Cliff,
                Family::Flat,
                Family::Checker,
            ][fam as usize];
            let q = |v: f32| {
                if quant {
                    (v * 255.0).round() / 255.0
                } else {
                    v
                }
            };
            let base = q(vals[0] * 0.5);
            let peak = q(0.5 + vals[1] * 0.5);
            let mut hs = vec![0.0f32; w * h];
            for j in 0..h {
                for i in 0..w {
                    let k = j * w + i;
                    hs[k] = match fam {
                        Family::Noise => q(vals[k % vals.len()]),
                        Family::Spikes => {
                            if ints[(k * 7 + 3) % 8] % 7 == 0 && (ints[k % 8] as usize + k) % 5 == 0
                            {
                                peak
                            } else {
                                base
                            }
                        }
                        Family::Ridges => {
                            if i == ints[0] as usize % w || j == ints[1] as usize % h {
                                peak
                            } else {
                                base
                            }
                        }
                        Family::Cliff => {
                            if (i as i64 * (ints[2] % 5) as i64 - j as i64 * (ints[3] % 3) as i64)
                                > (ints[4] % 7) as i64 - 3
                            {
                                peak
                            } else {
                                base
                            }
                        }
                        Family::Flat => [0.0, 1.0, base, peak][ints[5] as usize % 4],
                        Family::Checker => {
                            if (i + j) % 2 == 0 {
                                peak
                            } else {
                                base
                            }
                        }
                    };
                }
            }
            let border = if wrap { Border::Wrap } else { Border::Clamp };
            Surface::from_heights(w, h, border, hs, 0.1)
        })
}

/// Zone sizes: below a texel, one or two texels, and large fractions.
pub fn deltas_strategy() -> impl Strategy<Value = Vec<f32>> {
    proptest::collection::vec(
        prop_oneof![
            Just(0.004f32),
            Just(0.03),
            Just(0.0625),
            Just(0.125),
            Just(0.3),
            0.001f32..0.6
        ],
        1..=4,
    )
}

/// Rays as `(origin, direction)` before clipping, covering the stiff cases:
/// general, vertical, grazing (tiny or zero `d_z`), axis-aligned, through
/// texel centres/edges/corners, starting on the surface, entering through the
/// side walls, going up.
pub fn ray_strategy() -> impl Strategy<Value = (u8, [f32; 3], [f32; 3], [f32; 2])> {
    (
        0u8..9,
        [-0.5f32..1.5, -0.5f32..1.5, 0.0f32..1.6],
        [-1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0],
        [0u32..40, 0u32..40],
    )
        .prop_map(|(kind, o, d, g)| (kind, o, d, [g[0] as f32, g[1] as f32]))
}

/// Builds the clipped ray for one sample of [`ray_strategy`] on `s`.
pub fn make_ray(s: &Surface, kind: u8, o: [f32; 3], d: [f32; 3], g: [f32; 2]) -> Option<PrismRay> {
    let (origin, dir) = match kind {
        // General ray from above the lid.
        0 => ([o[0], o[1], 1.0 + o[2]], [d[0], d[1], -(d[2].abs() + 0.05)]),
        // Vertical, down, anywhere incl. texel edges.
        1 => {
            // Half the time on a texel edge i/W (a zone box wall of the texel).
            let s0 = if g[1] as u32 % 2 == 0 {
                (g[0] as usize % (s.width + 1)) as f32 / s.width as f32
            } else {
                o[0].clamp(0.0, 1.0)
            };
            let t0 = if g[0] as u32 % 3 == 0 {
                (g[1] as usize % (s.height + 1)) as f32 / s.height as f32
            } else {
                o[1].clamp(0.0, 1.0)
            };
            ([s0, t0, 1.5], [0.0, 0.0, -1.0])
        }
        // Grazing: tiny or zero d_z, entering through a side wall.
        2 => {
            let dz = if g[0] as u32 % 3 == 0 {
                0.0
            } else {
                -(d[2].abs() * 1e-3)
            };
            (
                [-0.2, o[1].clamp(0.0, 1.0), o[2].min(1.0)],
                [1.0, d[1] * 0.3, dz],
            )
        }
        // Axis-aligned in s or t, down.
        3 => {
            if g[0] as u32 % 2 == 0 {
                (
                    [o[0], o[1].clamp(0.0, 1.0), 1.2],
                    [d[0], 0.0, -(d[2].abs() + 0.01)],
                )
            } else {
                (
                    [o[0].clamp(0.0, 1.0), o[1], 1.2],
                    [0.0, d[1], -(d[2].abs() + 0.01)],
                )
            }
        }
        // Through a texel corner (i/W, j/H) at some height.
        4 => {
            let cs = (g[0] as usize % (s.width + 1)) as f32 / s.width as f32;
            let ct = (g[1] as usize % (s.height + 1)) as f32 / s.height as f32;
            let z = o[2].min(1.0);
            let dir = [d[0], d[1], -(d[2].abs() + 0.01)];
            (
                [cs - dir[0] * 2.0, ct - dir[1] * 2.0, z - dir[2] * 2.0],
                dir,
            )
        }
        // Starting exactly on the surface, going down or sideways.
        5 => {
            let s0 = o[0].clamp(0.0, 1.0);
            let t0 = o[1].clamp(0.0, 1.0);
            (
                [s0, t0, s.height_bilinear(s0, t0)],
                [d[0], d[1], -d[2].abs()],
            )
        }
        // Entering through a side wall at any height.
        6 => ([o[0] - 1.5, o[1], o[2].min(1.0)], [1.0, d[1], d[2] * 0.5]),
        // Going up.
        7 => (
            [o[0].clamp(0.0, 1.0), o[1].clamp(0.0, 1.0), o[2].min(1.0)],
            [d[0], d[1], d[2].abs() + 0.01],
        ),
        // Steep, nearly vertical.
        _ => ([o[0], o[1], 1.1], [d[0] * 1e-3, d[1] * 1e-3, -1.0]),
    };
    PrismRay::clip(origin, dir)
}
