//! Builds a [`Surface`] from a mapgen bundle (`mapgen::read_bundle`, which
//! decodes every map to f32 exactly as the GPU does).

use std::path::Path;

use crate::{Surface, ZoneMap};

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

/// δ as f32, rounded *down* when the f64 value is not representable: the
/// zone was built for the f64 δ, so the box the marcher assumes must not be
/// larger (the f32 rounding of a larger box would be absorbed by the marcher's
/// margin anyway; rounding down keeps the bound exact).
fn delta_down(d: f64) -> f32 {
    let f = d as f32;
    if f as f64 > d {
        f.next_down()
    } else {
        f
    }
}

fn zone_map(z: mapgen::ZonePlanes) -> ZoneMap {
    ZoneMap {
        deltas: z.deltas.iter().map(|&d| delta_down(d)).collect(),
        texels: z.texels,
    }
}

/// Reads the bundle in `dir`; `depth` overrides the manifest's displacement depth.
pub fn load_surface(dir: &Path, depth: Option<f32>) -> Result<Surface, LoadError> {
    let b = mapgen::read_bundle(dir)?;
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
        dilation: b.dilation.map(zone_map),
        erosion: b.erosion.map(zone_map),
        depth,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delta_never_rounds_up() {
        for d in [0.1f64, 1.0 / 3.0, 0.03125, 0.7, 1e-5] {
            assert!(delta_down(d) as f64 <= d);
            assert!(d - (delta_down(d) as f64) < d * 1e-6);
        }
    }
}
