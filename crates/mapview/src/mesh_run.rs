//! `mapview BUNDLE --mesh NAME|FILE`: the displaced base mesh on the CPU
//! (`view::mesh`; `docs/meshes.md`). The GPU renderer and the window do not
//! draw meshes yet: `--backend gpu` or `--window` with `--mesh` is a usage
//! error, and `auto` renders on the CPU.

use std::path::PathBuf;
use std::time::Instant;

use view::camera::{Camera, CameraError};
use view::load::{load_surface, LoadError};
use view::march::{Method, Skips};
use view::mesh::shapes::CENTRE;
use view::mesh::{gltf_io, render_mesh_cpu, MeshError, MeshScene, Shape};
use view::render::{write_png, Frame, RenderConfig};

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
        Ok(MeshChoice { source, uv_scale })
    }
}

/// Why a mesh run failed.
#[derive(Debug, thiserror::Error)]
pub enum MeshRunError {
    /// A flag the mesh path does not support yet (a usage error).
    #[error("--mesh: {0} is not supported with meshes yet (use --backend cpu or auto)")]
    Unsupported(&'static str),
    /// The mesh could not be read.
    #[error(transparent)]
    Mesh(#[from] MeshError),
}

/// Renders the displaced mesh and writes the PNG.
pub fn run_mesh(cfg: &ViewConfig, choice: &MeshChoice) -> Result<RunSummary, RunError> {
    if cfg.window {
        return Err(MeshRunError::Unsupported("--window").into());
    }
    if cfg.backend == Backend::Gpu {
        return Err(MeshRunError::Unsupported("--backend gpu").into());
    }
    if cfg.frames.is_some() {
        return Err(MeshRunError::Unsupported("--frames").into());
    }
    if cfg.albedo.is_some() {
        return Err(MeshRunError::Unsupported("--albedo").into());
    }
    let surface = load_surface(&cfg.bundle, cfg.depth).map_err(|e: LoadError| RunError::Load(e))?;
    if cfg.method == Method::Zones
        && surface.dilation.is_none()
        && cfg.params.skips != Skips::Count(0)
    {
        return Err(RunError::NoDilation(cfg.bundle.clone()));
    }
    let mesh = match &choice.source {
        MeshSource::Shape(s) => s.mesh(SEGMENTS),
        MeshSource::File(p) => gltf_io::load(p, CENTRE).map_err(MeshRunError::from)?,
    };
    if mesh.dropped > 0 {
        eprintln!(
            "mapview: {}: {} triangles without area in space or in texture coordinates left out",
            mesh.name, mesh.dropped
        );
    }
    if mesh.against_winding > 0 {
        eprintln!(
            "mapview: {}: {} triangles have vertex normals against their winding; the shell is extruded along the normals, so those faces show from the normals' side only",
            mesh.name, mesh.against_winding
        );
    }
    let scene = MeshScene::new(mesh, surface.depth as f64, choice.uv_scale);
    let camera = Camera::new(&cfg.camera, 1, 1, surface.depth, cfg.size.0, cfg.size.1)
        .map_err(|e: CameraError| RunError::Camera(e))?;
    let rc = RenderConfig {
        camera,
        method: cfg.method,
        params: cfg.params,
        light: cfg.light,
        debug: cfg.debug,
    };
    let t = Instant::now();
    let frame = render_mesh_cpu(&surface, &scene, &rc);
    let seconds = t.elapsed().as_secs_f64();
    let inside: Vec<_> = frame.hits.iter().filter(|h| h.in_shell).collect();
    let n = inside.len().max(1) as f64;
    let summary = RunSummary {
        backend: Backend::Cpu,
        seconds,
        in_prism: inside.len(),
        hits: inside.iter().filter(|h| h.hit).count(),
        mean_fetches: (
            inside.iter().map(|h| h.height_fetches as f64).sum::<f64>() / n + 0.0,
            inside.iter().map(|h| h.zone_fetches as f64).sum::<f64>() / n + 0.0,
        ),
        capped: inside.iter().filter(|h| h.capped).count(),
        timing: None,
    };
    let output = cfg.output.clone().expect("-o is required without --window");
    let png = Frame {
        width: frame.width,
        height: frame.height,
        hits: Vec::new(),
        rgba: frame.rgba.clone(),
    };
    if let Some(p) = &cfg.hits {
        view::hits_exr::write_mesh_hits_exr(&frame, p)?;
    }
    write_png(&png, &output).map_err(|source| RunError::Png {
        path: output.clone(),
        source,
    })?;
    Ok(summary)
}
