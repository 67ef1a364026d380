//! Shared checks of the stiff and extreme case suite (issue 5): build a
//! surface with zone maps, aim rays at it from given angles, and assert for
//! every marcher setting and the exact oracle the invariants that must hold on
//! any input — no NaN or Inf, every loop within its cap, no intersection lost
//! to a skip (the zones segment contains the exact first hit, and skipping
//! never changes a hit/miss decision of the same grid), hits at or below the
//! surface. Each test file picks the maps and views it stresses.
#![allow(dead_code)]

use view::cpu::ExactTracer;
use view::cpu::{march, MarchResult};
use view::low_level::march::{zones_segment, ZoneMode, MAX_REFINE, MAX_SKIPS, MAX_STEPS};
use view::{Border, PrismRay, Surface, ZoneMap};
use view::{MarchParams, Method, Skips};

/// Window radius of design §2: `R = ceil(δ·N + 0.5)` texels (mapgen's, the
/// one that builds bundles).
pub fn radius(delta: f32, n: usize) -> usize {
    mapgen::radius(delta as f64, n)
}

/// Zone maps for `deltas` from mapgen's separable max/min filter (the same
/// code that builds bundles), as the renderer reads them (f32 planes; no
/// quantization, so no directed rounding is needed). `erosion` adds the
/// erosion map too.
pub fn with_zones(mut s: Surface, deltas: &[f32], erosion: bool) -> Surface {
    let (w, h) = (s.width, s.height);
    let mut dil = vec![[0.0f32; 4]; w * h];
    let mut ero = vec![[0.0f32; 4]; w * h];
    for (c, &d) in deltas.iter().enumerate() {
        let (mx, mn) = mapgen::max_min_2d(&s.heights, w, h, radius(d, w), radius(d, h), s.border);
        for k in 0..w * h {
            dil[k][c] = mx[k];
            ero[k][c] = mn[k];
        }
    }
    s.dilation = Some(ZoneMap::new(w, h, deltas, dil).expect("valid zone map"));
    s.erosion = erosion.then(|| ZoneMap::new(w, h, deltas, ero).expect("valid zone map"));
    with_cone_if_small(s)
}

/// Adds the cone map mapgen builds (`Surface::with_cone`) to maps of at most
/// 2²⁰ texels (the 8192² case would spend a minute on it), so that every
/// stiff case also runs `cone` through [`check_ray`].
pub fn with_cone_if_small(s: Surface) -> Surface {
    if s.cone.is_none() && s.width * s.height <= 1 << 20 {
        s.with_cone()
    } else {
        s
    }
}

/// Naive zone map (max or min over the full window, border-resolved), to
/// cross-check [`with_zones`] on small maps.
pub fn brute_zone(s: &Surface, delta: f32, dilation: bool) -> Vec<f32> {
    let (rs, rt) = (
        radius(delta, s.width) as i64,
        radius(delta, s.height) as i64,
    );
    let mut out = Vec::with_capacity(s.width * s.height);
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
            out.push(v);
        }
    }
    out
}

/// A ray aimed at the base point `(s, t, 0)` from `angle_deg` off the normal
/// and azimuth `azimuth_deg` (0° looks along +s, 90° along +t), with the
/// world-to-prism scaling of design §1 (`y·W/H`, `Z/depth`). The origin is
/// far enough back to lie outside the prism.
pub fn aimed_ray(
    s: &Surface,
    target: [f32; 2],
    angle_deg: f64,
    azimuth_deg: f64,
) -> Option<PrismRay> {
    PrismRay::aimed(
        s.width,
        s.height,
        s.depth,
        target.map(f64::from),
        angle_deg,
        azimuth_deg,
    )
}

