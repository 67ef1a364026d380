//! Cone maps (docs/design.md §10): a brute-force oracle judges the stored cones
//! against the surface the renderer reconstructs. For every ray point `p` of a
//! dense grid over the prism (its cone read by the renderer's nearest-texel
//! rule, so the whole footprint and the wrap alias at s = 1 are covered) and
//! every `q` of a finer grid (texel centres and cell edges included), with the
//! bilinear surface of the *stored* heights in f64 and the plain prism L∞
//! distance (no periodic distance, no cells, no pyramid: none of the
//! construction's rules):
//!
//! `M(q) ≤ M(p) + ‖q − p‖∞ / c_stored`.
//!
//! The oracle can fail: cones twice as wide as stored break it on the same maps.

use mapgen::{compute_maps, cone_ratios, Border, BuildOptions, Format, Heightfield, MapKind};
use proptest::prelude::*;

/// docs/design.md §1 in f64 over the stored heights.
fn bilinear(h: &[f32], w: usize, ht: usize, b: Border, s: f64, t: f64) -> f64 {
    let x = s * w as f64 - 0.5;
    let y = t * ht as f64 - 0.5;
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let (i0, j0) = (x0 as i64, y0 as i64);
    let at = |i: i64, j: i64| h[b.resolve(j, ht) * w + b.resolve(i, w)] as f64;
    let top = at(i0, j0) + (at(i0 + 1, j0) - at(i0, j0)) * fx;
    let bot = at(i0, j0 + 1) + (at(i0 + 1, j0 + 1) - at(i0, j0 + 1)) * fx;
    top + (bot - top) * fy
}

/// The renderer's nearest-texel rule (surface.rs `nearest_index`, in f32).
fn nearest(w: usize, ht: usize, b: Border, s: f64, t: f64) -> usize {
    let (s, t) = (s as f32, t as f32);
    let i = b.resolve((s * w as f32).floor() as i64, w);
    let j = b.resolve((t * ht as f32).floor() as i64, ht);
    j * w + i
}

/// The first violation `(p, q, excess)` of the cone condition with the ratio
/// of each texel multiplied by `widen`, or `None`.
fn violation(
    h: &[f32],
    w: usize,
    ht: usize,
    b: Border,
    ratio: &dyn Fn(usize) -> f64,
    widen: f64,
) -> Option<([f64; 2], [f64; 2], f64)> {
    let (np, nq) = (3 * w.max(ht), 6 * w.max(ht));
    let grid = |n: usize| (0..=n).map(move |k| k as f64 / n as f64);
    let qs: Vec<([f64; 2], f64)> = grid(nq)
        .flat_map(|t| grid(nq).map(move |s| [s, t]))
        .map(|q| (q, bilinear(h, w, ht, b, q[0], q[1])))
        .collect();
    for pt in grid(np) {
        for ps in grid(np) {
            let c = ratio(nearest(w, ht, b, ps, pt)) * widen;
            let mp = bilinear(h, w, ht, b, ps, pt);
            for &(q, mq) in &qs {
                let d = (q[0] - ps).abs().max((q[1] - pt).abs());
                let excess = mq - (mp + d / c);
                if excess > 1e-12 {
                    return Some(([ps, pt], q, excess));
                }
            }
        }
    }
    None
}

fn maps_for(
    w: usize,
    h: usize,
    heights: Vec<f32>,
    border: Border,
    format: Format,
) -> (Vec<f32>, mapgen::ConeMap) {
    let hf = Heightfield::from_samples(w, h, heights).unwrap();
    let mut o = BuildOptions::default();
    o.maps = vec![MapKind::HeightNormal, MapKind::Cone];
    o.format = format;
    o.border = border;
    let m = compute_maps(&hf, &o).unwrap();
    (m.heights.unwrap(), m.cone.unwrap())
}

fn formats() -> impl Strategy<Value = Format> {
    prop_oneof![
        Just(Format::Png8),
        Just(Format::Png16),
        Just(Format::Exr16),
        Just(Format::Exr32)
    ]
}

fn borders() -> impl Strategy<Value = Border> {
    prop_oneof![Just(Border::Wrap), Just(Border::Clamp)]
}

/// Heights with plateaus, spikes and noise (kind picks the mix).
fn field(w: usize, h: usize, kind: u8, seed: u64) -> Vec<f32> {
    let mut s = seed | 1;
    (0..w * h)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let u = (s >> 11) as f64 / (1u64 << 53) as f64;
            (match kind % 3 {
                0 => u,
                1 => {
                    if u > 0.85 {
                        1.0
                    } else {
                        0.1 * u
                    }
                }
                _ => (u * 4.0).floor() / 3.0,
            }) as f32
        })
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 40, ..ProptestConfig::default() })]

    #[test]
    fn stored_cones_hold_over_every_footprint(
        w in 1usize..=6,
        h in 1usize..=6,
        kind in 0u8..3,
        seed in any::<u64>(),
        border in borders(),
        format in formats(),
    ) {
        let (hs, cone) = maps_for(w, h, field(w, h, kind, seed), border, format);
        prop_assert_eq!(cone.roots.len(), w * h);
        prop_assert!(cone.roots.iter().all(|r| (0.0..=1.0).contains(r)));
        let ratio = |k: usize| cone.ratio(k) as f64;
        let v = violation(&hs, w, h, border, &ratio, 1.0);
        prop_assert!(v.is_none(), "{w}x{h} {border:?} {format:?}: {v:?}");
    }
}

