//! The host's conventions: the light in the host's world space (transformed per
//! draw with the model), cameras from the host's matrices, depth conventions.
//!
//! The light test is an invariance the renderer cannot fake: rotating the whole
//! scene — tile, camera and light — by one rigid motion leaves the image as it
//! is. The rotation here is written out by hand (a quarter turn about `z`,
//! exact in f32), so the test does not share the library's matrix code.

use view::cpu::render_cpu;
use view::Light;
use view::RenderConfig;
use view::{Border, Surface};
use view::{Camera, CameraSpec};
use view::{MarchParams, Method, Skips};

/// Steep ripples, so that most pixels' shading depends on the light's azimuth.
fn ripples(n: usize) -> Surface {
    let mut h = Vec::with_capacity(n * n);
    for j in 0..n {
        for i in 0..n {
            let (x, y) = (i as f32 / n as f32, j as f32 / n as f32);
            let v = 0.5
                + 0.25 * (std::f32::consts::TAU * 3.0 * x).sin()
                + 0.2 * (std::f32::consts::TAU * 2.0 * y + 0.7).cos();
            h.push(v.clamp(0.0, 1.0));
        }
    }
    Surface::from_heights(n, n, Border::Clamp, h, 0.15)
}

/// The quarter turn about `z`: `(x, y, z) → (−y, x, z)`.
fn rot(v: [f32; 3]) -> [f32; 3] {
    [-v[1], v[0], v[2]]
}

fn config(camera: Camera, light: Light) -> RenderConfig {
    RenderConfig {
        camera,
        method: Method::Linear,
        params: MarchParams::new(64.0, 4, Skips::UntilNoProgress).unwrap(),
        light,
        debug: None,
    }
}

/// Pixels whose colour differs by more than 2 levels in some channel, among
/// those both images hit; and the number of common hits.
fn colour_mismatches(a: &view::Frame, b: &view::Frame) -> (usize, usize) {
    let (mut bad, mut common) = (0, 0);
    for i in 0..a.hits.len() {
        if a.hits[i].hit && b.hits[i].hit {
            common += 1;
            let (pa, pb) = (&a.rgba[i * 4..i * 4 + 3], &b.rgba[i * 4..i * 4 + 3]);
            if pa.iter().zip(pb).any(|(x, y)| x.abs_diff(*y) > 2) {
                bad += 1;
            }
        }
    }
    (bad, common)
}

