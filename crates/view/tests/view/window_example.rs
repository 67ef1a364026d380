//! The windowed host (`examples/window.rs`: winit, sRGB swapchain, MSAA 4,
//! reverse-Z with an infinite far plane, the host's own matrices, a displaced
//! quad, a displaced sphere and the host's box in one pass) run under the
//! display (Xvfb in CI) for a few frames; its screenshot against the CPU
//! reference of the quad.
//!
//! Criteria, and where they come from:
//! * colour: on the quad's interior pixels (the CPU hits the pixel and its
//!   four neighbours, so MSAA resolves only equal samples there: the layer
//!   shades once per pixel) outside the screen rectangles of the box and the
//!   sphere, ≥ 99% within 2 levels in every channel and RGB RMSE ≤ 4 levels —
//!   the embedding test's shaded-image criterion (8-bit rounding of the same
//!   f32 shading, here encoded by the sRGB target instead of the shader, plus
//!   the rare flipped sample decision);
//! * the box and the sphere are drawn (≥ 50 box-coloured pixels, ≥ 200 lit
//!   pixels in the sphere's rectangle);
//! * one depth buffer, reverse Z: inside the box's rectangle both the box
//!   (in front of the quad) and the quad (the box is sunk into it) win pixels.
//!
//! Skipped without a display unless `SAFEZONE_REQUIRE_GPU=1`.

#[path = "../../examples/window.rs"]
#[allow(dead_code)]
mod window;

use view::cpu::render_cpu;

const W: u32 = 320;
const H: u32 = 200;
const FRAMES: u32 = 3;

fn srgb8(linear: f32) -> u8 {
    let v = if linear <= 0.003_130_8 {
        12.92 * linear
    } else {
        1.055 * linear.powf(1.0 / 2.4) - 0.055
    };
    (v.clamp(0.0, 1.0) * 255.0).round() as u8
}

/// The screen rectangle (pixels, inclusive, clamped) of the box `lo..hi`
/// (host world) under `vp` (column-major world → clip), grown by 2 px.
fn rect(vp: &[[f32; 4]; 4], lo: [f32; 3], hi: [f32; 3]) -> (i64, i64, i64, i64) {
    let (mut x0, mut y0, mut x1, mut y1) = (f32::MAX, f32::MAX, f32::MIN, f32::MIN);
    for i in 0..8 {
        let p = [
            if i & 1 != 0 { hi[0] } else { lo[0] },
            if i & 2 != 0 { hi[1] } else { lo[1] },
            if i & 4 != 0 { hi[2] } else { lo[2] },
            1.0,
        ];
        let c: Vec<f32> = (0..4)
            .map(|r| (0..4).map(|k| vp[k][r] * p[k]).sum())
            .collect();
        assert!(c[3] > 0.0, "the box is in front of the camera");
        let (sx, sy) = (
            (c[0] / c[3] * 0.5 + 0.5) * W as f32,
            (0.5 - c[1] / c[3] * 0.5) * H as f32,
        );
        x0 = x0.min(sx);
        y0 = y0.min(sy);
        x1 = x1.max(sx);
        y1 = y1.max(sy);
    }
    (
        x0.floor() as i64 - 2,
        y0.floor() as i64 - 2,
        x1.ceil() as i64 + 2,
        y1.ceil() as i64 + 2,
    )
}

fn mul4(a: &[[f32; 4]; 4], b: &[[f32; 4]; 4]) -> [[f32; 4]; 4] {
    let mut m = [[0.0f32; 4]; 4];
    for (c, col) in m.iter_mut().enumerate() {
        for (r, v) in col.iter_mut().enumerate() {
            *v = (0..4).map(|k| a[k][r] * b[c][k]).sum();
        }
    }
    m
}

fn transform(m: &[[f32; 4]; 4], p: [f32; 3]) -> [f32; 3] {
    let mut o = [0.0; 3];
    for (r, v) in o.iter_mut().enumerate() {
        *v = m[3][r] + (0..3).map(|k| m[k][r] * p[k]).sum::<f32>();
    }
    o
}

