//! Stiff and extreme maps (issue 5): constant 0 and 1, a single 1-texel
//! spike, a 1-texel ridge, a cliff, a checkerboard at the texel frequency,
//! white noise, and the degenerate sizes 1×1, 1×N, N×1, 3×5, 8193×3 and
//! 8192², and full-height plateaus. Every marcher setting and the oracle must stay finite and within
//! their loop caps, and the zone skips must never lose an intersection (see
//! `crate::stiff_support::check_ray` for the exact assertions).

use crate::stiff_support::{check_views, map, noise, with_zones, Tally};
use view::{Border, Surface};

const ANGLES: [f64; 5] = [0.0, 30.0, 60.0, 85.0, 89.9];
const AZIMUTHS: [f64; 3] = [0.0, 45.0, 90.0];
/// Zone sizes: below a texel of most maps here, a few texels, a large fraction.
const DELTAS: [f32; 3] = [0.004, 0.05, 0.3];

fn run(s: Surface, what: &str, n: usize) -> Tally {
    let mut all = Tally::default();
    for border in [Border::Wrap, Border::Clamp] {
        let mut m = s.clone();
        m.border = border;
        let m = with_zones(m, &DELTAS, true);
        let t = check_views(
            &m,
            &format!("{what} ({})", border.name()),
            n,
            &ANGLES,
            &AZIMUTHS,
        );
        all.rays += t.rays;
        all.exact_hits += t.exact_hits;
        all.segments_checked += t.segments_checked;
        all.skip_caps += t.skip_caps;
        all.method_misses += t.method_misses;
        all.forward_skips += t.forward_skips;
    }
    assert!(all.rays > 0, "{what}: no ray entered the prism");
    all
}

#[test]
fn constant_zero() {
    let t = run(map(16, 16, Border::Wrap, 0.1, |_, _| 0.0), "constant 0", 9);
    // The floor is the surface: rays from above meet it at the exit.
    assert!(t.exact_hits > 0);
    // Dilation is 0 everywhere: forward skips descend straight to the floor.
    assert!(t.forward_skips > 0);
}

#[test]
fn constant_one() {
    let t = run(map(16, 16, Border::Wrap, 0.1, |_, _| 1.0), "constant 1", 9);
    assert!(
        t.exact_hits > 0,
        "rays through the lid touch a surface at height 1"
    );
}

#[test]
fn single_spike() {
    let t = run(
        map(32, 32, Border::Wrap, 0.2, |i, j| {
            if (i, j) == (16, 16) {
                1.0
            } else {
                0.0
            }
        }),
        "1-texel spike",
        17,
    );
    assert!(t.segments_checked > 0);
}

#[test]
fn ridge() {
    run(
        map(
            32,
            32,
            Border::Wrap,
            0.2,
            |i, _| if i == 10 { 1.0 } else { 0.1 },
        ),
        "1-texel ridge along t",
        17,
    );
    run(
        map(
            32,
            32,
            Border::Wrap,
            0.2,
            |_, j| if j == 21 { 1.0 } else { 0.1 },
        ),
        "1-texel ridge along s",
        17,
    );
}

#[test]
fn cliff() {
    run(
        map(
            32,
            32,
            Border::Clamp,
            0.3,
            |i, _| if i < 16 { 0.0 } else { 1.0 },
        ),
        "cliff",
        17,
    );
}

#[test]
fn checkerboard_at_texel_frequency() {
    run(
        map(16, 16, Border::Wrap, 0.1, |i, j| ((i + j) % 2) as f32),
        "checkerboard",
        17,
    );
}

#[test]
fn white_noise() {
    let t = run(map(64, 64, Border::Wrap, 0.1, noise(7)), "white noise", 13);
    assert!(t.exact_hits > 0 && t.forward_skips > 0);
}

#[test]
fn one_by_one() {
    run(map(1, 1, Border::Wrap, 0.1, |_, _| 0.5), "1x1", 9);
    run(map(1, 1, Border::Clamp, 1.0, |_, _| 1.0), "1x1 at 1", 9);
}

#[test]
fn one_by_n_and_n_by_one() {
    run(map(1, 17, Border::Wrap, 0.1, noise(3)), "1x17", 9);
    run(map(17, 1, Border::Wrap, 0.1, noise(4)), "17x1", 9);
}

#[test]
fn three_by_five() {
    run(map(3, 5, Border::Wrap, 0.2, noise(5)), "3x5", 11);
}

#[test]
fn very_wide_8193_by_3() {
    // Non-square: different zone radii per axis, texel width 1/8193.
    let t = run(map(8193, 3, Border::Wrap, 0.05, noise(9)), "8193x3", 7);
    assert!(t.segments_checked > 0);
}

