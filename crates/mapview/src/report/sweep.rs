//! The sweep: for each bundle and view, the exact image once, then every
//! method setting — the viewer's CPU frame (`render_cpu`: hits with exact
//! fetch counts, shaded image), its errors against the exact hits and the
//! exact shaded image, and the median frame time (GPU when an adapter
//! exists, else CPU wall clock).

use view::camera::Camera;
use view::march::{MarchParams, Method, Skips};
use view::render::{render_cpu, Frame, HitRecord, RenderConfig};
use view::shade::Light;
use view::Surface;

use super::flip::{FlipReference, RgbImage};
use super::metrics::{compare_hits, fetch_distribution, rmse, PixelOutcome};
use super::record::Record;
use super::scene::ViewSpec;
use super::ReportError;

/// One method setting of the sweep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Setting {
    /// The method (never `Exact`).
    pub method: Method,
    /// Samples, refinements, skips.
    pub params: MarchParams,
}

impl Setting {
    /// Skips as the report prints them (`-` for methods without skips).
    pub fn skips_label(&self) -> String {
        match (self.method, self.params.skips) {
            (Method::Zones, Skips::Count(n)) => n.to_string(),
            (Method::Zones, Skips::UntilNoProgress) => "until".to_string(),
            _ => "-".to_string(),
        }
    }
}

/// The settings swept: `linear` and `pom` over the sample rates, `relief`
/// and `cone` over rates × refinements, `zones` over rates × refinements ×
/// skips (0 skips first in each group: the skip-loss check compares against
/// it). `cone` rows are skipped (with a note) for bundles without a cone map.
pub fn settings(quick: bool) -> Vec<Setting> {
    let (samples, refines, skips): (&[u32], &[u32], &[Skips]) = if quick {
        (
            &[10, 25, 75],
            &[0, 2],
            &[
                Skips::Count(0),
                Skips::Count(1),
                Skips::Count(2),
                Skips::UntilNoProgress,
            ],
        )
    } else {
        (
            &[10, 25, 50, 75, 100, 150, 200],
            &[0, 1, 2, 4, 8],
            &[
                Skips::Count(0),
                Skips::Count(1),
                Skips::Count(2),
                Skips::Count(4),
                Skips::UntilNoProgress,
            ],
        )
    };
    let p = |s: u32, r: u32, k: Skips| {
        MarchParams::new(s as f32, r, k).expect("sweep parameters are within the caps")
    };
    let mut v = Vec::new();
    for &s in samples {
        v.push(Setting {
            method: Method::Linear,
            params: p(s, 0, Skips::Count(0)),
        });
        v.push(Setting {
            method: Method::Pom,
            params: p(s, 0, Skips::Count(0)),
        });
        for &r in refines {
            v.push(Setting {
                method: Method::Relief,
                params: p(s, r, Skips::Count(0)),
            });
            v.push(Setting {
                method: Method::Cone,
                params: p(s, r, Skips::Count(0)),
            });
            for &k in skips {
                v.push(Setting {
                    method: Method::Zones,
                    params: p(s, r, k),
                });
            }
        }
    }
    // maxmip has no sampling rate or refinement: one row (rows for bundles
    // without the pyramid are skipped with a note, see report::run).
    v.push(Setting {
        method: Method::MaxMip,
        params: p(samples[0], 0, Skips::Count(0)),
    });
    v
}

/// Per-view data computed once: the camera, the exact hits and the exact image.
pub struct ViewData {
    /// The view.
    pub view: ViewSpec,
    /// The viewer's camera for it.
    pub camera: Camera,
    /// Exact outcomes per pixel.
    pub exact: Vec<PixelOutcome>,
    /// The exact shaded image.
    pub exact_image: RgbImage,
    /// The exact image prepared as FLIP's reference.
    pub flip_ref: FlipReference,
}

/// The render configuration of `method`/`params` for a view.
pub fn config(camera: &Camera, method: Method, params: MarchParams) -> RenderConfig {
    RenderConfig {
        camera: *camera,
        method,
        params,
        light: Light::default(),
        debug: None,
    }
}

