//! Shell draws (`docs/meshes.md` §6, "Shell draws"): the GPU rasterizes the
//! prisms' faces and every fragment walks from the prism whose face it is,
//! ending where the ray leaves the shell; the depth test keeps the nearest
//! hit. On the CPU (`walk::shell_ray`, every prism whose rasterized face the
//! ray enters starts a walk, the nearest hit wins) against the box draw's
//! walk (`walk::walk_ray`: one search-led walk in world order) — a different
//! rule, so the referee does not share what it judges; watertightness on
//! closed meshes including the grazing cube; and on an adapter the GPU's
//! shell draw against the GPU's box draw and the f32 twin's images, and GPU
//! watertightness of the shell draw.

use view::gpu::mesh::MeshDraw;
use view::gpu::pipeline::Geometry;
use view::gpu::MapEncodings;
use view::mesh::trace::pixel_ray;
use view::mesh::walk::{shell_ray, walk_pixel_ray, walk_ray, walk_render, GpuMeshHit, WalkScene};
use view::mesh::{MeshScene, Shape};
use view::Camera;
use view::{Border, Surface};
use view::{DebugScales, DebugView};
use view::{MarchParams, Method, Skips};

use crate::mesh::{bumps, camera, hits_base};
use crate::mesh_gpu::{cfg, offscreen, seam_quad_scene};

fn scenes(depth: f64) -> Vec<(&'static str, MeshScene)> {
    vec![
        ("sphere", MeshScene::new(Shape::Sphere.mesh(16), depth, 1.0)),
        ("torus", MeshScene::new(Shape::Torus.mesh(16), depth, 2.0)),
        ("cube", MeshScene::new(Shape::Cube.mesh(6), depth, 1.0)),
        (
            "cylinder",
            MeshScene::new(Shape::Cylinder.mesh(12), depth, 1.0),
        ),
        ("plane", MeshScene::new(Shape::Plane.mesh(4), depth, 1.0)),
        ("seam-quad", seam_quad_scene(depth)),
    ]
}

fn shell_pixel(
    s: &Surface,
    walk: &WalkScene,
    cam: &Camera,
    method: Method,
    params: &MarchParams,
    i: usize,
) -> GpuMeshHit {
    let (o, d, len) = walk_pixel_ray(cam, i);
    shell_ray(s, walk, walk.has_border(), method, params, o, d, len)
}

/// The shell rule against the box draw's walk on CPU: hit/miss equal and the
/// same hit distance (to 10⁻⁵ of it) on every pixel but rounding ties —
/// allowed 0.1% of the pixels. Six meshes (closed and open, a uv seam),
/// views from above, grazing and below, four marchers.
#[test]
fn shell_walks_find_the_box_walks_hits() {
    let depth = 0.07f32;
    let s = bumps(Border::Wrap, depth).with_maxmip().with_cone();
    let methods = [
        (
            Method::Linear,
            MarchParams::new(32.0, 0, Skips::Count(0)).unwrap(),
        ),
        (
            Method::Relief,
            MarchParams::new(32.0, 3, Skips::Count(0)).unwrap(),
        ),
        (
            Method::Zones,
            MarchParams::new(32.0, 3, Skips::Count(2)).unwrap(),
        ),
        (
            Method::MaxMip,
            MarchParams::new(32.0, 0, Skips::Count(0)).unwrap(),
        ),
    ];
    let n = 40u32;
    for (name, scene) in scenes(depth as f64) {
        let walk = WalkScene::new(&scene);
        let (mut total, mut hm, mut far, mut hits) = (0usize, 0usize, 0usize, 0usize);
        for (k, (angle, az)) in [(0.0, -90.0), (55.0, 30.0), (84.0, 200.0), (140.0, 300.0)]
            .into_iter()
            .enumerate()
        {
            let (method, params) = methods[k];
            let cam = camera(angle, az, depth, n);
            for i in 0..(n * n) as usize {
                let (o, d, len) = walk_pixel_ray(&cam, i);
                let b = walk_ray(&s, &walk, method, &params, o, d, len);
                let h = shell_pixel(&s, &walk, &cam, method, &params, i);
                assert!(
                    h.hit.iter().chain(&h.stu).all(|x| x.is_finite()),
                    "{name}: NaN {h:?}"
                );
                total += 1;
                hits += b.is_hit() as usize;
                if b.is_hit() != h.is_hit() {
                    hm += 1;
                    eprintln!("{name} {angle}/{az} pixel {i}: box {b:?}\n  shell {h:?}");
                } else if b.is_hit() && (b.hit[0] - h.hit[0]).abs() > 1e-5 * b.hit[0].max(1.0) {
                    far += 1;
                }
            }
        }
        eprintln!("{name}: {hits} hits of {total}; hit/miss differences {hm}, farther {far}");
        assert!(hits > total / 10, "{name}: too few hits to judge ({hits})");
        assert!(
            (hm + far) * 1000 <= total,
            "{name}: {hm} hit/miss and {far} distance differences"
        );
    }
}

