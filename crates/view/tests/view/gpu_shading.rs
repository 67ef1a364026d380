//! Shadows and the material map on the GPU against the CPU reference
//! (issue 11, items 4 and 6), `gpu_agreement.rs` style.
//!
//! Criteria: those of `gpu_agreement::shaded_and_debug_images_agree` for the
//! shaded image (≥ 99% of the pixels both backends hit within 2 levels in
//! every channel, RGB RMSE ≤ 4 levels: 8-bit rounding of the same f32
//! shading, plus the rare pixel whose hit or shadow sample flips on an ulp),
//! for shadows off, hard and soft, with and without zone skips, and for the
//! material map with and without roughness. Each render must also be
//! non-trivial: with shadows, ≥ 2% of the CPU's lit-facing hits are shadowed,
//! and the shadowed image differs from the unshadowed one.

use view::cpu::render_cpu;
use view::gpu::{GpuError, MapEncodings, Offscreen};
use view::RenderConfig;
use view::Surface;
use view::{Camera, CameraSpec};
use view::{Certificates, MarchParams, Method, Skips};
use view::{Light, Material, Shadows};

const SIZE: u32 = 128;

fn require_gpu() -> bool {
    std::env::var("SAFEZONE_REQUIRE_GPU").is_ok_and(|v| v == "1")
}

fn brick_bundle() -> (Surface, MapEncodings) {
    let input = std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../testdata/brick.png"
    ));
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("brick.bundle");
    let mut opts = mapgen::BuildOptions::default();
    opts.validate().unwrap();
    mapgen::build(input, &out, &opts, &|_| {}).unwrap();
    let m = mapgen::read_manifest(&out).unwrap();
    let s = view::load_surface(&out, None).unwrap();
    (s, MapEncodings::from_manifest(&m))
}

/// A material of its own size (not the height map's): a colour ramp in RGB
/// (linear), roughness from a checker in A.
fn material(roughness_map: bool) -> Material {
    let (w, h) = (40usize, 24usize);
    let texels = (0..w * h)
        .map(|k| {
            let (i, j) = (k % w, k / w);
            let r = if (i / 5 + j / 3) % 2 == 0 { 0.15 } else { 0.8 };
            [
                i as f32 / w as f32,
                0.3 + 0.5 * (j as f32 / h as f32),
                0.6,
                r,
            ]
        })
        .collect();
    Material {
        width: w,
        height: h,
        texels,
        roughness_map,
    }
}

fn camera(s: &Surface, theta: f32) -> Camera {
    Camera::new(
        &CameraSpec::Orbit {
            angle_deg: theta,
            azimuth_deg: -60.0,
            distance: 1.6,
            fov_deg: 40.0,
        },
        s.width,
        s.height,
        s.depth,
        SIZE,
        SIZE,
    )
    .unwrap()
}

/// A low light (so that the bricks cast shadows) with `shadows`.
fn light(shadows: Shadows) -> Light {
    Light {
        shadows,
        ..Light::from_dir([-0.8, -0.3, 0.35]).unwrap()
    }
}

fn compare(
    tag: &str,
    r: &mut Offscreen,
    s: &Surface,
    cfg: &RenderConfig,
) -> (Option<String>, Vec<u8>) {
    let cpu = render_cpu(s, cfg);
    let gpu = r.render_config(cfg).unwrap();
    let (mut n, mut close, mut sq) = (0usize, 0usize, 0f64);
    for (i, (c, g)) in cpu.hits.iter().zip(&gpu.hits).enumerate() {
        if !(c.hit && g.hit) {
            continue;
        }
        n += 1;
        let (a, b) = (&cpu.rgba[i * 4..i * 4 + 3], &gpu.rgba[i * 4..i * 4 + 3]);
        let worst = a.iter().zip(b).map(|(x, y)| x.abs_diff(*y)).max().unwrap();
        if worst <= 2 {
            close += 1;
        }
        sq += a
            .iter()
            .zip(b)
            .map(|(x, y)| (*x as f64 - *y as f64).powi(2))
            .sum::<f64>()
            / 3.0;
    }
    let rmse = (sq / n.max(1) as f64).sqrt();
    eprintln!("{tag}: {n} common px, {close} within 2 levels, RMSE {rmse:.3}");
    let bad = (n < 1000 || (close as f64) < 0.99 * n as f64 || rmse > 4.0)
        .then(|| format!("{tag}: {close}/{n} within 2 levels, RMSE {rmse:.3}"));
    (bad, cpu.rgba)
}

