//! view: consumes safezone bundles — CPU reference marchers, exact ground truth,
//! wgpu renderer and the error-against-run-time report.
//!
//! Conventions: `docs/design.md` at the workspace root.

pub mod camera;
pub mod cli;
pub mod exact;
pub mod gpu;
pub mod hits_exr;
pub mod load;
pub mod march;
pub mod ray;
pub mod render;
pub mod report;
pub mod shade;
pub mod surface;

pub use ray::PrismRay;
pub use surface::{Border, Surface, ZoneMap};
