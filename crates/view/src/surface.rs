//! The surface a renderer reconstructs from a bundle, in f32 exactly as the GPU does.
//!
//! Heights are bilinear from the stored texels (texel centres at `(i + 0.5)/W`),
//! zone maps are read by nearest texel; both resolve indices by the bundle's
//! border mode. See `docs/design.md` §1. The WGSL twins live in
//! `shaders/surface.wgsl` (keep in sync).

pub use mapgen::Border;
/// A cone map as the renderer reads it (decoded `√c` per texel; `docs/design.md` §10).
pub use mapgen::ConeMap;
/// The maximum pyramid the `maxmip` marcher walks: mapgen's type.
pub use mapgen::MaxMip;
/// A zone map as the renderer reads it: mapgen's type (the marchers use its f32
/// `deltas` and `texels`; `deltas_f64` and `radii` are the manifest's values).
pub use mapgen::ZoneMap;

/// Heights, optional normals and zone maps of one bundle, decoded to f32.
#[derive(Debug, Clone, PartialEq)]
pub struct Surface {
    /// Texels per row (W).
    pub width: usize,
    /// Rows (H).
    pub height: usize,
    /// How indices beyond the edge resolve.
    pub border: Border,
    /// Stored heights in `[0, 1]`, row-major, `width * height` values.
    pub heights: Vec<f32>,
    /// Unit normals in (s, t, up) axes, row-major, if the bundle has a normal map.
    pub normals: Option<Vec<[f32; 3]>>,
    /// Dilation (max-filtered) zone map, if the bundle has one.
    pub dilation: Option<ZoneMap>,
    /// Erosion (min-filtered) zone map, if the bundle has one.
    pub erosion: Option<ZoneMap>,
    /// Maximum mipmaps of the stored heights, if the bundle has them
    /// (`--maps …,maxmip`; the `maxmip` method needs them).
    pub maxmip: Option<MaxMip>,
    /// Displacement depth relative to the quad width.
    pub depth: f32,
    /// Cone map (conservative cone ratios, `--method cone`), if the bundle has one.
    pub cone: Option<ConeMap>,
    /// Albedo (and roughness) map sampled at the hit (`mapview --albedo`), if any.
    pub material: Option<crate::shade::Material>,
    /// Mip levels 1, 2, … (`docs/design.md` §9, §12): each a surface of its
    /// own size `max(1, ⌊W/2^k⌋) × max(1, ⌊H/2^k⌋)` with its heights, normals
    /// and zone maps (no maxmip, cone, material or levels of its own). Loaded
    /// only when level of detail is asked for ([`crate::load::LoadOptions`]);
    /// empty otherwise, and then nothing of them is in memory or uploaded.
    pub levels: Vec<Surface>,
}

impl Surface {
    /// Whether the surface carries `map` (loaded from its bundle).
    pub fn has_map(&self, map: crate::march::RuntimeMap) -> bool {
        use crate::march::RuntimeMap;
        match map {
            RuntimeMap::Dilation => self.dilation.is_some(),
            RuntimeMap::Erosion => self.erosion.is_some(),
            RuntimeMap::MaxMip => self.maxmip.is_some(),
            RuntimeMap::Cone => self.cone.is_some(),
        }
    }
}

impl Surface {
    /// A surface from heights alone (no normals, no zone maps).
    pub fn from_heights(
        width: usize,
        height: usize,
        border: Border,
        heights: Vec<f32>,
        depth: f32,
    ) -> Self {
        assert_eq!(
            heights.len(),
            width * height,
            "heights must hold width*height values"
        );
        assert!(width > 0 && height > 0, "surface must be at least 1x1");
        Surface {
            width,
            height,
            border,
            heights,
            normals: None,
            dilation: None,
            erosion: None,
            maxmip: None,
            depth,
            cone: None,
            material: None,
            levels: Vec::new(),
        }
    }

    /// Levels in the chain: 1 (level 0 itself) plus [`Surface::levels`].
    pub fn level_count(&self) -> u32 {
        1 + self.levels.len() as u32
    }

    /// Level `k` (0: this surface; clamped to the last level).
    pub fn level(&self, k: u32) -> &Surface {
        if k == 0 || self.levels.is_empty() {
            return self;
        }
        let i = (k as usize - 1).min(self.levels.len() - 1);
        &self.levels[i]
    }

