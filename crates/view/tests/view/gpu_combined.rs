//! `combined` on the GPU (`sz_march_combined`, `shaders/march_maxmip.wgsl`
//! under `CERTIFICATES_ALL`) against its CPU twin (`march::march_combined`)
//! and against the exact oracle, pixel by pixel, on lavapipe.
//!
//! The comparison against the twin is `gpu_agreement`'s (`compare`,
//! `check`), with its thresholds and the reasons written there:
//!
//! * (A) prism coverage equal on all but 1e-3 of the pixels (the GPU builds
//!   its own pixel ray: ulp-level differences at the prism's silhouette);
//! * (B) on the GPU's own ray: hit/miss equal on all but 1e-3 of the pixels,
//!   |Δα| ≤ `TAU_ALPHA` = 2⁻¹⁶ on all but 1e-3 of the common hits (the same
//!   f32 operations in the same order; the GPU may fuse `a + b·c` and round
//!   divisions within Vulkan's bound, a few ulps, which may flip a decision
//!   where f ≈ 0), and the **fetch counts equal** (zone fetches exactly,
//!   height fetches exactly: the traversal has no loop whose length depends
//!   on rounding beyond such flips, bound 1e-3 of the pixels) — the GPU took
//!   the same entry step, the same unread descents and the same patches;
//! * (C) end to end (the CPU's own pixel ray): hit/miss on all but 1e-3, α
//!   within the ray-precision bound on 80% and within one grid step
//!   `Δ = 1/75` on all but 1e-3 of the common hits.
//!
//! Against `exact` (the f64 oracle, `view::low_level::exact`) on the GPU's own ray:
//! hit/miss equal and |Δα| ≤ 1e-4 (`maxmip_oracle::agrees`) on all but 1e-3
//! of the pixels in the prism. The CPU traversal disagrees with the oracle
//! on 0 of 81 920 pixels per scene (docs/combined.md); the GPU may add the
//! decisions (B) lets flip — rays grazing a patch where f touches 0 within
//! f32 rounding — hence the same 1e-3 bound.
//!
//! Maps: the brick bundle with every map (the entry step reads the cone on
//! steep rays, the zone box on flat ones), the noise map with the dilation
//! map only (the zone box always), the plateau with the cone map only (the
//! cone always) and the brick with the pyramid alone (no entry step: the
//! walk's unread descents only); views 0°, 45° and 75° from the normal. The
//! GPU's mean fetches must also be below maxmip's on the same views (the
//! certificates ran on the GPU, not a fallback to maxmip).

use crate::gpu_agreement::{
    brick_bundle, check, compare, noise, orbit, plateau, require_gpu, settings, write_png, SCALES,
};
use crate::maxmip_oracle::agrees;
use view::cpu::ExactTracer;
use view::cpu::MarchResult;
use view::gpu::uniforms::{GpuHit, HIT_FLAG_HIT, HIT_FLAG_RAY};
use view::gpu::{GpuError, MapEncodings, Offscreen};
use view::{Certificates, MarchParams, Method, Skips};
use view::{PrismRay, Surface};

/// The parameters `mapview --method combined` uses (samples only set the
/// grid step of criterion (C); the traversal has no sampling rate).
fn combined_params() -> MarchParams {
    MarchParams::new(75.0, 0, Skips::Count(0))
        .unwrap()
        .with_certificates(Certificates::All)
}

/// Mean height + zone fetches over the pixels with a ray.
fn mean_fetches(hits: &[GpuHit]) -> f64 {
    let (mut n, mut f) = (0u64, 0u64);
    for g in hits {
        if g.counts[3] & HIT_FLAG_RAY != 0 {
            n += 1;
            f += u64::from(g.counts[0] + g.counts[1]);
        }
    }
    f as f64 / n.max(1) as f64
}

/// Pixels (with a GPU ray) where the GPU's answer on its own ray disagrees
/// with the exact oracle on that ray, and the pixels with a ray.
fn against_exact(surface: &Surface, hits: &[GpuHit]) -> (usize, usize) {
    let tracer = ExactTracer::new(surface);
    let (mut bad, mut n) = (0, 0);
    for g in hits {
        if g.counts[3] & HIT_FLAG_RAY == 0 {
            continue;
        }
        n += 1;
        let ray = PrismRay {
            entry: [g.entry[0], g.entry[1], g.entry[2]],
            dir: [g.dir[0], g.dir[1], g.dir[2]],
            alpha_exit: g.entry[3],
        };
        let hit = g.counts[3] & HIT_FLAG_HIT != 0;
        let got = MarchResult {
            hit,
            alpha: g.hit[0],
            point: ray.at(g.hit[0]),
            height_fetches: g.counts[0],
            zone_fetches: g.counts[1],
            iterations: g.counts[2],
            capped: false,
        };
        if !agrees(&got, &tracer.trace(&ray)) {
            bad += 1;
        }
    }
    (bad, n)
}

