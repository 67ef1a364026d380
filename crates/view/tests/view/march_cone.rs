//! `cone` (docs/design.md §10) against references that do not share its rule:
//!
//! * **cone steps skip no crossing**: over random maps (cone maps built by
//!   mapgen from the stored heights) and rays, every pure cone step
//!   `[α, α + β]` is strictly above the surface by the f64 piecewise-quadratic
//!   referee (`common::f_range`, the same referee as the zone-skip safety
//!   test, with its `1e-12` slack), and the exact first hit is never before
//!   where the steps got to;
//! * **never worse than linear**: with the same `samples`, wherever `linear`
//!   finds a first sample on or below the surface, cone's search (refine 0)
//!   finds one no later — every grid point it jumps over lies inside a cone;
//! * hits lie on or below the surface (the `stiff_support` tolerance), results
//!   are finite and loops within their caps;
//! * on brick and the inverted cube (bundles through mapgen with `--maps
//!   …,cone`), hit/miss disagreements with the exact tracer are counted and
//!   bounded by linear's at the same samples.

use crate::common::*;
use proptest::prelude::*;
use view::cpu::march;
use view::cpu::ExactTracer;
use view::low_level::march::{cone_step, march_cone, march_linear, Probe, MAX_REFINE, MAX_STEPS};
use view::{MarchParams, Method, Skips};
use view::{PrismRay, Surface};

const F64_SLACK: f64 = 1e-12;

/// Walks pure cone steps from the entry (no grid minimum) and checks each.
fn walk(s: &Surface, ray: &PrismRay) -> Result<f64, TestCaseError> {
    let cone = s.cone.as_ref().unwrap();
    let end = ray.alpha_exit;
    let mut probe = Probe::new(s, ray);
    let mut a = 0.0f32;
    let mut f = probe.f(0.0);
    if f.is_nan() || f <= 0.0 {
        return Ok(0.0);
    }
    for _ in 0..200 {
        let c = probe.cone_ratio(cone, ray.at(a));
        let b = cone_step(c, f, ray.dir);
        prop_assert!(b >= 0.0 && b.is_finite());
        if b == 0.0 {
            break;
        }
        let next = (a + b).min(end);
        let (lo, _) = f_range(s, ray, a as f64, next as f64);
        prop_assert!(
            lo > -F64_SLACK,
            "cone step [{a}, {next}] (c = {c}, f = {f}) passes below: min f = {lo}"
        );
        if next >= end {
            a = end;
            break;
        }
        a = next;
        f = probe.f(a);
        prop_assert!(
            f > 0.0,
            "a cone step landed on or below the surface (f32 f = {f})"
        );
    }
    Ok(a as f64)
}

