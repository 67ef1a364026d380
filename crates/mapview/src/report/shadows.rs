//! The shadow section (issue 11, item 4): for each data set at the reference
//! depth, view, light and main method, the error of the method's shadow rays
//! against exact oracles, and the frame time with shadows off, hard and soft.
//!
//! # What is judged
//!
//! The method's own hits (its marcher, its sample rate) are taken from a
//! frame rendered with shadows off (hit points do not depend on shadows).
//! For every hit whose shading normal faces the light (`n·l > 0`; elsewhere
//! the viewer traces no ray: attached shadow) the shadow ray of the viewer
//! ([`view::cpu::shadow_visibility`], the CPU twin of `shadow.wgsl`, with
//! the frame's sample spacing `Δ` and, for zones with skips, its dilation
//! skips) is compared with two oracles on the same segment `β ∈ [Δ, β_X]` of
//! the same ray `Q(β) = P + β·l` (the segment is the definition of the
//! shadow ray, design §11; the oracles judge how it is marched):
//!
//! * **hard**: [`view::cpu::exact_occluded`], the exact tracer's first
//!   intersection of the shadow ray with the bilinear surface (f64 per-cell
//!   quadratics). Error: the % of traced hits that the method shadows and
//!   the oracle lights (false shadow) or the reverse (missed shadow).
//! * **soft**: the viewer's penumbra estimate `v = clamp(1/2 − φ/(2r), 0, 1)`
//!   with `φ = sup_β (−g(β))/β`, `g = z − M`, evaluated *exactly* on the
//!   bilinear surface instead of at the marcher's samples ([`exact_phi`]):
//!   along the ray each texel cell's patch is a quadratic in `β`, so
//!   `−g(β)/β = c₀/β + c₁ + c₂β` on each piece between cell crossings, whose
//!   supremum is at a piece end or at `β* = √(c₀/c₂)` (where
//!   `d/dβ = c₂ − c₀/β² = 0`). No samples, no zone maps, no early exit: it
//!   shares no rule with the marcher. Error: mean, 99th percentile and max of
//!   `|v_method − v_exact|` over traced hits.
//!
//! The two oracles agree on hard shadows (`φ ≥ 0` ⟺ the segment meets the
//! surface), which the unit tests check on random maps.
//!
//! Frame times: median frame time of the same frame (method, view, light)
//! with `--shadows off`, `hard` and `soft` — GPU timestamps when an adapter
//! exists (in worker processes, [`super::worker`]), else the CPU reference's
//! wall clock, labelled.

use std::fmt::Write as _;
use std::path::Path;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use view::cpu::render_cpu;
use view::cpu::ExactTracer;
use view::cpu::{exact_occluded, shadow_visibility};
use view::low_level::camera::{stu_normal_to_world, world_to_prism};
use view::low_level::shade::{facing, height_normals, normal_at};
use view::low_level::shadow::{light_in_prism, penumbra_in_prism, shadow_ray};
use view::Surface;
use view::{Frame, RenderConfig};
use view::{Light, Shadows};
use view::{MarchParams, Skips};

use super::metrics::Distribution;
use super::record::setting_label;
use super::scene::ViewSpec;
use super::sweep::{Rate, Setting};
use super::{worker, DataSet, ReportConfig, ReportError, TimingMode};

/// A light of the section: elevation above the quad and azimuth, degrees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SectionLight {
    /// Label in tables.
    pub label: &'static str,
    /// Elevation above the quad's plane, degrees.
    pub elevation_deg: f32,
    /// Azimuth from +x, degrees.
    pub azimuth_deg: f32,
}

impl SectionLight {
    /// The viewer's light from this direction (default material and penumbra).
    pub fn light(&self, shadows: Shadows) -> Light {
        let (se, ce) = self.elevation_deg.to_radians().sin_cos();
        let (sa, ca) = self.azimuth_deg.to_radians().sin_cos();
        Light {
            shadows,
            ..Light::from_dir([ce * ca, ce * sa, se]).expect("unit direction")
        }
    }
}

/// The lights: the viewer's default (`[-0.4, -0.5, 0.75]`: 46.7° up, azimuth
/// −128.7°) and a low light from the same azimuth (10° up), where shadows
/// are long (in prism units, at depth 0.05, still 74° up: z is scaled by 1/depth).
pub const LIGHTS: [SectionLight; 2] = [
    SectionLight {
        label: "default 47°",
        elevation_deg: 46.657,
        azimuth_deg: -128.66,
    },
    SectionLight {
        label: "low 10°",
        elevation_deg: 10.0,
        azimuth_deg: -128.66,
    },
];

/// The sample rate of the section's methods (the paper-table rate).
pub const RATE: u32 = 75;

/// The main methods: linear, pom, relief r2, zones r2 with 1 skip and with
/// skips until no progress, cone r2 at [`RATE`]; maxmip, whose marcher takes
/// no rate, with `samples = RATE` so that its shadow rays step as the others'
/// (the shadow ray samples at `Δ = 1/samples` for every method). Families
/// whose maps a data set lacks are left out there.
pub fn settings(quick: bool) -> Vec<Setting> {
    let want: [(&str, u32, Skips); 7] = [
        ("linear", 0, Skips::Count(0)),
        ("pom", 0, Skips::Count(0)),
        ("relief", 2, Skips::Count(0)),
        ("zones", 2, Skips::Count(1)),
        ("zones", 2, Skips::UntilNoProgress),
        ("cone", 2, Skips::Count(0)),
        ("maxmip", 0, Skips::Count(0)),
    ];
    let all = super::sweep::settings(quick);
    want.iter()
        .filter_map(|&(label, refine, skips)| {
            all.iter()
                .find(|s| {
                    s.label == label
                        && s.params.refine == refine
                        && s.params.skips == skips
                        && (s.rate == Rate::Fixed || s.params.samples as u32 == RATE)
                })
                .map(|s| Setting {
                    params: MarchParams {
                        samples: RATE as f32,
                        ..s.params
                    },
                    ..*s
                })
        })
        .collect()
}

