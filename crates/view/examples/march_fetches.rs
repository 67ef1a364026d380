//! Fetch counts per pixel and CPU render times of the marchers on a bundle.
//!
//! `cargo run --release -p safezone-view --example march_fetches -- BUNDLE [SIZE] [SAMPLES]`
//!
//! For a perpendicular (0°) and a 60° orbit view, prints per method the mean
//! and 99th percentile of height, zone and total fetches over the pixels whose
//! ray meets the prism, the hit count, and the wall time of `render_cpu`
//! (shaded, all threads). Speed is measured here, never asserted in tests.

use std::time::Instant;

use view::cpu::render_cpu;
use view::load_surface;
use view::Light;
use view::RenderConfig;
use view::{Camera, CameraSpec};
use view::{MarchParams, Method, Skips};

fn p99(mut v: Vec<u32>) -> u32 {
    if v.is_empty() {
        return 0;
    }
    v.sort_unstable();
    v[((v.len() - 1) as f64 * 0.99).round() as usize]
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let bundle = args
        .get(1)
        .ok_or_else(|| anyhow::anyhow!("usage: march_fetches BUNDLE [SIZE] [SAMPLES]"))?;
    let size: u32 = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(512);
    let samples: f32 = args.get(3).map(|s| s.parse()).transpose()?.unwrap_or(75.0);
    let surface = load_surface(std::path::Path::new(bundle), None)?;
    println!(
        "bundle {bundle}: {}x{} depth {} deltas {:?}; image {size}x{size}, {samples} samples/unit, refine 8, threads {}",
        surface.width,
        surface.height,
        surface.depth,
        surface.dilation.as_ref().map(|d| d.deltas.clone()).unwrap_or_default(),
        rayon::current_num_threads()
    );
    let methods: [(&str, Method, Skips); 7] = [
        ("linear", Method::Linear, Skips::Count(0)),
        ("pom", Method::Pom, Skips::Count(0)),
        ("relief", Method::Relief, Skips::Count(0)),
        ("zones-0", Method::Zones, Skips::Count(0)),
        ("zones-1", Method::Zones, Skips::Count(1)),
        ("zones-2", Method::Zones, Skips::Count(2)),
        ("zones-max", Method::Zones, Skips::UntilNoProgress),
    ];
    for angle in [0.0f32, 60.0] {
        let spec = CameraSpec::Orbit {
            angle_deg: angle,
            azimuth_deg: -90.0,
            distance: 1.6,
            fov_deg: 40.0,
        };
        let camera = Camera::new(
            &spec,
            surface.width,
            surface.height,
            surface.depth,
            size,
            size,
        )?;
        println!("\nview {angle}°");
        println!(
            "{:<10} {:>9} {:>6} {:>9} {:>6} {:>9} {:>6} {:>8} {:>8}",
            "method", "height", "p99", "zone", "p99", "total", "p99", "hits", "time_s"
        );
        let mut runs = methods
            .iter()
            .map(|&(n, m, s)| (n, m, s))
            .collect::<Vec<_>>();
        runs.push(("exact", Method::Exact, Skips::Count(0)));
        for (name, method, skips) in runs {
            let cfg = RenderConfig {
                camera,
                method,
                params: MarchParams::new(samples, 8, skips)?,
                light: Light::default(),
                debug: None,
            };
            let t = Instant::now();
            let frame = render_cpu(&surface, &cfg);
            let secs = t.elapsed().as_secs_f64();
            let inside: Vec<_> = frame.hits.iter().filter(|h| h.in_prism).collect();
            let n = inside.len().max(1) as f64;
            let hf: Vec<u32> = inside.iter().map(|h| h.height_fetches).collect();
            let zf: Vec<u32> = inside.iter().map(|h| h.zone_fetches).collect();
            let tf: Vec<u32> = inside.iter().map(|h| h.fetches()).collect();
            let mean = |v: &[u32]| v.iter().map(|&x| x as f64).sum::<f64>() / n;
            println!(
                "{:<10} {:>9.2} {:>6} {:>9.2} {:>6} {:>9.2} {:>6} {:>8} {:>8.3}",
                name,
                mean(&hf),
                p99(hf.clone()),
                mean(&zf),
                p99(zf.clone()),
                mean(&tf),
                p99(tf.clone()),
                inside.iter().filter(|h| h.hit).count(),
                secs
            );
        }
    }
    Ok(())
}
