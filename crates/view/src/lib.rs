//! view: consumes safezone bundles — CPU reference marchers, exact ground truth,
//! wgpu renderer and the error-against-run-time report.
//!
//! Conventions: `docs/design.md` at the workspace root.

pub mod exact;
pub mod gpu;
pub mod march;
pub mod ray;
pub mod report;
pub mod surface;

pub use ray::PrismRay;
pub use surface::{Border, Surface, ZoneMap};
