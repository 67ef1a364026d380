//! End to end on a real bundle (testdata/brick.png through `mapgen::build`):
//! the loader, the zone maps mapgen wrote against the brute-force window
//! filter, the zone-segment safety with mapgen's maps, and the oracle on it
//! (the CLI path is tested in the `mapview` package).

use std::path::{Path, PathBuf};

use crate::common::*;
use view::cpu::march;
use view::low_level::march::{zones_segment, EndState};
use view::{MarchParams, Method, Skips};

fn brick_bundle(dir: &Path) -> PathBuf {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../testdata/brick.png");
    let out = dir.join("brick");
    let opts = mapgen::BuildOptions::default();
    mapgen::build(&src, &out, &opts, &|_| {}).expect("mapgen builds the brick bundle");
    out
}

#[test]
fn brick_bundle_loads_renders_and_its_zones_are_safe() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = brick_bundle(tmp.path());
    let s = view::load_surface(&dir, None).unwrap();
    assert_eq!((s.width, s.height), (512, 512));
    let dil = s.dilation.as_ref().expect("default bundle has dilation");
    let ero = s.erosion.as_ref().expect("default bundle has erosion");
    assert_eq!(dil.deltas.len(), 4);

    // mapgen's zone texels bound the brute-force window max/min (spot checks:
    // the full brute force over 512² × 4 windows is too slow for a test).
    for k in 0..300usize {
        let i = (k * 7919) % 512;
        let j = (k * 104_729 + 13) % 512;
        for (c, &d) in dil.deltas.iter().enumerate() {
            let r = (d as f64 * 512.0 + 0.5).ceil() as i64;
            let (mut mx, mut mn) = (f32::NEG_INFINITY, f32::INFINITY);
            for dj in -r..=r {
                for di in -r..=r {
                    let h = s.texel(i as i64 + di, j as i64 + dj);
                    mx = mx.max(h);
                    mn = mn.min(h);
                }
            }
            assert!(
                dil.texels[j * 512 + i][c] >= mx,
                "dilation at ({i},{j}) ch {c}"
            );
            assert!(
                ero.texels[j * 512 + i][c] <= mn,
                "erosion at ({i},{j}) ch {c}"
            );
        }
    }

    // Zone-segment safety with mapgen's maps, against the f64 referee.
    let mut checked = 0;
    for k in 0..400u32 {
        let a = (k as f32 * 0.618_034).fract();
        let b = (k as f32 * 0.414_213_5).fract();
        let ang = (k % 7) as f32 * 0.2;
        let dir = [
            ang.cos() * (0.1 + a),
            ang.sin() * (0.1 + b),
            -1.0 + 0.9 * ((k % 5) as f32 / 5.0),
        ];
        let dir = if k % 11 == 0 { [0.0, 0.0, -1.0] } else { dir };
        let Some(ray) = view::PrismRay::clip([a, b, 1.0], dir) else {
            continue;
        };
        for skips in [Skips::Count(1), Skips::Count(2), Skips::UntilNoProgress] {
            let seg = zones_segment(&s, &ray, skips);
            if seg.entered_below {
                continue;
            }
            let f0 = f64_at(&s, &ray, 0.0);
            let (lo, _) = f_range(&s, &ray, 0.0, seg.alpha1 as f64);
            assert!(
                lo >= f0.min(0.0) - 1e-12,
                "forward skip passes below: {seg:?}"
            );
            if seg.backward > 0 && !seg.empty {
                let (lo, hi) = f_range(&s, &ray, seg.alpha2 as f64, ray.alpha_exit as f64);
                match seg.end {
                    EndState::Above => assert!(lo > -1e-12, "{seg:?}"),
                    _ => assert!(hi < 1e-12, "{seg:?}"),
                }
            }
            if let Some(h) = first_hit(&s, &ray) {
                assert!(
                    !seg.empty && seg.alpha1 as f64 <= h + 1e-12 && h <= seg.alpha2 as f64 + 1e-12
                );
                checked += 1;
            }
        }
        // Zones sample linear's grid minus the skipped (empty) parts, so they
        // find the same first grid sample below the surface and refine inside
        // its grid interval; exact agrees with the referee.
        let p = MarchParams::new(512.0, 8, Skips::Count(2)).unwrap();
        let z = march(&s, &ray, Method::Zones, &p);
        let l = march(&s, &ray, Method::Linear, &p);
        assert_eq!(z.hit, l.hit, "zones {z:?} linear {l:?}");
        if l.hit {
            assert!(
                z.alpha <= l.alpha && z.alpha >= l.alpha - 1.0 / 512.0 - 1e-6,
                "zones {z:?} linear {l:?}"
            );
        }
        let e = march(&s, &ray, Method::Exact, &p);
        match first_hit(&s, &ray) {
            Some(h) => assert!(
                e.hit && (e.alpha as f64 - h).abs() < 1e-5,
                "exact {e:?} vs referee {h}"
            ),
            None => assert!(!e.hit, "exact {e:?} vs referee miss"),
        }
    }
    assert!(checked > 300, "only {checked} rays had a hit");
}
