//! [`Offscreen`]: a host of the [`Renderer`] — a quad's or a mesh's, one
//! code path — that owns its device ([`GpuContext`]), an `Rgba8Unorm`
//! colour target, a depth target and the per-pixel hit buffer (in the
//! layout of the renderer's geometry, [`HitBuffer`]), and reads frames back.
//! Used by the `mapview` CLI, the report's timings and the agreement tests.

use super::pipeline::DEPTH_FORMAT;
use super::readback::{read_buffer, TextureReadback};
use super::renderer::{Renderer, Targets};
use super::textures::{self, MapEncodings};
use super::timing::{median, DrawTimer, PassTimer, Timing, TimingSource};
use super::uniforms::{hit_record, GpuHit};
use super::{GpuContext, GpuError};
use crate::camera::Camera;
use crate::mesh::trace::MeshHit;
use crate::mesh::walk::{mesh_scales, walk_pixel_ray, GpuMeshHit, WalkScene};
use crate::render::{DebugScales, DebugView, Frame, HitRecord, RenderConfig};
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
    pub hits: Option<HitBuffer>,
}

impl GpuFrame {
    /// The quad's hit records, when asked for and the renderer is a quad's.
    pub fn quad_hits(&self) -> Option<&[GpuHit]> {
        self.hits.as_ref().and_then(HitBuffer::quad)
    }

    /// The mesh's hit records, when asked for and the renderer is a mesh's.
    pub fn mesh_hits(&self) -> Option<&[GpuMeshHit]> {
        self.hits.as_ref().and_then(HitBuffer::mesh)
    }
}

/// A frame's hit buffer, read back in the layout of the renderer's geometry
/// (the WGSL hosts write different records: the quad's prism-space ray and
/// hit, the mesh's world hit, triangle and barycentrics).
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum HitBuffer {
    /// A quad renderer's records (the CPU's [`HitRecord`] through
    /// [`hit_record`]).
    Quad(Vec<GpuHit>),
    /// A mesh renderer's records; pixels outside the rasterized box are all
    /// zero.
    Mesh(Vec<GpuMeshHit>),
}

impl HitBuffer {
    /// The quad's records (`None` for a mesh's).
    pub fn quad(&self) -> Option<&[GpuHit]> {
        match self {
            HitBuffer::Quad(h) => Some(h),
            HitBuffer::Mesh(_) => None,
        }
    }

    /// The mesh's records (`None` for a quad's).
    pub fn mesh(&self) -> Option<&[GpuMeshHit]> {
        match self {
            HitBuffer::Mesh(h) => Some(h),
            HitBuffer::Quad(_) => None,
        }
    }

    /// Pixels held.
    pub fn len(&self) -> usize {
        match self {
            HitBuffer::Quad(h) => h.len(),
            HitBuffer::Mesh(h) => h.len(),
        }
    }

    /// Whether no pixel is held.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The debug views' scales of this frame: its maximum iteration count and
    /// depth range, as the CPU measures them ([`DebugScales::of_hits`] of
    /// the quad's records, [`mesh_scales`] of the mesh's).
    pub fn debug_scales(&self) -> DebugScales {
        match self {
            HitBuffer::Quad(h) => {
                DebugScales::of_hits(&h.iter().map(hit_record).collect::<Vec<HitRecord>>())
            }
            HitBuffer::Mesh(h) => mesh_scales(h),
        }
    }
}

/// CPU records a frame's [`HitBuffer`] converts into: the quad's
/// [`HitRecord`] ([`hit_record`]), a mesh's [`MeshHit`]
/// ([`GpuMeshHit::record`] on the pixel's walk ray).
pub trait FromHitBuffer: Sized {
    /// The records of `hits` (rendered with `camera`), `None` when the
    /// buffer holds the other geometry's.
    fn from_hits(hits: &HitBuffer, camera: &Camera) -> Option<Vec<Self>>;
}

impl FromHitBuffer for HitRecord {
    fn from_hits(hits: &HitBuffer, _: &Camera) -> Option<Vec<Self>> {
        Some(hits.quad()?.iter().map(hit_record).collect())
    }
}

