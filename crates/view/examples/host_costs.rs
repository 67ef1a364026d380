//! What the GPU layer costs a host on the CPU (issue 17, point 3): the
//! pipeline compile a first frame would stall on (`Renderer::prewarm`), the
//! first frame after prewarming, and the CPU time of `prepare` + `draw` for
//! 100 draws of one pass (slots prepared once, then re-prepared as a host
//! does every frame: uniforms written, bind groups kept) — for the quad and
//! for the built-in sphere drawn by the same renderer type over the same
//! uploaded maps and pipeline cache.
//!
//! `cargo run --release -p safezone-view --example host_costs -- BUNDLE`

use std::time::Instant;

use view::gpu::{GpuContext, MapEncodings, Renderer, Targets};
use view::{Camera, CameraSpec, DebugScales, Light, MarchParams, Method, RenderConfig, Skips};

const W: u32 = 256;
const H: u32 = 256;
const DRAWS: usize = 100;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let bundle = std::env::args().nth(1).ok_or("usage: host_costs BUNDLE")?;
    let surface = view::load_surface(bundle.as_ref(), None)?;
    let ctx = GpuContext::headless()?;
    let targets = Targets::new(
        wgpu::TextureFormat::Rgba8Unorm,
        Some(wgpu::TextureFormat::Depth32Float),
    );
    let mut r = Renderer::new(
        &ctx.device,
        &ctx.queue,
        targets,
        &ctx.adapter_name,
        &surface,
        &MapEncodings::default(),
    )?;
    let cfg = |k: usize| -> Result<RenderConfig, Box<dyn std::error::Error>> {
        let spec = CameraSpec::Orbit {
            angle_deg: 30.0 + (k % 30) as f32,
            azimuth_deg: -90.0 + k as f32,
            distance: 2.0,
            fov_deg: 40.0,
        };
        Ok(RenderConfig {
            camera: Camera::new(&spec, surface.width, surface.height, surface.depth, W, H)?,
            method: Method::Zones,
            params: MarchParams::new(24.0, 3, Skips::UntilNoProgress)?,
            light: Light::default(),
            debug: None,
        })
    };
    let cfgs: Vec<RenderConfig> = (0..DRAWS).map(cfg).collect::<Result<_, _>>()?;
    let t = Instant::now();
    let compiled = r.prewarm(&cfgs[..1], false)?;
    let prewarm = t.elapsed();

    let tex = |format, usage| {
        ctx.device.create_texture(&wgpu::TextureDescriptor {
            label: None,
            size: wgpu::Extent3d {
                width: W,
                height: H,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format,
            usage,
            view_formats: &[],
        })
    };
    let color = tex(targets.color, wgpu::TextureUsages::RENDER_ATTACHMENT);
    let depth = tex(
        targets.depth.unwrap(),
        wgpu::TextureUsages::RENDER_ATTACHMENT,
    );
    let (cv, dv) = (
        color.create_view(&Default::default()),
        depth.create_view(&Default::default()),
    );
    let frame = |r: &mut Renderer, n: usize| -> Result<(f64, f64), Box<dyn std::error::Error>> {
        let t = Instant::now();
        for (k, c) in cfgs[..n].iter().enumerate() {
            r.prepare(k, c, &DebugScales::default(), None)?;
        }
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: None,
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &cv,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &dv,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Store,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            for k in 0..n {
                r.draw(&mut pass, k)?;
            }
        }
        let cpu = t.elapsed().as_secs_f64();
        ctx.queue.submit([enc.finish()]);
        ctx.wait_idle()?;
        Ok((cpu, t.elapsed().as_secs_f64()))
    };
    println!("adapter: {}", ctx.adapter_name);
    let report = |name: &str,
                  r: &mut Renderer,
                  compiled: usize,
                  prewarm: std::time::Duration|
     -> Result<(), Box<dyn std::error::Error>> {
        let (_, first) = frame(r, 1)?;
        let (cpu_new, _) = frame(r, DRAWS)?; // slots created
        let (cpu_kept, _) = frame(r, DRAWS)?; // slots re-prepared, bind groups kept
        println!(
            "{name}: prewarm {compiled} pipeline(s) in {:.1} ms (the stall a first prepare would have)",
            prewarm.as_secs_f64() * 1e3
        );
        println!(
            "{name}: first frame after prewarm (1 draw, {W}x{H}, to idle): {:.1} ms",
            first * 1e3
        );
        println!(
            "{name}: CPU time of prepare + draw, {DRAWS} draws: {:.2} ms creating the slots, {:.2} ms per frame after ({:.1} µs per draw)",
            cpu_new * 1e3,
            cpu_kept * 1e3,
            cpu_kept * 1e6 / DRAWS as f64
        );
        Ok(())
    };
    report("quad", &mut r, compiled, prewarm)?;
    // The built-in sphere over the same uploaded maps (shell draws).
    let scene = view::mesh::MeshScene::new(
        view::mesh::Shape::Sphere.mesh(64),
        surface.depth as f64,
        1.0,
    );
    let walk = view::mesh::walk::WalkScene::new(&scene);
    let mut m = Renderer::with_mesh(&ctx.device, &ctx.queue, targets, r.maps().clone(), &walk)?
        .with_pipeline_cache(r.pipeline_cache().clone());
    let t = Instant::now();
    let compiled = m.prewarm(&cfgs[..1], false)?;
    let prewarm = t.elapsed();
    report("sphere", &mut m, compiled, prewarm)?;
    Ok(())
}
