//! Tangent-space normals from the stored heights (docs/design.md §4).
//!
//! Gradient in world units (square texels of size 1/W, world height = z·depth):
//! central differences `gx = depth·W·(h[i+1,j] − h[i−1,j])/2`, likewise `gy` along
//! rows; Sobel uses the 3×3 kernels divided by 8 (so a linear ramp gives the same
//! gradient as central differences). Neighbours resolve by the border mode.
//! Normal in (s, t, up) axes: `normalize(−gx, −gy, 1)`. Stored: `gl` flips the t
//! component (bitangent = −t, "+Y up"), `dx` stores (s, t, up) as is; always biased
//! `(n + 1)/2`.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::Border;

/// Tangent-space convention of the stored normals.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum NormalConvention {
    /// OpenGL / glTF, +Y up: stores `(−gx, +gy, 1)` normalized (the default).
    #[default]
    Gl,
    /// DirectX, +Y down: stores `(−gx, −gy, 1)` normalized.
    Dx,
}

/// Gradient operator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum NormalMethod {
    /// Central differences (the default).
    #[default]
    Central,
    /// 3×3 Sobel, divided by 8.
    Sobel,
}

impl std::str::FromStr for NormalConvention {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "gl" => Ok(NormalConvention::Gl),
            "dx" => Ok(NormalConvention::Dx),
            o => Err(format!(
                "unknown normal convention `{o}` (expected gl or dx)"
            )),
        }
    }
}

impl std::str::FromStr for NormalMethod {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "central" => Ok(NormalMethod::Central),
            "sobel" => Ok(NormalMethod::Sobel),
            o => Err(format!(
                "unknown normal method `{o}` (expected central or sobel)"
            )),
        }
    }
}

impl NormalConvention {
    /// Converts between (s, t, up) axes and the stored convention (its own inverse).
    #[inline]
    pub fn flip(self, n: [f32; 3]) -> [f32; 3] {
        match self {
            NormalConvention::Gl => [n[0], -n[1], n[2]],
            NormalConvention::Dx => n,
        }
    }

    /// The manifest name.
    pub fn name(self) -> &'static str {
        match self {
            NormalConvention::Gl => "gl",
            NormalConvention::Dx => "dx",
        }
    }
}

impl NormalMethod {
    /// The manifest name.
    pub fn name(self) -> &'static str {
        match self {
            NormalMethod::Central => "central",
            NormalMethod::Sobel => "sobel",
        }
    }
}

/// Decodes a stored (biased, convention-specific) normal to (s, t, up) axes:
/// `n = 2v − 1`, then the convention's flip. Not renormalized (quantization leaves
/// it within a few ulps of unit length; a renderer normalizes anyway).
#[inline]
pub fn stored_to_stu(conv: NormalConvention, v: [f32; 3]) -> [f32; 3] {
    conv.flip([2.0 * v[0] - 1.0, 2.0 * v[1] - 1.0, 2.0 * v[2] - 1.0])
}

/// Gradient `(gx, gy)` in world units at texel `(i, j)`, straightforward version
/// (the reference for `normals_rows`, and handy for single texels).
#[allow(clippy::too_many_arguments)]
pub fn gradient(
    h: &[f32],
    w: usize,
    ht: usize,
    border: Border,
    depth: f64,
    method: NormalMethod,
    i: usize,
    j: usize,
) -> (f64, f64) {
    let at = |di: i64, dj: i64| -> f64 {
        let x = border.resolve(i as i64 + di, w);
        let y = border.resolve(j as i64 + dj, ht);
        h[y * w + x] as f64
    };
    let k = depth * w as f64;
    match method {
        NormalMethod::Central => (
            k * (at(1, 0) - at(-1, 0)) / 2.0,
            k * (at(0, 1) - at(0, -1)) / 2.0,
        ),
        NormalMethod::Sobel => {
            let sx = (at(1, -1) + 2.0 * at(1, 0) + at(1, 1))
                - (at(-1, -1) + 2.0 * at(-1, 0) + at(-1, 1));
            let sy = (at(-1, 1) + 2.0 * at(0, 1) + at(1, 1))
                - (at(-1, -1) + 2.0 * at(0, -1) + at(1, -1));
            (k * sx / 8.0, k * sy / 8.0)
        }
    }
}

/// Unit normal in (s, t, up) axes from a gradient.
#[inline]
pub fn normal_from_gradient(gx: f64, gy: f64) -> [f32; 3] {
    let l = (gx * gx + gy * gy + 1.0).sqrt();
    [(-gx / l) as f32, (-gy / l) as f32, (1.0 / l) as f32]
}

/// Computes the (s, t, up) normals of every texel and hands each row to `sink`
/// (`sink(j, normals_of_row_j, out_row_j)`), rows in parallel. Neighbour indices
/// are precomputed per axis so the border mode costs nothing per texel.
#[allow(clippy::too_many_arguments)]
pub fn normals_rows<T: Send>(
    h: &[f32],
    w: usize,
    ht: usize,
    border: Border,
    depth: f64,
    method: NormalMethod,
    out: &mut [T],
    sink: impl Fn(usize, &[[f32; 3]], &mut [T]) + Sync,
) {
    normals_rows_k(h, w, ht, border, depth * w as f64, method, out, sink)
}

