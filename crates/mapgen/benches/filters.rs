//! `cargo bench -p mapgen`: zone filters (dilation + erosion) per δ and all δ at once
//! on a synthetic unorm16 map (default 2048², `MAPGEN_BENCH_SIZE` to change; the
//! issue's 4096² figures come from `mapgen bench --size 4096`).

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
    g.finish();
}

criterion_group!(benches, filters);
criterion_main!(benches);
