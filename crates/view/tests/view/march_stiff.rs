//! Hand-built stiff cases for the marchers (issue 3): vertical and grazing
//! rays, ties, skips landing on walls, no-progress steps, the entry on the
//! surface, 1×1 and 1×N maps, δ below a texel, caps.

use crate::common::*;
use view::cpu::march;
use view::low_level::march::{
    zone_steps, zones_segment, EndState, FAR, MAX_SKIPS, MAX_STEPS, ZONE_EPS,
};
use view::{Border, PrismRay, Surface};
use view::{MarchParams, Method, Skips};

fn p(samples: f32, refine: u32, skips: Skips) -> MarchParams {
    MarchParams::new(samples, refine, skips).unwrap()
}

const GRID: [Method; 4] = [Method::Linear, Method::Relief, Method::Pom, Method::Zones];

/// 8×8 flat at 0.25 with one spike of 1.0 at texel (5, 2).
fn spike() -> Surface {
    let mut h = vec![0.25f32; 64];
    h[2 * 8 + 5] = 1.0;
    with_zones(
        Surface::from_heights(8, 8, Border::Clamp, h, 0.1),
        &[0.01, 0.125, 0.25],
    )
}

/// One channel of [`zone_steps`] (the others unused: δ = 0).
fn zone_step(gap: f32, inv_rate: f32, delta: f32, off: [f32; 2], inv_h: [f32; 2]) -> f32 {
    let st = zone_steps(
        [gap, 0.5, 0.5, 0.5],
        [delta, 0.0, 0.0, 0.0],
        off,
        inv_h,
        inv_rate,
    );
    assert_eq!(&st[1..], &[0.0; 3], "unused channels (δ = 0) give no step");
    st[0]
}

#[test]
fn zone_step_is_finite_and_compares_infinities() {
    // Vertical ray (no horizontal motion: 1/|d_s| = FAR), dropping at rate 1
    // towards the face: face distance only.
    let s = zone_step(0.5, 1.0, 0.1, [0.0; 2], [FAR; 2]);
    assert!((s - (0.5 - ZONE_EPS)).abs() < 1e-7);
    // Vertical ray moving away from the face: both limits "unbounded", the
    // result is finite and at least FAR·(δ − ε).
    let up = zone_step(0.5, FAR, 0.1, [0.0; 2], [FAR; 2]);
    assert!(up.is_finite() && up >= FAR * 0.09, "{up}");
    // Horizontal ray (no face limit) along s at unit speed from a texel wall:
    // the wall distance δ − ε ...
    assert!((zone_step(0.5, FAR, 0.1, [0.0, 0.3], [1.0, FAR]) - (0.1 - ZONE_EPS)).abs() < 1e-7);
    // ... and from inside the texel, the distance to the texel's wall plus δ − ε.
    let w = zone_step(0.5, FAR, 0.1, [0.05, 0.3], [2.0, FAR]);
    assert!((w - (0.15 - ZONE_EPS) * 2.0).abs() < 1e-6, "{w}");
    // The nearer of the two walls decides.
    let w2 = zone_step(0.5, FAR, 0.1, [0.05, 0.01], [1.0, 1.0]);
    assert!((w2 - (0.11 - ZONE_EPS)).abs() < 1e-7, "{w2}");
    // Ties and points outside the zone: no step.
    assert_eq!(zone_step(0.0, 1.0, 0.1, [0.0; 2], [2.0; 2]), 0.0);
    assert_eq!(zone_step(-0.2, 1.0, 0.1, [0.0; 2], [2.0; 2]), 0.0);
    assert_eq!(zone_step(ZONE_EPS, 1.0, 0.1, [0.0; 2], [2.0; 2]), 0.0);
    // A zone narrower than the margin gives no step, even inside a texel.
    assert_eq!(zone_step(0.5, 1.0, ZONE_EPS * 0.5, [0.1; 2], [2.0; 2]), 0.0);
    for (g, r, d, o, h) in [
        (1.0, FAR, 1.0, 1.0, FAR),
        (1e-30, 1e30, 1e-30, 0.0, 1e30),
        (1.0, FAR, 0.3, 1.0, FAR),
        (f32::NAN, 1.0, 0.3, 0.0, 1.0),
    ] {
        let v = zone_step(g, r, d, [o; 2], [h; 2]);
        assert!(v.is_finite() && v >= 0.0, "{g} {r} {d} {h} -> {v}");
    }
}