/// One row of the section: a method on one view of one data set under one light.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShadowRecord {
    /// Data set label.
    pub bundle: String,
    /// Scene (bundle directory name).
    pub scene: String,
    /// Depth rendered.
    pub depth: f64,
    /// View label.
    pub view: String,
    /// Light label ([`LIGHTS`]).
    pub light: String,
    /// The setting (`zones s75 r2 k1`, …).
    pub setting: String,
    /// The family (`zones`, …).
    pub method: String,
    /// Hit pixels of the method.
    pub hits: usize,
    /// Hits facing the light, where a shadow ray is traced.
    pub traced: usize,
    /// Traced hits the hard oracle shadows, %.
    pub exact_shadowed_pct: f64,
    /// Method shadowed, oracle lit, % of traced.
    pub false_shadow_pct: f64,
    /// Method lit, oracle shadowed, % of traced.
    pub missed_shadow_pct: f64,
    /// Both together, % of traced.
    pub hard_wrong_pct: f64,
    /// Mean `|v − v_exact|` of soft shadows over traced hits.
    pub soft_err_mean: f64,
    /// 99th percentile of the same.
    pub soft_err_p99: f64,
    /// Maximum of the same.
    pub soft_err_max: f64,
    /// Mean exact soft visibility over traced hits (how much is shadowed).
    pub soft_exact_mean: f64,
    /// Mean fetches (height + zone) of a hard shadow ray, per traced hit.
    pub hard_fetches: f64,
    /// Mean fetches of a soft shadow ray, per traced hit.
    pub soft_fetches: f64,
    /// Median frame time with shadows off, ms.
    pub time_off_ms: Option<f64>,
    /// With hard shadows.
    pub time_hard_ms: Option<f64>,
    /// With soft shadows.
    pub time_soft_ms: Option<f64>,
}

/// `sup_{β ∈ [Δ, β_X]} (M(Q(β)) − Q_z(β))/β` of the shadow ray from `p`
/// along unit `l` (prism coordinates, `β_X` of [`shadow_ray`]), exactly on
/// the bilinear surface in f64 (module docs); `-∞` when the segment is empty.
///
/// Derivation. With `x(β) = (p_s + β l_s)·W − ½`, `y(β) = (p_t + β l_t)·H − ½`
/// and cell `(i, j) = (⌊x⌋, ⌊y⌋)` fixed between two consecutive integer
/// crossings of `x` or `y`, `f_x = x − i = a_x + b_x β`, `f_y = a_y + b_y β`
/// and `M = h₀₀ + A f_x + B f_y + C f_x f_y` (`A = h₁₀ − h₀₀`, `B = h₀₁ − h₀₀`,
/// `C = h₁₁ − h₁₀ − h₀₁ + h₀₀`, texels by the border rule), so
/// `e(β) = M − p_z − β l_z = c₀ + c₁β + c₂β²` with
/// `c₀ = h₀₀ + A a_x + B a_y + C a_x a_y − p_z`,
/// `c₁ = A b_x + B b_y + C (a_x b_y + b_x a_y) − l_z`, `c₂ = C b_x b_y`.
pub fn exact_phi(surface: &Surface, p: [f32; 3], l: [f32; 3], delta: f32) -> f64 {
    let end = shadow_ray(p, l).alpha_exit as f64;
    let d = delta as f64;
    if d >= end || end.is_nan() {
        return f64::NEG_INFINITY;
    }
    let (w, h) = (surface.width as f64, surface.height as f64);
    let [ps, pt, pz] = p.map(f64::from);
    let [ls, lt, lz] = l.map(f64::from);
    let x = |b: f64| (ps + b * ls) * w - 0.5;
    let y = |b: f64| (pt + b * lt) * h - 0.5;
    let mut breaks = vec![d, end];
    for (f0, rate) in [(x(0.0), ls * w), (y(0.0), lt * h)] {
        if rate == 0.0 {
            continue;
        }
        let (a, b) = (f0 + rate * d, f0 + rate * end);
        let (lo, hi) = (a.min(b).ceil() as i64, a.max(b).floor() as i64);
        for k in lo..=hi {
            let beta = (k as f64 - f0) / rate;
            if beta > d && beta < end {
                breaks.push(beta);
            }
        }
    }
    breaks.sort_by(f64::total_cmp);
    breaks.dedup();
    let mut best = f64::NEG_INFINITY;
    for win in breaks.windows(2) {
        let (a, b) = (win[0], win[1]);
        let m = 0.5 * (a + b);
        let (i, j) = (x(m).floor(), y(m).floor());
        let t = |di: i64, dj: i64| surface.texel(i as i64 + di, j as i64 + dj) as f64;
        let (h00, h10, h01, h11) = (t(0, 0), t(1, 0), t(0, 1), t(1, 1));
        let (ca, cb, cc) = (h10 - h00, h01 - h00, h11 - h10 - h01 + h00);
        let (ax, bx) = (x(0.0) - i, ls * w);
        let (ay, by) = (y(0.0) - j, lt * h);
        let c0 = h00 + ca * ax + cb * ay + cc * ax * ay - pz;
        let c1 = ca * bx + cb * by + cc * (ax * by + bx * ay) - lz;
        let c2 = cc * bx * by;
        let phi = |beta: f64| c0 / beta + c1 + c2 * beta;
        best = best.max(phi(a)).max(phi(b));
        if c2 != 0.0 && c0 / c2 > 0.0 {
            let s = (c0 / c2).sqrt();
            if s > a && s < b {
                best = best.max(phi(s));
            }
        }
    }
    best
}

