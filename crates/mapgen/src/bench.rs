//! Benchmark helpers shared by `mapgen bench` and the criterion bench
//! (`cargo bench -p safezone-mapgen`): a synthetic map, the zone filters on unorm16 stored
//! heights (per δ, all δ together, and the older per-δ path for comparison) and
//! their timing. Figures are printed, never asserted.

use std::time::{Duration, Instant};

use crate::filter::{filter_2d_rows_with, FilterScratch, Which};
use crate::quantize::{Rounding, Sample};
use crate::zones::{encode_heights, zone_maps_stored, zone_specs};
use crate::Border;

/// Heights in `[0, 1]` stored as unorm16 (round to nearest), as a png16 build stores them.
pub fn store_unorm16(heights: &[f32]) -> Vec<u16> {
    encode_heights(heights)
}

/// Dilation and erosion of unorm16 stored heights for every δ in one pass (what a
/// png16 build runs): interleaved, one channel per δ.
pub fn zone_filters_u16(
    stored: &[u16],
    w: usize,
    h: usize,
    border: Border,
    deltas: &[f64],
) -> (Vec<u16>, Vec<u16>) {
    let specs = zone_specs(deltas, w, h);
    let (d, e) = zone_maps_stored::<u16>(stored, w, h, border, &specs, Which::BOTH, &|| {});
    (d.unwrap(), e.unwrap())
}

/// The same maps by the previous approach, for comparison: one separable filter
/// per δ, each writing its channel at stride `deltas.len()` over the whole output.
pub fn zone_filters_u16_per_delta(
    stored: &[u16],
    w: usize,
    h: usize,
    border: Border,
    deltas: &[f64],
) -> (Vec<u16>, Vec<u16>) {
    let specs = zone_specs(deltas, w, h);
    let c = specs.len();
    let mut dil = vec![0u16; w * h * c];
    let mut ero = vec![0u16; w * h * c];
    let mut scratch = FilterScratch::default();
    for (k, s) in specs.iter().enumerate() {
        let mut rows: Vec<(&mut [u16], &mut [u16])> =
            dil.chunks_mut(w * c).zip(ero.chunks_mut(w * c)).collect();
        filter_2d_rows_with(
            &mut scratch,
            stored,
            w,
            h,
            s.rs,
            s.rt,
            border,
            Which::BOTH,
            &mut rows,
            |_, mx, mn, (d, e)| {
                for (px, v) in d.chunks_exact_mut(c).zip(mx.unwrap()) {
                    px[k] = *v;
                }
                for (px, v) in e.chunks_exact_mut(c).zip(mn.unwrap()) {
                    px[k] = *v;
                }
            },
        );
    }
    (dil, ero)
}

/// A deterministic synthetic heightmap (sines plus hash noise), stored as unorm16.
pub fn synthetic(w: usize, h: usize) -> Vec<f32> {
    (0..w * h)
        .map(|k| {
            let (i, j) = ((k % w) as f32, (k / w) as f32);
            let mut x = (k as u32).wrapping_mul(0x9E37_79B9);
            x ^= x >> 15;
            x = x.wrapping_mul(0x85EB_CA6B);
            x ^= x >> 13;
            let noise = (x >> 16) as f32 / 65536.0;
            let v = 0.5
                + 0.25 * (i * 0.013).sin() * (j * 0.021).cos()
                + 0.15 * ((i + j) * 0.002).sin()
                + 0.1 * (noise - 0.5);
            u16::encode(v.clamp(0.0, 1.0), Rounding::Nearest).decode()
        })
        .collect()
}

/// Largest map (texels) the `mapgen bench` cone row is timed on; bigger maps
/// are replaced by a synthetic map of this many texels (1024²).
pub const CONE_BENCH_MAX_TEXELS: usize = 1024 * 1024;

/// Best-of-`reps` time of the cone-map construction ([`crate::cone_ratios`] and
/// the unorm16 storage rounding) on the unorm16 stored `heights`, as a png16
/// build with `--maps …,cone` computes it.
pub fn time_cone(heights: &[f32], w: usize, h: usize, border: Border, reps: usize) -> Duration {
    let stored: Vec<f32> = encode_heights::<u16>(heights)
        .iter()
        .map(|v| v.decode())
        .collect();
    best_of(reps, || {
        let c = crate::cone::cone_ratios(&stored, w, h, border, &|| {});
        std::hint::black_box(crate::cone::encode_cone::<u16>(&c));
    })
}

/// Timing of the zone filters.
#[derive(Debug, Clone)]
pub struct FilterTimes {
    /// (δ, best time of dilation + erosion for that δ alone).
    pub per_delta: Vec<(f64, Duration)>,
    /// Best time of all δ, dilation and erosion (the maps of a default bundle).
    pub all: Duration,
    /// Bytes of the maps `all` writes: 2 maps × δ count × 2 B per texel.
    pub floor_bytes: usize,
    /// The memory-bandwidth floor of `all`: best time of copying `floor_bytes`
    /// into a fresh buffer on rayon's threads ([`memcpy_floor`]); no filter
    /// writing those maps can beat it by much.
    pub floor: Duration,
}

