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
    /// Specular exponent (`--roughness VALUE` sets it through
    /// [`roughness_shininess`]; a roughness map overrides it per texel).
    pub shininess: f32,
    /// Whether hits cast shadow rays towards the light ([`crate::shadow`]).
    pub shadows: Shadows,
    /// Soft shadows: the tangent of the light's angular radius (world), the
    /// width of the penumbra ramp (`docs/design.md` §11). Ignored by hard shadows.
    pub penumbra: f32,
}

/// Self-shadowing of the displaced surface (`--shadows off|hard|soft`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Shadows {
    /// No shadow rays: the shadow code is not compiled into the shader.
    #[default]
    Off,
    /// Shadowed iff the shadow ray meets the surface (visibility 0 or 1).
    Hard,
    /// Visibility from the closest approach of the shadow ray to the surface.
    Soft,
}

impl Shadows {
    /// Every mode.
    pub const ALL: [Shadows; 3] = [Shadows::Off, Shadows::Hard, Shadows::Soft];

    /// The name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Shadows::Off => "off",
            Shadows::Hard => "hard",
            Shadows::Soft => "soft",
        }
    }
}

impl std::str::FromStr for Shadows {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "off" => Ok(Shadows::Off),
            "hard" => Ok(Shadows::Hard),
            "soft" => Ok(Shadows::Soft),
            o => Err(format!(
                "unknown shadow mode `{o}` (expected off, hard or soft)"
            )),
        }
    }
}

/// Default [`Light::penumbra`]: tan of a 2.9° angular radius (a broad sun, so
/// that penumbrae are visible at preview sizes).
pub const DEFAULT_PENUMBRA: f32 = 0.05;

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
            shadows: Shadows::Off,
            penumbra: DEFAULT_PENUMBRA,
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

/// The built-in albedo: a warm grey brightened with the height `z`.
pub fn default_albedo(z: f32) -> [f32; 3] {
    let shade = 0.6 + 0.4 * z.clamp(0.0, 1.0);
    [0.78 * shade, 0.72 * shade, 0.64 * shade]
}

/// Linear RGB of a hit: the built-in albedo ([`default_albedo`]) times
/// ambient plus diffuse, plus Blinn–Phong specular, unshadowed. `view` points
/// from the hit towards the eye (unit, world).
pub fn shade(normal: [f32; 3], view: [f32; 3], light: &Light, z: f32) -> [f32; 3] {
    shade_lit(normal, view, light, default_albedo(z), light.shininess, 1.0)
}

/// Linear RGB of a hit with `albedo` (linear), specular exponent `shininess`
/// and light `visibility ∈ [0, 1]` (1: unshadowed): `albedo·(ambient +
/// diffuse·(n·l)⁺·v) + specular·spec·v`, the ambient term unshadowed. With
/// `v = 1` the same f32 operations as before shadows existed. Twin of
/// `sz_shade_lit` in `shaders/shade.wgsl`.
pub fn shade_lit(
    normal: [f32; 3],
    view: [f32; 3],
    light: &Light,
    albedo: [f32; 3],
    shininess: f32,
    visibility: f32,
) -> [f32; 3] {
    let ndl = dot(normal, light.dir).max(0.0);
    let h = normalize([
        light.dir[0] + view[0],
        light.dir[1] + view[1],
        light.dir[2] + view[2],
    ]);
    let spec = if ndl > 0.0 {
        dot(normal, h).max(0.0).powf(shininess)
    } else {
        0.0
    };
    let mut c = [0.0f32; 3];
    for k in 0..3 {
        c[k] = albedo[k] * (light.ambient + light.diffuse * ndl * visibility)
            + light.specular * spec * visibility;
    }
    c
}

/// `n · l` of the shading normal with the light, clamped at 0 (the diffuse
/// factor of [`shade_lit`]): where it is 0 the hit faces away from the light
/// and no shadow ray is traced (attached shadow, visibility 0).
pub fn facing(normal: [f32; 3], light: &Light) -> f32 {
    dot(normal, light.dir).max(0.0)
}

/// Smallest roughness accepted (`--roughness`), so the exponent stays finite.
pub const MIN_ROUGHNESS: f32 = 0.02;

/// Blinn–Phong exponent of a roughness `r ∈ [MIN_ROUGHNESS, 1]`: the usual
/// Beckmann match `2/r⁴ − 2` (with `α = r²`), at least 1. Twin of
/// `sz_roughness_shininess`.
pub fn roughness_shininess(r: f32) -> f32 {
    let r = r.clamp(MIN_ROUGHNESS, 1.0);
    let r2 = r * r;
    let r4 = r2 * r2;
    (2.0 / r4 - 2.0).max(1.0)
}