/// The soft visibility of a penumbra estimate `φ` for penumbra `r > 0`
/// (design §11): `clamp(1/2 − φ/(2r), 0, 1)`.
pub fn soft_visibility(phi: f64, r: f64) -> f64 {
    (0.5 - phi / (2.0 * r)).clamp(0.0, 1.0)
}

/// Errors of one frame's shadow rays (module docs). `frame` is the method's
/// frame with shadows off; `light` the section light (its shadow mode is
/// set here).
pub fn judge(
    surface: &Surface,
    tracer: &ExactTracer,
    normals: &[[f32; 3]],
    frame: &Frame,
    setting: &Setting,
    params: &MarchParams,
    light: &SectionLight,
) -> Judged {
    let hard = light.light(Shadows::Hard);
    let soft = light.light(Shadows::Soft);
    let scale = world_to_prism(surface.width, surface.height, surface.depth);
    let l = light_in_prism(scale, hard.dir);
    let r = penumbra_in_prism(scale, soft.dir, soft.penumbra) as f64;
    let delta = params.delta();
    let per: Vec<Option<PixelShadow>> = frame
        .hits
        .par_iter()
        .map(|hr| {
            if !hr.hit {
                return None;
            }
            let n = stu_normal_to_world(normal_at(surface, normals, hr.point[0], hr.point[1]));
            if facing(n, &hard) <= 0.0 {
                return None;
            }
            let mh = shadow_visibility(surface, hr.point, &hard, setting.method, params);
            let ms = shadow_visibility(surface, hr.point, &soft, setting.method, params);
            let ex_hard = exact_occluded(tracer, surface, hr.point, l, delta);
            let phi = exact_phi(surface, hr.point, l, delta);
            Some(PixelShadow {
                method_shadowed: mh.occluded,
                exact_shadowed: ex_hard,
                soft: ms.visibility as f64,
                soft_exact: soft_visibility(phi, r),
                hard_fetches: mh.height_fetches + mh.zone_fetches,
                soft_fetches: ms.height_fetches + ms.zone_fetches,
            })
        })
        .collect();
    let traced: Vec<&PixelShadow> = per.iter().flatten().collect();
    let n = traced.len();
    let pct = |k: usize| {
        if n == 0 {
            0.0
        } else {
            100.0 * k as f64 / n as f64
        }
    };
    let mean = |f: &dyn Fn(&PixelShadow) -> f64| {
        if n == 0 {
            0.0
        } else {
            traced.iter().map(|p| f(p)).sum::<f64>() / n as f64
        }
    };
    let false_shadow = traced
        .iter()
        .filter(|p| p.method_shadowed && !p.exact_shadowed)
        .count();
    let missed = traced
        .iter()
        .filter(|p| !p.method_shadowed && p.exact_shadowed)
        .count();
    let errs: Vec<f64> = traced
        .iter()
        .map(|p| (p.soft - p.soft_exact).abs())
        .collect();
    let dist = Distribution::of(&errs);
    Judged {
        hits: frame.hits.iter().filter(|h| h.hit).count(),
        traced: n,
        exact_shadowed_pct: pct(traced.iter().filter(|p| p.exact_shadowed).count()),
        false_shadow_pct: pct(false_shadow),
        missed_shadow_pct: pct(missed),
        soft_err_mean: dist.mean,
        soft_err_p99: dist.p99,
        soft_err_max: dist.max,
        soft_exact_mean: mean(&|p| p.soft_exact),
        hard_fetches: mean(&|p| p.hard_fetches as f64),
        soft_fetches: mean(&|p| p.soft_fetches as f64),
    }
}

struct PixelShadow {
    method_shadowed: bool,
    exact_shadowed: bool,
    soft: f64,
    soft_exact: f64,
    hard_fetches: u32,
    soft_fetches: u32,
}

/// What [`judge`] measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Judged {
    /// Hit pixels.
    pub hits: usize,
    /// Traced hits.
    pub traced: usize,
    /// % of traced hits the hard oracle shadows.
    pub exact_shadowed_pct: f64,
    /// Method shadowed, oracle lit, % of traced.
    pub false_shadow_pct: f64,
    /// Method lit, oracle shadowed, % of traced.
    pub missed_shadow_pct: f64,
    /// Mean `|v − v_exact|`.
    pub soft_err_mean: f64,
    /// 99th percentile.
    pub soft_err_p99: f64,
    /// Maximum.
    pub soft_err_max: f64,
    /// Mean exact soft visibility.
    pub soft_exact_mean: f64,
    /// Mean hard shadow-ray fetches per traced hit.
    pub hard_fetches: f64,
    /// Mean soft shadow-ray fetches per traced hit.
    pub soft_fetches: f64,
}

