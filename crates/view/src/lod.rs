//! Level of detail: which mip level a pixel's ray marches (`docs/design.md`
//! §12). The WGSL twin is `shaders/lod.wgsl` (same names with the `sz_`
//! prefix, same f32 operations in the same order; keep in sync).
//!
//! * The **footprint** of a pixel is measured where its ray enters the
//!   prism, on the horizontal plane `z = E_z` through the entry point `E`
//!   (the lid for every ray that enters from above): the lines through the
//!   pixel centre `c` and through its neighbours `c + (1, 0)` and `c + (0, 1)`
//!   (the same unprojection as [`crate::camera::Camera::pixel_ray`], not
//!   clipped) meet that plane at `p0`, `p1`, `p2`; with the map's `W × H`
//!   level-0 texels the screen axes span `a_x = ‖(p1 − p0)·(W, H)‖∞` and
//!   `a_y = ‖(p2 − p0)·(W, H)‖∞` texels, and the footprint is
//!   `max(a_x, a_y)` ([`lod_footprint`]). A neighbour line parallel to the
//!   plane or meeting it behind the near plane gives [`FAR`] (the coarsest
//!   level): the pixel sees the plane at a grazing angle.
//! * The **level** is `L = clamp(⌊log2(footprint) + B⌋, 0, levels − 1)` with
//!   the bias `B`, computed without a logarithm: `⌊log2 x + B⌋ ≥ k ⟺
//!   x·2^B ≥ 2^k`, so `L` counts the powers of two `2, 4, 8, …` that
//!   `x·f32(2^B)` reaches ([`lod_level`]). The comparisons are with exact
//!   powers of two and the product is one f32 multiply, so both backends pick
//!   the same level from the same footprint (WGSL's `log2` and `exp2` are not
//!   correctly rounded; there is no `sqrt` either, hence the L∞ lengths).
//!
//! No screen-space derivatives (`dpdx`): they are computed per 2×2 quad
//! with implementation-defined precision, so the CPU could not twin them.

// `!(a > b)` is deliberate: it is true when either side is NaN, so a NaN can
// never pass a guard (as in `crate::march`).
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::march::FAR;

/// Most mip levels a level loop walks (a 2^31-texel side has 32 levels).
pub const MAX_LOD_LEVELS: u32 = 32;

/// Largest `|bias|` accepted (a larger one pins every pixel to level 0 or
/// the top level anyway: 16 levels is a 65536-texel map).
pub const MAX_LOD_BIAS: f32 = 16.0;

/// The LOD option of [`crate::march::MarchParams`]: on, with a bias.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lod {
    /// Added to `log2(footprint)` before the floor: positive picks coarser
    /// levels (fewer, coarser samples), negative finer ones.
    pub bias: f32,
}

/// A bias that is not a finite number in `[−16, 16]`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("LOD bias must be a finite number in [-{MAX_LOD_BIAS}, {MAX_LOD_BIAS}], got {0}")]
pub struct LodBiasError(pub f32);

impl Lod {
    /// LOD with bias `bias` (finite, `|bias| ≤ 16`).
    pub fn new(bias: f32) -> Result<Lod, LodBiasError> {
        if !(bias.is_finite() && bias.abs() <= MAX_LOD_BIAS) {
            return Err(LodBiasError(bias));
        }
        Ok(Lod { bias })
    }

    /// The factor `f32(2^B)` the footprint is multiplied by ([`lod_level`]);
    /// computed in f64 and rounded once (what the GPU gets in its uniforms).
    pub fn scale(&self) -> f32 {
        let b = self.bias.clamp(-MAX_LOD_BIAS, MAX_LOD_BIAS);
        if b.is_nan() {
            return 1.0;
        }
        2f64.powf(b as f64) as f32
    }
}

/// Clip → world of the NDC point `(nx, ny, z)`, each row summed left to
/// right, `m` column-major: the unprojection of `Camera::pixel_ray`, twin of
/// `sz_unproject` in `shaders/ray.wgsl`.
#[inline]
pub fn unproject(m: &[[f32; 4]; 4], nx: f32, ny: f32, z: f32) -> [f32; 3] {
    let mut v = [0.0f32; 4];
    for (r, out) in v.iter_mut().enumerate() {
        *out = m[0][r] * nx + m[1][r] * ny + m[2][r] * z + m[3][r];
    }
    [v[0] / v[3], v[1] / v[3], v[2] / v[3]]
}

/// Where the line through pixel position `centre` (pixels, `(px + 0.5, py +
/// 0.5)` for a pixel centre) meets the prism plane `z = plane_z`: `(s, t)`
/// and 1 in the third component, or `[0, 0, 0]` when the line is parallel to
/// the plane or meets it behind the near plane. `viewport` is the image size
/// in pixels, `ray_ndc` the NDC depths the ray is unprojected from
/// ([`crate::camera::Camera::ray_ndc`]), `k` the world → prism scaling. Twin of `sz_lod_plane_point`.
pub fn lod_plane_point(
    inv_view_proj: &[[f32; 4]; 4],
    viewport: [f32; 2],
    ray_ndc: [f32; 2],
    k: [f32; 3],
    centre: [f32; 2],
    plane_z: f32,
) -> [f32; 3] {
    let nx = (centre[0] / viewport[0]) * 2.0 - 1.0;
    let ny = 1.0 - (centre[1] / viewport[1]) * 2.0;
    let near = unproject(inv_view_proj, nx, ny, ray_ndc[0]);
    let far = unproject(inv_view_proj, nx, ny, ray_ndc[1]);
    let o = [near[0] * k[0], near[1] * k[1], near[2] * k[2]];
    let d = [
        (far[0] - near[0]) * k[0],
        (far[1] - near[1]) * k[1],
        (far[2] - near[2]) * k[2],
    ];
    if !(d[2] != 0.0) {
        return [0.0; 3];
    }
    let tau = (plane_z - o[2]) / d[2];
    // Behind the near plane, or so far that the products leave f32.
    if !(tau > 0.0 && tau < FAR) {
        return [0.0; 3];
    }
    let s = o[0] + tau * d[0];
    let t = o[1] + tau * d[1];
    if !(s.abs() < FAR && t.abs() < FAR) {
        return [0.0; 3];
    }
    [s, t, 1.0]
}

