//! [`Renderer`]: the embeddable GPU layer. One loaded [`Surface`] on a device
//! the host owns, drawn into render passes the host owns.
//!
//! * Made from the host's `&wgpu::Device` and `&wgpu::Queue` (cloned handles
//!   are kept), its colour and depth formats ([`Targets`]) and a surface.
//!   The device's enabled features decide the map formats
//!   (`TEXTURE_FORMAT_16BIT_NORM`; see [`super::textures`]).
//! * [`Renderer::prepare`] writes the parameters of one draw into a uniform
//!   **slot** (one buffer and bind group per slot, created as slots are
//!   first used), compiling the variant's pipeline on first use. Several
//!   draws per frame — other cameras, other model transforms, other methods —
//!   use several slots; all are written before the host submits (queue writes
//!   land before the submission's commands), so every draw sees its own.
//! * [`Renderer::draw`] records the draw of a prepared slot into the host's
//!   `wgpu::RenderPass`: pipeline, bind group, 36 vertices (the prism). No pass
//!   of its own, no clear: the host's depth buffer orders the displaced
//!   surface against the host's other geometry (fragment depth is the hit
//!   point's).
//!
//! The tile's placement in the world is a parameter of the draw: give
//! `prepare` the camera the tile sees, [`crate::camera::Camera::with_model`]
//! of the host's camera and the tile's model transform.

use std::collections::HashMap;
use std::sync::Arc;

use super::bindings::{bindings, Binding, Host};
use super::mesh::{MeshBuffers, MeshDraw, MeshParams};
use super::pipeline::{Geometry, Pipeline, PipelineCache};
use super::shader::{error_view_on_gpu, exact_on_gpu};
use super::textures::{self, Encoding, MapEncodings, MapTexture};
use super::uniforms::{Params, SzSurface};
use super::{ColorOutput, GpuError, ParamsBuffer, ShaderVariant, ShadingOptions};
use crate::march::{Certificates, Method, RuntimeMap};
use crate::render::{DebugScales, DebugView, RenderConfig};
use crate::shade::Shadows;
use crate::Surface;

/// The host's render targets the pipelines are built for: formats, the depth
/// test, the sample count and the colour encoding. Make it with
/// [`Targets::new`] and the `with_*` methods (fields may be added).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub struct Targets {
    /// Colour attachment 0.
    pub color: wgpu::TextureFormat,
    /// Depth attachment (tested with [`Targets::depth_compare`] and written:
    /// the fragments write the hit point's depth). `None`: the host's pass
    /// has no depth attachment, and the shaders write no depth.
    pub depth: Option<wgpu::TextureFormat>,
    /// The host's depth test: `Less`/`LessEqual` for standard depth (near at
    /// 0), `Greater`/`GreaterEqual` for reverse Z (near at 1). It also picks
    /// the direction of the conservative-depth promise.
    pub depth_compare: wgpu::CompareFunction,
    /// Samples per pixel of the host's pass (1 or the MSAA count). The
    /// fragment runs once per pixel, at its centre, and writes every covered
    /// sample.
    pub samples: u32,
    /// What the colour attachment receives.
    pub output: ColorOutput,
    /// The buffer kind of each draw's parameter block
    /// ([`ParamsBuffer::Uniform`] unless the host asks otherwise).
    pub params: ParamsBuffer,
}

impl Targets {
    /// `color` and `depth` with the defaults: depth test `Less`, one sample,
    /// display-encoded colour (what this crate's own hosts use).
    pub fn new(color: wgpu::TextureFormat, depth: Option<wgpu::TextureFormat>) -> Targets {
        Targets {
            color,
            depth,
            depth_compare: wgpu::CompareFunction::Less,
            samples: 1,
            output: ColorOutput::Display,
            params: ParamsBuffer::Uniform,
        }
    }

    /// With the host's depth test.
    pub fn with_depth_compare(mut self, compare: wgpu::CompareFunction) -> Targets {
        self.depth_compare = compare;
        self
    }

    /// With the host pass's sample count.
    pub fn with_samples(mut self, samples: u32) -> Targets {
        self.samples = samples;
        self
    }

    /// With the colour encoding.
    pub fn with_output(mut self, output: ColorOutput) -> Targets {
        self.output = output;
        self
    }

