//! Times the exact tracer: a 512² image of a synthetic 2048² map, rayon over
//! pixels, for a perpendicular, a 60° and a grazing 80° view.
//!
//! `cargo run --release -p safezone-view --example exact_bench [-- MAP_SIZE IMAGE_SIZE [smooth|noise]]`
//!
//! `smooth`: five octaves of sines plus 2 % texel noise; `noise`: uniform
//! per-texel noise (the worst case for the pyramid: every block is tall).

use rayon::prelude::*;
use std::time::Instant;
use view::cpu::ExactTracer;
use view::{Border, PrismRay, Surface};

/// Smooth multi-octave bumps plus a little per-texel noise, in [0, 1].
fn synthetic_map(n: usize, pure_noise: bool) -> Surface {
    let mut state = 0x1234_5678_9abc_def0u64;
    let mut noise = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let tau = std::f64::consts::TAU;
    let mut h = Vec::with_capacity(n * n);
    for j in 0..n {
        for i in 0..n {
            if pure_noise {
                h.push(noise() as f32);
                continue;
            }
            let (s, t) = ((i as f64 + 0.5) / n as f64, (j as f64 + 0.5) / n as f64);
            let mut v = 0.0;
            let mut amp = 0.5;
            for k in 0..5 {
                let f = (2u32 << k) as f64;
                v += amp * (tau * f * s + k as f64).sin() * (tau * f * t + 2.0 * k as f64).cos();
                amp *= 0.5;
            }
            h.push((0.5 + 0.5 * v + 0.02 * (noise() - 0.5)).clamp(0.0, 1.0) as f32);
        }
    }
    Surface::from_heights(n, n, Border::Wrap, h, 0.1)
}

/// Pinhole camera looking at the prism centre from `angle` off the normal.
fn camera_ray(px: usize, py: usize, size: usize, angle_deg: f64) -> Option<PrismRay> {
    let a = angle_deg.to_radians();
    let target = [0.5, 0.5, 0.3];
    let dist = 1.6;
    let eye = [
        target[0],
        target[1] - dist * a.sin(),
        target[2] + dist * a.cos(),
    ];
    let fwd = [target[0] - eye[0], target[1] - eye[1], target[2] - eye[2]];
    let norm = |v: [f64; 3]| {
        let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        [v[0] / l, v[1] / l, v[2] / l]
    };
    let fwd = norm(fwd);
    let right = [1.0, 0.0, 0.0];
    let up = norm([
        right[1] * fwd[2] - right[2] * fwd[1],
        right[2] * fwd[0] - right[0] * fwd[2],
        right[0] * fwd[1] - right[1] * fwd[0],
    ]);
    let half = (40f64.to_radians() / 2.0).tan();
    let u = ((px as f64 + 0.5) / size as f64 * 2.0 - 1.0) * half;
    let v = (1.0 - (py as f64 + 0.5) / size as f64 * 2.0) * half;
    let d = [0, 1, 2].map(|k| fwd[k] + u * right[k] + v * up[k]);
    PrismRay::clip(eye.map(|x| x as f32), d.map(|x| x as f32))
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let num = |k: usize, default: usize| {
        args.get(k)
            .map_or(default, |a| a.parse().expect("sizes are integers"))
    };
    let map = num(0, 2048);
    let size = num(1, 512);
    let pure_noise = match args.get(2).map(String::as_str) {
        None | Some("smooth") => false,
        Some("noise") => true,
        Some(other) => panic!("unknown map kind `{other}` (expected smooth or noise)"),
    };
    let t0 = Instant::now();
    let surf = synthetic_map(map, pure_noise);
    let t_map = t0.elapsed();
    let t0 = Instant::now();
    let tracer = ExactTracer::new(&surf);
    let t_build = t0.elapsed();
    println!(
        "{} map {map}x{map} generated in {:.3}s, ExactTracer::new in {:.3}s, {} rayon threads",
        if pure_noise { "noise" } else { "smooth" },
        t_map.as_secs_f64(),
        t_build.as_secs_f64(),
        rayon::current_num_threads()
    );
    for angle in [0.0, 60.0, 80.0] {
        let rays: Vec<Option<PrismRay>> = (0..size * size)
            .map(|k| camera_ray(k % size, k / size, size, angle))
            .collect();
        let t0 = Instant::now();
        let hits: Vec<_> = rays
            .par_iter()
            .map(|r| r.map(|r| tracer.trace(&r)))
            .collect();
        let dt = t0.elapsed().as_secs_f64();
        let traced = hits.iter().flatten().count();
        let n_hit = hits.iter().flatten().filter(|h| h.hit).count();
        let visited: u64 = hits
            .iter()
            .flatten()
            .map(|h| u64::from(h.cells_visited))
            .sum();
        let max_visited = hits
            .iter()
            .flatten()
            .map(|h| h.cells_visited)
            .max()
            .unwrap_or(0);
        println!(
            "view {angle:>4}°: {size}x{size} image, {traced} rays, {n_hit} hits, {dt:.3}s ({:.2} µs/ray), nodes/ray mean {:.1} max {max_visited}",
            dt * 1e6 / traced.max(1) as f64,
            visited as f64 / traced.max(1) as f64
        );
    }
}
