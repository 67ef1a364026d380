//! Bundles as Bevy assets: [`SafezoneBundle`] and its [`SafezoneBundleLoader`].
//!
//! A bundle is loaded from its directory (`bricks.safezone`, by the
//! `safezone` extension) or from its manifest (`bricks/manifest.json`, with
//! the type named: `asset_server.load::<SafezoneBundle>(…)`). The loader reads
//! the manifest and every map through Bevy's asset reader (bytes, never file
//! paths: any asset source works, and each file becomes a load dependency, so
//! a bundle rebuilt in place reloads with Bevy's file watcher), then hands them
//! to mapgen's reader ([`mapgen::read_bundle_from`] over a
//! [`MemorySource`]) — the same checks as `mapgen info` (sizes, SHA-256,
//! decoded sizes and channels, zone ordering, cone map sample), errors naming
//! the file.
//!
//! The maps become [`Image`]s in linear formats (never `*Srgb`) with their
//! mip chains when the bundle has them, as labeled sub-assets (`#height`,
//! `#dilation`, `#erosion`, `#maxmip`, `#cone`):
//!
//! | map | format | texel |
//! |---|---|---|
//! | height-normal | `Rgba8Unorm` (unorm8 bundles) or `Rgba32Float` | `((n + 1)/2, h)`, `n` in (s, t, up) axes |
//! | dilation, erosion | `Rgba8Unorm` or `Rgba32Float` | one channel per δ |
//! | maxmip | `R8Unorm` or `R32Float`, padded to a power of two, one level per pyramid level | cell maximum |
//! | cone | `R8Unorm` or `R32Float` | stored `√c` |
//!
//! Unorm8 values decode exactly (`v/255`); every other encoding (unorm16,
//! f16, f32) is uploaded as f32, which holds each decoded value exactly and
//! needs no device feature. The shaders read them with `textureLoad` only.
//!
//! **Bevy's own parallax inputs** come with every bundle too, derived from
//! the height-normal map at load time (no extra files), so the same asset
//! works with an unmodified `StandardMaterial` as a fallback
//! ([`SafezoneBundle::stock_parallax_material`]):
//!
//! | sub-asset | format | texel |
//! |---|---|---|
//! | `#parallax_depth` | `R8Unorm` (unorm8 bundles) or `R16Float` (filterable, as Bevy's sampler needs) | `1 − h`: white = deepest, linear |
//! | `#parallax_normal` | `Rgba8Unorm` (linear) | `((n_s + 1)/2, (1 − n_t)/2, (n_up + 1)/2, 1)` |
//!
//! The normal map is in Bevy's convention (glTF's, "OpenGL"): Bevy negates
//! mikktspace's bitangent sign, so its tangent-space Y points along
//! decreasing v — up the image — while the bundle's `t` axis runs down the
//! rows (increasing v); hence `−n_t`. Both carry the bundle's mip chain.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use bevy::asset::io::Reader;
use bevy::asset::{Asset, AssetLoader, AssetPath, Handle, LoadContext, RenderAssetUsages};
use bevy::image::Image;
use bevy::reflect::TypePath;
use bevy::render::render_resource::{
    Extent3d, TextureDataOrder, TextureDimension, TextureFormat, TextureUsages,
};
use mapgen::manifest::{Manifest, MANIFEST_FILE};
use mapgen::{read_bundle_from, read_bytes_needed, read_manifest_from, MemorySource, ReadLimits};
use mapgen::{Border, Encoding, MapKind};
use serde::{Deserialize, Serialize};

