//! [`MeshOffscreen`]: a host of a mesh [`Renderer`] that owns its device,
//! an `Rgba8Unorm` colour target, a depth target and the mesh hit buffer,
//! and reads frames back — the mesh counterpart of [`super::Offscreen`]
//! (same targets, clear values and timing rules, `super::timing`). Used by
//! `mapview --mesh … --backend gpu`, the mesh agreement tests, and open to
//! the report (`render`, `time_frames`).

use super::mesh::{MeshDraw, MESH_HIT_BYTES};
use super::offscreen::{Frames, COLOR_FORMAT};
use super::pipeline::DEPTH_FORMAT;
use super::readback::read_buffer;
use super::renderer::{Renderer, Targets};
use super::textures::{self, MapEncodings};
use super::timing::{median, DrawTimer, PassTimer, Timing, TimingSource};
use super::{GpuContext, GpuError};
use crate::mesh::walk::{mesh_scales, GpuMeshHit, WalkScene};
use crate::render::{DebugScales, DebugView, RenderConfig};
use crate::Surface;

/// A mesh frame read back from the GPU.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshGpuFrame {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// RGBA8, row-major; pixels without a fragment are opaque black.
    pub rgba: Vec<u8>,
    /// Per-pixel mesh hit records (row-major) when asked for; pixels outside
    /// the rasterized box are all zero.
    pub hits: Option<Vec<GpuMeshHit>>,
}

/// The offscreen mesh host (module docs).
pub struct MeshOffscreen {
    /// The device.
    pub ctx: GpuContext,
    renderer: Renderer,
    frames: Option<Frames>,
    timer: Option<PassTimer>,
    draw_timer: Option<DrawTimer>,
}

impl MeshOffscreen {
    /// Uploads `surface` and `scene` to a new headless device.
    pub fn new(
        surface: &Surface,
        encodings: &MapEncodings,
        scene: &WalkScene,
    ) -> Result<Self, GpuError> {
        Self::with_context(GpuContext::headless()?, surface, encodings, scene)
    }

    /// Uploads `surface` and `scene` to an existing device.
    pub fn with_context(
        ctx: GpuContext,
        surface: &Surface,
        encodings: &MapEncodings,
        scene: &WalkScene,
    ) -> Result<Self, GpuError> {
        let targets = Targets::new(COLOR_FORMAT, Some(DEPTH_FORMAT));
        let renderer = Renderer::mesh_from_walk(
            &ctx.device,
            &ctx.queue,
            targets,
            &ctx.adapter_name,
            surface,
            encodings,
            scene,
        )?;
        let timer = PassTimer::new(&ctx.device, &ctx.queue);
        Ok(MeshOffscreen {
            ctx,
            renderer,
            frames: None,
            timer,
            draw_timer: None,
        })
    }

    /// The embeddable layer this host drives.
    pub fn renderer(&self) -> &Renderer {
        &self.renderer
    }

    /// How the following frames rasterize the mesh ([`MeshDraw`]).
    pub fn set_draw(&mut self, mode: MeshDraw) {
        self.renderer.set_draw(mode);
    }

    /// The adapter's name.
    pub fn adapter_name(&self) -> &str {
        &self.ctx.adapter_name
    }

    fn ensure_frames(&mut self, width: u32, height: u32, hits: bool) -> Result<(), GpuError> {
        if width == 0 || height == 0 {
            return Err(GpuError::Params(format!(
                "image size {width}×{height} must be positive"
            )));
        }
        let adapter = self.ctx.adapter_name.clone();
        textures::check_size(
            &self.ctx.device,
            &adapter,
            "image",
            width as usize,
            height as usize,
        )?;
        let hit_bytes = width as u64 * height as u64 * MESH_HIT_BYTES;
        if hits && !self.ctx.fragment_storage {
            return Err(GpuError::Unsupported {
                adapter,
                what: "storage buffers written from the fragment stage (the hit buffer)".into(),
            });
        }
        if hits {
            super::mesh::check_storage(
                format!("the mesh hit buffer of a {width}×{height} image ({MESH_HIT_BYTES} bytes per pixel)"),
                hit_bytes,
                &self.ctx.device.limits(),
                &adapter,
            )?;
        }
        if self
            .frames
            .as_ref()
            .is_some_and(|t| t.fit(width, height, hits))
        {
            return Ok(());
        }
        self.frames = Some(Frames::new(
            &self.ctx.device,
            width,
            height,
            hits.then_some(hit_bytes),
            "mesh ",
        ));
        Ok(())
    }