/// Traces the exact image of `view` over `surface` (the viewer's `exact` method).
pub fn prepare_view(
    surface: &Surface,
    view: &ViewSpec,
    size: (u32, u32),
    ppd: f64,
) -> Result<ViewData, ReportError> {
    let camera = view.camera(surface, size.0, size.1)?;
    let params = MarchParams::new(1.0, 0, Skips::Count(0)).expect("valid placeholder parameters");
    let frame = render_cpu(surface, &config(&camera, Method::Exact, params));
    let exact_image = image_of(&frame);
    let flip_ref =
        FlipReference::new(&exact_image, ppd).map_err(|e| ReportError::Params(e.to_string()))?;
    Ok(ViewData {
        view: view.clone(),
        camera,
        exact: outcomes(&frame.hits),
        exact_image,
        flip_ref,
    })
}

/// A frame's colour as an sRGB image in [0, 1].
pub fn image_of(frame: &Frame) -> RgbImage {
    let pixels = frame
        .rgba
        .chunks_exact(4)
        .map(|p| {
            [
                p[0] as f32 / 255.0,
                p[1] as f32 / 255.0,
                p[2] as f32 / 255.0,
            ]
        })
        .collect();
    RgbImage {
        width: frame.width as usize,
        height: frame.height as usize,
        pixels,
    }
}

/// CPU reference frame of one setting over a view.
pub fn render_setting(surface: &Surface, vd: &ViewData, setting: &Setting) -> Frame {
    render_cpu(surface, &config(&vd.camera, setting.method, setting.params))
}

/// Per-pixel outcomes of a frame's hit records.
pub fn outcomes(hits: &[HitRecord]) -> Vec<PixelOutcome> {
    hits.iter()
        .map(|h| {
            h.in_prism.then(|| {
                h.hit
                    .then(|| [h.point[0] as f64, h.point[1] as f64, h.point[2] as f64])
            })
        })
        .collect()
}

/// Error and cost of one setting on one view. `zero_skip_hits` are the hit
/// flags of the same samples/refine with 0 skips (zones only), for the
/// skip-loss count; `time_ms` the measured median frame time.
#[allow(clippy::too_many_arguments)]
pub fn evaluate(
    bundle: &str,
    surface: &Surface,
    vd: &ViewData,
    setting: &Setting,
    frame: &Frame,
    zero_skip_hits: Option<&[bool]>,
    time_ms: Option<f64>,
) -> Result<Record, ReportError> {
    let hits = &frame.hits;
    let out = outcomes(hits);
    let cmp = compare_hits(&out, &vd.exact, surface.width, surface.height);
    let img = image_of(frame);
    let fl = vd
        .flip_ref
        .compare(&img)
        .map_err(|e| ReportError::Params(e.to_string()))?;
    let in_prism: Vec<bool> = hits.iter().map(|h| h.in_prism).collect();
    let total: Vec<u32> = hits
        .iter()
        .map(|h| h.height_fetches + h.zone_fetches)
        .collect();
    let hf: Vec<u32> = hits.iter().map(|h| h.height_fetches).collect();
    let zf: Vec<u32> = hits.iter().map(|h| h.zone_fetches).collect();
    let fetches = fetch_distribution(&total, &in_prism);
    let skip_losses = zero_skip_hits.map(|z0| {
        hits.iter()
            .zip(z0)
            .zip(&vd.exact)
            .filter(|((h, z), e)| **z && matches!(e, Some(Some(_))) && !h.hit)
            .count()
    });
    let pct = |n: usize| {
        if cmp.prism_pixels == 0 {
            0.0
        } else {
            100.0 * n as f64 / cmp.prism_pixels as f64
        }
    };
    Ok(Record {
        bundle: bundle.to_string(),
        view: vd.view.label.clone(),
        angle_deg: vd.view.angle_deg,
        method: setting.method.name().to_string(),
        samples: setting.params.samples as u32,
        refine: if matches!(
            setting.method,
            Method::Relief | Method::Zones | Method::Cone
        ) {
            setting.params.refine
        } else {
            0
        },
        skips: setting.skips_label(),
        prism_pixels: cmp.prism_pixels,
        wrong_pct: cmp.wrong_percent(),
        false_miss_pct: pct(cmp.false_misses),
        false_hit_pct: pct(cmp.false_hits),
        floor_tie_pct: pct(cmp.floor_ties),
        skip_losses: if setting.method == Method::Zones {
            Some(skip_losses.unwrap_or(0))
        } else {
            None
        },
        texel_err_mean: cmp.texel_error.mean,
        texel_err_p99: cmp.texel_error.p99,
        height_err_mean: cmp.height_error.mean,
        height_err_p99: cmp.height_error.p99,
        rmse: rmse(&vd.exact_image, &img),
        flip: fl.mean,
        fetches_mean: fetches.mean,
        fetches_p99: fetches.p99,
        height_fetches_mean: fetch_distribution(&hf, &in_prism).mean,
        zone_fetches_mean: fetch_distribution(&zf, &in_prism).mean,
        capped_pixels: hits.iter().filter(|h| h.capped).count(),
        time_ms,
    })
}

