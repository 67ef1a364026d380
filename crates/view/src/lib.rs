//! view: consumes safezone bundles — CPU reference marchers, exact ground truth
//! and an embeddable wgpu renderer. The `mapview` command (CLI, window, report)
//! is a separate package built on this library.
//!
//! Conventions: `docs/design.md` at the workspace root.

pub mod atomic;
pub mod camera;
pub mod exact;
pub mod gpu;
pub mod hits_exr;
pub mod load;
pub mod lod;
pub mod march;
pub mod mesh;
pub mod ray;
pub mod render;
pub mod shade;
pub mod shadow;
pub mod surface;

pub use ray::PrismRay;
pub use surface::{Border, ConeMap, MaxMip, Surface, ZoneMap};
