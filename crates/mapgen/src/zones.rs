//! Safety-zone maps: δ parsing, window radius, dilation/erosion (docs/design.md §2–3).
//!
//! Derivation of the radius (also in docs/mapgen.md). The renderer reads a zone map
//! by nearest texel, so texel `i` must bound the bilinear surface over the boxes of
//! every `p` inside the texel: `s ∈ [i/W − δ, (i+1)/W + δ]`. A bilinear tap `k` has
//! non-zero weight at `s` iff `|s·W − 0.5 − k| < 1`, i.e. `k ∈ (s·W − 1.5, s·W + 0.5)`.
//! Over that range of `s`: `k ∈ (i − δW − 1.5, i + δW + 1.5)`, i.e. `|k − i| < δW + 1.5`;
//! for integers `|k − i| ≤ ceil(δW + 1.5) − 1 = ceil(δW + 0.5)`. Per axis:
//! `R_s = ceil(δ·W + 0.5)`, `R_t = ceil(δ·H + 0.5)`.
//!
//! The renderer holds δ as f32, which may be a hair larger than the f64 δ; the radius
//! is computed from the larger of the two so the f32 box is covered too.

use rayon::prelude::*;

use crate::error::{MapgenError, Result};
#[cfg(test)]
use crate::filter::filter_2d_rows;
use crate::filter::{filter_2d_multi, Lane, Which};
use crate::quantize::{Rounding, Sample};
use crate::Border;

/// The paper's δ set (half-widths as fractions of the texture size).
pub const DEFAULT_DELTAS: [f64; 4] = [1.0 / 32.0, 1.0 / 16.0, 1.0 / 8.0, 1.0 / 4.0];

/// Parses `1/32,1/16,0.125` (fractions or decimals, 1 to 4 values, each in (0, 1]).
pub fn parse_deltas(s: &str) -> Result<Vec<f64>> {
    let mut out = Vec::new();
    for part in s.split(',') {
        let p = part.trim();
        let v = if let Some((a, b)) = p.split_once('/') {
            let a: f64 = a
                .trim()
                .parse()
                .map_err(|_| MapgenError::bad_params(format!("invalid δ `{p}` in `deltas`")))?;
            let b: f64 = b
                .trim()
                .parse()
                .map_err(|_| MapgenError::bad_params(format!("invalid δ `{p}` in `deltas`")))?;
            a / b
        } else {
            p.parse()
                .map_err(|_| MapgenError::bad_params(format!("invalid δ `{p}` in `deltas`")))?
        };
        if !(v.is_finite() && v > 0.0 && v <= 1.0) {
            return Err(MapgenError::bad_params(format!(
                "δ `{p}` must lie in (0, 1] (a fraction of the texture size)"
            )));
        }
        out.push(v);
    }
    if out.is_empty() || out.len() > 4 {
        return Err(MapgenError::bad_params(format!(
            "`deltas` takes 1 to 4 values, got {}",
            out.len()
        )));
    }
    Ok(out)
}

/// Window half-width in texels for box half-width `delta` on an axis of `n` texels.
pub fn radius(delta: f64, n: usize) -> usize {
    let d = delta.max(delta as f32 as f64);
    let mut r = (d * n as f64 + 0.5).ceil();
    // The product may have rounded down across an integer. Check R ≥ d·n + 0.5
    // exactly: 2·d·n − (2R − 1) ≤ 0, with one rounding (fma), so its sign is exact.
    while d.mul_add(2.0 * n as f64, -(2.0 * r - 1.0)) > 0.0 {
        r += 1.0;
    }
    r as usize
}

/// δ as f32, rounded *down* when the f64 value is not representable: the zone
/// was built for the f64 δ (whose radius [`radius`] also covers the f32 rounding
/// up), so the box a marcher assumes from the f32 value must not be larger.
pub(crate) fn delta_down(d: f64) -> f32 {
    let f = d as f32;
    if f as f64 > d {
        f.next_down()
    } else {
        f
    }
}

