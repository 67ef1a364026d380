//! Level of detail (docs/design.md §12): the level choice against an
//! independent f64 reference, LOD off bit for bit, zone safety on every mip
//! level, the missing-mips error, and the GPU against the CPU twin.

use std::path::{Path, PathBuf};

use view::{Camera, CameraSpec};

use view::cpu::march;
use view::cpu::{render_cpu, trace_pixels};
use view::gpu::uniforms::{HIT_FLAG_HIT, HIT_FLAG_RAY, HIT_LEVEL_SHIFT};
use view::gpu::{GpuError, MapEncodings, Offscreen};
use view::low_level::camera::{prism_ray, world_to_prism};
use view::low_level::load::surface_from_maps;
use view::low_level::march::ZoneMode;
use view::Light;
use view::Lod;
use view::{load_surface_with, LoadError, LoadOptions};
use view::{Border, Surface};
use view::{DebugScales, DebugView, RenderConfig};
use view::{MarchParams, Method, Skips};

fn require_gpu() -> bool {
    std::env::var("SAFEZONE_REQUIRE_GPU").is_ok_and(|v| v == "1")
}

/// The brick sample built by mapgen with (or without) its mip chains.
fn brick_bundle(dir: &Path, mips: bool) -> PathBuf {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../testdata/brick.png");
    let out = dir.join(if mips { "brick-mips" } else { "brick" });
    let mut opts = mapgen::BuildOptions::default();
    opts.mips = mips;
    opts.validate().unwrap();
    mapgen::build(&src, &out, &opts, &|_| {}).expect("mapgen builds the brick bundle");
    out
}

fn lod_opts() -> LoadOptions {
    LoadOptions {
        depth: None,
        lod: true,
        ..Default::default()
    }
}

/// An odd-sized clamp-border map of bumps and a spike, through mapgen's own
/// chain (`compute_maps` with mips: heights, normals, dilation, erosion per
/// level), 8-bit so that levels quantize.
fn odd_surface() -> Surface {
    let (w, h) = (37usize, 23usize);
    let mut v = Vec::with_capacity(w * h);
    for j in 0..h {
        for i in 0..w {
            let x = i as f32 / w as f32;
            let y = j as f32 / h as f32;
            let b = 0.5 + 0.25 * (x * 19.0).sin() * (y * 13.0).cos();
            let spike = if (i, j) == (17, 9) { 1.0 } else { b };
            v.push(spike.clamp(0.0, 1.0));
        }
    }
    let hf = mapgen::Heightfield::from_samples(w, h, v).unwrap();
    let mut opts = mapgen::BuildOptions::default();
    opts.mips = true;
    opts.border = Border::Clamp;
    opts.format = mapgen::Format::Png8;
    opts.depth = 0.08;
    opts.validate().unwrap();
    let maps = mapgen::compute_maps(&hf, &opts).unwrap();
    surface_from_maps(maps, Path::new("odd"), &lod_opts()).unwrap()
}

fn orbit(s: &Surface, angle: f32, distance: f32, w: u32, h: u32) -> Camera {
    let spec = CameraSpec::Orbit {
        angle_deg: angle,
        azimuth_deg: -70.0,
        distance,
        fov_deg: 40.0,
    };
    Camera::new(&spec, s.width, s.height, s.depth, w, h).unwrap()
}

fn cfg(camera: Camera, method: Method, params: MarchParams) -> RenderConfig {
    RenderConfig {
        camera,
        method,
        params,
        light: Light::default(),
        debug: None,
    }
}

// ------------------------------------------------------ level selection ---