/// One frame to time: a setting on a view under a light and shadow mode.
struct TimedCell {
    view: usize,
    setting: usize,
    light: usize,
    shadows: Shadows,
}

/// The render configuration of a cell.
fn cell_config(
    surface: &Surface,
    view: &ViewSpec,
    size: (u32, u32),
    setting: &Setting,
    light: &SectionLight,
    shadows: Shadows,
) -> Result<RenderConfig, ReportError> {
    let camera = view.camera(surface, size.0, size.1)?;
    Ok(RenderConfig {
        camera,
        method: setting.method,
        params: setting.params_for(surface, &camera),
        light: light.light(shadows),
        debug: None,
    })
}

/// The section's output for the report.
pub struct Section {
    /// Every row.
    pub records: Vec<ShadowRecord>,
    /// How its frames were timed.
    pub timing_label: String,
    /// Notices (left-out families, timing fallbacks).
    pub notices: Vec<String>,
    /// Largest peak RSS of its GPU timing workers, kB (0 without).
    pub worker_peak_kb: u64,
    /// GPU timing workers run.
    pub worker_runs: usize,
}

/// Runs the section over `datasets` (the report's, at the reference depth)
/// and `views` (module docs).
pub(super) fn run(
    config: &ReportConfig,
    datasets: &[&DataSet],
    views: &[ViewSpec],
    size: (u32, u32),
    frames: usize,
) -> Result<Section, ReportError> {
    let settings = settings(config.quick);
    let mut notices = Vec::new();
    let mut records = Vec::new();
    let mut timing_label = String::new();
    let mut gpu_failed = false;
    let mut workers = (0u64, 0usize);
    for ds in datasets {
        let surface = &ds.surface;
        let usable: Vec<bool> = settings
            .iter()
            .map(|st| st.missing_map(surface).is_none())
            .collect();
        for (st, _) in settings.iter().zip(&usable).filter(|(_, u)| !**u) {
            let n = format!(
                "shadows: {}: no {} map, so {} is left out",
                ds.scene,
                st.missing_map(surface).unwrap_or("?"),
                st.label
            );
            if !notices.contains(&n) {
                notices.push(n);
            }
        }
        let computed;
        let normals: &[[f32; 3]] = match &surface.normals {
            Some(n) => n,
            None => {
                computed = height_normals(surface);
                &computed
            }
        };
        let tracer = ExactTracer::new(surface);
        // Errors.
        let mut rows: Vec<(usize, usize, usize, ShadowRecord)> = Vec::new();
        for (vi, view) in views.iter().enumerate() {
            for (si, st) in settings.iter().enumerate() {
                if !usable[si] {
                    continue;
                }
                let cfg = cell_config(surface, view, size, st, &LIGHTS[0], Shadows::Off)?;
                let frame = render_cpu(surface, &cfg);
                for (li, light) in LIGHTS.iter().enumerate() {
                    let j = judge(surface, &tracer, normals, &frame, st, &cfg.params, light);
                    rows.push((
                        vi,
                        si,
                        li,
                        ShadowRecord {
                            bundle: ds.label.clone(),
                            scene: ds.scene.clone(),
                            depth: surface
                                .depth
                                .to_string()
                                .parse()
                                .unwrap_or(surface.depth as f64),
                            view: view.label.clone(),
                            light: light.label.to_string(),
                            setting: setting_label(
                                st.label,
                                st.params.samples as u32,
                                st.params.refine,
                                &st.skips_label(),
                            ),
                            method: st.label.to_string(),
                            hits: j.hits,
                            traced: j.traced,
                            exact_shadowed_pct: j.exact_shadowed_pct,
                            false_shadow_pct: j.false_shadow_pct,
                            missed_shadow_pct: j.missed_shadow_pct,
                            hard_wrong_pct: j.false_shadow_pct + j.missed_shadow_pct,
                            soft_err_mean: j.soft_err_mean,
                            soft_err_p99: j.soft_err_p99,
                            soft_err_max: j.soft_err_max,
                            soft_exact_mean: j.soft_exact_mean,
                            hard_fetches: j.hard_fetches,
                            soft_fetches: j.soft_fetches,
                            time_off_ms: None,
                            time_hard_ms: None,
                            time_soft_ms: None,
                        },
                    ));
                }
            }
        }
        // Times.
        let mut cells = Vec::new();
        for &(vi, si, li, _) in &rows {
            for shadows in Shadows::ALL {
                cells.push(TimedCell {
                    view: vi,
                    setting: si,
                    light: li,
                    shadows,
                });
            }
        }
        let times = time_cells(
            config,
            ds,
            views,
            &settings,
            &cells,
            size,
            frames,
            &mut gpu_failed,
            &mut timing_label,
            &mut notices,
            &mut workers,
        )?;
        for (k, (_, _, _, mut rec)) in rows.into_iter().enumerate() {
            rec.time_off_ms = times[3 * k];
            rec.time_hard_ms = times[3 * k + 1];
            rec.time_soft_ms = times[3 * k + 2];
            records.push(rec);
        }
    }
    if timing_label.is_empty() {
        timing_label = "not measured".to_string();
    }
    Ok(Section {
        records,
        timing_label,
        notices,
        worker_peak_kb: workers.0,
        worker_runs: workers.1,
    })
}