/// A zone map (dilation or erosion) as a renderer reads it: up to four channels,
/// one per box half-width δ, each texel read whole by nearest lookup, decoded to
/// f32 exactly as the GPU decodes the stored samples.
///
/// δ is held twice: [`ZoneMap::deltas`] in f32, which is what the marchers (CPU
/// and WGSL) compute with, and [`ZoneMap::deltas_f64`], the manifest's value the
/// map was built for. The f32 value is the f64 one rounded *down* (never a larger
/// box than the map bounds); [`ZoneMap::radii`] are [`radius`] of the f64 value.
/// A map built by hand from f32 deltas ([`ZoneMap::new`] with `&[f32]`) has
/// `deltas_f64[c] == deltas[c] as f64` exactly.
#[derive(Debug, Clone, PartialEq)]
pub struct ZoneMap {
    /// Texels per row.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// δ of each channel in f32 (rounded down from [`ZoneMap::deltas_f64`]), as a
    /// fraction of the texture size: what the marchers use.
    pub deltas: Vec<f32>,
    /// δ of each channel at manifest precision.
    pub deltas_f64: Vec<f64>,
    /// Window radius `[R_s, R_t]` of each channel: [`radius`] of `deltas_f64`
    /// along the width and the height.
    pub radii: Vec<[u32; 2]>,
    /// Row-major texels, `width * height`; channels beyond `deltas.len()` are 0.
    pub texels: Vec<[f32; 4]>,
}

impl ZoneMap {
    /// A zone map from its texels, computing the f32 δ and the radii.
    ///
    /// `deltas` may be f32 or f64 (each converted exactly to f64). Errors
    /// ([`MapgenError::BadParams`]): zero width or height, not 1 to 4 channels,
    /// a δ that is not finite and positive, or `texels.len() != width * height`.
    pub fn new<D: Into<f64> + Copy>(
        width: usize,
        height: usize,
        deltas: &[D],
        texels: Vec<[f32; 4]>,
    ) -> Result<Self> {
        let deltas_f64: Vec<f64> = deltas.iter().map(|&d| d.into()).collect();
        if width == 0 || height == 0 {
            return Err(MapgenError::bad_params(format!(
                "zone map must be at least 1x1, got {width}x{height}"
            )));
        }
        if deltas_f64.is_empty() || deltas_f64.len() > 4 {
            return Err(MapgenError::bad_params(format!(
                "a zone map has 1 to 4 channels, got {}",
                deltas_f64.len()
            )));
        }
        if let Some(d) = deltas_f64.iter().find(|d| !(d.is_finite() && **d > 0.0)) {
            return Err(MapgenError::bad_params(format!(
                "zone δ {d} must be a positive finite number"
            )));
        }
        if texels.len() != width * height {
            return Err(MapgenError::bad_params(format!(
                "zone map {width}x{height} needs {} texels, got {}",
                width * height,
                texels.len()
            )));
        }
        Ok(Self::from_parts(width, height, deltas_f64, texels))
    }

    /// Unchecked: `deltas_f64` and `texels` already validated.
    pub(crate) fn from_parts(
        width: usize,
        height: usize,
        deltas_f64: Vec<f64>,
        texels: Vec<[f32; 4]>,
    ) -> Self {
        ZoneMap {
            width,
            height,
            deltas: deltas_f64.iter().map(|&d| delta_down(d)).collect(),
            radii: deltas_f64
                .iter()
                .map(|&d| [radius(d, width) as u32, radius(d, height) as u32])
                .collect(),
            deltas_f64,
            texels,
        }
    }

    /// Number of channels in use (1 to 4).
    pub fn channels(&self) -> usize {
        self.deltas.len()
    }
}

/// One zone channel: δ and its window radius per axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZoneSpec {
    /// Box half-width as a fraction of the texture size.
    pub delta: f64,
    /// Radius along s (columns).
    pub rs: usize,
    /// Radius along t (rows).
    pub rt: usize,
}

/// Specs for `deltas` on a `w × h` map.
pub fn zone_specs(deltas: &[f64], w: usize, h: usize) -> Vec<ZoneSpec> {
    deltas
        .iter()
        .map(|&d| ZoneSpec {
            delta: d,
            rs: radius(d, w),
            rt: radius(d, h),
        })
        .collect()
}

/// One output row of the dilation and of the erosion map (each optional).
#[cfg(test)]
type RowPair<'a, S> = (Option<&'a mut [S]>, Option<&'a mut [S]>);

