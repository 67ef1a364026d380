//! Map textures: formats chosen from the bundle's encodings and the adapter's
//! features, values uploaded so that the GPU decodes exactly what the CPU
//! reference reads.
//!
//! | encoding | format (1 / 4 channels) | exact? |
//! |---|---|---|
//! | `unorm8`  | `R8Unorm` / `Rgba8Unorm` | decode `v/255` |
//! | `unorm16` | `R16Unorm` / `Rgba16Unorm` with `TEXTURE_FORMAT_16BIT_NORM`, else `R32Float` / `Rgba32Float` | `v/65535` either way |
//! | `f16`     | `R16Float` / `Rgba16Float` | yes |
//! | `f32`     | `R32Float` / `Rgba32Float` | yes |
//!
//! `Rgba16Float` cannot stand in for `unorm16` (11 significant bits), hence the
//! 32-bit fallback. Every texture is read with `textureLoad` only (the bilinear
//! filter is done by hand, see `shaders/surface.wgsl`), so the float formats
//! need no filtering support. Heights and zone values are checked on upload to
//! be representable in the chosen encoding (the same f32 comes back); normals
//! are shading data and are rounded to the nearest representable value.

use super::GpuError;

/// How a map's values are stored: mapgen's encoding (the manifest's `encoding`).
pub use mapgen::Encoding;

/// The encodings the bundle stores its maps in (`None`: detect the narrowest
/// exact one from the values).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct MapEncodings {
    /// Height(-normal) map.
    pub height: Option<Encoding>,
    /// Dilation map.
    pub dilation: Option<Encoding>,
    /// Erosion map.
    pub erosion: Option<Encoding>,
    /// Cone map.
    pub cone: Option<Encoding>,
}

impl MapEncodings {
    /// The encodings a bundle's manifest declares (absent maps stay `None`).
    pub fn from_manifest(m: &mapgen::manifest::Manifest) -> Self {
        use mapgen::manifest::MapKind;
        let mut e = MapEncodings::default();
        for map in &m.maps {
            let enc = map.encoding;
            match map.kind {
                MapKind::HeightNormal => e.height = Some(enc),
                MapKind::Dilation => e.dilation = Some(enc),
                MapKind::Erosion => e.erosion = Some(enc),
                // Maxima of stored heights: uploaded in the heights' encoding.
                MapKind::MaxMip => {}
                MapKind::Cone => e.cone = Some(enc),
            }
        }
        e
    }
}

/// Whether `x` is exactly a decoded value of `e`.
pub fn represents(e: Encoding, x: f32) -> bool {
    match e {
        Encoding::Unorm8 => {
            (0.0..=1.0).contains(&x) && ((x * 255.0).round() as u8 as f32 / 255.0) == x
        }
        Encoding::Unorm16 => {
            (0.0..=1.0).contains(&x) && ((x * 65535.0).round() as u16 as f32 / 65535.0) == x
        }
        Encoding::F16 => half::f16::from_f32(x).to_f32() == x,
        Encoding::F32 => x.is_finite(),
    }
}

/// The narrowest encoding that represents every value exactly (for surfaces
/// that do not say how they were stored).
pub fn detect_encoding<'a>(values: impl Iterator<Item = &'a f32> + Clone) -> Encoding {
    for e in [Encoding::Unorm8, Encoding::Unorm16, Encoding::F16] {
        if values.clone().all(|&x| represents(e, x)) {
            return e;
        }
    }
    Encoding::F32
}

/// The texture format for `channels` (1 or 4) values of `encoding`.
pub fn texture_format(
    encoding: Encoding,
    channels: u32,
    has_16bit_norm: bool,
) -> wgpu::TextureFormat {
    use wgpu::TextureFormat as F;
    let four = channels > 1;
    match (encoding, four) {
        (Encoding::Unorm8, false) => F::R8Unorm,
        (Encoding::Unorm8, true) => F::Rgba8Unorm,
        (Encoding::Unorm16, false) if has_16bit_norm => F::R16Unorm,
        (Encoding::Unorm16, true) if has_16bit_norm => F::Rgba16Unorm,
        (Encoding::F16, false) => F::R16Float,
        (Encoding::F16, true) => F::Rgba16Float,
        (_, false) => F::R32Float,
        (_, true) => F::Rgba32Float,
    }
}

