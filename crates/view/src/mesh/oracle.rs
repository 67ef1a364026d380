//! The exact oracle for meshes (`docs/meshes.md`, "Oracle"): the first point
//! of a world ray that lies in the displaced solid — some prism's point
//! `P(b, h)` with `h ≤ M(s(b), t(b))` — found without the tracer's rules:
//! no texture-space segments, no entry rules, no marchers.
//!
//! For every prism whose box the ray meets, the ray is sampled in world space
//! across the box at a step `σ` chosen from the prism (below), each sample
//! mapped to prism coordinates by the exact inverse map
//! ([`super::Prism::inverse`]) and tested against the bilinear surface in
//! f64 (its own interpolation, not `Surface::height_bilinear`); the first
//! sample inside the solid is refined against the previous one by 60
//! bisections of the same predicate. The earliest such point over all
//! prisms is the hit.
//!
//! Tolerance: `σ` is the smaller of `depth/256` and a quarter of the
//! world length of one texel along the prism's shortest edge (world edge
//! length over its texel count), so a crossing is missed only where the
//! surface pokes above the ray over less than a quarter texel and less
//! than 1/256 of the depth — the oracle's stated resolution. Hits are
//! exact to the bisection (≈ 1e-15 of the box) once bracketed.
//!
//! The base triangle (`h = 0`) belongs to the closed solid `{0 ≤ h ≤ M}`
//! (`M ≥ 0`): where `M = 0` the solid is the base alone, a set no sample
//! can land on, so each prism's base crossing ([`base_crossing`], a plain
//! plane and edge test) is a candidate of its own. (Without it the oracle
//! missed every floor at height 0 — the inverted cube's deepest parts —
//! and the report's mesh scene counted them as the methods' false hits.)

// `!(a > b)` is deliberate: it is true when either side is NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::{cross, dot, norm, sub, MeshScene};
use crate::Surface;

/// Most samples per prism.
pub const MAX_SAMPLES: usize = 1 << 16;

/// The oracle's answer for one ray.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OracleHit {
    /// The ray meets the solid.
    pub hit: bool,
    /// World ray parameter of the first solid point (NaN for a miss).
    pub alpha: f64,
    /// The prism (triangle) of that point.
    pub triangle: u32,
    /// A prism's sample cap was reached (the resolution is not guaranteed there).
    pub capped: bool,
}

/// Bilinear height in f64 from the stored texels (the surface of design §1,
/// written independently of `Surface::height_bilinear`).
pub fn height_f64(surface: &Surface, s: f64, t: f64) -> f64 {
    let x = s * surface.width as f64 - 0.5;
    let y = t * surface.height as f64 - 0.5;
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let (i, j) = (x0 as i64, y0 as i64);
    let h = |a: i64, b: i64| surface.texel(a, b) as f64;
    let top = h(i, j) * (1.0 - fx) + h(i + 1, j) * fx;
    let bot = h(i, j + 1) * (1.0 - fx) + h(i + 1, j + 1) * fx;
    top * (1.0 - fy) + bot * fy
}

/// The first solid point of `o + α·w`, `α ∈ [0, 1]` (module docs).
pub fn trace_exact(surface: &Surface, scene: &MeshScene, o: [f64; 3], w: [f64; 3]) -> OracleHit {
    let mut best = OracleHit {
        hit: false,
        alpha: f64::NAN,
        triangle: u32::MAX,
        capped: false,
    };
    let wl = norm(w);
    let texels = surface.width.max(surface.height) as f64;
    scene.bvh.visit(o, w, 1.0, |k| {
        let pr = &scene.prisms[k as usize];
        let corners = pr.corners();
        // The ray's α-range across the prism's box.
        let (mut a0, mut a1) = (0.0f64, 1.0f64);
        for c in 0..3 {
            let lo = corners.iter().map(|p| p[c]).fold(f64::INFINITY, f64::min);
            let hi = corners
                .iter()
                .map(|p| p[c])
                .fold(f64::NEG_INFINITY, f64::max);
            if w[c] == 0.0 {
                if o[c] < lo || o[c] > hi {
                    return;
                }
                continue;
            }
            let (mut p, mut q) = ((lo - o[c]) / w[c], (hi - o[c]) / w[c]);
            if p > q {
                std::mem::swap(&mut p, &mut q);
            }
            a0 = a0.max(p);
            a1 = a1.min(q);
        }
        if !(a1 >= a0) || (best.hit && a0 >= best.alpha) {
            return;
        }
        // Step σ (module docs).
        let mut texel_len = f64::INFINITY;
        for e in 0..3 {
            let (i, j) = (e, (e + 1) % 3);
            let world = norm(sub(pr.v[j], pr.v[i]));
            let du = (pr.uv[j][0] - pr.uv[i][0]).hypot(pr.uv[j][1] - pr.uv[i][1]) * texels;
            if du > 0.0 {
                texel_len = texel_len.min(world / du);
            }
        }
        let sigma = (scene.depth / 256.0).min(0.25 * texel_len);
        let span = (a1 - a0) * wl;
        let mut n = (span / sigma).ceil().max(1.0) as usize + 1;
        let mut capped = false;
        if n > MAX_SAMPLES {
            n = MAX_SAMPLES;
            capped = true;
        }
        if let Some(ab) = base_crossing(&pr.v, o, w) {
            if ab >= a0 && ab <= a1 && (!best.hit || ab < best.alpha) {
                best = OracleHit {
                    hit: true,
                    alpha: ab,
                    triangle: pr.triangle,
                    capped: best.capped,
                };
            }
        }
        let solid = |a: f64| -> bool {
            let x = [o[0] + a * w[0], o[1] + a * w[1], o[2] + a * w[2]];
            match pr.inverse(x, 1e-12) {
                Some(p) => {
                    let st = pr.st(&p);
                    p.h <= height_f64(surface, st[0], st[1])
                }
                None => false,
            }
        };
        let mut prev = a0;
        for s in 0..n {
            let a = a0 + (a1 - a0) * (s as f64 / (n - 1).max(1) as f64);
            if best.hit && a >= best.alpha {
                break;
            }
            if solid(a) {
                let (mut lo, mut hi) = (prev, a);
                if s > 0 {
                    for _ in 0..60 {
                        let m = 0.5 * (lo + hi);
                        if solid(m) {
                            hi = m;
                        } else {
                            lo = m;
                        }
                    }
                }
                if !best.hit || hi < best.alpha {
                    best = OracleHit {
                        hit: true,
                        alpha: hi,
                        triangle: pr.triangle,
                        capped: best.capped || capped,
                    };
                }
                break;
            }
            prev = a;
        }
        best.capped |= capped;
    });
    best
}

/// Where the ray `o + α·w`, `α ∈ [0, 1]`, meets the triangle `v` (edges
/// included), if it does: the plane, then the signs of the three edge
/// functions against the normal.
pub fn base_crossing(v: &[[f64; 3]; 3], o: [f64; 3], w: [f64; 3]) -> Option<f64> {
    let n = cross(sub(v[1], v[0]), sub(v[2], v[0]));
    let den = dot(n, w);
    if den == 0.0 || !den.is_finite() {
        return None;
    }
    let a = dot(n, sub(v[0], o)) / den;
    if !(0.0..=1.0).contains(&a) {
        return None;
    }
    let p = [o[0] + a * w[0], o[1] + a * w[1], o[2] + a * w[2]];
    let inside = (0..3).all(|k| dot(cross(sub(v[(k + 1) % 3], v[k]), sub(p, v[k])), n) >= 0.0);
    inside.then_some(a)
}
