//! Maximum mipmaps (Tevs, Ihrke & Seidel 2008; the quadtree of Drobot 2009):
//! a conservative max pyramid of the *stored* heights over the bilinear
//! patches, for `view`'s `maxmip` marcher. Derivation: `docs/design.md`,
//! "Maximum mipmaps".
//!
//! * Patch `P(i, j)` (`i, j ∈ ℤ`) is the bilinear patch between the texel
//!   centres `i, i+1` and `j, j+1`, corners resolved by the border mode. The
//!   prism (`x = s·W − 0.5 ∈ [−0.5, W − 0.5]`) uses the patches
//!   `i ∈ [−1, W − 1]`, `j ∈ [−1, H − 1]`.
//! * Level 0 is `W × H`: texel `(i, j)` = the max of the four corner texels
//!   of `P(i, j)`. A bilinear patch is a convex combination of its corners,
//!   so it never exceeds that max. Texel `resolve(−1)` also bounds `P(−1, ·)`:
//!   under wrap `P(−1) = P(W − 1)` (the seam patch), under clamp `P(−1)` has
//!   only column-0 corners, a subset of `P(0)`'s.
//! * Level `k + 1` is `ceil(W_k / 2) × ceil(H_k / 2)`; texel `(a, b)` = max of
//!   level-`k` texels `(2a + {0, 1}, 2b + {0, 1})` clipped to level `k`. By
//!   induction level-`k` texel `a` bounds level-0 columns
//!   `[a·2^k, min((a+1)·2^k, W) − 1]`. The top level is `1 × 1`.
//! * Values are maxima of stored values, hence stored values: the pyramid is
//!   exact in the heights' own encoding (written with round-up anyway).
//! * On disk (and on the GPU as an atlas or mip chain) the levels are stacked
//!   vertically in one `W × Σ H_k` single-channel image, level `k` at rows
//!   `[Σ_{m<k} H_m, …)`, columns `[0, W_k)`; the rest of each row is 0.

use crate::Border;

/// One level of a [`MaxMip`].
#[derive(Debug, Clone, PartialEq)]
pub struct MaxLevel {
    /// Texels per row (`ceil(W / 2^k)`).
    pub width: usize,
    /// Rows (`ceil(H / 2^k)`).
    pub height: usize,
    /// Maxima, row-major, `width * height` values.
    pub values: Vec<f32>,
}

/// The maximum pyramid of one height map (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct MaxMip {
    /// Levels, 0 (`W × H`, one texel per patch) to the top (`1 × 1`).
    pub levels: Vec<MaxLevel>,
}

/// Level sizes `(ceil(W/2^k), ceil(H/2^k))` for `k = 0 …` until `1 × 1`.
pub fn level_sizes(w: usize, h: usize) -> Vec<(usize, usize)> {
    assert!(w > 0 && h > 0, "maxmip of an empty map");
    let mut v = vec![(w, h)];
    while let Some(&(a, b)) = v.last() {
        if a == 1 && b == 1 {
            break;
        }
        v.push((a.div_ceil(2), b.div_ceil(2)));
    }
    v
}

/// Rows of the stacked image of a `w × h` map (`Σ_k ceil(h/2^k)`).
pub fn atlas_rows(w: usize, h: usize) -> usize {
    level_sizes(w, h).iter().map(|s| s.1).sum()
}

