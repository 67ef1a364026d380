//! `cargo bench -p mapgen`: zone filters (dilation + erosion) per δ and all δ at once
//! on a synthetic unorm16 map (default 2048², `MAPGEN_BENCH_SIZE` to change; the
//! issue's 4096² figures come from `mapgen bench --size 4096`).
#![allow(missing_docs)] // criterion_group! generates an undocumented pub fn

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use mapgen::filter::Which;
use mapgen::zones::{encode_heights, zone_maps_stored, zone_specs, DEFAULT_DELTAS};
use mapgen::Border;

fn filters(c: &mut Criterion) {
    let n: usize = std::env::var("MAPGEN_BENCH_SIZE")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2048);
    let heights = mapgen::bench::synthetic(n, n);
    let stored: Vec<u16> = encode_heights(&heights);
    let mut g = c.benchmark_group(format!("zone_filters_{n}"));
    g.sample_size(10);
    for spec in zone_specs(&DEFAULT_DELTAS, n, n) {
        g.bench_with_input(
            BenchmarkId::new("delta", format!("{:.5}", spec.delta)),
            &spec,
            |b, spec| {
                b.iter(|| {
                    zone_maps_stored::<u16>(
                        &stored,
                        n,
                        n,
                        Border::Wrap,
                        std::slice::from_ref(spec),
                        Which::BOTH,
                        &|| {},
                    )
                })
            },
        );
    }
    let specs = zone_specs(&DEFAULT_DELTAS, n, n);
    g.bench_function("all_4_deltas_8_filters", |b| {
        b.iter(|| zone_maps_stored::<u16>(&stored, n, n, Border::Wrap, &specs, Which::BOTH, &|| {}))
    });
    // The previous approach, for comparison: one separable filter per δ, each writing
    // its channel at stride 4 over the whole interleaved output.
    g.bench_function("all_4_deltas_8_filters_per_delta_path", |b| {
        b.iter(|| {
            let c = specs.len();
            let mut dil = vec![0u16; n * n * c];
            let mut ero = vec![0u16; n * n * c];
            let mut scratch = mapgen::filter::FilterScratch::default();
            for (k, s) in specs.iter().enumerate() {
                let mut rows: Vec<(&mut [u16], &mut [u16])> =
                    dil.chunks_mut(n * c).zip(ero.chunks_mut(n * c)).collect();
                mapgen::filter::filter_2d_rows_with(
                    &mut scratch,
                    &stored,
                    n,
                    n,
                    s.rs,
                    s.rt,
                    Border::Wrap,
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
        })
    });
    g.finish();
}

criterion_group!(benches, filters);
criterion_main!(benches);
