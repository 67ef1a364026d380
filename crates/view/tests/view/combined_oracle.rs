//! `combined` (the exact traversal that takes every certified step: zone
//! boxes, cones, max-mip blocks, then the exact patch solve; design §13)
//! against judges that do not share its rules:
//!
//! * the **exact oracle** (`view::low_level::exact`, an f64 DDA over the bilinear cells
//!   with its own pyramid and patch solver) through `maxmip_oracle`'s judge
//!   (the f32 criterion derived there: the answer is the exact first hit of
//!   a surface within `ε_f = (3(W + H) + 16)·2⁻²⁴` of the true one; no cap,
//!   nothing non-finite);
//! * the **f64 referee** of `common` (the piecewise-quadratic `f` along the
//!   same f32 ray, exact up to f64 rounding) for every certified step the
//!   traversal logs (zone and cone steps): `f > 0` on `[from, to]`, as
//!   `march_safety` requires of the zone skips (the entry `α = 0` may touch,
//!   `f ≥ min(f(0), 0)`).
//!
//! The zone maps are brute force over the stored heights (`common::brute_zone`,
//! not mapgen's van Herk filter), the pyramid and cone map mapgen's (their own
//! oracles are `maxmip_oracle::pyramid_bounds_the_patches_it_claims` and
//! `march_cone`). Maps: random and adversarial (`exact_support::make_map`: noise,
//! spikes, ridges, cliffs, flat, checkerboards, all 0, all 1, smooth, 8-bit
//! ties; `common::map_strategy`: unorm8 ties with ray and zone heights), both
//! borders, every subset of the optional maps (dilation, cone). Negative
//! controls show the judges can fail: a dilation map lowered by 0.05 and a
//! cone map widened ×4 are caught.

// `!(a > b)` is deliberate: it is true when either side is NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::common::{f64_at, f_range, map_strategy, ray_strategy, with_zones};
use crate::exact_support::{make_map, make_ray, Rng, MAP_KINDS, RAY_KINDS};
use crate::maxmip_oracle::{
    agrees, fan_with, grid_targets, judge, size_strategy, stiff_cases, STIFF_ANGLES,
};
use proptest::prelude::*;
use view::cpu::ExactTracer;
use view::cpu::{march, MarchResult};
use view::low_level::march::{march_combined, march_combined_logged, march_maxmip};
use view::{Border, PrismRay, Surface};
use view::{Certificates, MarchParams, Method, Skips};

/// The parameters `--method combined` uses (samples and refine are unused).
fn params() -> MarchParams {
    MarchParams::new(100.0, 0, Skips::Count(0))
        .unwrap()
        .with_certificates(Certificates::All)
}

/// `s` with the pyramid and, by `maps` (bit 0 dilation and erosion at
/// `deltas`, bit 1 the cone map), the optional maps.
fn with_maps(s: Surface, maps: u8, deltas: &[f32]) -> Surface {
    let mut s = s.with_maxmip();
    if maps & 1 != 0 {
        s = with_zones(s, deltas);
    }
    if maps & 2 != 0 {
        s = s.with_cone();
    }
    s
}

/// Every logged certified step is strictly above the surface in f64.
fn steps_are_clear(s: &Surface, ray: &PrismRay) -> Result<(), String> {
    let (got, log) = march_combined_logged(s, ray, &params());
    let f0 = f64_at(s, ray, 0.0);
    for rec in &log {
        if !(rec.to > rec.from) || !rec.to.is_finite() {
            return Err(format!("step without progress {rec:?}: {got:?}"));
        }
        let end = f64::from(rec.to.min(ray.alpha_exit));
        let (lo, _) = f_range(s, ray, f64::from(rec.from), end);
        let floor = if rec.from == 0.0 { f0.min(0.0) } else { 0.0 };
        if !(lo > floor - 1e-12) || (rec.from > 0.0 && !(lo > 0.0)) {
            return Err(format!(
                "{}x{} {:?}: certified step {rec:?} meets the surface, min f = {lo:e}; ray {ray:?}",
                s.width, s.height, s.border
            ));
        }
    }
    Ok(())
}

const DELTAS: [&[f32]; 4] = [
    &[1.0 / 32.0, 1.0 / 16.0, 1.0 / 8.0, 1.0 / 4.0],
    &[0.004],
    &[0.3, 0.0625],
    &[0.125, 0.6, 0.03],
];

