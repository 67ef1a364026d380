//! The report's level-of-detail section (docs/design.md §12): at distances
//! 2×, 4×, 8× and 16× the map's size (orbit distance in quad widths, 45°
//! from the normal), each main method with and without LOD against a
//! supersampled exact image — the exact level-0 tracer at `ss × ss` samples
//! per pixel (pixel-centre grid of a `ss·w × ss·h` image), box-filtered in
//! linear light — by LDR-FLIP over the pixels whose ray meets the prism,
//! with the frame time (GPU timestamps in this process where a GPU is used
//! for timing, else the CPU reference's wall clock), the mean level and the
//! fetches per pixel. Bundles built without `--mips` are left out with a
//! note. Written to `lod.csv` and as a section of `summary.md`.

use std::fmt::Write as _;

use view::cpu::render_cpu;
use view::Frame;
use view::Lod;
use view::Surface;
use view::{load_surface_with, LoadError, LoadOptions};
use view::{Camera, CameraSpec};
use view::{MarchParams, Method, Skips};

use super::flip::{FlipReference, RgbImage};
use super::sweep::{config, image_of};
use super::ReportError;

/// One row of the LOD table.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LodRow {
    /// Bundle (scene) name.
    pub scene: String,
    /// Orbit distance in quad widths (the map's size).
    pub distance: f32,
    /// Method and its settings, e.g. `zones s75 r3 k2`.
    pub setting: String,
    /// `None`: LOD off; else the bias.
    pub lod_bias: Option<f32>,
    /// Mean LDR-FLIP over the pixels whose ray meets the prism.
    pub flip: f64,
    /// Mean marched level over those pixels.
    pub mean_level: f64,
    /// Mean height + zone fetches per such pixel (CPU reference).
    pub fetches: f64,
    /// Median frame time in ms (see [`LodTable::timing`]), if measured.
    pub time_ms: Option<f64>,
}

/// The section's rows and how they were timed.
#[derive(Debug, Clone, Default)]
pub struct LodTable {
    /// Rows, per scene, distance, setting, LOD off then on.
    pub rows: Vec<LodRow>,
    /// How `time_ms` was measured.
    pub timing: String,
    /// Bundles left out and why.
    pub notes: Vec<String>,
    /// Samples per pixel side of the reference.
    pub supersampling: u32,
    /// Image size.
    pub size: (u32, u32),
}

/// Distances in quad widths.
fn distances(quick: bool) -> &'static [f32] {
    if quick {
        &[4.0, 16.0]
    } else {
        &[2.0, 4.0, 8.0, 16.0]
    }
}

fn settings(quick: bool) -> Vec<(String, Method, MarchParams)> {
    let p = |s: f32, r: u32, k: u32| MarchParams::new(s, r, Skips::Count(k)).expect("valid");
    let mut v = vec![
        ("relief s75 r5".to_string(), Method::Relief, p(75.0, 5, 0)),
        ("zones s75 r3 k2".to_string(), Method::Zones, p(75.0, 3, 2)),
    ];
    if !quick {
        v.push(("linear s75".to_string(), Method::Linear, p(75.0, 0, 0)));
        v.push(("pom s75".to_string(), Method::Pom, p(75.0, 0, 0)));
    }
    v
}

fn biases(quick: bool) -> &'static [f32] {
    if quick {
        &[0.0]
    } else {
        &[0.0, 1.0, -1.0]
    }
}

fn camera(s: &Surface, distance: f32, w: u32, h: u32) -> Result<Camera, ReportError> {
    let spec = CameraSpec::Orbit {
        angle_deg: 45.0,
        azimuth_deg: -60.0,
        distance,
        fov_deg: 40.0,
    };
    Camera::new(&spec, s.width, s.height, s.depth, w, h)
        .map_err(|e| ReportError::Params(format!("LOD section camera: {e}")))
}

fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