/// Marcher settings every ray is run through: low and high sample rates,
/// refinements, and every skip mode.
pub fn settings() -> Vec<(Method, MarchParams)> {
    let mut v = Vec::new();
    for samples in [10.0f32, 75.0, 200.0] {
        v.push((
            Method::Linear,
            MarchParams::new(samples, 0, Skips::Count(0)).unwrap(),
        ));
        v.push((
            Method::Pom,
            MarchParams::new(samples, 0, Skips::Count(0)).unwrap(),
        ));
        for refine in [0, 2, 8] {
            v.push((
                Method::Relief,
                MarchParams::new(samples, refine, Skips::Count(0)).unwrap(),
            ));
            for skips in [
                Skips::Count(0),
                Skips::Count(1),
                Skips::Count(2),
                Skips::Count(4),
                Skips::UntilNoProgress,
            ] {
                let p = MarchParams::new(samples, refine, skips).unwrap();
                v.push((Method::Zones, p.with_zone_mode(ZoneMode::Ends)));
                if matches!(skips, Skips::Count(2) | Skips::UntilNoProgress) {
                    v.push((Method::Zones, p.with_zone_mode(ZoneMode::Reprobe)));
                    v.push((Method::Zones, p.with_zone_mode(ZoneMode::Boxes)));
                }
            }
        }
    }
    v
}

/// Tallies of a checked set of rays (to assert the suite exercised what it meant to).
#[derive(Debug, Default, Clone, Copy)]
pub struct Tally {
    /// Rays that entered the prism.
    pub rays: usize,
    /// Rays the oracle says hit.
    pub exact_hits: usize,
    /// Zones segments checked against an exact hit.
    pub segments_checked: usize,
    /// Zones runs where the skip budget (until no progress) reached its cap.
    pub skip_caps: usize,
    /// Method runs (all settings) that missed an exact hit (a weakness, not a bug).
    pub method_misses: usize,
    /// Forward skips that made progress, summed (shows the zones did something).
    pub forward_skips: u64,
    /// Cone runs checked against linear at the same samples.
    pub cone_checked: usize,
}

/// `f(α)` in f64 on the f32 ray and texels (bilinear of design §1).
pub fn f64_at(s: &Surface, ray: &PrismRay, a: f64) -> f64 {
    let p: [f64; 3] = std::array::from_fn(|k| ray.entry[k] as f64 + a * ray.dir[k] as f64);
    let x = p[0] * s.width as f64 - 0.5;
    let y = p[1] * s.height as f64 - 0.5;
    let (i0, j0) = (x.floor(), y.floor());
    let (fx, fy) = (x - i0, y - j0);
    let (i0, j0) = (i0 as i64, j0 as i64);
    let t = |i, j| s.texel(i, j) as f64;
    let top = t(i0, j0) + (t(i0 + 1, j0) - t(i0, j0)) * fx;
    let bot = t(i0, j0 + 1) + (t(i0 + 1, j0 + 1) - t(i0, j0 + 1)) * fx;
    p[2] - (top + (bot - top) * fy)
}

fn finite_result(r: &MarchResult) -> bool {
    r.alpha.is_finite() && r.point.iter().all(|v| v.is_finite())
}

/// `cone` on a surface with a cone map: finite, within its caps, never
/// behind linear at the same samples (a hit wherever linear hits, its first
/// sample below no later), hits on or below the surface.
pub fn check_cone_ray(s: &Surface, ray: &PrismRay, what: &str, tally: &mut Tally) {
    let tol = 4.0 * (s.width + s.height) as f64 / (1u64 << 24) as f64 + 1e-6;
    for samples in [10.0f32, 75.0, 200.0] {
        let p0 = MarchParams::new(samples, 0, Skips::Count(0)).unwrap();
        let lin = march(s, ray, Method::Linear, &p0);
        let c0 = march(s, ray, Method::Cone, &p0);
        let c8 = march(
            s,
            ray,
            Method::Cone,
            &MarchParams::new(samples, 8, Skips::Count(0)).unwrap(),
        );
        let tag = format!("{what}: cone s{samples}");
        for r in [&c0, &c8] {
            assert!(finite_result(r), "{tag}: non-finite result {r:?}");
            assert!(!r.capped, "{tag}: a loop reached its cap: {r:?}");
            assert!(
                r.iterations <= MAX_STEPS + MAX_REFINE && r.zone_fetches <= MAX_STEPS,
                "{tag}: beyond the caps {r:?}"
            );
            if r.hit {
                assert!(r.alpha >= 0.0 && r.alpha <= ray.alpha_exit, "{tag}: {r:?}");
                let f = f64_at(s, ray, r.alpha as f64);
                assert!(f <= tol, "{tag}: hit point {f} above the surface");
            }
        }
        assert_eq!(c0.hit, c8.hit, "{tag}: refinement changed hit/miss");
        if lin.hit {
            tally.cone_checked += 1;
            assert!(
                c0.hit,
                "{tag}: linear hits at {}, cone misses ({ray:?})",
                lin.alpha
            );
            assert!(
                c0.alpha <= lin.alpha,
                "{tag}: cone's first sample below {} after linear's {} ({ray:?})",
                c0.alpha,
                lin.alpha
            );
        }
    }
}

