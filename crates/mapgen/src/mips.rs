//! Mip chains (`--mips`, docs/design.md §9 "Mip chains").
//!
//! * Level `k` is `max(1, ⌊W/2^k⌋) × max(1, ⌊H/2^k⌋)` ([`mip_size`]), down to
//!   1×1 ([`mip_levels`]): the Vulkan/KTX size rule, so a KTX2 file of the chain
//!   uploads as is.
//! * Heights: texel `i` of level `k` is the mean of its children on level
//!   `k − 1` ([`children`]: `2i, 2i+1`, and `2i+2` as well for the last texel
//!   of an odd axis, which folds the row or column that floor halving leaves
//!   over; a 1-texel axis stays `{0}`), per axis, over the product of the two
//!   axes' children. The mean is taken of the *decoded stored* level `k − 1`
//!   (in f64), then quantized to the encoding with round-to-nearest: the stored
//!   level-`k` height. Children never leave the level, so the border mode
//!   does not enter (it does enter every filter and the reconstruction).
//! * Normals: the mean of the children's decoded stored normals (`2v − 1`),
//!   renormalized (`(0, 0, 1)` if the mean has no length), stored biased as
//!   on level 0.
//! * Zone maps: the level's own safety zones. Level `k`'s dilation is the
//!   window maximum of the *stored level-k heights* over
//!   `R_k = radius(δ, W_k)` (and `radius(δ, H_k)`), erosion the minimum: the
//!   §2 construction applied to the level as if it were level 0, which bounds
//!   the surface the renderer reconstructs from the height level it is used
//!   with. The design derives why the maximum of the level-`(k−1)` zone
//!   texels' children is *not* enough.

use std::ops::Range;

use rayon::prelude::*;

/// Size of mip level `k` of a `w × h` map: `max(1, ⌊w/2^k⌋) × max(1, ⌊h/2^k⌋)`.
pub fn mip_size(w: usize, h: usize, k: u32) -> (usize, usize) {
    let half = |n: usize| n.checked_shr(k).unwrap_or(0).max(1);
    (half(w), half(h))
}

/// Levels of the full chain of a `w × h` map, level 0 to 1×1: `⌊log2(max(w, h))⌋ + 1`.
pub fn mip_levels(w: usize, h: usize) -> u32 {
    usize::BITS - w.max(h).max(1).leading_zeros()
}

/// The level-`(k−1)` texels on one axis (of `n_prev` texels) that level-`k`
/// texel `i` averages.
pub fn children(n_prev: usize, i: usize) -> Range<usize> {
    if n_prev == 1 {
        return 0..1;
    }
    let n = n_prev / 2;
    if i + 1 == n && n_prev % 2 == 1 {
        2 * i..2 * i + 3
    } else {
        2 * i..2 * i + 2
    }
}

/// Level `k` heights (before quantization) from level `k − 1`'s decoded stored
/// `w × h` heights: the mean over each texel's children, in f64, rounded to f32.
pub fn downsample_heights(prev: &[f32], w: usize, h: usize) -> Vec<f32> {
    assert_eq!(prev.len(), w * h);
    let (nw, nh) = ((w / 2).max(1), (h / 2).max(1));
    (0..nw * nh)
        .into_par_iter()
        .map(|k| {
            let (i, j) = (k % nw, k / nw);
            let (cs, ct) = (children(w, i), children(h, j));
            let n = (cs.len() * ct.len()) as f64;
            let mut sum = 0f64;
            for y in ct {
                for x in cs.clone() {
                    sum += prev[y * w + x] as f64;
                }
            }
            (sum / n) as f32
        })
        .collect()
}

/// Level `k` unit normals from level `k − 1`'s decoded stored `w × h` normals
/// (`2v − 1`, in the stored convention): the children's mean, renormalized.
pub fn downsample_normals(prev: &[[f32; 3]], w: usize, h: usize) -> Vec<[f32; 3]> {
    assert_eq!(prev.len(), w * h);
    downsample_normals_with(|k| prev[k], w, h)
}

/// [`downsample_normals`] with texel `k`'s normal from `prev(k)` (the bundle
/// writer decodes the stored samples on the fly instead of holding f32 copies).
pub(crate) fn downsample_normals_with(
    prev: impl Fn(usize) -> [f32; 3] + Sync,
    w: usize,
    h: usize,
) -> Vec<[f32; 3]> {
    let (nw, nh) = ((w / 2).max(1), (h / 2).max(1));
    (0..nw * nh)
        .into_par_iter()
        .map(|k| {
            let (i, j) = (k % nw, k / nw);
            let mut s = [0f64; 3];
            for y in children(h, j) {
                for x in children(w, i) {
                    let n = prev(y * w + x);
                    for (v, c) in s.iter_mut().zip(n) {
                        *v += c as f64;
                    }
                }
            }
            let len = (s[0] * s[0] + s[1] * s[1] + s[2] * s[2]).sqrt();
            if len > 1e-12 && len.is_finite() {
                [
                    (s[0] / len) as f32,
                    (s[1] / len) as f32,
                    (s[2] / len) as f32,
                ]
            } else {
                [0.0, 0.0, 1.0]
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_and_children_cover_every_texel_once() {
        assert_eq!(mip_levels(1, 1), 1);
        assert_eq!(mip_levels(1, 7), 3);
        assert_eq!(mip_levels(8, 8), 4);
        assert_eq!(mip_levels(9, 2), 4);
        assert_eq!(mip_size(9, 2, 1), (4, 1));
        assert_eq!(mip_size(9, 2, 3), (1, 1));
        assert_eq!(mip_size(5, 3, 70), (1, 1));
        for n in 1..40 {
            let m = (n / 2).max(1);
            let all: Vec<usize> = (0..m).flat_map(|i| children(n, i)).collect();
            assert_eq!(all, (0..n).collect::<Vec<_>>(), "axis of {n}");
        }
    }

    #[test]
    fn means_of_children() {
        // 3x1 → 1x1: the folded column joins the mean.
        assert_eq!(downsample_heights(&[0.0, 0.5, 1.0], 3, 1), vec![0.5]);
        // 4x2 → 2x1.
        let v = downsample_heights(&[0.0, 1.0, 0.5, 0.5, 1.0, 0.0, 0.25, 0.75], 4, 2);
        assert_eq!(v, vec![0.5, 0.5]);
        let n = downsample_normals(&[[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]], 2, 1);
        assert_eq!(n, vec![[0.0, 0.0, 1.0]]);
        let n = downsample_normals(&[[0.6, 0.0, 0.8], [0.0, 0.6, 0.8]], 2, 1);
        let l = (n[0][0].powi(2) + n[0][1].powi(2) + n[0][2].powi(2)).sqrt();
        assert!((l - 1.0).abs() < 1e-6 && (n[0][0] - n[0][1]).abs() < 1e-7);
    }
}
