//! [`MeshRenderer`]: the embeddable GPU layer for displaced meshes
//! (`docs/meshes.md` §6), in the style of [`Renderer`]: made from the host's
//! device, queue and target formats; [`MeshRenderer::prepare`] writes one
//! draw's parameters into a slot, [`MeshRenderer::draw`] records it into the
//! host's pass: the prisms' faces (the shell draw: each fragment walks its
//! pixel's ray from the prism whose face it is, the depth test keeps the
//! nearest hit) where [`MeshRenderer::shell_allowed`], else the padded root
//! box of the prism hierarchy (the box draw: one fragment per pixel that
//! searches the hierarchy) — `shaders/mesh.wgsl`, whose CPU twin is
//! [`crate::mesh::walk`]; `docs/meshes.md` §6.
//!
//! The maps are uploaded by a [`Renderer`] of the same surface (the same
//! encodings and textures as the quad); the mesh adds three read-only
//! storage buffers — prisms, hierarchy nodes, shading frames — each checked
//! against the device's storage-buffer limits (an over-large mesh is
//! [`GpuError::BufferTooLarge`], not a panic). The mesh variant
//! ([`MeshVariant`]) composes the library with the mesh host instead of the
//! prism host: mesh code and buffers exist only in mesh draws.
//!
//! Not in mesh draws (as on the CPU mesh path): shadow rays and the material
//! map (shaded view only; both are defined in the quad's prism space).

use std::collections::HashMap;

use bytemuck::{Pod, Zeroable};

use super::bindings::{bindings, Binding, Host};
use super::pipeline::{Geometry, Pipeline, PipelineCache};
use super::renderer::{GpuMaps, Renderer, Targets};
use super::textures::MapEncodings;
use super::uniforms::{SzCamera, SzDebugScales, SzLight, SzMarchParams, SzSurface};
use super::GpuError;
use crate::mesh::walk::{GpuBvhNode, GpuMeshHit, GpuPrism, GpuPrismFrame, WalkScene};
use crate::mesh::MeshScene;
use crate::render::{DebugScales, DebugView, RenderConfig};
use crate::wgsl::{ShaderVariant, ShadingOptions};
use crate::Surface;
use std::sync::Arc;

/// The rasterized box is the root box grown by this fraction of its largest
/// side on every side, so that pixels whose centre ray grazes the shell are
/// not lost to the rasterizer's edge rule; the walk decides.
pub const BOX_PAD: f32 = 1.0e-3;

pub use crate::wgsl::{mesh_constants, MeshVariant, MESH_HOST};

/// Per-draw parameters of a mesh draw. Twin of `struct MeshParams` in
/// `shaders/mesh.wgsl` (keep in sync; the naga test compares the layouts).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct MeshParams {
    /// World → clip, column-major ([`crate::camera::Camera::view_proj`]).
    pub view_proj: [[f32; 4]; 4],
    /// Per-pixel rays (`inv_view_proj`, viewport; `prism_scale` unused).
    pub camera: SzCamera,
    /// The surface's scalars.
    pub surface: SzSurface,
    /// Samples, refinements, skips.
    pub march: SzMarchParams,
    /// Light and material (no shadow part).
    pub light: SzLight,
    /// Debug-view scales.
    pub scales: SzDebugScales,
    /// The rasterized box, minimum (xyz).
    pub box_lo: [f32; 4],
    /// The rasterized box, maximum (xyz).
    pub box_hi: [f32; 4],
    /// Shell draws: `[1, 0, 0, 0]` when the bases are rasterized too (a
    /// shell with a border, [`WalkScene::has_border`]), else zeros.
    pub shell: [u32; 4],
}

impl MeshParams {
    /// The uniform block of one draw of `surface` over a scene with root box
    /// `root` (padded here by [`BOX_PAD`]).
    pub fn new(
        surface: &SzSurface,
        cfg: &RenderConfig,
        scales: &DebugScales,
        root: ([f32; 3], [f32; 3]),
    ) -> Result<MeshParams, GpuError> {
        let c = &cfg.camera;
        let view_proj = c
            .view_proj()
            .map_err(|_| GpuError::Params("camera matrix is singular".into()))?;
        let (lo, hi) = root;
        let side = (0..3).map(|k| hi[k] - lo[k]).fold(0.0f32, f32::max);
        let pad = BOX_PAD * side.max(1e-3);
        Ok(MeshParams {
            view_proj,
            camera: SzCamera::of(c, [1.0; 3]),
            surface: *surface,
            march: SzMarchParams::of(&cfg.params),
            light: SzLight::of(&cfg.local_light()),
            scales: SzDebugScales::of(scales),
            box_lo: [lo[0] - pad, lo[1] - pad, lo[2] - pad, 1.0],
            box_hi: [hi[0] + pad, hi[1] + pad, hi[2] + pad, 1.0],
            shell: [0; 4],
        })
    }
}