/// Every ray that meets the base mesh hits under the shell rule: closed
/// shapes from five views, and the built-in cube at the grazing views of the
/// engine-library issue (64 segments, depth 0.08, 96²).
#[test]
fn shell_walks_are_watertight() {
    let depth = 0.08f32;
    let s = bumps(Border::Wrap, depth);
    let params = MarchParams::new(24.0, 2, Skips::Count(2)).unwrap();
    let mut checked = 0;
    type Case = (MeshScene, Vec<(f32, f32)>, u32);
    let mut cases: Vec<Case> = [Shape::Sphere, Shape::Cube, Shape::Torus, Shape::Cylinder]
        .into_iter()
        .map(|shape| {
            (
                MeshScene::new(shape.mesh(12), depth as f64, 2.0),
                vec![
                    (0.0, -90.0),
                    (35.0, 10.0),
                    (70.0, 200.0),
                    (89.0, 45.0),
                    (150.0, 300.0),
                ],
                32,
            )
        })
        .collect();
    cases.push((
        MeshScene::new(Shape::Cube.mesh(64), depth as f64, 1.0),
        vec![(70.0, 35.0), (60.0, 35.0), (70.0, 0.0)],
        96,
    ));
    for (scene, views, n) in &cases {
        let walk = WalkScene::new(scene);
        assert!(!walk.has_border(), "closed shapes have no border");
        for &(angle, az) in views {
            let cam = camera(angle, az, depth, *n);
            for method in [Method::Linear, Method::Zones] {
                for i in 0..(n * n) as usize {
                    let (o, w) = pixel_ray(&cam, i);
                    if !hits_base(scene, o, w) {
                        continue;
                    }
                    checked += 1;
                    let h = shell_pixel(&s, &walk, &cam, method, &params, i);
                    assert!(
                        h.is_hit() && !h.capped(),
                        "{angle}/{az} {method:?} pixel {i}: the ray meets the base mesh, the shell walks do not hit ({h:?})"
                    );
                }
            }
        }
    }
    assert!(checked > 10_000, "{checked}");
}

// -------------------------------------------------------------- GPU side ---

fn covered(rgba: &[u8]) -> Vec<bool> {
    rgba.chunks(4).map(|p| p[..3] != [0, 0, 0]).collect()
}

