//! `mapview report`: error against run time for every marcher setting,
//! measured against the exact ground truth (issue 5).
//!
//! For each bundle and view ([`scene::views`]) the exact hits are traced once
//! ([`view::exact`]); then every setting of [`sweep::settings`] is marched
//! on the CPU reference (exact fetch counts), its hits compared with the exact
//! ones ([`metrics`]), its shaded image with the exact shaded image (RMSE and
//! LDR-FLIP, [`flip`]), and its median frame time measured on the GPU when an
//! adapter exists (else CPU wall clock, labelled). Outputs in the output
//! directory: `results.csv`, `results.json`, `summary.md` (the paper's three
//! tables with error columns, zones vs relief at equal error, weaknesses, the
//! stiff-case section [`stiff`] and the mapgen section [`mapgen_section`]),
//! and log–log plots with Pareto fronts ([`plot`]) as SVG and PNG. Everything
//! except the timing columns is deterministic.

pub mod cli;
pub mod flip;
pub mod mapgen_section;
pub mod metrics;
pub mod plot;
pub mod record;
#[cfg(test)]
mod run_tests;
pub mod scene;
pub mod stiff;
pub mod sweep;
pub mod tables;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Serialize;

pub use record::Record;

use view::march::Method;

/// Why a report could not be made, split by who is at fault.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// Bad data: a bundle that cannot be read (mapgen's error names the file).
    #[error(transparent)]
    Mapgen(#[from] mapgen::MapgenError),
    /// Bad data: a bundle the viewer cannot load.
    #[error(transparent)]
    Load(#[from] view::load::LoadError),
    /// Bad data: a bundle lacks something the report needs.
    #[error("{0}")]
    Bundle(String),
    /// Bad parameters.
    #[error("report: {0}")]
    Params(String),
    /// Environment: a file could not be written or read.
    #[error("{path}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// Environment: `--timing gpu` without a usable adapter, or a GPU failure.
    #[error("GPU timing: {0}")]
    Gpu(#[from] view::gpu::GpuError),
    /// Environment: the plot font is missing, or a plot could not be drawn.
    #[error(transparent)]
    Plot(#[from] plot::PlotError),
}

impl ReportError {
    /// An I/O error on `path`.
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        ReportError::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// How frame times are measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimingMode {
    /// GPU when an adapter exists, else CPU wall clock (with a notice).
    Auto,
    /// GPU only; no adapter is an error.
    Gpu,
    /// CPU reference wall clock (rayon over pixels).
    Cpu,
    /// No timing (time columns empty): fully deterministic output.
    Off,
}

impl std::str::FromStr for TimingMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "auto" => Ok(TimingMode::Auto),
            "gpu" => Ok(TimingMode::Gpu),
            "cpu" => Ok(TimingMode::Cpu),
            "off" => Ok(TimingMode::Off),
            o => Err(format!(
                "unknown timing mode `{o}` (expected auto, gpu, cpu or off)"
            )),
        }
    }
}

/// What to sweep and where to write it.
#[derive(Debug, Clone, PartialEq)]
pub struct ReportConfig {
    /// Bundle directories.
    pub bundles: Vec<PathBuf>,
    /// Output directory (created if missing).
    pub out_dir: PathBuf,
    /// Small sweep (4 angles + close-up, 36 settings, 128² images).
    pub quick: bool,
    /// Image size; default 128×128 quick, 256×256 full.
    pub size: Option<(u32, u32)>,
    /// Frame timing.
    pub timing: TimingMode,
    /// Timed frames per setting (after one warm-up); default 3 quick, 7 full.
    pub frames: Option<usize>,
    /// Depth override for every bundle.
    pub depth: Option<f32>,
    /// Show a progress bar on stderr.
    pub progress: bool,
    /// Include the stiff-case section.
    pub stiff_section: bool,
    /// Include the mapgen section (builds bundles of a synthetic map in a temp dir).
    pub mapgen_section: bool,
    /// The command line to print in the summary (how to regenerate it).
    pub command: String,
}

