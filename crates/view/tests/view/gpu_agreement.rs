//! GPU hit buffers against the CPU reference marchers, pixel by pixel.
//!
//! Runs on whatever adapter wgpu finds (lavapipe in CI). Ignored where the
//! build found no Vulkan driver (`build.rs`); with `SAFEZONE_REQUIRE_GPU=1` a
//! missing adapter fails.

use view::{Camera, CameraSpec};

use view::cpu::MarchResult;
use view::gpu::uniforms::{GpuHit, HIT_FLAG_CAPPED, HIT_FLAG_HIT, HIT_FLAG_RAY};
use view::gpu::{GpuError, MapEncodings, Offscreen};
use view::low_level::camera::{prism_ray, world_to_prism};
use view::low_level::march::{self, ZoneMode};
use view::Light;
use view::{Border, PrismRay, Surface, ZoneMap};
use view::{DebugScales, DebugView, RenderConfig};
use view::{MarchParams, Method, Skips};

pub(crate) const SIZE: u32 = 128;

pub(crate) fn require_gpu() -> bool {
    std::env::var("SAFEZONE_REQUIRE_GPU").is_ok_and(|v| v == "1")
}

// ---------------------------------------------------------------- camera ---

/// Orbit camera `theta` degrees from the normal.
pub(crate) fn orbit(surface: &Surface, theta: f32) -> Camera {
    let spec = CameraSpec::Orbit {
        angle_deg: theta,
        azimuth_deg: -60.0,
        distance: 1.6,
        fov_deg: 40.0,
    };
    Camera::new(
        &spec,
        surface.width,
        surface.height,
        surface.depth,
        SIZE,
        SIZE,
    )
    .unwrap()
}

// -------------------------------------------------------------- surfaces ---

/// Zone map by brute force over the design's window `R = ceil(δN + 0.5)`
/// (`mapgen::radius`, the one implementation of it).
fn zone_map(s: &Surface, deltas: &[f32], dilate: bool) -> ZoneMap {
    let (w, h) = (s.width as i64, s.height as i64);
    let mut texels = vec![[0.0f32; 4]; s.width * s.height];
    for (c, &d) in deltas.iter().enumerate() {
        let rs = mapgen::radius(f64::from(d), s.width) as i64;
        let rt = mapgen::radius(f64::from(d), s.height) as i64;
        // Separable: rows then columns.
        let mut tmp = vec![0.0f32; s.width * s.height];
        for j in 0..h {
            for i in 0..w {
                let mut v = if dilate { f32::MIN } else { f32::MAX };
                for k in -rs..=rs {
                    let x = s.texel(i + k, j);
                    v = if dilate { v.max(x) } else { v.min(x) };
                }
                tmp[(j * w + i) as usize] = v;
            }
        }
        for j in 0..h {
            for i in 0..w {
                let mut v = if dilate { f32::MIN } else { f32::MAX };
                for k in -rt..=rt {
                    let y = s.border.resolve(j + k, s.height) as i64;
                    let x = tmp[(y * w + i) as usize];
                    v = if dilate { v.max(x) } else { v.min(x) };
                }
                texels[(j * w + i) as usize][c] = v;
            }
        }
    }
    ZoneMap::new(s.width, s.height, deltas, texels).unwrap()
}

/// Normals by central differences (design §4), in (s, t, up) axes.
fn normals(s: &Surface) -> Vec<[f32; 3]> {
    let mut n = Vec::with_capacity(s.width * s.height);
    for j in 0..s.height as i64 {
        for i in 0..s.width as i64 {
            let gx = s.depth * s.width as f32 * (s.texel(i + 1, j) - s.texel(i - 1, j)) / 2.0;
            let gy = s.depth * s.width as f32 * (s.texel(i, j + 1) - s.texel(i, j - 1)) / 2.0;
            let l = (gx * gx + gy * gy + 1.0).sqrt();
            n.push([-gx / l, -gy / l, 1.0 / l]);
        }
    }
    n
}

pub(crate) fn brick() -> Surface {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../testdata/brick.png");
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0u8; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Grayscale);
    let heights = buf[..info.buffer_size()]
        .iter()
        .map(|&v| v as f32 / 255.0)
        .collect();
    let mut s = Surface::from_heights(
        info.width as usize,
        info.height as usize,
        Border::Wrap,
        heights,
        0.05,
    );
    s.normals = Some(normals(&s));
    s.dilation = Some(zone_map(&s, &[1.0 / 128.0, 1.0 / 32.0], true));
    s.erosion = Some(zone_map(&s, &[1.0 / 128.0, 1.0 / 32.0], false));
    s
}

