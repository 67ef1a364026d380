//! `maxmip` (f32 hierarchical walk) against the exact oracle (`view::low_level::exact`,
//! f64) on random rays over random surfaces, on brick and the inverted cube,
//! and the pyramid `Surface::with_maxmip` builds against a brute force.
//!
//! Criterion (derived from f32). The marcher evaluates the ray and the patch
//! in f32: the texel coordinate `x = E_s·W − 0.5 + α·d_s·W` carries an error
//! of a few ulps of `W` (≤ 3·W·2⁻²⁴ texels), which moves the evaluated height
//! by at most that much times the patch slope (≤ 1 per texel: heights are in
//! [0, 1]); `z` and the lerps add a few ulps of 1. So `maxmip` answers the
//! first-hit question exactly for *some* surface within
//! `ε_f = (3·(W + H) + 16)·2⁻²⁴` of the true one. It must therefore:
//! (1) on a hit, lie on the f64 surface within `ε_f` (`|f(α)| ≤ ε_f`);
//! (2) never be later than the oracle unless `f ≥ −ε_f` between the two
//!     (the oracle's hit was a graze within ε_f);
//! (3) never be earlier than the oracle by more than the f32 rounding of α
//!     (checked by (1): a point with `f ≤ ε_f` earlier than the oracle's
//!     first root is a graze within ε_f, allowed);
//! (4) miss only where the oracle misses or grazes (`f ≥ −ε_f` after the
//!     oracle's hit), hit only where `|f| ≤ ε_f` there.
//!
//! Dense checks between two parameters sample 2000 points and allow the
//! Lipschitz slack `L·step` (`L = |d_z| + W|d_s| + H|d_t|`), as the oracle's
//! own test does.

use crate::exact_support::*;
use proptest::prelude::*;
use view::cpu::ExactTracer;
use view::cpu::MarchResult;
use view::low_level::march::march_maxmip;
use view::{Border, MaxMip, PrismRay, Surface};
use view::{MarchParams, Skips};

fn params() -> MarchParams {
    MarchParams::new(100.0, 0, Skips::Count(0)).unwrap()
}

pub(crate) fn eps_f(s: &Surface) -> f64 {
    (3.0 * (s.width + s.height) as f64 + 16.0) / 16_777_216.0
}

/// Smallest `f` over `[a, b]` (2000 samples) minus the Lipschitz slack.
pub(crate) fn min_f(s: &Surface, r: &PrismRay, a: f64, b: f64) -> f64 {
    let (_, d, _) = ray64(r);
    let l = d[2].abs() + s.width as f64 * d[0].abs() + s.height as f64 * d[1].abs();
    let n = 2000;
    let step = (b - a) / n as f64;
    (0..=n)
        .map(|k| f_ref(s, r, a + step * k as f64))
        .fold(f64::INFINITY, f64::min)
        - l * step
}

/// Whether `got` is acceptable against the oracle (module docs); `Err` names why.
pub(crate) fn judge(
    s: &Surface,
    tracer: &ExactTracer,
    r: &PrismRay,
    got: &MarchResult,
) -> Result<(), String> {
    let want = tracer.trace(r);
    let eps = eps_f(s);
    let ctx = || {
        format!(
            "{}x{} {:?} ray {r:?}: got {got:?}, exact hit {} α {}",
            s.width, s.height, s.border, want.hit, want.alpha
        )
    };
    if !got.alpha.is_finite() || got.point.iter().any(|v| !v.is_finite()) {
        return Err(format!("non-finite: {}", ctx()));
    }
    if got.capped {
        return Err(format!("capped: {}", ctx()));
    }
    let (_, _, ax) = ray64(r);
    match (got.hit, want.hit) {
        (false, false) => Ok(()),
        (true, _) => {
            let a = f64::from(got.alpha);
            if !(0.0..=ax).contains(&a) {
                return Err(format!("hit outside [0, α_X]: {}", ctx()));
            }
            let fa = f_ref(s, r, a);
            if fa.abs() > eps && !(a == 0.0 && fa <= eps) {
                return Err(format!(
                    "hit off the surface, f = {fa:e} > ε_f {eps:e}: {}",
                    ctx()
                ));
            }
            if want.hit && a > want.alpha && min_f(s, r, want.alpha, a) < -eps {
                return Err(format!(
                    "later than the oracle through a real crossing: {}",
                    ctx()
                ));
            }
            Ok(())
        }
        (false, true) => {
            if min_f(s, r, want.alpha, ax) < -eps {
                Err(format!(
                    "miss where the oracle crosses the surface: {}",
                    ctx()
                ))
            } else {
                Ok(())
            }
        }
    }
}

