//! The embedding example (`examples/embed.rs`) rendered headless: each tile of
//! the program's one pass against the CPU reference of that tile, and the
//! program's box against the tiles through the shared depth buffer.
//!
//! Criteria, per draw (the pixels the CPU reference of that draw hits,
//! outside the box and the other draws; two of the three draws are two slots
//! of one renderer, prepared before the one submission), the same as
//! `gpu_agreement.rs` for one surface, because a draw is rendered with
//! exactly the configuration the CPU renders (`Scene::draw_config`: the
//! program's camera with the draw's model transform folded in,
//! `Camera::with_model`):
//!
//! * coverage: drawn (not the clear colour) vs. the CPU's hit, differing on at
//!   most 1e-3 of the pixels outside the box (the end-to-end hit/miss
//!   criterion (C) of `gpu_agreement.rs`: rays that differ by ulps may flip a
//!   sample decision, rarely);
//! * colour: ≥ 99% of the common pixels within 2 levels in every channel and
//!   RGB RMSE ≤ 4 levels (the shaded-image criterion of
//!   `shaded_and_debug_images_agree`: 8-bit rounding of the same f32 shading,
//!   plus the rare flipped pixel).
//!
//! Depth: where the box and a tile's hit share a pixel, the nearer one along
//! the pixel's world ray (the box by a slab test, the tile by its CPU hit
//! point mapped through the model transform) must be the one drawn, on ≥ 99%
//! of the pixels whose two distances differ by more than 1% (the GPU's tile
//! depth comes from its own ray and f32 matrices; the box and the surface
//! cross, so pixels near the crossing are left out), and both outcomes must
//! occur (the box is partly sunk into the tile).

#[path = "../../examples/embed.rs"]
#[allow(dead_code)]
pub(crate) mod embed;

use embed::{Layers, CLEAR};
use view::cpu::render_cpu;
use view::low_level::camera::world_to_prism;

const W: u32 = 256;
const H: u32 = 160;

fn require_gpu() -> bool {
    std::env::var("SAFEZONE_REQUIRE_GPU").is_ok_and(|v| v == "1")
}

fn write_png(name: &str, rgba: &[u8]) {
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    embed::write_png(&dir.join(name), W, H, rgba).unwrap();
    eprintln!("wrote {name} to {}", dir.display());
}

/// Parameter along `d` where the ray `o + t·d` enters the box (`None`: misses).
fn box_entry(o: [f32; 3], d: [f32; 3], lo: [f32; 3], hi: [f32; 3]) -> Option<f64> {
    let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
    for k in 0..3 {
        let (o, d) = (o[k] as f64, d[k] as f64);
        if d == 0.0 {
            if o < lo[k] as f64 || o > hi[k] as f64 {
                return None;
            }
            continue;
        }
        let (a, b) = ((lo[k] as f64 - o) / d, (hi[k] as f64 - o) / d);
        t0 = t0.max(a.min(b));
        t1 = t1.min(a.max(b));
    }
    (t0 <= t1).then_some(t0)
}

