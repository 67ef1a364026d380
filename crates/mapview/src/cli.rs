//! The `mapview` command line: clap arguments → a validated [`ViewConfig`] →
//! library calls. The binary (`src/bin/mapview.rs`) only parses and reports.
//!
//! Backends: `cpu` renders with [`view::render`]; `gpu` with
//! [`view::gpu::Offscreen`] (an error without an adapter); `auto` uses the
//! GPU when it is available and otherwise falls back to the CPU with a
//! one-line notice. `--window` opens the interactive viewer (cargo feature
//! `window`); `--frames N` prints the median GPU frame time.

use std::path::PathBuf;
use std::time::Instant;

use clap::{Parser, ValueEnum};

use view::camera::{Camera, CameraError, CameraSpec};
use view::hits_exr::{write_hits_exr, HitsError};
use view::load::{load_surface, LoadError};
use view::march::{MarchParams, Method, ParamError, Skips};
use view::render::{render_cpu, write_png, DebugView, Frame, RenderConfig};
use view::shade::Light;
use view::Surface;

/// Which renderer draws the frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Backend {
    /// GPU if available, else CPU (with a notice).
    Auto,
    /// CPU reference renderer.
    Cpu,
    /// wgpu renderer.
    Gpu,
}

/// `mapview`: render a safezone bundle.
#[derive(Debug, Clone, Parser)]
#[command(
    name = "mapview",
    version,
    about = "Render a safezone bundle with a ray-marching method"
)]
pub struct Args {
    /// Bundle directory (written by `mapgen build`).
    pub bundle: PathBuf,
    /// Renderer.
    #[arg(long, value_enum, default_value = "auto")]
    pub backend: Backend,
    /// Output PNG (8-bit sRGB RGBA); not needed with `--window`.
    #[arg(short = 'o', long, required_unless_present = "window")]
    pub output: Option<PathBuf>,
    /// linear | relief | pom | zones | exact.
    #[arg(long, default_value = "zones")]
    pub method: Method,
    /// Samples per unit ray length in prism coordinates.
    #[arg(long, default_value_t = 75.0)]
    pub samples: f32,
    /// Refinement iterations (relief: bisections; zones: secant steps), at most 32.
    #[arg(long, default_value_t = 8)]
    pub refine: u32,
    /// Zone skips each way: a count (at most 64) or `max` (until no progress).
    #[arg(long, default_value = "2")]
    pub skips: String,
    /// Image size WxH.
    #[arg(long, default_value = "512x512")]
    pub size: String,
    /// Orbit: angle between view direction and surface normal, degrees.
    #[arg(long, default_value_t = 0.0)]
    pub angle: f32,
    /// Orbit: azimuth of the eye, degrees from +x towards +y.
    #[arg(long, default_value_t = -90.0, allow_negative_numbers = true)]
    pub azimuth: f32,
    /// Orbit: distance from the prism centre, in quad widths.
    #[arg(long, default_value_t = 1.6)]
    pub distance: f32,
    /// Vertical field of view, degrees.
    #[arg(long, default_value_t = 40.0)]
    pub fov: f32,
    /// Look-at camera instead of the orbit: `EX,EY,EZ,TX,TY,TZ` (world coordinates:
    /// the quad spans x ∈ [0, 1], y ∈ [−H/W, 0] with image row 0 at y = 0, height = z·depth).
    #[arg(long, allow_hyphen_values = true)]
    pub look_at: Option<String>,
    /// Direction towards the light, `X,Y,Z` (world).
    #[arg(long, allow_hyphen_values = true)]
    pub light: Option<String>,
    /// Debug view: steps | depth | normal | hits | error.
    #[arg(long)]
    pub debug: Option<DebugView>,
    /// Also write the per-pixel results as a float EXR.
    #[arg(long)]
    pub hits: Option<PathBuf>,
    /// Override the manifest's displacement depth (relative to the quad width).
    #[arg(long)]
    pub depth: Option<f32>,
    /// Open an interactive window (GPU; needs the `window` cargo feature).
    #[arg(long)]
    pub window: bool,
    /// With `--window`: save the last of `--frames` frames here and exit.
    #[arg(long, requires = "window")]
    pub screenshot: Option<PathBuf>,
    /// GPU: render this many frames and print the median frame time (with
    /// `--window --screenshot`: frames before the screenshot).
    #[arg(long)]
    pub frames: Option<usize>,
}

