//! mapgen: heightmaps to safety-zone asset bundles.
//!
//! See `docs/design.md` at the workspace root for the conventions every module
//! follows (texel centres, window radius, directed rounding, manifest schema).

pub mod border;

pub use border::Border;