/// One 1-texel spike on a flat 16² map at height `base` (8-bit values), clamp
/// border, dilation only (zones skip backwards through dilation only), no
/// normals (shading from the height gradient).
fn spike(base: f32) -> Surface {
    let mut h = vec![base; 16 * 16];
    h[7 * 16 + 9] = 1.0;
    let mut s = Surface::from_heights(16, 16, Border::Clamp, h, 0.3);
    s.dilation = Some(zone_map(&s, &[1.0 / 32.0], true));
    s
}

/// Smooth value noise, 64×48 (non-square texels per axis), unorm16, wrap.
pub(crate) fn noise() -> Surface {
    let (w, h) = (64usize, 48usize);
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut rnd = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let coarse: Vec<f64> = (0..16 * 12).map(|_| rnd()).collect();
    let mut heights = Vec::with_capacity(w * h);
    for j in 0..h {
        for i in 0..w {
            let x = i as f64 / 4.0;
            let y = j as f64 / 4.0;
            let (x0, y0) = (x.floor() as usize, y.floor() as usize);
            let (fx, fy) = (x - x0 as f64, y - y0 as f64);
            let g = |a: usize, b: usize| coarse[(b % 12) * 16 + (a % 16)];
            let v = g(x0, y0) * (1.0 - fx) * (1.0 - fy)
                + g(x0 + 1, y0) * fx * (1.0 - fy)
                + g(x0, y0 + 1) * (1.0 - fx) * fy
                + g(x0 + 1, y0 + 1) * fx * fy;
            let v = (v * 0.8 + 0.2 * rnd()).clamp(0.0, 1.0);
            heights.push(((v * 65535.0).round() as u16) as f32 / 65535.0);
        }
    }
    let mut s = Surface::from_heights(w, h, Border::Wrap, heights, 0.15);
    s.dilation = Some(zone_map(&s, &[1.0 / 128.0, 1.0 / 32.0, 1.0 / 8.0], true));
    s.erosion = Some(zone_map(&s, &[1.0 / 128.0, 1.0 / 32.0, 1.0 / 8.0], false));
    s
}

// ------------------------------------------------------------ comparison ---

/// The hits view of `method` from `camera` (the GPU renders it with the hit buffer).
pub(crate) fn settings(camera: Camera, method: Method, params: MarchParams) -> RenderConfig {
    RenderConfig {
        camera,
        method,
        params,
        light: Light::default(),
        debug: Some(DebugView::Hits),
    }
}

/// Debug scales of the agreement renders (only the colours depend on them).
pub(crate) const SCALES: DebugScales = DebugScales {
    steps: 100.0,
    depth: [0.0, 2.0],
};

/// Per-pixel tallies of one render against the CPU.
#[derive(Default, Debug)]
pub(crate) struct Stats {
    pub(crate) pixels: usize,
    /// (A) ray generation: prism coverage differs.
    pub(crate) coverage_mismatch: usize,
    /// (A) largest |E_gpu − E_cpu|∞ and |d_gpu − d_cpu|∞ where both have a ray.
    pub(crate) entry_err: f32,
    pub(crate) dir_err: f32,
    /// (B) the CPU marcher on the GPU's own ray (entry, dir, α_X read back).
    pub(crate) same_ray_hit_mismatch: usize,
    pub(crate) same_ray_both_hit: usize,
    pub(crate) same_ray_alpha_max: f32,
    pub(crate) same_ray_alpha_over: usize,
    pub(crate) same_ray_zone_fetch_mismatch: usize,
    pub(crate) same_ray_height_fetch_over: usize,
    /// (C) end to end: the CPU's own pixel ray and marcher.
    pub(crate) hit_mismatch: usize,
    pub(crate) both_hit: usize,
    pub(crate) alpha_over: usize,
    pub(crate) alpha_over_step: usize,
    pub(crate) capped: usize,
}

/// Bound on |α_gpu − α_cpu| for the same ray and the same decisions. The
/// marchers are the same f32 operations in the same order; what the GPU may do
/// differently is contract `a + b·c` into one fused multiply-add (ray points,
/// lerps, chord roots) and round divisions within the Vulkan bound, each worth
/// ≤ 1–3 ulp of its result. Grid points and bisection midpoints are exact, so
/// linear/relief agree to the bit unless a decision flips; a chord root
/// `lo + (hi − lo)·frac` inherits the error of `frac = f_lo/(f_lo − f_hi)`,
/// whose f values carry ≈ 4 ulp of the heights (≤ 1, ulp 6e-8) each; over up to
/// 32 secant steps with brackets ≤ Δ this stays below 2⁻¹⁶ ≈ 1.5e-5 (64 ulp at
/// α ≈ 2). Measured on lavapipe: ≤ 9.2e-6.
const TAU_ALPHA: f32 = 1.0 / 65536.0;