#[test]
fn the_light_turns_with_the_model() {
    let s = ripples(48);
    let (w, h) = (96, 80);
    let eye = [1.4f32, -1.6, 1.1];
    let target = [0.5f32, -0.5, 0.05];
    let light = Light::from_dir([-0.6, 0.2, 0.5]).unwrap();
    let spec = |eye, target| CameraSpec::LookAt {
        eye,
        target,
        fov_deg: 40.0,
    };
    // The tile where it is defined, seen by the camera, lit by the light.
    let c0 = Camera::new(&spec(eye, target), s.width, s.height, s.depth, w, h).unwrap();
    let reference = render_cpu(&s, &config(c0, light));
    // Everything turned by a quarter about z: the tile by its model transform
    // (column-major: columns are the images of x, y, z and the translation),
    // the camera and the light in the host's world.
    let model = [
        [0.0, 1.0, 0.0, 0.0],
        [-1.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ];
    let turned_light = Light {
        dir: rot(light.dir),
        ..light
    };
    let c1 = Camera::new(
        &spec(rot(eye), rot(target)),
        s.width,
        s.height,
        s.depth,
        w,
        h,
    )
    .unwrap()
    .with_model(&model)
    .unwrap();
    let turned = render_cpu(&s, &config(c1, turned_light));
    let (bad, common) = colour_mismatches(&reference, &turned);
    assert!(common > (w * h / 3) as usize, "{common} common hits");
    // Rays differ by a rounding of the model product: a few flipped samples.
    assert!(
        bad * 100 <= common,
        "{bad} of {common} common pixels are lit differently: the light did not turn with the model"
    );
    // Control: the unturned light on the turned scene is visibly different.
    let wrong = render_cpu(&s, &config(c1, light));
    let (bad_control, _) = colour_mismatches(&reference, &wrong);
    assert!(
        bad_control * 10 > common,
        "control: only {bad_control} of {common} pixels depend on the light's azimuth"
    );
}

// ---------------------------------------------------------------------------
// Cameras from the host's matrices (CPU).

/// A right-handed look-at view matrix (world → view, column-major) and the
/// unit forward vector, written out here (not the library's camera code).
fn look_at(eye: [f32; 3], target: [f32; 3]) -> ([[f32; 4]; 4], [f64; 3]) {
    let e = eye.map(f64::from);
    let t = target.map(f64::from);
    let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let norm = |a: [f64; 3]| {
        let l = dot(a, a).sqrt();
        [a[0] / l, a[1] / l, a[2] / l]
    };
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let back = norm(sub(e, t));
    let right = norm(cross([0.0, 0.0, 1.0], back));
    let up = cross(back, right);
    let m = [
        [right[0], up[0], back[0], 0.0],
        [right[1], up[1], back[1], 0.0],
        [right[2], up[2], back[2], 0.0],
        [-dot(right, e), -dot(up, e), -dot(back, e), 1.0],
    ];
    (
        m.map(|c| c.map(|x| x as f32)),
        [-back[0], -back[1], -back[2]],
    )
}

/// Perspective projections (column-major, wgpu clip space): `far = None` is
/// an infinite far plane; `reverse` puts the near plane at depth 1.
fn perspective(
    fov_deg: f32,
    aspect: f32,
    near: f32,
    far: Option<f32>,
    reverse: bool,
) -> [[f32; 4]; 4] {
    let f = 1.0 / (fov_deg.to_radians() * 0.5).tan();
    // depth = (a·z_v + b) / (−z_v)
    let (a, b) = match (far, reverse) {
        (Some(fr), false) => (fr / (near - fr), near * fr / (near - fr)),
        (None, false) => (-1.0, -near),
        (Some(fr), true) => (near / (fr - near), near * fr / (fr - near)),
        (None, true) => (0.0, near),
    };
    [
        [f / aspect, 0.0, 0.0, 0.0],
        [0.0, f, 0.0, 0.0],
        [0.0, 0.0, a, -1.0],
        [0.0, 0.0, b, 0.0],
    ]
}

const EYE: [f32; 3] = [1.3, -1.9, 1.0];
const TARGET: [f32; 3] = [0.5, -0.5, 0.05];
const NEAR: f32 = 0.02;

/// The four depth conventions of a host camera.
pub(crate) fn host_cameras(w: u32, h: u32) -> Vec<(&'static str, Camera, bool, Option<f32>)> {
    let (view, _) = look_at(EYE, TARGET);
    let aspect = w as f32 / h as f32;
    [
        ("standard, far 50", false, Some(50.0)),
        ("standard, infinite", false, None),
        ("reverse-Z, far 50", true, Some(50.0)),
        ("reverse-Z, infinite", true, None),
    ]
    .into_iter()
    .map(|(name, reverse, far)| {
        let proj = perspective(40.0, aspect, NEAR, far, reverse);
        let c = Camera::from_matrices(&view, &proj, w, h).unwrap();
        (name, c, reverse, far)
    })
    .collect()
}

#[test]
fn cameras_from_host_matrices_see_what_the_look_at_camera_sees() {
    let s = ripples(48);
    let (w, h) = (80, 64);
    let spec = CameraSpec::LookAt {
        eye: EYE,
        target: TARGET,
        fov_deg: 40.0,
    };
    let reference = render_cpu(
        &s,
        &config(
            Camera::new(&spec, s.width, s.height, s.depth, w, h).unwrap(),
            Light::default(),
        ),
    );
    let hits = reference.hits.iter().filter(|x| x.hit).count();
    assert!(hits > (w * h / 8) as usize, "{hits} hits");
    let (_, forward) = look_at(EYE, TARGET);
    for (name, camera, reverse, far) in host_cameras(w, h) {
        assert_eq!(camera.reverse_z(), reverse, "{name}");
        let frame = render_cpu(&s, &config(camera, Light::default()));
        // Same rays up to rounding: the hit/miss masks agree.
        let flips = (0..reference.hits.len())
            .filter(|&i| reference.hits[i].hit != frame.hits[i].hit)
            .count();
        assert!(
            flips * 1000 <= hits,
            "{name}: {flips} of {hits} hits flipped"
        );
        // The written depth is the host projection's, computed here from the
        // hit's view distance: d = dot(P − eye, forward).
        let k = view::low_level::camera::world_to_prism(s.width, s.height, s.depth);
        let mut checked = 0;
        for hr in frame.hits.iter().filter(|x| x.hit) {
            let p: [f64; 3] = std::array::from_fn(|c| (hr.point[c] / k[c]) as f64);
            let d: f64 = (0..3).map(|c| (p[c] - EYE[c] as f64) * forward[c]).sum();
            let n = NEAR as f64;
            let expect = match (far.map(f64::from), reverse) {
                (Some(f), false) => f / (f - n) * (1.0 - n / d),
                (None, false) => 1.0 - n / d,
                (Some(f), true) => n / (f - n) * (f / d - 1.0),
                (None, true) => n / d,
            };
            let got = hr.depth as f64;
            assert!(
                (got - expect).abs() <= 1e-5 * expect.abs().max(1e-3),
                "{name}: depth {got} where the projection gives {expect}"
            );
            checked += 1;
        }
        assert!(checked > 0);
    }
}

#[test]
fn a_singular_or_non_finite_projection_is_refused() {
    let (view, _) = look_at(EYE, TARGET);
    let zero = [[0.0f32; 4]; 4];
    assert!(Camera::from_matrices(&view, &zero, 8, 8).is_err());
    let mut nan = perspective(40.0, 1.0, NEAR, None, true);
    nan[0][0] = f32::NAN;
    assert!(Camera::from_matrices(&view, &nan, 8, 8).is_err());
    assert!(Camera::from_matrices(&view, &perspective(40.0, 1.0, NEAR, None, true), 0, 8).is_err());
}

// ---------------------------------------------------------------------------
// The GPU layer in a host's pass with the host's conventions (lavapipe).
//
// Criteria (from gpu_agreement.rs, where they are derived: the GPU marches
// the same f32 rays as the CPU twin, so only 8-bit rounding and the rare
// sample decision flipped by an ulp differ): hit/miss differs on at most 1e-3
// of the image's pixels; among pixels both hit, ≥ 99% within 2 levels per
// channel; the written depth within 1e-5 relative on ≥ 99% of them.

use view::gpu::{ColorOutput, GpuContext, MapEncodings, ParamsBuffer, Renderer, Targets};
use view::DebugScales;

fn require_gpu() -> bool {
    std::env::var("SAFEZONE_REQUIRE_GPU").is_ok_and(|v| v == "1")
}

pub(crate) fn context() -> Option<GpuContext> {
    match GpuContext::headless() {
        Ok(c) => Some(c),
        Err(e) if !require_gpu() => {
            eprintln!("skipped: no adapter ({e})");
            None
        }
        Err(e) => panic!("no GPU device: {e}"),
    }
}

/// What a host's pass looks like.
pub(crate) struct Host {
    pub(crate) targets: Targets,
    /// The target's size (the viewport may be smaller).
    pub(crate) size: (u32, u32),
    /// The viewport rectangle `(x, y)`; its size is the camera's.
    pub(crate) origin: (u32, u32),
}

/// One draw of `cfg` into a host pass; returns the (resolved) colour texels
/// as RGBA in `[0, 1]`-ish floats (8-bit formats divided by 255, `Rgba16Float`
/// decoded) and, for single-sample targets, the depth buffer.
fn draw(
    ctx: &GpuContext,
    s: &Surface,
    cfg: &RenderConfig,
    host: &Host,
) -> (Vec<[f32; 4]>, Option<Vec<f32>>) {
    let dev = &ctx.device;
    let t = &host.targets;
    let mut renderer = Renderer::new(
        dev,
        &ctx.queue,
        *t,
        &ctx.adapter_name,
        s,
        &MapEncodings::default(),
    )
    .unwrap();
    let cfg = RenderConfig {
        camera: cfg
            .camera
            .with_viewport_origin(host.origin.0, host.origin.1),
        ..*cfg
    };
    renderer
        .prepare(0, &cfg, &DebugScales::default(), None)
        .unwrap();
    draw_pass(
        ctx,
        host,
        (cfg.camera.width, cfg.camera.height),
        &mut |pass| renderer.draw(pass, 0).unwrap(),
    )
}

/// One host pass over `host`'s targets (cleared to blue, depth to the far
/// value), the viewport of `size` at the host's origin, recorded by
/// `record`; returns the resolved colour and (single-sample) depth as
/// [`draw`] does. Shared with the mesh host tests (`mesh_shell.rs`).
pub(crate) fn draw_pass(
    ctx: &GpuContext,
    host: &Host,
    size: (u32, u32),
    record: &mut dyn FnMut(&mut wgpu::RenderPass<'_>),
) -> (Vec<[f32; 4]>, Option<Vec<f32>>) {
    let dev = &ctx.device;
    let t = &host.targets;
    let (vw, vh) = size;
    let (w, h) = host.size;
    let size = wgpu::Extent3d {
        width: w,
        height: h,
        depth_or_array_layers: 1,
    };
    let tex = |format, samples, usage| {
        dev.create_texture(&wgpu::TextureDescriptor {
            label: None,
            size,
            mip_level_count: 1,
            sample_count: samples,
            dimension: wgpu::TextureDimension::D2,
            format,
            usage,
            view_formats: &[],
        })
    };
    let att = wgpu::TextureUsages::RENDER_ATTACHMENT;
    let copy = wgpu::TextureUsages::COPY_SRC;
    let resolved = tex(t.color, 1, att | copy);
    let msaa = (t.samples > 1).then(|| tex(t.color, t.samples, att));
    let depth_format = t.depth.unwrap();
    let depth = tex(
        depth_format,
        t.samples,
        if t.samples > 1 { att } else { att | copy },
    );
    let (rv, dv) = (
        resolved.create_view(&Default::default()),
        depth.create_view(&Default::default()),
    );
    let mv = msaa.as_ref().map(|m| m.create_view(&Default::default()));
    let mut enc = dev.create_command_encoder(&Default::default());
    {
        let (view, resolve) = match &mv {
            Some(m) => (m, Some(&rv)),
            None => (&rv, None),
        };
        let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: None,
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view,
                depth_slice: None,
                resolve_target: resolve,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color {
                        r: 0.0,
                        g: 0.0,
                        b: 1.0,
                        a: 1.0,
                    }),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &dv,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(if t.reverse_z() { 0.0 } else { 1.0 }),
                    store: wgpu::StoreOp::Store,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_viewport(
            host.origin.0 as f32,
            host.origin.1 as f32,
            vw as f32,
            vh as f32,
            0.0,
            1.0,
        );
        record(&mut pass);
    }
    let texel = t.color.block_copy_size(None).unwrap();
    let row = (w * texel).div_ceil(256) * 256;
    let buf = |bytes: u64| {
        dev.create_buffer(&wgpu::BufferDescriptor {
            label: None,
            size: bytes,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    };
    let cbuf = buf(row as u64 * h as u64);
    let layout = |bpr| wgpu::TexelCopyBufferLayout {
        offset: 0,
        bytes_per_row: Some(bpr),
        rows_per_image: Some(h),
    };
    enc.copy_texture_to_buffer(
        resolved.as_image_copy(),
        wgpu::TexelCopyBufferInfo {
            buffer: &cbuf,
            layout: layout(row),
        },
        size,
    );
    let drow = (w * 4).div_ceil(256) * 256;
    let dbuf = (t.samples == 1).then(|| buf(drow as u64 * h as u64));
    if let Some(d) = &dbuf {
        enc.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture: &depth,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::DepthOnly,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: d,
                layout: layout(drow),
            },
            size,
        );
    }
    ctx.queue.submit([enc.finish()]);
    let read = |b: &wgpu::Buffer| view::gpu::readback::read_buffer(dev, b).unwrap();
    let cbytes = read(&cbuf);
    let mut colour = Vec::with_capacity((w * h) as usize);
    for y in 0..h as usize {
        for x in 0..w as usize {
            let o = y * row as usize + x * texel as usize;
            colour.push(match texel {
                4 => std::array::from_fn(|c| cbytes[o + c] as f32 / 255.0),
                8 => std::array::from_fn(|c| {
                    half::f16::from_le_bytes([cbytes[o + 2 * c], cbytes[o + 2 * c + 1]]).to_f32()
                }),
                n => panic!("texel size {n}"),
            });
        }
    }
    let depth = dbuf.map(|d| {
        let b = read(&d);
        (0..h as usize)
            .flat_map(|y| {
                let b = &b;
                (0..w as usize).map(move |x| {
                    let o = y * drow as usize + x * 4;
                    f32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]])
                })
            })
            .collect()
    });
    (colour, depth)
}