    /// The same targets with each draw's parameter block in a `params`
    /// buffer ([`ParamsBuffer::Storage`] for a long-running host on a driver
    /// that specializes shaders on uniform values, such as lavapipe).
    pub fn with_params(mut self, params: ParamsBuffer) -> Targets {
        self.params = params;
        self
    }

    /// Whether the depth test is reverse Z (nearer = larger depth).
    pub fn reverse_z(&self) -> bool {
        matches!(
            self.depth_compare,
            wgpu::CompareFunction::Greater | wgpu::CompareFunction::GreaterEqual
        )
    }

    /// Whether a conservative-depth promise can be made for this depth test
    /// (an ordering compare; `Always`, `Equal`, … get none).
    pub fn ordered_depth(&self) -> bool {
        matches!(
            self.depth_compare,
            wgpu::CompareFunction::Less
                | wgpu::CompareFunction::LessEqual
                | wgpu::CompareFunction::Greater
                | wgpu::CompareFunction::GreaterEqual
        )
    }

    /// Checks the sample count (1, 2, 4, 8 or 16).
    pub fn check(&self) -> Result<(), GpuError> {
        if !matches!(self.samples, 1 | 2 | 4 | 8 | 16) {
            return Err(GpuError::Params(format!(
                "target sample count {} (expected 1, 2, 4, 8 or 16)",
                self.samples
            )));
        }
        Ok(())
    }

    /// The pipeline's depth-stencil state: the host's format and compare,
    /// depth written.
    pub fn depth_stencil(&self) -> Option<wgpu::DepthStencilState> {
        self.depth.map(|format| wgpu::DepthStencilState {
            format,
            depth_write_enabled: Some(true),
            depth_compare: Some(self.depth_compare),
            stencil: Default::default(),
            bias: Default::default(),
        })
    }

    /// The pipeline's multisample state.
    pub fn multisample(&self) -> wgpu::MultisampleState {
        wgpu::MultisampleState {
            count: self.samples,
            ..Default::default()
        }
    }
}

/// One draw's uniform buffer and bind group.
struct Slot {
    uniforms: wgpu::Buffer,
    variant: ShaderVariant,
    geometry: Geometry,
    /// The hit buffer the bind group binds (bind groups are kept while the
    /// variant and this buffer stay the same).
    hits: Option<wgpu::Buffer>,
    bind_group: wgpu::BindGroup,
}

/// One bundle's maps on one device: every texture a draw of it binds, and
/// the scalars its shaders get. Uploaded once ([`GpuMaps::upload`]) and
/// shared, through an [`Arc`], by every renderer that draws the bundle —
/// quads ([`Renderer::with_maps`]) and meshes
/// ([`Renderer::with_mesh`]), any targets — so a bundle drawn
/// as a tile and as a mesh, or into two passes, is in GPU memory once.
pub struct GpuMaps {
    adapter_name: String,
    surface: SzSurface,
    wrap: bool,
    normal_map: bool,
    /// The uploaded maps, keyed by the binding that reads each (the
    /// binding table, [`Binding`]: a new map kind is a new key, not a new
    /// field); the height map is always there.
    textures: HashMap<Binding, MapTexture>,
    roughness_map: bool,
    /// Levels in the uploaded height and zone chains (1: level 0 only).
    levels: u32,
}

/// Bytes of a 2D texture with its mip chain (block size × texels per level).
fn texture_bytes(t: &wgpu::Texture) -> u64 {
    let size = t.size();
    let block = t.format().block_copy_size(None).unwrap_or(4) as u64;
    (0..t.mip_level_count())
        .map(|k| {
            let w = (size.width >> k).max(1) as u64;
            let h = (size.height >> k).max(1) as u64;
            w * h * block
        })
        .sum()
}

/// The GPU layer of one surface over the quad or over a base mesh (module
/// docs; meshes: [`Renderer::mesh`], [`super::mesh`]).
pub struct Renderer {
    device: wgpu::Device,
    queue: wgpu::Queue,
    targets: Targets,
    maps: Arc<GpuMaps>,
    conservative_depth: bool,
    pipelines: HashMap<(ShaderVariant, Geometry), Arc<Pipeline>>,
    cache: Arc<PipelineCache>,
    slots: Vec<Option<Slot>>,
    /// The base mesh's buffers; `None`: the quad (its one prism).
    pub(super) mesh: Option<MeshBuffers>,
    pub(super) draw_mode: MeshDraw,
}

