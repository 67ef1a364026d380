//! The report's stiff-case section: the synthetic maps of the stiff suite
//! (`crates/view/tests/stiff_*.rs`), marched from a fan of views, with the
//! suite's invariants counted instead of asserted, and how often each method
//! misses an intersection the exact oracle finds — so a weakness such as
//! linear search at 10 samples stepping over a 1-texel spike is shown as a
//! number, not hidden.

use std::fmt::Write as _;

use serde::{Deserialize, Serialize};

use view::cpu::march;
use view::cpu::ExactTracer;
use view::low_level::march::{zones_segment, MAX_REFINE, MAX_SKIPS, MAX_STEPS};
use view::{Border, PrismRay, Surface, ZoneMap};
use view::{MarchParams, Method, Skips};

/// One synthetic case.
pub struct Case {
    /// Short name.
    pub name: &'static str,
    /// The surface with its zone maps.
    pub surface: Surface,
}

/// Adds dilation and erosion maps for `deltas` (mapgen's filter, f32 planes).
pub fn with_zones(mut s: Surface, deltas: &[f32]) -> Surface {
    let (w, h) = (s.width, s.height);
    let mut dil = vec![[0.0f32; 4]; w * h];
    let mut ero = vec![[0.0f32; 4]; w * h];
    for (c, &d) in deltas.iter().enumerate().take(4) {
        let (mx, mn) = mapgen::max_min_2d(
            &s.heights,
            w,
            h,
            mapgen::radius(d as f64, w),
            mapgen::radius(d as f64, h),
            s.border,
        );
        for k in 0..w * h {
            dil[k][c] = mx[k];
            ero[k][c] = mn[k];
        }
    }
    let deltas = &deltas[..deltas.len().min(4)];
    s.dilation = Some(ZoneMap::new(w, h, deltas, dil).expect("valid zone map"));
    s.erosion = Some(ZoneMap::new(w, h, deltas, ero).expect("valid zone map"));
    s
}

fn hash01(seed: u64, i: usize, j: usize) -> f32 {
    let mut x = seed ^ ((i as u64) << 32 | j as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    x ^= x >> 33;
    x = x.wrapping_mul(0xff51_afd7_ed55_8ccd);
    x ^= x >> 33;
    x = x.wrapping_mul(0xc4ce_b9fe_1a85_ec53);
    x ^= x >> 33;
    (x >> 40) as f32 / (1u64 << 24) as f32
}

fn map(w: usize, h: usize, border: Border, depth: f32, f: impl Fn(usize, usize) -> f32) -> Surface {
    Surface::from_heights(
        w,
        h,
        border,
        (0..w * h).map(|k| f(k % w, k / w)).collect(),
        depth,
    )
}

/// The stiff maps shown in the report (small sizes; the suite adds 8193×3 and 8192²).
pub fn cases() -> Vec<Case> {
    let d = [0.004f32, 0.05, 0.3];
    let c = |name, s| Case {
        name,
        surface: with_zones(s, &d),
    };
    vec![
        c("constant 0", map(16, 16, Border::Wrap, 0.1, |_, _| 0.0)),
        c("constant 1", map(16, 16, Border::Wrap, 0.1, |_, _| 1.0)),
        c(
            "1-texel spike",
            map(32, 32, Border::Wrap, 0.2, |i, j| {
                if (i, j) == (16, 16) {
                    1.0
                } else {
                    0.0
                }
            }),
        ),
        c(
            "1-texel ridge",
            map(
                32,
                32,
                Border::Wrap,
                0.2,
                |i, _| if i == 10 { 1.0 } else { 0.1 },
            ),
        ),
        c(
            "cliff (clamp)",
            map(
                32,
                32,
                Border::Clamp,
                0.3,
                |i, _| if i < 16 { 0.0 } else { 1.0 },
            ),
        ),
        c(
            "checkerboard",
            map(16, 16, Border::Wrap, 0.1, |i, j| ((i + j) % 2) as f32),
        ),
        c(
            "white noise",
            map(64, 64, Border::Wrap, 0.1, |i, j| hash01(7, i, j)),
        ),
        c("1x1", map(1, 1, Border::Wrap, 0.1, |_, _| 0.5)),
        c(
            "1x17",
            map(1, 17, Border::Wrap, 0.1, |i, j| hash01(3, i, j)),
        ),
        c("3x5", map(3, 5, Border::Wrap, 0.2, |i, j| hash01(5, i, j))),
    ]
}

/// A ray aimed at `(s, t, 0)` from `angle` off the normal at `azimuth` (degrees).
pub fn aimed_ray(s: &Surface, target: [f64; 2], angle: f64, azimuth: f64) -> Option<PrismRay> {
    PrismRay::aimed(s.width, s.height, s.depth, target, angle, azimuth)
}

/// Settings whose misses the section reports.
pub fn shown_settings() -> Vec<(String, Method, MarchParams)> {
    let p = |s: f32, r: u32, k: Skips| MarchParams::new(s, r, k).expect("valid report settings");
    vec![
        (
            "linear s10".into(),
            Method::Linear,
            p(10.0, 0, Skips::Count(0)),
        ),
        (
            "linear s75".into(),
            Method::Linear,
            p(75.0, 0, Skips::Count(0)),
        ),
        ("pom s10".into(), Method::Pom, p(10.0, 0, Skips::Count(0))),
        (
            "relief s10 r4".into(),
            Method::Relief,
            p(10.0, 4, Skips::Count(0)),
        ),
        (
            "relief s75 r4".into(),
            Method::Relief,
            p(75.0, 4, Skips::Count(0)),
        ),
        (
            "zones s10 r4 k2".into(),
            Method::Zones,
            p(10.0, 4, Skips::Count(2)),
        ),
        (
            "zones s10 r4 kuntil".into(),
            Method::Zones,
            p(10.0, 4, Skips::UntilNoProgress),
        ),
        (
            "zones s75 r4 k2".into(),
            Method::Zones,
            p(75.0, 4, Skips::Count(2)),
        ),
    ]
}

/// Counts for one case.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CaseResult {
    /// Case name.
    pub name: String,
    /// Map size.
    pub size: [usize; 2],
    /// Rays that entered the prism.
    pub rays: usize,
    /// Rays the oracle says hit.
    pub exact_hits: usize,
    /// Per shown setting: exact hits it missed or placed more than one texel
    /// away, as % of the exact hits.
    pub missed_pct: Vec<(String, f64)>,
    /// Non-finite values in any output (must be 0).
    pub non_finite: usize,
    /// Exact hits outside the zones segment for some skip mode (must be 0).
    pub segment_violations: usize,
    /// Zones runs with skips whose hit/miss differs from 0 skips (must be 0).
    pub skip_changes: usize,
    /// Runs over the loop caps (must be 0).
    pub over_caps: usize,
}