/// Times `cells`: GPU (worker processes when the report has a worker
/// executable, else in this process) under `gpu`/`auto`, falling back to the
/// CPU wall clock under `auto` when the GPU is unusable; CPU wall clock under
/// `cpu`; nothing under `off`.
#[allow(clippy::too_many_arguments)]
fn time_cells(
    config: &ReportConfig,
    ds: &DataSet,
    views: &[ViewSpec],
    settings: &[Setting],
    cells: &[TimedCell],
    size: (u32, u32),
    frames: usize,
    gpu_failed: &mut bool,
    label: &mut String,
    notices: &mut Vec<String>,
    workers: &mut (u64, usize),
) -> Result<Vec<Option<f64>>, ReportError> {
    let surface = &ds.surface;
    let cfg_of = |c: &TimedCell| {
        cell_config(
            surface,
            &views[c.view],
            size,
            &settings[c.setting],
            &LIGHTS[c.light],
            c.shadows,
        )
    };
    let cpu = |label: &mut String| -> Result<Vec<Option<f64>>, ReportError> {
        if label.is_empty() {
            *label = format!(
                "CPU reference wall clock, {} threads, {}",
                rayon::current_num_threads(),
                super::cpu_model()
            );
        }
        let mut out = Vec::with_capacity(cells.len());
        for c in cells {
            let rc = cfg_of(c)?;
            out.push(Some(cpu_time(surface, &rc, frames)));
        }
        Ok(out)
    };
    match config.timing {
        TimingMode::Off => return Ok(vec![None; cells.len()]),
        TimingMode::Cpu => return cpu(label),
        _ if *gpu_failed => return cpu(label),
        _ => {}
    }
    let fallback = |notices: &mut Vec<String>, e: &dyn std::fmt::Display| {
        let n = format!("shadows: no GPU timing ({e}); using the CPU reference wall clock");
        if !notices.contains(&n) {
            notices.push(n);
        }
    };
    let gpu = match &config.timing_worker {
        Some(exe) => time_in_workers(
            config, exe, ds, views, settings, cells, size, frames, workers,
        ),
        None => time_in_process(ds, cells, &cfg_of, frames).map_err(|e| match e {
            ReportError::Gpu(g) => {
                let env = g.is_environment_or_limit();
                (g.to_string(), env)
            }
            e => (e.to_string(), false),
        }),
    };
    match gpu {
        Ok((t, l)) => {
            if label.is_empty() {
                *label = l;
            }
            Ok(t)
        }
        Err((m, true)) if config.timing == TimingMode::Auto => {
            fallback(notices, &m);
            *gpu_failed = true;
            cpu(label)
        }
        Err((m, _)) => Err(ReportError::Params(format!("shadow GPU timing: {m}"))),
    }
}

type Timed = (Vec<Option<f64>>, String);

fn time_in_process(
    ds: &DataSet,
    cells: &[TimedCell],
    cfg_of: &dyn Fn(&TimedCell) -> Result<RenderConfig, ReportError>,
    frames: usize,
) -> Result<Timed, ReportError> {
    let mut r = view::gpu::Offscreen::new(&ds.surface, &ds.encodings)?;
    let mut label = String::new();
    let mut out = Vec::with_capacity(cells.len());
    for c in cells {
        let t = r.time_frames(&cfg_of(c)?, frames)?;
        if label.is_empty() {
            label = format!("{} on {}", t.source.label(), t.adapter_name);
        }
        out.push(Some(t.median_ms));
    }
    Ok((out, label))
}

#[allow(clippy::too_many_arguments)]
fn time_in_workers(
    config: &ReportConfig,
    exe: &Path,
    ds: &DataSet,
    views: &[ViewSpec],
    settings: &[Setting],
    cells: &[TimedCell],
    size: (u32, u32),
    frames: usize,
    workers: &mut (u64, usize),
) -> Result<Timed, (String, bool)> {
    let mut wcells = Vec::with_capacity(cells.len());
    for c in cells {
        let v = &views[c.view];
        let camera = v
            .camera(&ds.surface, size.0, size.1)
            .map_err(|e| (e.to_string(), false))?;
        let st = &settings[c.setting];
        let params = st.params_for(&ds.surface, &camera);
        let mut wc = worker::Cell::new(v, st.method, &params);
        let l = LIGHTS[c.light].light(c.shadows);
        wc.light = Some(l.dir);
        wc.shadows = Some(c.shadows.name().to_string());
        wcells.push(wc);
    }
    let mut out = Vec::with_capacity(cells.len());
    let mut label = String::new();
    for chunk in wcells.chunks(config.worker_cells.max(1)) {
        let job = worker::Job {
            bundle: ds.path.clone(),
            depth: ds.depth,
            size,
            frames,
            cells: chunk.to_vec(),
        };
        workers.1 += 1;
        match worker::run_in_child(exe, &job) {
            worker::Reply::Times {
                times,
                label: l,
                peak_rss_kb,
            } => {
                workers.0 = workers.0.max(peak_rss_kb);
                if times.len() != chunk.len() {
                    return Err((
                        format!(
                            "a timing worker returned {} times for {} cells",
                            times.len(),
                            chunk.len()
                        ),
                        true,
                    ));
                }
                out.extend(times.iter().map(|t| Some(t.median_ms)));
                if label.is_empty() {
                    label = l;
                }
            }
            worker::Reply::Failed {
                message,
                environment,
            } => return Err((message, environment)),
        }
    }
    Ok((out, label))
}