impl Renderer {
    /// Uploads `surface` (maps in `encodings`, detected where `None`) to
    /// `device` for passes with `targets`. `adapter_name` only names the
    /// device in errors and reports. To draw one bundle with several
    /// renderers, upload it once ([`GpuMaps::upload`]) and use
    /// [`Renderer::with_maps`].
    pub fn new(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        targets: Targets,
        adapter_name: &str,
        surface: &Surface,
        encodings: &MapEncodings,
    ) -> Result<Self, GpuError> {
        let maps = GpuMaps::upload(device, queue, adapter_name, surface, encodings)?;
        Ok(Self::with_maps(device, queue, targets, maps))
    }

    /// A renderer for passes with `targets` over maps already on `device`
    /// (shared, not copied).
    pub fn with_maps(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        targets: Targets,
        maps: Arc<GpuMaps>,
    ) -> Self {
        Renderer {
            device: device.clone(),
            queue: queue.clone(),
            targets,
            maps,
            conservative_depth: device
                .features()
                .contains(wgpu::Features::SHADER_EARLY_DEPTH_TEST),
            pipelines: HashMap::new(),
            cache: PipelineCache::new(),
            slots: Vec::new(),
            mesh: None,
            draw_mode: MeshDraw::Auto,
        }
    }

    /// The host shader its draws compose: the quad's prism or the mesh.
    pub fn host(&self) -> Host {
        match self.mesh {
            Some(_) => Host::Mesh,
            None => Host::Prism,
        }
    }

    /// Takes its pipelines from `cache` (shared with the other renderers on
    /// this device) instead of its own.
    pub fn with_pipeline_cache(mut self, cache: Arc<PipelineCache>) -> Self {
        self.cache = cache;
        self.pipelines.clear();
        self
    }

    /// The pipeline cache it compiles into.
    pub fn pipeline_cache(&self) -> &Arc<PipelineCache> {
        &self.cache
    }

    /// The maps this renderer draws (to share with other renderers).
    pub fn maps(&self) -> &Arc<GpuMaps> {
        &self.maps
    }
}

impl GpuMaps {
    /// The texture behind `binding`, if uploaded (`None` for buffers).
    fn texture(&self, binding: Binding) -> Option<&MapTexture> {
        self.textures.get(&binding)
    }

    /// The adapter's name (errors and reports).
    pub fn adapter_name(&self) -> &str {
        &self.adapter_name
    }

    /// Bytes of every uploaded texture, every mip level (what the bundle
    /// costs in GPU memory, once however many renderers draw it).
    pub fn bytes(&self) -> u64 {
        self.textures
            .values()
            .map(|t| texture_bytes(&t.texture))
            .sum()
    }

