//! Builds a [`Surface`] from a mapgen bundle (`mapgen::read_bundle`, which
//! decodes every map to f32 exactly as the GPU does), in any of mapgen's
//! formats (PNG/TIFF/EXR files or KTX2). A bundle's mip levels are read and
//! checked by the reader; they become [`Surface::levels`] only when level of
//! detail is asked for ([`LoadOptions::lod`]), otherwise they are dropped
//! before the surface is built, so they reach neither the marchers nor GPU
//! memory.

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
    /// Level of detail asked of a bundle built without mip chains.
    #[error("bundle {0}: no mip levels for `lod` (rebuild the bundle with `mips`, or with a KTX2 `format`)")]
    NoMips(std::path::PathBuf),
    /// A mip level without heights (a bundle reader invariant broken).
    #[error("bundle {0}: mip level {1} has no heights")]
    LevelHeights(std::path::PathBuf, usize),
}

/// What to load besides level 0.
/// (Construct with `..Default::default()`: fields may be added.)
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LoadOptions {
    /// Overrides the manifest's displacement depth.
    pub depth: Option<f32>,
    /// Keep the bundle's mip levels ([`Surface::levels`]) for level of
    /// detail; a bundle without them is an error ([`LoadError::NoMips`]).
    pub lod: bool,
    /// The read's memory budget in bytes (every file, level and decoded
    /// plane, estimated from the manifest before anything is read;
    /// [`mapgen::ReadLimits::max_bytes`]); `None`: the reader's default.
    pub max_bytes: Option<u64>,
}

/// Reads the bundle in `dir`; `depth` overrides the manifest's displacement depth.
/// Mip levels are dropped (see [`load_surface_with`]).
pub fn load_surface(dir: &Path, depth: Option<f32>) -> Result<Surface, LoadError> {
    load_surface_with(
        dir,
        &LoadOptions {
            depth,
            ..Default::default()
        },
    )
}

/// Reads the bundle in `dir` with `opts`.
pub fn load_surface_with(dir: &Path, opts: &LoadOptions) -> Result<Surface, LoadError> {
    let mut limits = mapgen::ReadLimits::default();
    if let Some(m) = opts.max_bytes {
        limits.max_bytes = m;
    }
    let b = mapgen::read_bundle_with(dir, &limits)?;
    surface_from_maps(b.into_maps(), dir, opts)
}

/// Reads a bundle from any [`mapgen::BundleSource`] — the files in memory
/// ([`mapgen::MemorySource`]: an engine's asset system hands over the bytes
/// of `manifest.json` and the maps it names) or a reader of its own — with
/// the same checks and budget as [`load_surface_with`]; errors name the
/// files as `source.base()/NAME`.
pub fn load_surface_from(
    source: &dyn mapgen::BundleSource,
    opts: &LoadOptions,
) -> Result<Surface, LoadError> {
    let mut limits = mapgen::ReadLimits::default();
    if let Some(m) = opts.max_bytes {
        limits.max_bytes = m;
    }
    let b = mapgen::read_bundle_from(source, &limits)?;
    surface_from_maps(b.into_maps(), &source.base(), opts)
}

/// The surface of decoded maps (`mapgen::compute_maps`, or a bundle's
/// [`mapgen::Bundle::into_maps`]); `dir` names the bundle in errors.
pub fn surface_from_maps(
    mut b: mapgen::Maps,
    dir: &Path,
    opts: &LoadOptions,
) -> Result<Surface, LoadError> {
    let depth = match opts.depth {
        Some(d) if !(d > 0.0 && d.is_finite()) => return Err(LoadError::Depth(d)),
        Some(d) => d,
        None => b.depth,
    };
    let mips = std::mem::take(&mut b.mips);
    if opts.lod && mips.is_empty() && b.width.max(b.height) > 1 {
        return Err(LoadError::NoMips(dir.to_path_buf()));
    }
    let heights = b
        .heights
        .ok_or_else(|| LoadError::NoHeights(dir.to_path_buf()))?;
    let mut levels = Vec::new();
    if opts.lod {
        for (k, m) in mips.into_iter().enumerate() {
            let h = m
                .heights
                .ok_or_else(|| LoadError::LevelHeights(dir.to_path_buf(), k + 1))?;
            levels.push(Surface {
                width: m.width,
                height: m.height,
                border: b.border,
                heights: h,
                normals: m.normals,
                dilation: m.dilation,
                erosion: m.erosion,
                maxmip: None,
                depth,
                cone: None,
                material: None,
                levels: Vec::new(),
            });
        }
    }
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
        levels,
    })
}