/// Runs every setting and the oracle on `ray` and asserts the invariants.
/// `what` names the case in failure messages (and `cone`'s checks, when the
/// surface has a cone map).
pub fn check_ray(s: &Surface, tracer: &ExactTracer, ray: &PrismRay, what: &str, tally: &mut Tally) {
    if s.cone.is_some() {
        check_cone_ray(s, ray, what, tally);
    }
    assert!(
        ray.entry
            .iter()
            .chain(ray.dir.iter())
            .all(|v| v.is_finite())
            && ray.alpha_exit.is_finite(),
        "{what}: non-finite clipped ray {ray:?}"
    );
    tally.rays += 1;
    let ex = tracer.trace(ray);
    assert!(
        ex.alpha.is_finite() && ex.point.iter().all(|v| v.is_finite()),
        "{what}: oracle returned non-finite {ex:?}"
    );
    let ax = ray.alpha_exit as f64;
    if ex.hit {
        tally.exact_hits += 1;
        assert!(
            ex.alpha >= 0.0 && ex.alpha <= ax + 1e-9,
            "{what}: oracle hit outside [0, α_X]: {ex:?} {ray:?}"
        );
    }
    // Zones segments: the exact first hit lies in [α1, α2] for every skip mode.
    for skips in [
        Skips::Count(1),
        Skips::Count(2),
        Skips::Count(4),
        Skips::UntilNoProgress,
    ] {
        let seg = zones_segment(s, ray, skips);
        assert!(
            seg.alpha1.is_finite() && seg.alpha2.is_finite(),
            "{what}: non-finite segment {seg:?}"
        );
        tally.forward_skips += seg.forward as u64;
        if ex.hit {
            tally.segments_checked += 1;
            assert!(!seg.empty, "{what}: skips {skips:?} emptied the segment but the exact hit is at α = {} ({ray:?}, {seg:?})", ex.alpha);
            assert!(
                seg.alpha1 as f64 <= ex.alpha + 1e-9 && ex.alpha <= seg.alpha2 as f64 + 1e-9,
                "{what}: skips {skips:?}: exact hit α = {} outside the zones segment [{}, {}] ({ray:?})",
                ex.alpha,
                seg.alpha1,
                seg.alpha2
            );
        }
    }
    // Every setting: finite, capped loops, consistent with 0 skips and with the surface.
    let cap = MAX_STEPS + MAX_REFINE + 2 * MAX_SKIPS + 4;
    let mut zero_skip_hit: Option<bool> = None;
    for (method, params) in settings() {
        let r = march(s, ray, method, &params);
        let tag = format!(
            "{what}: {} s{} r{} {:?} {}",
            method.name(),
            params.samples,
            params.refine,
            params.skips,
            params.zone_mode.name()
        );
        assert!(finite_result(&r), "{tag}: non-finite result {r:?}");
        assert!(
            r.iterations <= cap,
            "{tag}: {} iterations exceed the caps ({cap})",
            r.iterations
        );
        assert!(
            r.height_fetches <= cap,
            "{tag}: {} height fetches exceed the caps",
            r.height_fetches
        );
        // Probes between samples (reprobe, boxes) stop at MAX_STEPS zone fetches.
        let zcap = if params.zone_mode == ZoneMode::Ends {
            2 * MAX_SKIPS + 2
        } else {
            2 * MAX_SKIPS + MAX_STEPS + 2
        };
        assert!(
            r.zone_fetches <= zcap,
            "{tag}: {} zone fetches exceed the skip caps",
            r.zone_fetches
        );
        if method == Method::Zones && params.skips != Skips::Count(0) {
            // Every skip taken (end skips and probes between samples) is clear
            // of the surface by the f64 referee.
            if let Err(e) = crate::march_safety::check_logged(s, ray, &params) {
                panic!("{tag}: {e} ({ray:?})");
            }
        }
        if r.hit {
            assert!(
                r.alpha >= 0.0 && r.alpha <= ray.alpha_exit,
                "{tag}: hit α = {} outside [0, α_X = {}]",
                r.alpha,
                ray.alpha_exit
            );
        }
        match params.skips {
            Skips::UntilNoProgress => tally.skip_caps += r.capped as usize,
            // A fixed budget never hits the skip cap, and ≤ 200 samples over a
            // path ≤ √3 never reach MAX_STEPS.
            _ => assert!(!r.capped, "{tag}: a loop reached its cap: {r:?}"),
        }
        if matches!(method, Method::Linear | Method::Relief) && r.hit {
            // The reported point is a sample that evaluated on or below the
            // surface in f32. The f32 texel coordinate `s·W − 0.5` carries an
            // absolute error up to ~ulp(W) ≈ W·2⁻²⁴ (plus the ray point's
            // rounding), which moves the bilinear weights by that much, so the
            // f64 referee may see the point above by up to about that times the
            // largest texel step (≤ 1): 4·(W + H)·2⁻²⁴ covers it.
            let tol = 4.0 * (s.width + s.height) as f64 / (1u64 << 24) as f64 + 1e-6;
            let f = f64_at(s, ray, r.alpha as f64);
            assert!(
                f <= tol,
                "{tag}: hit point is {f} above the surface (tolerance {tol})"
            );
        }
        if ex.hit && !r.hit {
            tally.method_misses += 1;
        }
        if method == Method::Zones {
            match params.skips {
                Skips::Count(0) => zero_skip_hit = Some(r.hit),
                _ => {
                    // Same grid, so skipping must not change the decision.
                    let z0 = zero_skip_hit.expect("0 skips runs first");
                    assert_eq!(
                        r.hit, z0,
                        "{tag}: hit/miss differs from 0 skips ({ray:?}, exact {ex:?})"
                    );
                }
            }
        }
    }
}