/// End to end, the GPU computes its own pixel ray. The near-plane origin has
/// prism coordinates up to `reach` = |o|∞ (≈ distance/depth along z), so the
/// unprojection (4-term dot products and a division, ≈ 8 roundings) and the
/// slab clip `E = o + t·d` carry absolute errors of tens of ulps of `reach`
/// (measured: entry differences up to 3e-6 at 0°, more at grazing entries).
/// A hit parameter that depends continuously on the ray (pom, zones' secant)
/// moves by about that much: bound `reach · 2⁻¹⁷` (128 ulp of `reach`) per
/// pixel, on ≥ 80% of common hits, and within one grid step on ≥ 99.9%.
const TAU_RAY: f32 = 1.0 / 131072.0;

pub(crate) fn check(name: &str, st: &Stats, end_to_end_hits: bool) -> Vec<String> {
    let mut bad = Vec::new();
    let frac = |n: usize, of: usize| n as f64 / of.max(1) as f64;
    if frac(st.coverage_mismatch, st.pixels) > 1e-3 {
        bad.push(format!(
            "{name}: prism coverage differs on {} px",
            st.coverage_mismatch
        ));
    }
    if frac(st.same_ray_hit_mismatch, st.pixels) > 1e-3 {
        bad.push(format!(
            "{name}: same ray, hit/miss differs on {} px",
            st.same_ray_hit_mismatch
        ));
    }
    if frac(st.same_ray_alpha_over, st.same_ray_both_hit) > 1e-3 {
        bad.push(format!(
            "{name}: same ray, α beyond {TAU_ALPHA} on {} px",
            st.same_ray_alpha_over
        ));
    }
    if frac(st.same_ray_zone_fetch_mismatch, st.pixels) > 1e-3
        || frac(st.same_ray_height_fetch_over, st.pixels) > 1e-3
    {
        bad.push(format!(
            "{name}: same ray, fetch counts differ (zone {} px, height {} px)",
            st.same_ray_zone_fetch_mismatch, st.same_ray_height_fetch_over
        ));
    }
    if end_to_end_hits && frac(st.hit_mismatch, st.pixels) > 1e-3 {
        bad.push(format!(
            "{name}: hit/miss differs on {} px",
            st.hit_mismatch
        ));
    }
    // End to end the rays differ by ulps (entry_err/dir_err), which may flip a
    // sample decision where f(α_k) ≈ 0: α then moves by up to one grid step Δ
    // (or to another surface crossing for grazing thin features).
    // At oblique views the perturbation is amplified by 1/|f'(α)| (grazing
    // rays, steep walls), so the ray-precision bound holds on most but not all
    // pixels (measured on lavapipe: ≥ 87% at 80°, ≥ 94% at 45°, ≥ 99% at 0°);
    // the strict twin check is (B) on the same ray.
    if frac(st.alpha_over, st.both_hit) > 0.2 || frac(st.alpha_over_step, st.both_hit) > 1e-3 {
        bad.push(format!(
            "{name}: α beyond the ray-precision bound on {} px, beyond one step on {} px (of {})",
            st.alpha_over, st.alpha_over_step, st.both_hit
        ));
    }
    bad
}