/// Bad command-line values (the user's fault).
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// Unparseable `--size`.
    #[error("--size: expected WxH with positive integers, got `{0}`")]
    Size(String),
    /// Unparseable `--skips`.
    #[error("--skips: expected a count or `max`, got `{0}`")]
    Skips(String),
    /// Unparseable number list.
    #[error("--{flag}: expected {n} comma-separated numbers, got `{value}`")]
    List {
        /// Flag name.
        flag: &'static str,
        /// Expected count.
        n: usize,
        /// What was given.
        value: String,
    },
    /// Zero light direction.
    #[error("--light: the direction must be non-zero and finite")]
    Light,
    /// Marcher parameters out of range.
    #[error(transparent)]
    Params(#[from] ParamError),
}

/// A fully validated invocation.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewConfig {
    /// Bundle directory.
    pub bundle: PathBuf,
    /// Renderer.
    pub backend: Backend,
    /// Output PNG (absent with `--window`).
    pub output: Option<PathBuf>,
    /// Method.
    pub method: Method,
    /// Marcher parameters.
    pub params: MarchParams,
    /// Image size.
    pub size: (u32, u32),
    /// Camera placement.
    pub camera: CameraSpec,
    /// Light.
    pub light: Light,
    /// Debug view.
    pub debug: Option<DebugView>,
    /// Hits EXR output.
    pub hits: Option<PathBuf>,
    /// Depth override.
    pub depth: Option<f32>,
    /// Interactive window.
    pub window: bool,
    /// Window screenshot file.
    pub screenshot: Option<PathBuf>,
    /// Frames to time (GPU) or to render before the screenshot.
    pub frames: Option<usize>,
}

fn numbers(flag: &'static str, value: &str, n: usize) -> Result<Vec<f32>, CliError> {
    let err = || CliError::List {
        flag,
        n,
        value: value.to_string(),
    };
    let v: Vec<f32> = value
        .split(',')
        .map(|x| x.trim().parse::<f32>())
        .collect::<Result<_, _>>()
        .map_err(|_| err())?;
    if v.len() != n || v.iter().any(|x| !x.is_finite()) {
        return Err(err());
    }
    Ok(v)
}

/// Parses `--skips`.
pub fn parse_skips(s: &str) -> Result<Skips, CliError> {
    if s == "max" {
        return Ok(Skips::UntilNoProgress);
    }
    s.parse::<u32>()
        .map(Skips::Count)
        .map_err(|_| CliError::Skips(s.to_string()))
}

/// Parses `--size WxH`.
pub fn parse_size(s: &str) -> Result<(u32, u32), CliError> {
    let err = || CliError::Size(s.to_string());
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(err)?;
    let w: u32 = w.parse().map_err(|_| err())?;
    let h: u32 = h.parse().map_err(|_| err())?;
    if w == 0 || h == 0 || w > 16384 || h > 16384 {
        return Err(err());
    }
    Ok((w, h))
}

impl Args {
    /// Checks every value and builds the [`ViewConfig`] (camera values are
    /// checked against the map when the bundle is loaded).
    pub fn validate(&self) -> Result<ViewConfig, CliError> {
        let params = MarchParams::new(self.samples, self.refine, parse_skips(&self.skips)?)?;
        let size = parse_size(&self.size)?;
        let camera = match &self.look_at {
            Some(v) => {
                let n = numbers("look-at", v, 6)?;
                CameraSpec::LookAt {
                    eye: [n[0], n[1], n[2]],
                    target: [n[3], n[4], n[5]],
                    fov_deg: self.fov,
                }
            }
            None => CameraSpec::Orbit {
                angle_deg: self.angle,
                azimuth_deg: self.azimuth,
                distance: self.distance,
                fov_deg: self.fov,
            },
        };
        let light = match &self.light {
            Some(v) => {
                let n = numbers("light", v, 3)?;
                Light::from_dir([n[0], n[1], n[2]]).ok_or(CliError::Light)?
            }
            None => Light::default(),
        };
        Ok(ViewConfig {
            bundle: self.bundle.clone(),
            backend: self.backend,
            output: self.output.clone(),
            method: self.method,
            params,
            size,
            camera,
            light,
            debug: self.debug,
            hits: self.hits.clone(),
            depth: self.depth,
            window: self.window,
            screenshot: self.screenshot.clone(),
            frames: self.frames,
        })
    }
}

