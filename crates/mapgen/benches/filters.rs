//! `cargo bench -p safezone-mapgen`: zone filters (dilation + erosion) per δ and all δ at once
//! on a synthetic unorm16 map (default 2048², `MAPGEN_BENCH_SIZE` to change; the
//! issue's 4096² figures come from `mapgen bench --size 4096`).
#![allow(missing_docs)] // criterion_group! generates an undocumented pub fn

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use mapgen::bench::{store_unorm16, synthetic, zone_filters_u16, zone_filters_u16_per_delta};
use mapgen::{Border, DEFAULT_DELTAS};

fn filters(c: &mut Criterion) {
    let n: usize = std::env::var("MAPGEN_BENCH_SIZE")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2048);
    let stored = store_unorm16(&synthetic(n, n));
    let mut g = c.benchmark_group(format!("zone_filters_{n}"));
    g.sample_size(10);
    for delta in DEFAULT_DELTAS {
        g.bench_with_input(
            BenchmarkId::new("delta", format!("{delta:.5}")),
            &delta,
            |b, &delta| b.iter(|| zone_filters_u16(&stored, n, n, Border::Wrap, &[delta])),
        );
    }
    g.bench_function("all_4_deltas_8_filters", |b| {
        b.iter(|| zone_filters_u16(&stored, n, n, Border::Wrap, &DEFAULT_DELTAS))
    });
    // The previous approach, for comparison: one separable filter per δ, each writing
    // its channel at stride 4 over the whole interleaved output.
    g.bench_function("all_4_deltas_8_filters_per_delta_path", |b| {
        b.iter(|| zone_filters_u16_per_delta(&stored, n, n, Border::Wrap, &DEFAULT_DELTAS))
    });
    g.finish();
}

criterion_group!(benches, filters);
criterion_main!(benches);