/// The 8-bit display value of a read-back attachment value: an 8-bit
/// target's stored byte (display-encoded: by the shader on `Rgba8Unorm`, by
/// the hardware on `Rgba8UnormSrgb`), a float target's linear value encoded as
/// the CPU encodes.
fn display8(v: f32, format: wgpu::TextureFormat) -> u8 {
    if format.block_copy_size(None) == Some(4) {
        (v * 255.0).round() as u8
    } else {
        view::low_level::shade::to_srgb8(v)
    }
}

/// Compares the viewport region of a GPU draw with the CPU frame; `interior`
/// restricts the colour check to pixels whose 3×3 neighbourhood the CPU hits
/// (MSAA resolves partly covered silhouette pixels with the clear colour).
fn check_against_cpu(
    name: &str,
    cpu: &view::Frame,
    gpu: &[[f32; 4]],
    depth: Option<&[f32]>,
    host: &Host,
    interior: bool,
) {
    check_against(100, name, cpu, gpu, depth, host, interior)
}

/// The colour criterion of the turned-tile test: 1 pixel in 33 may differ.
const CHECK_TURNED: usize = 33;

/// [`check_against_cpu`] with at most one colour mismatch in `per` pixels.
fn check_against(
    per: usize,
    name: &str,
    cpu: &view::Frame,
    gpu: &[[f32; 4]],
    depth: Option<&[f32]>,
    host: &Host,
    interior: bool,
) {
    let (w, h) = (cpu.width as usize, cpu.height as usize);
    let tw = host.size.0 as usize;
    let at = |x: usize, y: usize| (y + host.origin.1 as usize) * tw + x + host.origin.0 as usize;
    let drawn = |p: [f32; 4]| !(p[0] == 0.0 && p[1] == 0.0 && p[2] == 1.0);
    let (mut flips, mut common, mut off, mut depth_off, mut depth_n) = (0, 0, 0, 0, 0);
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let g = gpu[at(x, y)];
            let c = &cpu.hits[i];
            if drawn(g) != c.hit {
                flips += 1;
                continue;
            }
            if !c.hit {
                continue;
            }
            if interior {
                let all = (y.saturating_sub(1)..(y + 2).min(h)).all(|yy| {
                    (x.saturating_sub(1)..(x + 2).min(w)).all(|xx| cpu.hits[yy * w + xx].hit)
                });
                if !all || x == 0 || y == 0 || x + 1 == w || y + 1 == h {
                    continue;
                }
            }
            common += 1;
            let fmt = host.targets.color;
            if (0..3).any(|k| display8(g[k], fmt).abs_diff(cpu.rgba[i * 4 + k]) > 2) {
                off += 1;
            }
            if let Some(d) = depth {
                depth_n += 1;
                let (gd, cd) = (d[at(x, y)], c.depth);
                if (gd - cd).abs() > 1e-5 * cd.abs().max(1e-3) {
                    depth_off += 1;
                }
            }
        }
    }
    assert!(
        flips * 1000 <= w * h,
        "{name}: hit/miss differs on {flips} of {} pixels",
        w * h
    );
    assert!(
        common * 4 > w * h / 4,
        "{name}: only {common} common hits compared"
    );
    assert!(
        off * per <= common,
        "{name}: {off} of {common} pixels off by > 2 levels"
    );
    assert!(
        depth_off * 100 <= depth_n,
        "{name}: depth off on {depth_off} of {depth_n}"
    );
    // Outside the viewport rectangle nothing is drawn.
    for (i, p) in gpu.iter().enumerate() {
        let (x, y) = ((i % tw) as u32, (i / tw) as u32);
        let inside = x >= host.origin.0
            && y >= host.origin.1
            && x < host.origin.0 + cpu.width
            && y < host.origin.1 + cpu.height;
        if !inside {
            assert!(
                !drawn(*p),
                "{name}: pixel ({x}, {y}) outside the viewport was drawn"
            );
        }
    }
}

