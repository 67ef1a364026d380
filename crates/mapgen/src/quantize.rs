//! Sample encodings and directed rounding (docs/design.md §3).
//!
//! Heights are stored with round-to-nearest; zone maps are stored with rounding
//! *directed* so that the bound survives quantization: dilation rounds up
//! (`decode(encode_up(x)) >= x`), erosion rounds down (`decode(encode_down(x)) <= x`).
//! Decoding is exactly what the GPU does: `v/255` and `v/65535` as f32 divisions,
//! f16 widened to f32, f32 as is.

use half::f16;
use serde::{Deserialize, Serialize};

/// How a stored map encodes one sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Encoding {
    /// 8-bit unsigned normalized, `v/255`.
    Unorm8,
    /// 16-bit unsigned normalized, `v/65535`.
    Unorm16,
    /// IEEE half float.
    F16,
    /// IEEE single float.
    F32,
}

impl Encoding {
    /// The manifest name.
    pub fn name(self) -> &'static str {
        match self {
            Encoding::Unorm8 => "unorm8",
            Encoding::Unorm16 => "unorm16",
            Encoding::F16 => "f16",
            Encoding::F32 => "f32",
        }
    }
}

/// Rounding direction when a value is not representable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rounding {
    /// Nearest representable value (heights, normals).
    Nearest,
    /// Smallest representable value `>= x` (dilation).
    Up,
    /// Largest representable value `<= x` (erosion).
    Down,
}

/// A stored sample type: encoding with a rounding direction, and the GPU's decode.
pub trait Sample: Copy + Send + Sync + 'static {
    /// The encoding this type stores (named in test failures).
    #[cfg(test)]
    const ENCODING: Encoding;
    /// Encodes `x` (finite; in `[0, 1]` for the unorm types, saturated otherwise).
    fn encode(x: f32, r: Rounding) -> Self;
    /// Decodes exactly as the GPU does.
    fn decode(self) -> f32;
}

/// Shared unorm quantizer: the candidate from f64 arithmetic is corrected by
/// checking the f32 decode, so the direction holds for the *decoded* value
/// (the f32 division `v/max` can land on either side of the exact quotient).
#[inline]
fn unorm_encode(x: f32, r: Rounding, max: u32, decode: impl Fn(u32) -> f32) -> u32 {
    let scaled = (x as f64) * max as f64;
    let mut v = match r {
        Rounding::Nearest => scaled.round(),
        Rounding::Up => scaled.ceil(),
        Rounding::Down => scaled.floor(),
    }
    .clamp(0.0, max as f64) as u32;
    match r {
        Rounding::Nearest => {}
        Rounding::Up => {
            while v < max && decode(v) < x {
                v += 1;
            }
            while v > 0 && decode(v - 1) >= x {
                v -= 1;
            }
        }
        Rounding::Down => {
            while v > 0 && decode(v) > x {
                v -= 1;
            }
            while v < max && decode(v + 1) <= x {
                v += 1;
            }
        }
    }
    v
}

impl Sample for u8 {
    #[cfg(test)]
    const ENCODING: Encoding = Encoding::Unorm8;
    #[inline]
    fn encode(x: f32, r: Rounding) -> Self {
        unorm_encode(x, r, 255, |v| v as f32 / 255.0) as u8
    }
    #[inline]
    fn decode(self) -> f32 {
        self as f32 / 255.0
    }
}

impl Sample for u16 {
    #[cfg(test)]
    const ENCODING: Encoding = Encoding::Unorm16;
    #[inline]
    fn encode(x: f32, r: Rounding) -> Self {
        unorm_encode(x, r, 65535, |v| v as f32 / 65535.0) as u16
    }
    #[inline]
    fn decode(self) -> f32 {
        self as f32 / 65535.0
    }
}

/// The next f16 towards +∞ (finite inputs; saturates at the largest finite value).
fn f16_next_up(h: f16) -> f16 {
    let b = h.to_bits();
    if b == 0x8000 || b == 0 {
        return f16::from_bits(1);
    }
    if b & 0x8000 == 0 {
        if b >= 0x7bff {
            return h;
        }
        f16::from_bits(b + 1)
    } else {
        f16::from_bits(b - 1)
    }
}

/// The next f16 towards −∞ (finite inputs; saturates at the lowest finite value).
fn f16_next_down(h: f16) -> f16 {
    -f16_next_up(-h)
}

impl Sample for f16 {
    #[cfg(test)]
    const ENCODING: Encoding = Encoding::F16;
    #[inline]
    fn encode(x: f32, r: Rounding) -> Self {
        let mut h = f16::from_f32(x);
        // from_f32 overflows to ±∞ beyond ±65504; stored maps must stay finite.
        if h.is_infinite() {
            h = if x > 0.0 { f16::MAX } else { f16::MIN };
        }
        match r {
            Rounding::Nearest => h,
            Rounding::Up if h.to_f32() < x => f16_next_up(h),
            Rounding::Down if h.to_f32() > x => f16_next_down(h),
            _ => h,
        }
    }
    #[inline]
    fn decode(self) -> f32 {
        self.to_f32()
    }
}

impl Sample for f32 {
    #[cfg(test)]
    const ENCODING: Encoding = Encoding::F32;
    #[inline]
    fn encode(x: f32, _r: Rounding) -> Self {
        x
    }
    #[inline]
    fn decode(self) -> f32 {
        self
    }
}