/// Median CPU wall time (ms) of `render_cpu(cfg)` over `frames` frames after a warm-up.
pub fn cpu_time(surface: &Surface, cfg: &RenderConfig, frames: usize) -> f64 {
    let mut times = Vec::with_capacity(frames);
    for n in 0..=frames {
        let t = std::time::Instant::now();
        let f = render_cpu(surface, cfg);
        let ms = t.elapsed().as_secs_f64() * 1e3;
        std::hint::black_box(&f);
        if n > 0 {
            times.push(ms);
        }
    }
    super::metrics::median(&times).unwrap_or(0.0)
}

/// `shadows.csv`: every row.
pub fn csv(records: &[ShadowRecord]) -> String {
    let mut s = String::from(
        "bundle,scene,depth,view,light,setting,method,hits,traced,exact_shadowed_pct,false_shadow_pct,missed_shadow_pct,hard_wrong_pct,soft_err_mean,soft_err_p99,soft_err_max,soft_exact_mean,hard_fetches,soft_fetches,time_off_ms,time_hard_ms,time_soft_ms\n",
    );
    let t = |v: Option<f64>| v.map_or(String::new(), |x| format!("{x:.4}"));
    for r in records {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{:.4},{:.4},{:.4},{:.4},{:.6},{:.6},{:.6},{:.6},{:.3},{:.3},{},{},{}",
            r.bundle,
            r.scene,
            r.depth,
            r.view,
            r.light,
            r.setting,
            r.method,
            r.hits,
            r.traced,
            r.exact_shadowed_pct,
            r.false_shadow_pct,
            r.missed_shadow_pct,
            r.hard_wrong_pct,
            r.soft_err_mean,
            r.soft_err_p99,
            r.soft_err_max,
            r.soft_exact_mean,
            r.hard_fetches,
            r.soft_fetches,
            t(r.time_off_ms),
            t(r.time_hard_ms),
            t(r.time_soft_ms)
        );
    }
    s
}

fn mean(v: impl Iterator<Item = f64>) -> Option<f64> {
    let (mut s, mut n) = (0.0, 0usize);
    for x in v {
        s += x;
        n += 1;
    }
    (n > 0).then(|| s / n as f64)
}

fn max(v: impl Iterator<Item = f64>) -> Option<f64> {
    v.fold(None, |m, x| Some(m.map_or(x, |m: f64| m.max(x))))
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("—".to_string(), |x| format!("{x:.digits$}"))
}

fn mean_time(rs: &[&ShadowRecord], f: fn(&ShadowRecord) -> Option<f64>) -> Option<f64> {
    if rs.is_empty() || rs.iter().any(|r| f(r).is_none()) {
        return None;
    }
    mean(rs.iter().filter_map(|r| f(r)))
}

fn ordered(records: &[ShadowRecord], key: fn(&ShadowRecord) -> &str) -> Vec<&str> {
    let mut out: Vec<&str> = Vec::new();
    for r in records {
        if !out.contains(&key(r)) {
            out.push(key(r));
        }
    }
    out
}

/// One table row over `rs`: traced hits, exact shadowed %, hard errors,
/// soft errors, fetches, times and their ratios to shadows off.
fn row(rs: &[&ShadowRecord]) -> String {
    let traced: usize = rs.iter().map(|r| r.traced).sum();
    let toff = mean_time(rs, |r| r.time_off_ms);
    let th = mean_time(rs, |r| r.time_hard_ms);
    let ts = mean_time(rs, |r| r.time_soft_ms);
    let ratio = |t: Option<f64>| match (t, toff) {
        (Some(t), Some(o)) if o > 0.0 => format!("{:.2}×", t / o),
        _ => "—".to_string(),
    };
    format!(
        "{traced} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} ({}) | {} ({}) |",
        opt(mean(rs.iter().map(|r| r.exact_shadowed_pct)), 1),
        opt(mean(rs.iter().map(|r| r.false_shadow_pct)), 3),
        opt(mean(rs.iter().map(|r| r.missed_shadow_pct)), 3),
        opt(mean(rs.iter().map(|r| r.soft_err_mean)), 4),
        opt(max(rs.iter().map(|r| r.soft_err_p99)), 3),
        opt(max(rs.iter().map(|r| r.soft_err_max)), 3),
        opt(mean(rs.iter().map(|r| r.hard_fetches)), 1),
        opt(mean(rs.iter().map(|r| r.soft_fetches)), 1),
        opt(toff, 2),
        opt(th, 2),
        ratio(th),
        opt(ts, 2),
        ratio(ts),
    )
}

const HEAD: &str = "traced hits | exact shadowed % | false shadow % | missed shadow % | soft mean \\|Δv\\| | soft p99 \\|Δv\\| (max over rows) | soft max \\|Δv\\| | fetches / hard ray | fetches / soft ray | ms off | ms hard (× off) | ms soft (× off) |";

