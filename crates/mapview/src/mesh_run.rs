//! `mapview BUNDLE --mesh NAME|FILE`: the displaced base mesh (`view::mesh`;
//! `docs/meshes.md`) on the CPU (the f64 reference tracer) or the GPU (the
//! prism walk, `view::gpu::mesh`). `auto` picks the GPU when an adapter
//! exists (falling back to the CPU on an environment or limit error, as for
//! the quad), and the CPU for `exact` and the `error` view. `--frames N`
//! times N GPU frames. `--window` opens the interactive viewer on the mesh.

use std::path::PathBuf;
use std::time::Instant;

use crate::output::write_png;
use view::camera::{Camera, CameraError};
use view::load::LoadError;
use view::mesh::shapes::CENTRE;
use view::mesh::trace::{MeshFrame, MeshHit};
use view::mesh::walk::{walk_pixel_ray, GpuMeshHit, WalkScene};
use view::mesh::{gltf_io, render_mesh_cpu, MeshError, MeshScene, Shape};
use view::render::{DebugView, Frame, RenderConfig};

use crate::cli::{Backend, CliError, RunError, RunSummary, ViewConfig};

/// Largest `--uv-scale`.
pub const MAX_UV_SCALE: f64 = 1024.0;
/// Subdivisions of the built-in curved shapes (around; half as many along).
pub const SEGMENTS: u32 = 64;

/// Where the mesh comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum MeshSource {
    /// A built-in shape.
    Shape(Shape),
    /// A glTF file.
    File(PathBuf),
}

/// A validated `--mesh` with its `--uv-scale`.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshChoice {
    /// The mesh.
    pub source: MeshSource,
    /// Texture-coordinate multiplier.
    pub uv_scale: f64,
    /// GPU: rasterize the root box, not the prism shell (`--mesh-draw box`).
    pub box_draw: bool,
}

impl MeshChoice {
    /// Parses `--mesh` (a shape name, or a path ending in `.gltf`/`.glb`) and checks `--uv-scale`.
    pub fn parse(mesh: &str, uv_scale: f64) -> Result<MeshChoice, CliError> {
        if !(uv_scale > 0.0 && uv_scale <= MAX_UV_SCALE) {
            return Err(CliError::Mesh(format!(
                "--uv-scale: expected a number in (0, {MAX_UV_SCALE}], got {uv_scale}"
            )));
        }
        let lower = mesh.to_ascii_lowercase();
        let source = if lower.ends_with(".gltf") || lower.ends_with(".glb") {
            MeshSource::File(PathBuf::from(mesh))
        } else {
            MeshSource::Shape(
                Shape::from_name(mesh).map_err(|e| CliError::Mesh(format!("--mesh: {e}")))?,
            )
        };
        Ok(MeshChoice {
            source,
            uv_scale,
            box_draw: false,
        })
    }
}