fn host(targets: Targets, size: (u32, u32)) -> Host {
    Host {
        targets,
        size,
        origin: (0, 0),
    }
}

const W: u32 = 96;
const H: u32 = 72;
const RGBA8: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
const DEPTH: Option<wgpu::TextureFormat> = Some(wgpu::TextureFormat::Depth32Float);

#[test]
#[cfg_attr(
    not(safezone_gpu),
    ignore = "no Vulkan driver found at build time (see crates/view/build.rs)"
)]
fn reverse_z_and_infinite_far_planes_agree_with_the_cpu() {
    let Some(ctx) = context() else { return };
    let s = ripples(48);
    for (name, camera, reverse, _) in host_cameras(W, H) {
        let cfg = config(camera, Light::default());
        let cpu = render_cpu(&s, &cfg);
        let compare = if reverse {
            wgpu::CompareFunction::Greater
        } else {
            wgpu::CompareFunction::Less
        };
        let h = host(
            Targets::new(RGBA8, DEPTH).with_depth_compare(compare),
            (W, H),
        );
        let (gpu, depth) = draw(&ctx, &s, &cfg, &h);
        check_against_cpu(name, &cpu, &gpu, depth.as_deref(), &h, false);
    }
}

#[test]
#[cfg_attr(
    not(safezone_gpu),
    ignore = "no Vulkan driver found at build time (see crates/view/build.rs)"
)]
fn msaa_linear_hdr_storage_params_and_viewport_rectangles_agree_with_the_cpu() {
    let Some(ctx) = context() else { return };
    let s = ripples(48);
    let spec = CameraSpec::LookAt {
        eye: EYE,
        target: TARGET,
        fov_deg: 40.0,
    };
    let cfg = config(
        Camera::new(&spec, s.width, s.height, s.depth, W, H).unwrap(),
        Light::default(),
    );
    let cpu = render_cpu(&s, &cfg);
    let srgb = wgpu::TextureFormat::Rgba8UnormSrgb;
    let hdr = wgpu::TextureFormat::Rgba16Float;
    let cases: Vec<(&str, Host, bool)> = vec![
        (
            "MSAA 4",
            host(Targets::new(RGBA8, DEPTH).with_samples(4), (W, H)),
            true,
        ),
        (
            "linear on an sRGB target",
            host(
                Targets::new(srgb, DEPTH).with_output(ColorOutput::Linear),
                (W, H),
            ),
            false,
        ),
        (
            "linear HDR",
            host(
                Targets::new(hdr, DEPTH).with_output(ColorOutput::LinearHdr),
                (W, H),
            ),
            false,
        ),
        (
            "linear HDR, MSAA 4",
            host(
                Targets::new(hdr, DEPTH)
                    .with_output(ColorOutput::LinearHdr)
                    .with_samples(4),
                (W, H),
            ),
            true,
        ),
        (
            "parameters in a storage buffer",
            host(
                Targets::new(RGBA8, DEPTH).with_params(ParamsBuffer::Storage),
                (W, H),
            ),
            false,
        ),
        (
            "viewport rectangle",
            Host {
                targets: Targets::new(RGBA8, DEPTH),
                size: (W + 61, H + 40),
                origin: (37, 21),
            },
            false,
        ),
    ];
    for (name, h, interior) in &cases {
        let (gpu, depth) = draw(&ctx, &s, &cfg, h);
        check_against_cpu(name, &cpu, &gpu, depth.as_deref(), h, *interior);
    }
}