#[test]
fn vertical_rays_hit_the_spike_and_the_floor() {
    let s = spike();
    // Centre of texel (5, 2): the spike's peak, f = 0 at α = 0 (entry on the lid at z = 1).
    let on_peak = PrismRay::clip([5.5 / 8.0, 2.5 / 8.0, 2.0], [0.0, 0.0, -1.0]).unwrap();
    let off = PrismRay::clip([1.5 / 8.0, 6.5 / 8.0, 2.0], [0.0, 0.0, -1.0]).unwrap();
    for m in GRID {
        for skips in [Skips::Count(0), Skips::Count(2), Skips::UntilNoProgress] {
            let r = march(&s, &on_peak, m, &p(50.0, 8, skips));
            assert!(r.hit && r.alpha == 0.0, "{m:?} {skips:?} {r:?}");
            let r = march(&s, &off, m, &p(50.0, 8, skips));
            assert!(r.hit, "{m:?} {r:?}");
            assert!(
                (r.alpha - 0.75).abs() <= 0.02 + 1e-6,
                "{m:?} {skips:?} {r:?}"
            );
        }
    }
    // A vertical ray far from the spike skips straight down to the floor zone.
    let seg = zones_segment(&s, &off, Skips::UntilNoProgress);
    assert!(seg.alpha1 > 0.7 && seg.alpha1 <= 0.75, "{seg:?}");
}

#[test]
fn grazing_rays_above_and_along_a_flat_map() {
    let s = with_zones(
        Surface::from_heights(4, 4, Border::Wrap, vec![0.5; 16], 0.1),
        &[0.1, 0.3],
    );
    // Horizontal (d_z = 0) above the plateau: never hits; zones see an empty segment.
    let above = PrismRay::clip([-1.0, 0.3, 0.5 + 1e-3], [1.0, 0.2, 0.0]).unwrap();
    // Horizontal exactly at the plateau height: f = 0 at the entry, a hit at α = 0.
    let along = PrismRay::clip([-1.0, 0.3, 0.5], [1.0, 0.2, 0.0]).unwrap();
    // Grazing downwards: hits where z = 0.5.
    let graze = PrismRay::clip([-1.0, 0.3, 0.5 + 1.2e-3], [1.0, 0.0, -1e-3]).unwrap();
    for m in GRID {
        for skips in [Skips::Count(0), Skips::Count(3), Skips::UntilNoProgress] {
            let r = march(&s, &above, m, &p(100.0, 8, skips));
            assert!(!r.hit, "{m:?} {r:?}");
            let r = march(&s, &along, m, &p(100.0, 8, skips));
            assert!(r.hit && r.alpha == 0.0, "{m:?} {r:?}");
            let r = march(&s, &graze, m, &p(100.0, 8, skips));
            let h = first_hit(&s, &graze).unwrap();
            assert!(
                r.hit && (r.alpha as f64 - h).abs() <= 0.0101,
                "{m:?} {skips:?} {r:?} vs {h}"
            );
        }
    }
    let seg = zones_segment(&s, &above, Skips::UntilNoProgress);
    assert!(seg.empty && !seg.entered_below, "{seg:?}");
}

