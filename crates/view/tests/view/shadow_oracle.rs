//! Shadow rays (issue 11, item 4) against exact oracles, over random maps,
//! hit points and lights.
//!
//! Oracles (neither samples on the marcher's grid nor reads a zone map):
//! * `f_range` of `common`: the exact min/max of `g(β) = z − M` over an
//!   interval of the same f32 shadow ray, in f64 (piecewise quadratics);
//! * `view::cpu::exact_occluded`: the exact tracer's first intersection of
//!   the shadow ray with the bilinear surface.
//!
//! Bands (derived, not tuned). `L` bounds `|dg/dβ|`:
//! `|l_z| + |l_s|·W·G_s + |l_t|·H·G_t`, `G` the largest step between
//! neighbouring texels (border resolved): inside a cell `∂M/∂s = W·lerp(row
//! steps)`. `τ` bounds the f32 evaluation of `g` at a sample: the texel
//! coordinate's error `≈ (W + H)·2⁻²⁴` times a texel step ≤ 1 (the bound of
//! `march_safety::entry_tol`), plus the point `P + β·l` rounded (≤ 2·2⁻²⁴ per
//! coordinate, times `L`).
//! * hard, marcher shadowed ⇒ exact `min g ≤ τ` (a sample had f32 `g ≤ 0`);
//! * hard, marcher lit ⇒ exact `min g ≥ −(L·Δ/2 + τ)`: every point of the
//!   sampled segment is within `Δ/2` of a sample with `g > 0` (the grid
//!   `β1 + kΔ` with the last at `β2`), and the skipped parts are above the
//!   dilation (`g > 0`) by the zone property;
//! * soft (penumbra `r`): with `φ = max(−g/β)`, the marcher's `φ_m` is a max
//!   over a subset of the ray, so `φ_m ≤ φ_hi`, the exact upper bound from
//!   `f_range` on pieces of `Δ/8`; and a marcher sample lies within `Δ/2` of
//!   every point of the sampled part, so `φ_m ≥ φ_lo = max_j lo(−g(β_j) −
//!   L·Δ/2 − τ, β_j)` over reference points `β_j` (skipped points have
//!   `−g/β < −r`, where the bound is vacuous). Then
//!   `v(φ_hi) − ε ≤ v_m ≤ v(φ_lo) + ε`, `v(φ) = clamp(1/2 − φ/(2r), 0, 1)`,
//!   `ε = τ/(2rΔ)`.

use crate::common::*;
use proptest::prelude::*;
use view::cpu::exact_occluded;
use view::cpu::march;
use view::low_level::shadow::{march_shadow, shadow_ray, ShadowParams};
use view::{MarchParams, Method, Skips};
use view::{PrismRay, Surface};

fn lipschitz(s: &Surface, l: [f32; 3]) -> f64 {
    let (mut gs, mut gt) = (0.0f64, 0.0f64);
    for j in 0..s.height as i64 {
        for i in 0..s.width as i64 {
            let h = s.texel(i, j) as f64;
            gs = gs.max((s.texel(i + 1, j) as f64 - h).abs());
            gt = gt.max((s.texel(i, j + 1) as f64 - h).abs());
        }
    }
    let l = l.map(|v| (v as f64).abs());
    l[2] + l[0] * s.width as f64 * gs + l[1] * s.height as f64 * gt
}

fn tau(s: &Surface, lip: f64) -> f64 {
    4.0 * (s.width + s.height) as f64 / (1u64 << 24) as f64 + 1e-7 + lip * 2.4e-7
}

/// Unit prism light direction from an azimuth and a z component.
fn light(az: f32, lz: f32) -> [f32; 3] {
    let h = (1.0 - lz * lz).max(0.0).sqrt();
    let l = [h * az.cos(), h * az.sin(), lz];
    let n = (l[0] * l[0] + l[1] * l[1] + l[2] * l[2]).sqrt();
    l.map(|v| v / n)
}

fn vis(phi: f64, r: f64) -> f64 {
    (0.5 - phi / (2.0 * r)).clamp(0.0, 1.0)
}