/// [`normals_rows`] with the gradient scale `k` (`depth · W`) given: a tile
/// of a tiled bundle scales by the whole map's width, not its own.
#[allow(clippy::too_many_arguments)]
pub(crate) fn normals_rows_k<T: Send>(
    h: &[f32],
    w: usize,
    ht: usize,
    border: Border,
    k: f64,
    method: NormalMethod,
    out: &mut [T],
    sink: impl Fn(usize, &[[f32; 3]], &mut [T]) + Sync,
) {
    assert_eq!(h.len(), w * ht);
    assert!(out.len().is_multiple_of(ht));
    let per_row = out.len() / ht;
    let left: Vec<usize> = (0..w).map(|i| border.resolve(i as i64 - 1, w)).collect();
    let right: Vec<usize> = (0..w).map(|i| border.resolve(i as i64 + 1, w)).collect();
    out.par_chunks_mut(per_row.max(1))
        .enumerate()
        .for_each(|(j, out_row)| {
            let up = border.resolve(j as i64 - 1, ht) * w;
            let dn = border.resolve(j as i64 + 1, ht) * w;
            let (r_up, r_mid, r_dn) = (&h[up..up + w], &h[j * w..j * w + w], &h[dn..dn + w]);
            let mut row = Vec::with_capacity(w);
            for i in 0..w {
                let (l, r) = (left[i], right[i]);
                let (gx, gy) = match method {
                    NormalMethod::Central => (
                        k * (r_mid[r] as f64 - r_mid[l] as f64) / 2.0,
                        k * (r_dn[i] as f64 - r_up[i] as f64) / 2.0,
                    ),
                    NormalMethod::Sobel => {
                        let f = |v: f32| v as f64;
                        let sx = (f(r_up[r]) + 2.0 * f(r_mid[r]) + f(r_dn[r]))
                            - (f(r_up[l]) + 2.0 * f(r_mid[l]) + f(r_dn[l]));
                        let sy = (f(r_dn[l]) + 2.0 * f(r_dn[i]) + f(r_dn[r]))
                            - (f(r_up[l]) + 2.0 * f(r_up[i]) + f(r_up[r]));
                        (k * sx / 8.0, k * sy / 8.0)
                    }
                };
                row.push(normal_from_gradient(gx, gy));
            }
            sink(j, &row, out_row);
        });
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn rows(h: &[f32], w: usize, ht: usize, b: Border, m: NormalMethod) -> Vec<[f32; 3]> {
        let mut out = vec![[0f32; 3]; w * ht];
        normals_rows(h, w, ht, b, 0.05, m, &mut out, |_, n, o| {
            o.copy_from_slice(n)
        });
        out
    }

    proptest! {
        #[test]
        fn fast_rows_match_reference(w in 1usize..12, ht in 1usize..12, seed in any::<u64>(), wrap in any::<bool>(), sobel in any::<bool>()) {
            let mut s = seed | 1;
            let h: Vec<f32> = (0..w * ht).map(|_| { s ^= s << 13; s ^= s >> 7; s ^= s << 17; (s % 1000) as f32 / 999.0 }).collect();
            let b = if wrap { Border::Wrap } else { Border::Clamp };
            let m = if sobel { NormalMethod::Sobel } else { NormalMethod::Central };
            let fast = rows(&h, w, ht, b, m);
            for j in 0..ht { for i in 0..w {
                let (gx, gy) = gradient(&h, w, ht, b, 0.05, m, i, j);
                prop_assert_eq!(fast[j * w + i], normal_from_gradient(gx, gy));
            }}
        }
    }

    /// A ramp rising along +s tilts the normal towards −s; rising along +t (down the
    /// image) tilts it towards −t, which the gl convention stores as +y.
    #[test]
    fn ramp_directions_and_conventions() {
        let (w, ht) = (8, 8);
        let hs: Vec<f32> = (0..w * ht).map(|k| (k % w) as f32 / 16.0).collect();
        let ht_: Vec<f32> = (0..w * ht).map(|k| (k / w) as f32 / 16.0).collect();
        for m in [NormalMethod::Central, NormalMethod::Sobel] {
            let n = rows(&hs, w, ht, Border::Clamp, m)[3 * w + 3];
            // gx = 0.05 * 8 * (1/16) = 0.025
            let e = normal_from_gradient(0.025, 0.0);
            assert!(
                (n[0] - e[0]).abs() < 1e-6 && n[0] < 0.0 && n[1] == 0.0,
                "{m:?} {n:?}"
            );
            let n = rows(&ht_, w, ht, Border::Clamp, m)[3 * w + 3];
            assert!(n[1] < 0.0 && n[0] == 0.0);
            assert!(NormalConvention::Gl.flip(n)[1] > 0.0);
            assert!(NormalConvention::Dx.flip(n)[1] < 0.0);
        }
        let v = [0.25, 0.75, 1.0];
        assert_eq!(stored_to_stu(NormalConvention::Gl, v), [-0.5, -0.5, 1.0]);
        assert_eq!(stored_to_stu(NormalConvention::Dx, v), [-0.5, 0.5, 1.0]);
    }
}
