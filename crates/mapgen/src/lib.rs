//! mapgen: heightmaps to safety-zone asset bundles.
//!
//! See `docs/design.md` at the workspace root for the conventions every module
//! follows (texel centres, window radius, directed rounding, manifest schema).

pub mod border;

pub use border::Border;
pub mod bench;
pub mod bundle;
pub mod decode;
pub mod encode;
pub mod error;
pub mod filter;
pub mod manifest;
pub mod normals;
pub mod quantize;
pub mod zones;

pub use bundle::{build, read_bundle, BuildOptions, Bundle, ZonePlanes};
pub use error::{MapgenError, Result};