#[test]
fn ties_give_no_step_and_walls_are_respected() {
    // Ray height equal to the zone value: z = D → no forward step at all.
    let s = with_zones(
        Surface::from_heights(4, 4, Border::Clamp, vec![0.5; 16], 0.1),
        &[0.25],
    );
    let tie = PrismRay {
        entry: [0.375, 0.375, 0.5],
        dir: [0.6, 0.0, -0.8],
        alpha_exit: 0.6,
    };
    let seg = zones_segment(&s, &tie, Skips::UntilNoProgress);
    assert_eq!(seg.alpha1, 0.0);
    assert_eq!(seg.forward, 0);
    // A skip bounded by the box wall: from the start of texel 0 (s = 0),
    // moving along +s horizontally, the first step reaches the texel's wall at
    // s = 1/4 plus δ − ε (texel-aligned walls: texel 0's dilation bounds M up
    // to s = 1/4 + δ), landing just short of that; the next starts from there.
    let wall = PrismRay {
        entry: [0.0, 0.375, 0.9],
        dir: [1.0, 0.0, -0.0],
        alpha_exit: 1.0,
    };
    let seg = zones_segment(&s, &wall, Skips::Count(1));
    assert!(
        (seg.alpha1 - (0.25 + 0.25 - ZONE_EPS)).abs() < 1e-6,
        "{seg:?}"
    );
    let seg = zones_segment(&s, &wall, Skips::UntilNoProgress);
    assert!(seg.empty, "{seg:?}");
}

#[test]
fn entry_below_is_a_miss_and_entry_on_surface_is_a_hit() {
    let s = spike();
    let below = PrismRay::clip([-0.5, 0.5, 0.1], [1.0, 0.0, 0.0]).unwrap();
    for m in GRID {
        let r = march(&s, &below, m, &p(64.0, 4, Skips::UntilNoProgress));
        assert!(!r.hit && r.height_fetches == 1, "{m:?} {r:?}");
    }
    assert!(zones_segment(&s, &below, Skips::Count(2)).entered_below);
    let on = PrismRay::clip([0.3, 0.7, 0.25], [0.3, 0.1, -0.5]).unwrap();
    for m in GRID {
        let r = march(&s, &on, m, &p(64.0, 4, Skips::UntilNoProgress));
        assert!(r.hit && r.alpha == 0.0, "{m:?} {r:?}");
    }
}

#[test]
fn tiny_maps_and_subtexel_zones() {
    for (w, h, hs) in [
        (1usize, 1usize, vec![0.4f32]),
        (1, 5, vec![0.1, 0.9, 0.2, 0.3, 0.0]),
        (6, 1, vec![0.1, 0.9, 0.2, 0.3, 0.0, 1.0]),
    ] {
        for border in [Border::Wrap, Border::Clamp] {
            let s = with_zones(
                Surface::from_heights(w, h, border, hs.clone(), 0.1),
                &[0.001, 0.02, 0.7],
            );
            for (o, d) in [
                ([0.5f32, 0.5, 1.5], [0.0f32, 0.0, -1.0]),
                ([-0.3, 0.4, 0.9], [1.0, 0.1, -0.4]),
                ([0.2, 1.3, 1.2], [0.1, -1.0, -0.5]),
            ] {
                let ray = PrismRay::clip(o, d).unwrap();
                let want = first_hit(&s, &ray);
                for skips in [Skips::Count(1), Skips::UntilNoProgress] {
                    let seg = zones_segment(&s, &ray, skips);
                    if let Some(hh) = want {
                        assert!(!seg.empty, "{w}x{h} {border:?} {seg:?} hit {hh}");
                        assert!(
                            seg.alpha1 as f64 <= hh + 1e-12 && hh <= seg.alpha2 as f64 + 1e-12,
                            "{seg:?} {hh}"
                        );
                    }
                }
                for m in GRID {
                    let r = march(&s, &ray, m, &p(2000.0, 16, Skips::UntilNoProgress));
                    match want {
                        Some(hh) => assert!(
                            r.hit && (r.alpha as f64 - hh).abs() < 1e-3,
                            "{m:?} {r:?} vs {hh}"
                        ),
                        None => assert!(!r.hit, "{m:?} {r:?}"),
                    }
                }
            }
        }
    }
}

