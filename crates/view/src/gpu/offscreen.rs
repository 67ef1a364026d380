//! [`Offscreen`]: a host of the [`Renderer`] that owns its device
//! ([`GpuContext`]), an `Rgba8Unorm` colour target, a depth target and the
//! per-pixel hit buffer, and reads frames back. Used by the `mapview` CLI, the
//! report's timings and the agreement tests.

use super::pipeline::DEPTH_FORMAT;
use super::readback::{read_buffer, TextureReadback};
use super::renderer::{Renderer, Targets};
use super::textures::{self, MapEncodings};
use super::timing::{median, DrawTimer, PassTimer, Timing, TimingSource};
use super::uniforms::{hit_record, GpuHit};
use super::{GpuContext, GpuError};
use crate::render::{DebugScales, DebugView, Frame, RenderConfig};
use crate::Surface;

/// Format of the offscreen colour target.
pub const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;

/// A rendered frame read back from the GPU.
#[derive(Debug, Clone, PartialEq)]
pub struct GpuFrame {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// RGBA8, row-major, tightly packed; pixels without a fragment are opaque black.
    pub rgba: Vec<u8>,
    /// Per-pixel hit records (row-major) when asked for.
    pub hits: Option<Vec<GpuHit>>,
}

/// Render targets of one size.
pub(super) struct Frames {
    pub(super) width: u32,
    pub(super) height: u32,
    pub(super) color: wgpu::Texture,
    pub(super) color_view: wgpu::TextureView,
    pub(super) depth_view: wgpu::TextureView,
    pub(super) readback: TextureReadback,
    pub(super) hits: Option<(wgpu::Buffer, wgpu::Buffer)>,
}

impl Frames {
    /// Whether these targets serve a `width × height` frame with (`hits`) or
    /// without a hit buffer.
    pub(super) fn fit(&self, width: u32, height: u32, hits: bool) -> bool {
        self.width == width && self.height == height && self.hits.is_some() == hits
    }