    /// Uploads `surface`'s maps (encodings in `encodings`, detected where
    /// `None`) to `device`; `adapter_name` names the device in errors.
    pub fn upload(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        adapter_name: &str,
        surface: &Surface,
        encodings: &MapEncodings,
    ) -> Result<Arc<GpuMaps>, GpuError> {
        let (w, h) = (surface.width, surface.height);
        let norm16 = device
            .features()
            .contains(wgpu::Features::TEXTURE_FORMAT_16BIT_NORM);
        // Level 0, and with level of detail (the surface has levels, loaded
        // only when asked for) every level as the texture's mip chain.
        let chain: Vec<&Surface> = (0..surface.level_count())
            .map(|k| surface.level(k))
            .collect();
        let up = |label: &str, format, levels: &[Vec<u8>]| {
            let refs: Vec<&[u8]> = levels.iter().map(Vec::as_slice).collect();
            textures::upload_chain(device, queue, adapter_name, label, w, h, format, &refs)
        };
        let height_enc = encodings
            .height
            .unwrap_or_else(|| textures::detect_encoding(surface.heights.iter()));
        let height_tex = match &surface.normals {
            Some(_) => {
                let format = textures::texture_format(height_enc, 4, norm16);
                let mut levels = Vec::with_capacity(chain.len());
                for l in &chain {
                    let Some(normals) = &l.normals else {
                        return Err(GpuError::MissingMap {
                            map: "height-normal",
                            needed_by: "a mip level (every level needs the normals level 0 has)"
                                .into(),
                        });
                    };
                    let mut v = Vec::with_capacity(l.width * l.height * 4);
                    for (n, &z) in normals.iter().zip(&l.heights) {
                        v.extend_from_slice(&[
                            (n[0] + 1.0) * 0.5,
                            (n[1] + 1.0) * 0.5,
                            (n[2] + 1.0) * 0.5,
                            z,
                        ]);
                    }
                    levels.push(textures::encode_texels(
                        "height-normal",
                        &v,
                        4,
                        &[false, false, false, true],
                        format,
                        l.width,
                    )?);
                }
                up("height-normal map", format, &levels)?
            }
            None => {
                let format = textures::texture_format(height_enc, 1, norm16);
                let mut levels = Vec::with_capacity(chain.len());
                for l in &chain {
                    levels.push(textures::encode_texels(
                        "height",
                        &l.heights,
                        1,
                        &[true],
                        format,
                        l.width,
                    )?);
                }
                up("height map", format, &levels)?
            }
        };
        let zone = |name: &'static str,
                    pick: fn(&Surface) -> Option<&crate::ZoneMap>,
                    map: &crate::ZoneMap,
                    enc: Option<Encoding>|
         -> Result<MapTexture, GpuError> {
            let used: Vec<f32> = map
                .texels
                .iter()
                .flat_map(|t| t[..map.channels()].iter().copied())
                .collect::<Vec<_>>();
            let enc = enc.unwrap_or_else(|| textures::detect_encoding(used.iter()));
            let format = textures::texture_format(enc, 4, norm16);
            let exact: Vec<bool> = (0..4).map(|c| c < map.channels()).collect();
            let mut levels = Vec::with_capacity(chain.len());
            for l in &chain {
                let m = pick(l).ok_or_else(|| GpuError::MissingMap {
                    map: name,
                    needed_by: "a mip level (every level needs the zone maps level 0 has)".into(),
                })?;
                let flat: Vec<f32> = m.texels.iter().flatten().copied().collect();
                levels.push(textures::encode_texels(
                    name, &flat, 4, &exact, format, m.width,
                )?);
            }
            up(name, format, &levels)
        };
        let dilation_tex = surface
            .dilation
            .as_ref()
            .map(|m| zone("dilation", |l| l.dilation.as_ref(), m, encodings.dilation))
            .transpose()?;
        let erosion_tex = surface
            .erosion
            .as_ref()
            .map(|m| zone("erosion", |l| l.erosion.as_ref(), m, encodings.erosion))
            .transpose()?;
        // The pyramid holds maxima of stored heights: exact in their encoding.
        let maxmip_tex = surface
            .maxmip
            .as_ref()
            .map(|mm| {
                let format = textures::texture_format(height_enc, 1, norm16);
                textures::upload_maxmip(device, queue, adapter_name, mm, format)
            })
            .transpose()?;
        let cone_tex = surface
            .cone
            .as_ref()
            .map(|c| -> Result<MapTexture, GpuError> {
                let enc = encodings
                    .cone
                    .unwrap_or_else(|| textures::detect_encoding(c.roots.iter()));
                let format = textures::texture_format(enc, 1, norm16);
                let bytes = textures::encode_texels("cone", &c.roots, 1, &[true], format, w)?;
                textures::upload(
                    device,
                    queue,
                    adapter_name,
                    "cone map",
                    w,
                    h,
                    format,
                    &bytes,
                )
            })
            .transpose()?;
        let material_tex = surface
            .material
            .as_ref()
            .map(|m| -> Result<MapTexture, GpuError> {
                let flat: Vec<f32> = m.texels.iter().flatten().copied().collect();
                let format = wgpu::TextureFormat::Rgba32Float;
                let bytes =
                    textures::encode_texels("material", &flat, 4, &[true; 4], format, m.width)?;
                textures::upload(
                    device,
                    queue,
                    adapter_name,
                    "material map",
                    m.width,
                    m.height,
                    format,
                    &bytes,
                )
            })
            .transpose()?;
        let textures = [
            (Binding::Height, Some(height_tex)),
            (Binding::Dilation, dilation_tex),
            (Binding::Erosion, erosion_tex),
            (Binding::MaxMip, maxmip_tex),
            (Binding::Cone, cone_tex),
            (Binding::Material, material_tex),
        ]
        .into_iter()
        .filter_map(|(b, t)| Some((b, t?)))
        .collect();
        Ok(Arc::new(GpuMaps {
            adapter_name: adapter_name.to_string(),
            surface: SzSurface::of(surface),
            wrap: surface.border == crate::Border::Wrap,
            normal_map: surface.normals.is_some(),
            textures,
            roughness_map: surface.material.as_ref().is_some_and(|m| m.roughness_map),
            levels: surface.level_count(),
        }))
    }
}