/// `log2` of the footprint in f64, computed independently of `view::low_level::lod`
/// from the definition (design §12): the pixel position → plane-point map
/// `q(x, y)` (the camera's `inv_view_proj` widened to f64, near and far
/// points unprojected, the line cut with the plane), its one-pixel
/// differences towards `+x` and `+y` in texels, the larger L∞ length, then
/// `log2` and the floor in f64 (the production has no logarithm and works in
/// f32). `None` where a line misses the plane.
fn reference_log2_footprint(
    cam: &Camera,
    k: [f32; 3],
    px: u32,
    py: u32,
    plane_z: f64,
    size: (usize, usize),
) -> Option<f64> {
    let m = cam.inv_view_proj;
    let point = |x: f64, y: f64| -> Option<[f64; 2]> {
        let nx = x / cam.width as f64 * 2.0 - 1.0;
        let ny = 1.0 - y / cam.height as f64 * 2.0;
        let un = |z: f64| {
            let mut v = [0f64; 4];
            for (r, o) in v.iter_mut().enumerate() {
                *o =
                    m[0][r] as f64 * nx + m[1][r] as f64 * ny + m[2][r] as f64 * z + m[3][r] as f64;
            }
            [
                v[0] / v[3] * k[0] as f64,
                v[1] / v[3] * k[1] as f64,
                v[2] / v[3] * k[2] as f64,
            ]
        };
        let (a, b) = (un(0.0), un(1.0));
        let dz = b[2] - a[2];
        if dz == 0.0 {
            return None;
        }
        let tau = (plane_z - a[2]) / dz;
        if tau <= 0.0 {
            return None;
        }
        Some([a[0] + tau * (b[0] - a[0]), a[1] + tau * (b[1] - a[1])])
    };
    let (cx, cy) = (px as f64 + 0.5, py as f64 + 0.5);
    let p0 = point(cx, cy)?;
    let axis = |dx: f64, dy: f64| -> Option<f64> {
        let p = point(cx + dx, cy + dy)?;
        let ds = (p[0] - p0[0]) * size.0 as f64;
        let dt = (p[1] - p0[1]) * size.1 as f64;
        Some(ds.abs().max(dt.abs()))
    };
    let fp = axis(1.0, 0.0)?.max(axis(0.0, 1.0)?);
    Some(fp.log2())
}

#[test]
fn level_selection_matches_a_finite_difference_reference() {
    let s = odd_surface();
    let top = s.level_count() - 1;
    assert_eq!(top, 5, "37×23 has levels 0…5");
    let k = world_to_prism(s.width, s.height, s.depth);
    let mut compared = 0usize;
    let mut seen = vec![0usize; top as usize + 1];
    let mut near_boundary = 0usize;
    for &(angle, dist) in &[
        (0.0f32, 1.2f32),
        (0.0, 6.0),
        (45.0, 3.0),
        (70.0, 8.0),
        (80.0, 2.0),
        (60.0, 40.0),
    ] {
        for &bias in &[0.0f32, 1.0, -1.0, 0.5, 3.0] {
            let cam = orbit(&s, angle, dist, 48, 40);
            let params = MarchParams::new(40.0, 0, Skips::Count(0))
                .unwrap()
                .with_lod(Some(Lod::new(bias).unwrap()));
            let hits = trace_pixels(&s, &cam, Method::Linear, &params);
            for (i, h) in hits.iter().enumerate() {
                if !h.in_prism {
                    continue;
                }
                let (px, py) = ((i % 48) as u32, (i / 48) as u32);
                let want = match reference_log2_footprint(
                    &cam,
                    k,
                    px,
                    py,
                    h.entry[2] as f64,
                    (s.width, s.height),
                ) {
                    // A neighbour line misses the plane: the coarsest level.
                    None => top as f64,
                    Some(l) => {
                        let x = l + bias as f64;
                        // The production rounds in f32: within 0.05 of a level
                        // boundary either side is right.
                        if (x - x.round()).abs() < 0.05 && x > 0.5 && x < top as f64 + 0.5 {
                            near_boundary += 1;
                            continue;
                        }
                        x.floor().clamp(0.0, top as f64)
                    }
                };
                assert_eq!(
                    h.level as f64, want,
                    "angle {angle} distance {dist} bias {bias} pixel ({px}, {py})"
                );
                compared += 1;
                seen[h.level as usize] += 1;
            }
        }
    }
    assert!(compared > 5_000, "compared {compared}");
    assert!(
        near_boundary * 20 < compared,
        "{near_boundary} near a boundary of {compared}"
    );
    assert!(
        seen.iter().all(|&n| n > 0),
        "every level is picked somewhere: {seen:?}"
    );
}

#[test]
fn level_grows_with_distance_and_bias() {
    let s = odd_surface();
    let mean_level = |dist: f32, bias: f32| {
        let cam = orbit(&s, 30.0, dist, 32, 32);
        let p = MarchParams::new(40.0, 0, Skips::Count(0))
            .unwrap()
            .with_lod(Some(Lod::new(bias).unwrap()));
        let hits = trace_pixels(&s, &cam, Method::Relief, &p);
        let inside: Vec<_> = hits.iter().filter(|h| h.in_prism).collect();
        inside.iter().map(|h| h.level as f64).sum::<f64>() / inside.len() as f64
    };
    let (a, b, c) = (
        mean_level(1.5, 0.0),
        mean_level(6.0, 0.0),
        mean_level(6.0, 1.0),
    );
    assert!(a < b && b < c, "{a} {b} {c}");
}