#[cfg(test)]
impl ReportConfig {
    /// Defaults for `bundles` → `out_dir` (the command line sets every field itself).
    pub fn new(bundles: Vec<PathBuf>, out_dir: PathBuf) -> Self {
        ReportConfig {
            bundles,
            out_dir,
            quick: false,
            size: None,
            timing: TimingMode::Auto,
            frames: None,
            depth: None,
            progress: true,
            stiff_section: true,
            mapgen_section: true,
            command: String::new(),
        }
    }
}

/// What a run produced.
#[derive(Debug, Clone, PartialEq)]
pub struct ReportSummary {
    /// Every record, in sweep order.
    pub records: Vec<Record>,
    /// How times were measured (`"GPU timestamps on llvmpipe …"`, `"CPU wall clock …"`, `"not measured"`).
    pub timing_label: String,
    /// Files written.
    pub files: Vec<PathBuf>,
    /// Notices for the user (fallbacks).
    pub notices: Vec<String>,
}

#[derive(Serialize)]
struct Meta<'a> {
    tool: &'static str,
    version: &'static str,
    command: &'a str,
    image_size: [u32; 2],
    quick: bool,
    views: Vec<String>,
    timing: &'a str,
    frames_per_setting: usize,
    cpu: String,
    threads: usize,
    perceptual_metric: &'static str,
    flip_pixels_per_degree: f64,
}

#[derive(Serialize)]
struct JsonOut<'a> {
    meta: Meta<'a>,
    records: &'a [Record],
    stiff: &'a [stiff::CaseResult],
    mapgen: Option<&'a mapgen_section::MapgenFigures>,
}

/// The frame timer of one bundle.
enum Timer {
    Gpu(Box<view::gpu::Offscreen>),
    Cpu,
    Off,
}

fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|v| v.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".to_string())
}

fn write(path: &Path, bytes: &[u8], files: &mut Vec<PathBuf>) -> Result<(), ReportError> {
    std::fs::write(path, bytes).map_err(|e| ReportError::io(path, e))?;
    files.push(path.to_path_buf());
    Ok(())
}

const COLORS: [(&str, [u8; 3]); 4] = [
    ("linear", [127, 127, 127]),
    ("pom", [255, 127, 14]),
    ("relief", [31, 119, 180]),
    ("zones", [44, 160, 44]),
];

fn scatter(
    aggs: &[tables::Aggregate],
    bundle: &str,
    cost: tables::Cost,
    timing_label: &str,
) -> plot::Scatter {
    let series = COLORS
        .iter()
        .map(|(m, c)| plot::Series {
            name: m.to_string(),
            color: *c,
            points: aggs
                .iter()
                .filter(|a| a.bundle == bundle && a.method == *m)
                .filter_map(|a| {
                    let x = match cost {
                        tables::Cost::Time => a.time_ms?,
                        tables::Cost::Fetches => a.fetches,
                    };
                    Some(plot::Point {
                        x,
                        y: a.flip,
                        label: a.setting(),
                    })
                })
                .collect(),
        })
        .filter(|s: &plot::Series| !s.points.is_empty())
        .collect();
    let (what, xl) = match cost {
        tables::Cost::Time => ("time", format!("median ms per frame ({timing_label})")),
        tables::Cost::Fetches => (
            "fetches",
            "fetches per prism pixel (CPU reference, mean)".to_string(),
        ),
    };
    plot::Scatter {
        title: format!("{bundle}: mean FLIP vs {what} (mean over views)"),
        x_label: xl,
        y_label: "mean LDR-FLIP vs exact image".to_string(),
        series,
    }
}

