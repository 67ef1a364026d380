//! Safety of the zone skips (issue 3, test 1): over random maps and rays, the
//! segment `[α1, α2]` the skips leave always contains the first hit, and an
//! empty segment is never contradicted.
//!
//! Referee: the f64 piecewise-quadratic evaluation of `f` along the same f32
//! ray (`common`), with the zone maps built by brute force from the stored
//! heights. Tolerances (derived, not tuned):
//! * the skipped parts must be **strictly** above the surface in f64
//!   (`min f > 0`, or `≥ f(0)` where the range starts at the entry): the
//!   marcher shrinks every zone by `ZONE_EPS = 2⁻¹⁹`, more than twice the f32
//!   rounding it must absorb, so no slack is needed beyond f64 rounding
//!   (`1e-12`);
//! * the entry classification (`f(0) < 0` in f32) may differ from f64 only
//!   when `|f(0)| ≤ 1e-6` (f32 evaluation of the bilinear sum: ≤ 4 roundings
//!   of values ≤ 1, ≈ 5e-7).

use crate::common::*;
use proptest::prelude::*;
use view::low_level::march::{march_zones_logged, zones_segment, EndState, ZoneMode};
use view::{MarchParams, Skips};

const F64_SLACK: f64 = 1e-12;
/// How far the f64 referee may disagree with the f32 marcher about the sign of
/// `f(0)`: the f32 texel coordinate `s·W − 0.5` carries an absolute error up to
/// about `ulp(W) ≈ W·2⁻²⁴` (plus the point's rounding), which moves the
/// bilinear weights by that much, times the largest texel step (≤ 1) — the
/// bound `stiff_support::check_ray` uses. (A fixed 1e-6 was too tight: a 20×17
/// texel checkerboard of 0/0.94 put a ray starting on the surface at
/// f64 f(0) = −1.07e-6.)
fn entry_tol(s: &view::Surface) -> f64 {
    4.0 * (s.width + s.height) as f64 / (1u64 << 24) as f64 + 1e-7
}

fn check(s: &view::Surface, ray: &view::PrismRay, skips: Skips) -> Result<(), TestCaseError> {
    let seg = zones_segment(s, ray, skips);
    let end = ray.alpha_exit as f64;
    let f0 = crate::common::f64_at(s, ray, 0.0);
    let entry_tol = entry_tol(s);
    prop_assert!(seg.alpha1.is_finite() && seg.alpha2.is_finite());
    prop_assert!(
        seg.alpha1 >= 0.0 && seg.alpha2 <= ray.alpha_exit && seg.alpha1 <= seg.alpha2 + 0.0
    );
    if seg.entered_below {
        prop_assert!(f0 < entry_tol, "f32 says entered below, f64 f(0) = {f0}");
        return Ok(());
    }
    prop_assert!(f0 > -entry_tol, "f32 says entered above, f64 f(0) = {f0}");
    let a1 = seg.alpha1 as f64;
    let a2 = seg.alpha2 as f64;
    // Forward: [0, α1] is above the surface (strictly, except the entry itself).
    if seg.alpha1 > 0.0 {
        let (lo, _) = f_range(s, ray, 0.0, a1);
        prop_assert!(
            lo >= f0.min(0.0) - F64_SLACK,
            "forward skip to {a1} passes below: min f = {lo}"
        );
        prop_assert!(f_range(s, ray, a1 * 0.5, a1).0 > -F64_SLACK);
    }
    let hit = first_hit(s, ray);
    if seg.empty {
        // Nothing to hit: the whole ray is above the surface.
        let (lo, _) = f_range(s, ray, 0.0, end);
        prop_assert!(
            lo >= f0.min(0.0) - F64_SLACK,
            "empty segment contradicted: min f = {lo}, hit {hit:?}"
        );
        return Ok(());
    }
    if seg.backward > 0 {
        let (lo, hi) = f_range(s, ray, a2, end);
        match seg.end {
            EndState::Above => {
                prop_assert!(lo > -F64_SLACK, "dilation back-skip to {a2}: min f = {lo}")
            }
            EndState::Below => {
                prop_assert!(hi < F64_SLACK, "erosion back-skip to {a2}: max f = {hi}")
            }
            EndState::Unknown => prop_assert!(false, "backward skips leave a known end"),
        }
    }
    if let Some(h) = hit {
        prop_assert!(a1 <= h + F64_SLACK, "first hit {h} before α1 = {a1}");
        prop_assert!(h <= a2 + F64_SLACK, "first hit {h} after α2 = {a2}");
    }
    Ok(())
}