// ------------------------------------------------------------- LOD off ---

/// Bit-identical frames: the same bytes and the same hit records (compared
/// through `Debug`, which prints every f32 exactly and NaN as NaN, where `==`
/// would call two NaN misses different).
fn same(a: &view::Frame, b: &view::Frame) -> bool {
    a.rgba == b.rgba && format!("{:?}", a.hits) == format!("{:?}", b.hits)
}

#[test]
fn lod_off_renders_bit_identical_frames() {
    let s = odd_surface();
    let mut plain = s.clone();
    plain.levels.clear();
    for &(angle, dist) in &[(20.0f32, 1.5f32), (60.0, 5.0)] {
        let cam = orbit(&s, angle, dist, 40, 32);
        for m in [
            Method::Linear,
            Method::Relief,
            Method::Pom,
            Method::Zones,
            Method::Exact,
        ] {
            let p = MarchParams::new(50.0, 3, Skips::Count(2)).unwrap();
            for debug in [None, Some(DebugView::Steps), Some(DebugView::Normal)] {
                let c = RenderConfig {
                    debug,
                    ..cfg(cam, m, p)
                };
                let a = render_cpu(&s, &c);
                let b = render_cpu(&plain, &c);
                assert!(
                    same(&a, &b),
                    "{m:?} {debug:?}: the loaded levels changed a LOD-off frame"
                );
                assert!(a.hits.iter().all(|h| h.level == 0));
            }
            // LOD asked of a surface without levels is level 0 everywhere.
            let on = cfg(cam, m, p.with_lod(Some(Lod::new(0.0).unwrap())));
            assert!(same(
                &render_cpu(&plain, &on),
                &render_cpu(&plain, &cfg(cam, m, p))
            ));
        }
    }
    // Methods without levels ignore LOD (the CLI refuses it for them).
    let cam = orbit(&s, 30.0, 6.0, 32, 32);
    let s2 = s.clone().with_maxmip().with_cone();
    for m in [Method::MaxMip, Method::Cone, Method::Exact] {
        let p = MarchParams::new(50.0, 3, Skips::Count(0)).unwrap();
        let on = cfg(cam, m, p.with_lod(Some(Lod::new(0.0).unwrap())));
        assert!(
            same(&render_cpu(&s2, &on), &render_cpu(&s2, &cfg(cam, m, p))),
            "{m:?}"
        );
    }
}

#[test]
fn lod_changes_distant_frames_and_uses_coarse_levels() {
    let s = odd_surface();
    let cam = orbit(&s, 40.0, 8.0, 32, 32);
    let p = MarchParams::new(50.0, 3, Skips::Count(2)).unwrap();
    let off = render_cpu(&s, &cfg(cam, Method::Zones, p));
    let on = render_cpu(
        &s,
        &cfg(cam, Method::Zones, p.with_lod(Some(Lod::new(0.0).unwrap()))),
    );
    let coarse = on
        .hits
        .iter()
        .filter(|h| h.in_prism && h.level >= 2)
        .count();
    let inside = on.hits.iter().filter(|h| h.in_prism).count();
    assert!(coarse * 2 > inside, "{coarse} of {inside} at level ≥ 2");
    assert!(!same(&off, &on));
    // Each pixel is the marcher on its level's surface, exactly.
    let k = world_to_prism(s.width, s.height, s.depth);
    for (i, h) in on.hits.iter().enumerate() {
        let (o, d) = cam.pixel_ray((i % 32) as u32, (i / 32) as u32, 32, 32);
        let Some(r) = prism_ray(k, o, d) else {
            continue;
        };
        let m = march(s.level(h.level), &r, Method::Zones, &p);
        assert_eq!(m.hit, h.hit);
        if m.hit {
            assert_eq!(m.alpha, h.alpha);
        }
    }
}

// ---------------------------------------------------- safety per level ---

