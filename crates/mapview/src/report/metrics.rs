//! Error and cost statistics of one rendering against the exact ground truth.
//!
//! Everything here is deterministic: sums in pixel order, percentiles by the
//! nearest-rank rule on a totally ordered sort, so the same inputs give the
//! same numbers whatever the thread count of the renderer that made them.

use serde::{Deserialize, Serialize};

use super::flip::RgbImage;

/// Nearest-rank percentile (`p` in `[0, 100]`) of `values`: the smallest value
/// with at least `p`% of the values at or below it. `None` for an empty slice.
/// NaNs sort last (`total_cmp`), so a NaN shows up in high percentiles rather
/// than being silently dropped. (The report sorts once and calls
/// [`percentile_sorted`].)
#[cfg(test)]
pub fn percentile(values: &[f64], p: f64) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let mut v = values.to_vec();
    v.sort_by(|a, b| a.total_cmp(b));
    Some(percentile_sorted(&v, p))
}

/// Nearest-rank percentile of an already sorted non-empty slice.
pub fn percentile_sorted(sorted: &[f64], p: f64) -> f64 {
    let n = sorted.len();
    let rank = ((p / 100.0) * n as f64).ceil() as usize;
    sorted[rank.clamp(1, n) - 1]
}

/// Mean, 99th percentile and maximum of a sample (all 0 for an empty sample).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Distribution {
    /// Arithmetic mean.
    pub mean: f64,
    /// 99th percentile (nearest rank).
    pub p99: f64,
    /// Maximum.
    pub max: f64,
}

impl Distribution {
    /// Statistics of `values`; an empty sample gives zeros (there is nothing
    /// to be wrong about), the caller reports the sample size beside it.
    pub fn of(values: &[f64]) -> Self {
        if values.is_empty() {
            return Distribution::default();
        }
        let mut v = values.to_vec();
        v.sort_by(|a, b| a.total_cmp(b));
        let mean = values.iter().sum::<f64>() / values.len() as f64;
        Distribution {
            mean,
            p99: percentile_sorted(&v, 99.0),
            max: v[v.len() - 1],
        }
    }
}

/// One pixel's outcome for the comparison: `None` when the pixel's ray never
/// enters the prism; otherwise the hit point `(s, t, z)` or `None` for a miss.
pub type PixelOutcome = Option<Option<[f64; 3]>>;

/// How one method's hits compare with the exact ones over an image.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct HitComparison {
    /// Pixels whose ray enters the prism (the population of every rate here).
    pub prism_pixels: usize,
    /// Exact hit, method miss.
    pub false_misses: usize,
    /// Exact miss, method hit — except floor ties.
    pub false_hits: usize,
    /// Exact miss, method hit on the floor (`z ≤ FLOOR_TIE_Z`): the ray
    /// reached the floor, where every surface point is at or above it, so in
    /// exact arithmetic it touches the surface there; the oracle evaluates the
    /// f32 exit point in f64 a few 1e-8 above the floor and misses. Counted
    /// apart, not as wrong.
    pub floor_ties: usize,
    /// Pixels where both hit (the population of the hit errors).
    pub both_hit: usize,
    /// `|(Δs·W, Δt·H)|` over pixels where both hit, in texels.
    pub texel_error: Distribution,
    /// `|Δz|` over pixels where both hit, in prism height units (1 = full depth).
    pub height_error: Distribution,
}

impl HitComparison {
    /// Wrong hit/miss decisions as a percentage of the prism pixels.
    pub fn wrong_percent(&self) -> f64 {
        if self.prism_pixels == 0 {
            0.0
        } else {
            100.0 * (self.false_misses + self.false_hits) as f64 / self.prism_pixels as f64
        }
    }
}

/// Height below which a method's hit counts as on the floor (prism units; the
/// f32 exit point lies within ~1e-7 of it).
pub const FLOOR_TIE_Z: f64 = 1e-6;

/// Compares a method's per-pixel outcomes with the exact ones on a map of
/// `width × height` texels. Both slices are in the same pixel order. A pixel
/// that only one side sees entering the prism counts as a wrong decision
/// (it cannot happen when both use the same camera, but is not hidden).
pub fn compare_hits(
    method: &[PixelOutcome],
    exact: &[PixelOutcome],
    width: usize,
    height: usize,
) -> HitComparison {
    assert_eq!(
        method.len(),
        exact.len(),
        "outcome buffers differ in length"
    );
    let mut c = HitComparison::default();
    let mut texel = Vec::new();
    let mut dz = Vec::new();
    for (m, e) in method.iter().zip(exact) {
        match (m, e) {
            (None, None) => {}
            (Some(mh), Some(eh)) => {
                c.prism_pixels += 1;
                match (mh, eh) {
                    (Some(p), Some(q)) => {
                        c.both_hit += 1;
                        let ds = (p[0] - q[0]) * width as f64;
                        let dt = (p[1] - q[1]) * height as f64;
                        texel.push(ds.hypot(dt));
                        dz.push((p[2] - q[2]).abs());
                    }
                    (None, Some(_)) => c.false_misses += 1,
                    (Some(p), None) if p[2] <= FLOOR_TIE_Z => c.floor_ties += 1,
                    (Some(_), None) => c.false_hits += 1,
                    (None, None) => {}
                }
            }
            (Some(mh), None) => {
                c.prism_pixels += 1;
                if mh.is_some() {
                    c.false_hits += 1;
                }
            }
            (None, Some(eh)) => {
                c.prism_pixels += 1;
                if eh.is_some() {
                    c.false_misses += 1;
                }
            }
        }
    }
    c.texel_error = Distribution::of(&texel);
    c.height_error = Distribution::of(&dz);
    c
}