/// The section's markdown: what is measured, then per light a table by scene
/// and setting (mean over views) and a table by view and setting (mean over
/// scenes).
pub fn markdown(sec: &Section, size: (u32, u32)) -> String {
    let rs = &sec.records;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Shadow rays of every hit facing the light (traced hits), from the method's own hits at {}×{}, against exact oracles \
on the same segment `[Δ, β_X]` of the same ray (`crates/mapview/src/report/shadows.rs`): **hard** — the exact tracer's \
first intersection of the shadow ray with the bilinear surface (`view::cpu::exact_occluded`); false shadow: the \
method shadows a hit the oracle lights, missed shadow the reverse (% of traced hits). **soft** — the viewer's penumbra \
estimate `v = clamp(1/2 − φ/(2r), 0, 1)`, `φ = sup −g(β)/β`, computed exactly on the bilinear surface (per texel cell \
the patch is a quadratic along the ray; no samples, no zones) against the method's sampled one: `|Δv|` over traced hits. \
Every method's shadow rays step at `Δ = 1/{RATE}` (maxmip's too: its marcher takes no rate); zones with skips skip \
through the dilation map. Frame time: median per frame with `--shadows off|hard|soft`, **{}**; the ratios are to shadows \
off. Lights: {}; penumbra `r` = tan 2.9° (the viewer's default).\n",
        size.0,
        size.1,
        sec.timing_label,
        LIGHTS
            .iter()
            .map(|l| format!("{} (elevation {:.1}°, azimuth {:.1}°)", l.label, l.elevation_deg, l.azimuth_deg))
            .collect::<Vec<_>>()
            .join(", ")
    );
    if rs.is_empty() {
        let _ = writeln!(s, "No rows (no data set could be rendered).\n");
        return s;
    }
    for light in ordered(rs, |r| &r.light) {
        let _ = writeln!(s, "### Light {light}: by scene (mean over views)\n");
        let _ = writeln!(s, "| scene | setting | {HEAD}");
        let _ = writeln!(s, "|---|---|{}", "---:|".repeat(12));
        for b in ordered(rs, |r| &r.bundle) {
            for set in ordered(rs, |r| &r.setting) {
                let sel: Vec<&ShadowRecord> = rs
                    .iter()
                    .filter(|r| r.light == light && r.bundle == b && r.setting == set)
                    .collect();
                if !sel.is_empty() {
                    let _ = writeln!(s, "| {b} | {set} | {}", row(&sel));
                }
            }
        }
        s.push('\n');
        let _ = writeln!(s, "### Light {light}: by view (mean over scenes)\n");
        let _ = writeln!(s, "| view | setting | {HEAD}");
        let _ = writeln!(s, "|---|---|{}", "---:|".repeat(12));
        for v in ordered(rs, |r| &r.view) {
            for set in ordered(rs, |r| &r.setting) {
                let sel: Vec<&ShadowRecord> = rs
                    .iter()
                    .filter(|r| r.light == light && r.view == v && r.setting == set)
                    .collect();
                if !sel.is_empty() {
                    let _ = writeln!(s, "| {v} | {set} | {}", row(&sel));
                }
            }
        }
        s.push('\n');
    }
    s
}

