//! Depth composition (issue 11, item 5): the embedding example's one pass —
//! displaced tiles writing their hit's depth (`frag_depth`) and a plain
//! rasterized box that pierces tile 1's displaced surface — against a CPU
//! reference of the visible surface, pixel for pixel.
//!
//! CPU reference, per pixel of the program's camera: the box by an exact f64
//! slab test of the pixel's world ray, its depth the projection of the entry
//! point by the program's `view_proj`; each tile by its CPU marcher
//! (`render_cpu` of the draw's configuration), its depth
//! `HitRecord::depth` (the hit point through the tile's `view_proj`, the
//! formula the fragment uses). The visible surface is the one of smaller
//! depth. GPU: which layer the one-pass image shows, from three renders
//! (box only, tiles only, both): "box" where both equals box-only and not
//! tiles-only, "tile" where it equals tiles-only and not box-only.
//!
//! Left out, and counted:
//! * pixels where the GPU's tiles-only coverage differs from the CPU's hits
//!   (the coverage criterion of `embed_example`, ≤ 1e-3 of the pixels);
//! * pixels where both images show the same colour (undecidable);
//! * the tolerance band: `|z_box − z_tile| ≤ ε`, with
//!   `ε = |∂z/∂α|·δα + 2⁻²⁰` per pixel. `δα = Δ + reach·2⁻¹⁷` bounds how far
//!   the GPU's tile hit may lie from the CPU's along the ray: the ray
//!   difference end to end (`TAU_RAY` of `gpu_agreement`, `reach` the
//!   largest prism coordinate of the eye) and one sample step `Δ` for a
//!   flipped sample or bisection decision (relief's hit moves by at most the
//!   bracket it was decided in, ≤ Δ). `2⁻²⁰` (16 ulp of a depth near 1)
//!   covers the f32 projection of the box's vertices, the rasterizer's depth
//!   interpolation and the f32 projection of the hit.
//!
//! Outside the band every decided pixel must match: zero mismatches.

use crate::embed_example::embed::{self, Layers, CLEAR};
use view::cpu::render_cpu;
use view::low_level::camera::world_to_prism;

const W: u32 = 256;
const H: u32 = 160;

fn require_gpu() -> bool {
    std::env::var("SAFEZONE_REQUIRE_GPU").is_ok_and(|v| v == "1")
}

/// Parameter along `d` where the ray `o + t·d` enters the box (`None`: misses).
fn box_entry(o: [f64; 3], d: [f64; 3], lo: [f32; 3], hi: [f32; 3]) -> Option<f64> {
    let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
    for k in 0..3 {
        if d[k] == 0.0 {
            if o[k] < lo[k] as f64 || o[k] > hi[k] as f64 {
                return None;
            }
            continue;
        }
        let (a, b) = ((lo[k] as f64 - o[k]) / d[k], (hi[k] as f64 - o[k]) / d[k]);
        t0 = t0.max(a.min(b));
        t1 = t1.min(a.max(b));
    }
    (t0 <= t1).then_some(t0)
}

/// `clip.z / clip.w` of world point `p` under the column-major f32 matrix `m`, in f64.
fn ndc_z(m: &[[f32; 4]; 4], p: [f64; 3]) -> f64 {
    let q = [p[0], p[1], p[2], 1.0];
    let row = |r: usize| (0..4).map(|c| m[c][r] as f64 * q[c]).sum::<f64>();
    row(2) / row(3)
}

