//! Benchmark helpers shared by `mapgen bench` and the criterion bench: time the
//! zone filters per δ and all together, and a whole build. Figures are printed,
//! never asserted.

use std::time::{Duration, Instant};

use crate::filter::Which;
use crate::quantize::{Rounding, Sample};
use crate::zones::{encode_heights, zone_maps_stored, zone_specs};
use crate::Border;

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

/// Timing of the zone filters.
#[derive(Debug, Clone)]
pub struct FilterTimes {
    /// (δ, best time of dilation + erosion for that δ alone).
    pub per_delta: Vec<(f64, Duration)>,
    /// Best time of all δ, dilation and erosion (the maps of a default bundle).
    pub all: Duration,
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
    FilterTimes { per_delta, all }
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
        write!(
            f,
            "  all {} deltas, dilation+erosion ({} filters): {:.1} ms",
            self.per_delta.len(),
            self.per_delta.len() * 2,
            self.all.as_secs_f64() * 1e3
        )
    }
}