/// Angles (degrees from the normal) and azimuths of the fan of views.
pub const ANGLES: [f64; 6] = [0.0, 30.0, 60.0, 75.0, 85.0, 89.9];
/// Azimuths, degrees.
pub const AZIMUTHS: [f64; 3] = [0.0, 45.0, 90.0];

/// Runs one case over an `n × n` grid of targets for every angle and azimuth.
pub fn run_case(c: &Case, n: usize) -> CaseResult {
    let s = &c.surface;
    let tracer = ExactTracer::new(s);
    let shown = shown_settings();
    let mut missed = vec![0usize; shown.len()];
    let mut r = CaseResult {
        name: c.name.to_string(),
        size: [s.width, s.height],
        rays: 0,
        exact_hits: 0,
        missed_pct: Vec::new(),
        non_finite: 0,
        segment_violations: 0,
        skip_changes: 0,
        over_caps: 0,
    };
    let cap = MAX_STEPS + MAX_REFINE + 2 * MAX_SKIPS + 4;
    for &a in &ANGLES {
        for &z in &AZIMUTHS {
            for j in 0..n {
                for i in 0..n {
                    let t = [i as f64 / (n - 1) as f64, j as f64 / (n - 1) as f64];
                    let Some(ray) = aimed_ray(s, t, a, z) else {
                        continue;
                    };
                    r.rays += 1;
                    let ex = tracer.trace(&ray);
                    if !ex.alpha.is_finite() || ex.point.iter().any(|v| !v.is_finite()) {
                        r.non_finite += 1;
                    }
                    r.exact_hits += ex.hit as usize;
                    for k in [
                        Skips::Count(1),
                        Skips::Count(2),
                        Skips::Count(4),
                        Skips::UntilNoProgress,
                    ] {
                        let seg = zones_segment(s, &ray, k);
                        if !seg.alpha1.is_finite() || !seg.alpha2.is_finite() {
                            r.non_finite += 1;
                        }
                        if ex.hit
                            && (seg.empty
                                || (seg.alpha1 as f64) > ex.alpha + 1e-9
                                || ex.alpha > seg.alpha2 as f64 + 1e-9)
                        {
                            r.segment_violations += 1;
                        }
                    }
                    for (idx, (_, m, p)) in shown.iter().enumerate() {
                        let res = march(s, &ray, *m, p);
                        if !res.alpha.is_finite() || res.point.iter().any(|v| !v.is_finite()) {
                            r.non_finite += 1;
                        }
                        if res.iterations > cap || res.height_fetches > cap {
                            r.over_caps += 1;
                        }
                        // Wrong: the exact hit missed, or "found" more than one
                        // texel away from it (stepped over a feature onto what lies behind).
                        let far = || {
                            let ds = (res.point[0] as f64 - ex.point[0]) * s.width as f64;
                            let dt = (res.point[1] as f64 - ex.point[1]) * s.height as f64;
                            ds.hypot(dt) > 1.0
                        };
                        if ex.hit && (!res.hit || far()) {
                            missed[idx] += 1;
                        }
                        if *m == Method::Zones {
                            let z0 = march(
                                s,
                                &ray,
                                Method::Zones,
                                &MarchParams {
                                    skips: Skips::Count(0),
                                    ..*p
                                },
                            );
                            r.skip_changes += (z0.hit != res.hit) as usize;
                        }
                    }
                }
            }
        }
    }
    r.missed_pct = shown
        .iter()
        .zip(&missed)
        .map(|((name, _, _), m)| {
            (
                name.clone(),
                if r.exact_hits == 0 {
                    0.0
                } else {
                    100.0 * *m as f64 / r.exact_hits as f64
                },
            )
        })
        .collect();
    r
}