    /// Colour and depth targets of `width × height`, their readback, and with
    /// `hit_bytes` a storage hit buffer and its readback of that size
    /// (`label` prefixes the objects' labels). Shared by [`Offscreen`] and the
    /// mesh host (`super::mesh_offscreen`).
    pub(super) fn new(
        dev: &wgpu::Device,
        width: u32,
        height: u32,
        hit_bytes: Option<u64>,
        label: &str,
    ) -> Frames {
        let size = wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        };
        let target = |what: &str, format, usage| {
            dev.create_texture(&wgpu::TextureDescriptor {
                label: Some(&format!("{label}{what} target")),
                size,
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
        };
        let color = target(
            "color",
            COLOR_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
        );
        let depth = target(
            "depth",
            DEPTH_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT,
        );
        let hits = hit_bytes.map(|bytes| {
            let storage = dev.create_buffer(&wgpu::BufferDescriptor {
                label: Some(&format!("{label}hit buffer")),
                size: bytes,
                usage: wgpu::BufferUsages::STORAGE
                    | wgpu::BufferUsages::COPY_SRC
                    | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            let readback = dev.create_buffer(&wgpu::BufferDescriptor {
                label: Some(&format!("{label}hit readback")),
                size: bytes,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            (storage, readback)
        });
        Frames {
            width,
            height,
            color_view: color.create_view(&Default::default()),
            readback: TextureReadback::new(dev, width, height),
            color,
            depth_view: depth.create_view(&Default::default()),
            hits,
        }
    }
}

/// The offscreen host (module docs).
pub struct Offscreen {
    /// The device.
    pub ctx: GpuContext,
    renderer: Renderer,
    frames: Option<Frames>,
    timer: Option<PassTimer>,
    draw_timer: Option<DrawTimer>,
}

impl Offscreen {
    /// Uploads `surface` to a new headless device.
    pub fn new(surface: &Surface, encodings: &MapEncodings) -> Result<Self, GpuError> {
        Self::with_context(GpuContext::headless()?, surface, encodings)
    }

    /// Uploads `surface` to an existing device.
    pub fn with_context(
        ctx: GpuContext,
        surface: &Surface,
        encodings: &MapEncodings,
    ) -> Result<Self, GpuError> {
        let targets = Targets::new(COLOR_FORMAT, Some(DEPTH_FORMAT));
        let renderer = Renderer::new(
            &ctx.device,
            &ctx.queue,
            targets,
            &ctx.adapter_name,
            surface,
            encodings,
        )?;
        let timer = PassTimer::new(&ctx.device, &ctx.queue);
        Ok(Offscreen {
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

    /// The adapter's name (for reports).
    pub fn adapter_name(&self) -> &str {
        &self.ctx.adapter_name
    }

    /// Formats of the uploaded maps (height, dilation, erosion), for reports.
    pub fn formats(&self) -> [Option<wgpu::TextureFormat>; 3] {
        self.renderer.formats()
    }

    fn ensure_frames(&mut self, width: u32, height: u32, hits: bool) -> Result<(), GpuError> {
        if width == 0 || height == 0 {
            return Err(GpuError::Params(format!(
                "image size {width}×{height} must be positive"
            )));
        }
        let adapter = &self.ctx.adapter_name;
        textures::check_size(
            &self.ctx.device,
            adapter,
            "image",
            width as usize,
            height as usize,
        )?;
        let hit_bytes = width as u64 * height as u64 * std::mem::size_of::<GpuHit>() as u64;
        if hits && !self.ctx.fragment_storage {
            return Err(GpuError::Unsupported {
                adapter: adapter.clone(),
                what: "storage buffers written from the fragment stage (the hit buffer)".into(),
            });
        }
        if hits {
            let max = self
                .ctx
                .limits
                .max_storage_buffer_binding_size
                .min(self.ctx.limits.max_buffer_size);
            if hit_bytes > max {
                return Err(GpuError::BufferTooLarge {
                    what: format!(
                        "the hit buffer of a {width}×{height} image ({} bytes per pixel)",
                        std::mem::size_of::<GpuHit>()
                    ),
                    bytes: hit_bytes,
                    max,
                    adapter: adapter.clone(),
                });
            }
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
            "",
        ));
        Ok(())
    }

    /// Records one frame of slot 0: clears the targets (black, depth 1),
    /// draws, and with `timed` writes and resolves the pass timestamps.
    fn encode(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        f: &Frames,
        timed: bool,
    ) -> Result<(), GpuError> {
        if let Some((h, _)) = &f.hits {
            encoder.clear_buffer(h, 0, None);
        }
        let timer = if timed { self.timer.as_ref() } else { None };
        {
            let mut pass = begin_cleared_pass(
                encoder,
                f,
                "safezone offscreen pass",
                timer.map(|t| t.writes()),
            );
            self.renderer.draw(&mut pass, 0)?;
        }
        if let Some(t) = timer {
            t.resolve(encoder);
        }
        Ok(())
    }

    /// Renders `cfg` offscreen (image size from its camera) with the debug
    /// `scales`, and reads it back; `hits`: with the hit buffer.
    pub fn render(
        &mut self,
        cfg: &RenderConfig,
        scales: &DebugScales,
        hits: bool,
    ) -> Result<GpuFrame, GpuError> {
        Renderer::check_gpu(cfg.method, cfg.debug)?;
        let (w, h) = (cfg.camera.width, cfg.camera.height);
        self.ensure_frames(w, h, hits)?;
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
    ) -> Result<GpuFrame, GpuError> {
        let storage = f.hits.as_ref().map(|(st, _)| st);
        self.renderer.prepare(0, cfg, scales, storage)?;
        let mut encoder = self.ctx.device.create_command_encoder(&Default::default());
        self.encode(&mut encoder, f, false)?;
        f.readback.copy(&mut encoder, &f.color);
        if let Some((st, rb)) = &f.hits {
            encoder.copy_buffer_to_buffer(st, 0, rb, 0, st.size());
        }
        self.ctx.queue.submit([encoder.finish()]);
        let rgba = f.readback.read(&self.ctx.device)?;
        let hits = match &f.hits {
            Some((_, rb)) => Some(bytemuck::pod_collect_to_vec::<u8, GpuHit>(&read_buffer(
                &self.ctx.device,
                rb,
            )?)),
            None => None,
        };
        Ok(GpuFrame {
            width: f.width,
            height: f.height,
            rgba,
            hits,
        })
    }

    /// Renders a CPU render configuration on the GPU and returns the same
    /// [`Frame`] the CPU path does (hit records always read back). The steps
    /// and depth views are scaled to the frame's maximum iteration count and α
    /// range like the CPU's ([`DebugScales::of_hits`]), measured from the hit
    /// buffer of a first pass of the same frame.
    pub fn render_config(&mut self, cfg: &RenderConfig) -> Result<Frame, GpuError> {
        let mut frame = self.render(cfg, &DebugScales::default(), true)?;
        let records = |f: &mut GpuFrame| -> Vec<crate::render::HitRecord> {
            f.hits
                .take()
                .expect("hits asked for")
                .iter()
                .map(hit_record)
                .collect()
        };
        let mut hits = records(&mut frame);
        if matches!(cfg.debug, Some(DebugView::Steps | DebugView::Depth)) {
            let scales = DebugScales::of_hits(&hits);
            frame = self.render(cfg, &scales, true)?;
            hits = records(&mut frame);
        }
        Ok(Frame {
            width: frame.width,
            height: frame.height,
            hits,
            rgba: frame.rgba,
        })
    }

    /// Renders `frames` frames of `cfg` (after one warm-up frame that also
    /// compiles the pipeline; no hit buffer) and returns the median time per
    /// frame. With timestamps inside passes (`TIMESTAMP_QUERY_INSIDE_PASSES`)
    /// all of them are draws of one render pass, timed between consecutive
    /// draws ([`TimingSource::TimestampBetweenDraws`]: the pipeline is bound
    /// once, see [`super::timing`] for why); else one pass per frame, timed
    /// by pass timestamps when the device has them, else by the wall clock
    /// around submit-and-wait.
    pub fn time_frames(&mut self, cfg: &RenderConfig, frames: usize) -> Result<Timing, GpuError> {
        Renderer::check_gpu(cfg.method, cfg.debug)?;
        self.ensure_frames(cfg.camera.width, cfg.camera.height, false)?;
        let f = self.frames.take().expect("frames just ensured");
        let result = if self.ctx.features.contains(
            wgpu::Features::TIMESTAMP_QUERY | wgpu::Features::TIMESTAMP_QUERY_INSIDE_PASSES,
        ) {
            self.time_between_draws(&f, cfg, frames)
        } else {
            self.time_into(&f, cfg, frames)
        };
        self.frames = Some(f);
        result
    }

    /// Per-pass timing ([`Offscreen::time_frames`] without timestamps inside
    /// passes), public so that the two can be compared (`gpu_memory_probe`).
    pub fn time_frames_per_pass(
        &mut self,
        cfg: &RenderConfig,
        frames: usize,
    ) -> Result<Timing, GpuError> {
        Renderer::check_gpu(cfg.method, cfg.debug)?;
        self.ensure_frames(cfg.camera.width, cfg.camera.height, false)?;
        let f = self.frames.take().expect("frames just ensured");
        let result = self.time_into(&f, cfg, frames);
        self.frames = Some(f);
        result
    }

    fn time_between_draws(
        &mut self,
        f: &Frames,
        cfg: &RenderConfig,
        frames: usize,
    ) -> Result<Timing, GpuError> {
        // Passes of at most MAX_DRAWS_PER_TIMER draws (one query set each).
        let chunks = super::timing::draw_chunks(frames);
        let most = chunks[0];
        if self.draw_timer.as_ref().is_none_or(|t| t.draws() < most) {
            self.draw_timer = DrawTimer::new(&self.ctx.device, &self.ctx.queue, most);
        }
        let timer = self
            .draw_timer
            .as_ref()
            .ok_or_else(|| GpuError::Device("timestamp queries inside passes".into()))?;
        self.renderer
            .prepare(0, cfg, &DebugScales::default(), None)?;
        let mut times = Vec::with_capacity(frames.max(1));
        for n in chunks {
            let mut encoder = self.ctx.device.create_command_encoder(&Default::default());
            {
                let mut pass = begin_cleared_pass(&mut encoder, f, "safezone timed draws", None);
                // Warm-up draw: on lavapipe the shader is compiled here.
                self.renderer.draw(&mut pass, 0)?;
                for i in 0..n {
                    pass.write_timestamp(&timer.query_set, i);
                    // The same pipeline and bind group: wgpu elides the rebinds,
                    // and the prism shader writes frag_depth, so every draw runs
                    // the fragment shader on every covered pixel (late depth test).
                    self.renderer.draw(&mut pass, 0)?;
                }
                pass.write_timestamp(&timer.query_set, n);
            }
            timer.resolve(&mut encoder, n);
            self.ctx.queue.submit([encoder.finish()]);
            self.ctx.wait_idle()?;
            times.extend(timer.times_ms(&self.ctx.device, n)?);
        }
        Ok(Timing {
            median_ms: median(&times).unwrap_or(0.0),
            frames_ms: times,
            source: TimingSource::TimestampBetweenDraws,
            adapter_name: self.ctx.adapter_name.clone(),
        })
    }

    fn time_into(
        &mut self,
        f: &Frames,
        cfg: &RenderConfig,
        frames: usize,
    ) -> Result<Timing, GpuError> {
        let timed = self.timer.is_some();
        let mut times = Vec::with_capacity(frames);
        for n in 0..=frames {
            self.renderer
                .prepare(0, cfg, &DebugScales::default(), None)?;
            let mut encoder = self.ctx.device.create_command_encoder(&Default::default());
            self.encode(&mut encoder, f, timed)?;
            let start = std::time::Instant::now();
            self.ctx.queue.submit([encoder.finish()]);
            self.ctx.wait_idle()?;
            let wall = start.elapsed().as_secs_f64() * 1e3;
            let ms = match &self.timer {
                Some(timer) => timer.read_ms(&self.ctx.device)?,
                None => wall,
            };
            if n > 0 {
                times.push(ms);
            }
        }
        Ok(Timing {
            median_ms: median(&times).unwrap_or(0.0),
            frames_ms: times,
            source: if timed {
                TimingSource::Timestamp
            } else {
                TimingSource::WallClock
            },
            adapter_name: self.ctx.adapter_name.clone(),
        })
    }
}

/// A pass over the frame's colour and depth targets, both cleared (opaque
/// black, depth 1: design §8 "Misses"), with optional timestamp writes.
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