/// A loaded bundle: what the material needs from it (its maps as images and
/// the surface's scalars) and the manifest.
#[derive(Asset, TypePath, Debug, Clone)]
pub struct SafezoneBundle {
    /// The verified manifest.
    pub manifest: Manifest,
    /// The manifest as the asset source names it (what errors name).
    pub label: String,
    /// Texels per row of level 0.
    pub width: u32,
    /// Rows of level 0.
    pub height: u32,
    /// Border mode (the material's `BORDER_WRAP`).
    pub border: Border,
    /// Displacement depth relative to the quad width.
    pub depth: f32,
    /// The height-normal map (`#height`).
    pub height_map: Handle<Image>,
    /// The dilation map and its channels' δ (`#dilation`).
    pub dilation: Option<ZoneImage>,
    /// The erosion map and its channels' δ (`#erosion`).
    pub erosion: Option<ZoneImage>,
    /// The maximum pyramid (`#maxmip`).
    pub maxmip: Option<Handle<Image>>,
    /// The cone map (`#cone`).
    pub cone: Option<Handle<Image>>,
    /// Mip levels of the height and zone images (1 without mips).
    pub levels: u32,
    /// Bevy's parallax depth map, `1 − h` (`#parallax_depth`, module docs).
    pub parallax_depth: Handle<Image>,
    /// The normal map in Bevy's tangent-space convention (`#parallax_normal`).
    pub parallax_normal: Handle<Image>,
}

impl SafezoneBundle {
    /// `base` turned into Bevy's own parallax-mapped material over this
    /// bundle — the fallback that needs no safezone shader: `depth_map`
    /// (`#parallax_depth`), `normal_map_texture` (`#parallax_normal`; the
    /// mesh needs tangents, `Mesh::generate_tangents`),
    /// `parallax_depth_scale` = the bundle's depth (both in uv units of a
    /// mesh whose uv spans it once), `method` and 16 layers (Bevy's default).
    pub fn stock_parallax_material(
        &self,
        base: bevy::pbr::StandardMaterial,
        method: bevy::pbr::ParallaxMappingMethod,
    ) -> bevy::pbr::StandardMaterial {
        bevy::pbr::StandardMaterial {
            depth_map: Some(self.parallax_depth.clone()),
            normal_map_texture: Some(self.parallax_normal.clone()),
            parallax_depth_scale: self.depth,
            parallax_mapping_method: method,
            max_parallax_layer_count: 16.0,
            ..base
        }
    }
}

/// A zone map's image and the box half-widths δ of its channels (f32, as the
/// marchers use them; 1 to 4).
#[derive(Debug, Clone)]
pub struct ZoneImage {
    /// The image (one channel per δ, RGBA).
    pub image: Handle<Image>,
    /// δ of each channel, a fraction of the texture size.
    pub deltas: Vec<f32>,
}

/// Settings of a bundle load (a `.meta` file may set them).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct SafezoneLoaderSettings {
    /// Most bytes the read may hold at once ([`ReadLimits::max_bytes`],
    /// default 4 GiB as `mapgen info`); checked from the manifest before any
    /// map is read.
    pub max_bytes: u64,
    /// Check the cone map at every texel (`mapgen info --full`).
    pub full: bool,
}

impl Default for SafezoneLoaderSettings {
    fn default() -> Self {
        let d = ReadLimits::default();
        SafezoneLoaderSettings {
            max_bytes: d.max_bytes,
            full: d.full,
        }
    }
}