impl FromHitBuffer for MeshHit {
    fn from_hits(hits: &HitBuffer, camera: &Camera) -> Option<Vec<Self>> {
        let h = hits.mesh()?;
        Some(
            h.iter()
                .enumerate()
                .map(|(i, g)| g.record(walk_pixel_ray(camera, i).2))
                .collect(),
        )
    }
}

/// Render targets of one size.
struct Frames {
    width: u32,
    height: u32,
    color: wgpu::Texture,
    color_view: wgpu::TextureView,
    depth_view: wgpu::TextureView,
    readback: TextureReadback,
    hits: Option<(wgpu::Buffer, wgpu::Buffer)>,
}

impl Frames {
    /// Whether these targets serve a `width × height` frame with (`hits`) or
    /// without a hit buffer.
    fn fit(&self, width: u32, height: u32, hits: bool) -> bool {
        self.width == width && self.height == height && self.hits.is_some() == hits
    }

    /// Colour and depth targets of `width × height`, their readback, and with
    /// `hit_bytes` a storage hit buffer and its readback of that size
    /// (`label` prefixes the objects' labels).
    fn new(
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
    /// The targets every offscreen renderer draws into: [`COLOR_FORMAT`]
    /// and [`DEPTH_FORMAT`], one sample, standard depth (`Less`).
    pub fn targets() -> Targets {
        Targets::new(COLOR_FORMAT, Some(DEPTH_FORMAT))
    }

    /// Uploads `surface` to a new headless device: a quad.
    pub fn new(surface: &Surface, encodings: &MapEncodings) -> Result<Self, GpuError> {
        Self::with_context(GpuContext::headless()?, surface, encodings)
    }

    /// Uploads `surface` to an existing device: a quad.
    pub fn with_context(
        ctx: GpuContext,
        surface: &Surface,
        encodings: &MapEncodings,
    ) -> Result<Self, GpuError> {
        Self::with_renderer(ctx, |ctx, targets| {
            Renderer::new(
                &ctx.device,
                &ctx.queue,
                targets,
                &ctx.adapter_name,
                surface,
                encodings,
            )
        })
    }

    /// Uploads `surface` and the flattened mesh `scene` to a new headless
    /// device: the displaced mesh.
    pub fn mesh(
        surface: &Surface,
        encodings: &MapEncodings,
        scene: &WalkScene,
    ) -> Result<Self, GpuError> {
        Self::mesh_with_context(GpuContext::headless()?, surface, encodings, scene)
    }

    /// Uploads `surface` and `scene` to an existing device: the displaced
    /// mesh.
    pub fn mesh_with_context(
        ctx: GpuContext,
        surface: &Surface,
        encodings: &MapEncodings,
        scene: &WalkScene,
    ) -> Result<Self, GpuError> {
        Self::with_renderer(ctx, |ctx, targets| {
            Renderer::mesh_from_walk(
                &ctx.device,
                &ctx.queue,
                targets,
                &ctx.adapter_name,
                surface,
                encodings,
                scene,
            )
        })
    }

    /// A host of the renderer `make` builds on `ctx` for
    /// [`Offscreen::targets`] (a quad's, a mesh's, or one over maps shared
    /// with other renderers).
    pub fn with_renderer(
        ctx: GpuContext,
        make: impl FnOnce(&GpuContext, Targets) -> Result<Renderer, GpuError>,
    ) -> Result<Self, GpuError> {
        let renderer = make(&ctx, Self::targets())?;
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

    /// How the following frames rasterize a mesh
    /// ([`super::mesh::MeshDraw`]; no effect on a quad).
    pub fn set_draw(&mut self, mode: super::mesh::MeshDraw) {
        self.renderer.set_draw(mode);
    }

    /// The adapter's name (for reports).
    pub fn adapter_name(&self) -> &str {
        &self.ctx.adapter_name
    }

    /// Formats of the uploaded maps (height, dilation, erosion), for reports.
    pub fn formats(&self) -> [Option<wgpu::TextureFormat>; 3] {
        self.renderer.formats()
    }

    /// Bytes of one hit-buffer pixel of this renderer's geometry.
    fn hit_bytes_per_pixel(&self) -> u64 {
        if self.renderer.is_mesh() {
            super::mesh::MESH_HIT_BYTES
        } else {
            std::mem::size_of::<GpuHit>() as u64
        }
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
        let per_pixel = self.hit_bytes_per_pixel();
        let hit_bytes = width as u64 * height as u64 * per_pixel;
        if hits && !self.ctx.fragment_storage {
            return Err(GpuError::Unsupported {
                adapter: adapter.clone(),
                what: "storage buffers written from the fragment stage (the hit buffer)".into(),
            });
        }
        let mesh = self.renderer.is_mesh();
        if hits {
            let what = if mesh {
                "mesh hit buffer"
            } else {
                "hit buffer"
            };
            super::mesh::check_storage(
                format!("the {what} of a {width}×{height} image ({per_pixel} bytes per pixel)"),
                hit_bytes,
                &self.ctx.limits,
                adapter,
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
            if mesh { "mesh " } else { "" },
        ));
        Ok(())
    }

    /// Records one frame of slot 0: clears the targets (black, depth 1) and
    /// the hit buffer, draws, and with `timed` writes and resolves the pass
    /// timestamps.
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
            Some((_, rb)) => {
                let bytes = read_buffer(&self.ctx.device, rb)?;
                Some(if self.renderer.is_mesh() {
                    HitBuffer::Mesh(bytemuck::pod_collect_to_vec(&bytes))
                } else {
                    HitBuffer::Quad(bytemuck::pod_collect_to_vec(&bytes))
                })
            }
            None => None,
        };
        Ok(GpuFrame {
            width: f.width,
            height: f.height,
            rgba,
            hits,
        })
    }

