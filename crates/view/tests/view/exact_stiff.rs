//! Hand-built stiff cases for the exact tracer, each with an answer derived
//! by hand (or by the independent piecewise-linear / dense references in
//! `exact_support`).

use crate::exact_support::*;
use view::cpu::{ExactHit, ExactTracer};
use view::{Border, PrismRay, Surface};

fn surf(w: usize, h: usize, border: Border, heights: Vec<f32>) -> Surface {
    Surface::from_heights(w, h, border, heights, 0.1)
}

fn trace(s: &Surface, origin: [f32; 3], dir: [f32; 3]) -> (PrismRay, ExactHit) {
    let ray = PrismRay::clip(origin, dir).expect("ray meets the prism");
    (ray, ExactTracer::new(s).trace(&ray))
}

/// A 4×3 map with distinct heights, both borders.
fn distinct(border: Border) -> Surface {
    let h: Vec<f32> = (0..12)
        .map(|k| ((k * 5) % 12) as f32 / 16.0 + 0.125)
        .collect();
    surf(4, 3, border, h)
}

#[test]
fn vertical_rays_on_texel_centres_edges_and_prism_corners() {
    for border in [Border::Wrap, Border::Clamp] {
        let s = distinct(border);
        // Texel centres: M = h[i, j]; α = 1 − h (entry on the lid). Rows
        // of H = 3 are not exact in f32, so the wanted value is M at the f32
        // entry, itself within 1e-7 of h.
        for j in 0..3 {
            for i in 0..4 {
                let (st, tt) = ((i as f32 + 0.5) / 4.0, (j as f32 + 0.5) / 3.0);
                let (ray, hit) = trace(&s, [st, tt, 2.0], [0.0, 0.0, -1.0]);
                let want = 1.0 - m_ref(&s, f64::from(ray.entry[0]), f64::from(ray.entry[1]));
                assert!((want - (1.0 - f64::from(s.heights[j * 4 + i]))).abs() < 1e-6);
                assert!(
                    hit.hit && (hit.alpha - want).abs() < 1e-15,
                    "{border:?} ({i},{j}): {hit:?} want {want}"
                );
            }
        }
        // Texel corners (cell centres) and the prism's corners and sides,
        // against the global reference M.
        for j in 0..=3 {
            for i in 0..=4 {
                let (st, tt) = (i as f32 / 4.0, j as f32 / 3.0);
                let (ray, hit) = trace(&s, [st, tt, 2.0], [0.0, 0.0, -1.0]);
                let want = 1.0 - m_ref(&s, f64::from(ray.entry[0]), f64::from(ray.entry[1]));
                assert!(
                    hit.hit && (hit.alpha - want).abs() < 1e-15,
                    "{border:?} corner ({i},{j}): {hit:?} want {want}"
                );
            }
        }
    }
    // Wrap at the prism corner averages the four corner texels; clamp takes h[0,0].
    let h = vec![0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0];
    let w = surf(3, 3, Border::Wrap, h.clone());
    assert_eq!(trace(&w, [0.0, 0.0, 2.0], [0.0, 0.0, -1.0]).1.alpha, 0.75);
    assert_eq!(trace(&w, [1.0, 1.0, 2.0], [0.0, 0.0, -1.0]).1.alpha, 0.75);
    let c = surf(3, 3, Border::Clamp, h);
    assert_eq!(trace(&c, [0.0, 0.0, 2.0], [0.0, 0.0, -1.0]).1.alpha, 1.0);
    assert_eq!(trace(&c, [1.0, 1.0, 2.0], [0.0, 0.0, -1.0]).1.alpha, 0.0);
}

#[test]
fn vertical_ray_starting_inside_and_upward() {
    let s = surf(2, 2, Border::Clamp, vec![0.25, 0.5, 0.75, 1.0]);
    // Inside above the surface going down: hit at z = M.
    let (ray, hit) = trace(&s, [0.25, 0.25, 0.5], [0.0, 0.0, -1.0]);
    assert_eq!(ray.entry, [0.25, 0.25, 0.5]);
    assert!(hit.hit && (hit.alpha - 0.25).abs() < 1e-15, "{hit:?}");
    // Going up from above the surface: exits through the lid, miss.
    let (ray, hit) = trace(&s, [0.25, 0.25, 0.5], [0.0, 0.0, 1.0]);
    assert!(
        !hit.hit && hit.alpha == f64::from(ray.alpha_exit) && (hit.point[2] - 1.0).abs() < 1e-7,
        "{hit:?}"
    );
    // Starting below the surface: miss by the entry rule.
    let (_, hit) = trace(&s, [0.25, 0.25, 0.125], [0.0, 0.0, -1.0]);
    assert!(!hit.hit);
}