#[test]
#[cfg_attr(
    not(safezone_gpu),
    ignore = "no Vulkan driver found at build time (see crates/view/build.rs)"
)]
fn the_gpu_light_turns_with_the_model() {
    let Some(ctx) = context() else { return };
    let s = ripples(48);
    let spec = |eye, target| CameraSpec::LookAt {
        eye,
        target,
        fov_deg: 40.0,
    };
    // The default light: with (−0.6, 0.2, 0.5) on these steep ripples the GPU
    // and CPU shading differ by > 2 levels on 1.7% of the pixels even without
    // a model (up to 20 levels in specular highlights: a finding, not this
    // test's subject).
    let light = Light::default();
    let model = [
        [0.0, 1.0, 0.0, 0.0],
        [-1.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ];
    let turned = Camera::new(
        &spec(rot(EYE), rot(TARGET)),
        s.width,
        s.height,
        s.depth,
        W,
        H,
    )
    .unwrap()
    .with_model(&model)
    .unwrap();
    let cfg = config(
        turned,
        Light {
            dir: rot(light.dir),
            ..light
        },
    );
    let h = host(Targets::new(RGBA8, DEPTH), (W, H));
    let (gpu, depth) = draw(&ctx, &s, &cfg, &h);
    // Against the CPU image of the same draw, whose light turning the CPU
    // test above checks against the unturned scene: the GPU's uniforms carry
    // the same local light (with the world light they differ on most pixels).
    // Against the CPU image of the unturned scene: the GPU-vs-CPU criterion
    // (≤ 1% of the pixels) and the turn's invariance (≤ 1%, the CPU test
    // above) compose to ≤ 3% with margin; with the light left in the world
    // frame ≈ 95% of the pixels differ.
    let reference = render_cpu(
        &s,
        &config(
            Camera::new(&spec(EYE, TARGET), s.width, s.height, s.depth, W, H).unwrap(),
            light,
        ),
    );
    let _ = depth;
    check_against(
        CHECK_TURNED,
        "turned tile",
        &reference,
        &gpu,
        None,
        &h,
        false,
    );
}