/// The GPU's shell draw against its box draw and the twin's images (normal
/// and shaded views, no hit buffer: the shell draws' case): coverage equal
/// on all but 0.3% of the pixels, colours within 2 levels on 99% (the box
/// draw's agreement with the twin, `mesh_gpu::gpu_mesh_images_agree_with_the_twin`).
#[test]
#[cfg_attr(
    not(safezone_gpu),
    ignore = "no Vulkan driver found at build time (see crates/view/build.rs)"
)]
fn gpu_shell_draws_agree_with_the_box_draw_and_the_twin() {
    let depth = 0.06f32;
    let s = bumps(Border::Wrap, depth);
    let params = MarchParams::new(48.0, 3, Skips::Count(2)).unwrap();
    for (name, scene) in [
        (
            "sphere",
            MeshScene::new(Shape::Sphere.mesh(24), depth as f64, 2.0),
        ),
        (
            "torus",
            MeshScene::new(Shape::Torus.mesh(24), depth as f64, 2.0),
        ),
        ("seam-quad", seam_quad_scene(depth as f64)),
    ] {
        let walk = WalkScene::new(&scene);
        let Some(mut gpu) = offscreen(&s, &walk) else {
            return;
        };
        for (angle, az) in [(35.0, 30.0), (75.0, 200.0)] {
            let cam = camera(angle, az, depth, 64);
            for debug in [Some(DebugView::Normal), None] {
                let c = cfg(cam, Method::Zones, params, debug);
                gpu.set_draw(MeshDraw::Auto);
                let shell = gpu
                    .render(&c, &DebugScales::default(), false)
                    .expect("render");
                assert_eq!(
                    gpu.renderer().slot_geometry(0),
                    Some(Geometry::Shell),
                    "{name}: the shell draw was not taken"
                );
                gpu.set_draw(MeshDraw::Hull);
                let hull = gpu
                    .render(&c, &DebugScales::default(), false)
                    .expect("render");
                assert_eq!(gpu.renderer().slot_geometry(0), Some(Geometry::Hull));
                let (_, twin) = walk_render(&s, &walk, &c, &DebugScales::default());
                let n = 64 * 64;
                let (cs, ch, ct) = (covered(&shell.rgba), covered(&hull.rgba), covered(&twin));
                let cov_hull = cs.iter().zip(&ch).filter(|(a, b)| a != b).count();
                let cov_twin = cs.iter().zip(&ct).filter(|(a, b)| a != b).count();
                let far = |other: &[u8]| {
                    shell
                        .rgba
                        .chunks(4)
                        .zip(other.chunks(4))
                        .filter(|(a, b)| a.iter().zip(b.iter()).any(|(x, y)| x.abs_diff(*y) > 2))
                        .count()
                };
                let (far_hull, far_twin) = (far(&hull.rgba), far(&twin));
                let hits = cs.iter().filter(|&&c| c).count();
                eprintln!("{name} {angle}/{az} {debug:?}: {hits} covered; coverage vs box {cov_hull}, vs twin {cov_twin}; beyond 2 levels vs box {far_hull}, vs twin {far_twin}");
                assert!(hits > 400, "{name}: too few hits ({hits})");
                assert!(
                    cov_hull * 1000 <= 3 * n && cov_twin * 1000 <= 3 * n,
                    "{name}"
                );
                assert!(
                    far_hull * 100 <= n && far_twin * 100 <= n,
                    "{name} {debug:?}"
                );
            }
        }
    }
}

/// On the GPU the shell draw is watertight: every pixel whose ray meets the
/// base mesh is drawn (normal view, never black), sphere, torus and cube,
/// and the cube of the engine-library issue at grazing views.
#[test]
#[cfg_attr(
    not(safezone_gpu),
    ignore = "no Vulkan driver found at build time (see crates/view/build.rs)"
)]
fn gpu_shell_draws_are_watertight() {
    let depth = 0.08f32;
    let s = bumps(Border::Wrap, depth);
    let params = MarchParams::new(24.0, 2, Skips::Count(2)).unwrap();
    let mut checked = 0;
    let cases = [
        (
            Shape::Sphere.mesh(16),
            vec![(0.0, -90.0), (89.0, 45.0), (150.0, 300.0)],
            64u32,
        ),
        (Shape::Torus.mesh(16), vec![(35.0, 10.0), (89.0, 45.0)], 64),
        (
            Shape::Cube.mesh(64),
            vec![(70.0, 35.0), (60.0, 35.0), (70.0, 0.0)],
            128,
        ),
    ];
    for (mesh, views, n) in cases {
        let scene = MeshScene::new(mesh, depth as f64, 1.0);
        let walk = WalkScene::new(&scene);
        let Some(mut gpu) = offscreen(&s, &walk) else {
            return;
        };
        for (angle, az) in views {
            let cam = camera(angle, az, depth, n);
            let c = cfg(cam, Method::Zones, params, Some(DebugView::Normal));
            let g = gpu
                .render(&c, &DebugScales::default(), false)
                .expect("render");
            assert_eq!(gpu.renderer().slot_geometry(0), Some(Geometry::Shell));
            for (i, drawn) in covered(&g.rgba).into_iter().enumerate() {
                let (o, w) = pixel_ray(&cam, i);
                if !hits_base(&scene, o, w) {
                    continue;
                }
                checked += 1;
                assert!(drawn, "{angle}/{az} pixel {i}: a hole in the shell draw");
            }
        }
    }
    assert!(checked > 5000, "{checked}");
}