impl Renderer {
    /// The view of the map behind `binding` ([`super::bindings::Binding`]),
    /// if uploaded: for other hosts of the WGSL library that bind the same
    /// maps (the mesh renderer, [`super::mesh`]). `None` for the buffers.
    pub fn map_view(&self, binding: Binding) -> Option<&wgpu::TextureView> {
        self.maps.texture(binding).map(|t| &t.view)
    }

    /// Whether `map` was uploaded.
    pub fn has_map(&self, map: crate::march::RuntimeMap) -> bool {
        self.maps.texture(Binding::of_map(map)).is_some()
    }

    /// The target formats the pipelines are built for.
    pub fn targets(&self) -> Targets {
        self.targets
    }

    /// The adapter's name (for reports).
    pub fn adapter_name(&self) -> &str {
        &self.maps.adapter_name
    }

    /// Bytes of the uploaded material map (0 without one), for reports.
    pub fn material_bytes(&self) -> u64 {
        self.maps.texture(Binding::Material).map_or(0, |t| {
            t.texture.size().width as u64 * t.texture.size().height as u64 * 16
        })
    }

    /// Formats of the uploaded maps (height, dilation, erosion), for reports.
    pub fn formats(&self) -> [Option<wgpu::TextureFormat>; 3] {
        [
            self.maps.texture(Binding::Height).map(|t| t.format),
            self.maps.texture(Binding::Dilation).map(|t| t.format),
            self.maps.texture(Binding::Erosion).map(|t| t.format),
        ]
    }

    /// The surface's scalars as the shaders get them.
    pub fn surface(&self) -> &SzSurface {
        &self.maps.surface
    }

    /// Checks that `method` and `view` have a shader: `exact` and the `error`
    /// view need the CPU's exact tracer.
    pub fn check_gpu(method: Method, view: Option<DebugView>) -> Result<(), GpuError> {
        if !method.is_marcher() {
            return Err(exact_on_gpu());
        }
        if view == Some(DebugView::Error) {
            return Err(error_view_on_gpu());
        }
        Ok(())
    }

    /// The shader variant a draw of `cfg` needs (`hit_buffer`: the hit buffer
    /// is bound), or why there is none (CPU-only method or view, or the map
    /// the method needs is missing). Depth is written when the targets have a
    /// depth format (conservatively where the device has
    /// `SHADER_EARLY_DEPTH_TEST`); shadows (`cfg.light.shadows`) and the
    /// material map (the surface's) only in the shaded view.
    pub fn variant(&self, cfg: &RenderConfig, hit_buffer: bool) -> Result<ShaderVariant, GpuError> {
        Self::check_gpu(cfg.method, cfg.debug)?;
        let (budget, _) = cfg.params.skips.budget();
        let zones_skip = cfg.method == Method::Zones && budget > 0;
        if let Some(m) = cfg.method.missing_map(&cfg.params, |m| self.has_map(m)) {
            return Err(GpuError::MissingMap {
                map: m.name(),
                needed_by: format!("method {}", cfg.method.name()),
            });
        }
        let lod = cfg.params.lod.is_some() && cfg.method.uses_lod();
        if lod
            && self.maps.levels < 2
            && self.maps.surface.size_i[0].max(self.maps.surface.size_i[1]) > 1
        {
            return Err(GpuError::Params(
                "level of detail needs the surface's mip levels (load the bundle with LoadOptions::lod from one built with mip chains)".into(),
            ));
        }
        // combined (maxmip with every certificate) binds its optional maps
        // (Method::needs) where the bundle has them.
        let combined = cfg.method == Method::MaxMip && cfg.params.certificates == Certificates::All;
        let optional =
            |m: RuntimeMap| cfg.method.needs(&cfg.params).optional.contains(&m) && self.has_map(m);
        let v = ShaderVariant {
            method: cfg.method,
            dilation: zones_skip || (combined && optional(RuntimeMap::Dilation)),
            erosion: zones_skip && self.maps.texture(Binding::Erosion).is_some(),
            certificates: if combined {
                Certificates::All
            } else {
                Certificates::Pyramid
            },
            cone: combined && optional(RuntimeMap::Cone),
            normal_map: self.maps.normal_map,
            wrap: self.maps.wrap,
            view: cfg.debug,
            hit_buffer,
            shading: ShadingOptions {
                depth_out: self.targets.depth.is_some(),
                conservative_depth: self.targets.depth.is_some()
                    && self.conservative_depth
                    && self.targets.ordered_depth(),
                reverse_z: self.targets.reverse_z(),
                output: self.targets.output,
                params: self.targets.params,
                shadows: if cfg.debug.is_none() {
                    cfg.light.shadows
                } else {
                    Shadows::Off
                },
                albedo: cfg.debug.is_none() && self.maps.texture(Binding::Material).is_some(),
                roughness_map: cfg.debug.is_none()
                    && self.maps.texture(Binding::Material).is_some()
                    && self.maps.roughness_map,
                lod,
            },
        };
        Ok(match self.mesh {
            // Mesh draws have no shadows, material map or level of detail
            // yet (docs/meshes.md "Status").
            Some(_) => v.for_mesh(),
            None => v,
        })
    }