fn check(s: &Surface, ray: &PrismRay) -> Result<(), TestCaseError> {
    let reached = walk(s, ray)?;
    if let Some(h) = first_hit(s, ray) {
        prop_assert!(
            h >= reached - 1e-9,
            "exact hit {h} before the cone steps' end {reached}"
        );
    }
    for samples in [10.0f32, 75.0, 300.0] {
        let p0 = MarchParams::new(samples, 0, Skips::Count(0)).unwrap();
        let lin = march_linear(s, ray, &p0);
        let c0 = march_cone(s, ray, &p0);
        prop_assert!(c0.alpha.is_finite() && c0.point.iter().all(|v| v.is_finite()));
        prop_assert!(c0.iterations <= MAX_STEPS && c0.zone_fetches < MAX_STEPS);
        if lin.hit && !lin.capped {
            prop_assert!(
                c0.hit,
                "samples {samples}: linear hits at {}, cone misses",
                lin.alpha
            );
            prop_assert!(
                c0.alpha <= lin.alpha,
                "samples {samples}: cone's first sample below {} is after linear's {}",
                c0.alpha,
                lin.alpha
            );
        }
        prop_assert!(c0.height_fetches <= lin.height_fetches.max(1));
        let p8 = MarchParams::new(samples, 8, Skips::Count(0)).unwrap();
        let c8 = march_cone(s, ray, &p8);
        prop_assert_eq!(c8.hit, c0.hit);
        prop_assert!(c8.iterations <= MAX_STEPS + MAX_REFINE);
        if c8.hit {
            prop_assert!(c8.alpha >= 0.0 && c8.alpha <= ray.alpha_exit);
            prop_assert!(c8.alpha <= c0.alpha);
            let tol = 4.0 * (s.width + s.height) as f64 / (1u64 << 24) as f64 + 1e-6;
            let f = f64_at(s, ray, c8.alpha as f64);
            prop_assert!(f <= tol, "hit point {f} above the surface");
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn cone_steps_skip_no_crossing_and_never_trail_linear(
        s in map_strategy(),
        rays in proptest::collection::vec(ray_strategy(), 8),
    ) {
        let s = s.with_cone();
        for (kind, o, d, g) in rays {
            if let Some(ray) = make_ray(&s, kind, o, d, g) {
                check(&s, &ray)?;
            }
        }
    }
}

/// The walk check can fail: cones four times as wide as stored pass below the
/// surface on maps with cliffs.
#[test]
fn the_step_check_fails_for_widened_cones() {
    let mut failed = 0;
    let mut steps = 0;
    for seed in 0..20u64 {
        let (w, h) = (12, 9);
        let hs: Vec<f32> = (0..w * h)
            .map(|k| {
                if (k as u64 * 2654435761 + seed * 97).is_multiple_of(7) {
                    1.0
                } else {
                    0.1
                }
            })
            .collect();
        let s = Surface::from_heights(w, h, view::Border::Clamp, hs, 0.1).with_cone();
        let mut wide = s.clone();
        for r in &mut wide.cone.as_mut().unwrap().roots {
            *r = (*r * 2.0).min(1.0);
        }
        for k in 0..40 {
            let t = [
                (k as f64 * 0.618).fract(),
                (k as f64 * 0.414 + seed as f64 * 0.1).fract(),
            ];
            let Some(ray) = PrismRay::aimed(w, h, 0.1, t, 30.0 + k as f64, k as f64 * 37.0) else {
                continue;
            };
            assert!(walk(&s, &ray).is_ok());
            let cone = s.cone.as_ref().unwrap();
            let mut p = Probe::new(&s, &ray);
            let f0 = p.f(0.0);
            if f0 > 0.0 && cone_step(p.cone_ratio(cone, ray.entry), f0, ray.dir) > 0.0 {
                steps += 1;
            }
            failed += walk(&wide, &ray).is_err() as usize;
        }
    }
    assert!(steps > 100, "only {steps} rays took a cone step");
    assert!(failed > 0, "widened cones never failed the step check");
}

#[test]
fn without_a_cone_map_cone_is_a_capped_miss() {
    let s = Surface::from_heights(2, 2, view::Border::Wrap, vec![0.5; 4], 0.1);
    let ray = PrismRay::clip([0.5, 0.5, 2.0], [0.0, 0.0, -1.0]).unwrap();
    let r = march_cone(
        &s,
        &ray,
        &MarchParams::new(10.0, 2, Skips::Count(0)).unwrap(),
    );
    assert!(!r.hit && r.capped);
    let r = march_cone(
        &s.with_cone(),
        &ray,
        &MarchParams::new(10.0, 2, Skips::Count(0)).unwrap(),
    );
    assert!(r.hit && !r.capped);
    // Straight down onto a flat map: one cone step lands just above the
    // surface (ε below the apex), a grid step crosses it.
    assert!((r.point[2] - 0.5).abs() < 0.1 / 4.0);
}

/// A bundle through mapgen with the cone map (png16, wrap or clamp).
fn bundle(name: &str, invert: bool) -> Surface {
    let src = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../testdata")
        .join(name);
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("b");
    let mut opts = mapgen::BuildOptions::default();
    opts.maps = vec![mapgen::MapKind::HeightNormal, mapgen::MapKind::Cone];
    opts.decode.invert = invert;
    mapgen::build(&src, &out, &opts, &|_| {}).unwrap();
    let s = view::load_surface(&out, None).unwrap();
    assert!(s.cone.is_some());
    s
}

/// Hit/miss disagreements with the exact tracer over a grid of aimed rays at
/// 0°, 45°, 70°, for cone and linear at the same samples.
fn disagreements(s: &Surface, what: &str) {
    let tracer = ExactTracer::new(s);
    let params = MarchParams::new(75.0, 8, Skips::Count(0)).unwrap();
    let (mut rays, mut cone_bad, mut lin_bad, mut behind) = (0, 0, 0, 0);
    let (mut fetch_c, mut fetch_l) = (0u64, 0u64);
    for angle in [0.0, 45.0, 70.0] {
        for j in 0..40 {
            for i in 0..40 {
                let target = [(i as f64 + 0.37) / 40.0, (j as f64 + 0.61) / 40.0];
                let Some(ray) = PrismRay::aimed(s.width, s.height, s.depth, target, angle, -60.0)
                else {
                    continue;
                };
                rays += 1;
                let ex = tracer.trace(&ray);
                let c = march(s, &ray, Method::Cone, &params);
                let l = march(s, &ray, Method::Linear, &params);
                cone_bad += (c.hit != ex.hit) as usize;
                lin_bad += (l.hit != ex.hit) as usize;
                fetch_c += (c.height_fetches + c.zone_fetches) as u64;
                fetch_l += l.height_fetches as u64;
                if c.hit && ex.hit && c.alpha as f64 > ex.alpha + params.delta() as f64 {
                    behind += 1;
                }
                if l.hit {
                    assert!(c.hit, "{what}: linear hits, cone misses ({ray:?})");
                }
            }
        }
    }
    eprintln!(
        "{what}: {rays} rays; hit/miss vs exact: cone {cone_bad}, linear {lin_bad}; cone hits more than Δ behind the exact hit: {behind}; fetches/ray cone {:.1} linear {:.1}",
        fetch_c as f64 / rays as f64,
        fetch_l as f64 / rays as f64
    );
    assert!(
        cone_bad <= lin_bad,
        "{what}: cone {cone_bad} > linear {lin_bad}"
    );
    assert!(
        behind * 100 <= rays,
        "{what}: {behind} of {rays} far behind"
    );
}

#[test]
fn brick_and_cube_disagree_with_exact_no_more_than_linear() {
    disagreements(&bundle("brick.png", false), "brick");
    disagreements(&bundle("cube_depth.png", true), "cube");
}

/// Stiff cases (issue 5's list) for cone: a full-height plateau entered through
/// the lid, a 1-texel needle, grazing rays over a flat map, 1×1 maps.
#[test]
fn stiff_plateau_needle_grazing_and_one_texel() {
    let p = MarchParams::new(75.0, 8, Skips::Count(0)).unwrap();
    // Plateau at exactly 1.0: a lid entry is on the surface, a hit at α = 0.
    let s = Surface::from_heights(8, 8, view::Border::Clamp, vec![1.0; 64], 0.1).with_cone();
    let ray = PrismRay::clip([0.3, 0.6, 2.0], [0.2, 0.1, -1.0]).unwrap();
    let r = march_cone(&s, &ray, &p);
    assert!(r.hit && r.alpha == 0.0 && !r.capped, "{r:?}");
    // Needle: one texel at 1.0 on a 0 floor; straight down its centre hits
    // the tip, beside it the floor.
    let mut h = vec![0.0f32; 15 * 15];
    h[7 * 15 + 7] = 1.0;
    let s = Surface::from_heights(15, 15, view::Border::Clamp, h, 0.1).with_cone();
    let ray = PrismRay::clip([7.5 / 15.0, 7.5 / 15.0, 2.0], [0.0, 0.0, -1.0]).unwrap();
    let r = march_cone(&s, &ray, &p);
    assert!(r.hit && (r.point[2] - 1.0).abs() < 1e-3, "{r:?}");
    let ray = PrismRay::clip([2.5 / 15.0, 11.5 / 15.0, 2.0], [0.0, 0.0, -1.0]).unwrap();
    let r = march_cone(&s, &ray, &p);
    assert!(r.hit && r.point[2].abs() < 1e-3, "{r:?}");
    // Away from the needle the cones are wide: fewer samples than linear.
    let l = march_linear(&s, &ray, &p);
    assert!(r.height_fetches < l.height_fetches, "{r:?} vs {l:?}");
    // Grazing over a flat map at 0.5: d_z = 0 above it misses, not capped;
    // just below the lid from a side wall, same.
    let s = Surface::from_heights(4, 4, view::Border::Wrap, vec![0.5; 16], 0.1).with_cone();
    for z in [0.75f32, 0.999] {
        let ray = PrismRay::clip([-0.5, 0.3, z], [1.0, 0.2, 0.0]).unwrap();
        let r = march_cone(&s, &ray, &p);
        assert!(!r.hit && !r.capped && r.alpha.is_finite(), "{r:?}");
    }
    // 1×1 maps, both borders: a constant surface.
    for border in [view::Border::Wrap, view::Border::Clamp] {
        let s = Surface::from_heights(1, 1, border, vec![0.25], 0.1).with_cone();
        let ray = PrismRay::clip([0.1, 0.9, 1.2], [0.3, -0.3, -1.0]).unwrap();
        let r = march_cone(&s, &ray, &p);
        let e = ExactTracer::new(&s).trace(&ray);
        assert_eq!(r.hit, e.hit);
        if r.hit {
            assert!((r.alpha as f64 - e.alpha).abs() < 1e-3, "{r:?} {e:?}");
        }
    }
}