#[allow(clippy::too_many_arguments)]
pub(crate) fn compare(
    _name: &str,
    surface: &Surface,
    cam: &Camera,
    method: Method,
    params: MarchParams,
    gpu: &[GpuHit],
) -> (Stats, Vec<u8>) {
    let scale = world_to_prism(surface.width, surface.height, surface.depth);
    let m = method;
    let mut st = Stats::default();
    let mut diff = vec![0u8; (SIZE * SIZE * 4) as usize];
    for py in 0..SIZE {
        for px in 0..SIZE {
            let idx = (py * SIZE + px) as usize;
            let g = &gpu[idx];
            st.pixels += 1;
            let g_ray = g.counts[3] & HIT_FLAG_RAY != 0;
            let g_hit = g.counts[3] & HIT_FLAG_HIT != 0;
            if g.counts[3] & HIT_FLAG_CAPPED != 0 {
                st.capped += 1;
            }
            let (o, d) = cam.pixel_ray(px, py, SIZE, SIZE);
            let ray = prism_ray(scale, o, d);
            // Length scale of the ray's f32 arithmetic: the unclipped origin on
            // the near plane, in prism units (z is scaled by 1/depth).
            let reach = (0..3)
                .map(|k| (o[k] * scale[k]).abs())
                .fold(1.0f32, f32::max);
            let mut bad = false;
            if g_ray != ray.is_some() {
                st.coverage_mismatch += 1;
                bad = true;
            }
            // (B) the same ray on both.
            if g_ray {
                let gr = PrismRay {
                    entry: [g.entry[0], g.entry[1], g.entry[2]],
                    dir: [g.dir[0], g.dir[1], g.dir[2]],
                    alpha_exit: g.entry[3],
                };
                if let Some(r) = ray {
                    for k in 0..3 {
                        st.entry_err = st.entry_err.max((r.entry[k] - gr.entry[k]).abs());
                        st.dir_err = st.dir_err.max((r.dir[k] - gr.dir[k]).abs());
                    }
                }
                let c2 = march::march(surface, &gr, m, &params);
                if c2.hit != g_hit {
                    st.same_ray_hit_mismatch += 1;
                    bad = true;
                } else if g_hit {
                    st.same_ray_both_hit += 1;
                    let d = (g.hit[0] - c2.alpha).abs();
                    st.same_ray_alpha_max = st.same_ray_alpha_max.max(d);
                    if d > TAU_ALPHA {
                        st.same_ray_alpha_over += 1;
                        bad = true;
                    }
                }
                // Until-no-progress skips end when a step rounds to nothing,
                // which ulp-level differences move by a skip or two.
                if c2.zone_fetches != g.counts[1] && params.skips != Skips::UntilNoProgress {
                    st.same_ray_zone_fetch_mismatch += 1;
                }
                // A secant step that rounds onto a bracket end stops the loop
                // (zones.rs), so ulp-level differences may end refinement a few
                // iterations apart; every other loop must count the same.
                let slack = if method == Method::Zones {
                    params.refine
                } else {
                    0
                };
                if c2.height_fetches.abs_diff(g.counts[0]) > slack {
                    st.same_ray_height_fetch_over += 1;
                }
            }
            // (C) end to end.
            let cpu: Option<MarchResult> = ray.map(|r| march::march(surface, &r, m, &params));
            let c_hit = cpu.is_some_and(|c| c.hit);
            if g_hit != c_hit {
                st.hit_mismatch += 1;
            } else if g_hit {
                st.both_hit += 1;
                let d = (g.hit[0] - cpu.unwrap().alpha).abs();
                if d > TAU_ALPHA + reach * TAU_RAY {
                    st.alpha_over += 1;
                }
                if d > params.delta() + TAU_ALPHA {
                    st.alpha_over_step += 1;
                }
            }
            let o = idx * 4;
            let c = if bad {
                [255, 0, 0, 255]
            } else if g_hit != c_hit {
                [255, 160, 0, 255]
            } else if g_hit {
                [90, 90, 90, 255]
            } else {
                [0, 0, 0, 255]
            };
            diff[o..o + 4].copy_from_slice(&c);
        }
    }
    (st, diff)
}

pub(crate) fn write_png(path: &std::path::Path, rgba: &[u8]) {
    let f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut e = png::Encoder::new(f, SIZE, SIZE);
    e.set_color(png::ColorType::Rgba);
    e.set_depth(png::BitDepth::Eight);
    e.write_header().unwrap().write_image_data(rgba).unwrap();
}

fn run_surface(name: &str, surface: Surface, encodings: MapEncodings, end_to_end_hits: bool) {
    run_surface_with(name, surface, encodings, end_to_end_hits, false);
}