#[test]
#[cfg_attr(
    not(safezone_gpu),
    ignore = "no Vulkan driver found at build time (see crates/view/build.rs)"
)]
fn embedded_tiles_agree_with_the_cpu_and_share_the_depth_buffer() {
    let dir = tempfile::tempdir().unwrap();
    let scene = embed::scene(dir.path(), W, H).unwrap();
    let (adapter, device, queue) = match embed::open_device() {
        Ok(d) => d,
        Err(e) if !require_gpu() => {
            eprintln!("skipped: no adapter ({e})");
            return;
        }
        Err(e) => panic!("no GPU device: {e}"),
    };
    let all = Layers {
        tiles: true,
        mesh: true,
    };
    let full = embed::render(&adapter, &device, &queue, &scene, all).unwrap();
    let mesh_only = embed::render(
        &adapter,
        &device,
        &queue,
        &scene,
        Layers {
            tiles: false,
            mesh: true,
        },
    )
    .unwrap();
    let cpu: Vec<_> = (0..scene.draws.len())
        .map(|k| {
            let surface = &scene.tiles[scene.draws[k].tile].surface;
            render_cpu(surface, &scene.draw_config(k).unwrap())
        })
        .collect();
    let n = (W * H) as usize;
    let px = |img: &[u8], i: usize| -> [u8; 4] { img[i * 4..i * 4 + 4].try_into().unwrap() };
    let in_mesh = |i: usize| px(&mesh_only, i) != CLEAR;
    assert!((0..n).any(in_mesh), "the box is in view");

    let mut failures = Vec::new();
    let mut diff = vec![0u8; n * 4];
    for d in diff.chunks_exact_mut(4) {
        d[3] = 255;
    }
    // Coverage, outside the box.
    let outside: Vec<usize> = (0..n).filter(|&i| !in_mesh(i)).collect();
    let mut coverage_mismatch = 0;
    for &i in &outside {
        let drawn = px(&full, i) != CLEAR;
        let hit = cpu.iter().any(|f| f.hits[i].hit);
        if drawn != hit {
            coverage_mismatch += 1;
            diff[i * 4..i * 4 + 3].copy_from_slice(&[255, 160, 0]);
        }
    }
    eprintln!(
        "coverage: {coverage_mismatch} of {} px differ",
        outside.len()
    );
    if coverage_mismatch as f64 > 1e-3 * outside.len() as f64 {
        failures.push(format!(
            "coverage differs on {coverage_mismatch} of {} px",
            outside.len()
        ));
    }
    // Colour, per draw.
    for (k, f) in cpu.iter().enumerate() {
        let (mut common, mut close, mut sq) = (0usize, 0usize, 0f64);
        for &i in &outside {
            let alone = cpu
                .iter()
                .enumerate()
                .all(|(j, g)| j == k || !g.hits[i].hit);
            if !(f.hits[i].hit && alone && px(&full, i) != CLEAR) {
                continue;
            }
            common += 1;
            let (a, b) = (&f.rgba[i * 4..i * 4 + 3], &full[i * 4..i * 4 + 3]);
            let worst = a.iter().zip(b).map(|(x, y)| x.abs_diff(*y)).max().unwrap();
            if worst <= 2 {
                close += 1;
            } else {
                diff[i * 4..i * 4 + 3].copy_from_slice(&[255, 0, 0]);
            }
            sq += a
                .iter()
                .zip(b)
                .map(|(x, y)| (*x as f64 - *y as f64).powi(2))
                .sum::<f64>()
                / 3.0;
        }
        let rmse = (sq / common.max(1) as f64).sqrt();
        eprintln!("draw {k}: {common} common px, {close} within 2 levels, RMSE {rmse:.3}");
        if common < 300 || (close as f64) < 0.99 * common as f64 || rmse > 4.0 {
            failures.push(format!(
                "draw {k}: {close}/{common} within 2 levels, RMSE {rmse:.3}"
            ));
        }
    }
    // Depth: the box against the tiles.
    let (mut box_wins, mut tile_wins, mut wrong) = (0usize, 0usize, 0usize);
    for i in (0..n).filter(|&i| in_mesh(i)) {
        let (x, y) = ((i % W as usize) as u32, (i / W as usize) as u32);
        let (o, d) = scene.camera.pixel_ray(x, y, W, H);
        let Some(t_box) = box_entry(o, d, scene.box_min, scene.box_max) else {
            continue;
        };
        for (k, f) in cpu.iter().enumerate() {
            let h = &f.hits[i];
            if !h.hit {
                continue;
            }
            let t = &scene.draws[k];
            let surface = &scene.tiles[t.tile].surface;
            let s = world_to_prism(surface.width, surface.height, surface.depth);
            let local = [
                h.point[0] as f64 / s[0] as f64,
                h.point[1] as f64 / s[1] as f64,
                h.point[2] as f64 / s[2] as f64,
            ];
            let m = t.model.map(|c| c.map(|v| v as f64));
            let world: Vec<f64> = (0..3)
                .map(|r| m[0][r] * local[0] + m[1][r] * local[1] + m[2][r] * local[2] + m[3][r])
                .collect();
            let dd: f64 = d.iter().map(|v| (*v as f64).powi(2)).sum();
            let t_tile = (0..3)
                .map(|r| (world[r] - o[r] as f64) * d[r] as f64)
                .sum::<f64>()
                / dd;
            if (t_tile - t_box).abs() <= 0.01 * t_box.abs().max(t_tile.abs()) {
                continue;
            }
            let shown_box = px(&full, i) == px(&mesh_only, i);
            if t_box < t_tile {
                box_wins += 1;
                if !shown_box {
                    wrong += 1;
                    diff[i * 4..i * 4 + 3].copy_from_slice(&[0, 255, 255]);
                }
            } else {
                tile_wins += 1;
                if shown_box {
                    wrong += 1;
                    diff[i * 4..i * 4 + 3].copy_from_slice(&[255, 0, 255]);
                }
            }
        }
    }
    eprintln!(
        "depth: box nearer on {box_wins} px, tile nearer on {tile_wins} px, {wrong} drawn wrong"
    );
    if box_wins < 10 || tile_wins < 10 || wrong as f64 > 0.01 * (box_wins + tile_wins) as f64 {
        failures.push(format!(
            "depth order: box nearer {box_wins}, tile nearer {tile_wins}, wrong {wrong}"
        ));
    }
    if !failures.is_empty() {
        write_png("embed-actual.png", &full);
        write_png("embed-difference.png", &diff);
    }
    assert!(failures.is_empty(), "embedding:\n{}", failures.join("\n"));
}