/// Why a bundle did not load. Every message names the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SafezoneLoadError {
    /// A file could not be read through the asset reader.
    #[error("{path}: cannot read: {source}")]
    Read {
        /// The file, as the asset source names it.
        path: String,
        /// Bevy's reader error (boxed: it is large).
        #[source]
        source: Box<bevy::asset::ReadAssetBytesError>,
    },
    /// The entry could not be read.
    #[error("{path}: cannot read: {source}")]
    Io {
        /// The file, as the asset source names it.
        path: String,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// mapgen refused the bundle (its message names the file).
    #[error("{0}")]
    Bundle(#[from] mapgen::MapgenError),
    /// The bundle reads but cannot be shown (e.g. no height-normal map).
    #[error("{path}: {why}")]
    Unusable {
        /// The file (the manifest).
        path: String,
        /// What is missing.
        why: String,
    },
}

/// Loads [`SafezoneBundle`]s (module docs).
#[derive(Debug, Default, Clone, Copy, TypePath)]
pub struct SafezoneBundleLoader;

/// The extension of a bundle directory.
pub const BUNDLE_EXTENSION: &str = "safezone";

/// Where the bundle's files are, in asset-path terms, and whether the entry
/// itself is the manifest.
fn bundle_dir(path: &Path) -> (PathBuf, bool) {
    if path.file_name().and_then(|n| n.to_str()) == Some(MANIFEST_FILE) {
        (
            path.parent().map(Path::to_path_buf).unwrap_or_default(),
            true,
        )
    } else {
        (path.to_path_buf(), false)
    }
}

impl AssetLoader for SafezoneBundleLoader {
    type Asset = SafezoneBundle;
    type Settings = SafezoneLoaderSettings;
    type Error = SafezoneLoadError;

    async fn load(
        &self,
        reader: &mut dyn Reader,
        settings: &SafezoneLoaderSettings,
        load_context: &mut LoadContext<'_>,
    ) -> Result<SafezoneBundle, SafezoneLoadError> {
        let asset_path = load_context.path().clone_owned();
        let (dir, entry_is_manifest) = bundle_dir(asset_path.path());
        let shown = |name: &str| {
            let p = dir.join(name);
            match asset_path.source().as_str() {
                Some(s) => format!("{s}://{}", p.display()),
                None => p.display().to_string(),
            }
        };
        let manifest_bytes = if entry_is_manifest {
            let mut b = Vec::new();
            reader
                .read_to_end(&mut b)
                .await
                .map_err(|source| SafezoneLoadError::Io {
                    path: shown(MANIFEST_FILE),
                    source,
                })?;
            b
        } else {
            let p = AssetPath::from_path_buf(dir.join(MANIFEST_FILE))
                .with_source(asset_path.source().clone_owned());
            load_context
                .read_asset_bytes(p)
                .await
                .map_err(|source| SafezoneLoadError::Read {
                    path: shown(MANIFEST_FILE),
                    source: Box::new(source),
                })?
        };
        let label = PathBuf::from(shown(""));
        let label = PathBuf::from(label.to_string_lossy().trim_end_matches('/'));
        let mut src = MemorySource {
            label,
            files: BTreeMap::from([(MANIFEST_FILE.to_string(), manifest_bytes)]),
        };
        let manifest = read_manifest_from(&src)?;
        let mut limits = ReadLimits::default();
        limits.max_bytes = settings.max_bytes;
        limits.full = settings.full;
        // The budget before any map is read (read_bundle_from checks it again).
        let need = read_bytes_needed(&manifest);
        if need > limits.max_bytes {
            return Err(SafezoneLoadError::Unusable {
                path: shown(MANIFEST_FILE),
                why: format!(
                    "reading this bundle needs about {need} bytes, more than the loader's max_bytes ({})",
                    limits.max_bytes
                ),
            });
        }
        let mut names: Vec<&str> = Vec::new();
        for e in &manifest.maps {
            names.push(&e.file);
            for l in &e.levels {
                names.push(&l.file);
            }
        }
        names.sort_unstable();
        names.dedup();
        for name in names {
            // mapgen refuses names that are not plain file names when it
            // parses the manifest, so this stays inside the bundle.
            let p = AssetPath::from_path_buf(dir.join(name))
                .with_source(asset_path.source().clone_owned());
            let bytes = load_context.read_asset_bytes(p).await.map_err(|source| {
                SafezoneLoadError::Read {
                    path: shown(name),
                    source: Box::new(source),
                }
            })?;
            src.files.insert(name.to_string(), bytes);
        }
        let bundle = read_bundle_from(&src, &limits)?;
        make_asset(bundle, &shown(MANIFEST_FILE), load_context)
    }

    fn extensions(&self) -> &[&str] {
        &[BUNDLE_EXTENSION]
    }
}

/// The encoding the manifest gives map `kind` (unorm16 where absent).
fn encoding_of(m: &Manifest, kind: MapKind) -> Encoding {
    m.maps
        .iter()
        .find(|e| e.kind == kind)
        .map(|e| e.encoding)
        .unwrap_or(Encoding::Unorm16)
}

/// The image format for `channels` (1 or 4) values of `enc` (module docs).
pub fn map_format(enc: Encoding, channels: u32) -> TextureFormat {
    match (enc, channels > 1) {
        (Encoding::Unorm8, false) => TextureFormat::R8Unorm,
        (Encoding::Unorm8, true) => TextureFormat::Rgba8Unorm,
        (_, false) => TextureFormat::R32Float,
        (_, true) => TextureFormat::Rgba32Float,
    }
}

/// Appends `values` in `format` (one of [`map_format`]'s).
fn push_texels(out: &mut Vec<u8>, values: impl Iterator<Item = f32>, format: TextureFormat) {
    match format {
        TextureFormat::R8Unorm | TextureFormat::Rgba8Unorm => {
            out.extend(values.map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8))
        }
        _ => {
            for v in values {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
    }
}

/// The IEEE binary16 nearest to `x` (ties to even; overflow to infinity),
/// for the parallax depth map's `R16Float` texels.
fn f16_bits(x: f32) -> u16 {
    let b = x.to_bits();
    let sign = ((b >> 16) & 0x8000) as u16;
    let exp = ((b >> 23) & 0xff) as i32;
    let man = b & 0x7f_ffff;
    if exp == 0xff {
        return sign | 0x7c00 | if man != 0 { 0x200 } else { 0 };
    }
    let e = exp - 127 + 15;
    if e >= 0x1f {
        return sign | 0x7c00;
    }
    // Round the dropped bits `rem` of `kept` to nearest, ties to even; a
    // carry into the exponent is the right result.
    let round = |kept: u32, rem: u32, halfway: u32| {
        kept + u32::from(rem > halfway || (rem == halfway && kept & 1 == 1))
    };
    if e <= 0 {
        if e < -10 {
            return sign;
        }
        let m = man | 0x80_0000;
        let shift = (14 - e) as u32;
        return sign | round(m >> shift, m & ((1 << shift) - 1), 1 << (shift - 1)) as u16;
    }
    sign | round(((e as u32) << 10) | (man >> 13), man & 0x1fff, 0x1000) as u16
}

/// An image of `levels` (sizes and row-major data, level 0 first).
fn image(format: TextureFormat, levels: Vec<(u32, u32, Vec<u8>)>, label: &'static str) -> Image {
    let (w, h) = (levels[0].0, levels[0].1);
    let mut img = Image::new_uninit(
        Extent3d {
            width: w,
            height: h,
            depth_or_array_layers: 1,
        },
        TextureDimension::D2,
        format,
        RenderAssetUsages::default(),
    );
    img.texture_descriptor.label = Some(label);
    img.texture_descriptor.mip_level_count = levels.len() as u32;
    img.texture_descriptor.usage = TextureUsages::TEXTURE_BINDING | TextureUsages::COPY_DST;
    img.data_order = TextureDataOrder::LayerMajor;
    img.data = Some(levels.into_iter().flat_map(|l| l.2).collect());
    img
}

fn make_asset(
    mut b: mapgen::Bundle,
    manifest_path: &str,
    cx: &mut LoadContext<'_>,
) -> Result<SafezoneBundle, SafezoneLoadError> {
    let (w, h) = (b.maps.width as u32, b.maps.height as u32);
    // Level 0 then the mips, each with its own size.
    let mut all: Vec<&mapgen::Maps> = Vec::new();
    let maps0 = mapgen::Maps {
        width: b.maps.width,
        height: b.maps.height,
        border: b.maps.border,
        depth: b.maps.depth,
        normal_convention: b.maps.normal_convention,
        heights: b.maps.heights.take(),
        normals: b.maps.normals.take(),
        dilation: b.maps.dilation.take(),
        erosion: b.maps.erosion.take(),
        mips: Vec::new(),
        maxmip: None,
        cone: None,
    };
    all.push(&maps0);
    all.extend(b.maps.mips.iter());
    let levels = all.len() as u32;
    let m = &b.manifest;

    let unusable = |why: &str| SafezoneLoadError::Unusable {
        path: manifest_path.to_string(),
        why: why.to_string(),
    };
    // Height-normal: ((n + 1)/2, h).
    let fmt = map_format(encoding_of(m, MapKind::HeightNormal), 4);
    let mut hl = Vec::new();
    for l in &all {
        let (Some(hs), Some(ns)) = (&l.heights, &l.normals) else {
            return Err(unusable(
                "the bundle has no height-normal map (the material marches its heights)",
            ));
        };
        let mut d = Vec::new();
        push_texels(
            &mut d,
            hs.iter().zip(ns).flat_map(|(&h, n)| {
                [
                    (n[0] + 1.0) * 0.5,
                    (n[1] + 1.0) * 0.5,
                    (n[2] + 1.0) * 0.5,
                    h,
                ]
            }),
            fmt,
        );
        hl.push((l.width as u32, l.height as u32, d));
    }
    let height_map = cx.add_labeled_asset("height".to_string(), image(fmt, hl, "safezone height"));

    // Bevy's parallax inputs (module docs): 1 − h, and the normals with t
    // negated, per level.
    let unorm8 = encoding_of(m, MapKind::HeightNormal) == Encoding::Unorm8;
    let (mut dl, mut nl) = (Vec::new(), Vec::new());
    for l in &all {
        let (Some(hs), Some(ns)) = (&l.heights, &l.normals) else {
            continue;
        };
        let mut d = Vec::new();
        if unorm8 {
            push_texels(&mut d, hs.iter().map(|&h| 1.0 - h), TextureFormat::R8Unorm);
        } else {
            for &h in hs {
                d.extend_from_slice(&f16_bits(1.0 - h).to_le_bytes());
            }
        }
        dl.push((l.width as u32, l.height as u32, d));
        let mut n = Vec::new();
        push_texels(
            &mut n,
            ns.iter().flat_map(|v| {
                let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
                    .sqrt()
                    .max(f32::MIN_POSITIVE);
                let u = [v[0] / len, -v[1] / len, v[2] / len];
                [
                    (u[0] + 1.0) * 0.5,
                    (u[1] + 1.0) * 0.5,
                    (u[2] + 1.0) * 0.5,
                    1.0,
                ]
            }),
            TextureFormat::Rgba8Unorm,
        );
        nl.push((l.width as u32, l.height as u32, n));
    }
    let depth_fmt = if unorm8 {
        TextureFormat::R8Unorm
    } else {
        TextureFormat::R16Float
    };
    let parallax_depth = cx.add_labeled_asset(
        "parallax_depth".to_string(),
        image(depth_fmt, dl, "safezone parallax depth"),
    );
    let parallax_normal = cx.add_labeled_asset(
        "parallax_normal".to_string(),
        image(TextureFormat::Rgba8Unorm, nl, "safezone parallax normal"),
    );

    let mut zone =
        |kind: MapKind, label: &'static str, get: fn(&mapgen::Maps) -> Option<&mapgen::ZoneMap>| {
            let z0 = get(all[0])?;
            let fmt = map_format(encoding_of(m, kind), 4);
            let mut ls = Vec::new();
            for l in &all {
                let z = get(l)?;
                let mut d = Vec::new();
                push_texels(&mut d, z.texels.iter().flatten().copied(), fmt);
                ls.push((z.width as u32, z.height as u32, d));
            }
            let image = cx.add_labeled_asset(label.to_string(), image(fmt, ls, label));
            Some(ZoneImage {
                image,
                deltas: z0.deltas.clone(),
            })
        };
    let dilation = zone(MapKind::Dilation, "dilation", |l| l.dilation.as_ref());
    let erosion = zone(MapKind::Erosion, "erosion", |l| l.erosion.as_ref());

    // The maximum pyramid padded to powers of two (as view's upload_maxmip):
    // level k of the texture is level k of the pyramid, zeros outside.
    let maxmip = b.maps.maxmip.as_ref().map(|mm| {
        let fmt = map_format(encoding_of(m, MapKind::HeightNormal), 1);
        let (pw, ph) = (
            mm.levels[0].width.next_power_of_two(),
            mm.levels[0].height.next_power_of_two(),
        );
        let n = (pw.max(ph).trailing_zeros() + 1) as usize;
        let mut ls = Vec::new();
        for k in 0..n {
            let (lw, lh) = ((pw >> k).max(1), (ph >> k).max(1));
            let mut v = vec![0.0f32; lw * lh];
            if let Some(l) = mm.levels.get(k) {
                for r in 0..l.height.min(lh) {
                    let c = l.width.min(lw);
                    v[r * lw..r * lw + c].copy_from_slice(&l.values[r * l.width..r * l.width + c]);
                }
            }
            let mut d = Vec::new();
            push_texels(&mut d, v.into_iter(), fmt);
            ls.push((lw as u32, lh as u32, d));
        }
        cx.add_labeled_asset("maxmip".to_string(), image(fmt, ls, "safezone maxmip"))
    });
    let cone = b.maps.cone.as_ref().map(|c| {
        let fmt = map_format(encoding_of(m, MapKind::Cone), 1);
        let mut d = Vec::new();
        push_texels(&mut d, c.roots.iter().copied(), fmt);
        cx.add_labeled_asset(
            "cone".to_string(),
            image(
                fmt,
                vec![(c.width as u32, c.height as u32, d)],
                "safezone cone",
            ),
        )
    });
    Ok(SafezoneBundle {
        manifest: b.manifest.clone(),
        label: manifest_path.to_string(),
        width: w,
        height: h,
        border: b.maps.border,
        depth: b.maps.depth,
        height_map,
        dilation,
        erosion,
        maxmip,
        cone,
        levels,
        parallax_depth,
        parallax_normal,
    })
}

#[cfg(test)]
mod tests {
    use super::f16_bits;

    /// Against binary16's definition: every f16 value (finite, positive)
    /// converts to itself, and a value between two neighbours goes to the
    /// nearer one (the even one on a tie).
    #[test]
    fn f16_conversion_rounds_to_nearest_even() {
        let decode = |h: u16| -> f64 {
            let (e, m) = ((h >> 10) & 0x1f, f64::from(h & 0x3ff));
            if e == 0 {
                m * 2f64.powi(-24)
            } else {
                (1.0 + m / 1024.0) * 2f64.powi(i32::from(e) - 15)
            }
        };
        for h in 0u16..0x7c00 {
            let v = decode(h);
            assert_eq!(f16_bits(v as f32), h, "{h:#x}");
            if h + 1 < 0x7c00 {
                let (lo, hi) = (v, decode(h + 1));
                let mid = (lo + hi) / 2.0;
                let want_tie = if h % 2 == 0 { h } else { h + 1 };
                assert_eq!(f16_bits(mid as f32), want_tie, "tie {h:#x}");
                let q = lo + (hi - lo) * 0.25;
                assert_eq!(f16_bits(q as f32), h, "quarter {h:#x}");
            }
        }
        assert_eq!(f16_bits(65520.0), 0x7c00);
        assert_eq!(f16_bits(1.0), 0x3c00);
        assert_eq!(f16_bits(0.0), 0);
    }
}