/// Best-of-`reps` time of copying `bytes` bytes from one buffer into a freshly
/// allocated one, split over rayon's threads in 1 MiB pieces: what writing
/// the zone maps alone costs (the filters also allocate their output, read
/// their input and keep intermediate rows in cache).
pub fn memcpy_floor(bytes: usize, reps: usize) -> Duration {
    use rayon::prelude::*;
    const PIECE: usize = 1 << 20;
    let src: Vec<u8> = (0..bytes).map(|k| (k as u8).wrapping_mul(31)).collect();
    best_of(reps, || {
        let mut dst = vec![0u8; bytes];
        dst.par_chunks_mut(PIECE)
            .zip(src.par_chunks(PIECE))
            .for_each(|(d, s)| d.copy_from_slice(s));
        std::hint::black_box(&dst);
    })
}

fn best_of(reps: usize, mut f: impl FnMut()) -> Duration {
    (0..reps.max(1))
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed()
        })
        .min()
        .unwrap()
}

/// Times dilation + erosion as a png16 build computes them (on the unorm16 stored
/// heights, interleaved output) per δ and for all `deltas` together, best of `reps`.
pub fn time_filters(
    heights: &[f32],
    w: usize,
    h: usize,
    border: Border,
    deltas: &[f64],
    reps: usize,
) -> FilterTimes {
    let specs = zone_specs(deltas, w, h);
    let stored: Vec<u16> = encode_heights(heights);
    let heights = &stored[..];
    let per_delta = specs
        .iter()
        .map(|s| {
            let t = best_of(reps, || {
                let r = zone_maps_stored::<u16>(
                    heights,
                    w,
                    h,
                    border,
                    std::slice::from_ref(s),
                    Which::BOTH,
                    &|| {},
                );
                std::hint::black_box(r);
            });
            (s.delta, t)
        })
        .collect();
    let all = best_of(reps, || {
        let r = zone_maps_stored::<u16>(heights, w, h, border, &specs, Which::BOTH, &|| {});
        std::hint::black_box(r);
    });
    let floor_bytes = 2 * specs.len() * w * h * std::mem::size_of::<u16>();
    let floor = memcpy_floor(floor_bytes, reps);
    FilterTimes {
        per_delta,
        all,
        floor_bytes,
        floor,
    }
}

impl std::fmt::Display for FilterTimes {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let first = self
            .per_delta
            .first()
            .map(|p| p.1.as_secs_f64())
            .unwrap_or(0.0);
        for (d, t) in &self.per_delta {
            writeln!(
                f,
                "  delta {:<8} dilation+erosion: {:8.1} ms  ({:+.1}% vs first delta)",
                format!("{d:.5}"),
                t.as_secs_f64() * 1e3,
                (t.as_secs_f64() / first - 1.0) * 100.0
            )?;
        }
        writeln!(
            f,
            "  all {} deltas, dilation+erosion ({} filters): {:.1} ms",
            self.per_delta.len(),
            self.per_delta.len() * 2,
            self.all.as_secs_f64() * 1e3
        )?;
        write!(
            f,
            "  memcpy floor (copy of the {:.1} MiB those maps hold into a fresh buffer, same threads): {:.1} ms; the filters take {:.2}x it",
            self.floor_bytes as f64 / (1u64 << 20) as f64,
            self.floor.as_secs_f64() * 1e3,
            self.all.as_secs_f64() / self.floor.as_secs_f64().max(1e-9)
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_paths_give_the_same_maps() {
        let (w, h) = (37, 23);
        let stored = store_unorm16(&synthetic(w, h));
        let deltas = [0.03, 0.1, 0.3];
        for border in [Border::Wrap, Border::Clamp] {
            let a = zone_filters_u16(&stored, w, h, border, &deltas);
            let b = zone_filters_u16_per_delta(&stored, w, h, border, &deltas);
            assert_eq!(a, b, "{border:?}");
            assert_eq!(a.0.len(), w * h * deltas.len());
        }
    }

    #[test]
    fn floor_is_reported_beside_the_filters() {
        let (w, h) = (64, 48);
        let t = time_filters(&synthetic(w, h), w, h, Border::Wrap, &[0.05, 0.2], 1);
        assert_eq!(t.floor_bytes, 2 * 2 * w * h * 2);
        assert!(t.floor > Duration::ZERO);
        let text = t.to_string();
        let last = text.lines().last().unwrap();
        assert!(
            last.starts_with("  memcpy floor (copy of the 0.0 MiB"),
            "{last}"
        );
        assert!(last.contains("x it"), "{last}");
    }
}
