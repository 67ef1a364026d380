//! Reproducer of the GPU path's memory growth (README "Known defect"): renders a
//! frame of `out/brick` (32² or the size given) 400 times and prints the RSS
//! every 100.
//! `cargo run --release -p safezone-view --example gpu_memory_probe -- time|time-per-pass|render [SIZE]`.
//! On lavapipe (Mesa 22.3.6) every pipeline bind compiles the fragment shader
//! anew with its uniforms inlined and keeps it (≈ 1.4 MB; bisected by the
//! `lavapipe_leak` example): `render` and `time-per-pass` bind once per frame
//! (`time-per-pass` 2 frames per call: 2.8 MB, and its times include the
//! ≈ 7 ms compilation), `time` (`Offscreen::time_frames`, draws of one pass
//! timed between draws) once per call and without the compilation in the
//! times. Not seen on a real GPU (none was available).

use view::gpu::{MapEncodings, Offscreen};
use view::{Camera, CameraSpec};
use view::{DebugScales, RenderConfig};
use view::{MarchParams, Method, Skips};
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
    let s = view::load_surface(dir, None).unwrap();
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