/// Why a run failed.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The bundle could not be read.
    #[error(transparent)]
    Load(#[from] LoadError),
    /// Bad camera values.
    #[error(transparent)]
    Camera(#[from] CameraError),
    /// `--method zones` with skips on a bundle without a dilation map.
    #[error("bundle {0}: --method zones with skips needs a dilation map (rebuild it with one, or pass --skips 0)")]
    NoDilation(PathBuf),
    /// The GPU renderer failed (no adapter with `--backend gpu`, a map it
    /// needs is missing, a limit is exceeded, …).
    #[error("--backend gpu: {0}")]
    Gpu(#[from] view::gpu::GpuError),
    /// `--window` in a build without the `window` feature, or the window failed.
    #[error("--window: {0}")]
    Window(String),
    /// Writing the PNG failed.
    #[error("cannot write {path}: {source}")]
    Png {
        /// Output path.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// Writing the hits EXR failed.
    #[error(transparent)]
    Hits(#[from] HitsError),
}

/// What a run did, for the one-line summary.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    /// Backend that rendered.
    pub backend: Backend,
    /// Render time in seconds (marching + shading, without loading/writing).
    pub seconds: f64,
    /// Pixels whose ray met the prism.
    pub in_prism: usize,
    /// Pixels with a hit.
    pub hits: usize,
    /// Mean height and zone fetches over the pixels in the prism.
    pub mean_fetches: (f64, f64),
    /// Pixels where a loop cap was reached.
    pub capped: usize,
    /// `--frames`: the GPU frame timing.
    pub timing: Option<view::gpu::Timing>,
}

fn summarize(backend: Backend, seconds: f64, frame: &Frame) -> RunSummary {
    let inside: Vec<_> = frame.hits.iter().filter(|h| h.in_prism).collect();
    let n = inside.len().max(1) as f64;
    RunSummary {
        backend,
        seconds,
        in_prism: inside.len(),
        hits: inside.iter().filter(|h| h.hit).count(),
        mean_fetches: (
            inside.iter().map(|h| h.height_fetches as f64).sum::<f64>() / n,
            inside.iter().map(|h| h.zone_fetches as f64).sum::<f64>() / n,
        ),
        capped: inside.iter().filter(|h| h.capped).count(),
        timing: None,
    }
}

/// The render configuration of `cfg` over `surface` (its camera placed for the
/// surface's size and depth); shared by the CPU, GPU and window paths.
fn render_config(cfg: &ViewConfig, surface: &Surface) -> Result<RenderConfig, CameraError> {
    let camera = Camera::new(
        &cfg.camera,
        surface.width,
        surface.height,
        surface.depth,
        cfg.size.0,
        cfg.size.1,
    )?;
    Ok(RenderConfig {
        camera,
        method: cfg.method,
        params: cfg.params,
        light: cfg.light,
        debug: cfg.debug,
    })
}

/// The GPU path: `Ok(None)` when there is no adapter and `auto` may fall back.
fn render_on_gpu(
    cfg: &ViewConfig,
    fallback: bool,
) -> Result<Option<(Frame, RunSummary)>, RunError> {
    use view::gpu::{GpuError, MapEncodings, Offscreen};
    let surface = load_surface(&cfg.bundle, cfg.depth)?;
    let encodings = mapgen::read_manifest(&cfg.bundle)
        .map(|m| MapEncodings::from_manifest(&m))
        .unwrap_or_default();
    let mut renderer = match Offscreen::new(&surface, &encodings) {
        Ok(r) => r,
        Err(GpuError::NoAdapter(e)) if fallback => {
            eprintln!("mapview: no GPU adapter ({e}); rendering on the CPU");
            return Ok(None);
        }
        Err(e) => return Err(e.into()),
    };
    let rc = render_config(cfg, &surface)?;
    let t = Instant::now();
    let frame = renderer.render_config(&rc)?;
    let seconds = t.elapsed().as_secs_f64();
    let mut summary = summarize(Backend::Gpu, seconds, &frame);
    if let Some(n) = cfg.frames {
        summary.timing = Some(renderer.time_frames(&rc, n.max(1))?);
    }
    Ok(Some((frame, summary)))
}

#[cfg(feature = "window")]
fn run_window(cfg: &ViewConfig) -> Result<RunSummary, RunError> {
    use crate::window::{run_window, Orbit, WindowOptions};
    use view::gpu::{MapEncodings, Renderer};
    use view::render::DebugScales;
    let surface = load_surface(&cfg.bundle, cfg.depth)?;
    let encodings = mapgen::read_manifest(&cfg.bundle)
        .map(|m| MapEncodings::from_manifest(&m))
        .unwrap_or_default();
    let (angle, azimuth, distance, fov) = match cfg.camera {
        CameraSpec::Orbit {
            angle_deg,
            azimuth_deg,
            distance,
            fov_deg,
        } => (angle_deg, azimuth_deg, distance, fov_deg),
        CameraSpec::LookAt { fov_deg, .. } => (0.0, -90.0, 1.6, fov_deg),
    };
    let rc = render_config(cfg, &surface)?;
    Renderer::check_gpu(rc.method, rc.debug)?;
    // Fixed debug scales in the window (the CPU scales each frame to its own
    // maximum; a live view keeps them steady): iterations of a full march, α to √3.
    let scales = DebugScales {
        steps: (cfg.params.samples * 1.75).max(1.0),
        depth: [0.0, 3.0f32.sqrt()],
    };
    let (mw, mh, depth) = (surface.width, surface.height, surface.depth);
    let make = move |o: &Orbit, w: u32, h: u32| -> Camera {
        let spec = CameraSpec::Orbit {
            angle_deg: o.theta_deg,
            azimuth_deg: o.phi_deg,
            distance: o.distance,
            fov_deg: fov,
        };
        Camera::new(&spec, mw, mh, depth, w.max(1), h.max(1)).expect("orbit values kept in range")
    };
    let opts = WindowOptions {
        orbit: Orbit {
            theta_deg: angle,
            phi_deg: azimuth,
            distance,
        },
        size: (rc.camera.width, rc.camera.height),
        method: rc.method,
        params: rc.params,
        light: rc.light,
        debug: rc.debug,
        scales,
        screenshot: cfg.screenshot.clone(),
        frames: cfg.frames,
    };
    run_window(&surface, &encodings, opts, Box::new(make))
        .map_err(|e| RunError::Window(e.to_string()))?;
    Ok(RunSummary {
        backend: Backend::Gpu,
        seconds: 0.0,
        in_prism: 0,
        hits: 0,
        mean_fetches: (0.0, 0.0),
        capped: 0,
        timing: None,
    })
}

#[cfg(not(feature = "window"))]
fn run_window(_cfg: &ViewConfig) -> Result<RunSummary, RunError> {
    Err(RunError::Window(
        "this mapview was built without the `window` feature".into(),
    ))
}

fn render_on_cpu(cfg: &ViewConfig, notice: bool) -> Result<(Frame, RunSummary), RunError> {
    let _ = notice;
    let surface = load_surface(&cfg.bundle, cfg.depth)?;
    if cfg.method == Method::Zones
        && surface.dilation.is_none()
        && cfg.params.skips != Skips::Count(0)
    {
        return Err(RunError::NoDilation(cfg.bundle.clone()));
    }
    let rc = render_config(cfg, &surface)?;
    let t = Instant::now();
    let frame = render_cpu(&surface, &rc);
    let seconds = t.elapsed().as_secs_f64();
    let summary = summarize(Backend::Cpu, seconds, &frame);
    Ok((frame, summary))
}

/// Renders as `cfg` says and writes the outputs.
pub fn run(cfg: &ViewConfig) -> Result<RunSummary, RunError> {
    if cfg.window {
        return run_window(cfg);
    }
    // `exact` and the `error` view need the exact tracer: CPU only (auto
    // picks the CPU for them; --backend gpu reports it).
    let cpu_only = cfg.method == Method::Exact || cfg.debug == Some(DebugView::Error);
    let (frame, summary) = match cfg.backend {
        Backend::Cpu => render_on_cpu(cfg, false)?,
        Backend::Auto if cpu_only => render_on_cpu(cfg, false)?,
        Backend::Auto => match render_on_gpu(cfg, true)? {
            Some(r) => r,
            None => render_on_cpu(cfg, true)?,
        },
        Backend::Gpu => render_on_gpu(cfg, false)?.expect("no fallback asked for"),
    };
    let output = cfg.output.clone().expect("-o is required without --window");
    write_png(&frame, &output).map_err(|source| RunError::Png {
        path: output.clone(),
        source,
    })?;
    if let Some(p) = &cfg.hits {
        write_hits_exr(&frame, p)?;
    }
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(extra: &[&str]) -> Result<Args, clap::Error> {
        let mut v = vec!["mapview", "b", "-o", "x.png"];
        v.extend_from_slice(extra);
        Args::try_parse_from(v)
    }

    #[test]
    fn parses_and_validates() {
        let a = args(&[
            "--method",
            "relief",
            "--skips",
            "max",
            "--size",
            "64x32",
            "--azimuth",
            "-45",
        ])
        .unwrap();
        let c = a.validate().unwrap();
        assert_eq!(c.method, Method::Relief);
        assert_eq!(c.params.skips, Skips::UntilNoProgress);
        assert_eq!(c.size, (64, 32));
        let la = args(&["--look-at", "0.5,-1,1,0.5,0.5,0", "--light", "-1,0,1"])
            .unwrap()
            .validate()
            .unwrap();
        assert!(matches!(la.camera, CameraSpec::LookAt { .. }));
        assert!(args(&["--method", "nope"]).is_err());
        assert!(args(&["--debug", "error"]).is_ok());
        for bad in [
            &["--size", "0x4"][..],
            &["--skips", "65"],
            &["--skips", "few"],
            &["--refine", "33"],
            &["--samples", "0"],
            &["--look-at", "1,2,3"],
            &["--light", "0,0,0"],
        ] {
            assert!(args(bad).unwrap().validate().is_err(), "{bad:?}");
        }
    }
}
