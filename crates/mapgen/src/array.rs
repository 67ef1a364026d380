//! Heights from in-memory sample arrays with the value mapping of a file input
//! (the entry point of the Python package `safezone`).
//!
//! [`heightfield_from_array`] turns a `width × height` single-channel array of
//! u8, u16, f16, f32 or f64 samples into a [`Heightfield`] exactly as
//! [`Heightfield::from_file`] maps a gray image of the same samples: integers
//! are unorm (`v/max`), floats are normalized to their finite `[min, max]` or
//! [`DecodeOptions::range`], NaN/±∞ are refused unless [`DecodeOptions::fill`]
//! replaces them, [`DecodeOptions::invert`] gives `1 − normalized`. u8, u16,
//! f16 and f32 go through the very code a decoded file goes through; f64 (no
//! supported file holds it) through a copy of its float branch, checked
//! against the f32 path in the tests below. The result has no provenance
//! ([`Heightfield::source`] is `None`), so a bundle written from it has no
//! `source` in its manifest; its maps are those of the file's bundle.

use std::path::Path;

use half::f16;
use rayon::prelude::*;

use crate::decode::{heights_from_raw, Container, RawChannel, RawImage};
use crate::error::{MapgenError, Result};
use crate::quantize::Samples;
use crate::{DecodeOptions, Fill, Heightfield, BUILD_BYTES_PER_PIXEL};

/// One channel of samples, row-major, as [`heightfield_from_array`] takes it.
#[derive(Debug, Clone, PartialEq)]
pub enum ArraySamples {
    /// 8-bit unsigned integers (unorm: `v/255`).
    U8(Vec<u8>),
    /// 16-bit unsigned integers (unorm: `v/65535`).
    U16(Vec<u16>),
    /// IEEE half floats.
    F16(Vec<f16>),
    /// IEEE single floats.
    F32(Vec<f32>),
    /// IEEE double floats.
    F64(Vec<f64>),
}