proptest! {
    #![proptest_config(ProptestConfig { cases: 320, ..ProptestConfig::default() })]

    /// Random maps of every kind, size and border, every subset of the
    /// optional maps, eight random rays of every kind: the judge on each.
    #[test]
    fn combined_agrees_with_the_exact_oracle(
        kind in 0usize..MAP_KINDS,
        (w, h) in size_strategy(),
        wrap in any::<bool>(),
        seed in any::<u64>(),
        maps in 0u8..4,
        dk in 0usize..4,
        rays in proptest::collection::vec((0usize..RAY_KINDS, proptest::array::uniform8(0.0f64..1.0)), 8),
    ) {
        let border = if wrap { Border::Wrap } else { Border::Clamp };
        let surf = with_maps(make_map(kind, w, h, border, seed), maps, DELTAS[dk]);
        let tracer = ExactTracer::new(&surf);
        for (rk, p) in rays {
            if let Some(ray) = make_ray(rk, p, w, h) {
                let got = march_combined(&surf, &ray, &params());
                judge(&surf, &tracer, &ray, &got).map_err(TestCaseError::fail)?;
                steps_are_clear(&surf, &ray).map_err(TestCaseError::fail)?;
            }
        }
    }

    /// The other generators: unorm8 ties between heights, zone values and
    /// ray heights, random zone sizes, rays through texel edges, grazing,
    /// vertical, rising, starting on the surface.
    #[test]
    fn combined_agrees_on_tied_maps_and_edge_rays(
        s in map_strategy(),
        deltas in crate::common::deltas_strategy(),
        maps in 0u8..4,
        rays in proptest::collection::vec(ray_strategy(), 8),
    ) {
        let surf = with_maps(s, maps, &deltas);
        let tracer = ExactTracer::new(&surf);
        for (kind, o, d, g) in rays {
            if let Some(ray) = crate::common::make_ray(&surf, kind, o, d, g) {
                let got = march_combined(&surf, &ray, &params());
                judge(&surf, &tracer, &ray, &got).map_err(TestCaseError::fail)?;
                steps_are_clear(&surf, &ray).map_err(TestCaseError::fail)?;
            }
        }
    }
}

/// The sample images as mapgen stores them, with every map `combined` reads:
/// 16-bit heights, the pyramid, the cone map, dilation and erosion at the
/// default four δ (mapgen's van Herk filters, checked against brute force by
/// mapgen's own tests; brute force here would take minutes at 512²).
fn sample_all(name: &str, invert: bool) -> Surface {
    static BRICK: std::sync::OnceLock<Surface> = std::sync::OnceLock::new();
    if name == "brick.png" && !invert {
        return BRICK.get_or_init(|| build_sample(name, invert)).clone();
    }
    build_sample(name, invert)
}

fn build_sample(name: &str, invert: bool) -> Surface {
    let src = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../testdata")
        .join(name);
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("b");
    let mut opts = mapgen::BuildOptions::default();
    opts.maps = vec![
        mapgen::MapKind::HeightNormal,
        mapgen::MapKind::Dilation,
        mapgen::MapKind::Erosion,
        mapgen::MapKind::MaxMip,
        mapgen::MapKind::Cone,
    ];
    opts.decode.invert = invert;
    mapgen::build(&src, &out, &opts, &|_| {}).unwrap();
    let s = view::load_surface(&out, None).unwrap();
    assert!(s.maxmip.is_some() && s.dilation.is_some() && s.cone.is_some());
    s
}

/// Counts over many rays of one marcher.
#[derive(Default)]
struct Tally {
    n: u32,
    bad: u32,
    fetches: u64,
}

/// 3000 random rays over brick and the inverted cube: every answer passes
/// the judge and its steps the referee; plain disagreements (hit/miss or
/// `|Δα| > 1e-4`, i.e. grazes inside `ε_f`) are no more than maxmip's on the
/// same rays, and the certificates pay: fewer fetches than maxmip.
#[test]
fn brick_and_cube_against_the_oracle() {
    for (name, invert) in [("brick.png", false), ("cube_depth.png", true)] {
        let s = sample_all(name, invert);
        let tracer = ExactTracer::new(&s);
        let mut rng = Rng(0xC0B1 ^ invert as u64);
        let (mut c, mut m) = (Tally::default(), Tally::default());
        while c.n < 3000 {
            let p = std::array::from_fn(|_| rng.unit());
            let kind = (rng.next_u64() % RAY_KINDS as u64) as usize;
            let Some(ray) = make_ray(kind, p, s.width, s.height) else {
                continue;
            };
            let want = tracer.trace(&ray);
            let got = march_combined(&s, &ray, &params());
            judge(&s, &tracer, &ray, &got).unwrap_or_else(|e| panic!("{name}: {e}"));
            steps_are_clear(&s, &ray).unwrap_or_else(|e| panic!("{name}: {e}"));
            let mm = march_maxmip(&s, &ray, &params());
            for (t, r) in [(&mut c, &got), (&mut m, &mm)] {
                t.n += 1;
                t.bad += u32::from(!agrees(r, &want));
                t.fetches += u64::from(r.height_fetches + r.zone_fetches);
            }
        }
        println!(
            "{name}: {} rays; combined {} plain disagreements, {:.2} fetches/ray; maxmip {}, {:.2}",
            c.n,
            c.bad,
            c.fetches as f64 / c.n as f64,
            m.bad,
            m.fetches as f64 / m.n as f64
        );
        assert!(
            c.bad <= m.bad.max(c.n / 100),
            "{name}: {} of {} disagree",
            c.bad,
            c.n
        );
        assert!(c.fetches < m.fetches, "{name}: the certificates do not pay");
    }
}

