//! Fetches per pixel of `combined` against `maxmip` and `zones` on bundles,
//! with its agreement with the exact oracle (docs/combined.md).
//!
//! `cargo run --release -p safezone-view --example combined_fetches -- BUNDLE... [--size N]`
//!
//! For orbit views at 0°, 15°, 30°, 45° and 60° (azimuth −90°, distance 1.6,
//! fov 40°), prints per method the mean height, zone and total fetches over
//! the pixels whose ray meets the prism, the slowest lane of 4×2 and 8×4
//! pixel groups relative to the mean (divergence), and the pixels that
//! disagree with `exact` (hit/miss, or |Δα| > 1e-4). `combined` is also run
//! without the zone maps (its entry step is then the cone's) and with the
//! pyramid alone (the walk's savings only). Counts are exact and machine-independent; no time is
//! measured.

use view::cpu::trace_pixels;
use view::load_surface;
use view::HitRecord;
use view::{Camera, CameraSpec};
use view::{Certificates, MarchParams, Method, Skips};

/// Mean over groups of `gw × gh` pixels of the group's largest fetch count
/// (pixels outside the prism count 0), divided by the mean over the pixels
/// in the prism: how much the slowest lane of a SIMD group costs.
fn slowest_lane(hits: &[HitRecord], w: usize, h: usize, gw: usize, gh: usize, mean: f64) -> f64 {
    let (mut sum, mut n) = (0.0f64, 0usize);
    for gy in (0..h).step_by(gh) {
        for gx in (0..w).step_by(gw) {
            let mut m = 0u32;
            let mut any = false;
            for y in gy..(gy + gh).min(h) {
                for x in gx..(gx + gw).min(w) {
                    let r = &hits[y * w + x];
                    if r.in_prism {
                        any = true;
                        m = m.max(r.fetches());
                    }
                }
            }
            if any {
                sum += f64::from(m);
                n += 1;
            }
        }
    }
    if n == 0 || mean == 0.0 {
        return 0.0;
    }
    sum / n as f64 / mean
}

fn main() -> anyhow::Result<()> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let mut size = 128u32;
    if let Some(i) = args.iter().position(|a| a == "--size") {
        size = args
            .get(i + 1)
            .ok_or_else(|| anyhow::anyhow!("--size N"))?
            .parse()?;
        args.drain(i..i + 2);
    }
    if args.is_empty() {
        anyhow::bail!("usage: combined_fetches BUNDLE... [--size N]");
    }
    let combined = MarchParams::new(75.0, 0, Skips::Count(0))?.with_certificates(Certificates::All);
    for bundle in &args {
        let full = load_surface(std::path::Path::new(bundle), None)?;
        anyhow::ensure!(
            full.maxmip.is_some() && full.dilation.is_some() && full.cone.is_some(),
            "{bundle}: build it with --maps height-normal,dilation,erosion,maxmip,cone"
        );
        let mut no_zones = full.clone();
        no_zones.dilation = None;
        no_zones.erosion = None;
        let mut pyramid = no_zones.clone();
        pyramid.cone = None;
        println!(
            "\n## {bundle}: {}x{} {:?} depth {} deltas {:?}; {size}x{size} pixels",
            full.width,
            full.height,
            full.border,
            full.depth,
            full.dilation
                .as_ref()
                .map(|d| d.deltas.clone())
                .unwrap_or_default()
        );
        println!(
            "\n| view | method | height | zone | total | × maxmip | lane 4×2 | lane 8×4 | ≠ exact |"
        );
        println!("|---|---|---|---|---|---|---|---|---|");
        for angle in [0.0f32, 15.0, 30.0, 45.0, 60.0] {
            let spec = CameraSpec::Orbit {
                angle_deg: angle,
                azimuth_deg: -90.0,
                distance: 1.6,
                fov_deg: 40.0,
            };
            let cam = Camera::new(&spec, full.width, full.height, full.depth, size, size)?;
            let exact = trace_pixels(&full, &cam, Method::Exact, &combined);
            let runs: Vec<(&str, &view::Surface, Method, MarchParams)> = vec![
                (
                    "maxmip",
                    &full,
                    Method::MaxMip,
                    MarchParams::new(75.0, 0, Skips::Count(0))?,
                ),
                ("combined", &full, Method::MaxMip, combined),
                (
                    "combined, cone, no zones",
                    &no_zones,
                    Method::MaxMip,
                    combined,
                ),
                ("combined, pyramid only", &pyramid, Method::MaxMip, combined),
                (
                    "zones s75 r2 k1",
                    &full,
                    Method::Zones,
                    MarchParams::new(75.0, 2, Skips::Count(1))?,
                ),
                (
                    "zones s75 r8 k2",
                    &full,
                    Method::Zones,
                    MarchParams::new(75.0, 8, Skips::Count(2))?,
                ),
            ];
            let mut base = 0.0;
            for (name, s, method, params) in runs {
                let hits = trace_pixels(s, &cam, method, &params);
                let inside: Vec<_> = hits.iter().filter(|h| h.in_prism).collect();
                let n = inside.len().max(1) as f64;
                let hf = inside
                    .iter()
                    .map(|h| f64::from(h.height_fetches))
                    .sum::<f64>()
                    / n;
                let zf = inside
                    .iter()
                    .map(|h| f64::from(h.zone_fetches))
                    .sum::<f64>()
                    / n;
                let total = hf + zf;
                if name == "maxmip" {
                    base = total;
                }
                let wrong = hits
                    .iter()
                    .zip(&exact)
                    .filter(|(a, b)| {
                        a.in_prism
                            && (a.hit != b.hit
                                || (a.hit
                                    && (f64::from(a.alpha) - f64::from(b.alpha)).abs() > 1e-4))
                    })
                    .count();
                let capped = inside.iter().filter(|h| h.capped).count();
                let (w, h) = (size as usize, size as usize);
                println!(
                    "| {angle}° | {name} | {hf:.2} | {zf:.2} | {total:.2} | {:.2} | {:.2} | {:.2} | {wrong}{} |",
                    total / base,
                    slowest_lane(&hits, w, h, 4, 2, total),
                    slowest_lane(&hits, w, h, 8, 4, total),
                    if capped > 0 {
                        format!(" ({capped} capped)")
                    } else {
                        String::new()
                    }
                );
            }
        }
    }
    Ok(())
}
