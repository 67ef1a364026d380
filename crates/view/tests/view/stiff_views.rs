//! Stiff views and parameters (issue 5): rays exactly along the normal,
//! grazing at 89.9°, along texel edges, along texel-centre lines and along
//! diagonals through texel corners (the ties of the ∞-norm in the zone wall
//! distance), azimuths 0°, 45°, 90° (and their mirrors, where `d_s` or `d_t`
//! is negative), depths from 0.001 to 1, and zone sizes δ below a texel, below
//! the zone safety margin, and larger than the whole map; wrap and clamp.
//! Assertions: `crate::stiff_support::check_ray`.

use crate::stiff_support::{aimed_ray, check_ray, map, noise, with_zones, Tally};
use view::cpu::ExactTracer;
use view::{Border, Surface};

const W: usize = 24;

fn noisy(border: Border, depth: f32) -> Surface {
    // Noise with a spike and a ridge so that every ray meets structure.
    let n = noise(11);
    map(W, W, border, depth, move |i, j| {
        if i == 12 && j == 12 {
            1.0
        } else if j == 5 {
            0.9
        } else {
            0.5 * n(i, j)
        }
    })
}

/// Base points on texel edges (i/W), texel centres ((i+½)/W) and corners.
fn special_targets() -> Vec<[f32; 2]> {
    let mut v = Vec::new();
    for k in [0usize, 1, 7, 12, 23, 24] {
        let edge = k as f32 / W as f32;
        let centre = (k as f32 + 0.5) / W as f32;
        v.push([edge, edge]); // corner
        v.push([edge, centre]);
        v.push([centre, edge]);
        v.push([centre, centre]);
    }
    v
}

fn check_all(s: &Surface, what: &str, angles: &[f64], azimuths: &[f64]) -> Tally {
    let tracer = ExactTracer::new(s);
    let mut tally = Tally::default();
    for &a in angles {
        for &z in azimuths {
            for t in special_targets() {
                if let Some(ray) = aimed_ray(s, t, a, z) {
                    check_ray(
                        s,
                        &tracer,
                        &ray,
                        &format!("{what} angle {a} az {z} target {t:?}"),
                        &mut tally,
                    );
                }
            }
        }
    }
    assert!(tally.rays > 0, "{what}: no ray entered");
    tally
}

#[test]
fn along_the_normal() {
    for border in [Border::Wrap, Border::Clamp] {
        let s = with_zones(noisy(border, 0.1), &[0.02, 0.1], true);
        let tracer = ExactTracer::new(&s);
        let mut tally = Tally::default();
        for t in special_targets() {
            let inside = t.iter().all(|v| (0.0..=1.0).contains(v));
            let Some(ray) = aimed_ray(&s, t, 0.0, 0.0) else {
                assert!(
                    !inside,
                    "a vertical ray over the base at {t:?} must enter the prism"
                );
                continue;
            };
            assert_eq!(
                (ray.dir[0], ray.dir[1]),
                (0.0, 0.0),
                "vertical ray has no horizontal component"
            );
            check_ray(&s, &tracer, &ray, &format!("vertical {t:?}"), &mut tally);
        }
        // Every vertical ray over the base meets the surface (heights ≥ 0 = the floor it ends on).
        assert_eq!(tally.exact_hits, tally.rays, "{border:?}");
    }
}

#[test]
fn grazing() {
    for border in [Border::Wrap, Border::Clamp] {
        let s = with_zones(noisy(border, 0.1), &[0.02, 0.1], true);
        check_all(
            &s,
            "grazing",
            &[89.0, 89.9, 89.99],
            &[0.0, 45.0, 90.0, 180.0, 225.0, 270.0, 33.0],
        );
    }
}

#[test]
fn along_texel_edges_centres_and_diagonals() {
    // Azimuth 0/180 moves along s at a fixed t (an edge or a centre line),
    // 90/270 along t; 45/135/225/315 on a square map pass through corners,
    // with |d_s| = |d_t|: the tie in max(|d_s|, |d_t|).
    for border in [Border::Wrap, Border::Clamp] {
        let s = with_zones(noisy(border, 0.2), &[0.5 / W as f32, 0.1], true);
        let t = check_all(
            &s,
            "edges/diagonals",
            &[30.0, 60.0, 80.0],
            &[0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0],
        );
        assert!(t.forward_skips > 0);
    }
}

#[test]
fn depth_range() {
    for depth in [0.001f32, 0.01, 0.1, 0.5, 1.0] {
        let s = with_zones(noisy(Border::Wrap, depth), &[0.03, 0.2], true);
        check_all(
            &s,
            &format!("depth {depth}"),
            &[0.0, 45.0, 85.0],
            &[0.0, 45.0, 90.0],
        );
    }
}

#[test]
fn delta_below_a_texel_below_the_margin_and_above_the_map() {
    for border in [Border::Wrap, Border::Clamp] {
        // 1e-6 is below the zones' safety margin (2⁻¹⁹): no step at all, still safe.
        for deltas in [
            vec![1e-6f32],
            vec![0.25 / W as f32],
            vec![2.0],
            vec![1e-6, 0.25 / W as f32, 0.1, 2.0],
        ] {
            let s = with_zones(noisy(border, 0.1), &deltas, true);
            check_all(
                &s,
                &format!("δ {deltas:?} {border:?}"),
                &[0.0, 45.0, 80.0],
                &[0.0, 45.0, 90.0],
            );
        }
    }
}

#[test]
fn dilation_only_and_no_zone_maps() {
    // A bundle without erosion: forward skips and backward dilation skips only.
    let mut s = with_zones(noisy(Border::Wrap, 0.1), &[0.05], false);
    assert!(s.erosion.is_none());
    check_all(&s, "dilation only", &[0.0, 45.0, 80.0], &[0.0, 45.0, 90.0]);
    // No zone maps at all: zones degrades to plain sampling.
    s.dilation = None;
    check_all(&s, "no zone maps", &[0.0, 45.0, 80.0], &[0.0, 45.0, 90.0]);
}

#[test]
fn rays_from_inside_and_below() {
    // Rays that start inside the prism or enter through a side wall below
    // the surface (a miss by the paper's rule, for every method and the oracle).
    let s = with_zones(noisy(Border::Clamp, 0.1), &[0.05], true);
    let tracer = ExactTracer::new(&s);
    let mut tally = Tally::default();
    for (o, d) in [
        ([0.5f32, 0.5, 0.9], [0.3f32, 0.1, -0.2]),
        ([-0.5, 0.5, 0.01], [1.0, 0.0, 0.0]),
        ([0.5, -0.5, 0.05], [0.0, 1.0, 0.001]),
        ([0.5, 0.5, 0.5], [0.0, 0.0, 1.0]),
        ([1.5, 1.5, 0.3], [-1.0, -1.0, 0.0]),
    ] {
        if let Some(ray) = view::PrismRay::clip(o, d) {
            check_ray(
                &s,
                &tracer,
                &ray,
                &format!("from {o:?} dir {d:?}"),
                &mut tally,
            );
        }
    }
    assert!(tally.rays >= 4);
}