/// Root-mean-square difference of two sRGB images over all pixels and
/// channels, in sRGB units (1 = full scale).
pub fn rmse(a: &RgbImage, b: &RgbImage) -> f64 {
    assert_eq!(
        (a.width, a.height),
        (b.width, b.height),
        "image sizes differ"
    );
    let n = a.pixels.len() * 3;
    if n == 0 {
        return 0.0;
    }
    let mut sum = 0.0f64;
    for (p, q) in a.pixels.iter().zip(&b.pixels) {
        for c in 0..3 {
            let d = p[c] as f64 - q[c] as f64;
            sum += d * d;
        }
    }
    (sum / n as f64).sqrt()
}

/// Fetch statistics over the pixels whose ray enters the prism.
pub fn fetch_distribution(fetches: &[u32], in_prism: &[bool]) -> Distribution {
    let v: Vec<f64> = fetches
        .iter()
        .zip(in_prism)
        .filter(|(_, p)| **p)
        .map(|(f, _)| *f as f64)
        .collect();
    Distribution::of(&v)
}

/// A group of pixels shaded together, as a `width × height` tile aligned to
/// multiples of its size: its lanes run until the slowest one is done.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Lanes {
    /// Tile width in pixels.
    pub width: usize,
    /// Tile height in pixels.
    pub height: usize,
}

/// llvmpipe's fragment vector on AVX2: 8 lanes, two horizontally adjacent
/// 2×2 quads of its 4×4 stamp (`generate_quad_mask` in Mesa's
/// `lp_state_fs.c`: "Grouping is 01, 23 for 2 quad mode … with fs length 8"),
/// i.e. 4×2 pixel tiles.
pub const LANES_8: Lanes = Lanes {
    width: 4,
    height: 2,
};

/// A 32-lane GPU warp/wave of 8 quads, taken as an 8×4 pixel tile (the
/// actual quad placement is the hardware's and not public; this is the
/// report's assumption).
pub const LANES_32: Lanes = Lanes {
    width: 8,
    height: 4,
};

/// The cost of divergence: for each `lanes` tile of a `width × height` image
/// that holds at least one prism pixel, the largest `fetches` among its prism
/// pixels (pixels outside the prism count 0: they have no fragment or stop at
/// once); the mean of these maxima over those tiles. Compare with the mean
/// over prism pixels: equal when every lane of every group does the same work.
pub fn slowest_lane_mean(
    fetches: &[u32],
    in_prism: &[bool],
    width: usize,
    height: usize,
    lanes: Lanes,
) -> f64 {
    assert_eq!(fetches.len(), width * height, "fetch buffer size");
    assert_eq!(in_prism.len(), width * height, "prism mask size");
    let (tw, th) = (lanes.width.max(1), lanes.height.max(1));
    let (mut sum, mut groups) = (0.0f64, 0usize);
    for ty in (0..height).step_by(th) {
        for tx in (0..width).step_by(tw) {
            let mut worst: Option<u32> = None;
            for y in ty..(ty + th).min(height) {
                for x in tx..(tx + tw).min(width) {
                    let i = y * width + x;
                    if in_prism[i] {
                        worst = Some(worst.map_or(fetches[i], |w| w.max(fetches[i])));
                    }
                }
            }
            if let Some(w) = worst {
                sum += w as f64;
                groups += 1;
            }
        }
    }
    if groups == 0 {
        0.0
    } else {
        sum / groups as f64
    }
}

