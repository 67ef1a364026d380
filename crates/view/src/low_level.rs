//! Everything below the facade: the building blocks of the CPU reference and
//! of the GPU layer's uniforms, one module per concept, for hosts and tools
//! that need more than the crate root re-exports (the `mapview` CLI, the
//! oracle tests, benchmarks).
//!
//! The crate root re-exports what a host uses (the surface and its loader,
//! the camera, the light, the method and its parameters, the frame); the
//! modules of intent are [`crate::cpu`] (the CPU reference), `crate::gpu`
//! (feature `gpu`), [`crate::mesh`] and [`crate::wgsl`]. Items here may
//! change shape between minor versions more readily than those.

#[path = "camera.rs"]
pub mod camera;
#[path = "exact/mod.rs"]
pub mod exact;
#[path = "load.rs"]
pub mod load;
#[path = "lod.rs"]
pub mod lod;
#[path = "march/mod.rs"]
pub mod march;
#[path = "ray.rs"]
pub mod ray;
#[path = "render.rs"]
pub mod render;
#[path = "shade.rs"]
pub mod shade;
#[path = "shadow.rs"]
pub mod shadow;
#[path = "surface.rs"]
pub mod surface;