/// Runs the report (see the module docs).
pub fn run(config: &ReportConfig) -> Result<ReportSummary, ReportError> {
    if config.bundles.is_empty() {
        return Err(ReportError::Params("no bundle given".into()));
    }
    let size = config
        .size
        .unwrap_or(if config.quick { (128, 128) } else { (256, 256) });
    if size.0 == 0 || size.1 == 0 || size.0 > 4096 || size.1 > 4096 {
        return Err(ReportError::Params(format!(
            "image size {}x{} must be within 1..4096 on each side",
            size.0, size.1
        )));
    }
    let frames = config
        .frames
        .unwrap_or(if config.quick { 5 } else { 9 })
        .max(1);
    // The plots come last: a missing font fails before the sweep.
    plot::ensure_font()?;
    std::fs::create_dir_all(&config.out_dir).map_err(|e| ReportError::io(&config.out_dir, e))?;
    let ppd = flip::default_pixels_per_degree();
    let views = scene::views(config.quick);
    let settings = sweep::settings(config.quick);

    // Load everything first: a bad bundle fails before any work.
    let mut surfaces = Vec::new();
    for b in &config.bundles {
        let name = b
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| b.display().to_string());
        let manifest = mapgen::read_manifest(b)?;
        surfaces.push((
            name,
            view::load::load_surface(b, config.depth)?,
            view::gpu::MapEncodings::from_manifest(&manifest),
        ));
    }

    let mut notices = Vec::new();
    let mut timing_label = match config.timing {
        TimingMode::Off => "not measured".to_string(),
        TimingMode::Cpu => format!(
            "CPU reference wall clock, {} threads, {}",
            rayon::current_num_threads(),
            cpu_model()
        ),
        _ => String::new(),
    };

    let bar = if config.progress {
        indicatif::ProgressBar::new((surfaces.len() * views.len() * settings.len()) as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {pos}/{len} {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );

    let mut records = Vec::new();
    for (name, surface, encodings) in &surfaces {
        let mut timer = match config.timing {
            TimingMode::Off => Timer::Off,
            TimingMode::Cpu => Timer::Cpu,
            TimingMode::Gpu | TimingMode::Auto => {
                match view::gpu::Offscreen::new(surface, encodings) {
                    Ok(r) => Timer::Gpu(Box::new(r)),
                    Err(e) if config.timing == TimingMode::Auto => {
                        let n = format!("no GPU timing ({e}); using the CPU reference wall clock");
                        if !notices.contains(&n) {
                            notices.push(n);
                        }
                        Timer::Cpu
                    }
                    Err(e) => return Err(e.into()),
                }
            }
        };
        for view in &views {
            bar.set_message(format!("{name} {}", view.label));
            let vd = sweep::prepare_view(surface, view, size, ppd)?;
            let mut zero_skip: Option<((u32, u32), Vec<bool>)> = None;
            for st in &settings {
                let missing = match st.method {
                    Method::MaxMip if surface.maxmip.is_none() => Some(format!("{name}: no maxmip rows (the bundle has no maximum pyramid; rebuild it with `--maps …,maxmip`)")),
                    Method::Cone if surface.cone.is_none() => Some(format!(
                        "{name}: no cone map, cone rows skipped (rebuild with `mapgen build --maps height-normal,dilation,erosion,cone`)"
                    )),
                    _ => None,
                };
                if let Some(n) = missing {
                    if !notices.contains(&n) {
                        notices.push(n);
                    }
                    bar.inc(1);
                    continue;
                }
                let frame = sweep::render_setting(surface, &vd, st);
                let key = (st.params.samples as u32, st.params.refine);
                let hits: Vec<bool> = frame.hits.iter().map(|h| h.hit).collect();
                let z0 = if st.method == Method::Zones {
                    if st.skips_label() == "0" {
                        zero_skip = Some((key, hits.clone()));
                    }
                    zero_skip
                        .as_ref()
                        .filter(|(k, _)| *k == key)
                        .map(|(_, h)| h.clone())
                } else {
                    None
                };
                let time_ms = match &mut timer {
                    Timer::Off => None,
                    Timer::Cpu => {
                        if timing_label.is_empty()
                            || config.timing == TimingMode::Auto && !timing_label.starts_with("CPU")
                        {
                            timing_label = format!(
                                "CPU reference wall clock, {} threads, {}",
                                rayon::current_num_threads(),
                                cpu_model()
                            );
                        }
                        Some(sweep::cpu_time(surface, &vd, st, frames))
                    }
                    Timer::Gpu(r) => {
                        let rc = sweep::config(&vd.camera, st.method, st.params);
                        let t = r.time_frames(&rc, frames)?;
                        if timing_label.is_empty() {
                            timing_label = format!("{} on {}", t.source.label(), t.adapter_name);
                        }
                        Some(t.median_ms)
                    }
                };
                records.push(sweep::evaluate(
                    name,
                    surface,
                    &vd,
                    st,
                    &frame,
                    z0.as_deref(),
                    time_ms,
                )?);
                bar.inc(1);
            }
        }
    }
    bar.finish_and_clear();

    let stiff_results = if config.stiff_section {
        stiff::run_all(if config.quick { 9 } else { 17 })
    } else {
        Vec::new()
    };
    let mapgen_figs = if config.mapgen_section {
        let dir = config.out_dir.join(".mapgen-work");
        let r = mapgen_section::run(if config.quick { 256 } else { 512 }, &dir);
        let _ = std::fs::remove_dir_all(&dir);
        Some(r?)
    } else {
        None
    };

    let mut files = Vec::new();
    let out = &config.out_dir;
    write(
        &out.join("results.csv"),
        tables::csv(&records).as_bytes(),
        &mut files,
    )?;
    let meta = Meta {
        tool: "mapview report",
        version: env!("CARGO_PKG_VERSION"),
        command: &config.command,
        image_size: [size.0, size.1],
        quick: config.quick,
        views: views.iter().map(|v| v.label.clone()).collect(),
        timing: &timing_label,
        frames_per_setting: frames,
        cpu: cpu_model(),
        threads: rayon::current_num_threads(),
        perceptual_metric: "LDR-FLIP (Andersson et al. 2020), mean over the image",
        flip_pixels_per_degree: ppd,
    };
    let json = JsonOut {
        meta,
        records: &records,
        stiff: &stiff_results,
        mapgen: mapgen_figs.as_ref(),
    };
    let text = serde_json::to_string_pretty(&json)
        .map_err(|e| ReportError::Params(format!("JSON: {e}")))?;
    write(&out.join("results.json"), text.as_bytes(), &mut files)?;

    let by_bundle = tables::aggregate(&records, true);
    let pooled = tables::aggregate(&records, false);
    let mut plots = Vec::new();
    let timed = records.iter().all(|r| r.time_ms.is_some());
    let names = tables::bundles(&records);
    let mut targets: Vec<(&[tables::Aggregate], String)> =
        names.iter().map(|n| (&by_bundle[..], n.clone())).collect();
    if names.len() > 1 {
        targets.push((&pooled[..], "all".to_string()));
    }
    for (aggs, b) in targets {
        for cost in [tables::Cost::Time, tables::Cost::Fetches] {
            if cost == tables::Cost::Time && !timed {
                continue;
            }
            let sc = scatter(aggs, &b, cost, &timing_label);
            let stem = format!(
                "{}_flip_vs_{}",
                sanitize(&b),
                if cost == tables::Cost::Time {
                    "time"
                } else {
                    "fetches"
                }
            );
            write(
                &out.join(format!("{stem}.svg")),
                sc.to_svg()?.as_bytes(),
                &mut files,
            )?;
            write(&out.join(format!("{stem}.png")), &sc.to_png()?, &mut files)?;
            plots.push(stem);
        }
    }

    let md = summary_markdown(
        config,
        size,
        frames,
        &timing_label,
        &records,
        &by_bundle,
        &plots,
        &stiff_results,
        mapgen_figs.as_ref(),
    );
    write(&out.join("summary.md"), md.as_bytes(), &mut files)?;
    Ok(ReportSummary {
        records,
        timing_label,
        files,
        notices,
    })
}

fn sanitize(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

#[allow(clippy::too_many_arguments)]
fn summary_markdown(
    config: &ReportConfig,
    size: (u32, u32),
    frames: usize,
    timing_label: &str,
    records: &[Record],
    aggs: &[tables::Aggregate],
    plots: &[String],
    stiff_results: &[stiff::CaseResult],
    mapgen_figs: Option<&mapgen_section::MapgenFigures>,
) -> String {
    let mut s = String::from("# Accuracy and speed of the ray-marching methods\n\n");
    if !config.command.is_empty() {
        let _ = writeln!(s, "Regenerate with `{}`.\n", config.command);
    }
    let _ = writeln!(
        s,
        "Images {}×{} per view; views {} (orbit camera around the prism centre: angle from the surface normal, azimuth 30°, \
distance 1.6 quad widths, 40° field of view; close-up: 60° at 0.3 quad widths), rendered by the viewer's CPU reference \
(`render_cpu`, default light). \
Errors are against the exact first intersection with the bilinear surface (`view::exact`): wrong hit/miss % of the pixels \
whose ray enters the prism, hit error in texels `|(Δs·W, Δt·H)|` and in height (units of the full depth), and the shaded \
image against the shaded exact image: RMSE (sRGB, 1 = full scale) and mean **LDR-FLIP** (Andersson et al. 2020, \
re-implemented in `crates/mapview/src/report/flip.rs`, {:.1} pixels per degree). Fetches are exact counts from the CPU reference \
(height samples + zone texel reads, per pixel whose ray enters the prism). Frame time: median of {} frames after a \
warm-up, **{}**; CPU model {}, {} threads. Timing columns vary between runs; everything else is deterministic.\n",
        size.0,
        size.1,
        scene::views(config.quick).iter().map(|v| v.label.clone()).collect::<Vec<_>>().join(", "),
        flip::default_pixels_per_degree(),
        frames,
        timing_label,
        cpu_model(),
        rayon::current_num_threads()
    );
    let _ = writeln!(s, "## Findings\n");
    s += &tables::findings(
        aggs,
        records.iter().all(|r| r.time_ms.is_some()),
        timing_label,
    );
    s.push('\n');
    if !plots.is_empty() {
        let _ = writeln!(s, "## Plots\n");
        for p in plots {
            let _ = writeln!(s, "![{p}]({p}.png)\n");
        }
        let _ = writeln!(s, "Each point is a setting averaged over views; filled points joined by a staircase are each method's Pareto front (no other setting of that method is both cheaper and more accurate).\n");
    }
    let _ = writeln!(s, "## Paper-style tables\n");
    s += &tables::table1(records);
    s.push('\n');
    s += &tables::table2(records);
    s.push('\n');
    s += &tables::table3(records);
    s.push('\n');
    let _ = writeln!(s, "## Zones against relief at equal error\n");
    let _ = writeln!(
        s,
        "For every setting on relief's Pareto front, the cheapest zones setting whose mean FLIP is no worse; a ratio above 1 \
means zones reach that error for less.\n"
    );
    if records.iter().all(|r| r.time_ms.is_some()) {
        let _ = writeln!(s, "By frame time:");
        s += &tables::zones_vs_relief(aggs, tables::Cost::Time);
        s.push('\n');
    }
    let _ = writeln!(s, "By fetches per pixel:");
    s += &tables::zones_vs_relief(aggs, tables::Cost::Fetches);
    s.push('\n');
    let _ = writeln!(s, "## Pareto fronts (FLIP against fetches)\n");
    s += &tables::fronts(aggs, tables::Cost::Fetches);
    s.push('\n');
    let _ = writeln!(s, "## Where methods go wrong\n");
    s += &tables::weaknesses(records, 1.0, 25);
    s.push('\n');
    if !stiff_results.is_empty() {
        let _ = writeln!(s, "## Stiff and extreme cases\n");
        s += &stiff::markdown(stiff_results);
        let _ = writeln!(s, "The standing test suite (`crates/view/tests/stiff_*.rs`, `tests/stiff_inputs.rs`) asserts the same invariants on these maps and on 8193×3, 8192², δ below a texel and above the map, depths 0.001–1, grazing and vertical rays, and invalid inputs.\n");
    }
    if let Some(m) = mapgen_figs {
        let _ = writeln!(s, "## mapgen: precision, size and build time\n");
        s += &mapgen_section::markdown(m);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timing_mode_parses() {
        assert_eq!("gpu".parse::<TimingMode>(), Ok(TimingMode::Gpu));
        assert!("fast".parse::<TimingMode>().is_err());
    }

    #[test]
    fn bad_inputs_are_errors() {
        let dir = tempfile::tempdir().unwrap();
        let mut c = ReportConfig::new(vec![], dir.path().join("out"));
        assert!(matches!(run(&c), Err(ReportError::Params(_))));
        c.bundles = vec![dir.path().join("missing")];
        let e = run(&c).unwrap_err();
        assert!(e.to_string().contains("missing"), "{e}");
    }
}
