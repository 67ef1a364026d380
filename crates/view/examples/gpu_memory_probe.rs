//! Reproducer of the GPU path's memory growth (README "Known defect"): renders a
//! 32² frame of `out/brick` 400 times and prints the RSS every 100.
//! `cargo run --release -p view --example gpu_memory_probe -- time|render`.
//! Seen on lavapipe (Mesa 22.3.6): ≈ 1.4 MB per submission in both modes;
//! caching the bind group and skipping the uniform write did not change it (so
//! it is neither the per-frame bind group nor `write_buffer`); an empty clear
//! pass submitted the same way does not grow at all, so it comes with our draw —
//! possibly llvmpipe re-JITting the fragment shader per draw. Not seen on a real
//! GPU (none was available).

use view::camera::{Camera, CameraSpec};
use view::gpu::{MapEncodings, Offscreen};
use view::march::{MarchParams, Method, Skips};
use view::render::{DebugScales, RenderConfig};
fn rss() -> String {
    std::fs::read_to_string("/proc/self/status")
        .unwrap()
        .lines()
        .find(|l| l.starts_with("VmRSS"))
        .unwrap()
        .to_string()
}
fn main() {
    let mode = std::env::args().nth(1).unwrap();
    let size: u32 = std::env::args()
        .nth(2)
        .map(|v| v.parse().expect("size"))
        .unwrap_or(32);
    let dir = std::path::Path::new("out/brick");
    let s = view::load::load_surface(dir, None).unwrap();
    let m = mapgen::read_manifest(dir).unwrap();
    let mut r = Offscreen::new(&s, &MapEncodings::from_manifest(&m)).unwrap();
    let cam = Camera::new(
        &CameraSpec::Orbit {
            angle_deg: 30.0,
            azimuth_deg: 30.0,
            distance: 1.6,
            fov_deg: 40.0,
        },
        s.width,
        s.height,
        s.depth,
        size,
        size,
    )
    .unwrap();
    let cfg = RenderConfig {
        camera: cam,
        method: Method::Relief,
        params: MarchParams::new(25.0, 2, Skips::Count(0)).unwrap(),
        light: Default::default(),
        debug: None,
    };
    for i in 0..=400 {
        match mode.as_str() {
            "time-per-pass" => {
                let t = r.time_frames_per_pass(&cfg, 1).unwrap();
                if i % 100 == 0 {
                    println!("time {i}: median {:.3} ms at {size}²", t.median_ms);
                }
            }
            "time" => {
                let t = r.time_frames(&cfg, 1).unwrap();
                if i % 100 == 0 {
                    println!("time {i}: median {:.3} ms at {size}²", t.median_ms);
                }
            }
            _ => {
                r.render(&cfg, &DebugScales::default(), false).unwrap();
            }
        }
        if i % 100 == 0 {
            println!("{mode} {i} {}", rss());
        }
    }
}