/// The bind group layout entries of a mesh variant (the binding table,
/// [`super::bindings`]).
pub fn layout_entries(v: &MeshVariant) -> Vec<wgpu::BindGroupLayoutEntry> {
    super::bindings::layout_entries(v, Host::Mesh)
}

struct MeshSlot {
    uniforms: wgpu::Buffer,
    variant: MeshVariant,
    geometry: Geometry,
    bind_group: wgpu::BindGroup,
}

/// How a [`MeshRenderer`] rasterizes its draws (`docs/meshes.md` §6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum MeshDraw {
    /// The prism shell ([`Geometry::Shell`]) wherever its fragments can be
    /// resolved by the depth test — [`MeshRenderer::shell_allowed`] — else
    /// the root box.
    #[default]
    Auto,
    /// Always the root box ([`Geometry::Hull`]): one fragment per pixel that
    /// searches the hierarchy (the first round's path; the referee of the
    /// shell draws in tests).
    Hull,
}

/// The GPU layer of one displaced mesh (module docs).
pub struct MeshRenderer {
    device: wgpu::Device,
    queue: wgpu::Queue,
    quad: Renderer,
    root: ([f32; 3], [f32; 3]),
    prisms: wgpu::Buffer,
    nodes: wgpu::Buffer,
    frames: wgpu::Buffer,
    prism_count: usize,
    has_border: bool,
    draw_mode: MeshDraw,
    pipelines: HashMap<(MeshVariant, Geometry), Arc<Pipeline>>,
    cache: Arc<PipelineCache>,
    slots: Vec<Option<MeshSlot>>,
}

/// The largest storage buffer binding the device allows (bytes).
pub fn max_storage_bytes(limits: &wgpu::Limits) -> u64 {
    limits
        .max_storage_buffer_binding_size
        .min(limits.max_buffer_size)
}

/// Checks a storage buffer of `bytes` against `limits` (the error names what
/// it holds).
pub fn check_storage(
    what: String,
    bytes: u64,
    limits: &wgpu::Limits,
    adapter: &str,
) -> Result<(), GpuError> {
    let max = max_storage_bytes(limits);
    if bytes > max {
        return Err(GpuError::BufferTooLarge {
            what,
            bytes,
            max,
            adapter: adapter.to_string(),
        });
    }
    Ok(())
}

impl MeshRenderer {
    /// Uploads `surface` (maps in `encodings`) and the flattened `scene` to
    /// `device` for passes with `targets`.
    pub fn new(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        targets: Targets,
        adapter_name: &str,
        surface: &Surface,
        encodings: &MapEncodings,
        scene: &MeshScene,
    ) -> Result<Self, GpuError> {
        let walk = WalkScene::new(scene);
        Self::from_walk(
            device,
            queue,
            targets,
            adapter_name,
            surface,
            encodings,
            &walk,
        )
    }

    /// As [`MeshRenderer::new`], from an already flattened scene.
    pub fn from_walk(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        targets: Targets,
        adapter_name: &str,
        surface: &Surface,
        encodings: &MapEncodings,
        walk: &WalkScene,
    ) -> Result<Self, GpuError> {
        let maps = GpuMaps::upload(device, queue, adapter_name, surface, encodings)?;
        Self::with_maps(device, queue, targets, maps, walk)
    }