#[test]
#[cfg_attr(
    not(safezone_gpu),
    ignore = "no Vulkan driver found at build time (see crates/view/build.rs)"
)]
fn the_windowed_host_draws_what_the_cpu_draws() {
    let display =
        std::env::var_os("DISPLAY").is_some() || std::env::var_os("WAYLAND_DISPLAY").is_some();
    let require = std::env::var("SAFEZONE_REQUIRE_GPU").is_ok_and(|v| v == "1");
    if !display {
        assert!(
            !require,
            "SAFEZONE_REQUIRE_GPU=1 but no display (run under xvfb-run)"
        );
        eprintln!("skipped: no display");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let shot = dir.path().join("window.png");
    let scene = window::scene(dir.path()).unwrap();
    let cfgs = window::configs(&scene, FRAMES - 1, W, H).unwrap();
    let quad_cpu = render_cpu(&scene.surface, &cfgs[0]);
    let (view_m, proj) = window::host_matrices(FRAMES - 1, W, H);
    let vp = mul4(&proj, &view_m);
    let box_rect = rect(&vp, scene.box_min, scene.box_max);
    // The sphere's mesh fits the unit box about shapes::CENTRE; its shell
    // adds at most the depth: a generous world box, through its placement.
    let (slo, shi) = {
        let (a, b) = ([-0.3f32, -1.3, -0.8], [1.3f32, 0.3, 0.8]);
        let (p, q) = (
            transform(&scene.sphere_model, a),
            transform(&scene.sphere_model, b),
        );
        (
            [p[0].min(q[0]), p[1].min(q[1]), p[2].min(q[2])],
            [p[0].max(q[0]), p[1].max(q[1]), p[2].max(q[2])],
        )
    };
    let sphere_rect = rect(&vp, slo, shi);
    window::run(
        scene,
        window::Options {
            frames: Some(FRAMES),
            screenshot: Some(shot.clone()),
            size: (W, H),
        },
    )
    .unwrap();
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&shot).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut gpu = vec![0u8; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut gpu).unwrap();
    assert_eq!(
        (info.width, info.height),
        (W, H),
        "the window kept its size (a window manager may not; Xvfb does)"
    );
    let inside =
        |r: (i64, i64, i64, i64), x: i64, y: i64| x >= r.0 && x <= r.2 && y >= r.1 && y <= r.3;
    let px = |img: &[u8], x: i64, y: i64| -> [u8; 4] {
        let i = ((y * W as i64 + x) * 4) as usize;
        img[i..i + 4].try_into().unwrap()
    };
    let hit = |x: i64, y: i64| {
        x >= 0
            && y >= 0
            && x < W as i64
            && y < H as i64
            && quad_cpu.hits[(y * W as i64 + x) as usize].hit
    };
    let near =
        |a: [u8; 4], b: [u8; 4], tol: i32| (0..3).all(|k| (a[k] as i32 - b[k] as i32).abs() <= tol);
    let box_colour = [
        srgb8(window::BOX_COLOUR[0]),
        srgb8(window::BOX_COLOUR[1]),
        srgb8(window::BOX_COLOUR[2]),
        255,
    ];
    let clear = [
        srgb8(window::CLEAR.r as f32),
        srgb8(window::CLEAR.g as f32),
        srgb8(window::CLEAR.b as f32),
        255,
    ];
    let (mut common, mut close, mut sq) = (0usize, 0usize, 0f64);
    let (mut box_px, mut sphere_px, mut box_wins, mut quad_wins) = (0, 0, 0, 0);
    for y in 0..H as i64 {
        for x in 0..W as i64 {
            let g = px(&gpu, x, y);
            let c = px(&quad_cpu.rgba, x, y);
            let interior =
                hit(x, y) && hit(x - 1, y) && hit(x + 1, y) && hit(x, y - 1) && hit(x, y + 1);
            let is_box = near(g, box_colour, 2);
            box_px += is_box as usize;
            if inside(box_rect, x, y) {
                box_wins += is_box as usize;
                quad_wins += (interior && near(g, c, 2)) as usize;
                continue;
            }
            if inside(sphere_rect, x, y) {
                sphere_px += (!near(g, clear, 3) && !is_box) as usize;
                continue;
            }
            if interior {
                common += 1;
                let d: Vec<i32> = (0..3).map(|k| g[k] as i32 - c[k] as i32).collect();
                close += d.iter().all(|v| v.abs() <= 2) as usize;
                sq += d.iter().map(|v| (v * v) as f64).sum::<f64>() / 3.0;
            }
        }
    }
    let rmse = (sq / common.max(1) as f64).sqrt();
    eprintln!(
        "quad interior: {common} px, {close} within 2 levels, RMSE {rmse:.2}; box {box_px} px \
         (wins {box_wins} in its rectangle, the quad {quad_wins}); sphere {sphere_px} px"
    );
    assert!(common >= 2000, "too few quad pixels to judge: {common}");
    assert!(
        close as f64 >= 0.99 * common as f64,
        "{close} of {common} within 2 levels"
    );
    assert!(rmse <= 4.0, "RGB RMSE {rmse:.2} > 4");
    assert!(box_px >= 50, "the box is drawn: {box_px} px");
    assert!(sphere_px >= 200, "the sphere is drawn: {sphere_px} px");
    assert!(
        box_wins >= 10 && quad_wins >= 10,
        "one depth buffer: box {box_wins}, quad {quad_wins}"
    );
}