#[test]
fn caps_are_reported() {
    let s = with_zones(
        Surface::from_heights(4, 4, Border::Wrap, vec![0.0; 16], 0.1),
        &[0.5],
    );
    // Flat floor at 0, a long grazing ray above it: 1e6 samples per unit cannot finish.
    let ray = PrismRay::clip([-0.1, 0.0, 0.5], [1.0, 1.0, -0.01]).unwrap();
    for m in GRID {
        let r = march(&s, &ray, m, &p(1.0e6, 32, Skips::Count(0)));
        assert!(
            r.capped && !r.hit && r.height_fetches <= MAX_STEPS,
            "{m:?} {r:?}"
        );
    }
    // Skips until no progress over the flat floor: the ray exits above it, so
    // the skips empty the segment long before the cap.
    let seg = zones_segment(&s, &ray, Skips::UntilNoProgress);
    assert!(seg.empty && seg.forward < MAX_SKIPS, "{seg:?}");
    // A vertical ray down to the floor: one forward skip reaches the floor
    // zone, the exit is on the surface (f = 0): a known-below end.
    let v = PrismRay::clip([0.3, 0.3, 1.0], [0.0, 0.0, -1.0]).unwrap();
    let seg = zones_segment(&s, &v, Skips::UntilNoProgress);
    assert_eq!(seg.end, EndState::Below);
    let r = march(&s, &v, Method::Zones, &p(10.0, 4, Skips::UntilNoProgress));
    assert!(r.hit && (r.alpha - 1.0).abs() < 1e-5, "{r:?}");
}

/// A map whose texels are 0 (8-bit black, common in grooves): rays from above
/// meet the surface exactly where they reach the floor. Before the prism floor
/// moved to `PRISM_FLOOR`, `z(α_X)` rounded to ±1 ulp there and about half of
/// these rays missed. Every method, every skip setting, every direction must hit.
#[test]
fn rays_into_a_zero_floor_always_hit() {
    let mut h = vec![0.0f32; 16 * 16];
    // A plateau so that the zones have something to skip over.
    for j in 0..16 {
        for i in 0..6 {
            h[j * 16 + i] = 0.6;
        }
    }
    let s = with_zones(
        Surface::from_heights(16, 16, Border::Wrap, h, 0.1),
        &[1.0 / 16.0, 0.25],
    );
    let ex = view::cpu::ExactTracer::new(&s);
    let mut rays = 0;
    for k in 0..400 {
        let a = k as f32 * 0.731;
        let tilt = 0.05 + 0.9 * ((k * 37 % 100) as f32 / 100.0);
        let dir = [a.cos() * tilt, a.sin() * tilt, -1.0];
        let o = [
            0.55 + 0.4 * (a * 1.3).sin(),
            0.5 + 0.45 * (a * 0.7).cos(),
            1.0,
        ];
        let Some(r) = PrismRay::clip(o, dir) else {
            continue;
        };
        let x = r.at(r.alpha_exit);
        // Only rays that leave through the floor inside the 0-height region.
        if !(x[0] > 0.45 && x[0] < 0.95 && x[1] > 0.0 && x[1] < 1.0 && x[2] < 0.0) {
            continue;
        }
        rays += 1;
        assert!(ex.trace(&r).hit, "exact misses ray {k}");
        for m in GRID {
            for skips in [Skips::Count(0), Skips::Count(2), Skips::UntilNoProgress] {
                let res = march(&s, &r, m, &p(40.0, 4, skips));
                assert!(res.hit, "{m:?} {skips:?} misses ray {k} into the floor");
                let z = res.point[2];
                assert!(
                    (2.0 * view::low_level::ray::PRISM_FLOOR..=1.0).contains(&z),
                    "{m:?} z {z}"
                );
            }
        }
    }
    assert!(rays > 50, "only {rays} rays reached the floor");
}