    /// Renders `cfg` with the hit buffer, the steps and depth views scaled
    /// to the frame's own maximum iteration count and depth range like the
    /// CPU's ([`HitBuffer::debug_scales`]), measured from the hit buffer of
    /// a first pass of the same frame.
    pub fn render_hits(&mut self, cfg: &RenderConfig) -> Result<GpuFrame, GpuError> {
        let frame = self.render(cfg, &DebugScales::default(), true)?;
        if matches!(cfg.debug, Some(DebugView::Steps | DebugView::Depth)) {
            let scales = frame
                .hits
                .as_ref()
                .map(HitBuffer::debug_scales)
                .unwrap_or_default();
            return self.render(cfg, &scales, true);
        }
        Ok(frame)
    }

    /// [`Offscreen::render_hits`] as the CPU path's [`Frame`] of records
    /// `H` — [`HitRecord`] for a quad renderer, [`MeshHit`] for a mesh's
    /// ([`FromHitBuffer`]); records of the other geometry are a
    /// [`GpuError::Params`], not a misreading.
    pub fn render_frame<H: FromHitBuffer>(
        &mut self,
        cfg: &RenderConfig,
    ) -> Result<Frame<H>, GpuError> {
        let frame = self.render_hits(cfg)?;
        let hits = frame
            .hits
            .as_ref()
            .and_then(|b| H::from_hits(b, &cfg.camera))
            .ok_or_else(|| {
                GpuError::Params(format!(
                    "this {} renderer's hit records are not {}",
                    if self.renderer.is_mesh() {
                        "mesh"
                    } else {
                        "quad"
                    },
                    std::any::type_name::<H>()
                ))
            })?;
        Ok(Frame {
            width: frame.width,
            height: frame.height,
            hits,
            rgba: frame.rgba,
        })
    }

    /// A quad's [`Offscreen::render_frame`] (the CPU's [`HitRecord`]s).
    pub fn render_config(&mut self, cfg: &RenderConfig) -> Result<Frame, GpuError> {
        self.render_frame(cfg)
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
        let inside = self.ctx.features.contains(
            wgpu::Features::TIMESTAMP_QUERY | wgpu::Features::TIMESTAMP_QUERY_INSIDE_PASSES,
        );
        let result = if inside {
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

    /// Between-draw timing; per pass when the device cannot make the query
    /// set.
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
        let Some(timer) = self.draw_timer.as_ref() else {
            return self.time_into(f, cfg, frames);
        };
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