/// The workspace's one median (`None` when empty).
pub use view::gpu::timing::median;

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn slowest_lane_of_hand_made_tiles() {
        // 8×2 image: two 4×2 tiles. Left tile: fetches 1..=8 (max 8); right
        // tile: one prism pixel with 5, the rest outside the prism (ignored
        // even with large counts).
        let f: Vec<u32> = vec![1, 2, 3, 4, 99, 99, 5, 99, 5, 6, 7, 8, 99, 99, 99, 99];
        let mut m = vec![true; 16];
        for i in [4, 5, 7, 12, 13, 14, 15] {
            m[i] = false;
        }
        assert_eq!(slowest_lane_mean(&f, &m, 8, 2, LANES_8), (8.0 + 5.0) / 2.0);
        // One 8×4 group covers everything (rows past the image are absent).
        assert_eq!(slowest_lane_mean(&f, &m, 8, 2, LANES_32), 8.0);
        // No prism pixel: 0.
        assert_eq!(slowest_lane_mean(&f, &[false; 16], 8, 2, LANES_8), 0.0);
    }

    proptest! {
        /// Against a naive oracle that assigns each pixel to its tile by
        /// integer division and keeps the maxima in a map; uniform work gives
        /// that work, and the result never exceeds the largest count.
        #[test]
        fn slowest_lane_matches_a_per_pixel_oracle(
            w in 1usize..20, h in 1usize..20, seed in any::<u64>(), uniform in any::<bool>()
        ) {
            let n = w * h;
            let mut x = seed | 1;
            let mut next = || { x ^= x << 13; x ^= x >> 7; x ^= x << 17; x };
            let f: Vec<u32> = (0..n).map(|_| if uniform { 7 } else { (next() % 50) as u32 }).collect();
            let m: Vec<bool> = (0..n).map(|_| next() % 3 != 0).collect();
            let d = fetch_distribution(&f, &m);
            for lanes in [LANES_8, LANES_32] {
                let g = slowest_lane_mean(&f, &m, w, h, lanes);
                let mut maxima = std::collections::HashMap::new();
                for i in (0..n).filter(|&i| m[i]) {
                    let key = ((i % w) / lanes.width, (i / w) / lanes.height);
                    let e = maxima.entry(key).or_insert(0u32);
                    *e = (*e).max(f[i]);
                }
                let want = if maxima.is_empty() {
                    0.0
                } else {
                    maxima.values().map(|&v| v as f64).sum::<f64>() / maxima.len() as f64
                };
                prop_assert!((g - want).abs() <= 1e-9 * want.max(1.0), "{g} vs oracle {want}");
                prop_assert!(g <= d.max + 1e-9);
                if uniform && !maxima.is_empty() {
                    prop_assert_eq!(g, 7.0);
                }
            }
        }
    }

    #[test]
    fn percentile_nearest_rank() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(percentile(&v, 99.0), Some(99.0));
        assert_eq!(percentile(&v, 100.0), Some(100.0));
        assert_eq!(percentile(&v, 0.0), Some(1.0));
        assert_eq!(percentile(&[3.0, 1.0, 2.0], 50.0), Some(2.0));
        assert_eq!(percentile(&[], 50.0), None);
        assert_eq!(
            percentile(&[1.0, f64::NAN], 100.0).map(f64::is_nan),
            Some(true)
        );
    }

    proptest! {
        #[test]
        fn percentile_bounds_its_share(v in proptest::collection::vec(-1e3f64..1e3, 1..200), p in 0.0f64..100.0) {
            let q = percentile(&v, p).unwrap();
            let at_or_below = v.iter().filter(|x| **x <= q).count() as f64;
            let below = v.iter().filter(|x| **x < q).count() as f64;
            let n = v.len() as f64;
            prop_assert!(at_or_below >= p / 100.0 * n - 1e-9);
            prop_assert!(below < (p / 100.0 * n).max(1.0));
        }
    }

    #[test]
    fn compare_counts_every_case() {
        let m = vec![
            None,
            Some(None),
            Some(Some([0.5, 0.5, 0.5])),
            Some(Some([0.1, 0.1, 0.1])),
            Some(Some([0.25, 0.5, 0.2])),
            Some(Some([0.3, 0.3, 0.0])),
        ];
        let e = vec![
            None,
            Some(Some([0.5, 0.5, 0.5])),
            Some(None),
            Some(Some([0.1, 0.1, 0.1])),
            Some(Some([0.5, 0.5, 0.5])),
            Some(None),
        ];
        let c = compare_hits(&m, &e, 4, 8);
        // The last pixel: a method hit on the floor where the oracle misses.
        assert_eq!(c.floor_ties, 1);
        assert_eq!(c.prism_pixels, 5);
        assert_eq!(c.false_misses, 1);
        assert_eq!(c.false_hits, 1);
        assert_eq!(c.both_hit, 2);
        assert_eq!(c.wrong_percent(), 40.0);
        // Second pair: Δs = 0.25 → 1 texel at W = 4, Δz = 0.3.
        assert!((c.texel_error.max - 1.0).abs() < 1e-12);
        assert!((c.texel_error.mean - 0.5).abs() < 1e-12);
        assert!((c.height_error.max - 0.3).abs() < 1e-12);
    }

    #[test]
    fn rmse_and_median() {
        let a = RgbImage::filled(2, 2, [0.0; 3]);
        let b = RgbImage::filled(2, 2, [0.5; 3]);
        assert!((rmse(&a, &b) - 0.5).abs() < 1e-12);
        assert_eq!(rmse(&a, &a), 0.0);
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), Some(2.5));
        let d = fetch_distribution(&[10, 0, 30], &[true, false, true]);
        assert_eq!(d.mean, 20.0);
        assert_eq!(d.max, 30.0);
    }
}
