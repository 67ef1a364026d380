//! Border modes: how texel indices outside `[0, n)` resolve.
//!
//! Shared by the filters, the normal map, and the viewer's reconstruction, so
//! that every stage agrees on what lies beyond the edge of the map.

use serde::{Deserialize, Serialize};

/// How a texel index outside the map resolves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Border {
    /// The map tiles: index `i` is `i mod n` (the default, for tiling textures).
    #[default]
    Wrap,
    /// Clamp to the edge texel (the surface is flat beyond the outer texel centres).
    Clamp,
}

impl Border {
    /// Resolves a possibly out-of-range index into `[0, n)`. `n` must be non-zero.
    #[inline]
    pub fn resolve(self, i: i64, n: usize) -> usize {
        debug_assert!(n > 0);
        match self {
            Border::Wrap => i.rem_euclid(n as i64) as usize,
            Border::Clamp => i.clamp(0, n as i64 - 1) as usize,
        }
    }

    /// The name used on the command line and in manifests.
    pub fn name(self) -> &'static str {
        match self {
            Border::Wrap => "wrap",
            Border::Clamp => "clamp",
        }
    }
}

impl std::str::FromStr for Border {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "wrap" => Ok(Border::Wrap),
            "clamp" => Ok(Border::Clamp),
            other => Err(format!(
                "unknown border mode `{other}` (expected wrap or clamp)"
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resolve_wraps_and_clamps() {
        assert_eq!(Border::Wrap.resolve(-1, 5), 4);
        assert_eq!(Border::Wrap.resolve(-11, 5), 4);
        assert_eq!(Border::Wrap.resolve(12, 5), 2);
        assert_eq!(Border::Clamp.resolve(-3, 5), 0);
        assert_eq!(Border::Clamp.resolve(9, 5), 4);
        assert_eq!(Border::Clamp.resolve(2, 5), 2);
    }
}