/// Every level of the odd map and of brick: zones (every mode, a few skip
/// budgets) on that level's surface never skips a crossing (every logged skip
/// against the f64 referee of the same level's bilinear surface,
/// `march_safety::check_logged`), and its hits are the equal-grid linear
/// march's of the same level (same first sample at or below the surface; the
/// secant only moves α inside that step).
#[test]
fn zones_on_every_level_skip_no_crossing() {
    let tmp = tempfile::tempdir().unwrap();
    let brick = load_surface_with(&brick_bundle(tmp.path(), true), &lod_opts()).unwrap();
    assert_eq!(brick.level_count(), 10);
    for (name, s) in [("odd", odd_surface()), ("brick", brick)] {
        let k = world_to_prism(s.width, s.height, s.depth);
        let mut skips_checked = 0usize;
        for level in 0..s.level_count() {
            let l = s.level(level);
            assert_eq!(
                (l.width, l.height),
                mapgen::mip_size(s.width, s.height, level)
            );
            let zl = l.dilation.as_ref().expect("every level has its dilation");
            assert_eq!(zl.width, l.width);
            let n = if name == "brick" { 10 } else { 20 };
            for &(angle, dist) in &[(0.0f32, 1.4f32), (55.0, 1.8), (78.0, 2.5)] {
                let cam = orbit(&s, angle, dist, n, n);
                for py in 0..n {
                    for px in 0..n {
                        let (o, d) = cam.pixel_ray(px, py, n, n);
                        let Some(ray) = prism_ray(k, o, d) else {
                            continue;
                        };
                        for (samples, skips, mode) in [
                            (60.0, Skips::Count(2), ZoneMode::Ends),
                            (60.0, Skips::UntilNoProgress, ZoneMode::Boxes),
                            (25.0, Skips::Count(4), ZoneMode::Reprobe),
                        ] {
                            let p = MarchParams::new(samples, 4, skips)
                                .unwrap()
                                .with_zone_mode(mode);
                            skips_checked += crate::march_safety::check_logged(l, &ray, &p)
                                .unwrap_or_else(|e| {
                                    panic!("{name} level {level} pixel ({px},{py}) {mode:?}: {e}")
                                });
                            let z = march(l, &ray, Method::Zones, &p);
                            let lin = march(l, &ray, Method::Linear, &p);
                            assert_eq!(
                                z.hit, lin.hit,
                                "{name} level {level} pixel ({px},{py}) {mode:?}"
                            );
                            if z.hit {
                                let dl = p.delta();
                                assert!(
                                    z.alpha <= lin.alpha + 1e-6 && z.alpha >= lin.alpha - dl - 1e-6,
                                    "{name} level {level} ({px},{py}): zones {} linear {}",
                                    z.alpha,
                                    lin.alpha
                                );
                            }
                        }
                    }
                }
            }
        }
        assert!(skips_checked > 1000, "{name}: {skips_checked} skips");
    }
}

// ------------------------------------------------------------- errors ---

#[test]
fn lod_without_mips_is_a_one_line_error_naming_the_bundle() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = brick_bundle(tmp.path(), false);
    let e = load_surface_with(&dir, &lod_opts()).unwrap_err();
    assert!(matches!(e, LoadError::NoMips(_)), "{e:?}");
    let msg = e.to_string();
    assert!(!msg.contains('\n'), "{msg}");
    assert!(
        msg.contains(&dir.display().to_string()) && msg.contains("`mips`") && !msg.contains("--"),
        "{msg}"
    );
    // Without --lod the same bundle loads, and a mips bundle loads without
    // its levels unless asked.
    assert!(load_surface_with(&dir, &LoadOptions::default()).is_ok());
    let with = brick_bundle(tmp.path(), true);
    let s = load_surface_with(&with, &LoadOptions::default()).unwrap();
    assert!(s.levels.is_empty());
}

// ---------------------------------------------------------------- GPU ---