fn offscreen(s: &Surface, e: &MapEncodings) -> Option<Offscreen> {
    match Offscreen::new(s, e) {
        Ok(r) => Some(r),
        Err(GpuError::NoAdapter(e)) if !require_gpu() => {
            eprintln!("skipped: no adapter ({e})");
            None
        }
        Err(e) => panic!("GPU renderer: {e}"),
    }
}

#[test]
#[cfg_attr(
    not(safezone_gpu),
    ignore = "no Vulkan driver found at build time (see crates/view/build.rs)"
)]
fn shadows_agree_off_hard_and_soft() {
    // With the pyramid and cones for combined, whose shadow rays skip
    // through the dilation map it binds (shadow::shadow_zones).
    let (s, e) = brick_bundle();
    let s = s.with_maxmip().with_cone();
    let Some(mut r) = offscreen(&s, &e) else {
        return;
    };
    let mut failures = Vec::new();
    for theta in [20.0f32, 60.0] {
        for (method, params) in [
            (
                Method::Relief,
                MarchParams::new(75.0, 3, Skips::Count(0)).unwrap(),
            ),
            (
                Method::Zones,
                MarchParams::new(75.0, 3, Skips::Count(4)).unwrap(),
            ),
            (
                Method::MaxMip,
                MarchParams::new(75.0, 3, Skips::Count(4))
                    .unwrap()
                    .with_certificates(Certificates::All),
            ),
        ] {
            let mut images = Vec::new();
            for shadows in Shadows::ALL {
                let cfg = RenderConfig {
                    camera: camera(&s, theta),
                    method,
                    params,
                    light: light(shadows),
                    debug: None,
                };
                let name = view::MethodSpec {
                    method,
                    certificates: params.certificates,
                }
                .name();
                let tag = format!("shadows-{}-{theta}-{name}", shadows.name());
                let (bad, cpu) = compare(&tag, &mut r, &s, &cfg);
                failures.extend(bad);
                if shadows == Shadows::Hard {
                    let err = view::cpu::shadow_error(&s, &cfg, &render_cpu(&s, &cfg));
                    let f = render_cpu(&s, &cfg);
                    let shadowed = f
                        .hits
                        .iter()
                        .filter(|h| h.hit)
                        .filter(|h| {
                            view::cpu::shadow_visibility(&s, h.point, &cfg.light, method, &params)
                                .occluded
                        })
                        .count();
                    eprintln!("{tag}: {err:?}, {shadowed} shadowed hits");
                    if (shadowed as f64) < 0.02 * err.traced as f64 {
                        failures.push(format!("{tag}: only {shadowed} of {} shadowed", err.traced));
                    }
                }
                images.push(cpu);
            }
            if images[0] == images[1] || images[1] == images[2] {
                failures.push(format!(
                    "{theta} {}: shadow modes draw the same image",
                    method.name()
                ));
            }
        }
    }
    assert!(failures.is_empty(), "shadows:\n{}", failures.join("\n"));
}

#[test]
#[cfg_attr(
    not(safezone_gpu),
    ignore = "no Vulkan driver found at build time (see crates/view/build.rs)"
)]
fn material_maps_agree() {
    let (base, e) = brick_bundle();
    let mut failures = Vec::new();
    for roughness_map in [false, true] {
        let mut s = base.clone();
        s.material = Some(material(roughness_map));
        let Some(mut r) = offscreen(&s, &e) else {
            return;
        };
        for shadows in [Shadows::Off, Shadows::Soft] {
            let cfg = RenderConfig {
                camera: camera(&s, 40.0),
                method: Method::Zones,
                params: MarchParams::new(75.0, 3, Skips::Count(2)).unwrap(),
                light: light(shadows),
                debug: None,
            };
            let tag = format!("material-rough{roughness_map}-{}", shadows.name());
            let (bad, cpu) = compare(&tag, &mut r, &s, &cfg);
            failures.extend(bad);
            let plain = render_cpu(&base, &cfg);
            if plain.rgba == cpu {
                failures.push(format!("{tag}: the material changes nothing"));
            }
        }
    }
    assert!(failures.is_empty(), "materials:\n{}", failures.join("\n"));
}
