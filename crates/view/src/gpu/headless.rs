//! [`GpuRenderer`]: the bundle's maps on the GPU, one pipeline per variant,
//! offscreen rendering to an `Rgba8Unorm` target plus an optional per-pixel
//! hit buffer, and readback (texture rows padded to
//! `COPY_BYTES_PER_ROW_ALIGNMENT` = 256 bytes, then unpadded).

use std::collections::HashMap;

use super::pipeline::{Pipeline, DEPTH_FORMAT};
use super::textures::{self, Encoding, MapTexture};
use super::timing::{median, PassTimer, Timing, TimingSource};
use super::uniforms::{DebugView, GpuHit, Params, HIT_FLAG_CAPPED, HIT_FLAG_HIT, HIT_FLAG_RAY};
use super::{GpuContext, GpuError, GpuMethod, ShaderVariant};
use crate::camera::{world_to_prism, Camera};
use crate::march::{MarchParams, Method, MAX_REFINE, MAX_SKIPS};
use crate::render::{DebugView as RenderDebug, Frame, HitRecord, RenderConfig};
use crate::shade::Light;
use crate::Surface;

/// Format of the offscreen colour target.
pub const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;

/// The encodings the bundle stores its maps in (`None`: detect the narrowest
/// exact one from the values).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct MapEncodings {
    /// Height(-normal) map.
    pub height: Option<Encoding>,
    /// Dilation map.
    pub dilation: Option<Encoding>,
    /// Erosion map.
    pub erosion: Option<Encoding>,
}

impl MapEncodings {
    /// The encodings a bundle's manifest declares (absent maps stay `None`).
    pub fn from_manifest(m: &mapgen::manifest::Manifest) -> Self {
        use mapgen::manifest::MapKind;
        let mut e = MapEncodings::default();
        for map in &m.maps {
            let enc = map.encoding;
            match map.kind {
                MapKind::HeightNormal => e.height = Some(enc),
                MapKind::Dilation => e.dilation = Some(enc),
                MapKind::Erosion => e.erosion = Some(enc),
            }
        }
        e
    }
}

/// Camera matrices as the shaders use them (world axes, wgpu clip space with
/// depth in `[0, 1]`), column-major.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GpuCamera {
    /// World → clip.
    pub view_proj: [[f32; 4]; 4],
    /// Clip → world (the CPU's `Camera::inv_view_proj`, so rays agree).
    pub inv_view_proj: [[f32; 4]; 4],
    /// Eye position (world).
    pub eye: [f32; 3],
}

impl GpuCamera {
    /// The GPU matrices of a CPU camera: `inv_view_proj` as is (so both
    /// backends unproject with the same f32 matrix), `view_proj` its inverse
    /// (f64 Gauss-Jordan, only used to rasterize the prism and write depth).
    pub fn from_camera(c: &Camera) -> Result<GpuCamera, GpuError> {
        let m: [[f64; 4]; 4] = c.inv_view_proj.map(|col| col.map(|x| x as f64));
        let inv = invert4(m).ok_or_else(|| GpuError::Params("camera matrix is singular".into()))?;
        Ok(GpuCamera {
            view_proj: inv.map(|col| col.map(|x| x as f32)),
            inv_view_proj: c.inv_view_proj,
            eye: c.eye,
        })
    }
}

/// Inverse of a column-major 4×4 matrix (Gauss-Jordan, partial pivoting).
fn invert4(m: [[f64; 4]; 4]) -> Option<[[f64; 4]; 4]> {
    let mut a = [[0.0f64; 8]; 4];
    for (r, row) in a.iter_mut().enumerate() {
        for c in 0..4 {
            row[c] = m[c][r];
        }
        row[4 + r] = 1.0;
    }
    for col in 0..4 {
        let piv = (col..4).max_by(|&x, &y| a[x][col].abs().total_cmp(&a[y][col].abs()))?;
        if a[piv][col].abs() <= 1e-300 || a[piv][col].is_nan() {
            return None;
        }
        a.swap(col, piv);
        let p = a[col][col];
        for v in a[col].iter_mut() {
            *v /= p;
        }
        for r in 0..4 {
            if r != col {
                let f = a[r][col];
                let pivot_row = a[col];
                for (x, p) in a[r].iter_mut().zip(pivot_row) {
                    *x -= f * p;
                }
            }
        }
    }
    let mut out = [[0.0f64; 4]; 4];
    for (c, col) in out.iter_mut().enumerate() {
        for (r, v) in col.iter_mut().enumerate() {
            *v = a[r][4 + c];
        }
    }
    Some(out)
}