/// All cases (the report's section); `n` targets per axis.
pub fn run_all(n: usize) -> Vec<CaseResult> {
    cases().iter().map(|c| run_case(c, n)).collect()
}

/// The section's markdown: the invariants, then the miss table with plain
/// sentences for the worst weaknesses.
pub fn markdown(results: &[CaseResult]) -> String {
    let mut s = String::new();
    let rays: usize = results.iter().map(|r| r.rays).sum();
    let bad: usize = results
        .iter()
        .map(|r| r.non_finite + r.segment_violations + r.skip_changes + r.over_caps)
        .sum();
    let _ = writeln!(
        s,
        "{rays} rays over {} synthetic maps (angles {:?}° from the normal, azimuths {:?}°, targets on a grid that includes \
texel edges), every one through the exact oracle, the zones segment for 1/2/4/until-no-progress skips, and the settings below.\n",
        results.len(),
        ANGLES,
        AZIMUTHS
    );
    if bad == 0 {
        let _ = writeln!(
            s,
            "Invariants: no NaN or Inf in any output, every exact hit inside the zones segment, skipping never changed a \
hit/miss decision, every loop within its cap — all held.\n"
        );
    } else {
        let _ = writeln!(s, "**Invariant violations found** (non-finite / segment / skip change / over cap per case below).\n");
    }
    let names: Vec<String> = results
        .first()
        .map(|r| r.missed_pct.iter().map(|(n, _)| n.clone()).collect())
        .unwrap_or_default();
    let _ = write!(s, "| map | size | rays | exact hits |");
    for n in &names {
        let _ = write!(s, " {n} wrong % |");
    }
    let _ = writeln!(s, " violations |");
    let _ = write!(s, "| --- | --- | ---: | ---: |");
    for _ in &names {
        s.push_str(" ---: |");
    }
    s.push_str(" ---: |\n");
    for r in results {
        let _ = write!(
            s,
            "| {} | {}×{} | {} | {} |",
            r.name, r.size[0], r.size[1], r.rays, r.exact_hits
        );
        for (_, p) in &r.missed_pct {
            let _ = write!(s, " {p:.1} |");
        }
        let _ = writeln!(
            s,
            " {} |",
            r.non_finite + r.segment_violations + r.skip_changes + r.over_caps
        );
    }
    s.push('\n');
    let mut worst: Vec<(f64, String)> = Vec::new();
    for r in results {
        for (n, p) in &r.missed_pct {
            if *p >= 5.0 {
                worst.push((*p, format!("{n} misses or misplaces (by more than a texel) {p:.1}% of the exact hits on the {} map", r.name)));
            }
        }
    }
    worst.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    if !worst.is_empty() {
        let _ = writeln!(s, "Weaknesses these cases show (≥ 5% of the exact hits missed or more than a texel off):\n");
        for (_, w) in worst.iter().take(12) {
            let _ = writeln!(s, "- {w}.");
        }
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spike_case_runs_clean() {
        let cs = cases();
        let spike = cs.iter().find(|c| c.name == "1-texel spike").unwrap();
        let r = run_case(spike, 9);
        assert!(r.rays > 0 && r.exact_hits > 0);
        assert_eq!(
            (
                r.non_finite,
                r.segment_violations,
                r.skip_changes,
                r.over_caps
            ),
            (0, 0, 0, 0)
        );
        let md = markdown(&[r]);
        assert!(md.contains("all held"));
        assert!(md.contains("| 1-texel spike | 32×32 |"));
    }
}