/// Plain agreement (hit/miss equal, `|Δα| ≤ 1e-4`): what the counts report.
pub(crate) fn agrees(got: &MarchResult, want: &view::cpu::ExactHit) -> bool {
    got.hit == want.hit && (!got.hit || (f64::from(got.alpha) - want.alpha).abs() <= 1e-4)
}

pub(crate) fn size_strategy() -> impl Strategy<Value = (usize, usize)> {
    prop_oneof![
        Just((1, 1)),
        (1usize..=9).prop_map(|n| (1, n)),
        (1usize..=9).prop_map(|n| (n, 1)),
        Just((3, 5)),
        (1usize..=12, 1usize..=12),
        (13usize..=40, 13usize..=40),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 384, ..ProptestConfig::default() })]

    /// Random maps of every kind, size and border; eight random rays of every kind.
    #[test]
    fn maxmip_agrees_with_the_exact_oracle(
        kind in 0usize..MAP_KINDS,
        (w, h) in size_strategy(),
        wrap in any::<bool>(),
        seed in any::<u64>(),
        rays in proptest::collection::vec((0usize..RAY_KINDS, proptest::array::uniform8(0.0f64..1.0)), 8),
    ) {
        let border = if wrap { Border::Wrap } else { Border::Clamp };
        let surf = make_map(kind, w, h, border, seed).with_maxmip();
        let tracer = ExactTracer::new(&surf);
        for (rk, p) in rays {
            if let Some(ray) = make_ray(rk, p, w, h) {
                let got = march_maxmip(&surf, &ray, &params());
                judge(&surf, &tracer, &ray, &got).map_err(TestCaseError::fail)?;
            }
        }
    }

    /// The pyramid bounds every patch it claims (design "Maximum mipmaps"):
    /// level-k texel (a, b) ≥ every corner of every patch (i, j), i ∈ [−1, W−1],
    /// whose cell maps to it (`resolve(i) >> k == a`), computed naively.
    #[test]
    fn pyramid_bounds_the_patches_it_claims(
        kind in 0usize..MAP_KINDS,
        (w, h) in size_strategy(),
        wrap in any::<bool>(),
        seed in any::<u64>(),
    ) {
        let border = if wrap { Border::Wrap } else { Border::Clamp };
        let s = make_map(kind, w, h, border, seed);
        let mm = MaxMip::build(&s.heights, w, h, border);
        for (k, l) in mm.levels.iter().enumerate() {
            for b in 0..l.height {
                for a in 0..l.width {
                    let mut want = f32::NEG_INFINITY;
                    for j in -1..h as i64 {
                        for i in -1..w as i64 {
                            if border.resolve(i, w) >> k == a && border.resolve(j, h) >> k == b {
                                for (di, dj) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                                    want = want.max(s.texel(i + di, j + dj));
                                }
                            }
                        }
                    }
                    // Tight: no larger than needed either.
                    prop_assert_eq!(mm.get(k, a, b), want, "level {} texel ({}, {})", k, a, b);
                }
            }
        }
    }
}

/// Surfaces of the sample images as `mapgen` stores them (16-bit PNG).
pub(crate) fn sample(name: &str, invert: bool) -> Surface {
    let src = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../testdata")
        .join(name);
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("b");
    let mut opts = mapgen::BuildOptions::default();
    opts.maps = vec![mapgen::MapKind::HeightNormal, mapgen::MapKind::MaxMip];
    opts.decode.invert = invert;
    mapgen::build(&src, &out, &opts, &|_| {}).unwrap();
    let s = view::load_surface(&out, None).unwrap();
    assert!(s.maxmip.is_some(), "bundle has the pyramid");
    s
}