/// The stiff maps of `maxmip_oracle` (needles, 1×1, strips, a full-height
/// plateau, checkerboard, spikes, cliff) with every map, fans of rays from
/// straight down to 89.9°, both borders, judged.
#[test]
fn stiff_maps_and_grazing_rays() {
    for border in [Border::Wrap, Border::Clamp] {
        for (name, s, targets) in stiff_cases(border) {
            for maps in 0u8..4 {
                let s = with_maps(s.clone(), maps, DELTAS[(maps as usize) % 4]);
                let n = fan_with(name, &s, &targets, &STIFF_ANGLES, &|s, r| {
                    steps_are_clear(s, r).unwrap_or_else(|e| panic!("{name}: {e}"));
                    march_combined(s, r, &params())
                });
                assert!(n > 0, "{name}: no ray");
            }
        }
    }
}

/// `--method combined` is `march` of `Method::MaxMip` with every
/// certificate: the dispatch reaches the traversal (its fetch counts, not
/// maxmip's), and `Certificates::Pyramid` is plain maxmip.
#[test]
fn the_dispatch_reaches_the_traversal() {
    let s = sample_all("brick.png", false);
    let plain = MarchParams::new(100.0, 0, Skips::Count(0)).unwrap();
    let mut differ = 0;
    for t in grid_targets(6) {
        for ang in [0.0, 30.0, 60.0] {
            let Some(ray) = PrismRay::aimed(s.width, s.height, s.depth, t, ang, 20.0) else {
                continue;
            };
            let via = march(&s, &ray, Method::MaxMip, &params());
            assert_eq!(via, march_combined(&s, &ray, &params()));
            assert_eq!(
                march(&s, &ray, Method::MaxMip, &plain),
                march_maxmip(&s, &ray, &plain)
            );
            differ += usize::from(via != march_maxmip(&s, &ray, &plain));
        }
    }
    assert!(differ > 0, "the certificates were never taken");
}

/// Without the pyramid the traversal cannot run: a capped miss (the CLI
/// refuses such a bundle first, `Method::needs`).
#[test]
fn without_the_pyramid_a_capped_miss() {
    let s = with_zones(make_map(0, 8, 8, Border::Wrap, 3), DELTAS[0]).with_cone();
    let ray = PrismRay::aimed(8, 8, 0.1, [0.5, 0.5], 30.0, 10.0).unwrap();
    let r = march_combined(&s, &ray, &params());
    assert!(!r.hit && r.capped);
}

/// Runs the judge over brick rays with `s`'s (possibly corrupted) maps and
/// returns how many answers it rejects.
fn rejected(s: &Surface, truth: &Surface) -> usize {
    let tracer = ExactTracer::new(truth);
    let mut rng = Rng(0xBAD);
    let mut n = 0;
    let mut bad = 0;
    while n < 600 {
        let p = std::array::from_fn(|_| rng.unit());
        let Some(ray) = make_ray(0, p, s.width, s.height) else {
            continue;
        };
        let got: MarchResult = march_combined(s, &ray, &params());
        bad += usize::from(judge(truth, &tracer, &ray, &got).is_err());
        n += 1;
    }
    bad
}

/// Negative controls: maps that promise more empty space than there is
/// make the traversal skip crossings, and the judge sees it — so the
/// agreement above is the certificates' doing, not a test that cannot fail.
#[test]
fn lying_maps_are_caught() {
    let truth = sample_all("brick.png", false);
    assert_eq!(rejected(&truth, &truth), 0);
    let mut low = truth.clone();
    for t in &mut low.dilation.as_mut().unwrap().texels {
        for v in t.iter_mut() {
            *v -= 0.05;
        }
    }
    low.cone = None;
    assert!(
        rejected(&low, &truth) > 0,
        "a dilation map 0.05 too low went unnoticed"
    );
    let mut wide = truth.clone();
    wide.dilation = None;
    for r in &mut wide.cone.as_mut().unwrap().roots {
        *r *= 2.0; // ratio ×4
    }
    assert!(
        rejected(&wide, &truth) > 0,
        "cones ×4 too wide went unnoticed"
    );
}