/// The shell draw in a host's pass under the host's conventions: MSAA 4,
/// reverse Z with an infinite far plane (depth test `Greater`), both
/// together, and a viewport rectangle inside a larger target — each against
/// the f32 twin's image (`walk_render`) of the same camera. Thresholds: as
/// `gpu_shell_draws_agree_with_the_box_draw_and_the_twin` (colours within 2
/// levels on 99% of the pixels, coverage on all but 0.3%), over the pixels
/// whose 3×3 neighbourhood the twin covers alike (MSAA blends silhouette
/// pixels with the background on purpose).
#[test]
#[cfg_attr(
    not(safezone_gpu),
    ignore = "no Vulkan driver found at build time (see crates/view/build.rs)"
)]
fn gpu_shell_draws_follow_the_hosts_conventions() {
    use crate::host_conventions::{context, draw_pass, host_cameras, Host};
    use view::gpu::{Renderer, Targets};
    let Some(ctx) = context() else { return };
    let depth = 0.06f32;
    let s = bumps(Border::Wrap, depth);
    let scene = MeshScene::new(Shape::Sphere.mesh(24), depth as f64, 2.0);
    let walk = WalkScene::new(&scene);
    let params = MarchParams::new(48.0, 3, Skips::Count(2)).unwrap();
    let (w, h) = (96u32, 72u32);
    let cams = host_cameras(w, h);
    let rgba8 = wgpu::TextureFormat::Rgba8Unorm;
    let depth_fmt = Some(wgpu::TextureFormat::Depth32Float);
    let standard = cams[0].1;
    let reverse = cams[3].1;
    assert!(cams[3].2 && cams[3].3.is_none(), "reverse-Z, infinite");
    let cases = [
        (
            "MSAA 4",
            standard,
            Targets::new(rgba8, depth_fmt).with_samples(4),
            (w, h),
            (0, 0),
        ),
        (
            "reverse-Z, infinite far",
            reverse,
            Targets::new(rgba8, depth_fmt).with_depth_compare(wgpu::CompareFunction::Greater),
            (w, h),
            (0, 0),
        ),
        (
            "reverse-Z, infinite far, MSAA 4",
            reverse,
            Targets::new(rgba8, depth_fmt)
                .with_depth_compare(wgpu::CompareFunction::Greater)
                .with_samples(4),
            (w, h),
            (0, 0),
        ),
        (
            "viewport rectangle",
            standard,
            Targets::new(rgba8, depth_fmt),
            (w + 61, h + 40),
            (37, 21),
        ),
    ];
    for (name, camera, targets, size, origin) in cases {
        let c = cfg(
            camera.with_viewport_origin(origin.0, origin.1),
            Method::Zones,
            params,
            None,
        );
        let mut r = Renderer::mesh(
            &ctx.device,
            &ctx.queue,
            targets,
            &ctx.adapter_name,
            &s,
            &MapEncodings::default(),
            &scene,
        )
        .expect("mesh renderer");
        r.prepare(0, &c, &DebugScales::default(), None)
            .expect("prepare");
        assert_eq!(r.slot_geometry(0), Some(Geometry::Shell), "{name}");
        let host = Host {
            targets,
            size,
            origin,
        };
        let (gpu, _) = draw_pass(&ctx, &host, (w, h), &mut |pass| r.draw(pass, 0).unwrap());
        let twin_cfg = cfg(camera, Method::Zones, params, None);
        let (hits, twin) = walk_render(&s, &walk, &twin_cfg, &DebugScales::default());
        let at = |x: u32, y: u32| gpu[((y + origin.1) * size.0 + x + origin.0) as usize];
        let hit = |x: i64, y: i64| {
            x >= 0
                && y >= 0
                && x < w as i64
                && y < h as i64
                && hits[(y * w as i64 + x) as usize].is_hit()
        };
        let (mut interior, mut cov, mut far, mut covered) = (0usize, 0usize, 0usize, 0usize);
        for y in 0..h {
            for x in 0..w {
                let me = hit(x as i64, y as i64);
                let alike =
                    (-1..=1).all(|dy| (-1..=1).all(|dx| hit(x as i64 + dx, y as i64 + dy) == me));
                if !alike {
                    continue;
                }
                interior += 1;
                let g = at(x, y);
                let drawn = !(g[0] == 0.0 && g[1] == 0.0 && g[2] == 1.0);
                if drawn != me {
                    cov += 1;
                    continue;
                }
                if me {
                    covered += 1;
                    let i = (y * w + x) as usize * 4;
                    let bad = (0..3)
                        .any(|k| ((g[k] * 255.0).round() as i32 - twin[i + k] as i32).abs() > 2);
                    far += bad as usize;
                }
            }
        }
        eprintln!("{name}: {covered} covered of {interior} interior pixels; coverage differences {cov}, beyond 2 levels {far}");
        assert!(covered > 1000, "{name}: too few hits ({covered})");
        assert!(cov * 1000 <= 3 * interior, "{name}: coverage {cov}");
        assert!(far * 100 <= covered, "{name}: colours {far}");
    }
}