/// Many rays over brick and the inverted cube: every answer passes the
/// judge; plain disagreements (hit/miss or |Δα| > 1e-4) are counted and
/// printed (`--nocapture`), and must stay rare.
#[test]
fn brick_and_cube_against_the_oracle() {
    for (name, invert) in [("brick.png", false), ("cube_depth.png", true)] {
        let s = sample(name, invert);
        let tracer = ExactTracer::new(&s);
        let mut rng = Rng(0x5EED ^ invert as u64);
        let (mut n, mut bad, mut reads, mut patches) = (0u32, 0u32, 0u64, 0u64);
        while n < 3000 {
            let p = std::array::from_fn(|_| rng.unit());
            let kind = (rng.next_u64() % RAY_KINDS as u64) as usize;
            let Some(ray) = make_ray(kind, p, s.width, s.height) else {
                continue;
            };
            let got = march_maxmip(&s, &ray, &params());
            judge(&s, &tracer, &ray, &got).unwrap_or_else(|e| panic!("{name}: {e}"));
            if !agrees(&got, &tracer.trace(&ray)) {
                bad += 1;
            }
            reads += u64::from(got.zone_fetches);
            patches += u64::from(got.height_fetches);
            n += 1;
        }
        println!(
            "{name}: {n} rays, {bad} plain disagreements, mean {:.1} pyramid reads, {:.1} height fetches",
            reads as f64 / n as f64,
            patches as f64 / n as f64
        );
        assert!(bad <= n / 100, "{name}: {bad} of {n} disagree");
    }
}

// ------------------------------------------------------------ stiff cases ---

/// Every ray of a fan aimed at `targets` from `angles` (all azimuths in
/// steps of 30°), judged against the oracle.
fn fan(name: &str, s: &Surface, targets: &[[f64; 2]], angles: &[f64]) -> usize {
    let s = s.clone().with_maxmip();
    fan_with(name, &s, targets, angles, &|s, r| {
        march_maxmip(s, r, &params())
    })
}

/// [`fan`] with any marcher (`s` as given, maps included).
pub(crate) fn fan_with(
    name: &str,
    s: &Surface,
    targets: &[[f64; 2]],
    angles: &[f64],
    march: &dyn Fn(&Surface, &PrismRay) -> MarchResult,
) -> usize {
    let tracer = ExactTracer::new(s);
    let mut n = 0;
    for &t in targets {
        for &ang in angles {
            for az in (0..12).map(|k| k as f64 * 30.0) {
                let Some(ray) = PrismRay::aimed(s.width, s.height, s.depth, t, ang, az) else {
                    continue;
                };
                let got = march(s, &ray);
                judge(s, &tracer, &ray, &got).unwrap_or_else(|e| panic!("{name}: {e}"));
                n += 1;
            }
        }
    }
    n
}

pub(crate) fn grid_targets(k: usize) -> Vec<[f64; 2]> {
    (0..k * k)
        .map(|n| {
            [
                ((n % k) as f64 + 0.37) / k as f64,
                ((n / k) as f64 + 0.61) / k as f64,
            ]
        })
        .collect()
}

/// Needles (one texel at 1 on a 0 floor), 1×1 maps, 1×N and N×1 strips,
/// full-height plateaus and checkerboards at both borders, from straight
/// down to grazing (89.9°): the judge of the module docs on every ray.
#[test]
fn stiff_maps_and_grazing_rays() {
    for border in [Border::Wrap, Border::Clamp] {
        for (name, s, targets) in stiff_cases(border) {
            let n = fan(name, &s, &targets, &STIFF_ANGLES);
            assert!(n > 0, "{name}: no ray");
        }
    }
}

/// The stiff maps of [`stiff_maps_and_grazing_rays`] for `border`: needles
/// (one texel at 1 on a 0 floor), 1×1 maps, 1×N and N×1 strips, a
/// full-height plateau, a checkerboard, spikes and a cliff, each with the
/// targets its fans aim at.
pub(crate) fn stiff_cases(border: Border) -> Vec<(&'static str, Surface, Vec<[f64; 2]>)> {
    let needle = |w: usize, h: usize, at: (usize, usize)| {
        let mut v = vec![0.0f32; w * h];
        v[at.1 * w + at.0] = 1.0;
        Surface::from_heights(w, h, border, v, 0.1)
    };
    let mut cases = vec![
        (
            "needle 16",
            needle(16, 16, (7, 9)),
            vec![[7.5 / 16.0, 9.5 / 16.0]],
        ),
        (
            "needle at the edge",
            needle(9, 7, (0, 6)),
            vec![[0.5 / 9.0, 6.5 / 7.0], [0.01, 0.99]],
        ),
        (
            "1x1 at 0.5",
            Surface::from_heights(1, 1, border, vec![0.5], 0.1),
            vec![[0.5, 0.5], [0.0, 0.0], [1.0, 1.0]],
        ),
        (
            "1x1 at 1",
            Surface::from_heights(1, 1, border, vec![1.0], 0.1),
            vec![[0.5, 0.5], [0.0, 1.0]],
        ),
        (
            "1x1 at 0",
            Surface::from_heights(1, 1, border, vec![0.0], 0.1),
            vec![[0.5, 0.5]],
        ),
        ("1x7", make_map(0, 1, 7, border, 3), grid_targets(3)),
        ("7x1", make_map(0, 7, 1, border, 4), grid_targets(3)),
        (
            "plateau at 1",
            make_map(7, 8, 8, border, 0),
            grid_targets(3),
        ),
        (
            "checkerboard 5x3",
            make_map(5, 5, 3, border, 0),
            grid_targets(4),
        ),
        (
            "spikes 17x13",
            make_map(1, 17, 13, border, 9),
            grid_targets(5),
        ),
    ];
    cases.push(("cliff 33x5", make_map(3, 33, 5, border, 2), grid_targets(4)));
    cases
}