/// [`run_surface`]; with `every_pixel`, end-to-end hit/miss and prism coverage
/// must also agree on every pixel (no tolerance).
fn run_surface_with(
    name: &str,
    surface: Surface,
    encodings: MapEncodings,
    end_to_end_hits: bool,
    every_pixel: bool,
) {
    // maxmip needs the pyramid: mapgen's for the bundles, built from the
    // heights (the same values) for the hand-made surfaces.
    let surface = if surface.maxmip.is_some() {
        surface
    } else {
        surface.with_maxmip()
    };
    // Every surface also runs `cone` (its cone map from mapgen: the bundle's,
    // or built from the heights for the hand-built surfaces).
    let surface = if surface.cone.is_none() {
        surface.with_cone()
    } else {
        surface
    };
    let r = match Offscreen::new(&surface, &encodings) {
        Ok(r) => r,
        Err(GpuError::NoAdapter(e)) if !require_gpu() => {
            eprintln!("skipped: no adapter ({e})");
            return;
        }
        Err(e) => panic!("GPU renderer: {e}"),
    };
    let mut r = r;
    let methods: Vec<(Method, MarchParams, &str)> = vec![
        (
            Method::Linear,
            MarchParams::new(40.0, 0, Skips::Count(0)).unwrap(),
            "linear40",
        ),
        (
            Method::Relief,
            MarchParams::new(75.0, 2, Skips::Count(0)).unwrap(),
            "relief75r2",
        ),
        (
            Method::Pom,
            MarchParams::new(75.0, 0, Skips::Count(0)).unwrap(),
            "pom75",
        ),
        (
            Method::Zones,
            MarchParams::new(75.0, 3, Skips::Count(0)).unwrap(),
            "zones75s0",
        ),
        (
            Method::Zones,
            MarchParams::new(75.0, 3, Skips::Count(1)).unwrap(),
            "zones75s1",
        ),
        (
            Method::Zones,
            MarchParams::new(75.0, 3, Skips::Count(2)).unwrap(),
            "zones75s2",
        ),
        (
            Method::Zones,
            MarchParams::new(30.0, 5, Skips::UntilNoProgress).unwrap(),
            "zones30max",
        ),
        (
            Method::MaxMip,
            MarchParams::new(75.0, 0, Skips::Count(0)).unwrap(),
            "maxmip",
        ),
        (
            Method::Cone,
            MarchParams::new(75.0, 3, Skips::Count(0)).unwrap(),
            "cone75r3",
        ),
        (
            Method::Cone,
            MarchParams::new(20.0, 8, Skips::Count(0)).unwrap(),
            "cone20r8",
        ),
        (
            Method::Zones,
            MarchParams::new(75.0, 3, Skips::Count(2))
                .unwrap()
                .with_zone_mode(ZoneMode::Reprobe),
            "zones75s2reprobe",
        ),
        (
            Method::Zones,
            MarchParams::new(75.0, 3, Skips::Count(2))
                .unwrap()
                .with_zone_mode(ZoneMode::Boxes),
            "zones75s2boxes",
        ),
        (
            Method::Zones,
            MarchParams::new(30.0, 5, Skips::UntilNoProgress)
                .unwrap()
                .with_zone_mode(ZoneMode::Boxes),
            "zones30maxboxes",
        ),
    ];
    // The zone settings above without a mode of their own run as `ends`
    // (the paper's end skips); the mode cases follow.
    let methods: Vec<(Method, MarchParams, &str)> = methods
        .into_iter()
        .map(|(m, p, l)| {
            if l.ends_with("reprobe") || l.ends_with("boxes") {
                (m, p, l)
            } else {
                (m, p.with_zone_mode(ZoneMode::Ends), l)
            }
        })
        .collect();
    let mut failures = Vec::new();
    for theta in [0.0, 45.0, 80.0] {
        let cam = orbit(&surface, theta);
        for (m, p, label) in &methods {
            let frame = r.render(&settings(cam, *m, *p), &SCALES, true).unwrap();
            let tag = format!("{name}-{theta}-{label}");
            let hits = frame.quad_hits().unwrap();
            let (st, diff) = compare(&tag, &surface, &cam, *m, *p, hits);
            eprintln!("{tag}: {st:?}");
            let mut bad = check(&tag, &st, end_to_end_hits);
            if every_pixel && (st.hit_mismatch > 0 || st.coverage_mismatch > 0) {
                bad.push(format!(
                    "{tag}: hit/miss differs on {} px, coverage on {} px (every pixel must agree)",
                    st.hit_mismatch, st.coverage_mismatch
                ));
            }
            if !bad.is_empty() {
                let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
                let actual: Vec<u8> = hits
                    .iter()
                    .flat_map(|g| {
                        if g.counts[3] & HIT_FLAG_HIT != 0 {
                            [255; 4]
                        } else {
                            [0, 0, 0, 255]
                        }
                    })
                    .collect();
                write_png(&dir.join(format!("{tag}-actual.png")), &actual);
                write_png(&dir.join(format!("{tag}-difference.png")), &diff);
                eprintln!(
                    "wrote {tag}-actual.png and {tag}-difference.png to {}",
                    dir.display()
                );
                failures.extend(bad);
            }
        }
    }
    assert!(
        failures.is_empty(),
        "disagreements:\n{}",
        failures.join("\n")
    );
}

/// The brick sample through mapgen (16-bit PNG bundle: heights with normals,
/// dilation and erosion at mapgen's default δs) and back through read_bundle.
pub(crate) fn brick_bundle() -> (Surface, MapEncodings) {
    let input = std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../testdata/brick.png"
    ));
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("brick.bundle");
    let mut opts = mapgen::BuildOptions::default();
    opts.maps.push(mapgen::MapKind::MaxMip);
    opts.maps.push(mapgen::MapKind::Cone);
    opts.validate().unwrap();
    mapgen::build(input, &out, &opts, &|_| {}).unwrap();
    let b = mapgen::read_bundle(&out).unwrap();
    let enc = MapEncodings::from_manifest(&b.manifest);
    let mut s = Surface::from_heights(
        b.maps.width,
        b.maps.height,
        b.maps.border,
        b.maps.heights.unwrap(),
        b.maps.depth,
    );
    s.normals = b.maps.normals;
    s.dilation = b.maps.dilation;
    s.erosion = b.maps.erosion;
    s.maxmip = b.maps.maxmip;
    s.cone = b.maps.cone;
    (s, enc)
}

#[test]
#[cfg_attr(
    not(safezone_gpu),
    ignore = "no Vulkan driver found at build time (see crates/view/build.rs)"
)]
fn brick_bundle_agrees() {
    let (s, enc) = brick_bundle();
    run_surface("brick", s, enc, true);
}