/// sRGB-encoded `[0, 1]` → linear (the IEC 61966-2-1 curve).
pub fn srgb_to_linear(v: f32) -> f32 {
    if v <= 0.040_45 {
        v / 12.92
    } else {
        ((v + 0.055) / 1.055).powf(2.4)
    }
}

/// A material map sampled at the hit's `(s, t)`: linear albedo in RGB and
/// roughness in A, its own size, read bilinearly with the surface's border
/// mode (the same taps and weights as [`Surface::height_bilinear`] on its own
/// grid). The GPU gets the same f32 texels (`Rgba32Float`).
#[derive(Debug, Clone, PartialEq)]
pub struct Material {
    /// Texels per row.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Linear albedo (RGB) and roughness (A), row-major.
    pub texels: Vec<[f32; 4]>,
    /// Whether A is a roughness map (else the light's shininess is used).
    pub roughness_map: bool,
}

/// Largest albedo / roughness image accepted (either side), in texels.
pub const MAX_MATERIAL_SIDE: u32 = 16384;

/// Why a material image could not be read (one line, naming the file).
#[derive(Debug, thiserror::Error)]
pub enum MaterialError {
    /// Not a readable PNG.
    #[error("{path}: {why}")]
    Decode {
        /// The file.
        path: String,
        /// What went wrong.
        why: String,
    },
    /// Roughness and albedo sizes differ.
    #[error("{path}: roughness map is {got_w}x{got_h}, the albedo is {want_w}x{want_h}")]
    Size {
        /// The roughness file.
        path: String,
        /// Its width.
        got_w: usize,
        /// Its height.
        got_h: usize,
        /// The albedo's width.
        want_w: usize,
        /// The albedo's height.
        want_h: usize,
    },
}

/// Bytes a material keeps per texel (linear RGBA f32).
pub const MATERIAL_BYTES_PER_TEXEL: u64 = 16;

/// A PNG opened for decoding: the reader after its header, its size and
/// the bytes of its decoded frame.
struct PngHeader {
    reader: png::Reader<std::io::BufReader<std::fs::File>>,
    w: usize,
    h: usize,
    frame_bytes: usize,
}

/// Opens a material PNG with the heightmap reader's rules: a regular file
/// (a FIFO or device is refused without blocking, `mapgen::open_regular_file`),
/// ancillary chunks that inflate (iCCP, zTXt, iTXt) skipped, the decoder's
/// allocations within `max_bytes`, sides at most [`MAX_MATERIAL_SIDE`].
fn open_png(path: &std::path::Path, max_bytes: u64) -> Result<PngHeader, MaterialError> {
    let err = |why: String| MaterialError::Decode {
        path: mapgen_shown(path),
        why,
    };
    let file = mapgen::open_regular_file(path, true).map_err(|e| {
        let e = e.to_string();
        err(e
            .rsplit_once(": ")
            .map_or(e.as_str(), |(_, r)| r)
            .to_string())
    })?;
    let mut dec = png::Decoder::new(std::io::BufReader::new(file));
    dec.set_limits(png::Limits {
        bytes: usize::try_from(max_bytes).unwrap_or(usize::MAX),
    });
    dec.set_ignore_iccp_chunk(true);
    dec.set_ignore_text_chunk(true);
    dec.set_transformations(png::Transformations::EXPAND);
    let reader = dec
        .read_info()
        .map_err(|e| err(format!("not a readable PNG: {}", one_line(&e.to_string()))))?;
    let (w, h) = {
        let info = reader.info();
        (info.width, info.height)
    };
    if w == 0 || h == 0 || w > MAX_MATERIAL_SIDE || h > MAX_MATERIAL_SIDE {
        return Err(err(format!(
            "image is {w}x{h}, sides must be 1 to {MAX_MATERIAL_SIDE}"
        )));
    }
    let frame_bytes = reader
        .output_buffer_size()
        .ok_or_else(|| err("image too large".into()))?;
    Ok(PngHeader {
        reader,
        w: w as usize,
        h: h as usize,
        frame_bytes,
    })
}

fn one_line(s: &str) -> String {
    s.chars()
        .map(|c| if c.is_control() { ' ' } else { c })
        .collect()
}

fn mapgen_shown(p: &std::path::Path) -> String {
    one_line(&p.display().to_string())
}

/// Checks `texels × 16 + frame` against the budget before decoding.
fn check_material_budget(
    path: &std::path::Path,
    hd: &PngHeader,
    max_bytes: u64,
) -> Result<(), MaterialError> {
    let px = (hd.w as u64) * (hd.h as u64);
    let need = px * MATERIAL_BYTES_PER_TEXEL + hd.frame_bytes as u64;
    if need > max_bytes {
        return Err(MaterialError::Decode {
            path: mapgen_shown(path),
            why: format!(
                "a {}x{} material ({MATERIAL_BYTES_PER_TEXEL} bytes per texel kept, {} decoded) needs about {} MiB, over the budget of {} MiB (raise `max_bytes`)",
                hd.w,
                hd.h,
                (hd.frame_bytes as u64).div_ceil(px),
                need.div_ceil(1 << 20),
                max_bytes.div_ceil(1 << 20)
            ),
        });
    }
    Ok(())
}