#[test]
#[cfg_attr(
    not(safezone_gpu),
    ignore = "no Vulkan driver found at build time (see crates/view/build.rs)"
)]
fn box_piercing_a_displaced_tile_composes_pixel_for_pixel() {
    let dir = tempfile::tempdir().unwrap();
    let mut scene = embed::scene(dir.path(), W, H).unwrap();
    // A flatter, wider box than the example's, sunk into tile 1's bumps (world
    // heights 0 … 0.108 there) so that the crossing curve is long.
    scene.box_min = [0.3, -0.5, 0.0];
    scene.box_max = [0.8, -0.15, 0.055];
    let (adapter, device, queue) = match embed::open_device() {
        Ok(d) => d,
        Err(e) if !require_gpu() => {
            eprintln!("skipped: no adapter ({e})");
            return;
        }
        Err(e) => panic!("no GPU device: {e}"),
    };
    let layers = |tiles, mesh| Layers { tiles, mesh };
    let render = |l| embed::render(&adapter, &device, &queue, &scene, l).unwrap();
    let (full, mesh_only, tiles_only) = (
        render(layers(true, true)),
        render(layers(false, true)),
        render(layers(true, false)),
    );
    let cpu: Vec<_> = (0..scene.draws.len())
        .map(|k| {
            let surface = &scene.tiles[scene.draws[k].tile].surface;
            render_cpu(surface, &scene.draw_config(k).unwrap())
        })
        .collect();
    let program_vp = scene.camera.view_proj().unwrap();
    let n = (W * H) as usize;
    let px = |img: &[u8], i: usize| -> [u8; 4] { img[i * 4..i * 4 + 4].try_into().unwrap() };
    let (mut coverage_flips, mut undecided, mut in_band, mut decided, mut mismatched) =
        (0usize, 0usize, 0usize, 0usize, 0usize);
    let (mut box_wins, mut tile_wins) = (0usize, 0usize);
    let mut diff = vec![0u8; n * 4];
    for i in 0..n {
        diff[i * 4 + 3] = 255;
        let (x, y) = ((i % W as usize) as u32, (i / W as usize) as u32);
        let (o, d) = scene.camera.pixel_ray(x, y, W, H);
        let (o, d) = (o.map(f64::from), d.map(f64::from));
        let z_box = box_entry(o, d, scene.box_min, scene.box_max).map(|t| {
            let p = [o[0] + t * d[0], o[1] + t * d[1], o[2] + t * d[2]];
            ndc_z(&program_vp, p)
        });
        // The nearest tile hit and its band.
        let mut tile: Option<(f64, f64)> = None;
        for (k, f) in cpu.iter().enumerate() {
            let h = &f.hits[i];
            if !h.hit {
                continue;
            }
            let draw = &scene.draws[k];
            let s = &scene.tiles[draw.tile].surface;
            let cfg = scene.draw_config(k).unwrap();
            let vp = cfg.camera.view_proj().unwrap();
            let scale = world_to_prism(s.width, s.height, s.depth);
            let reach = cfg
                .camera
                .pixel_ray(x, y, W, H)
                .0
                .iter()
                .zip(scale)
                .map(|(v, k)| (v * k).abs() as f64)
                .fold(0.0, f64::max);
            let da = draw.params.delta() as f64 + reach / 131072.0;
            let local = |a: f64| {
                let p = [0, 1, 2].map(|c| h.point[c] as f64 + a * h.dir[c] as f64);
                ndc_z(&vp, [0, 1, 2].map(|c| p[c] / scale[c] as f64))
            };
            let z = h.depth as f64;
            let eps = (local(da) - local(0.0))
                .abs()
                .max((local(-da) - local(0.0)).abs())
                + 1.0 / (1u64 << 20) as f64;
            if tile.is_none_or(|(zt, _)| z < zt) {
                tile = Some((z, eps));
            }
        }
        let gpu_tile_drawn = px(&tiles_only, i) != CLEAR;
        if gpu_tile_drawn != tile.is_some() {
            coverage_flips += 1;
            diff[i * 4..i * 4 + 3].copy_from_slice(&[255, 160, 0]);
            continue;
        }
        let cpu_id = match (z_box, tile) {
            (None, None) => continue,
            (Some(_), None) => 'b',
            (None, Some(_)) => 't',
            (Some(zb), Some((zt, eps))) => {
                if (zb - zt).abs() <= eps {
                    in_band += 1;
                    diff[i * 4..i * 4 + 3].copy_from_slice(&[90, 90, 90]);
                    continue;
                }
                if zb < zt {
                    box_wins += 1;
                    'b'
                } else {
                    tile_wins += 1;
                    't'
                }
            }
        };
        let (f, m, t) = (px(&full, i), px(&mesh_only, i), px(&tiles_only, i));
        let gpu_id = if f == m && f != t {
            'b'
        } else if f == t && f != m {
            't'
        } else {
            undecided += 1;
            continue;
        };
        decided += 1;
        if gpu_id != cpu_id {
            mismatched += 1;
            diff[i * 4..i * 4 + 3].copy_from_slice(&[255, 0, 255]);
        }
    }
    eprintln!(
        "composition: {decided} px decided ({box_wins} box nearer, {tile_wins} tile nearer where both), \
         {mismatched} mismatched, {in_band} in the band, {undecided} undecidable, {coverage_flips} coverage flips"
    );
    let mut failures = Vec::new();
    if coverage_flips as f64 > 1e-3 * n as f64 {
        failures.push(format!("{coverage_flips} coverage flips"));
    }
    if mismatched > 0 {
        failures.push(format!("{mismatched} pixels show the wrong surface"));
    }
    if box_wins < 100 || tile_wins < 100 {
        failures.push(format!(
            "the box does not pierce the tile: box nearer {box_wins}, tile nearer {tile_wins}"
        ));
    }
    if failures.is_empty() {
        return;
    }
    let out = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    embed::write_png(&out.join("compose-actual.png"), W, H, &full).unwrap();
    embed::write_png(&out.join("compose-difference.png"), W, H, &diff).unwrap();
    panic!("composition:\n{}", failures.join("\n"));
}