#[test]
#[cfg_attr(
    not(safezone_gpu),
    ignore = "no Vulkan driver found at build time (see crates/view/build.rs)"
)]
fn brick_8bit_hand_built_agrees() {
    run_surface("brick8", brick(), MapEncodings::default(), true);
}

#[test]
#[cfg_attr(
    not(safezone_gpu),
    ignore = "no Vulkan driver found at build time (see crates/view/build.rs)"
)]
fn spike_agrees() {
    run_surface("spike", spike(0.25), MapEncodings::default(), true);
}

/// A spike on a floor at height exactly 0: a ray leaving the prism through the
/// floor has f(α_X) = z(α_X) − 0 = ±(a few ulps), so whether the CPU reference
/// itself reports the floor as hit is decided by rounding, and rays that
/// differ by an ulp (entry_err/dir_err) disagree on about half of the floor
/// pixels. The marchers must still agree on the same ray (criteria A and B);
/// end-to-end hit/miss is reported, not asserted.
#[test]
#[cfg_attr(
    not(safezone_gpu),
    ignore = "no Vulkan driver found at build time (see crates/view/build.rs)"
)]
fn spike_on_zero_floor_agrees_on_the_same_ray() {
    run_surface("spike0", spike(0.0), MapEncodings::default(), false);
}

#[test]
#[cfg_attr(
    not(safezone_gpu),
    ignore = "no Vulkan driver found at build time (see crates/view/build.rs)"
)]
fn noise_agrees() {
    run_surface("noise", noise(), MapEncodings::default(), true);
}

/// A 48² map whose middle 32² texels are at exactly 1.0 (the prism's top
/// face) on a ramp rising towards them, clamp border, both zone maps and
/// normals: rays entering through the top face start on the plateau, where
/// f(α_E) = 0 exactly; the entry point's axis must be snapped to the face on
/// both backends (`entry_axis` in `PrismRay::clip` and `shaders/ray.wgsl`) or
/// hit/miss flips with the last ulp of the entry.
pub(crate) fn plateau() -> Surface {
    let n = 48usize;
    let mut h = vec![0.0f32; n * n];
    for j in 0..n {
        for i in 0..n {
            let edge = i.min(j).min(n - 1 - i).min(n - 1 - j);
            h[j * n + i] = if edge >= 8 {
                1.0
            } else {
                (edge as f32 / 8.0 * 255.0).round() / 255.0
            };
        }
    }
    let mut s = Surface::from_heights(n, n, Border::Clamp, h, 0.1);
    s.normals = Some(normals(&s));
    s.dilation = Some(zone_map(&s, &[1.0 / 128.0, 1.0 / 32.0], true));
    s.erosion = Some(zone_map(&s, &[1.0 / 128.0, 1.0 / 32.0], false));
    s
}

/// testdata/cube_depth.png through mapgen with `invert` (a depth image: the
/// cube's top face becomes heights of exactly 1.0), mapgen's default maps.
fn cube_bundle() -> (Surface, MapEncodings) {
    let input = std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../testdata/cube_depth.png"
    ));
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cube.bundle");
    let mut opts = mapgen::BuildOptions::default();
    opts.decode.invert = true;
    opts.maps.push(mapgen::MapKind::MaxMip);
    opts.maps.push(mapgen::MapKind::Cone);
    opts.validate().unwrap();
    mapgen::build(input, &out, &opts, &|_| {}).unwrap();
    let b = mapgen::read_bundle(&out).unwrap();
    let enc = MapEncodings::from_manifest(&b.manifest);
    let heights = b.maps.heights.unwrap();
    assert!(
        heights.iter().filter(|&&v| v == 1.0).count() > heights.len() / 10,
        "the inverted cube has a large plateau at exactly 1.0"
    );
    let mut s = Surface::from_heights(
        b.maps.width,
        b.maps.height,
        b.maps.border,
        heights,
        b.maps.depth,
    );
    s.normals = b.maps.normals;
    s.dilation = b.maps.dilation;
    s.erosion = b.maps.erosion;
    s.maxmip = b.maps.maxmip;
    s.cone = b.maps.cone;
    (s, enc)
}

#[test]
#[cfg_attr(
    not(safezone_gpu),
    ignore = "no Vulkan driver found at build time (see crates/view/build.rs)"
)]
fn full_height_plateau_agrees_on_every_pixel() {
    let s = plateau();
    assert!(s.heights.iter().filter(|&&v| v == 1.0).count() >= 32 * 32);
    run_surface_with("plateau", s, MapEncodings::default(), true, true);
}

#[test]
#[cfg_attr(
    not(safezone_gpu),
    ignore = "no Vulkan driver found at build time (see crates/view/build.rs)"
)]
fn inverted_cube_agrees_on_every_pixel() {
    let (s, enc) = cube_bundle();
    run_surface_with("cube", s, enc, true, true);
}