/// What to render.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GpuSettings {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Marching method.
    pub method: GpuMethod,
    /// Samples, refinements, skips (validated by `MarchParams::new`).
    pub params: MarchParams,
    /// Colour output.
    pub view: DebugView,
    /// Write and read back the per-pixel hit buffer.
    pub hits: bool,
    /// Light and material.
    pub light: Light,
    /// Steps view: the iteration count drawn white (the CPU uses the frame
    /// maximum; [`GpuRenderer::render_config`] measures it first).
    pub steps_scale: f32,
    /// Depth view: the α range drawn white to black (the CPU uses the frame's).
    pub depth_range: [f32; 2],
}

impl GpuSettings {
    /// The GPU settings of a CPU render configuration. `exact` and the `error`
    /// view need the exact tracer, which only the CPU has.
    pub fn from_config(cfg: &RenderConfig, hits: bool) -> Result<GpuSettings, GpuError> {
        let method = match cfg.method {
            Method::Linear => GpuMethod::Linear,
            Method::Relief => GpuMethod::Relief,
            Method::Pom => GpuMethod::Pom,
            Method::Zones => GpuMethod::Zones,
            Method::Exact => {
                return Err(GpuError::Params(
                    "method `exact` runs on the CPU only (--backend cpu)".into(),
                ))
            }
        };
        let view = match cfg.debug {
            None => DebugView::Shaded,
            Some(RenderDebug::Steps) => DebugView::Steps,
            Some(RenderDebug::Depth) => DebugView::Depth,
            Some(RenderDebug::Normal) => DebugView::Normal,
            Some(RenderDebug::Hits) => DebugView::Hits,
            Some(RenderDebug::Error) => {
                return Err(GpuError::Params(
                    "debug view `error` needs the exact tracer, CPU only (--backend cpu)".into(),
                ))
            }
        };
        Ok(GpuSettings {
            width: cfg.camera.width,
            height: cfg.camera.height,
            method,
            params: cfg.params,
            view,
            hits,
            light: cfg.light,
            steps_scale: 1.0,
            depth_range: [0.0, 0.0],
        })
    }
}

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
struct Targets {
    width: u32,
    height: u32,
    color: wgpu::Texture,
    color_view: wgpu::TextureView,
    depth_view: wgpu::TextureView,
    color_readback: wgpu::Buffer,
    padded_row: u32,
    hits: Option<(wgpu::Buffer, wgpu::Buffer)>,
}

/// The GPU renderer of one surface.
pub struct GpuRenderer {
    /// The device.
    pub ctx: GpuContext,
    map_width: usize,
    map_height: usize,
    wrap: bool,
    depth: f32,
    dil_deltas: Vec<f32>,
    ero_deltas: Vec<f32>,
    height_tex: MapTexture,
    dilation_tex: Option<MapTexture>,
    erosion_tex: Option<MapTexture>,
    normal_map: bool,
    uniforms: wgpu::Buffer,
    pipelines: HashMap<(ShaderVariant, wgpu::TextureFormat), Pipeline>,
    targets: Option<Targets>,
    timer: Option<PassTimer>,
}