fn check_point(
    s: &Surface,
    p: [f32; 3],
    l: [f32; 3],
    delta: f32,
    pen: f32,
) -> Result<(), TestCaseError> {
    let ray: PrismRay = shadow_ray(p, l);
    let lip = lipschitz(s, l);
    let tau = tau(s, lip);
    let (d, end) = (delta as f64, ray.alpha_exit as f64);
    let tracer = view::cpu::ExactTracer::new(s);
    for (budget, over) in [(0u32, false), (2, false), (64, true)] {
        let zones = if budget > 0 {
            s.dilation.as_ref()
        } else {
            None
        };
        let hard = ShadowParams {
            delta,
            penumbra: 0.0,
            skip_budget: budget,
            skip_over: over,
        };
        let r = march_shadow(s, &ray, &hard, zones);
        prop_assert!(r.visibility == 0.0 || r.visibility == 1.0);
        prop_assert_eq!(r.occluded, r.visibility == 0.0);
        if d >= end {
            prop_assert!(!r.occluded, "nothing to sample, yet shadowed");
            continue;
        }
        let (gmin, _) = f_range(s, &ray, d, end);
        if r.occluded {
            prop_assert!(
                gmin <= tau,
                "shadowed, but the exact min g over [Δ, β_X] is {gmin:e} (τ {tau:e}), budget {budget}"
            );
        } else {
            prop_assert!(
                gmin >= -(lip * d / 2.0 + tau),
                "lit, but the surface is {:e} above the ray (band {:e}), budget {budget}",
                -gmin,
                lip * d / 2.0 + tau
            );
        }
        // The exact tracer's first intersection agrees with the exact range.
        let ex = exact_occluded(&tracer, s, p, l, delta);
        if ex {
            prop_assert!(gmin <= tau, "tracer hit, min g {gmin:e}");
        } else {
            prop_assert!(gmin >= -tau, "tracer miss, min g {gmin:e}");
        }
        // Soft.
        let r_soft = pen as f64;
        let soft = ShadowParams {
            penumbra: pen,
            ..hard
        };
        let v = march_shadow(s, &ray, &soft, zones).visibility as f64;
        prop_assert!((0.0..=1.0).contains(&v));
        let pieces = 8 * ((end - d) / d).ceil().max(1.0) as usize;
        let w = (end - d) / pieces as f64;
        let (mut phi_hi, mut phi_lo) = (f64::NEG_INFINITY, f64::NEG_INFINITY);
        for k in 0..pieces {
            let (a, b) = (d + k as f64 * w, (d + (k + 1) as f64 * w).min(end));
            let (lo, _) = f_range(s, &ray, a, b);
            let e = -lo + tau;
            phi_hi = phi_hi.max(if e > 0.0 { e / a } else { e / b });
            let m = 0.5 * (a + b);
            let e_m = -f64_at(s, &ray, m) - lip * d / 2.0 - tau;
            let (near, far) = ((m - d / 2.0).max(d), (m + d / 2.0).min(end.max(d)));
            phi_lo = phi_lo.max(if e_m >= 0.0 { e_m / far } else { e_m / near });
        }
        let eps = tau / (2.0 * r_soft * d) + 1e-6;
        prop_assert!(
            v >= vis(phi_hi, r_soft) - eps,
            "soft visibility {v} below the exact bound {} (φ_hi {phi_hi:e})",
            vis(phi_hi, r_soft)
        );
        prop_assert!(
            v <= vis(phi_lo, r_soft) + eps,
            "soft visibility {v} above the sampling bound {} (φ_lo {phi_lo:e})",
            vis(phi_lo, r_soft)
        );
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 600, ..ProptestConfig::default() })]

    /// Hard and soft shadow rays from marcher hits and from surface points,
    /// with and without dilation skips, against the exact oracles.
    #[test]
    fn shadow_rays_agree_with_the_exact_oracles(
        surface in map_strategy(),
        deltas in deltas_strategy(),
        rays in proptest::collection::vec(ray_strategy(), 3),
        points in proptest::collection::vec((0.0f32..1.0, 0.0f32..1.0), 3),
        lights in proptest::collection::vec((0.0f32..6.3, -0.3f32..1.0), 2),
        samples in prop_oneof![Just(16.0f32), Just(48.0), 16.0f32..200.0],
        pen in 0.01f32..0.5,
    ) {
        let s = with_zones(surface, &deltas);
        let delta = MarchParams::new(samples, 0, Skips::Count(0)).unwrap().delta();
        let mut hits = Vec::new();
        for (kind, o, d, g) in rays {
            let Some(ray) = make_ray(&s, kind, o, d, g) else { continue };
            let params = MarchParams::new(samples, 3, Skips::Count(2)).unwrap();
            let r = march(&s, &ray, Method::Zones, &params);
            if r.hit {
                hits.push(r.point);
            }
        }
        for (u, v) in points {
            hits.push([u, v, s.height_bilinear(u, v)]);
        }
        for (az, lz) in lights {
            let l = light(az, lz);
            for &p in &hits {
                check_point(&s, p, l, delta, pen)?;
            }
        }
    }
}

/// A case the random maps rarely produce: a thin wall casting a long shadow
/// at a grazing light, with large zones (long skips both ways).
#[test]
fn grazing_light_over_a_thin_wall() {
    let (w, h) = (64usize, 8usize);
    let hs: Vec<f32> = (0..w * h)
        .map(|i| if i % w == 40 { 0.6 } else { 0.05 })
        .collect();
    let s = with_zones(
        Surface::from_heights(w, h, view::Border::Clamp, hs, 0.1),
        &[0.03, 0.125],
    );
    let l = light(std::f32::consts::PI, 0.12);
    let delta = 1.0 / 64.0;
    for i in 0..w {
        let u = (i as f32 + 0.5) / w as f32;
        let p = [u, 0.5, s.height_bilinear(u, 0.5)];
        check_point(&s, p, l, delta, 0.05).unwrap();
    }
}