/// Pixels without a hit get the same colour on both backends in every view
/// (docs/design.md §8, "Misses"): the GPU discards them, leaving the target's
/// clear colour (black), and the CPU paints them black too — in the prism
/// (a ray through the prism that meets no surface) and outside it alike.
/// Exact equality, on every pixel that both backends miss; the grazing view
/// makes sure there are in-prism misses to compare.
#[test]
#[cfg_attr(
    not(safezone_gpu),
    ignore = "no Vulkan driver found at build time (see crates/view/build.rs)"
)]
fn misses_have_the_same_colour_on_both_backends() {
    use view::cpu::render_cpu;
    use view::low_level::render::DebugView as Dv;
    let (surface, enc) = brick_bundle();
    let mut r = match Offscreen::new(&surface, &enc) {
        Ok(r) => r,
        Err(GpuError::NoAdapter(e)) if !require_gpu() => {
            eprintln!("skipped: no adapter ({e})");
            return;
        }
        Err(e) => panic!("GPU renderer: {e}"),
    };
    let mut failures = Vec::new();
    let mut in_prism_misses = 0usize;
    for theta in [45.0f32, 85.0] {
        for debug in [None, Some(Dv::Depth), Some(Dv::Normal)] {
            let cfg = RenderConfig {
                camera: orbit(&surface, theta),
                method: Method::Zones,
                params: MarchParams::new(75.0, 3, Skips::Count(2)).unwrap(),
                light: Light::default(),
                debug,
            };
            let cpu = render_cpu(&surface, &cfg);
            let gpu = r.render_config(&cfg).unwrap();
            let mut differ = 0usize;
            for (i, (c, g)) in cpu.hits.iter().zip(&gpu.hits).enumerate() {
                if c.hit || g.hit {
                    continue;
                }
                if c.in_prism && g.in_prism {
                    in_prism_misses += 1;
                }
                if cpu.rgba[i * 4..i * 4 + 4] != gpu.rgba[i * 4..i * 4 + 4] {
                    differ += 1;
                }
            }
            if differ > 0 {
                failures.push(format!("{theta}° {debug:?}: {differ} missed px differ"));
            }
        }
    }
    assert!(
        in_prism_misses > 0,
        "the views have no in-prism misses to compare"
    );
    assert!(
        failures.is_empty(),
        "miss colours:\n{}",
        failures.join("\n")
    );
}

// ---------------------------------------------------------------- images ---