impl GpuRenderer {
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
        let (w, h) = (surface.width, surface.height);
        let norm16 = ctx.has_16bit_norm();
        let height_enc = encodings
            .height
            .unwrap_or_else(|| textures::detect_encoding(surface.heights.iter()));
        let height_tex = match &surface.normals {
            Some(normals) => {
                let mut v = Vec::with_capacity(w * h * 4);
                for (n, &z) in normals.iter().zip(&surface.heights) {
                    v.extend_from_slice(&[
                        (n[0] + 1.0) * 0.5,
                        (n[1] + 1.0) * 0.5,
                        (n[2] + 1.0) * 0.5,
                        z,
                    ]);
                }
                let format = textures::texture_format(height_enc, 4, norm16);
                let bytes = textures::encode_texels(
                    "height-normal",
                    &v,
                    4,
                    &[false, false, false, true],
                    format,
                    w,
                )?;
                textures::upload(&ctx, "height-normal map", w, h, format, &bytes)?
            }
            None => {
                let format = textures::texture_format(height_enc, 1, norm16);
                let bytes =
                    textures::encode_texels("height", &surface.heights, 1, &[true], format, w)?;
                textures::upload(&ctx, "height map", w, h, format, &bytes)?
            }
        };
        let zone = |name: &'static str,
                    map: &crate::ZoneMap,
                    enc: Option<Encoding>|
         -> Result<MapTexture, GpuError> {
            let flat: Vec<f32> = map.texels.iter().flatten().copied().collect();
            let used: Vec<f32> = map
                .texels
                .iter()
                .flat_map(|t| t[..map.channels()].iter().copied())
                .collect::<Vec<_>>();
            let enc = enc.unwrap_or_else(|| textures::detect_encoding(used.iter()));
            let format = textures::texture_format(enc, 4, norm16);
            let exact: Vec<bool> = (0..4).map(|c| c < map.channels()).collect();
            let bytes = textures::encode_texels(name, &flat, 4, &exact, format, w)?;
            textures::upload(&ctx, name, w, h, format, &bytes)
        };
        let dilation_tex = surface
            .dilation
            .as_ref()
            .map(|m| zone("dilation", m, encodings.dilation))
            .transpose()?;
        let erosion_tex = surface
            .erosion
            .as_ref()
            .map(|m| zone("erosion", m, encodings.erosion))
            .transpose()?;
        let uniforms = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("params"),
            size: std::mem::size_of::<Params>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let timer = PassTimer::new(&ctx);
        Ok(GpuRenderer {
            ctx,
            map_width: w,
            map_height: h,
            wrap: surface.border == crate::Border::Wrap,
            depth: surface.depth,
            dil_deltas: surface
                .dilation
                .as_ref()
                .map(|m| m.deltas.clone())
                .unwrap_or_default(),
            ero_deltas: surface
                .erosion
                .as_ref()
                .map(|m| m.deltas.clone())
                .unwrap_or_default(),
            height_tex,
            dilation_tex,
            erosion_tex,
            normal_map: surface.normals.is_some(),
            uniforms,
            pipelines: HashMap::new(),
            targets: None,
            timer,
        })
    }

    /// The adapter's name (for reports).
    pub fn adapter_name(&self) -> &str {
        &self.ctx.adapter_name
    }

    /// Formats of the uploaded maps (height, dilation, erosion), for reports.
    pub fn formats(&self) -> [Option<wgpu::TextureFormat>; 3] {
        [
            Some(self.height_tex.format),
            self.dilation_tex.as_ref().map(|t| t.format),
            self.erosion_tex.as_ref().map(|t| t.format),
        ]
    }

    /// The shader variant `s` needs, or the map it lacks.
    pub fn variant(&self, s: &GpuSettings) -> Result<ShaderVariant, GpuError> {
        let (budget, _) = s.params.skips.budget();
        let zones_skip = s.method == GpuMethod::Zones && budget > 0;
        if zones_skip && self.dilation_tex.is_none() {
            return Err(GpuError::MissingMap {
                map: "dilation",
                needed_by: "zones with skips".into(),
            });
        }
        Ok(ShaderVariant {
            method: s.method,
            dilation: zones_skip,
            erosion: zones_skip && self.erosion_tex.is_some(),
            normal_map: self.normal_map,
            wrap: self.wrap,
            view: s.view,
            hit_buffer: s.hits,
        })
    }

    /// The uniform block for `camera` and `s`.
    pub fn params(&self, camera: &GpuCamera, s: &GpuSettings) -> Result<Params, GpuError> {
        let p = &s.params;
        if !(p.samples > 0.0 && p.samples.is_finite()) || p.refine > MAX_REFINE {
            return Err(GpuError::Params(format!(
                "samples {} / refine {} out of range",
                p.samples, p.refine
            )));
        }
        let (skip_budget, skip_over) = p.skips.budget();
        debug_assert!(skip_budget <= MAX_SKIPS);
        let deltas = |d: &[f32]| {
            let mut a = [0.0f32; 4];
            for (k, &x) in d.iter().take(4).enumerate() {
                a[k] = x;
            }
            a
        };
        let l = &s.light;
        Ok(Params {
            view_proj: camera.view_proj,
            inv_view_proj: camera.inv_view_proj,
            light_dir: [l.dir[0], l.dir[1], l.dir[2], 0.0],
            prism_scale: {
                let k = world_to_prism(self.map_width, self.map_height, self.depth);
                [k[0], k[1], k[2], 1.0]
            },
            dil_deltas: deltas(&self.dil_deltas),
            ero_deltas: deltas(&self.ero_deltas),
            material: [l.ambient, l.diffuse, l.specular, l.shininess],
            viewport: [s.width as f32, s.height as f32],
            map_size: [self.map_width as f32, self.map_height as f32],
            map_size_i: [self.map_width as i32, self.map_height as i32],
            depth_range: s.depth_range,
            samples: p.samples,
            refine: p.refine,
            skip_budget,
            skip_over: skip_over as u32,
            dil_channels: self.dil_deltas.len().min(4) as u32,
            ero_channels: self.ero_deltas.len().min(4) as u32,
            steps_scale: s.steps_scale.max(1.0),
            _pad: 0.0,
        })
    }

    /// The pipeline of `variant` for `format`, compiled on first use.
    pub fn pipeline(
        &mut self,
        variant: ShaderVariant,
        format: wgpu::TextureFormat,
    ) -> Result<&Pipeline, GpuError> {
        if !self.pipelines.contains_key(&(variant, format)) {
            let p = Pipeline::new(&self.ctx, variant, format)?;
            self.pipelines.insert((variant, format), p);
        }
        Ok(&self.pipelines[&(variant, format)])
    }

    fn bind_group(&self, pipeline: &Pipeline, hits: Option<&wgpu::Buffer>) -> wgpu::BindGroup {
        let v = &pipeline.variant;
        let mut entries = vec![
            wgpu::BindGroupEntry {
                binding: 0,
                resource: self.uniforms.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: wgpu::BindingResource::TextureView(&self.height_tex.view),
            },
        ];
        if v.dilation {
            let t = self
                .dilation_tex
                .as_ref()
                .expect("variant checked against the maps");
            entries.push(wgpu::BindGroupEntry {
                binding: 2,
                resource: wgpu::BindingResource::TextureView(&t.view),
            });
        }
        if v.erosion {
            let t = self
                .erosion_tex
                .as_ref()
                .expect("variant checked against the maps");
            entries.push(wgpu::BindGroupEntry {
                binding: 3,
                resource: wgpu::BindingResource::TextureView(&t.view),
            });
        }
        if v.hit_buffer {
            let b = hits.expect("hit buffer allocated when asked for");
            entries.push(wgpu::BindGroupEntry {
                binding: 4,
                resource: b.as_entire_binding(),
            });
        }
        self.ctx
            .device
            .create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("safezone bind group"),
                layout: &pipeline.layout,
                entries: &entries,
            })
    }

    /// Records one frame into `color_view`/`depth_view` (shared by the headless
    /// path and the window). Writes the uniforms. Returns nothing: the caller
    /// submits.
    #[allow(clippy::too_many_arguments)]
    pub fn encode(
        &mut self,
        encoder: &mut wgpu::CommandEncoder,
        color_view: &wgpu::TextureView,
        color_format: wgpu::TextureFormat,
        depth_view: &wgpu::TextureView,
        camera: &GpuCamera,
        s: &GpuSettings,
        hits: Option<&wgpu::Buffer>,
        timed: bool,
    ) -> Result<(), GpuError> {
        let variant = self.variant(s)?;
        let params = self.params(camera, s)?;
        self.ctx
            .queue
            .write_buffer(&self.uniforms, 0, bytemuck::bytes_of(&params));
        self.pipeline(variant, color_format)?;
        let pipeline = &self.pipelines[&(variant, color_format)];
        let bind_group = self.bind_group(pipeline, hits);
        if let Some(h) = hits {
            encoder.clear_buffer(h, 0, None);
        }
        let timestamp_writes = if timed {
            self.timer.as_ref().map(|t| t.writes())
        } else {
            None
        };
        {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("safezone prism pass"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: color_view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: depth_view,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Store,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_pipeline(&pipeline.pipeline);
            pass.set_bind_group(0, &bind_group, &[]);
            pass.draw(0..36, 0..1);
        }
        if timed {
            if let Some(t) = &self.timer {
                t.resolve(encoder);
            }
        }
        Ok(())
    }

    fn ensure_targets(&mut self, width: u32, height: u32, hits: bool) -> Result<(), GpuError> {
        if width == 0 || height == 0 {
            return Err(GpuError::Params(format!(
                "image size {width}×{height} must be positive"
            )));
        }
        textures::check_size(&self.ctx, "image", width as usize, height as usize)?;
        let hit_bytes = width as u64 * height as u64 * std::mem::size_of::<GpuHit>() as u64;
        if hits && !self.ctx.fragment_storage {
            return Err(GpuError::Unsupported {
                adapter: self.ctx.adapter_name.clone(),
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
                return Err(GpuError::TooLarge {
                    what: format!("hit buffer ({hit_bytes} bytes) for the image"),
                    width: width as u64,
                    height: height as u64,
                    max: max / std::mem::size_of::<GpuHit>() as u64,
                    adapter: self.ctx.adapter_name.clone(),
                });
            }
        }
        if let Some(t) = &self.targets {
            if t.width == width && t.height == height && t.hits.is_some() == hits {
                return Ok(());
            }
        }
        let dev = &self.ctx.device;
        let size = wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        };
        let color = dev.create_texture(&wgpu::TextureDescriptor {
            label: Some("color target"),
            size,
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: COLOR_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
            view_formats: &[],
        });
        let depth = dev.create_texture(&wgpu::TextureDescriptor {
            label: Some("depth target"),
            size,
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: DEPTH_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            view_formats: &[],
        });
        let padded_row = padded_bytes_per_row(width * 4);
        let color_readback = dev.create_buffer(&wgpu::BufferDescriptor {
            label: Some("color readback"),
            size: padded_row as u64 * height as u64,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let hits = hits.then(|| {
            let storage = dev.create_buffer(&wgpu::BufferDescriptor {
                label: Some("hit buffer"),
                size: hit_bytes,
                usage: wgpu::BufferUsages::STORAGE
                    | wgpu::BufferUsages::COPY_SRC
                    | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            let readback = dev.create_buffer(&wgpu::BufferDescriptor {
                label: Some("hit readback"),
                size: hit_bytes,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            (storage, readback)
        });
        self.targets = Some(Targets {
            width,
            height,
            color_view: color.create_view(&Default::default()),
            color,
            depth_view: depth.create_view(&Default::default()),
            color_readback,
            padded_row,
            hits,
        });
        Ok(())
    }

    /// Renders one frame offscreen and reads it back.
    pub fn render(&mut self, camera: &GpuCamera, s: &GpuSettings) -> Result<GpuFrame, GpuError> {
        self.ensure_targets(s.width, s.height, s.hits)?;
        let t = self.targets.take().expect("targets just ensured");
        let result = self.render_into(&t, camera, s);
        self.targets = Some(t);
        result
    }

    fn render_into(
        &mut self,
        t: &Targets,
        camera: &GpuCamera,
        s: &GpuSettings,
    ) -> Result<GpuFrame, GpuError> {
        let mut encoder = self.ctx.device.create_command_encoder(&Default::default());
        let storage = t.hits.as_ref().map(|(st, _)| st);
        self.encode(
            &mut encoder,
            &t.color_view,
            COLOR_FORMAT,
            &t.depth_view,
            camera,
            s,
            storage,
            false,
        )?;
        encoder.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture: &t.color,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: &t.color_readback,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(t.padded_row),
                    rows_per_image: Some(t.height),
                },
            },
            wgpu::Extent3d {
                width: t.width,
                height: t.height,
                depth_or_array_layers: 1,
            },
        );
        if let Some((st, rb)) = &t.hits {
            encoder.copy_buffer_to_buffer(st, 0, rb, 0, st.size());
        }
        self.ctx.queue.submit([encoder.finish()]);
        let padded = read_buffer(&self.ctx, &t.color_readback)?;
        let rgba = unpad_rows(
            &padded,
            t.padded_row as usize,
            t.width as usize * 4,
            t.height as usize,
        );
        let hits = match &t.hits {
            Some((_, rb)) => Some(bytemuck::pod_collect_to_vec::<u8, GpuHit>(&read_buffer(
                &self.ctx, rb,
            )?)),
            None => None,
        };
        Ok(GpuFrame {
            width: t.width,
            height: t.height,
            rgba,
            hits,
        })
    }

    /// Renders a CPU render configuration on the GPU and returns the same
    /// [`Frame`] the CPU path does (hit records always read back). The steps
    /// and depth views are scaled to the frame's maximum iteration count and α
    /// range like the CPU's, measured from the hit buffer of the same frame.
    pub fn render_config(&mut self, cfg: &RenderConfig) -> Result<Frame, GpuError> {
        let cam = GpuCamera::from_camera(&cfg.camera)?;
        let mut s = GpuSettings::from_config(cfg, true)?;
        let mut frame = self.render(&cam, &s)?;
        if matches!(s.view, DebugView::Steps | DebugView::Depth) {
            let hits = frame.hits.as_ref().expect("hits asked for");
            s.steps_scale = hits.iter().map(|h| h.counts[2]).max().unwrap_or(0).max(1) as f32;
            let (lo, hi) = hits
                .iter()
                .filter(|h| h.counts[3] & HIT_FLAG_HIT != 0)
                .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), h| {
                    (a.min(h.hit[0]), b.max(h.hit[0]))
                });
            s.depth_range = if lo <= hi { [lo, hi] } else { [0.0, 0.0] };
            frame = self.render(&cam, &s)?;
        }
        let hits = frame
            .hits
            .take()
            .expect("hits asked for")
            .iter()
            .map(hit_record)
            .collect();
        Ok(Frame {
            width: frame.width,
            height: frame.height,
            hits,
            rgba: frame.rgba,
        })
    }

    /// The GPU time of the last pass recorded with `timed` (after the submission
    /// completed), or `None` without timestamp queries.
    pub fn last_pass_ms(&self) -> Result<Option<f64>, GpuError> {
        match &self.timer {
            Some(t) => t.read_ms(&self.ctx).map(Some),
            None => Ok(None),
        }
    }

    /// Renders `frames` frames (after one warm-up frame that also compiles the
    /// pipeline) and returns the median time per frame, from GPU timestamps
    /// when the device has them, else the wall clock around submit-and-wait.
    pub fn time_frames(
        &mut self,
        camera: &GpuCamera,
        s: &GpuSettings,
        frames: usize,
    ) -> Result<Timing, GpuError> {
        let mut s = *s;
        s.hits = false;
        self.ensure_targets(s.width, s.height, false)?;
        let t = self.targets.take().expect("targets just ensured");
        let result = self.time_into(&t, camera, &s, frames);
        self.targets = Some(t);
        result
    }

    fn time_into(
        &mut self,
        t: &Targets,
        camera: &GpuCamera,
        s: &GpuSettings,
        frames: usize,
    ) -> Result<Timing, GpuError> {
        let timed = self.timer.is_some();
        let mut times = Vec::with_capacity(frames);
        for n in 0..=frames {
            let mut encoder = self.ctx.device.create_command_encoder(&Default::default());
            self.encode(
                &mut encoder,
                &t.color_view,
                COLOR_FORMAT,
                &t.depth_view,
                camera,
                s,
                None,
                timed,
            )?;
            let start = std::time::Instant::now();
            self.ctx.queue.submit([encoder.finish()]);
            self.ctx.wait_idle()?;
            let wall = start.elapsed().as_secs_f64() * 1e3;
            let ms = match &self.timer {
                Some(timer) => timer.read_ms(&self.ctx)?,
                None => wall,
            };
            if n > 0 {
                times.push(ms);
            }
        }
        Ok(Timing {
            median_ms: median(&times),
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

/// The CPU's [`HitRecord`] of one hit-buffer pixel (NaN where the CPU has NaN).
pub fn hit_record(g: &GpuHit) -> HitRecord {
    let n = f32::NAN;
    let flags = g.counts[3];
    let in_prism = flags & HIT_FLAG_RAY != 0;
    let hit = flags & HIT_FLAG_HIT != 0;
    HitRecord {
        in_prism,
        hit,
        entry: if in_prism {
            [g.entry[0], g.entry[1], g.entry[2]]
        } else {
            [n; 3]
        },
        dir: if in_prism {
            [g.dir[0], g.dir[1], g.dir[2]]
        } else {
            [n; 3]
        },
        alpha: if hit { g.hit[0] } else { n },
        point: if hit {
            [g.hit[1], g.hit[2], g.hit[3]]
        } else {
            [n; 3]
        },
        height_fetches: g.counts[0],
        zone_fetches: g.counts[1],
        iterations: g.counts[2],
        capped: flags & HIT_FLAG_CAPPED != 0,
    }
}

/// `bytes` rounded up to `COPY_BYTES_PER_ROW_ALIGNMENT` (256).
pub fn padded_bytes_per_row(bytes: u32) -> u32 {
    let a = wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
    bytes.div_ceil(a) * a
}

/// Drops the padding at the end of every row.
pub fn unpad_rows(padded: &[u8], padded_row: usize, row: usize, rows: usize) -> Vec<u8> {
    let mut out = Vec::with_capacity(row * rows);
    for r in 0..rows {
        out.extend_from_slice(&padded[r * padded_row..r * padded_row + row]);
    }
    out
}

/// Maps `buffer` for reading after the submitted work, copies it out, unmaps.
pub fn read_buffer(ctx: &GpuContext, buffer: &wgpu::Buffer) -> Result<Vec<u8>, GpuError> {
    let (tx, rx) = std::sync::mpsc::channel();
    buffer.map_async(wgpu::MapMode::Read, .., move |r| {
        let _ = tx.send(r);
    });
    ctx.wait_idle()?;
    match rx.recv() {
        Ok(Ok(())) => {}
        Ok(Err(e)) => return Err(GpuError::Device(format!("mapping a readback buffer: {e}"))),
        Err(_) => return Err(GpuError::Device("readback buffer was never mapped".into())),
    }
    let data = buffer
        .get_mapped_range(..)
        .map_err(|e| GpuError::Device(format!("reading a mapped buffer: {e:?}")))?
        .to_vec();
    buffer.unmap();
    Ok(data)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_pad_to_256_and_unpad() {
        assert_eq!(padded_bytes_per_row(4), 256);
        assert_eq!(padded_bytes_per_row(256), 256);
        assert_eq!(padded_bytes_per_row(257), 512);
        let padded: Vec<u8> = (0..2 * 256).map(|i| (i % 256) as u8).collect();
        let rows = unpad_rows(&padded, 256, 3, 2);
        assert_eq!(rows, [0, 1, 2, 0, 1, 2]);
    }
}