/// Median CPU wall time (ms) of rendering the whole view `frames` times
/// (`render_cpu`: rayon over pixels, marching and shading; after one warm-up).
pub fn cpu_time(surface: &Surface, vd: &ViewData, setting: &Setting, frames: usize) -> f64 {
    let mut times = Vec::with_capacity(frames);
    for n in 0..=frames {
        let t = std::time::Instant::now();
        let f = render_setting(surface, vd, setting);
        let ms = t.elapsed().as_secs_f64() * 1e3;
        std::hint::black_box(&f);
        if n > 0 {
            times.push(ms);
        }
    }
    super::metrics::median(&times).unwrap_or(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use view::Border;

    #[test]
    fn settings_put_zero_skips_first_and_are_valid() {
        for quick in [true, false] {
            let s = settings(quick);
            let mut last_group = None;
            for st in &s {
                if st.method == Method::Zones {
                    let g = (st.params.samples as u32, st.params.refine);
                    if last_group != Some(g) {
                        assert_eq!(
                            st.params.skips,
                            Skips::Count(0),
                            "group {g:?} must start with 0 skips"
                        );
                        last_group = Some(g);
                    }
                }
            }
        }
        assert!(settings(true).len() < settings(false).len());
    }

    #[test]
    fn evaluate_a_small_view_end_to_end() {
        // A spike map: linear at 10 samples must be measurably worse than zones at 75.
        let n = 32;
        let h: Vec<f32> = (0..n * n)
            .map(|k| {
                if (k % n) / 4 == 4 && (k / n) / 4 == 4 {
                    1.0
                } else {
                    0.1
                }
            })
            .collect();
        let s = super::super::stiff::with_zones(
            Surface::from_heights(n, n, Border::Wrap, h, 0.2),
            &[0.02, 0.1],
        );
        let v = super::super::scene::views(true)[1].clone();
        let vd = prepare_view(&s, &v, (48, 40), 67.0).unwrap();
        let mut recs = Vec::new();
        for st in [
            Setting {
                method: Method::Linear,
                params: MarchParams::new(10.0, 0, Skips::Count(0)).unwrap(),
            },
            Setting {
                method: Method::Zones,
                params: MarchParams::new(75.0, 4, Skips::Count(0)).unwrap(),
            },
            Setting {
                method: Method::Zones,
                params: MarchParams::new(75.0, 4, Skips::Count(2)).unwrap(),
            },
        ] {
            let f = render_setting(&s, &vd, &st);
            let z0: Vec<bool> = f.hits.iter().map(|h| h.hit).collect();
            recs.push(evaluate("spike", &s, &vd, &st, &f, Some(&z0), None).unwrap());
        }
        let (lin, z0, z2) = (&recs[0], &recs[1], &recs[2]);
        assert!(lin.prism_pixels > 0);
        assert!(
            lin.flip > z0.flip,
            "linear s10 {} vs zones s75 {}",
            lin.flip,
            z0.flip
        );
        assert_eq!(z2.skip_losses, Some(0));
        // Skips only remove samples, never add any.
        assert!(z2.height_fetches_mean < z0.height_fetches_mean);
        assert!(z2.zone_fetches_mean > 0.0 && z0.zone_fetches_mean == 0.0);
        // Same grid, same hit decisions: identical images.
        assert_eq!(z0.wrong_pct, z2.wrong_pct);
    }
}
