//! Builds a [`Surface`] from a mapgen bundle (`mapgen::read_bundle`, which
//! decodes every map to f32 exactly as the GPU does), in any of mapgen's
//! formats (PNG/TIFF/EXR files or KTX2). A bundle's mip levels are read and
//! checked by the reader but left out of the surface: nothing uses them yet,
//! so they reach neither the marchers nor GPU memory.

use std::path::Path;

use crate::Surface;

/// Why a bundle cannot be viewed.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The bundle reader failed (bad data, I/O, …: its message names the file).
    #[error(transparent)]
    Bundle(#[from] mapgen::MapgenError),
    /// The bundle has no height map.
    #[error("bundle {0}: no height-normal map (the viewer needs heights)")]
    NoHeights(std::path::PathBuf),
    /// A depth override that is not a positive finite number.
    #[error("depth must be a positive finite number, got {0}")]
    Depth(f32),
}

/// Reads the bundle in `dir`; `depth` overrides the manifest's displacement depth.
pub fn load_surface(dir: &Path, depth: Option<f32>) -> Result<Surface, LoadError> {
    let mut b = mapgen::read_bundle(dir)?;
    // Levels ≥ 1 are for the LOD work; drop them before building the surface.
    b.mips = Vec::new();
    let heights = b
        .heights
        .ok_or_else(|| LoadError::NoHeights(dir.to_path_buf()))?;
    let depth = match depth {
        Some(d) if !(d > 0.0 && d.is_finite()) => return Err(LoadError::Depth(d)),
        Some(d) => d,
        None => b.depth,
    };
    Ok(Surface {
        width: b.width,
        height: b.height,
        border: b.border,
        heights,
        normals: b.normals,
        // mapgen's ZoneMap holds δ as f32 rounded down from the manifest's f64
        // (never a larger box than the map bounds), which is what the marchers use.
        dilation: b.dilation,
        erosion: b.erosion,
        maxmip: b.maxmip,
        depth,
        cone: b.cone,
        material: None,
    })
}