    /// This surface with its maximum pyramid built from its heights (what
    /// `mapgen --maps …,maxmip` stores for them).
    pub fn with_maxmip(mut self) -> Self {
        self.maxmip = Some(MaxMip::build(
            &self.heights,
            self.width,
            self.height,
            self.border,
        ));
        self
    }

    /// This surface with its cone map built from its heights (taken as
    /// stored; `√c` kept in f32), as `mapgen --maps …,cone` would store it in
    /// an f32 bundle. For tests and in-memory surfaces.
    pub fn with_cone(mut self) -> Self {
        self.cone = Some(mapgen::cone_map(
            &self.heights,
            self.width,
            self.height,
            self.border,
            mapgen::Encoding::F32,
        ));
        self
    }

    /// Stored height of texel `(i, j)`, indices resolved by the border mode.
    #[inline]
    pub fn texel(&self, i: i64, j: i64) -> f32 {
        let x = self.border.resolve(i, self.width);
        let y = self.border.resolve(j, self.height);
        self.heights[y * self.width + x]
    }

    /// Bilinear height at `(s, t)`; twin of `height_bilinear` in `shaders/surface.wgsl`.
    #[inline]
    pub fn height_bilinear(&self, s: f32, t: f32) -> f32 {
        let x = s * self.width as f32 - 0.5;
        let y = t * self.height as f32 - 0.5;
        let x0 = x.floor();
        let y0 = y.floor();
        let fx = x - x0;
        let fy = y - y0;
        let i0 = x0 as i64;
        let j0 = y0 as i64;
        let h00 = self.texel(i0, j0);
        let h10 = self.texel(i0 + 1, j0);
        let h01 = self.texel(i0, j0 + 1);
        let h11 = self.texel(i0 + 1, j0 + 1);
        let top = lerp(h00, h10, fx);
        let bottom = lerp(h01, h11, fx);
        lerp(top, bottom, fy)
    }

    /// Row-major index of the texel nearest to `(s, t)` (zone-map lookup);
    /// twin of `zone_texel` in `shaders/surface.wgsl`.
    #[inline]
    pub fn nearest_index(&self, s: f32, t: f32) -> usize {
        let i = (s * self.width as f32).floor() as i64;
        let j = (t * self.height as f32).floor() as i64;
        let x = self.border.resolve(i, self.width);
        let y = self.border.resolve(j, self.height);
        y * self.width + x
    }
}

/// `a + (b − a)·f` in f32, the form the WGSL twin uses (not `mix`, whose
/// evaluation order is implementation-defined).
#[inline]
pub fn lerp(a: f32, b: f32, f: f32) -> f32 {
    a + (b - a) * f
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bilinear_hits_texel_centres_and_wraps() {
        let s = Surface::from_heights(2, 1, Border::Wrap, vec![0.0, 1.0], 0.1);
        assert_eq!(s.height_bilinear(0.25, 0.5), 0.0);
        assert_eq!(s.height_bilinear(0.75, 0.5), 1.0);
        assert_eq!(s.height_bilinear(0.5, 0.5), 0.5);
        // At s = 0 the wrap neighbour (texel 1) contributes half.
        assert_eq!(s.height_bilinear(0.0, 0.5), 0.5);
        let c = Surface::from_heights(2, 1, Border::Clamp, vec![0.0, 1.0], 0.1);
        assert_eq!(c.height_bilinear(0.0, 0.5), 0.0);
        assert_eq!(c.height_bilinear(1.0, 0.5), 1.0);
    }

    #[test]
    fn nearest_index_resolves_edges() {
        let s = Surface::from_heights(4, 2, Border::Wrap, vec![0.0; 8], 0.1);
        assert_eq!(s.nearest_index(0.0, 0.0), 0);
        assert_eq!(s.nearest_index(1.0, 0.0), 0);
        assert_eq!(s.nearest_index(0.99, 0.99), 7);
        let c = Surface::from_heights(4, 2, Border::Clamp, vec![0.0; 8], 0.1);
        assert_eq!(c.nearest_index(1.0, 1.0), 7);
    }
}