#[test]
fn grazing_rays_over_flat_and_planar_maps() {
    for border in [Border::Wrap, Border::Clamp] {
        let s = surf(8, 8, border, vec![0.5; 64]);
        for dz in [-1e-4f32, -3e-4, -1e-3] {
            let (ray, hit) = trace(&s, [0.0, 0.3, 0.5 + 5e-5], [1.0, 0.2, dz]);
            let (e, d, _) = ray64(&ray);
            let want = (e[2] - 0.5) / -d[2];
            assert!(
                hit.hit && ((hit.alpha - want) / want).abs() < 1e-12,
                "dz {dz}: {hit:?} want {want}"
            );
        }
    }
    // Clamped ramp along s: M = (s·W − 0.5)/(W − 1) between the outer texel
    // centres. A ray rising parallel to the ramp just above it never hits;
    // one just below its slope meets it.
    let w = 16;
    let ramp: Vec<f32> = (0..w).map(|i| i as f32 / (w - 1) as f32).collect();
    let s = surf(w, 1, Border::Clamp, ramp);
    for (z0, expect_hit) in [(0.01f32, false), (-0.0f32, true)] {
        // At s = 0.5/W the ramp is 0; slope dM/ds = W/(W−1).
        let s0 = 0.5 / w as f32;
        let slope = w as f32 / (w - 1) as f32;
        let dir = [1.0, 0.0, slope * 0.999];
        let ray = PrismRay::clip(
            [s0, 0.5, z0.max(0.0) + if expect_hit { 0.001 } else { 0.0 }],
            dir,
        )
        .unwrap();
        let hit = ExactTracer::new(&s).trace(&ray);
        let pl = piecewise_linear_hit(&s, &ray);
        assert_eq!(hit.hit, pl.is_some(), "{hit:?} {pl:?}");
        if let Some(a) = pl {
            assert!((hit.alpha - a).abs() < 1e-9, "{hit:?} want {a}");
        }
    }
}

#[test]
fn rays_along_texel_centre_lines_and_texel_edges() {
    for border in [Border::Wrap, Border::Clamp] {
        let s = make_map(0, 7, 5, border, 42);
        let tracer = ExactTracer::new(&s);
        let mut n_hits = 0;
        for j in 0..=10 {
            // Rows of texel centres (even j) and texel edges (odd j), both directions.
            let t = j as f32 * 0.5 / 5.0;
            for (s0, ds) in [(0.0f32, 1.0f32), (1.0, -1.0)] {
                for dz in [-0.05f32, -0.3, -1.0] {
                    let ray = PrismRay::clip([s0, t, 0.99], [ds, 0.0, dz]).unwrap();
                    let hit = tracer.trace(&ray);
                    let pl = piecewise_linear_hit(&s, &ray);
                    assert_eq!(
                        hit.hit,
                        pl.is_some(),
                        "t {t} ds {ds} dz {dz}: {hit:?} {pl:?}"
                    );
                    if let Some(a) = pl {
                        n_hits += 1;
                        assert!((hit.alpha - a).abs() < 1e-9, "t {t}: {hit:?} want {a}");
                    }
                    // Same along t.
                    let ray = PrismRay::clip([t, s0, 0.99], [0.0, ds, dz]).unwrap();
                    let hit = tracer.trace(&ray);
                    let pl = piecewise_linear_hit(&s, &ray);
                    assert_eq!(
                        hit.hit,
                        pl.is_some(),
                        "s {t} dt {ds} dz {dz}: {hit:?} {pl:?}"
                    );
                    if let Some(a) = pl {
                        assert!((hit.alpha - a).abs() < 1e-9, "s {t}: {hit:?} want {a}");
                    }
                }
            }
        }
        assert!(n_hits > 20, "the cases must exercise hits ({n_hits})");
    }
}