/// Interleaved samples of an image in one of the stored types.
#[derive(Debug, Clone, PartialEq)]
pub enum Samples {
    /// unorm8.
    U8(Vec<u8>),
    /// unorm16.
    U16(Vec<u16>),
    /// f16.
    F16(Vec<f16>),
    /// f32.
    F32(Vec<f32>),
}

impl Samples {
    /// Number of samples.
    pub fn len(&self) -> usize {
        match self {
            Samples::U8(v) => v.len(),
            Samples::U16(v) => v.len(),
            Samples::F16(v) => v.len(),
            Samples::F32(v) => v.len(),
        }
    }

    /// True when there are no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The encoding of the samples.
    pub fn encoding(&self) -> Encoding {
        match self {
            Samples::U8(_) => Encoding::Unorm8,
            Samples::U16(_) => Encoding::Unorm16,
            Samples::F16(_) => Encoding::F16,
            Samples::F32(_) => Encoding::F32,
        }
    }

    /// Decodes every sample to f32 as the GPU does.
    pub fn decode_all(&self) -> Vec<f32> {
        fn d<S: Sample>(v: &[S]) -> Vec<f32> {
            v.iter().map(|s| s.decode()).collect()
        }
        match self {
            Samples::U8(v) => d(v),
            Samples::U16(v) => d(v),
            Samples::F16(v) => d(v),
            Samples::F32(v) => d(v),
        }
    }

    /// Zeroed samples of the given encoding.
    pub fn zeros(encoding: Encoding, len: usize) -> Samples {
        match encoding {
            Encoding::Unorm8 => Samples::U8(vec![0; len]),
            Encoding::Unorm16 => Samples::U16(vec![0; len]),
            Encoding::F16 => Samples::F16(vec![f16::ZERO; len]),
            Encoding::F32 => Samples::F32(vec![0.0; len]),
        }
    }
}

/// Quantizes `x` to `encoding` with rounding `r` and decodes it again.
pub fn requantize(encoding: Encoding, x: f32, r: Rounding) -> f32 {
    match encoding {
        Encoding::Unorm8 => u8::encode(x, r).decode(),
        Encoding::Unorm16 => u16::encode(x, r).decode(),
        Encoding::F16 => f16::encode(x, r).decode(),
        Encoding::F32 => x,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn check_directed<S: Sample>(x: f32) {
        let up = S::encode(x, Rounding::Up).decode();
        let down = S::encode(x, Rounding::Down).decode();
        let near = S::encode(x, Rounding::Nearest).decode();
        assert!(up >= x, "{:?} up {x} -> {up}", S::ENCODING);
        assert!(down <= x, "{:?} down {x} -> {down}", S::ENCODING);
        assert!(down <= near && near <= up);
        // Tightness: nothing representable lies strictly between down and x or x and up,
        // i.e. re-encoding the results is the identity and up/down bracket nearest.
        assert_eq!(S::encode(up, Rounding::Up).decode(), up);
        assert_eq!(S::encode(down, Rounding::Down).decode(), down);
        assert_eq!(S::encode(up, Rounding::Nearest).decode(), up);
    }

    proptest! {
        #[test]
        fn directed_rounding_holds_after_decode(x in 0.0f32..=1.0) {
            check_directed::<u8>(x);
            check_directed::<u16>(x);
            check_directed::<f16>(x);
            check_directed::<f32>(x);
        }

        #[test]
        fn representable_values_are_fixed_points(v in 0u16..=65535) {
            let x = v.decode();
            prop_assert_eq!(u16::encode(x, Rounding::Up), v);
            prop_assert_eq!(u16::encode(x, Rounding::Down), v);
            prop_assert_eq!(u16::encode(x, Rounding::Nearest), v);
            let b = (v >> 8) as u8;
            let y = b.decode();
            prop_assert_eq!(u8::encode(y, Rounding::Up), b);
            prop_assert_eq!(u8::encode(y, Rounding::Down), b);
        }

        #[test]
        fn f16_tight(x in 0.0f32..=1.0) {
            let up = f16::encode(x, Rounding::Up);
            let down = f16::encode(x, Rounding::Down);
            // consecutive or equal representations
            prop_assert!(up.to_bits() - down.to_bits() <= 1);
        }
    }

    /// Round-to-nearest would break the bound for a large share of values: this is
    /// why zone maps use directed rounding (issue 2, point 4).
    #[test]
    fn nearest_breaks_the_bound_often() {
        let n = 10_000;
        let mut below = 0;
        let mut above = 0;
        for k in 0..n {
            // values strictly between unorm8 steps
            let x = (k as f32 + 0.5) / n as f32;
            if u8::encode(x, Rounding::Nearest).decode() < x {
                below += 1;
            }
            if u8::encode(x, Rounding::Nearest).decode() > x {
                above += 1;
            }
            assert!(u8::encode(x, Rounding::Up).decode() >= x);
            assert!(u8::encode(x, Rounding::Down).decode() <= x);
        }
        assert!(below > n / 3, "nearest rounded down only {below} of {n}");
        assert!(above > n / 3, "nearest rounded up only {above} of {n}");
    }

    #[test]
    fn f16_saturates_and_steps() {
        assert_eq!(f16::encode(1e6, Rounding::Up), f16::MAX);
        assert_eq!(f16_next_up(f16::ZERO).to_bits(), 1);
        assert_eq!(f16_next_down(f16::ZERO).to_bits(), 0x8001);
        assert_eq!(
            f16_next_up(f16::from_f32(-1.0)).to_f32(),
            -(1.0 - 1.0 / 2048.0)
        );
    }
}