#[test]
fn huge_8192_squared() {
    // 64 Mi texels: one zone channel, dilation only, and a handful of rays
    // (the point is precision at a 1/8192 texel, not coverage).
    let n = 8192;
    let s = map(n, n, Border::Wrap, 0.05, |i, j| {
        if (i, j) == (4096, 4096) || (i, j) == (1, 8191) {
            1.0
        } else {
            0.25 + 0.25 * (((i * 7 + j * 13) % 64) as f32 / 64.0)
        }
    });
    let s = with_zones(s, &[1.0 / 8192.0], false);
    let tracer = view::cpu::ExactTracer::new(&s);
    let mut tally = Tally::default();
    let centre = [(4096.5 / 8192.0) as f32, (4096.5 / 8192.0) as f32];
    for target in [
        centre,
        [0.0, 1.0],
        [1.5 / 8192.0, 8191.5 / 8192.0],
        [0.5, 0.25],
    ] {
        for angle in [0.0, 45.0, 89.9] {
            for az in [0.0, 45.0, 90.0, 180.0 + 45.0] {
                if let Some(ray) = crate::stiff_support::aimed_ray(&s, target, angle, az) {
                    crate::stiff_support::check_ray(
                        &s,
                        &tracer,
                        &ray,
                        &format!("8192² {target:?} {angle} {az}"),
                        &mut tally,
                    );
                }
            }
        }
    }
    assert!(tally.exact_hits > 0);
}

#[test]
fn zone_maps_match_a_naive_filter() {
    // The suite's zone maps come from mapgen's fast filter; check it here on
    // the small stiff maps against the definition, including δ above the map size.
    for (w, h) in [(1, 1), (1, 7), (7, 1), (3, 5), (16, 16)] {
        for border in [Border::Wrap, Border::Clamp] {
            let s = map(w, h, border, 0.1, noise((w * 31 + h) as u64));
            for d in [0.001f32, 0.05, 0.3, 2.0] {
                let z = with_zones(s.clone(), &[d], true);
                let dil: Vec<f32> = z.dilation.unwrap().texels.iter().map(|t| t[0]).collect();
                let ero: Vec<f32> = z.erosion.unwrap().texels.iter().map(|t| t[0]).collect();
                assert_eq!(
                    dil,
                    crate::stiff_support::brute_zone(&s, d, true),
                    "{w}x{h} {border:?} δ {d}"
                );
                assert_eq!(
                    ero,
                    crate::stiff_support::brute_zone(&s, d, false),
                    "{w}x{h} {border:?} δ {d}"
                );
            }
        }
    }
}

/// Full-height plateaus (issue 9 §1): a large area at exactly 1, a single
/// texel at 1, and a plateau on the border (both border modes via `run`).
/// Rays entering through the lid over them hit at the entry point; the
/// oracle must agree (every segment contains its hit, nothing NaN).
#[test]
fn full_height_plateaus() {
    let large = run(
        map(32, 32, Border::Wrap, 0.1, |i, j| {
            if (6..26).contains(&i) && (8..24).contains(&j) {
                1.0
            } else {
                0.25
            }
        }),
        "large plateau at 1",
        17,
    );
    assert!(large.exact_hits > 0 && large.segments_checked > 0);
    run(
        map(24, 24, Border::Wrap, 0.1, |i, j| {
            if (i, j) == (12, 12) {
                1.0
            } else {
                0.1
            }
        }),
        "single texel at 1",
        13,
    );
    run(
        map(24, 20, Border::Wrap, 0.1, |i, j| {
            if i < 5 || j >= 15 {
                1.0
            } else {
                0.5
            }
        }),
        "plateau on the border",
        13,
    );
}

/// The whole map at 1: every ray through the lid hits at `α = 0`, for every
/// method and the oracle (before the entry point was put on the lid exactly,
/// about half of them were discarded as entering below the surface).
#[test]
fn whole_map_at_one_hits_at_the_entry() {
    use view::cpu::march;
    use view::cpu::ExactTracer;
    use view::{MarchParams, Method, Skips};
    let s = with_zones(map(16, 16, Border::Wrap, 0.1, |_, _| 1.0), &DELTAS, true);
    let tracer = ExactTracer::new(&s);
    let mut rays = 0;
    // Origins above the lid at heights and directions that are not round
    // numbers (as a camera's are), so E = o + τ·d rounds off the lid.
    let mut x = 0x2545_f491_4f6c_dd1du64;
    let mut uni = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        (x >> 40) as f32 / (1u64 << 24) as f32
    };
    for _ in 0..400 {
        let o = [uni(), uni(), 1.0 + 0.01 + 3.0 * uni()];
        let d = [0.6 * (uni() - 0.5), 0.6 * (uni() - 0.5), -0.2 - uni()];
        let Some(ray) = view::PrismRay::clip(o, d) else {
            continue;
        };
        if ray.entry[2] < 0.999 {
            continue; // entered through a side wall below the surface: a miss by design
        }
        rays += 1;
        let ex = tracer.trace(&ray);
        assert!(ex.hit && ex.alpha == 0.0, "oracle {ex:?} {ray:?}");
        for m in [Method::Linear, Method::Relief, Method::Pom, Method::Zones] {
            let r = march(
                &s,
                &ray,
                m,
                &MarchParams::new(20.0, 4, Skips::UntilNoProgress).unwrap(),
            );
            assert!(r.hit && r.alpha == 0.0, "{} {r:?} {ray:?}", m.name());
        }
    }
    assert!(rays > 150, "only {rays} lid rays");
}