/// The GPU's LOD twin against the CPU's, pixel by pixel, at distances where
/// levels > 0 are used: (A) the level, read back from the hit buffer, is
/// the CPU's except on pixels whose footprint lies at a level boundary within
/// the end-to-end ray difference (≤ 1% of them); (B) the CPU marcher on the
/// GPU's own ray and level agrees with the GPU as `gpu_agreement`'s
/// criterion B does (hit/miss on ≥ 99.9%, α within 2⁻¹⁶); LOD off is bit for
/// bit the frame of a renderer without the chains; LOD asked of a renderer
/// without levels is an error.
#[test]
#[cfg_attr(
    not(safezone_gpu),
    ignore = "no Vulkan driver found at build time (see crates/view/build.rs)"
)]
fn gpu_lod_agrees_with_the_cpu_twin() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = brick_bundle(tmp.path(), true);
    let s = load_surface_with(&dir, &lod_opts()).unwrap();
    let enc = MapEncodings::from_manifest(&mapgen::read_manifest(&dir).unwrap());
    let mut r = match Offscreen::new(&s, &enc) {
        Ok(r) => r,
        Err(GpuError::NoAdapter(e)) if !require_gpu() => {
            eprintln!("skipped: no adapter ({e})");
            return;
        }
        Err(e) => panic!("GPU renderer: {e}"),
    };
    const N: u32 = 64;
    let lod = Some(Lod::new(0.0).unwrap());
    let settings = [
        (
            Method::Linear,
            MarchParams::new(40.0, 0, Skips::Count(0)).unwrap(),
        ),
        (
            Method::Relief,
            MarchParams::new(75.0, 2, Skips::Count(0)).unwrap(),
        ),
        (
            Method::Pom,
            MarchParams::new(75.0, 0, Skips::Count(0)).unwrap(),
        ),
        (
            Method::Zones,
            MarchParams::new(75.0, 3, Skips::Count(2)).unwrap(),
        ),
    ];
    let mut failures = Vec::new();
    for &(angle, dist) in &[(0.0f32, 4.0f32), (55.0, 8.0)] {
        let cam = orbit(&s, angle, dist, N, N);
        for (m, p) in settings {
            let c = RenderConfig {
                debug: Some(DebugView::Hits),
                ..cfg(cam, m, p.with_lod(lod))
            };
            let frame = r.render(&c, &DebugScales::default(), true).unwrap();
            let gpu = frame.quad_hits().expect("hit buffer asked for");
            let cpu = trace_pixels(&s, &cam, m, &c.params);
            let (mut inside, mut coarse, mut level_diff) = (0usize, 0usize, 0usize);
            let (mut same_ray_hit, mut same_ray_alpha, mut both) = (0usize, 0usize, 0usize);
            for (g, h) in gpu.iter().zip(&cpu) {
                let flags = g.counts[3];
                if flags & HIT_FLAG_RAY == 0 || !h.in_prism {
                    continue;
                }
                let g_level = flags >> HIT_LEVEL_SHIFT;
                let g_hit = flags & HIT_FLAG_HIT != 0;
                inside += 1;
                coarse += (g_level > 0) as usize;
                level_diff += (g_level != h.level) as usize;
                // (B) the CPU marcher on the GPU's own ray and level.
                let gr = view::PrismRay {
                    entry: [g.entry[0], g.entry[1], g.entry[2]],
                    dir: [g.dir[0], g.dir[1], g.dir[2]],
                    alpha_exit: g.entry[3],
                };
                let c2 = march(s.level(g_level), &gr, m, &c.params);
                if c2.hit != g_hit {
                    same_ray_hit += 1;
                } else if g_hit {
                    both += 1;
                    if (c2.alpha - g.hit[0]).abs() > 1.0 / 65536.0 {
                        same_ray_alpha += 1;
                    }
                }
            }
            let tag = format!("{} {angle}° ×{dist}", m.name());
            eprintln!(
                "{tag}: {inside} px, {coarse} at level > 0, level differs on {level_diff}, \
                 hit differs {same_ray_hit}, α over {same_ray_alpha} of {both}"
            );
            if coarse * 2 < inside {
                failures.push(format!("{tag}: only {coarse} of {inside} px at level > 0"));
            }
            if level_diff * 100 > inside {
                failures.push(format!(
                    "{tag}: level differs on {level_diff} of {inside} px"
                ));
            }
            if same_ray_hit * 1000 > inside || same_ray_alpha * 1000 > both.max(1) {
                failures.push(format!(
                    "{tag}: hit differs on {same_ray_hit}, α on {same_ray_alpha} of {inside} px"
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));

    // LOD off: bit for bit the frame of a renderer without the chains.
    let mut plain = s.clone();
    plain.levels.clear();
    let mut r0 = Offscreen::new(&plain, &enc).unwrap();
    let cam = orbit(&s, 30.0, 4.0, 48, 48);
    for (m, p) in [settings[1], settings[3]] {
        let c = cfg(cam, m, p);
        let a = r.render_config(&c).unwrap();
        let b = r0.render_config(&c).unwrap();
        assert_eq!(a.rgba, b.rgba, "{m:?}");
        assert!(a.hits.iter().all(|h| h.level == 0));
    }
    // LOD asked of a renderer without levels: a parameter error, not a panic.
    let c = cfg(cam, Method::Zones, settings[3].1.with_lod(lod));
    assert!(matches!(r0.render_config(&c), Err(GpuError::Params(_))));
}