#[test]
fn diagonal_through_cell_corners_over_a_checkerboard() {
    // Checkerboard: along a cell diagonal from a low corner to the next low
    // corner, h00 = h11 = 0 and h10 = h01 = 1, so M = 2u − 2u², peak 0.5 at
    // the cell centre (a texel corner). A horizontal ray at z = 0.5 through
    // texel centres (i+0.5)/W, (i+0.5)/H touches every cell centre: first at
    // the first cell centre past the entry.
    let n = 6;
    let cb: Vec<f32> = (0..n * n)
        .map(|k| if (k % n + k / n) & 1 == 0 { 0.0 } else { 1.0 })
        .collect();
    for border in [Border::Wrap, Border::Clamp] {
        let s = surf(n, n, border, cb.clone());
        let c = 0.5 / n as f32;
        // Start on texel centre (0, 0) (height 0), go diagonally.
        let (ray, hit) = trace(&s, [c, c, 0.5], [1.0, 1.0, 0.0]);
        // First cell centre at s = t = 1/n: α = (1/n − 0.5/n)·√2.
        let (e, _, _) = ray64(&ray);
        let want = (1.0 / n as f64 - e[0]) * 2f64.sqrt();
        assert!(hit.hit, "{border:?}: {hit:?}");
        assert!(
            (hit.alpha - want).abs() < 1e-6,
            "{border:?}: {hit:?} want {want}"
        );
        assert!(f_ref(&s, &ray, hit.alpha).abs() < 1e-12);
        // Lifted by 1e-6: a miss (the ray clears every peak).
        let (_, hit) = trace(&s, [c, c, 0.5 + 1e-6], [1.0, 1.0, 0.0]);
        assert!(!hit.hit, "{border:?}: {hit:?}");
        // Lowered by 1e-6: hits just before the first peak, by the parabola
        // 2u − 2u² = 0.5 − δ → u = 0.5 − √(δ/2), δ = 0.5 − z (z in f32),
        // and α advances √2/n per unit u.
        let z = 0.5f32 - 1e-6;
        let (ray, hit) = trace(&s, [c, c, z], [1.0, 1.0, 0.0]);
        let dn = dense(&s, &ray, 200_000);
        assert!(
            hit.hit && hit.alpha <= dn.bisected.unwrap() + 1e-12,
            "{hit:?}"
        );
        let delta = 0.5 - f64::from(z);
        let want = want - (delta / 2.0).sqrt() * 2f64.sqrt() / n as f64;
        assert!((hit.alpha - want).abs() < 1e-6, "{hit:?} want {want}");
    }
}

#[test]
fn tangent_touch_of_a_saddle_and_of_a_spike_peak() {
    // 2×2 clamp map, h[1,1] = 1: the interior cell is M = u·v. Along the
    // anti-diagonal u + v = 1 at z = 1/4, f = (u − 1/2)² touches 0 once.
    let s = surf(2, 2, Border::Clamp, vec![0.0, 0.0, 0.0, 1.0]);
    let (ray, hit) = trace(&s, [0.0, 1.0, 0.25], [1.0, -1.0, 0.0]);
    let want = 0.5 * 2f64.sqrt();
    assert!(
        hit.hit && (hit.alpha - want).abs() < 1e-7,
        "{hit:?} want {want}"
    );
    assert!(f_ref(&s, &ray, hit.alpha).abs() < 1e-15);
    let (_, hit) = trace(&s, [0.0, 1.0, 0.25 + 1e-7], [1.0, -1.0, 0.0]);
    assert!(!hit.hit, "{hit:?}");
    // A one-texel spike of height 1 in a 3×3 clamp map: its peak is the
    // texel centre (1.5/3, 1.5/3). A horizontal ray at the lid (z = 1)
    // through it touches exactly there; one beside it misses.
    let mut h = vec![0.0; 9];
    h[4] = 1.0;
    let s = surf(3, 3, Border::Clamp, h);
    let (_, hit) = trace(&s, [0.0, 0.5, 1.0], [1.0, 0.0, 0.0]);
    assert!(hit.hit && (hit.alpha - 0.5).abs() < 1e-12, "{hit:?}");
    let (_, hit) = trace(&s, [0.0, 0.51, 1.0], [1.0, 0.0, 0.0]);
    assert!(!hit.hit, "{hit:?}");
}

#[test]
fn heights_exactly_zero_and_one() {
    for border in [Border::Wrap, Border::Clamp] {
        // All zero: a descending ray meets the floor at its exit.
        let z = surf(3, 2, border, vec![0.0; 6]);
        let (ray, hit) = trace(&z, [0.1, 0.2, 1.0], [0.3, 0.4, -1.0]);
        let (e, d, ax) = ray64(&ray);
        let want = e[2] / -d[2];
        assert!(
            hit.hit && hit.alpha == want && want <= ax,
            "{hit:?} {ray:?}"
        );
        assert!(hit.point[2].abs() < 1e-15);
        // All one: any ray through the lid hits at α = 0.
        let o = surf(3, 2, border, vec![1.0; 6]);
        let (_, hit) = trace(&o, [0.1, 0.2, 1.0], [0.3, 0.4, -1.0]);
        assert!(hit.hit && hit.alpha == 0.0, "{hit:?}");
        // Entering through a side wall below height 1: miss by the entry rule.
        let (_, hit) = trace(&o, [-1.0, 0.5, 0.5], [1.0, 0.0, 0.0]);
        assert!(!hit.hit, "{hit:?}");
        // Skimming the lid over an all-one map: f = 0 at entry, hit at 0.
        let (_, hit) = trace(&o, [-1.0, 0.5, 1.0], [1.0, 0.0, 0.0]);
        assert!(hit.hit && hit.alpha == 0.0, "{hit:?}");
    }
}