impl ArraySamples {
    /// Number of samples.
    pub fn len(&self) -> usize {
        match self {
            ArraySamples::U8(v) => v.len(),
            ArraySamples::U16(v) => v.len(),
            ArraySamples::F16(v) => v.len(),
            ArraySamples::F32(v) => v.len(),
            ArraySamples::F64(v) => v.len(),
        }
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Bytes per sample.
    pub fn sample_bytes(&self) -> u64 {
        match self {
            ArraySamples::U8(_) => 1,
            ArraySamples::U16(_) | ArraySamples::F16(_) => 2,
            ArraySamples::F32(_) => 4,
            ArraySamples::F64(_) => 8,
        }
    }
}

/// The name errors about an array input carry in place of a file name.
pub const ARRAY_NAME: &str = "array";

/// Heights of a `width × height` array of samples under `opts` (value mapping,
/// non-finite fill, inversion, and the `max_pixels`/`max_bytes` limits counted
/// as for a file of those samples); `opts.channel` must be `None` (an array
/// is one channel). Errors name the input `array`.
pub fn heightfield_from_array(
    width: usize,
    height: usize,
    samples: ArraySamples,
    opts: &DecodeOptions,
) -> Result<Heightfield> {
    let path = Path::new(ARRAY_NAME);
    if width == 0 || height == 0 {
        return Err(MapgenError::bad_data(
            path,
            format!("image is empty ({width}x{height})"),
        ));
    }
    if width.checked_mul(height) != Some(samples.len()) {
        return Err(MapgenError::bad_params_for(
            path,
            format!(
                "a {width}x{height} array needs {} samples, got {}",
                width.saturating_mul(height),
                samples.len()
            ),
        ));
    }
    if opts.channel.is_some() {
        return Err(MapgenError::bad_params_for(
            path,
            "channel selection applies to image files only; pass one 2-D channel of the array",
        ));
    }
    if opts.max_pixels == 0 || opts.max_bytes == 0 {
        return Err(MapgenError::bad_params(
            "`max_pixels` and `max_bytes` must be positive",
        ));
    }
    let px = (width as u64).saturating_mul(height as u64);
    if px > opts.max_pixels {
        return Err(MapgenError::limits(
            path,
            format!(
                "{width}x{height} = {px} pixels exceeds the limit of {} (raise `max_pixels`)",
                opts.max_pixels
            ),
        ));
    }
    let per_pixel = samples.sample_bytes() + BUILD_BYTES_PER_PIXEL;
    let need = px.saturating_mul(per_pixel);
    if need > opts.max_bytes {
        return Err(MapgenError::limits(
            path,
            format!(
                "{width}x{height} at {} bytes per sample plus about {BUILD_BYTES_PER_PIXEL} for the build needs {} MiB, over the budget of {} MiB (raise `max_bytes`)",
                samples.sample_bytes(),
                need >> 20,
                opts.max_bytes >> 20
            ),
        ));
    }
    let samples = match samples {
        ArraySamples::U8(v) => Samples::U8(v),
        ArraySamples::U16(v) => Samples::U16(v),
        ArraySamples::F16(v) => Samples::F16(v),
        ArraySamples::F32(v) => Samples::F32(v),
        ArraySamples::F64(v) => return heights_from_f64(width, height, v, opts),
    };
    let raw = RawImage {
        width,
        height,
        channels: vec![RawChannel {
            name: "gray".to_string(),
            samples,
        }],
        container: Container::Tiff,
    };
    let mut hf = heights_from_raw(path, raw, opts, String::new())?;
    hf.source = None;
    Ok(hf)
}

/// The float branch of `decode::heights_from_raw` on f64 values (same checks,
/// messages and arithmetic: the f32 path widens to f64 first).
fn heights_from_f64(
    width: usize,
    height: usize,
    mut vals: Vec<f64>,
    opts: &DecodeOptions,
) -> Result<Heightfield> {
    let path = Path::new(ARRAY_NAME);
    let nonfinite = vals.iter().filter(|v| !v.is_finite()).count();
    let (mut min, mut max) = (f64::INFINITY, f64::NEG_INFINITY);
    for &v in vals.iter().filter(|v| v.is_finite()) {
        min = min.min(v);
        max = max.max(v);
    }
    if nonfinite > 0 {
        let first = vals.iter().position(|v| !v.is_finite()).unwrap();
        let Some(fill) = opts.fill else {
            return Err(MapgenError::bad_data(
                path,
                format!(
                    "{nonfinite} non-finite samples (first {} at column {}, row {}); use `fill_nonfinite` min|max|VALUE",
                    vals[first],
                    first % width,
                    first / width
                ),
            ));
        };
        let value = match fill {
            Fill::Min => min,
            Fill::Max => max,
            Fill::Value(v) => v,
        };
        if !value.is_finite() {
            return Err(MapgenError::bad_data(
                path,
                "no finite samples to take `fill_nonfinite` min|max from",
            ));
        }
        vals.par_iter_mut()
            .filter(|v| !v.is_finite())
            .for_each(|v| *v = value);
        min = min.min(value);
        max = max.max(value);
    }
    let (lo, hi) = match opts.range {
        Some((lo, hi)) => {
            if !(lo.is_finite() && hi.is_finite() && lo < hi && (hi - lo).is_finite()) {
                return Err(MapgenError::bad_params_for(
                    path,
                    format!("`range` {lo:?}:{hi:?} needs finite LO < HI with a finite HI − LO"),
                ));
            }
            if let Some(i) = vals.iter().position(|&v| v < lo || v > hi) {
                return Err(MapgenError::bad_data(
                    path,
                    format!(
                        "sample {} at column {}, row {} lies outside `range` {lo}:{hi} (data spans {min}..{max})",
                        vals[i],
                        i % width,
                        i / width
                    ),
                ));
            }
            (lo, hi)
        }
        None => (min, max),
    };
    let span = hi - lo;
    let invert = opts.invert;
    let heights: Vec<f32> = vals
        .par_iter()
        .map(|&v| {
            let n = if span > 0.0 { (v - lo) / span } else { 0.0 };
            let h = if invert { 1.0 - n } else { n };
            (h + 0.0) as f32
        })
        .collect();
    Ok(Heightfield {
        width,
        height,
        heights,
        source: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn opts() -> DecodeOptions {
        DecodeOptions::default()
    }

    fn bits(hf: &Heightfield) -> Vec<u32> {
        hf.heights().iter().map(|h| h.to_bits()).collect()
    }

    /// f32 samples with NaN, ±∞, negative and huge values: every float option
    /// maps the f64 copy of them exactly as the shared f32 path does.
    #[test]
    fn f64_path_equals_f32_path() {
        let v32: Vec<f32> = vec![
            -3.5,
            0.0,
            f32::NAN,
            7.25,
            1e-30,
            f32::INFINITY,
            2.0,
            -0.0,
            1.0e6,
            f32::NEG_INFINITY,
            0.1,
            5.0,
        ];
        let v64: Vec<f64> = v32.iter().map(|&x| x as f64).collect();
        let mut cases = Vec::new();
        for fill in [
            None,
            Some(Fill::Min),
            Some(Fill::Max),
            Some(Fill::Value(3.0)),
        ] {
            for range in [
                None,
                Some((-4.0, 1.0e6)),
                Some((0.0, 1.0)),
                Some((1.0, 0.0)),
            ] {
                for invert in [false, true] {
                    let mut o = opts();
                    o.fill = fill;
                    o.range = range;
                    o.invert = invert;
                    cases.push(o);
                }
            }
        }
        let mut oks = 0;
        for o in &cases {
            let a = heightfield_from_array(4, 3, ArraySamples::F32(v32.clone()), o);
            let b = heightfield_from_array(4, 3, ArraySamples::F64(v64.clone()), o);
            match (a, b) {
                (Ok(a), Ok(b)) => {
                    oks += 1;
                    assert_eq!(bits(&a), bits(&b), "{o:?}");
                    assert!(a.source().is_none() && b.source().is_none());
                }
                (Err(a), Err(b)) => assert_eq!(a.to_string(), b.to_string(), "{o:?}"),
                (a, b) => panic!("{o:?}: f32 {a:?} but f64 {b:?}"),
            }
        }
        // Fills with an admissible range, and the fill-free failures, both seen.
        assert!(oks >= 6 && oks < cases.len(), "{oks} of {}", cases.len());
    }

    #[test]
    fn integers_are_unorm_and_inverted() {
        let mut o = opts();
        let hf = heightfield_from_array(2, 1, ArraySamples::U16(vec![0, 65535]), &o).unwrap();
        assert_eq!(hf.heights(), &[0.0, 1.0]);
        o.invert = true;
        let hf = heightfield_from_array(3, 1, ArraySamples::U8(vec![0, 51, 255]), &o).unwrap();
        assert_eq!(hf.heights(), &[1.0, (1.0 - 51.0 / 255.0) as f32, 0.0]);
        o.range = Some((0.0, 1.0));
        let e = heightfield_from_array(1, 1, ArraySamples::U8(vec![3]), &o).unwrap_err();
        assert!(e.to_string().contains("float samples only"), "{e}");
    }

    #[test]
    fn refusals() {
        let o = opts();
        let e = heightfield_from_array(0, 3, ArraySamples::F32(vec![]), &o).unwrap_err();
        assert_eq!(e.to_string(), "array: image is empty (0x3)");
        let e = heightfield_from_array(2, 2, ArraySamples::F32(vec![0.0; 3]), &o).unwrap_err();
        assert!(e.to_string().contains("needs 4 samples, got 3"), "{e}");
        let e =
            heightfield_from_array(2, 1, ArraySamples::F64(vec![f64::NAN, 1.0]), &o).unwrap_err();
        assert!(
            e.to_string().starts_with("array: 1 non-finite samples"),
            "{e}"
        );
        let mut small = opts();
        small.max_pixels = 3;
        let e = heightfield_from_array(2, 2, ArraySamples::U8(vec![0; 4]), &small).unwrap_err();
        assert!(matches!(e, MapgenError::Limits { .. }), "{e}");
        let mut small = opts();
        small.max_bytes = 4 * 41 - 1;
        let e = heightfield_from_array(2, 2, ArraySamples::U8(vec![0; 4]), &small).unwrap_err();
        assert!(matches!(e, MapgenError::Limits { .. }), "{e}");
        small.max_bytes = 4 * 41;
        assert!(heightfield_from_array(2, 2, ArraySamples::U8(vec![0; 4]), &small).is_ok());
        let mut ch = opts();
        ch.channel = Some("r".into());
        assert!(heightfield_from_array(1, 1, ArraySamples::U8(vec![0]), &ch).is_err());
    }
}
