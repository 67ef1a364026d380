//! # view — displaced surfaces from safezone bundles, for engines
//!
//! Per-pixel displacement mapping with empty-space skipping (Kolb &
//! Rezk-Salama, "Efficient Empty Space Skipping for Per-Pixel Displacement
//! Mapping"): a height field over a base quad or mesh is ray-marched per pixel
//! inside the prisms extruded from its triangles; *safety zones* (boxes above
//! a dilated and below an eroded copy of the heights, built by the `mapgen`
//! crate) let a ray jump over empty space before sampling and refinement find
//! the hit.
//!
//! The crate is organised by intent:
//!
//! * **The facade** (this root): what a host uses — the bundle as a
//!   [`Surface`] ([`load_surface`], or [`load_surface_from`] over named byte
//!   buffers for an engine's asset system), the [`Camera`] (from the host's
//!   matrices: [`Camera::from_matrices`]; a tile's placement:
//!   [`Camera::with_model`], which carries the light into the tile's frame),
//!   the [`Light`], the [`Method`] and its [`MarchParams`], and the
//!   [`RenderConfig`] of one frame.
//! * **[`cpu`]**: the CPU reference of every marcher (linear, relief, POM,
//!   zones, max-mip, cone, combined) and the exact ground truth
//!   ([`cpu::ExactTracer`]), rendered per pixel by [`cpu::render_cpu`].
//! * **`gpu`** (feature `gpu`): `gpu::Renderer` uploads one bundle to the
//!   host's `wgpu::Device` and records draws of a quad or a mesh into the
//!   host's render pass — the host's depth format and compare function
//!   (standard or reverse Z), sample count, colour encoding and viewport.
//!   Its WGSL (the package's `shaders/`) is the twin of the CPU code,
//!   function for function.
//! * **[`mesh`]** (glTF files with feature `gltf`): the displaced surface over
//!   a triangle mesh, its CPU tracer, exact oracle and prism shells.
//! * **[`wgsl`]**: the shader library as importable modules
//!   (`#define_import_path safezone::…`) for a host's own composer.
//! * **[`low_level`]**: the building blocks under all of these (rays, level
//!   of detail, shading, the marchers' steps, shadows).
//!
//! A CPU-only user builds with `default-features = false` (no wgpu, no glTF,
//! no EXR: features `gpu`, `gltf`, `exr`).
//!
//! ## Embedding (the lines that matter)
//!
//! ```no_run
//! # fn host(device: &wgpu::Device, queue: &wgpu::Queue,
//! #         pass: &mut wgpu::RenderPass<'_>,
//! #         view: [[f32; 4]; 4], proj: [[f32; 4]; 4], model: [[f32; 4]; 4])
//! #         -> Result<(), Box<dyn std::error::Error>> {
//! use view::gpu::{ColorOutput, MapEncodings, Renderer, Targets};
//! use view::{Camera, DebugScales, Light, MarchParams, Method, RenderConfig, Skips};
//!
//! // Once: the bundle, uploaded for the host's targets (an sRGB swapchain
//! // with MSAA 4 and a reverse-Z depth buffer).
//! let surface = view::load_surface("out/brick".as_ref(), None)?;
//! let targets = Targets::new(
//!     wgpu::TextureFormat::Bgra8UnormSrgb,
//!     Some(wgpu::TextureFormat::Depth32Float),
//! )
//! .with_depth_compare(wgpu::CompareFunction::Greater)
//! .with_samples(4)
//! .with_output(ColorOutput::Linear);
//! let mut tile = Renderer::new(device, queue, targets, "host", &surface, &MapEncodings::default())?;
//!
//! // Per frame: the host's camera, the tile's placement, the host's light.
//! let camera = Camera::from_matrices(&view, &proj, 1280, 720)?.with_model(&model)?;
//! let cfg = RenderConfig {
//!     camera,
//!     method: Method::Zones,
//!     params: MarchParams::new(24.0, 3, Skips::UntilNoProgress)?,
//!     light: Light::from_dir([0.3, -0.5, 0.8]).ok_or("zero light")?,
//!     debug: None,
//! };
//! tile.prepare(0, &cfg, &DebugScales::default(), None)?;
//! tile.draw(pass, 0)?; // into the host's pass, beside its own geometry
//! # Ok(()) }
//! ```
//!
//! Conventions and derivations (coordinates, the marchers' proofs, the host
//! conventions): `docs/design.md` in the repository; meshes:
//! `docs/meshes.md`.

// The building blocks live in `low_level` (its own documented modules); the
// crate uses them by their short paths (`crate::march`, …).
pub mod low_level;
use low_level::{camera, exact, load, lod, march, ray, render, shade, shadow, surface};

#[cfg(feature = "gpu")]
pub mod gpu;
pub mod mesh;
pub mod wgsl;

pub mod cpu {
    //! The CPU reference: every marcher, the exact ground truth and the
    //! renderer that runs them per pixel — the twin the GPU layer is judged
    //! against, and a renderer of its own for tools and tests.
    //!
    //! Meshes have their own CPU tracer ([`crate::mesh::render_mesh_cpu`]).

    pub use crate::exact::{ExactHit, ExactTracer};
    pub use crate::march::{march, MarchResult};
    pub use crate::render::{render_cpu, trace_pixels};
    pub use crate::shadow::{exact_occluded, shadow_error, shadow_visibility, ShadowError};
}

// The facade: what a host uses, at the crate root.
pub use camera::{Camera, CameraError, CameraSpec};
pub use load::{load_surface, load_surface_from, load_surface_with, LoadError, LoadOptions};
pub use lod::Lod;
pub use march::{Certificates, MarchParams, Method, MethodSpec, ParamError, RuntimeMap, Skips};
pub use ray::PrismRay;
pub use render::{DebugScales, DebugView, Frame, FrameCounts, HitRecord, PixelHit, RenderConfig};
pub use shade::{Light, Material, MaterialError, Shadows};
pub use surface::{Border, ConeMap, MaxMip, Surface, ZoneMap};