/// Texel bytes of `values` (row-major, `channels` per texel) in `format`.
/// Values of channels where `exact[c]` must decode back to the same f32 (else
/// an error naming the texel); the others are rounded to the nearest value.
pub fn encode_texels(
    map: &'static str,
    values: &[f32],
    channels: usize,
    exact: &[bool],
    format: wgpu::TextureFormat,
    width: usize,
) -> Result<Vec<u8>, GpuError> {
    use wgpu::TextureFormat as F;
    let enc = match format {
        F::R8Unorm | F::Rgba8Unorm => Encoding::Unorm8,
        F::R16Unorm | F::Rgba16Unorm => Encoding::Unorm16,
        F::R16Float | F::Rgba16Float => Encoding::F16,
        _ => Encoding::F32,
    };
    let mut out = Vec::with_capacity(values.len() * 4);
    for (n, &x) in values.iter().enumerate() {
        let c = n % channels;
        if exact[c] && !represents(enc, x) {
            let texel = n / channels;
            return Err(GpuError::Encoding {
                map,
                reason: format!(
                    "value {x} at texel ({}, {}) channel {c} is not exactly representable as {}",
                    texel % width,
                    texel / width,
                    enc.name()
                ),
            });
        }
        match enc {
            Encoding::Unorm8 => out.push((x.clamp(0.0, 1.0) * 255.0).round() as u8),
            Encoding::Unorm16 => {
                out.extend_from_slice(&((x.clamp(0.0, 1.0) * 65535.0).round() as u16).to_le_bytes())
            }
            Encoding::F16 => out.extend_from_slice(&half::f16::from_f32(x).to_le_bytes()),
            Encoding::F32 => out.extend_from_slice(&x.to_le_bytes()),
        }
    }
    Ok(out)
}

/// A map uploaded to the GPU.
pub struct MapTexture {
    /// The texture.
    pub texture: wgpu::Texture,
    /// Its default view.
    pub view: wgpu::TextureView,
    /// Its format.
    pub format: wgpu::TextureFormat,
}

/// Checks a map's size against the device's texture limit (`adapter` names
/// the device in the error).
pub fn check_size(
    device: &wgpu::Device,
    adapter: &str,
    what: &str,
    width: usize,
    height: usize,
) -> Result<(), GpuError> {
    let max = device.limits().max_texture_dimension_2d as usize;
    if width > max || height > max {
        return Err(GpuError::TooLarge {
            what: what.to_string(),
            width: width as u64,
            height: height as u64,
            max: max as u64,
            adapter: adapter.to_string(),
        });
    }
    Ok(())
}

/// Creates a sampled 2-D texture holding `bytes` (tightly packed rows).
#[allow(clippy::too_many_arguments)]
pub fn upload(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    adapter: &str,
    label: &str,
    width: usize,
    height: usize,
    format: wgpu::TextureFormat,
    bytes: &[u8],
) -> Result<MapTexture, GpuError> {
    upload_chain(
        device,
        queue,
        adapter,
        label,
        width,
        height,
        format,
        &[bytes],
    )
}

/// Creates a sampled 2-D texture of `levels.len()` mip levels, level `k`
/// holding `levels[k]` (tightly packed rows) at WebGPU's mip size
/// `max(1, width >> k) × max(1, height >> k)` — mapgen's
/// [`mapgen::mip_size`] (design §9), so a bundle's chain uploads as it is.
/// A byte count that does not match the level's size is an error naming
/// the map and level (never a validation panic).
#[allow(clippy::too_many_arguments)]
pub fn upload_chain(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    adapter: &str,
    label: &str,
    width: usize,
    height: usize,
    format: wgpu::TextureFormat,
    levels: &[&[u8]],
) -> Result<MapTexture, GpuError> {
    check_size(device, adapter, label, width, height)?;
    let bpt = format.block_copy_size(None).unwrap_or(4);
    let count = levels.len().max(1) as u32;
    if count > mapgen::mip_levels(width, height) {
        return Err(GpuError::Params(format!(
            "{label}: {count} mip levels for a {width}×{height} map"
        )));
    }
    for (k, b) in levels.iter().enumerate() {
        let (lw, lh) = mapgen::mip_size(width, height, k as u32);
        if b.len() != lw * lh * bpt as usize {
            return Err(GpuError::Params(format!(
                "{label}: mip level {k} has {} bytes, expected {lw}×{lh} texels",
                b.len()
            )));
        }
    }
    let size = wgpu::Extent3d {
        width: width as u32,
        height: height as u32,
        depth_or_array_layers: 1,
    };
    // An allocation the device cannot make is an error (a limit: `auto`
    // falls back to the CPU), not wgpu's uncaptured-error panic (issue 21 §5).
    let oom = device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
    let texture = device.create_texture(&wgpu::TextureDescriptor {
        label: Some(label),
        size,
        mip_level_count: count,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
    });
    for (k, bytes) in levels.iter().enumerate() {
        let (lw, lh) = mapgen::mip_size(width, height, k as u32);
        queue.write_texture(
            wgpu::TexelCopyTextureInfo {
                texture: &texture,
                mip_level: k as u32,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            bytes,
            wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(lw as u32 * bpt),
                rows_per_image: None,
            },
            wgpu::Extent3d {
                width: lw as u32,
                height: lh as u32,
                depth_or_array_layers: 1,
            },
        );
    }
    if let Some(e) = pollster::block_on(oom.pop()) {
        let what = format!(
            "{label}: the GPU could not allocate a {width}×{height} {format:?} texture ({} bytes)",
            levels.iter().map(|b| b.len() as u64).sum::<u64>()
        );
        return Err(GpuError::device(what, e));
    }
    let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
    Ok(MapTexture {
        texture,
        view,
        format,
    })
}