/// Dilation (max, rounded up) and/or erosion (min, rounded down) of the stored
/// heights, interleaved with one channel per spec, in sample type `S`.
/// Only the maps asked for in `which` are computed.
#[cfg(test)]
pub fn zone_maps<S: Sample + Default>(
    heights: &[f32],
    w: usize,
    h: usize,
    border: Border,
    specs: &[ZoneSpec],
    which: Which,
    progress: &(dyn Fn() + Sync),
) -> (Option<Vec<S>>, Option<Vec<S>>) {
    let c = specs.len();
    assert!((1..=4).contains(&c));
    let mut dil = which.max.then(|| vec![S::default(); w * h * c]);
    let mut ero = which.min.then(|| vec![S::default(); w * h * c]);
    for (k, spec) in specs.iter().enumerate() {
        let mut rows: Vec<RowPair<'_, S>> = Vec::with_capacity(h);
        let mut di = dil.as_mut().map(|v| v.chunks_mut(w * c));
        let mut ei = ero.as_mut().map(|v| v.chunks_mut(w * c));
        for _ in 0..h {
            rows.push((
                di.as_mut().map(|it| it.next().unwrap()),
                ei.as_mut().map(|it| it.next().unwrap()),
            ));
        }
        filter_2d_rows(
            heights,
            w,
            h,
            spec.rs,
            spec.rt,
            border,
            which,
            &mut rows,
            |_, mx, mn, (d, e)| {
                if let (Some(mx), Some(d)) = (mx, d.as_mut()) {
                    for (i, v) in mx.iter().enumerate() {
                        d[i * c + k] = S::encode(*v, Rounding::Up);
                    }
                }
                if let (Some(mn), Some(e)) = (mn, e.as_mut()) {
                    for (i, v) in mn.iter().enumerate() {
                        e[i * c + k] = S::encode(*v, Rounding::Down);
                    }
                }
            },
        );
        progress();
    }
    (dil, ero)
}

/// Fast path of [`zone_maps`] when heights and zone maps share the encoding (always
/// the case in a bundle): decoding is strictly monotone, so the extremum of decoded
/// values is the decode of the extremum of the stored samples, and a stored sample
/// is representable, so directed rounding leaves it unchanged. Filtering the stored
/// samples (u8, u16, f16 bits as u16 — heights are ≥ +0, where f16 bit order is
/// value order — or f32) therefore gives exactly the same bytes with half the
/// memory traffic and no rounding work. `tests::stored_path_equals_reference` checks it.
pub fn zone_maps_stored<T: Lane>(
    stored: &[T],
    w: usize,
    h: usize,
    border: Border,
    specs: &[ZoneSpec],
    which: Which,
    progress: &(dyn Fn() + Sync),
) -> (Option<Vec<T>>, Option<Vec<T>>) {
    let c = specs.len();
    assert!((1..=4).contains(&c));
    let mut dil = which.max.then(|| vec![T::default(); w * h * c]);
    let mut ero = which.min.then(|| vec![T::default(); w * h * c]);
    // All δ in one call: the source strip is read once for every radius and each
    // interleaved output texel is written once (filter_2d_multi's docs).
    let radii: Vec<(usize, usize)> = specs.iter().map(|s| (s.rs, s.rt)).collect();
    filter_2d_multi(
        stored,
        w,
        h,
        &radii,
        border,
        dil.as_deref_mut(),
        ero.as_deref_mut(),
    );
    for _ in specs {
        progress();
    }
    (dil, ero)
}