/// One line for the findings: the worst hard and soft errors over settings
/// (pooled over scenes, views and lights) and the cost of shadows.
pub fn summary_line(sec: &Section) -> String {
    let rs = &sec.records;
    if rs.is_empty() {
        return String::new();
    }
    let sets = ordered(rs, |r| &r.setting);
    let pooled =
        |set: &str| -> Vec<&ShadowRecord> { rs.iter().filter(|r| r.setting == set).collect() };
    let range = |f: fn(&ShadowRecord) -> f64| {
        let v: Vec<f64> = sets
            .iter()
            .filter_map(|s| mean(pooled(s).iter().map(|r| f(r))))
            .collect();
        (
            v.iter().copied().fold(f64::INFINITY, f64::min),
            v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        )
    };
    let (hl, hh) = range(|r| r.hard_wrong_pct);
    let (sl, sh) = range(|r| r.soft_err_mean);
    let smax = max(rs.iter().map(|r| r.soft_err_max)).unwrap_or(0.0);
    let all: Vec<&ShadowRecord> = rs.iter().collect();
    let cost = match (
        mean_time(&all, |r| r.time_off_ms),
        mean_time(&all, |r| r.time_hard_ms),
        mean_time(&all, |r| r.time_soft_ms),
    ) {
        (Some(o), Some(h), Some(s)) if o > 0.0 => format!(
            "; frame time with shadows ×{:.2} (hard) and ×{:.2} (soft) of shadows off ({})",
            h / o,
            s / o,
            sec.timing_label
        ),
        _ => String::new(),
    };
    format!(
        "* **Shadows** (settings at s{RATE}, pooled over scenes, views and lights): hard shadows misclassify {hl:.2}–{hh:.2}% \
of the traced hits against the exact shadow oracle; soft visibility differs from the exact penumbra estimate by \
{sl:.4}–{sh:.4} on average (largest single pixel {smax:.2}){cost}.\n"
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use view::Border;

    fn random_surface(seed: u64, w: usize, h: usize, border: Border) -> Surface {
        let mut x = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let hs = (0..w * h)
            .map(|_| {
                x = x
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((x >> 40) % 256) as f32 / 255.0
            })
            .collect();
        Surface::from_heights(w, h, border, hs, 0.2)
    }

    /// Brute force: `sup −g/β` over a very fine grid from the definition,
    /// with `M` from the library's f32 bilinear. It is a lower bound of the
    /// exact supremum and close to it.
    fn brute_phi(s: &Surface, p: [f32; 3], l: [f32; 3], delta: f32) -> f64 {
        let end = shadow_ray(p, l).alpha_exit as f64;
        let n = 20_000;
        (0..=n)
            .map(|k| {
                let b = delta as f64 + (end - delta as f64) * k as f64 / n as f64;
                let q = [
                    p[0] as f64 + b * l[0] as f64,
                    p[1] as f64 + b * l[1] as f64,
                    p[2] as f64 + b * l[2] as f64,
                ];
                let m = view::mesh::oracle::height_f64(s, q[0], q[1]);
                (m - q[2]) / b
            })
            .fold(f64::NEG_INFINITY, f64::max)
    }

    fn unit(v: [f32; 3]) -> [f32; 3] {
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        v.map(|x| x / n)
    }

    #[test]
    fn exact_phi_matches_brute_force_and_the_exact_tracer() {
        let mut checked = 0;
        let mut shadowed = 0;
        for (seed, border) in [(1u64, Border::Wrap), (2, Border::Clamp), (3, Border::Wrap)] {
            let s = random_surface(seed, 7, 5, border);
            let tracer = ExactTracer::new(&s);
            for k in 0..60 {
                let f = k as f32;
                let p = [
                    (0.13 + 0.37 * f).fract(),
                    (0.71 + 0.29 * f).fract(),
                    0.2 + 0.6 * (0.5 + 0.5 * (1.3 * f).sin()),
                ];
                let l = unit([(0.7 * f).cos(), (0.7 * f).sin(), 0.15 + 0.1 * (f % 5.0)]);
                let delta = 1.0 / 64.0;
                let e = exact_phi(&s, p, l, delta);
                let b = brute_phi(&s, p, l, delta);
                if !e.is_finite() {
                    continue;
                }
                checked += 1;
                // The grid is a subset: never above the supremum; and within
                // the grid's Lipschitz bound below it (|d(−g/β)/dβ| is at most
                // a few hundred here; grid step ≤ 1.8/20000).
                assert!(b <= e + 1e-9, "brute {b} above exact {e}");
                assert!(e - b < 0.05, "exact {e} far above brute {b}");
                // Hard shadows: φ ≥ 0 ⟺ the segment meets the surface.
                let occ = exact_occluded(&tracer, &s, p, l, delta);
                if e.abs() > 1e-6 {
                    assert_eq!(occ, e >= 0.0, "φ {e}, tracer {occ}, p {p:?} l {l:?}");
                }
                shadowed += occ as usize;
            }
        }
        assert!(checked > 100, "{checked}");
        assert!(
            shadowed > 10 && shadowed < checked - 10,
            "{shadowed}/{checked}"
        );
    }

    /// On a spiky map under the low light, the section's settings find
    /// shadows with small error; a deliberately coarse shadow ray (Δ = 1/3)
    /// misses thin occluders, and that shows up as error.
    #[test]
    fn judge_finds_a_coarse_shadow_ray_wrong() {
        let n = 32;
        let h: Vec<f32> = (0..n * n)
            .map(|k| {
                if (k % n) % 6 == 2 && (k / n) % 6 == 3 {
                    1.0
                } else {
                    0.1
                }
            })
            .collect();
        let s = super::super::stiff::with_zones(
            Surface::from_heights(n, n, Border::Wrap, h, 0.1),
            &[0.02, 0.05, 0.1, 0.2],
        );
        let normals = height_normals(&s);
        let tracer = ExactTracer::new(&s);
        let v = &super::super::scene::views(true)[1];
        let light = &LIGHTS[1];
        let run = |label: &str, samples: f32| {
            let mut st = settings(true)
                .into_iter()
                .find(|st| st.label == label)
                .unwrap();
            st.params.samples = samples;
            let cfg = cell_config(&s, v, (40, 40), &st, light, Shadows::Off).unwrap();
            let frame = render_cpu(&s, &cfg);
            judge(&s, &tracer, &normals, &frame, &st, &cfg.params, light)
        };
        let fine = run("relief", 200.0);
        assert!(fine.traced > 200, "{fine:?}");
        assert!(
            fine.exact_shadowed_pct > 5.0 && fine.exact_shadowed_pct < 95.0,
            "{fine:?}"
        );
        assert!(
            fine.false_shadow_pct + fine.missed_shadow_pct < 2.0,
            "{fine:?}"
        );
        assert!(fine.soft_err_mean < 0.05, "{fine:?}");
        let zones = run("zones", 200.0);
        assert!(
            zones.false_shadow_pct + zones.missed_shadow_pct < 2.0,
            "{zones:?}"
        );
        let coarse = run("relief", 3.0);
        assert!(
            coarse.missed_shadow_pct > fine.missed_shadow_pct + 2.0,
            "coarse {coarse:?} vs fine {fine:?}"
        );
        assert!(
            coarse.soft_err_mean > fine.soft_err_mean + 0.02,
            "{coarse:?}"
        );
    }

    #[test]
    fn soft_visibility_ramps() {
        assert_eq!(soft_visibility(-1.0, 0.1), 1.0);
        assert_eq!(soft_visibility(1.0, 0.1), 0.0);
        assert!((soft_visibility(0.0, 0.1) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn settings_are_the_main_methods_at_the_rate() {
        for quick in [true, false] {
            let s = settings(quick);
            assert_eq!(s.len(), 7);
            assert!(s.iter().all(|st| st.params.samples == RATE as f32));
            assert!(s.iter().any(|st| st.label == "maxmip"));
        }
    }
}