/// Shaded images and the debug views, GPU `render_config` against
/// `render_cpu`, on the pixels both backends hit (misses are compared in
/// `misses_have_the_same_colour_on_both_backends`). Shading is the same f32
/// Blinn-Phong on normals interpolated at hit points that agree to ≈ 1e-5, so
/// a pixel differs by the final 8-bit rounding (≤ 1 level; pow/sqrt on the GPU
/// are within a few ulps) — except where end-to-end rays flip a sample
/// decision (≤ 1% of pixels above) and the hit lands a step away. Criterion:
/// ≥ 99% of common pixels within 2 levels in every channel, and RGB RMSE ≤ 4
/// levels over all common pixels (a 1% flip population at full contrast
/// would give 25; the measured RMSE on lavapipe is printed).
#[test]
#[cfg_attr(
    not(safezone_gpu),
    ignore = "no Vulkan driver found at build time (see crates/view/build.rs)"
)]
fn shaded_and_debug_images_agree() {
    use view::cpu::render_cpu;
    use view::low_level::render::DebugView as Dv;
    let (surface, enc) = brick_bundle();
    let mut r = match Offscreen::new(&surface, &enc) {
        Ok(r) => r,
        Err(GpuError::NoAdapter(e)) if !require_gpu() => {
            eprintln!("skipped: no adapter ({e})");
            return;
        }
        Err(e) => panic!("GPU renderer: {e}"),
    };
    let mut failures = Vec::new();
    for theta in [0.0f32, 45.0, 80.0] {
        for (method, params, debug) in [
            (
                Method::Relief,
                MarchParams::new(75.0, 2, Skips::Count(0)).unwrap(),
                None,
            ),
            (
                Method::Zones,
                MarchParams::new(75.0, 3, Skips::Count(2)).unwrap(),
                None,
            ),
            (
                Method::Zones,
                MarchParams::new(75.0, 3, Skips::Count(2)).unwrap(),
                Some(Dv::Normal),
            ),
            (
                Method::Pom,
                MarchParams::new(40.0, 0, Skips::Count(0)).unwrap(),
                Some(Dv::Depth),
            ),
            // Steps: relief's iteration counts are exact on the same ray; zones'
            // secant may stop an iteration apart (checked with slack above).
            (
                Method::Relief,
                MarchParams::new(75.0, 3, Skips::Count(0)).unwrap(),
                Some(Dv::Steps),
            ),
            (
                Method::Linear,
                MarchParams::new(40.0, 0, Skips::Count(0)).unwrap(),
                Some(Dv::Hits),
            ),
        ] {
            let camera = orbit(&surface, theta);
            let cfg = RenderConfig {
                camera,
                method,
                params,
                light: Light::default(),
                debug,
            };
            let cpu = render_cpu(&surface, &cfg);
            let gpu = r.render_config(&cfg).unwrap();
            let (mut n, mut close, mut sq) = (0usize, 0usize, 0f64);
            let mut diff = vec![0u8; cpu.rgba.len()];
            // Steps and hits draw in-prism misses too; the others only hits.
            let draws_misses = matches!(debug, Some(Dv::Steps) | Some(Dv::Hits));
            for (i, (c, g)) in cpu.hits.iter().zip(&gpu.hits).enumerate() {
                let common = if draws_misses {
                    c.in_prism && g.in_prism
                } else {
                    c.hit && g.hit
                };
                if !common {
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
                diff[i * 4..i * 4 + 4].copy_from_slice(&[worst.saturating_mul(16), 0, 0, 255]);
            }
            let rmse = (sq / n.max(1) as f64).sqrt();
            let tag = format!("image-{theta}-{}-{:?}", method.name(), debug);
            eprintln!("{tag}: {n} common px, {close} within 2 levels, RMSE {rmse:.3}");
            if n == 0 || (close as f64) < 0.99 * n as f64 || rmse > 4.0 {
                let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
                write_png(&dir.join(format!("{tag}-actual.png")), &gpu.rgba);
                write_png(&dir.join(format!("{tag}-difference.png")), &diff);
                failures.push(format!(
                    "{tag}: {close}/{n} within 2 levels, RMSE {rmse:.3}"
                ));
            }
        }
    }
    assert!(
        failures.is_empty(),
        "image disagreements:\n{}",
        failures.join("\n")
    );
}

// ---------------------------------------------------------------- errors ---

#[test]
#[cfg_attr(
    not(safezone_gpu),
    ignore = "no Vulkan driver found at build time (see crates/view/build.rs)"
)]
fn missing_maps_and_oversized_maps_are_clear_errors() {
    let flat = Surface::from_heights(8, 8, Border::Wrap, vec![0.5; 64], 0.1);
    let mut r = match Offscreen::new(&flat, &MapEncodings::default()) {
        Ok(r) => r,
        Err(GpuError::NoAdapter(e)) if !require_gpu() => {
            eprintln!("skipped: no adapter ({e})");
            return;
        }
        Err(e) => panic!("GPU renderer: {e}"),
    };
    let cam = orbit(&flat, 30.0);
    // zones with skips needs the dilation map…
    let s = settings(
        cam,
        Method::Zones,
        MarchParams::new(20.0, 2, Skips::Count(1)).unwrap(),
    );
    match r.render(&s, &SCALES, true) {
        Err(GpuError::MissingMap {
            map: "dilation", ..
        }) => {}
        other => panic!("expected MissingMap(dilation), got {other:?}"),
    }
    // …but not without skips (the zone maps are then not bound at all).
    let s0 = settings(
        cam,
        Method::Zones,
        MarchParams::new(20.0, 2, Skips::Count(0)).unwrap(),
    );
    assert!(r.render(&s0, &SCALES, true).is_ok());
    // cone needs the cone map.
    let sc = settings(
        cam,
        Method::Cone,
        MarchParams::new(20.0, 2, Skips::Count(0)).unwrap(),
    );
    match r.render(&sc, &SCALES, true) {
        Err(GpuError::MissingMap { map: "cone", .. }) => {}
        other => panic!("expected MissingMap(cone), got {other:?}"),
    }
    // exact and the error view are CPU only.
    for (method, debug, what) in [
        (Method::Exact, None, "method `exact`"),
        (Method::Linear, Some(DebugView::Error), "debug view `error`"),
    ] {
        let c = RenderConfig {
            method,
            debug,
            ..s0
        };
        match r.render(&c, &SCALES, false) {
            Err(e @ GpuError::Params(_)) => assert!(e.to_string().contains(what), "{e}"),
            other => panic!("expected Params({what}), got {other:?}"),
        }
    }
    // A map wider than the adapter's limit.
    let max = r.ctx.limits.max_texture_dimension_2d as usize;
    let wide = Surface::from_heights(max + 1, 1, Border::Clamp, vec![0.0; max + 1], 0.1);
    match Offscreen::new(&wide, &MapEncodings::default()) {
        Err(e @ GpuError::TooLarge { .. }) => {
            assert!(e.to_string().contains(&format!("{}", max + 1)), "{e}")
        }
        Err(e) => panic!("expected TooLarge, got {e}"),
        Ok(_) => panic!("expected TooLarge, got a renderer"),
    }
}
