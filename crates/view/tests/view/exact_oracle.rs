//! The exact tracer against independent references on small random maps:
//! brute-force dense sampling with bisection for every ray, and the
//! piecewise-linear exact solution for rays with `d_s = 0` or `d_t = 0`.
//!
//! Tolerances. Dense sampling with step Δ misses dips of `f` narrower than Δ,
//! so it can only bound the oracle from one side: (1) where a sample is below
//! the surface the oracle hits no later than that sample (nor later than the
//! bisected crossing, 1e-12 slack for f64 rounding of two evaluation orders);
//! (2) the oracle's hit is a real contact, `|f(α_hit)| ≤ 1e-9`; (3) where
//! the oracle is earlier than the dense bracket (a dip the samples jumped),
//! the samples around it obey the Lipschitz bound of `f`:
//! `f(α_j) ≤ |f(α_hit)| + L·Δ` with `L = |d_z| + W|d_s| + H|d_t|` (heights
//! span at most 1 per texel, so `|∂M/∂x| ≤ 1` in texel units).

use crate::exact_support::*;
use proptest::prelude::*;
use view::cpu::ExactTracer;
use view::{Border, PrismRay, Surface};

const SAMPLES: usize = 100_000;

fn check(surf: &Surface, tracer: &ExactTracer, ray: &PrismRay) -> Result<(), String> {
    check_n(surf, tracer, ray, SAMPLES)
}

/// All the checks of the module docs with `samples` dense samples.
fn check_n(
    surf: &Surface,
    tracer: &ExactTracer,
    ray: &PrismRay,
    samples: usize,
) -> Result<(), String> {
    let got = tracer.trace(ray);
    let (e, d, ax) = ray64(ray);
    let ctx = || {
        format!(
            "map {}x{} {:?} ray {:?} -> {:?}",
            surf.width, surf.height, surf.border, ray, got
        )
    };
    if !got.alpha.is_finite() || got.point.iter().any(|v| !v.is_finite()) {
        return Err(format!("non-finite result: {}", ctx()));
    }
    let want_point = [
        e[0] + got.alpha * d[0],
        e[1] + got.alpha * d[1],
        e[2] + got.alpha * d[2],
    ];
    if got.point != want_point {
        return Err(format!("point is not E + α·d: {}", ctx()));
    }
    let dn = dense(surf, ray, samples);
    if dn.enters_below {
        if got.hit {
            return Err(format!("f(0) < 0 must be a miss: {}", ctx()));
        }
        return Ok(());
    }
    if got.hit {
        if got.alpha < 0.0 || got.alpha > ax {
            return Err(format!("hit outside [0, α_X]: {}", ctx()));
        }
        let fh = f_ref(surf, ray, got.alpha);
        if fh.abs() > 1e-9 {
            return Err(format!("hit is not on the surface, f = {fh:e}: {}", ctx()));
        }
    } else if got.alpha != ax {
        return Err(format!("a miss reports α_X: {}", ctx()));
    }
    if let (Some(k), Some(b)) = (dn.first, dn.bisected) {
        let ak = if k == samples { ax } else { k as f64 * dn.step };
        if !got.hit {
            return Err(format!(
                "dense sample {k} (α = {ak}) is below the surface but the oracle misses: {}",
                ctx()
            ));
        }
        if got.alpha > ak + 1e-12 || got.alpha > b + 1e-12 {
            return Err(format!(
                "oracle later than dense (sample α {ak}, bisected {b}): {}",
                ctx()
            ));
        }
    }
    if got.hit {
        // Earlier than the dense bracket: a dip between samples; Lipschitz check.
        let bracket_lo = dn
            .first
            .map(|k| k.saturating_sub(1) as f64 * dn.step)
            .unwrap_or(f64::INFINITY);
        if got.alpha < bracket_lo {
            let lip = d[2].abs() + surf.width as f64 * d[0].abs() + surf.height as f64 * d[1].abs();
            let j = (got.alpha / dn.step).floor();
            let fh = f_ref(surf, ray, got.alpha).abs();
            for a in [j * dn.step, ((j + 1.0) * dn.step).min(ax)] {
                let fa = f_ref(surf, ray, a);
                if fa > fh + lip * dn.step + 1e-12 {
                    return Err(format!(
                        "hit at {} is in no dip: f({a}) = {fa}: {}",
                        got.alpha,
                        ctx()
                    ));
                }
            }
        }
    }
    // Rays with one zero horizontal component: the piecewise-linear exact answer.
    if d[0] == 0.0 || d[1] == 0.0 {
        let pl = piecewise_linear_hit(surf, ray);
        match pl {
            Some(a) if !got.hit || (got.alpha - a).abs() > 1e-9 => {
                return Err(format!("piecewise-linear reference hits at {a}: {}", ctx()));
            }
            None if got.hit => return Err(format!("piecewise-linear reference misses: {}", ctx())),
            _ => {}
        }
    }
    Ok(())
}

