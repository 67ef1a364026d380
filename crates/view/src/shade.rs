//! Blinn–Phong shading of a hit with the bundle's normal map.
//!
//! Normals are read **bilinearly** with the same taps and weights as the
//! height (the GPU stores them in the same RGBA texture as the height and
//! samples it with one linear sampler, so this is what it gets for free), then
//! renormalized. Without a normal map the normals are computed once from the
//! stored heights by central differences (`docs/design.md` §4) and read the same
//! way. Normals are in world (s, t, up) axes. WGSL twin: `shaders/shade.wgsl`.

use crate::surface::lerp;
use crate::Surface;

/// A directional light and the Blinn–Phong material.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Light {
    /// Unit direction from the surface towards the light (world).
    pub dir: [f32; 3],
    /// Ambient term.
    pub ambient: f32,
    /// Diffuse weight.
    pub diffuse: f32,
    /// Specular weight.
    pub specular: f32,
    /// Specular exponent.
    pub shininess: f32,
}

impl Light {
    /// A light from `dir` (need not be unit; must be non-zero and finite) with
    /// the default material. `None` for a zero or non-finite direction.
    pub fn from_dir(dir: [f32; 3]) -> Option<Light> {
        let l = (dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]).sqrt();
        if !(l > 0.0 && l.is_finite()) {
            return None;
        }
        Some(Light {
            dir: [dir[0] / l, dir[1] / l, dir[2] / l],
            ambient: 0.15,
            diffuse: 0.75,
            specular: 0.25,
            shininess: 32.0,
        })
    }
}

impl Default for Light {
    fn default() -> Self {
        Light::from_dir([-0.4, -0.5, 0.75]).expect("constant non-zero direction")
    }
}

/// Per-texel normals from the stored heights, central differences of design
/// §4: `g_x = depth·W·(h[i+1,j] − h[i−1,j])/2`, `g_y = depth·W·(h[i,j+1] − h[i,j−1])/2`
/// (square texels, neighbours by the border mode), `n = normalize(−g_x, −g_y, 1)`.
pub fn height_normals(s: &Surface) -> Vec<[f32; 3]> {
    let k = s.depth * s.width as f32 * 0.5;
    let mut out = Vec::with_capacity(s.width * s.height);
    for j in 0..s.height as i64 {
        for i in 0..s.width as i64 {
            let gx = k * (s.texel(i + 1, j) - s.texel(i - 1, j));
            let gy = k * (s.texel(i, j + 1) - s.texel(i, j - 1));
            out.push(normalize([-gx, -gy, 1.0]));
        }
    }
    out
}

/// Unit vector along `v` (`v` non-zero).
#[inline]
pub fn normalize(v: [f32; 3]) -> [f32; 3] {
    let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    [v[0] / l, v[1] / l, v[2] / l]
}

#[inline]
fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Bilinear normal at `(s, t)` from per-texel `normals` (same taps as
/// [`Surface::height_bilinear`]), renormalized; straight up if it degenerates.
pub fn normal_at(surface: &Surface, normals: &[[f32; 3]], s: f32, t: f32) -> [f32; 3] {
    let x = s * surface.width as f32 - 0.5;
    let y = t * surface.height as f32 - 0.5;
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let (i0, j0) = (x0 as i64, y0 as i64);
    let at = |i: i64, j: i64| {
        let xi = surface.border.resolve(i, surface.width);
        let yj = surface.border.resolve(j, surface.height);
        normals[yj * surface.width + xi]
    };
    let (n00, n10, n01, n11) = (
        at(i0, j0),
        at(i0 + 1, j0),
        at(i0, j0 + 1),
        at(i0 + 1, j0 + 1),
    );
    let mut n = [0.0f32; 3];
    for k in 0..3 {
        n[k] = lerp(lerp(n00[k], n10[k], fx), lerp(n01[k], n11[k], fx), fy);
    }
    let l = dot(n, n).sqrt();
    if l > 1e-12 {
        [n[0] / l, n[1] / l, n[2] / l]
    } else {
        [0.0, 0.0, 1.0]
    }
}

/// Linear RGB of a hit: albedo (a warm grey brightened with the height `z`)
/// times ambient + diffuse, plus Blinn–Phong specular. `view` points from the
/// hit towards the eye (unit, world).
pub fn shade(normal: [f32; 3], view: [f32; 3], light: &Light, z: f32) -> [f32; 3] {
    let ndl = dot(normal, light.dir).max(0.0);
    let h = normalize([
        light.dir[0] + view[0],
        light.dir[1] + view[1],
        light.dir[2] + view[2],
    ]);
    let spec = if ndl > 0.0 {
        dot(normal, h).max(0.0).powf(light.shininess)
    } else {
        0.0
    };
    let shade = 0.6 + 0.4 * z.clamp(0.0, 1.0);
    let albedo = [0.78 * shade, 0.72 * shade, 0.64 * shade];
    let mut c = [0.0f32; 3];
    for k in 0..3 {
        c[k] = albedo[k] * (light.ambient + light.diffuse * ndl) + light.specular * spec;
    }
    c
}

/// Linear `[0, 1]` → sRGB 8-bit (clamped: shading may exceed 1 in highlights).
pub fn to_srgb8(v: f32) -> u8 {
    let v = v.clamp(0.0, 1.0);
    let s = if v <= 0.003_130_8 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    };
    (s * 255.0 + 0.5) as u8
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Border;

    #[test]
    fn normals_of_a_ramp_tilt_against_the_gradient() {
        // h rises along s by 1/8 per texel: g_x = depth·W·(2/8)/2 = 0.1·8·0.125 = 0.1.
        let hs: Vec<f32> = (0..8)
            .flat_map(|_| (0..8).map(|i| i as f32 / 8.0))
            .collect();
        let s = Surface::from_heights(8, 8, Border::Clamp, hs, 0.1);
        let n = height_normals(&s);
        let m = n[3 * 8 + 3];
        let want = normalize([-0.1, 0.0, 1.0]);
        for k in 0..3 {
            assert!((m[k] - want[k]).abs() < 1e-6, "{m:?} vs {want:?}");
        }
        let b = normal_at(&s, &n, 3.5 / 8.0, 3.5 / 8.0);
        assert!((b[0] - want[0]).abs() < 1e-6);
    }

    #[test]
    fn shading_is_brighter_facing_the_light() {
        let l = Light::from_dir([0.0, 0.0, 1.0]).unwrap();
        let up = shade([0.0, 0.0, 1.0], [0.0, 0.0, 1.0], &l, 0.5);
        let side = shade(normalize([1.0, 0.0, 0.2]), [0.0, 0.0, 1.0], &l, 0.5);
        assert!(up[0] > side[0]);
        assert!(Light::from_dir([0.0, 0.0, 0.0]).is_none());
        assert_eq!(to_srgb8(0.0), 0);
        assert_eq!(to_srgb8(1.0), 255);
        assert_eq!(to_srgb8(2.0), 255);
    }
}