/// The angles of the stiff fans: straight down to grazing (89.9°).
pub(crate) const STIFF_ANGLES: [f64; 7] = [0.0, 20.0, 45.0, 70.0, 85.0, 89.0, 89.9];

/// A ray from the lid onto a full-height texel hits at α = 0 (design §6's
/// entry rule); one entering through a side wall below the surface misses.
#[test]
fn entry_rule() {
    let s = Surface::from_heights(4, 4, Border::Clamp, vec![1.0; 16], 0.1).with_maxmip();
    let down = PrismRay::clip([0.3, 0.6, 2.0], [0.0, 0.0, -1.0]).unwrap();
    assert_eq!(down.entry[2], 1.0);
    let r = march_maxmip(&s, &down, &params());
    assert!(r.hit && r.alpha == 0.0, "{r:?}");
    let mut low = Surface::from_heights(4, 4, Border::Clamp, vec![0.5; 16], 0.1).with_maxmip();
    let side = PrismRay::clip([-1.0, 0.5, 0.25], [1.0, 0.0, 0.1]).unwrap();
    assert_eq!(side.entry[0], 0.0);
    assert!(!march_maxmip(&low, &side, &params()).hit);
    // Without the pyramid: a capped miss, never a panic.
    low.maxmip = None;
    let r = march_maxmip(&low, &side, &params());
    assert!(!r.hit && r.capped);
}

// ------------------------------------------------- texture space beyond [0, 1] ---

/// Mesh segments are straight rays in texture space whose `(s, t)` may lie
/// anywhere (a torus at uv scale 2 spans `s ∈ [0, 2]`; tiling glTF uvs). Under
/// wrap the surface is periodic, so a ray moved by whole periods must find
/// the same hit. (The walk used to stop at the pyramid's `[0, 1]²` domain: every
/// moved ray missed — the torus's 4.95% false misses in the report's mesh scene.)
#[test]
fn wrap_rays_moved_by_whole_periods_find_the_same_hit() {
    let s = sample("brick.png", false);
    assert_eq!(s.border, Border::Wrap);
    let mut rng = Rng(0xC0FFEE);
    let (mut n, mut hits, mut bad) = (0u32, 0u32, 0u32);
    while n < 1500 {
        let p = std::array::from_fn(|_| rng.unit());
        let kind = (rng.next_u64() % RAY_KINDS as u64) as usize;
        let Some(ray) = make_ray(kind, p, s.width, s.height) else {
            continue;
        };
        let want = march_maxmip(&s, &ray, &params());
        for (ks, kt) in [(1.0f32, 0.0f32), (0.0, -1.0), (2.0, 3.0), (-3.0, 1.0)] {
            let mut moved = ray;
            moved.entry[0] += ks;
            moved.entry[1] += kt;
            let got = march_maxmip(&s, &moved, &params());
            let same = got.hit == want.hit && (!got.hit || (got.alpha - want.alpha).abs() <= 1e-4);
            if !same {
                bad += 1;
            }
        }
        hits += want.hit as u32;
        n += 1;
    }
    assert!(
        hits > n / 4,
        "only {hits} of {n} rays hit: the test needs hits"
    );
    // The moved rays round differently (their texel coordinates are other
    // floats): grazes may flip, nothing else.
    assert!(bad <= 4 * n / 200, "{bad} of {} moved rays disagree", 4 * n);
}