/// Why a mesh run failed.
#[derive(Debug, thiserror::Error)]
pub enum MeshRunError {
    /// A flag the mesh path does not support yet (a usage error).
    #[error("{0} is not supported with --mesh yet (the quad only)")]
    Unsupported(&'static str),
    /// The mesh could not be read.
    #[error(transparent)]
    Mesh(#[from] MeshError),
}

/// Renders the displaced mesh and writes the PNG.
pub fn run_mesh(cfg: &ViewConfig, choice: &MeshChoice) -> Result<RunSummary, RunError> {
    if cfg.albedo.is_some() {
        return Err(MeshRunError::Unsupported("--albedo").into());
    }
    let surface = view::load::load_surface_with(
        &cfg.bundle,
        &view::load::LoadOptions {
            depth: cfg.depth,
            max_bytes: Some(cfg.max_bytes),
            ..Default::default()
        },
    )
    .map_err(|e: LoadError| RunError::Load(e))?;
    crate::cli::check_maps(cfg, &surface)?;
    let mesh = match &choice.source {
        MeshSource::Shape(s) => s.mesh(SEGMENTS),
        MeshSource::File(p) => gltf_io::load_with(
            p,
            CENTRE,
            &gltf_io::LoadLimits {
                max_bytes: cfg.max_bytes,
            },
        )
        .map_err(MeshRunError::from)?,
    };
    if mesh.dropped > 0 {
        eprintln!(
            "mapview: {}: {} triangles without area in space or in texture coordinates left out",
            mesh.name, mesh.dropped
        );
    }
    if mesh.tangents_regenerated > 0 {
        eprintln!(
            "mapview: {}: {} vertices have a zero or non-finite TANGENT; their tangents were regenerated (MikkTSpace)",
            mesh.name, mesh.tangents_regenerated
        );
    }
    if mesh.against_winding > 0 {
        eprintln!(
            "mapview: {}: {} triangles have vertex normals against their winding; the shell is extruded along the normals, so those faces show from the normals' side only",
            mesh.name, mesh.against_winding
        );
    }
    let scene = MeshScene::new(mesh, surface.depth as f64, choice.uv_scale);
    let camera = Camera::about(
        &cfg.camera,
        view::mesh::shapes::CENTRE,
        surface.depth,
        cfg.size.0,
        cfg.size.1,
    )
    .map_err(|e: CameraError| RunError::Camera(e))?;
    let rc = RenderConfig {
        camera,
        method: cfg.method,
        params: cfg.params,
        light: cfg.light,
        debug: cfg.debug,
    };
    if cfg.window && cfg.spec().is_combined() {
        return Err(RunError::NotOnGpu(cfg.spec().name()));
    }
    if cfg.window {
        return mesh_window(cfg, &surface, &scene, &rc);
    }
    // combined has no mesh draw on the GPU yet (its WGSL twin runs in the
    // quad's host only): auto picks the CPU, --backend gpu refuses below.
    let cpu_only =
        cfg.spec().cpu_only() || cfg.spec().is_combined() || cfg.debug == Some(DebugView::Error);
    if cfg.backend == Backend::Gpu && cfg.spec().is_combined() {
        return Err(RunError::NotOnGpu(cfg.spec().name()));
    }
    let rendered = match cfg.backend {
        Backend::Cpu => None,
        Backend::Auto if cpu_only => None,
        Backend::Auto => render_mesh_gpu(cfg, &surface, &scene, &rc, true, choice.box_draw)?,
        Backend::Gpu => render_mesh_gpu(cfg, &surface, &scene, &rc, false, choice.box_draw)?,
    };
    let (frame, summary) = match rendered {
        Some(r) => r,
        None => {
            let t = Instant::now();
            let frame = render_mesh_cpu(&surface, &scene, &rc);
            let seconds = t.elapsed().as_secs_f64();
            let summary = summarize(Backend::Cpu, seconds, &frame);
            (frame, summary)
        }
    };
    let output = cfg.output.clone().expect("-o is required without --window");
    let png = Frame {
        width: frame.width,
        height: frame.height,
        hits: Vec::new(),
        rgba: frame.rgba.clone(),
    };
    if let Some(p) = &cfg.hits {
        crate::output::hits_exr::write_mesh_hits_exr(&frame, p)?;
    }
    write_png(&png, &output).map_err(|source| RunError::Png {
        path: output.clone(),
        source,
    })?;
    Ok(summary)
}

fn summarize(backend: Backend, seconds: f64, frame: &MeshFrame) -> RunSummary {
    let inside: Vec<_> = frame.hits.iter().filter(|h| h.in_shell).collect();
    let n = inside.len().max(1) as f64;
    RunSummary {
        backend,
        seconds,
        in_prism: inside.len(),
        hits: inside.iter().filter(|h| h.hit).count(),
        mean_fetches: (
            inside.iter().map(|h| h.height_fetches as f64).sum::<f64>() / n + 0.0,
            inside.iter().map(|h| h.zone_fetches as f64).sum::<f64>() / n + 0.0,
        ),
        capped: inside.iter().filter(|h| h.capped).count(),
        timing: None,
    }
}

/// A GPU mesh hit as the CPU reference's record (for `--hits` and the
/// summary): `α = t / |far − near|` on the camera's ray `o + α·w`.
pub fn mesh_hit_of(g: &GpuMeshHit, ray_len: f32) -> MeshHit {
    let hit = g.is_hit();
    let n = f64::NAN;
    MeshHit {
        in_shell: g.in_shell(),
        hit,
        alpha: if hit {
            g.hit[0] as f64 / ray_len as f64
        } else {
            n
        },
        point: if hit {
            [g.hit[1] as f64, g.hit[2] as f64, g.hit[3] as f64]
        } else {
            [n; 3]
        },
        triangle: if hit { g.ids[0] } else { u32::MAX },
        bary: if hit {
            [g.bary[0] as f64, g.bary[1] as f64, g.bary[2] as f64]
        } else {
            [n; 3]
        },
        stu: if hit {
            [g.stu[0], g.stu[1], g.stu[2]]
        } else {
            [f32::NAN; 3]
        },
        height_fetches: g.counts[0],
        zone_fetches: g.counts[1],
        iterations: g.counts[2],
        segments: g.ids[1],
        capped: g.capped(),
        wall: g.counts[3] & view::mesh::walk::HIT_FLAG_WALL != 0,
    }
}

/// The GPU path: `Ok(None)` when `auto` (`fallback`) may fall back to the
/// CPU after a one-line notice (an environment or limit error).
fn render_mesh_gpu(
    cfg: &ViewConfig,
    surface: &view::Surface,
    scene: &MeshScene,
    rc: &RenderConfig,
    fallback: bool,
    box_draw: bool,
) -> Result<Option<(MeshFrame, RunSummary)>, RunError> {
    use view::gpu::mesh_offscreen::MeshOffscreen;
    use view::gpu::MapEncodings;
    let encodings = mapgen::read_manifest(&cfg.bundle)
        .map(|m| MapEncodings::from_manifest(&m))
        .unwrap_or_default();
    let walk = WalkScene::new(scene);
    let gpu = || -> Result<(MeshFrame, RunSummary), view::gpu::GpuError> {
        let mut r = MeshOffscreen::new(surface, &encodings, &walk)?;
        if box_draw {
            r.set_draw(view::gpu::mesh::MeshDraw::Hull);
        }
        let t = Instant::now();
        let g = r.render_config(rc)?;
        let seconds = t.elapsed().as_secs_f64();
        let hits = g
            .hits
            .as_deref()
            .unwrap_or(&[])
            .iter()
            .enumerate()
            .map(|(i, h)| mesh_hit_of(h, walk_pixel_ray(&rc.camera, i).2))
            .collect();
        let frame = MeshFrame {
            width: g.width,
            height: g.height,
            hits,
            rgba: g.rgba,
        };
        let mut summary = summarize(Backend::Gpu, seconds, &frame);
        if let Some(n) = cfg.frames {
            summary.timing = Some(r.time_frames(rc, n.max(1))?);
            let drawn = match r.renderer().slot_geometry(0) {
                Some(view::gpu::pipeline::Geometry::Shell) => "the prism shell",
                _ => "the root box",
            };
            eprintln!("mapview: timed frames rasterized {drawn}");
        }
        Ok((frame, summary))
    };
    match gpu() {
        Ok(r) => Ok(Some(r)),
        Err(e) if fallback && e.is_environment_or_limit() => {
            eprintln!("mapview: {e}; rendering on the CPU");
            Ok(None)
        }
        Err(e) if fallback => Err(RunError::AutoGpu(e)),
        Err(e) => Err(RunError::Gpu(e)),
    }
}

/// `--window` with `--mesh`: the interactive viewer drawing the mesh layer.
#[cfg(feature = "window")]
fn mesh_window(
    cfg: &ViewConfig,
    surface: &view::Surface,
    scene: &MeshScene,
    rc: &RenderConfig,
) -> Result<RunSummary, RunError> {
    use crate::window::{run_mesh_window, Orbit, WindowOptions};
    use view::camera::CameraSpec;
    use view::gpu::{MapEncodings, Renderer};
    use view::render::DebugScales;
    Renderer::check_gpu(rc.method, rc.debug).map_err(RunError::Gpu)?;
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
        CameraSpec::LookAt { fov_deg, .. } => (0.0, -90.0, 2.2, fov_deg),
    };
    let depth = surface.depth;
    let make = move |o: &Orbit, w: u32, h: u32| -> Camera {
        let spec = CameraSpec::Orbit {
            angle_deg: o.theta_deg,
            azimuth_deg: o.phi_deg,
            distance: o.distance,
            fov_deg: fov,
        };
        Camera::about(&spec, view::mesh::shapes::CENTRE, depth, w.max(1), h.max(1))
            .expect("orbit values kept in range")
    };
    let name = format!(
        "{} on {}",
        cfg.bundle
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| cfg.bundle.display().to_string()),
        scene.mesh.name
    );
    let opts = WindowOptions {
        name,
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
        scales: DebugScales {
            steps: (cfg.params.samples * 1.75).max(1.0),
            depth: [0.0, 1.0],
        },
        screenshot: cfg.screenshot.clone(),
        frames: cfg.frames,
    };
    run_mesh_window(
        surface,
        &encodings,
        opts,
        Box::new(make),
        WalkScene::new(scene),
    )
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
fn mesh_window(
    _cfg: &ViewConfig,
    _surface: &view::Surface,
    _scene: &MeshScene,
    _rc: &RenderConfig,
) -> Result<RunSummary, RunError> {
    Err(RunError::Window(
        "this mapview was built without the `window` feature".into(),
    ))
}