    /// The pipeline of `variant` rasterizing `geometry`, compiled on first
    /// use (from the pipeline cache).
    pub fn pipeline(
        &mut self,
        variant: ShaderVariant,
        geometry: Geometry,
    ) -> Result<&Pipeline, GpuError> {
        let key = (variant, geometry);
        if !self.pipelines.contains_key(&key) {
            let p = self.cache.get_geometry(
                &self.device,
                variant,
                self.host(),
                geometry,
                &self.targets,
            )?;
            self.pipelines.insert(key, p);
        }
        Ok(&self.pipelines[&key])
    }

    /// What a draw of `cfg` compiles and rasterizes: its variant and
    /// geometry (a mesh's shell where [`Renderer::shell_allowed`], whose
    /// pipelines make no conservative-depth promise; the quad's prism or the
    /// mesh's root box otherwise).
    pub fn plan(
        &self,
        cfg: &RenderConfig,
        hit_buffer: bool,
    ) -> Result<(ShaderVariant, Geometry), GpuError> {
        let variant = self.variant(cfg, hit_buffer)?;
        if self.shell_allowed(&variant, cfg) {
            let v = ShaderVariant {
                shading: ShadingOptions {
                    conservative_depth: false,
                    ..variant.shading
                },
                ..variant
            };
            return Ok((v, Geometry::Shell));
        }
        Ok((variant, Geometry::Hull))
    }

    /// Writes the parameters of one draw into uniform slot `slot` (slots are
    /// created as needed): `cfg`'s camera (the tile's, with its model
    /// transform folded in), method, marcher parameters, light and debug view,
    /// the debug `scales`, and `hits`, a storage buffer of at least
    /// `width·height` hit records the fragments write
    /// ([`super::uniforms::GpuHit`] for the quad,
    /// [`crate::mesh::walk::GpuMeshHit`] for a mesh; `None`: no hit buffer).
    /// Compiles the variant's pipeline on first use.
    pub fn prepare(
        &mut self,
        slot: usize,
        cfg: &RenderConfig,
        scales: &DebugScales,
        hits: Option<&wgpu::Buffer>,
    ) -> Result<(), GpuError> {
        let (variant, geometry) = self.plan(cfg, hits.is_some())?;
        let bytes: Vec<u8> = match &self.mesh {
            None => {
                let mut params = Params::new(&self.maps.surface, cfg, scales)?;
                if variant.shading.lod {
                    params.march.lod_levels = self.maps.levels;
                }
                bytemuck::bytes_of(&params).to_vec()
            }
            Some(m) => {
                let mut params = MeshParams::new(&self.maps.surface, cfg, scales, m.root)?;
                params.shell[0] = m.has_border as u32;
                bytemuck::bytes_of(&params).to_vec()
            }
        };
        self.pipeline(variant, geometry)?;
        if self.slots.len() <= slot {
            self.slots.resize_with(slot + 1, || None);
        }
        // The slot's bind group stays valid while the variant, the geometry
        // and the hit buffer do: only the uniforms are written (no bind
        // group per frame).
        if let Some(s) = &self.slots[slot] {
            if s.variant == variant && s.geometry == geometry && s.hits.as_ref() == hits {
                self.queue.write_buffer(&s.uniforms, 0, &bytes);
                return Ok(());
            }
        }
        let uniforms = match self.slots[slot].take() {
            Some(s) => s.uniforms,
            None => self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("safezone params slot"),
                size: bytes.len() as u64,
                usage: match self.targets.params {
                    ParamsBuffer::Uniform => wgpu::BufferUsages::UNIFORM,
                    ParamsBuffer::Storage => wgpu::BufferUsages::STORAGE,
                } | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
        };
        self.queue.write_buffer(&uniforms, 0, &bytes);
        let bind_group = self.bind_group(&self.pipelines[&(variant, geometry)], &uniforms, hits);
        self.slots[slot] = Some(Slot {
            uniforms,
            variant,
            geometry,
            hits: hits.cloned(),
            bind_group,
        });
        Ok(())
    }