/// Uploads a maximum pyramid as one texture with a mip chain: level `k` in
/// mip level `k`. WebGPU mip sizes halve rounding down, the pyramid's round
/// up, so the base is padded to the next power of two on each axis (then
/// `P >> k ≥ ceil(n / 2^k)` at every level, and both chains end at the same
/// `top`); padding texels are 0 and never read. Values must be exact in
/// `format` (they are stored heights).
pub fn upload_maxmip(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    adapter: &str,
    mm: &mapgen::MaxMip,
    format: wgpu::TextureFormat,
) -> Result<MapTexture, GpuError> {
    let (w, h) = (mm.levels[0].width, mm.levels[0].height);
    let (pw, ph) = (w.next_power_of_two(), h.next_power_of_two());
    check_size(device, adapter, "maxmip pyramid", pw, ph)?;
    let levels = mm.levels.len() as u32;
    debug_assert_eq!(levels, pw.max(ph).trailing_zeros() + 1);
    let texture = device.create_texture(&wgpu::TextureDescriptor {
        label: Some("maxmip pyramid"),
        size: wgpu::Extent3d {
            width: pw as u32,
            height: ph as u32,
            depth_or_array_layers: 1,
        },
        mip_level_count: levels,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
    });
    let bpt = format.block_copy_size(None).unwrap_or(4);
    for (k, l) in mm.levels.iter().enumerate() {
        let (lw, lh) = ((pw >> k).max(1), (ph >> k).max(1));
        let mut v = vec![0.0f32; lw * lh];
        for b in 0..l.height {
            v[b * lw..b * lw + l.width].copy_from_slice(&l.values[b * l.width..(b + 1) * l.width]);
        }
        let exact = [true];
        let bytes = encode_texels("maxmip", &v, 1, &exact, format, lw)?;
        queue.write_texture(
            wgpu::TexelCopyTextureInfo {
                texture: &texture,
                mip_level: k as u32,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            &bytes,
            wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(lw as u32 * bpt),
                rows_per_image: None,
            },
            wgpu::Extent3d {
                width: lw as u32,
                height: lh as u32,
                depth_or_array_layers: 1,
            },
        );
    }
    let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
    Ok(MapTexture {
        texture,
        view,
        format,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn detect_picks_the_narrowest_exact_encoding() {
        let u8s: Vec<f32> = (0..=255u32).map(|v| v as f32 / 255.0).collect();
        assert_eq!(detect_encoding(u8s.iter()), Encoding::Unorm8);
        let u16s: Vec<f32> = (0..=65535u32)
            .step_by(7)
            .map(|v| v as f32 / 65535.0)
            .collect();
        assert_eq!(detect_encoding(u16s.iter()), Encoding::Unorm16);
        assert_eq!(detect_encoding([0.5f32, 0.25].iter()), Encoding::F16);
        assert_eq!(detect_encoding([0.1f32].iter()), Encoding::F32);
    }

    #[test]
    fn encoding_round_trips_and_rejects_unrepresentable() {
        let vals = [0.0f32, 1.0, 128.0 / 255.0, 3.0 / 255.0];
        let b =
            encode_texels("height", &vals, 1, &[true], wgpu::TextureFormat::R8Unorm, 4).unwrap();
        assert_eq!(b, [0, 255, 128, 3]);
        let b = encode_texels(
            "height",
            &[1.0 / 65535.0],
            1,
            &[true],
            wgpu::TextureFormat::R16Unorm,
            1,
        )
        .unwrap();
        assert_eq!(b, [1, 0]);
        let e = encode_texels(
            "height",
            &[0.3],
            1,
            &[true],
            wgpu::TextureFormat::R8Unorm,
            1,
        )
        .unwrap_err();
        assert!(e.to_string().contains("texel (0, 0)"), "{e}");
        // Non-exact channels are rounded.
        let b = encode_texels(
            "height-normal",
            &[0.3, 1.0],
            2,
            &[false, true],
            wgpu::TextureFormat::Rgba8Unorm,
            1,
        )
        .unwrap();
        assert_eq!(b, [77, 255]);
    }

    #[test]
    fn unorm16_falls_back_to_f32_not_f16() {
        assert_eq!(
            texture_format(Encoding::Unorm16, 4, false),
            wgpu::TextureFormat::Rgba32Float
        );
        assert_eq!(
            texture_format(Encoding::Unorm16, 4, true),
            wgpu::TextureFormat::Rgba16Unorm
        );
        assert_eq!(
            texture_format(Encoding::Unorm16, 1, false),
            wgpu::TextureFormat::R32Float
        );
        assert_eq!(
            texture_format(Encoding::F16, 4, false),
            wgpu::TextureFormat::Rgba16Float
        );
    }
}
