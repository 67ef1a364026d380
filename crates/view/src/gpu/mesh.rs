//! [`MeshRenderer`]: the embeddable GPU layer for displaced meshes
//! (`docs/meshes.md` §6), in the style of [`Renderer`]: made from the host's
//! device, queue and target formats; [`MeshRenderer::prepare`] writes one
//! draw's parameters into a slot, [`MeshRenderer::draw`] records it into the
//! host's pass (36 vertices: the padded root box of the prism hierarchy,
//! back faces; every fragment walks its pixel's ray, `shaders/mesh.wgsl`,
//! whose CPU twin is [`crate::mesh::walk`]).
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
use super::renderer::{Renderer, Targets};
use super::textures::MapEncodings;
use super::uniforms::{SzCamera, SzDebugScales, SzLight, SzMarchParams, SzSurface};
use super::GpuError;
use crate::mesh::walk::{GpuBvhNode, GpuMeshHit, GpuPrism, GpuPrismFrame, WalkScene};
use crate::mesh::MeshScene;
use crate::render::{DebugScales, RenderConfig};
use crate::Surface;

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
        })
    }
}

/// The bind group layout entries of a mesh variant (the binding table,
/// [`super::bindings`]).
pub fn layout_entries(v: &MeshVariant) -> Vec<wgpu::BindGroupLayoutEntry> {
    super::bindings::layout_entries(v, Host::Mesh)
}

/// A compiled mesh variant.
struct MeshPipeline {
    layout: wgpu::BindGroupLayout,
    pipeline: wgpu::RenderPipeline,
}

impl MeshPipeline {
    fn new(
        device: &wgpu::Device,
        variant: MeshVariant,
        targets: Targets,
    ) -> Result<MeshPipeline, GpuError> {
        targets.check()?;
        let source = variant.source()?;
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("safezone mesh"),
            source: wgpu::ShaderSource::Wgsl(source.into()),
        });
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("safezone mesh bindings"),
            entries: &layout_entries(&variant),
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("safezone mesh layout"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("safezone mesh"),
            layout: Some(&pipeline_layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            primitive: wgpu::PrimitiveState {
                topology: wgpu::PrimitiveTopology::TriangleList,
                // The box's triangles are counter-clockwise seen from outside
                // in world axes (no mirror, unlike the quad's prism space).
                front_face: wgpu::FrontFace::Ccw,
                // Back faces only: one fragment per covered pixel (the box is
                // convex), and the eye may be inside it.
                cull_mode: Some(wgpu::Face::Front),
                ..Default::default()
            },
            depth_stencil: targets.depth_stencil(),
            multisample: targets.multisample(),
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some("fs_main"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format: targets.color,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });
        if let Some(err) = pollster::block_on(scope.pop()) {
            return Err(GpuError::Shader(format!("mesh variant {variant:?}: {err}")));
        }
        Ok(MeshPipeline { layout, pipeline })
    }
}

struct MeshSlot {
    uniforms: wgpu::Buffer,
    variant: MeshVariant,
    bind_group: wgpu::BindGroup,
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
    pipelines: HashMap<MeshVariant, MeshPipeline>,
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
        let quad = Renderer::new(device, queue, targets, adapter_name, surface, encodings)?;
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
            pipelines: HashMap::new(),
            slots: Vec::new(),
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
        let params = MeshParams::new(self.quad.surface(), cfg, scales, self.root)?;
        if !self.pipelines.contains_key(&variant) {
            let p = MeshPipeline::new(&self.device, variant, self.quad.targets())?;
            self.pipelines.insert(variant, p);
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
        let bind_group = self.bind_group(variant, &uniforms, hits);
        self.slots[slot] = Some(MeshSlot {
            uniforms,
            variant,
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
        pass.set_pipeline(&self.pipelines[&s.variant].pipeline);
        pass.set_bind_group(0, &s.bind_group, &[]);
        pass.draw(0..36, 0..1);
        Ok(())
    }

    fn bind_group(
        &self,
        v: MeshVariant,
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
            layout: &self.pipelines[&v].layout,
            entries: &entries,
        })
    }
}

/// Bytes of one mesh hit-buffer pixel.
pub const MESH_HIT_BYTES: u64 = std::mem::size_of::<GpuMeshHit>() as u64;