fn linear_to_srgb(c: f32) -> f32 {
    if c <= 0.003_130_8 {
        c * 12.92
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

/// The exact level-0 image at `ss × ss` samples per pixel, box-filtered in
/// linear light.
fn supersampled_exact(
    s: &Surface,
    distance: f32,
    size: (u32, u32),
    ss: u32,
) -> Result<RgbImage, ReportError> {
    let (w, h) = size;
    let cam = camera(s, distance, w * ss, h * ss)?;
    let params = MarchParams::new(1.0, 0, Skips::Count(0)).expect("valid");
    let big = image_of(&render_cpu(s, &config(&cam, Method::Exact, params)));
    let mut pixels = vec![[0f32; 3]; (w * h) as usize];
    let n = (ss * ss) as f32;
    for (i, px) in pixels.iter_mut().enumerate() {
        let (x, y) = (i as u32 % w, i as u32 / w);
        let mut acc = [0f32; 3];
        for dy in 0..ss {
            for dx in 0..ss {
                let j = ((y * ss + dy) * (w * ss) + x * ss + dx) as usize;
                for (a, &v) in acc.iter_mut().zip(&big.pixels[j]) {
                    *a += srgb_to_linear(v);
                }
            }
        }
        *px = acc.map(|a| linear_to_srgb(a / n));
    }
    Ok(RgbImage {
        width: w as usize,
        height: h as usize,
        pixels,
    })
}

fn mean_over_prism(frame: &Frame, map: &[f32]) -> (f64, f64, f64) {
    let (mut n, mut f, mut lvl, mut fetch) = (0usize, 0f64, 0f64, 0f64);
    for (h, &e) in frame.hits.iter().zip(map) {
        if h.in_prism {
            n += 1;
            f += e as f64;
            lvl += h.level as f64;
            fetch += h.fetches() as f64;
        }
    }
    let d = n.max(1) as f64;
    (f / d, lvl / d, fetch / d)
}

/// Runs the section over `bundles`. `gpu_timing`: time on a GPU in this
/// process (an [`view::gpu::Offscreen`] per bundle); when it cannot be made
/// the CPU reference's wall clock is used (`timing` says which); `None`
/// frames: no timing.
pub fn run(
    bundles: &[std::path::PathBuf],
    quick: bool,
    size: (u32, u32),
    frames: Option<usize>,
    gpu_timing: bool,
    ppd: f64,
) -> Result<LodTable, ReportError> {
    let (size, ss) = if quick { ((64, 64), 2) } else { (size, 4) };
    let mut table = LodTable {
        supersampling: ss,
        size,
        ..Default::default()
    };
    for b in bundles {
        let scene = b
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| b.display().to_string());
        let s = match load_surface_with(
            b,
            &LoadOptions {
                depth: None,
                lod: true,
                ..Default::default()
            },
        ) {
            Ok(s) => s,
            Err(e @ LoadError::NoMips(_)) => {
                table
                    .notes
                    .push(format!("{e}: left out of the LOD section"));
                continue;
            }
            Err(e) => return Err(e.into()),
        };
        let enc = mapgen::read_manifest(b)
            .map(|m| view::gpu::MapEncodings::from_manifest(&m))
            .unwrap_or_default();
        let mut gpu = if gpu_timing && frames.is_some() {
            match view::gpu::Offscreen::new(&s, &enc) {
                Ok(r) => Some(r),
                Err(e) => {
                    let n = format!("LOD section: no GPU timing ({e}); CPU wall clock");
                    if !table.notes.contains(&n) {
                        table.notes.push(n);
                    }
                    None
                }
            }
        } else {
            None
        };
        for &d in distances(quick) {
            let reference = supersampled_exact(&s, d, size, ss)?;
            let fref = FlipReference::new(&reference, ppd)
                .map_err(|e| ReportError::Params(e.to_string()))?;
            let cam = camera(&s, d, size.0, size.1)?;
            for (label, m, p) in settings(quick) {
                let mut lods: Vec<Option<f32>> = vec![None];
                lods.extend(biases(quick).iter().map(|&b| Some(b)));
                for lod in lods {
                    let params = p.with_lod(lod.map(|bias| Lod { bias }));
                    let rc = config(&cam, m, params);
                    let frame = render_cpu(&s, &rc);
                    let res = fref
                        .compare(&image_of(&frame))
                        .map_err(|e| ReportError::Params(e.to_string()))?;
                    let (flip, mean_level, fetches) = mean_over_prism(&frame, &res.map);
                    let time_ms = match (frames, &mut gpu) {
                        (None, _) => None,
                        (Some(n), Some(r)) => {
                            let t = r.time_frames(&rc, n)?;
                            if table.timing.is_empty() {
                                table.timing =
                                    format!("{} on {}", t.source.label(), t.adapter_name);
                            }
                            Some(t.median_ms)
                        }
                        (Some(n), None) => {
                            if table.timing.is_empty() {
                                table.timing = "CPU reference wall clock".into();
                            }
                            let mut ts = Vec::new();
                            for k in 0..=n {
                                let t0 = std::time::Instant::now();
                                std::hint::black_box(render_cpu(&s, &rc));
                                if k > 0 {
                                    ts.push(t0.elapsed().as_secs_f64() * 1e3);
                                }
                            }
                            super::metrics::median(&ts)
                        }
                    };
                    table.rows.push(LodRow {
                        scene: scene.clone(),
                        distance: d,
                        setting: label.clone(),
                        lod_bias: lod,
                        flip,
                        mean_level,
                        fetches,
                        time_ms,
                    });
                }
            }
        }
    }
    if table.timing.is_empty() {
        table.timing = "not measured".into();
    }
    Ok(table)
}

/// `lod.csv`.
pub fn csv(t: &LodTable) -> String {
    let mut s = String::from("scene,distance,setting,lod_bias,flip,mean_level,fetches,time_ms\n");
    for r in &t.rows {
        let _ = writeln!(
            s,
            "{},{},{},{},{:.6},{:.3},{:.2},{}",
            r.scene,
            r.distance,
            r.setting,
            r.lod_bias.map_or("off".into(), |b| b.to_string()),
            r.flip,
            r.mean_level,
            r.fetches,
            r.time_ms.map_or(String::new(), |t| format!("{t:.3}"))
        );
    }
    s
}

/// The section of `summary.md`.
pub fn markdown(t: &LodTable) -> String {
    let mut s = String::from("\n## Level of detail (design §12)\n\n");
    let _ = writeln!(
        s,
        "Orbit at 45° from the normal, distance in quad widths (the map's size), {}×{} pixels; \
reference: the exact level-0 tracer at {}×{} samples per pixel, box-filtered in linear light. \
FLIP, level and fetches are means over the pixels whose ray meets the prism; `off` marches \
level 0, a number is `--lod --lod-bias B`. Time: {}.\n",
        t.size.0, t.size.1, t.supersampling, t.supersampling, t.timing
    );
    for n in &t.notes {
        let _ = writeln!(s, "* {n}");
    }
    if !t.notes.is_empty() {
        s.push('\n');
    }
    if t.rows.is_empty() {
        s.push_str("No bundle with mip chains: nothing measured.\n");
        return s;
    }
    s.push_str(
        "| scene | distance | setting | LOD | FLIP | ×off | level | fetches/px | ms | ×off |\n",
    );
    s.push_str("|---|---|---|---|---|---|---|---|---|---|\n");
    let mut base: Option<(f64, Option<f64>)> = None;
    for r in &t.rows {
        if r.lod_bias.is_none() {
            base = Some((r.flip, r.time_ms));
        }
        let (bf, bt) = base.unwrap_or((r.flip, r.time_ms));
        let ratio = |a: f64, b: f64| {
            if b > 0.0 {
                format!("{:.2}", a / b)
            } else {
                "–".into()
            }
        };
        let _ = writeln!(
            s,
            "| {} | {}× | {} | {} | {:.4} | {} | {:.2} | {:.1} | {} | {} |",
            r.scene,
            r.distance,
            r.setting,
            r.lod_bias.map_or("off".into(), |b| format!("bias {b}")),
            r.flip,
            ratio(r.flip, bf),
            r.mean_level,
            r.fetches,
            r.time_ms.map_or("–".into(), |t| format!("{t:.2}")),
            match (r.time_ms, bt) {
                (Some(a), Some(b)) => ratio(a, b),
                _ => "–".into(),
            }
        );
    }
    s
}
