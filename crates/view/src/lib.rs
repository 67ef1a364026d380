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
//! * **CPU reference** of every marcher ([`march`]: linear, relief, POM,
//!   zones, max-mip, cone) and an exact ground truth ([`exact`]), rendered by
//!   [`render::render_cpu`]; bundles are read by [`load`].
//! * **GPU layer** ([`gpu`], feature `gpu`): [`gpu::Renderer`] uploads one
//!   bundle to the host's `wgpu::Device` and records draws into the host's
//!   render pass — the host's depth format and compare function (standard or
//!   reverse Z), sample count, colour encoding ([`gpu::ColorOutput`]) and
//!   viewport; cameras from the host's matrices ([`camera::Camera::from_matrices`]);
//!   the light in the host's world ([`camera::Camera::with_model`] carries it
//!   into a tile's frame). Its WGSL (the package's `shaders/`) is the twin of
//!   the CPU code, function for function.
//! * **Meshes** ([`mesh`]; glTF files with feature `gltf`): the displaced
//!   surface over a triangle mesh, its CPU tracer, exact oracle and GPU walk.
//!
//! A CPU-only user builds with `default-features = false` (no wgpu, no glTF).
//!
//! ## Embedding (the lines that matter)
//!
//! ```no_run
//! # fn host(device: &wgpu::Device, queue: &wgpu::Queue,
//! #         pass: &mut wgpu::RenderPass<'_>,
//! #         view: [[f32; 4]; 4], proj: [[f32; 4]; 4], model: [[f32; 4]; 4])
//! #         -> Result<(), Box<dyn std::error::Error>> {
//! use view::camera::Camera;
//! use view::gpu::{ColorOutput, MapEncodings, Renderer, Targets};
//! use view::march::{MarchParams, Method, Skips};
//! use view::render::{DebugScales, RenderConfig};
//! use view::shade::Light;
//!
//! // Once: the bundle, uploaded for the host's targets (an sRGB swapchain
//! // with MSAA 4 and a reverse-Z depth buffer).
//! let surface = view::load::load_surface("out/brick".as_ref(), None)?;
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

pub mod camera;
pub mod exact;
#[cfg(feature = "gpu")]
pub mod gpu;
pub mod load;
pub mod lod;
pub mod march;
pub mod mesh;
pub mod ray;
pub mod render;
pub mod shade;
pub mod shadow;
pub mod surface;
pub mod wgsl;

pub use ray::PrismRay;
pub use surface::{Border, ConeMap, MaxMip, Surface, ZoneMap};