fn size_strategy() -> impl Strategy<Value = (usize, usize)> {
    prop_oneof![
        Just((1, 1)),
        (1usize..=9).prop_map(|n| (1, n)),
        (1usize..=9).prop_map(|n| (n, 1)),
        Just((3, 5)),
        (1usize..=12, 1usize..=12),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 384, ..ProptestConfig::default() })]

    /// Random maps of every kind and size, eight random rays of every kind each.
    #[test]
    fn oracle_agrees_with_dense_sampling(
        kind in 0usize..MAP_KINDS,
        (w, h) in size_strategy(),
        wrap in any::<bool>(),
        seed in any::<u64>(),
        rays in proptest::collection::vec((0usize..RAY_KINDS, proptest::array::uniform8(0.0f64..1.0)), 8),
    ) {
        let border = if wrap { Border::Wrap } else { Border::Clamp };
        let surf = make_map(kind, w, h, border, seed);
        let tracer = ExactTracer::new(&surf);
        for (rk, p) in rays {
            if let Some(ray) = make_ray(rk, p, w, h) {
                check(&surf, &tracer, &ray).map_err(TestCaseError::fail)?;
            }
        }
    }
}

/// A 64×48 noise map (deep pyramid, long walks) against dense sampling.
#[test]
fn larger_map_with_deep_pyramid() {
    for (seed, border) in [(1u64, Border::Wrap), (2, Border::Clamp)] {
        let surf = make_map(8, 64, 48, border, seed);
        let noisy = make_map(0, 64, 48, border, seed);
        for s in [&surf, &noisy] {
            let tracer = ExactTracer::new(s);
            let mut rng = Rng(seed ^ 0xABCD);
            let mut n = 0;
            while n < 150 {
                let p = std::array::from_fn(|_| rng.unit());
                if let Some(ray) = make_ray((rng.next_u64() % RAY_KINDS as u64) as usize, p, 64, 48)
                {
                    check(s, &tracer, &ray).unwrap_or_else(|e| panic!("{e}"));
                    n += 1;
                }
            }
        }
    }
}

/// A 256² map (9-level pyramid, walks of hundreds of cells): smooth and
/// 8-bit noise, both borders, against dense sampling at 4·10^5 samples
/// (step ≤ 4.4e−6, a cell is 3.9e−3 wide).
#[test]
fn big_map_spot_check() {
    for (kind, border) in [(8usize, Border::Wrap), (9, Border::Clamp)] {
        let surf = make_map(kind, 256, 256, border, 7);
        let tracer = ExactTracer::new(&surf);
        let mut rng = Rng(99 + kind as u64);
        let mut n = 0;
        while n < 40 {
            let p = std::array::from_fn(|_| rng.unit());
            if let Some(ray) = make_ray((rng.next_u64() % RAY_KINDS as u64) as usize, p, 256, 256) {
                check_n(&surf, &tracer, &ray, 400_000).unwrap_or_else(|e| panic!("{e}"));
                n += 1;
            }
        }
    }
}