    /// Renders `cfg` offscreen with the debug `scales` and reads it back;
    /// `hits`: with the mesh hit buffer.
    pub fn render(
        &mut self,
        cfg: &RenderConfig,
        scales: &DebugScales,
        hits: bool,
    ) -> Result<MeshGpuFrame, GpuError> {
        Renderer::check_gpu(cfg.method, cfg.debug)?;
        self.ensure_frames(cfg.camera.width, cfg.camera.height, hits)?;
        let f = self.frames.take().expect("frames just ensured");
        let result = self.render_into(&f, cfg, scales);
        self.frames = Some(f);
        result
    }

    fn render_into(
        &mut self,
        f: &Frames,
        cfg: &RenderConfig,
        scales: &DebugScales,
    ) -> Result<MeshGpuFrame, GpuError> {
        let storage = f.hits.as_ref().map(|(st, _)| st);
        self.renderer.prepare(0, cfg, scales, storage)?;
        let mut encoder = self.ctx.device.create_command_encoder(&Default::default());
        if let Some((h, _)) = &f.hits {
            encoder.clear_buffer(h, 0, None);
        }
        {
            let mut pass = begin_cleared_pass(&mut encoder, f, "safezone mesh pass", None);
            self.renderer.draw(&mut pass, 0)?;
        }
        f.readback.copy(&mut encoder, &f.color);
        if let Some((st, rb)) = &f.hits {
            encoder.copy_buffer_to_buffer(st, 0, rb, 0, st.size());
        }
        self.ctx.queue.submit([encoder.finish()]);
        let rgba = f.readback.read(&self.ctx.device)?;
        let hits = match &f.hits {
            Some((_, rb)) => Some(bytemuck::pod_collect_to_vec::<u8, GpuMeshHit>(
                &read_buffer(&self.ctx.device, rb)?,
            )),
            None => None,
        };
        Ok(MeshGpuFrame {
            width: f.width,
            height: f.height,
            rgba,
            hits,
        })
    }

    /// Renders `cfg` with the hit buffer; the steps and depth views scaled to
    /// the frame's own maximum iterations and depth range, measured from a
    /// first pass's hit buffer ([`mesh_scales`]), as the quad's
    /// `Offscreen::render_config`.
    pub fn render_config(&mut self, cfg: &RenderConfig) -> Result<MeshGpuFrame, GpuError> {
        let frame = self.render(cfg, &DebugScales::default(), true)?;
        if matches!(cfg.debug, Some(DebugView::Steps | DebugView::Depth)) {
            let scales = mesh_scales(frame.hits.as_deref().unwrap_or(&[]));
            return self.render(cfg, &scales, true);
        }
        Ok(frame)
    }

    /// Median frame time of `frames` frames of `cfg` (no hit buffer), timed
    /// as [`super::Offscreen::time_frames`]: between draws of one pass after
    /// a warm-up draw where the device has timestamps inside passes, else per
    /// pass (timestamps or wall clock).
    pub fn time_frames(&mut self, cfg: &RenderConfig, frames: usize) -> Result<Timing, GpuError> {
        Renderer::check_gpu(cfg.method, cfg.debug)?;
        self.ensure_frames(cfg.camera.width, cfg.camera.height, false)?;
        let f = self.frames.take().expect("frames just ensured");
        let result = self.time_into(&f, cfg, frames);
        self.frames = Some(f);
        result
    }