#[test]
fn the_oracle_fails_for_cones_twice_as_wide() {
    // Every such map must break the doubled cones somewhere: the stored cones
    // are not so loose that the oracle could never fail.
    let mut failures = 0;
    for (k, (w, h)) in [(5usize, 4usize), (6, 6), (3, 5), (4, 4)]
        .into_iter()
        .enumerate()
    {
        for border in [Border::Wrap, Border::Clamp] {
            let (hs, _) = maps_for(w, h, field(w, h, 1, 77 + k as u64), border, Format::Exr32);
            let c = cone_ratios(&hs, w, h, border, &|| {});
            let ratio = |k: usize| c[k];
            assert!(violation(&hs, w, h, border, &ratio, 1.0).is_none());
            if violation(&hs, w, h, border, &ratio, 2.0).is_some() {
                failures += 1;
            }
        }
    }
    assert!(
        failures >= 6,
        "only {failures} of 8 maps broke doubled cones"
    );
}

#[test]
fn one_by_one_and_flat_maps_get_the_widest_cone() {
    for border in [Border::Wrap, Border::Clamp] {
        for format in [Format::Png8, Format::Png16, Format::Exr16, Format::Exr32] {
            let (_, c) = maps_for(1, 1, vec![0.4], border, format);
            assert_eq!(c.roots.len(), 1);
            assert!(c.ratio(0) > 0.99 && c.ratio(0) <= 1.0, "{:?}", c.roots);
            let (_, c) = maps_for(3, 2, vec![1.0; 6], border, format);
            assert!(c.roots.iter().all(|&r| r * r > 0.99), "{:?}", c.roots);
        }
    }
}

#[test]
fn same_bytes_whatever_the_thread_count() {
    let (w, h) = (67, 45);
    let hs = field(w, h, 1, 9);
    let run = |n: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
            .install(|| cone_ratios(&hs, w, h, Border::Wrap, &|| {}))
    };
    let a: Vec<u64> = run(1).iter().map(|v| v.to_bits()).collect();
    let b: Vec<u64> = run(3).iter().map(|v| v.to_bits()).collect();
    assert_eq!(a, b);
}

#[test]
fn progress_ticks_as_announced() {
    let n = std::sync::atomic::AtomicU64::new(0);
    let hs = field(10, 3, 0, 1);
    cone_ratios(&hs, 10, 3, Border::Clamp, &|| {
        n.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    });
    assert_eq!(n.into_inner(), mapgen::CONE_TICKS);
}

#[test]
fn cone_is_built_only_when_asked_and_round_trips_through_a_bundle() {
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (13, 9);
    let hs = field(w, h, 2, 5);
    let mut o = BuildOptions::default();
    o.maps = vec![MapKind::HeightNormal, MapKind::Dilation];
    let hf = Heightfield::from_samples(w, h, hs.clone()).unwrap();
    let out = dir.path().join("plain");
    let m = mapgen::write_bundle(hf.clone(), &out, &o, &|_| {}).unwrap();
    assert!(m.maps.iter().all(|e| e.kind != MapKind::Cone));
    assert!(mapgen::read_bundle(&out).unwrap().maps.cone.is_none());
    assert!(compute_maps(&hf, &o).unwrap().cone.is_none());

    o.maps.push(MapKind::Cone);
    let out = dir.path().join("cone");
    let m = mapgen::write_bundle(hf.clone(), &out, &o, &|_| {}).unwrap();
    let e = m.maps.iter().find(|e| e.kind == MapKind::Cone).unwrap();
    assert_eq!(e.file, "cone.png");
    assert_eq!(e.channels.len(), 1);
    let b = mapgen::read_bundle(&out).unwrap();
    assert_eq!(b.maps.cone, compute_maps(&hf, &o).unwrap().cone);
    mapgen::verify_bundle(&out).unwrap();
}

#[test]
fn a_cone_map_wider_than_the_slope_is_refused() {
    let (w, h) = (6, 5);
    let mut hs = vec![0.0f32; w * h];
    hs[2 * w + 3] = 1.0;
    let forged = mapgen::ConeMap {
        width: w,
        height: h,
        roots: vec![1.0; w * h],
    };
    let v = mapgen::cone_violates_slope(&hs, w, h, Border::Clamp, &forged);
    assert!(v.is_some());
    let honest = mapgen::ConeMap {
        width: w,
        height: h,
        roots: cone_ratios(&hs, w, h, Border::Clamp, &|| {})
            .iter()
            .map(|c| c.sqrt() as f32 * (1.0 - 1e-6))
            .collect(),
    };
    assert!(mapgen::cone_violates_slope(&hs, w, h, Border::Clamp, &honest).is_none());
}