#[test]
fn exits_through_side_walls_and_lid_are_misses() {
    let s = make_map(8, 9, 7, Border::Wrap, 3);
    let tracer = ExactTracer::new(&s);
    // Above every height (max < 0.96), slightly descending, leaves through x = 1.
    let ray = PrismRay::clip([0.0, 0.4, 0.99], [1.0, 0.1, -0.01]).unwrap();
    let hit = tracer.trace(&ray);
    assert!(!hit.hit && (hit.point[0] - 1.0).abs() < 1e-6, "{hit:?}");
    // Rising ray from above the surface leaves through the lid.
    let ray = PrismRay::clip([0.5, 0.5, 0.97], [0.1, -0.2, 1.0]).unwrap();
    let hit = tracer.trace(&ray);
    assert!(!hit.hit && (hit.point[2] - 1.0).abs() < 1e-6, "{hit:?}");
}

#[test]
fn wrap_seam_uses_the_far_texels() {
    // 4×1 map [0, 0, 0, 1]. The cell x ∈ [−0.5, 0) (s < 1/8) blends texel
    // 3 (u = 0 at x = −1) into texel 0 under wrap: M = −x, so M(s = 0) = 0.5;
    // under clamp it is the constant strip h[0] = 0.
    let h = vec![0.0, 0.0, 0.0, 1.0];
    let w = surf(4, 1, Border::Wrap, h.clone());
    let c = surf(4, 1, Border::Clamp, h);
    // Vertical at s = 0.02: x = −0.42, M = 0.42 (wrap), 0 (clamp).
    assert!((trace(&w, [0.02, 0.5, 1.0], [0.0, 0.0, -1.0]).1.alpha - 0.58).abs() < 1e-7);
    assert_eq!(trace(&c, [0.02, 0.5, 1.0], [0.0, 0.0, -1.0]).1.alpha, 1.0);
    // Horizontal at z = 0.3 entering at s = 0 going +s: wrap enters below
    // (M = 0.5) → miss; clamp rides over zeros until the ramp to texel 3
    // (x ∈ [2, 3]: M = x − 2) meets z = 0.3 at x = 2.3, s = 2.8/4.
    let (_, hw) = trace(&w, [-1.0, 0.5, 0.3], [1.0, 0.0, 0.0]);
    assert!(!hw.hit, "{hw:?}");
    let (_, hc) = trace(&c, [-1.0, 0.5, 0.3], [1.0, 0.0, 0.0]);
    assert!(hc.hit && (hc.alpha - 0.7).abs() < 1e-7, "{hc:?}");
    // Entering at s = 1 going −s at z = 0.6: the wrap seam cell x ∈ [3, 3.5]
    // is M = 1 − (x − 3), 0.5 at the entry, rising toward texel 3: M = 0.6 at
    // x = 3.4, s = 0.975, α = 0.025. Clamp: M(1) = h[3] = 1, enters below.
    let (_, hw) = trace(&w, [1.0, 0.5, 0.6], [-1.0, 0.0, 0.0]);
    assert!(hw.hit && (hw.alpha - 0.025).abs() < 1e-7, "{hw:?}");
    let (_, hc) = trace(&c, [1.0, 0.5, 0.6], [-1.0, 0.0, 0.0]);
    assert!(!hc.hit, "{hc:?}");
}

#[test]
fn entries_on_cell_boundaries_and_hit_at_alpha_zero() {
    let s = distinct(Border::Clamp);
    let tracer = ExactTracer::new(&s);
    // Entering exactly on a texel-centre line (a cell boundary) from above,
    // going either way along s and t: compare with dense sampling.
    for (i, j) in [(1usize, 1usize), (2, 0), (3, 2)] {
        let (st, tt) = ((i as f32 + 0.5) / 4.0, (j as f32 + 0.5) / 3.0);
        for dir in [
            [1.0f32, 0.3, -0.5],
            [-1.0, 0.3, -0.5],
            [0.3, -1.0, -0.5],
            [-0.7, -0.7, -0.2],
        ] {
            let ray = PrismRay::clip([st, tt, 1.0], dir).unwrap();
            let hit = tracer.trace(&ray);
            let dn = dense(&s, &ray, 200_000);
            match dn.bisected {
                Some(b) => assert!(
                    hit.hit && hit.alpha <= b + 1e-12 && (hit.alpha - b).abs() < 1e-9,
                    "({i},{j}) {dir:?}: {hit:?} vs {b}"
                ),
                None => assert!(!hit.hit, "({i},{j}) {dir:?}: {hit:?}"),
            }
        }
    }
    // Entry exactly on the surface: hit at α = 0 (texel (0, 1), centre (1/8, 1/2), exact in f32).
    let h = s.heights[4];
    let ray = PrismRay::clip([0.125, 0.5, h], [0.5, 0.5, 0.3]).unwrap();
    let hit = tracer.trace(&ray);
    assert!(hit.hit && hit.alpha == 0.0, "{hit:?}");
}