/// Decodes the frame and calls `put(texel, channels)` with each texel's
/// `[0, 1]` channel values (1–4 as stored).
fn decode_frame(
    path: &std::path::Path,
    mut hd: PngHeader,
    mut put: impl FnMut(usize, &[f32]),
) -> Result<(), MaterialError> {
    let err = |why: String| MaterialError::Decode {
        path: mapgen_shown(path),
        why,
    };
    let mut buf = Vec::new();
    buf.try_reserve_exact(hd.frame_bytes).map_err(|_| {
        err(format!(
            "cannot allocate {} bytes to decode it",
            hd.frame_bytes
        ))
    })?;
    buf.resize(hd.frame_bytes, 0);
    let frame = hd
        .reader
        .next_frame(&mut buf)
        .map_err(|e| err(format!("not a readable PNG: {}", one_line(&e.to_string()))))?;
    let c = frame.color_type.samples();
    let sixteen = frame.bit_depth == png::BitDepth::Sixteen;
    let per = c * if sixteen { 2 } else { 1 };
    let data = &buf[..frame.buffer_size()];
    if data.len() != hd.w * hd.h * per {
        return Err(err("truncated image data".into()));
    }
    let mut px = [0.0f32; 4];
    for (i, t) in data.chunks_exact(per).enumerate() {
        for k in 0..c {
            px[k] = if sixteen {
                u16::from_be_bytes([t[2 * k], t[2 * k + 1]]) as f32 / 65535.0
            } else {
                t[k] as f32 / 255.0
            };
        }
        put(i, &px[..c]);
    }
    Ok(())
}

impl Material {
    /// [`Material::from_png_with`] under mapgen's default budget (4 GiB).
    pub fn from_png(
        albedo: &std::path::Path,
        roughness: Option<&std::path::Path>,
    ) -> Result<Material, MaterialError> {
        Self::from_png_with(albedo, roughness, mapgen::DEFAULT_MAX_BYTES)
    }

    /// Reads an sRGB albedo PNG (grey, grey-alpha, RGB or RGBA, 8 or 16 bit;
    /// alpha ignored) and converts it to linear; with a roughness map, reads
    /// its first channel as linear roughness (it must have the albedo's size).
    ///
    /// The heightmap reader's rules (issue 21 §5): regular files only (a
    /// FIFO is refused, never waited on), iCCP/zTXt/iTXt skipped, and
    /// `max_bytes` checked against the texels kept (16 B each) plus the
    /// decoded frame before anything is decoded.
    pub fn from_png_with(
        albedo: &std::path::Path,
        roughness: Option<&std::path::Path>,
        max_bytes: u64,
    ) -> Result<Material, MaterialError> {
        let hd = open_png(albedo, max_bytes)?;
        check_material_budget(albedo, &hd, max_bytes)?;
        let (w, h) = (hd.w, hd.h);
        let mut texels: Vec<[f32; 4]> = Vec::new();
        texels
            .try_reserve_exact(w * h)
            .map_err(|_| MaterialError::Decode {
                path: mapgen_shown(albedo),
                why: "cannot allocate its texels".into(),
            })?;
        texels.resize(w * h, [0.0; 4]);
        decode_frame(albedo, hd, |i, px| {
            let rgb = if px.len() >= 3 {
                [px[0], px[1], px[2]]
            } else {
                [px[0]; 3]
            };
            let l = rgb.map(srgb_to_linear);
            texels[i] = [l[0], l[1], l[2], 1.0];
        })?;
        if let Some(rp) = roughness {
            let rh = open_png(rp, max_bytes)?;
            if (rh.w, rh.h) != (w, h) {
                return Err(MaterialError::Size {
                    path: mapgen_shown(rp),
                    got_w: rh.w,
                    got_h: rh.h,
                    want_w: w,
                    want_h: h,
                });
            }
            check_material_budget(rp, &rh, max_bytes)?;
            decode_frame(rp, rh, |i, px| texels[i][3] = px[0])?;
        }
        Ok(Material {
            width: w,
            height: h,
            texels,
            roughness_map: roughness.is_some(),
        })
    }

    /// Texel `(i, j)`, indices resolved by `border`.
    pub fn texel(&self, border: crate::Border, i: i64, j: i64) -> [f32; 4] {
        let i = border.resolve(i, self.width);
        let j = border.resolve(j, self.height);
        self.texels[j * self.width + i]
    }