/// Aims rays at a `n × n` grid of base points (texel centres, edges and
/// corners all included when `n` is a multiple of the map size plus one) for
/// each angle and azimuth, and checks each.
pub fn check_views(s: &Surface, what: &str, n: usize, angles: &[f64], azimuths: &[f64]) -> Tally {
    // Every stiff map also runs `cone`, with the cone map mapgen builds for it.
    let with_cone;
    let s = if s.cone.is_none() && s.width * s.height <= 1 << 20 {
        with_cone = s.clone().with_cone();
        &with_cone
    } else {
        s
    };
    let tracer = ExactTracer::new(s);
    let mut tally = Tally::default();
    for &a in angles {
        for &z in azimuths {
            for j in 0..n {
                for i in 0..n {
                    let target = [i as f32 / (n - 1) as f32, j as f32 / (n - 1) as f32];
                    if let Some(ray) = aimed_ray(s, target, a, z) {
                        check_ray(
                            s,
                            &tracer,
                            &ray,
                            &format!("{what} angle {a} az {z} target {target:?}"),
                            &mut tally,
                        );
                    }
                }
            }
        }
    }
    tally
}

/// A map from a function of the texel index.
pub fn map(
    w: usize,
    h: usize,
    border: Border,
    depth: f32,
    f: impl Fn(usize, usize) -> f32,
) -> Surface {
    let heights = (0..w * h).map(|k| f(k % w, k / w)).collect();
    Surface::from_heights(w, h, border, heights, depth)
}

/// Deterministic white noise in `[0, 1]` (xorshift; the same on every machine).
pub fn noise(seed: u64) -> impl Fn(usize, usize) -> f32 {
    move |i, j| {
        let mut x = seed ^ ((i as u64) << 32 | j as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        x ^= x >> 33;
        x = x.wrapping_mul(0xff51_afd7_ed55_8ccd);
        x ^= x >> 33;
        x = x.wrapping_mul(0xc4ce_b9fe_1a85_ec53);
        x ^= x >> 33;
        (x >> 40) as f32 / (1u64 << 24) as f32
    }
}