impl MaxMip {
    /// Builds the pyramid of `w × h` row-major stored `heights` under `border`.
    pub fn build(heights: &[f32], w: usize, h: usize, border: Border) -> MaxMip {
        assert_eq!(heights.len(), w * h, "heights must hold w*h values");
        let sizes = level_sizes(w, h);
        let at = |i: i64, j: i64| heights[border.resolve(j, h) * w + border.resolve(i, w)];
        let mut l0 = Vec::with_capacity(w * h);
        for j in 0..h as i64 {
            for i in 0..w as i64 {
                l0.push(
                    at(i, j)
                        .max(at(i + 1, j))
                        .max(at(i, j + 1))
                        .max(at(i + 1, j + 1)),
                );
            }
        }
        let mut levels = vec![MaxLevel {
            width: w,
            height: h,
            values: l0,
        }];
        for &(nw, nh) in &sizes[1..] {
            let p = levels.last().expect("level 0");
            let mut v = Vec::with_capacity(nw * nh);
            for b in 0..nh {
                let (y0, y1) = (2 * b, (2 * b + 1).min(p.height - 1));
                for a in 0..nw {
                    let (x0, x1) = (2 * a, (2 * a + 1).min(p.width - 1));
                    let g = |x: usize, y: usize| p.values[y * p.width + x];
                    v.push(g(x0, y0).max(g(x1, y0)).max(g(x0, y1)).max(g(x1, y1)));
                }
            }
            levels.push(MaxLevel {
                width: nw,
                height: nh,
                values: v,
            });
        }
        MaxMip { levels }
    }

    /// Index of the top (`1 × 1`) level.
    pub fn top(&self) -> usize {
        self.levels.len() - 1
    }

    /// Level-`k` texel `(a, b)` (indices within that level).
    #[inline]
    pub fn get(&self, k: usize, a: usize, b: usize) -> f32 {
        let l = &self.levels[k];
        l.values[b * l.width + a]
    }

    /// The stacked image (module docs): `W × atlas_rows(W, H)` values.
    pub fn to_atlas(&self) -> Vec<f32> {
        let w = self.levels[0].width;
        let mut out = Vec::with_capacity(w * self.levels.iter().map(|l| l.height).sum::<usize>());
        for l in &self.levels {
            for row in l.values.chunks(l.width) {
                out.extend_from_slice(row);
                out.resize(out.len() + (w - l.width), 0.0);
            }
        }
        out
    }

    /// The pyramid of a `w × h` map from its stacked image (`get(k)` is the
    /// value at column `k % w`, row `k / w`).
    pub fn from_atlas(w: usize, h: usize, get: impl Fn(usize) -> f32) -> MaxMip {
        let mut row0 = 0;
        let levels = level_sizes(w, h)
            .into_iter()
            .map(|(lw, lh)| {
                let mut values = Vec::with_capacity(lw * lh);
                for b in 0..lh {
                    for a in 0..lw {
                        values.push(get((row0 + b) * w + a));
                    }
                }
                row0 += lh;
                MaxLevel {
                    width: lw,
                    height: lh,
                    values,
                }
            })
            .collect();
        MaxMip { levels }
    }

    /// The first texel (level, column, row) where `self` is below `want`
    /// (a pyramid built from the heights), if any: `self` must bound them.
    pub fn first_below(&self, want: &MaxMip) -> Option<(usize, usize, usize, f32, f32)> {
        for (k, (l, m)) in self.levels.iter().zip(&want.levels).enumerate() {
            if let Some(n) = (0..l.values.len()).find(|&n| l.values[n] < m.values[n]) {
                return Some((k, n % l.width, n / l.width, l.values[n], m.values[n]));
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_halve_up_to_one_by_one() {
        assert_eq!(level_sizes(1, 1), vec![(1, 1)]);
        assert_eq!(level_sizes(5, 1), vec![(5, 1), (3, 1), (2, 1), (1, 1)]);
        assert_eq!(level_sizes(4, 4), vec![(4, 4), (2, 2), (1, 1)]);
        assert_eq!(atlas_rows(5, 3), 3 + 2 + 1 + 1);
    }

    #[test]
    fn atlas_round_trips() {
        let hs: Vec<f32> = (0..35).map(|k| ((k * 37) % 11) as f32 / 10.0).collect();
        let m = MaxMip::build(&hs, 7, 5, Border::Clamp);
        let a = m.to_atlas();
        assert_eq!(a.len(), 7 * atlas_rows(7, 5));
        assert_eq!(MaxMip::from_atlas(7, 5, |k| a[k]), m);
    }
}