/// Every skip `march_zones` took (end skips and probes between samples, in
/// every zone mode) against the referee: forward and backward dilation skips
/// strictly above the surface, erosion skips strictly below, over the part
/// of the skip inside the ray's `[0, α_X]`.
pub fn check_logged(
    s: &view::Surface,
    ray: &view::PrismRay,
    params: &MarchParams,
) -> Result<usize, TestCaseError> {
    let (r, log) = march_zones_logged(s, ray, params);
    prop_assert!(r.alpha.is_finite() && r.point.iter().all(|v| v.is_finite()));
    let end = ray.alpha_exit as f64;
    let f0 = f64_at(s, ray, 0.0);
    for rec in &log {
        prop_assert!(rec.from.is_finite() && rec.to.is_finite(), "{rec:?}");
        let (a, b) = if rec.kind == 0 {
            prop_assert!(rec.to > rec.from, "{rec:?}");
            (rec.from as f64, (rec.to as f64).min(end))
        } else {
            prop_assert!(rec.to < rec.from, "{rec:?}");
            ((rec.to as f64).max(0.0), rec.from as f64)
        };
        if b <= a {
            continue;
        }
        let (lo, hi) = f_range(s, ray, a, b);
        if rec.kind == 2 {
            prop_assert!(
                hi < F64_SLACK,
                "{:?}: erosion skip {rec:?}: max f = {hi}",
                params.zone_mode
            );
        } else {
            let floor = if a == 0.0 { f0.min(0.0) } else { 0.0 };
            prop_assert!(
                lo > floor - F64_SLACK,
                "{:?}: skip {rec:?} passes the surface: min f = {lo} (hit {:?})",
                params.zone_mode,
                first_hit(s, ray)
            );
        }
    }
    Ok(log.len())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 4000, ..ProptestConfig::default() })]

    /// Issue 10: skips between samples (`reprobe`, `boxes`) and the end
    /// skips of every mode never pass a crossing, at any sample rate.
    #[test]
    fn every_skip_of_every_mode_is_clear_of_the_surface(
        surface in map_strategy(),
        deltas in deltas_strategy(),
        rays in proptest::collection::vec(ray_strategy(), 8),
        samples in prop_oneof![1.0f32..20.0, 20.0f32..400.0],
    ) {
        let s = with_zones(surface, &deltas);
        for (kind, o, d, g) in rays {
            let Some(ray) = make_ray(&s, kind, o, d, g) else { continue };
            for mode in ZoneMode::ALL {
                for skips in [Skips::Count(1), Skips::Count(2), Skips::UntilNoProgress] {
                    let p = MarchParams::new(samples, 2, skips).unwrap().with_zone_mode(mode);
                    check_logged(&s, &ray, &p)?;
                }
            }
        }
    }

    #[test]
    fn zone_segment_contains_first_hit(
        surface in map_strategy(),
        deltas in deltas_strategy(),
        rays in proptest::collection::vec(ray_strategy(), 12),
    ) {
        let s = with_zones(surface, &deltas);
        for (kind, o, d, g) in rays {
            let Some(ray) = make_ray(&s, kind, o, d, g) else { continue };
            for skips in [Skips::Count(1), Skips::Count(2), Skips::Count(7), Skips::UntilNoProgress] {
                check(&s, &ray, skips)?;
            }
        }
    }

    /// The referee itself against dense f64 sampling: dense sampling can only
    /// find hits at or after the referee's first hit, and a clear dense hit
    /// (`f ≤ −1e-9`) implies the referee found one no later.
    #[test]
    fn referee_agrees_with_dense_sampling(
        surface in map_strategy(),
        rays in proptest::collection::vec(ray_strategy(), 6),
    ) {
        for (kind, o, d, g) in rays {
            let Some(ray) = make_ray(&surface, kind, o, d, g) else { continue };
            let hit = first_hit(&surface, &ray);
            let f0 = f64_at(&surface, &ray, 0.0);
            let end = ray.alpha_exit as f64;
            let n = 4000;
            let mut dense = None;
            for k in 0..=n {
                let a = end * k as f64 / n as f64;
                if f64_at(&surface, &ray, a) <= -1e-9 {
                    dense = Some(a);
                    break;
                }
            }
            if f0 < 0.0 {
                prop_assert!(hit.is_none());
                continue;
            }
            if let Some(a) = dense {
                let h = hit.expect("dense sampling found a hit the referee missed");
                prop_assert!(h <= a + 1e-12, "referee {h} after dense {a}");
                prop_assert!(f64_at(&surface, &ray, h) <= 1e-12);
            }
            if let Some(h) = hit {
                // Nothing clearly below before the referee's hit.
                let (lo, _) = f_range(&surface, &ray, 0.0, h);
                prop_assert!(lo >= -1e-9, "referee hit {h} but min f before it = {lo}");
            }
        }
    }
}