    fn time_into(
        &mut self,
        f: &Frames,
        cfg: &RenderConfig,
        frames: usize,
    ) -> Result<Timing, GpuError> {
        let n = frames.max(1);
        self.renderer
            .prepare(0, cfg, &DebugScales::default(), None)?;
        let inside = self.ctx.features.contains(
            wgpu::Features::TIMESTAMP_QUERY | wgpu::Features::TIMESTAMP_QUERY_INSIDE_PASSES,
        );
        // Passes of at most MAX_DRAWS_PER_TIMER draws (one query set each).
        let chunks = super::timing::draw_chunks(n);
        if inside
            && self
                .draw_timer
                .as_ref()
                .is_none_or(|t| t.draws() < chunks[0])
        {
            self.draw_timer = DrawTimer::new(&self.ctx.device, &self.ctx.queue, chunks[0]);
        }
        if let (true, Some(timer)) = (inside, self.draw_timer.as_ref()) {
            let mut times = Vec::with_capacity(n);
            for c in chunks {
                let mut encoder = self.ctx.device.create_command_encoder(&Default::default());
                {
                    let mut pass = begin_cleared_pass(&mut encoder, f, "safezone mesh timed", None);
                    // Warm-up draw (lavapipe compiles the shader here).
                    self.renderer.draw(&mut pass, 0)?;
                    for i in 0..c {
                        pass.write_timestamp(&timer.query_set, i);
                        self.renderer.draw(&mut pass, 0)?;
                    }
                    pass.write_timestamp(&timer.query_set, c);
                }
                timer.resolve(&mut encoder, c);
                self.ctx.queue.submit([encoder.finish()]);
                self.ctx.wait_idle()?;
                times.extend(timer.times_ms(&self.ctx.device, c)?);
            }
            return Ok(Timing {
                median_ms: median(&times).unwrap_or(0.0),
                frames_ms: times,
                source: TimingSource::TimestampBetweenDraws,
                adapter_name: self.ctx.adapter_name.clone(),
            });
        }
        let mut times = Vec::with_capacity(n);
        for k in 0..=n {
            let mut encoder = self.ctx.device.create_command_encoder(&Default::default());
            let timer = self.timer.as_ref();
            {
                let mut pass = begin_cleared_pass(
                    &mut encoder,
                    f,
                    "safezone mesh timed pass",
                    timer.map(|t| t.writes()),
                );
                self.renderer.draw(&mut pass, 0)?;
            }
            if let Some(t) = timer {
                t.resolve(&mut encoder);
            }
            let start = std::time::Instant::now();
            self.ctx.queue.submit([encoder.finish()]);
            self.ctx.wait_idle()?;
            let wall = start.elapsed().as_secs_f64() * 1e3;
            let ms = match timer {
                Some(t) => t.read_ms(&self.ctx.device)?,
                None => wall,
            };
            if k > 0 {
                times.push(ms);
            }
        }
        Ok(Timing {
            median_ms: median(&times).unwrap_or(0.0),
            frames_ms: times,
            source: if self.timer.is_some() {
                TimingSource::Timestamp
            } else {
                TimingSource::WallClock
            },
            adapter_name: self.ctx.adapter_name.clone(),
        })
    }
}

/// A pass over the frame's targets, both cleared (opaque black, depth 1).
fn begin_cleared_pass<'e>(
    encoder: &'e mut wgpu::CommandEncoder,
    f: &'e Frames,
    label: &'static str,
    timestamp_writes: Option<wgpu::RenderPassTimestampWrites<'e>>,
) -> wgpu::RenderPass<'e> {
    encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
        label: Some(label),
        color_attachments: &[Some(wgpu::RenderPassColorAttachment {
            view: &f.color_view,
            depth_slice: None,
            resolve_target: None,
            ops: wgpu::Operations {
                load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                store: wgpu::StoreOp::Store,
            },
        })],
        depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
            view: &f.depth_view,
            depth_ops: Some(wgpu::Operations {
                load: wgpu::LoadOp::Clear(1.0),
                store: wgpu::StoreOp::Store,
            }),
            stencil_ops: None,
        }),
        timestamp_writes,
        occlusion_query_set: None,
        multiview_mask: None,
    })
}