    /// Bilinear sample at `(s, t)` (texel centres at `(i + 0.5)/W`), the
    /// taps and weights of [`Surface::height_bilinear`]. Twin of
    /// `sz_material_at`.
    pub fn sample(&self, border: crate::Border, s: f32, t: f32) -> [f32; 4] {
        let x = s * self.width as f32 - 0.5;
        let y = t * self.height as f32 - 0.5;
        let x0 = x.floor();
        let y0 = y.floor();
        let fx = x - x0;
        let fy = y - y0;
        let (i0, j0) = (x0 as i64, y0 as i64);
        let a = self.texel(border, i0, j0);
        let b = self.texel(border, i0 + 1, j0);
        let c = self.texel(border, i0, j0 + 1);
        let d = self.texel(border, i0 + 1, j0 + 1);
        let mut out = [0.0f32; 4];
        for k in 0..4 {
            out[k] = lerp(lerp(a[k], b[k], fx), lerp(c[k], d[k], fx), fy);
        }
        out
    }

    /// Albedo and specular exponent at `(s, t)`: the map's roughness through
    /// [`roughness_shininess`] when it has one, else `shininess`.
    pub fn albedo_shininess(
        &self,
        border: crate::Border,
        s: f32,
        t: f32,
        shininess: f32,
    ) -> ([f32; 3], f32) {
        let m = self.sample(border, s, t);
        let sh = if self.roughness_map {
            roughness_shininess(m[3])
        } else {
            shininess
        };
        ([m[0], m[1], m[2]], sh)
    }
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

    fn write_png(path: &std::path::Path, w: u32, h: u32, color: png::ColorType, data: &[u8]) {
        let f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
        let mut e = png::Encoder::new(f, w, h);
        e.set_color(color);
        e.set_depth(png::BitDepth::Eight);
        e.write_header().unwrap().write_image_data(data).unwrap();
    }

    #[test]
    fn material_from_png_is_linear_and_bilinear() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("a.png");
        // 2x1 RGB: black, sRGB 188 (linear ≈ 0.5029).
        write_png(&a, 2, 1, png::ColorType::Rgb, &[0, 0, 0, 188, 188, 188]);
        let r = dir.path().join("r.png");
        write_png(&r, 2, 1, png::ColorType::Grayscale, &[51, 255]);
        let m = Material::from_png(&a, Some(&r)).unwrap();
        assert_eq!((m.width, m.height, m.roughness_map), (2, 1, true));
        let lin = srgb_to_linear(188.0 / 255.0);
        assert!((lin - 0.5029).abs() < 1e-3, "{lin}");
        assert_eq!(m.texels[1], [lin, lin, lin, 1.0]);
        assert_eq!(m.texels[0][3], 0.2);
        // Halfway between the texel centres (s = 0.5): the mean, clamp border.
        let mid = m.sample(crate::Border::Clamp, 0.5, 0.5);
        assert!((mid[0] - lin / 2.0).abs() < 1e-7);
        // Wrap: s = 0 lies between texel 1 (wrapped) and texel 0.
        let w = m.sample(crate::Border::Wrap, 0.0, 0.5);
        assert!((w[0] - lin / 2.0).abs() < 1e-7);
        let (alb, sh) = m.albedo_shininess(crate::Border::Clamp, 0.25, 0.5, 32.0);
        assert_eq!(alb, [0.0; 3]);
        assert_eq!(sh, roughness_shininess(0.2));
        assert_eq!(roughness_shininess(1.0), 1.0);
        assert!(roughness_shininess(0.0) == roughness_shininess(MIN_ROUGHNESS));
    }

    #[test]
    fn bad_material_files_are_one_line_errors_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let bad = dir.path().join("bad.png");
        std::fs::write(&bad, b"not a png").unwrap();
        let e = Material::from_png(&bad, None).unwrap_err().to_string();
        assert!(
            e.contains("bad.png") && e.contains("not a readable PNG"),
            "{e}"
        );
        assert!(!e.contains('\n'));
        let missing = dir.path().join("missing.png");
        let e = Material::from_png(&missing, None).unwrap_err().to_string();
        assert!(e.contains("missing.png"), "{e}");
        let a = dir.path().join("a.png");
        write_png(&a, 2, 1, png::ColorType::Rgb, &[0; 6]);
        let r = dir.path().join("r.png");
        write_png(&r, 1, 1, png::ColorType::Grayscale, &[0]);
        let e = Material::from_png(&a, Some(&r)).unwrap_err().to_string();
        assert!(
            e.contains("r.png") && e.contains("1x1") && e.contains("2x1"),
            "{e}"
        );
    }
}