    /// Compiles, before the first frame, the pipelines the draws of `cfgs`
    /// will need (with or without a hit buffer), so that no `prepare` of a
    /// later frame stalls on a shader compile; returns how many were new.
    /// (wgpu 30 creates render pipelines synchronously: a host that must not
    /// block calls this from a loading thread.)
    pub fn prewarm(&mut self, cfgs: &[RenderConfig], hit_buffer: bool) -> Result<usize, GpuError> {
        let mut new = 0;
        for cfg in cfgs {
            let key = self.plan(cfg, hit_buffer)?;
            if !self.pipelines.contains_key(&key) {
                self.pipeline(key.0, key.1)?;
                new += 1;
            }
        }
        Ok(new)
    }

    /// Records the draw of prepared slot `slot` into the host's pass (which
    /// must have the [`Targets`] formats). `Err` if the slot was never prepared.
    pub fn draw(&self, pass: &mut wgpu::RenderPass<'_>, slot: usize) -> Result<(), GpuError> {
        let s = self
            .slots
            .get(slot)
            .and_then(Option::as_ref)
            .ok_or_else(|| GpuError::Params(format!("draw slot {slot} was never prepared")))?;
        pass.set_pipeline(&self.pipelines[&(s.variant, s.geometry)].pipeline);
        pass.set_bind_group(0, &s.bind_group, &[]);
        match (&self.mesh, s.geometry) {
            // 8 triangles per prism (vs_shell); prisms are below 2²⁴.
            (Some(m), Geometry::Shell) => pass.draw(0..24, 0..m.prism_count as u32),
            // The quad's prism, or the mesh's padded root box.
            _ => pass.draw(0..36, 0..1),
        }
        Ok(())
    }

    /// What prepared slot `slot` rasterizes (`None`: never prepared).
    pub fn slot_geometry(&self, slot: usize) -> Option<Geometry> {
        self.slots
            .get(slot)
            .and_then(Option::as_ref)
            .map(|s| s.geometry)
    }

    fn bind_group(
        &self,
        pipeline: &Pipeline,
        uniforms: &wgpu::Buffer,
        hits: Option<&wgpu::Buffer>,
    ) -> wgpu::BindGroup {
        let mut entries = Vec::new();
        for b in bindings(&pipeline.variant, self.host()) {
            let resource = match (b, &self.mesh) {
                (Binding::Params, _) => uniforms.as_entire_binding(),
                (Binding::Hits, _) => match hits {
                    Some(h) => h.as_entire_binding(),
                    None => continue,
                },
                (Binding::Prisms, Some(m)) => m.prisms.as_entire_binding(),
                (Binding::Nodes, Some(m)) => m.nodes.as_entire_binding(),
                (Binding::Frames, Some(m)) => m.frames.as_entire_binding(),
                (map, _) => wgpu::BindingResource::TextureView(
                    self.map_view(map)
                        .expect("variant checked against the maps and the host"),
                ),
            };
            entries.push(wgpu::BindGroupEntry {
                binding: b.index(),
                resource,
            });
        }
        self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("safezone bind group"),
            layout: &pipeline.layout,
            entries: &entries,
        })
    }
}