    /// A mesh renderer over maps already on `device` (shared with every
    /// other renderer of the bundle, not uploaded again): only the mesh's
    /// buffers are created.
    pub fn with_maps(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        targets: Targets,
        maps: Arc<GpuMaps>,
        walk: &WalkScene,
    ) -> Result<Self, GpuError> {
        let adapter_name = maps.adapter_name().to_string();
        let adapter_name = adapter_name.as_str();
        let limits = device.limits();
        let n = walk.prisms.len();
        let bytes = |count: usize, each: usize| (count.max(1) * each) as u64;
        check_storage(
            format!(
                "the mesh's prism buffer ({n} prisms × {} bytes)",
                std::mem::size_of::<GpuPrism>()
            ),
            bytes(n, std::mem::size_of::<GpuPrism>()),
            &limits,
            adapter_name,
        )?;
        check_storage(
            format!(
                "the mesh's hierarchy ({} nodes × {} bytes)",
                walk.nodes.len(),
                std::mem::size_of::<GpuBvhNode>()
            ),
            bytes(walk.nodes.len(), std::mem::size_of::<GpuBvhNode>()),
            &limits,
            adapter_name,
        )?;
        check_storage(
            format!(
                "the mesh's shading frames ({n} prisms × {} bytes)",
                std::mem::size_of::<GpuPrismFrame>()
            ),
            bytes(n, std::mem::size_of::<GpuPrismFrame>()),
            &limits,
            adapter_name,
        )?;
        if walk.prisms.is_empty() || walk.nodes.is_empty() {
            return Err(GpuError::Params("the mesh has no prisms".into()));
        }
        let quad = Renderer::with_maps(device, queue, targets, maps);
        let storage = |label: &str, data: &[u8]| {
            use wgpu::util::DeviceExt;
            device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents: data,
                usage: wgpu::BufferUsages::STORAGE,
            })
        };
        let prisms = storage("mesh prisms", bytemuck::cast_slice(&walk.prisms));
        let nodes = storage("mesh hierarchy", bytemuck::cast_slice(&walk.nodes));
        let frames = storage("mesh frames", bytemuck::cast_slice(&walk.frames));
        Ok(MeshRenderer {
            device: device.clone(),
            queue: queue.clone(),
            quad,
            root: walk.root_box(),
            prisms,
            nodes,
            frames,
            prism_count: n,
            has_border: walk.has_border(),
            draw_mode: MeshDraw::Auto,
            pipelines: HashMap::new(),
            cache: PipelineCache::new(),
            slots: Vec::new(),
        })
    }

    /// Takes its pipelines from `cache` (shared with the other renderers on
    /// this device, quads' included) instead of its own.
    pub fn with_pipeline_cache(mut self, cache: Arc<PipelineCache>) -> Self {
        self.cache = cache.clone();
        self.quad = self.quad.with_pipeline_cache(cache);
        self.pipelines.clear();
        self
    }

    /// Rasterizes the following draws as `mode` says.
    pub fn with_draw(mut self, mode: MeshDraw) -> Self {
        self.draw_mode = mode;
        self
    }

    /// As [`MeshRenderer::with_draw`], in place (takes effect at the next
    /// [`MeshRenderer::prepare`]).
    pub fn set_draw(&mut self, mode: MeshDraw) {
        self.draw_mode = mode;
    }

    /// Whether a draw of `variant` with `cfg`'s camera can rasterize the
    /// prism shell: its fragments are then resolved by the depth test, so
    /// the draw must write the hit's depth into a depth attachment with an
    /// ordering test (its pipelines make no conservative-depth promise: a
    /// shell fragment's hit may lie in front of its face), have no hit
    /// buffer and no view
    /// that colours the misses inside the shell (both are per pixel, not per
    /// fragment), and see the whole padded root box in front of the near
    /// plane and before the far plane (the eye outside the shell, no face
    /// clipped away). Otherwise the draw rasterizes the root box.
    pub fn shell_allowed(&self, variant: &MeshVariant, cfg: &RenderConfig) -> bool {
        use wgpu::CompareFunction as C;
        let t = self.quad.targets();
        let ordered = matches!(
            t.depth_compare,
            C::Less | C::LessEqual | C::Greater | C::GreaterEqual
        );
        if self.draw_mode == MeshDraw::Hull
            || variant.hit_buffer
            || matches!(variant.view, Some(DebugView::Steps | DebugView::Hits))
            || !variant.shading.depth_out
            || t.depth.is_none()
            || !ordered
        {
            return false;
        }
        let Ok(m) = cfg.camera.view_proj() else {
            return false;
        };
        let (lo, hi) = self.root;
        let side = (0..3).map(|k| hi[k] - lo[k]).fold(0.0f32, f32::max);
        let pad = BOX_PAD * side.max(1e-3);
        (0..8).all(|i| {
            let p = [0, 1, 2].map(|k| {
                if (i >> k) & 1 == 1 {
                    hi[k] + pad
                } else {
                    lo[k] - pad
                }
            });
            let row = |r: usize| m[0][r] * p[0] + m[1][r] * p[1] + m[2][r] * p[2] + m[3][r];
            let (z, w) = (row(2), row(3));
            w > 0.0 && z >= 0.0 && z <= w
        })
    }

    /// The quad renderer that holds the maps (formats, adapter name).
    pub fn maps(&self) -> &Renderer {
        &self.quad
    }

    /// Number of prisms uploaded.
    pub fn prism_count(&self) -> usize {
        self.prism_count
    }

    /// The mesh variant a draw of `cfg` needs, or why there is none (as
    /// [`Renderer::variant`]: CPU-only method or view, missing map).
    pub fn variant(&self, cfg: &RenderConfig, hit_buffer: bool) -> Result<MeshVariant, GpuError> {
        Ok(MeshVariant::new(self.quad.variant(cfg, hit_buffer)?))
    }

    /// Writes the parameters of one draw into slot `slot` (created as
    /// needed), compiling the variant on first use; `hits`: a storage buffer
    /// of at least `width·height` [`GpuMeshHit`]s, or `None`.
    pub fn prepare(
        &mut self,
        slot: usize,
        cfg: &RenderConfig,
        scales: &DebugScales,
        hits: Option<&wgpu::Buffer>,
    ) -> Result<(), GpuError> {
        let variant = self.variant(cfg, hits.is_some())?;
        let mut params = MeshParams::new(self.quad.surface(), cfg, scales, self.root)?;
        params.shell[0] = self.has_border as u32;
        let geometry = if self.shell_allowed(&variant, cfg) {
            Geometry::Shell
        } else {
            Geometry::Hull
        };
        let variant = match geometry {
            Geometry::Shell => MeshVariant::new(ShaderVariant {
                shading: ShadingOptions {
                    conservative_depth: false,
                    ..variant.shading
                },
                ..*variant.as_quad()
            }),
            _ => variant,
        };
        if let std::collections::hash_map::Entry::Vacant(e) =
            self.pipelines.entry((variant, geometry))
        {
            let p = self.cache.get_geometry(
                &self.device,
                *variant.as_quad(),
                Host::Mesh,
                geometry,
                &self.quad.targets(),
            )?;
            e.insert(p);
        }
        if self.slots.len() <= slot {
            self.slots.resize_with(slot + 1, || None);
        }
        let uniforms = match self.slots[slot].take() {
            Some(s) => s.uniforms,
            None => self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("safezone mesh params slot"),
                size: std::mem::size_of::<MeshParams>() as u64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
        };
        self.queue
            .write_buffer(&uniforms, 0, bytemuck::bytes_of(&params));
        let bind_group = self.bind_group(variant, geometry, &uniforms, hits);
        self.slots[slot] = Some(MeshSlot {
            uniforms,
            variant,
            geometry,
            bind_group,
        });
        Ok(())
    }

    /// Records the draw of prepared slot `slot` into the host's pass.
    pub fn draw(&self, pass: &mut wgpu::RenderPass<'_>, slot: usize) -> Result<(), GpuError> {
        let s = self
            .slots
            .get(slot)
            .and_then(Option::as_ref)
            .ok_or_else(|| GpuError::Params(format!("mesh draw slot {slot} was never prepared")))?;
        pass.set_pipeline(&self.pipelines[&(s.variant, s.geometry)].pipeline);
        pass.set_bind_group(0, &s.bind_group, &[]);
        match s.geometry {
            Geometry::Hull => pass.draw(0..36, 0..1),
            // 8 triangles per prism (vs_shell); prisms are below 2²⁴.
            Geometry::Shell => pass.draw(0..24, 0..self.prism_count as u32),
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
        v: MeshVariant,
        geometry: Geometry,
        uniforms: &wgpu::Buffer,
        hits: Option<&wgpu::Buffer>,
    ) -> wgpu::BindGroup {
        let mut entries = Vec::new();
        for b in bindings(&v, Host::Mesh) {
            let resource = match b {
                Binding::Params => uniforms.as_entire_binding(),
                Binding::Prisms => self.prisms.as_entire_binding(),
                Binding::Nodes => self.nodes.as_entire_binding(),
                Binding::Frames => self.frames.as_entire_binding(),
                Binding::Hits => match hits {
                    Some(h) => h.as_entire_binding(),
                    None => continue,
                },
                map => wgpu::BindingResource::TextureView(
                    self.quad
                        .map_view(map)
                        .expect("variant checked against the maps"),
                ),
            };
            entries.push(wgpu::BindGroupEntry {
                binding: b.index(),
                resource,
            });
        }
        self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("safezone mesh bind group"),
            layout: &self.pipelines[&(v, geometry)].layout,
            entries: &entries,
        })
    }
}

/// Bytes of one mesh hit-buffer pixel.
pub const MESH_HIT_BYTES: u64 = std::mem::size_of::<GpuMeshHit>() as u64;