/// The footprint in level-0 texels of the pixel at `centre` on the plane
/// `z = plane_z` (module docs): `max(a_x, a_y)`, [`FAR`] when a line misses
/// the plane. `size` is the level-0 map size `(W, H)`. Twin of
/// `sz_lod_footprint`.
pub fn lod_footprint(
    inv_view_proj: &[[f32; 4]; 4],
    viewport: [f32; 2],
    ray_ndc: [f32; 2],
    k: [f32; 3],
    centre: [f32; 2],
    plane_z: f32,
    size: [f32; 2],
) -> f32 {
    let p0 = lod_plane_point(inv_view_proj, viewport, ray_ndc, k, centre, plane_z);
    let p1 = lod_plane_point(
        inv_view_proj,
        viewport,
        ray_ndc,
        k,
        [centre[0] + 1.0, centre[1]],
        plane_z,
    );
    let p2 = lod_plane_point(
        inv_view_proj,
        viewport,
        ray_ndc,
        k,
        [centre[0], centre[1] + 1.0],
        plane_z,
    );
    if p0[2] == 0.0 || p1[2] == 0.0 || p2[2] == 0.0 {
        return FAR;
    }
    let ax = ((p1[0] - p0[0]).abs() * size[0]).max((p1[1] - p0[1]).abs() * size[1]);
    let ay = ((p2[0] - p0[0]).abs() * size[0]).max((p2[1] - p0[1]).abs() * size[1]);
    let fp = ax.max(ay);
    if !(fp < FAR) {
        return FAR;
    }
    fp
}

/// The level for `footprint` with bias factor `scale` (`f32(2^B)`,
/// [`Lod::scale`]) on a chain of `levels` levels: the largest
/// `L ≤ levels − 1` with `footprint·scale ≥ 2^L` (0 when it is below 2, or
/// NaN). At most [`MAX_LOD_LEVELS`] iterations. Twin of `sz_lod_level`.
pub fn lod_level(footprint: f32, scale: f32, levels: u32) -> u32 {
    let x = footprint * scale;
    let top = levels.clamp(1, MAX_LOD_LEVELS) - 1;
    let mut level = 0u32;
    let mut next = 2.0f32;
    while level < top && x >= next {
        level += 1;
        next *= 2.0;
    }
    level
}

/// The level pixel `(px, py)` of `camera` marches over a surface of
/// `size = (W, H)` level-0 texels and `levels` levels, its ray entering the
/// prism at height `entry_z`. What the CPU renderer calls per pixel; the
/// shader's `fs_main` does the same with `sz_lod_footprint` and `sz_lod_level`.
#[allow(clippy::too_many_arguments)]
pub fn pixel_level(
    camera: &crate::camera::Camera,
    k: [f32; 3],
    px: u32,
    py: u32,
    entry_z: f32,
    size: [usize; 2],
    levels: u32,
    lod: &Lod,
) -> u32 {
    let fp = lod_footprint(
        &camera.inv_view_proj,
        [camera.width as f32, camera.height as f32],
        camera.ray_ndc,
        k,
        [px as f32 + 0.5, py as f32 + 0.5],
        entry_z,
        [size[0] as f32, size[1] as f32],
    );
    lod_level(fp, lod.scale(), levels)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn level_counts_powers_of_two() {
        assert_eq!(lod_level(0.0, 1.0, 10), 0);
        assert_eq!(lod_level(1.999, 1.0, 10), 0);
        assert_eq!(lod_level(2.0, 1.0, 10), 1);
        assert_eq!(lod_level(3.99, 1.0, 10), 1);
        assert_eq!(lod_level(4.0, 1.0, 10), 2);
        assert_eq!(lod_level(1e30, 1.0, 10), 9);
        assert_eq!(lod_level(1e30, 1.0, 1), 0);
        assert_eq!(lod_level(1e30, 1.0, 0), 0);
        assert_eq!(lod_level(f32::NAN, 1.0, 10), 0);
        // Bias +1 doubles, −1 halves.
        assert_eq!(lod_level(2.0, Lod::new(1.0).unwrap().scale(), 10), 2);
        assert_eq!(lod_level(2.0, Lod::new(-1.0).unwrap().scale(), 10), 0);
        assert_eq!(lod_level(1e30, 65536.0, 200), MAX_LOD_LEVELS - 1);
    }

    #[test]
    fn bias_is_validated() {
        assert!(Lod::new(f32::NAN).is_err());
        assert!(Lod::new(16.5).is_err());
        assert!(Lod::new(-16.0).is_ok());
        assert_eq!(Lod::new(0.0).unwrap().scale(), 1.0);
        assert_eq!(
            Lod::new(0.5).unwrap().scale(),
            std::f64::consts::SQRT_2 as f32
        );
    }
}