/// Encodes normalized heights to `S` with round-to-nearest (the stored heights).
pub fn encode_heights<S: Sample>(heights: &[f32]) -> Vec<S> {
    heights
        .par_iter()
        .map(|&x| S::encode(x, Rounding::Nearest))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_fractions_and_decimals() {
        assert_eq!(
            parse_deltas("1/32,1/16,1/8,1/4").unwrap(),
            DEFAULT_DELTAS.to_vec()
        );
        assert_eq!(parse_deltas(" 0.5 , 1/10").unwrap(), vec![0.5, 0.1]);
        for bad in [
            "",
            "0",
            "1/0",
            "-1/4",
            "2",
            "a",
            "1/32,1/16,1/8,1/4,1/2",
            "nan",
            "1/x",
        ] {
            assert!(parse_deltas(bad).is_err(), "{bad}");
        }
    }

    use crate::quantize::Encoding;
    use half::f16;
    use proptest::prelude::*;

    fn check_stored<S: Sample + Default + PartialEq + std::fmt::Debug, T: Lane>(
        x: &[f32],
        w: usize,
        h: usize,
        b: Border,
        specs: &[ZoneSpec],
        to_lane: impl Fn(S) -> T,
        from_lane: impl Fn(T) -> S,
    ) {
        let stored: Vec<S> = encode_heights(x);
        let decoded: Vec<f32> = stored.iter().map(|s| s.decode()).collect();
        let (rd, re) = zone_maps::<S>(&decoded, w, h, b, specs, Which::BOTH, &|| {});
        let lanes: Vec<T> = stored.iter().map(|s| to_lane(*s)).collect();
        let (fd, fe) = zone_maps_stored::<T>(&lanes, w, h, b, specs, Which::BOTH, &|| {});
        let fd: Vec<S> = fd.unwrap().into_iter().map(&from_lane).collect();
        let fe: Vec<S> = fe.unwrap().into_iter().map(&from_lane).collect();
        assert_eq!(fd, rd.unwrap(), "{:?} dilation", S::ENCODING);
        assert_eq!(fe, re.unwrap(), "{:?} erosion", S::ENCODING);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn stored_path_equals_reference(w in 1usize..40, h in 1usize..40, nd in 1usize..=4, seed in any::<u64>(), wrap in any::<bool>()) {
            let mut s = seed | 1;
            let x: Vec<f32> = (0..w * h).map(|_| { s ^= s << 13; s ^= s >> 7; s ^= s << 17; (s % 100_001) as f32 / 100_000.0 }).collect();
            let b = if wrap { Border::Wrap } else { Border::Clamp };
            let deltas: Vec<f64> = (0..nd).map(|k| 0.02 + 0.15 * k as f64).collect();
            let specs = zone_specs(&deltas, w, h);
            check_stored::<u8, u8>(&x, w, h, b, &specs, |v| v, |v| v);
            check_stored::<u16, u16>(&x, w, h, b, &specs, |v| v, |v| v);
            check_stored::<f16, u16>(&x, w, h, b, &specs, |v| v.to_bits(), f16::from_bits);
            check_stored::<f32, f32>(&x, w, h, b, &specs, |v| v, |v| v);
            let _ = Encoding::F32;
        }
    }

    #[test]
    fn radius_formula() {
        assert_eq!(radius(1.0 / 32.0, 512), 17); // 16 + 0.5 -> 17
        assert_eq!(radius(1.0 / 4.0, 512), 129);
        assert_eq!(radius(1e-6, 512), 1); // sub-texel δ still needs one neighbour
        assert_eq!(radius(1.0 / 64.0, 32), 1); // δW + 0.5 = 1 exactly
                                               // 0.1 as f32 is larger than 0.1: 0.1*5 + 0.5 = 1.0 in f64 but the f32 box is wider.
        assert_eq!(radius(0.1, 5), 2);
    }

    #[test]
    fn delta_never_rounds_up() {
        for d in [0.1f64, 1.0 / 3.0, 0.03125, 0.7, 1e-5] {
            assert!(delta_down(d) as f64 <= d);
            assert!(d - (delta_down(d) as f64) < d * 1e-6);
        }
        assert_eq!(delta_down(0.1f32 as f64), 0.1f32);
    }

    #[test]
    fn zone_map_new_validates_and_computes_radii() {
        let z = ZoneMap::new(8, 4, &[0.25f32], vec![[0.0; 4]; 32]).unwrap();
        assert_eq!(z.radii, vec![[3, 2]]);
        assert_eq!(z.deltas, vec![0.25f32]);
        assert_eq!(z.deltas_f64, vec![0.25f64]);
        assert!(ZoneMap::new(8, 4, &[0.25f64], vec![[0.0; 4]; 31]).is_err());
        assert!(ZoneMap::new(8, 4, &[0.0f64], vec![[0.0; 4]; 32]).is_err());
        assert!(ZoneMap::new(8, 4, &[f64::NAN], vec![[0.0; 4]; 32]).is_err());
        assert!(ZoneMap::new(0, 4, &[0.1f64], vec![]).is_err());
        assert!(ZoneMap::new::<f64>(8, 4, &[], vec![[0.0; 4]; 32]).is_err());
    }
}