/// Renders `surface` with combined (and maxmip, for the fetch comparison)
/// at 0°, 45° and 75° and checks both criteria; skipped without an adapter
/// (unless `SAFEZONE_REQUIRE_GPU=1`).
fn run(name: &str, surface: Surface, encodings: MapEncodings) {
    assert!(
        surface.maxmip.is_some(),
        "{name}: combined needs the pyramid"
    );
    let mut r = match Offscreen::new(&surface, &encodings) {
        Ok(r) => r,
        Err(GpuError::NoAdapter(e)) if !require_gpu() => {
            eprintln!("skipped: no adapter ({e})");
            return;
        }
        Err(e) => panic!("GPU renderer: {e}"),
    };
    let p = combined_params();
    let plain = MarchParams::new(75.0, 0, Skips::Count(0)).unwrap();
    let mut failures = Vec::new();
    for theta in [0.0, 45.0, 75.0] {
        let cam = orbit(&surface, theta);
        let tag = format!("{name}-{theta}-combined");
        let frame = r
            .render(&settings(cam, Method::MaxMip, p), &SCALES, true)
            .unwrap();
        let hits = frame.quad_hits().unwrap();
        let (st, diff) = compare(&tag, &surface, &cam, Method::MaxMip, p, hits);
        let mut bad = check(&tag, &st, true);
        // Against the oracle on the GPU's own ray (module docs).
        let (ex_bad, ex_n) = against_exact(&surface, hits);
        if ex_bad as f64 > 1e-3 * ex_n.max(1) as f64 {
            bad.push(format!(
                "{tag}: GPU against exact: {ex_bad} of {ex_n} px disagree (hit/miss or |Δα| > 1e-4)"
            ));
        }
        let mm = r
            .render(&settings(cam, Method::MaxMip, plain), &SCALES, true)
            .unwrap();
        let (fc, fm) = (mean_fetches(hits), mean_fetches(mm.quad_hits().unwrap()));
        if fc >= fm || fc.is_nan() {
            bad.push(format!(
                "{tag}: GPU fetches {fc:.2} per pixel not below maxmip's {fm:.2}"
            ));
        }
        eprintln!("{tag}: {st:?}; against exact {ex_bad}/{ex_n}; fetches {fc:.2} (maxmip {fm:.2})");
        if !bad.is_empty() {
            let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
            write_png(&dir.join(format!("{tag}-difference.png")), &diff);
            eprintln!("wrote {tag}-difference.png to {}", dir.display());
            failures.extend(bad);
        }
    }
    assert!(
        failures.is_empty(),
        "disagreements:\n{}",
        failures.join("\n")
    );
}

#[test]
#[cfg_attr(
    not(safezone_gpu),
    ignore = "no Vulkan driver found at build time (see crates/view/build.rs)"
)]
fn combined_brick_every_map_agrees() {
    let (s, enc) = brick_bundle();
    assert!(s.dilation.is_some() && s.cone.is_some());
    run("brick", s, enc);
}

#[test]
#[cfg_attr(
    not(safezone_gpu),
    ignore = "no Vulkan driver found at build time (see crates/view/build.rs)"
)]
fn combined_brick_pyramid_only_agrees() {
    let (mut s, enc) = brick_bundle();
    s.dilation = None;
    s.erosion = None;
    s.cone = None;
    run("brick-pyramid", s, enc);
}

#[test]
#[cfg_attr(
    not(safezone_gpu),
    ignore = "no Vulkan driver found at build time (see crates/view/build.rs)"
)]
fn combined_noise_dilation_only_agrees() {
    let s = noise().with_maxmip();
    assert!(s.dilation.is_some() && s.cone.is_none());
    run("noise-dilation", s, MapEncodings::default());
}

#[test]
#[cfg_attr(
    not(safezone_gpu),
    ignore = "no Vulkan driver found at build time (see crates/view/build.rs)"
)]
fn combined_plateau_cone_only_agrees() {
    let mut s = plateau().with_maxmip().with_cone();
    s.dilation = None;
    s.erosion = None;
    run("plateau-cone", s, MapEncodings::default());
}
