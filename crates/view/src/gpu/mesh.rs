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

use super::renderer::{Renderer, Targets};
use super::shader::{compose_library, f32_literal, push_file, KNOWN_DEFINES};
use super::textures::MapEncodings;
use super::uniforms::{SzCamera, SzDebugScales, SzLight, SzMarchParams, SzSurface};
use super::{GpuError, ShaderVariant, ShadingOptions};
use crate::march::Method;
use crate::mesh::walk::{
    GpuBvhNode, GpuMeshHit, GpuPrism, GpuPrismFrame, WalkScene, BVH_STACK, FACE_BASE, FACE_EPS,
    FACE_LID, FACE_SIDE, HIT_FLAG_WALL, MAX_WALK_SEGMENTS, NO_NEIGHBOUR, SAME_POINT,
};
use crate::mesh::MeshScene;
use crate::render::{DebugScales, DebugView, RenderConfig};
use crate::shade::Shadows;
use crate::Surface;

/// The mesh host shader.
pub const MESH_HOST: (&str, &str) = ("mesh.wgsl", include_str!("../../../../shaders/mesh.wgsl"));

/// Binding of the prism buffer.
pub const PRISMS_BINDING: u32 = 8;
/// Binding of the hierarchy nodes.
pub const NODES_BINDING: u32 = 9;
/// Binding of the shading frames (shaded and normal views only).
pub const FRAMES_BINDING: u32 = 10;
/// Binding of the mesh hit buffer.
pub const MESH_HITS_BINDING: u32 = 4;

/// The rasterized box is the root box grown by this fraction of its largest
/// side on every side, so that pixels whose centre ray grazes the shell are
/// not lost to the rasterizer's edge rule; the walk decides.
pub const BOX_PAD: f32 = 1.0e-3;

/// Everything that selects compiled code and declared bindings of a mesh draw.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct MeshVariant {
    /// The marcher (one of [`Method::MARCHERS`]).
    pub method: Method,
    /// The dilation map is bound (zones with skips).
    pub dilation: bool,
    /// The erosion map is bound.
    pub erosion: bool,
    /// The height texture carries a normal map.
    pub normal_map: bool,
    /// `wrap` border (else `clamp`).
    pub wrap: bool,
    /// The view (`None`: shaded; not `error`).
    pub view: Option<DebugView>,
    /// The mesh hit buffer is bound and written.
    pub hit_buffer: bool,
    /// The hit's depth is written (`frag_depth`).
    pub depth_out: bool,
    /// With `depth_out`: `@early_depth_test(less_equal)`.
    pub conservative_depth: bool,
}

impl MeshVariant {
    /// The quad variant with the same defines (shadows and material off).
    fn as_quad(&self) -> ShaderVariant {
        ShaderVariant {
            method: self.method,
            dilation: self.dilation,
            erosion: self.erosion,
            normal_map: self.normal_map,
            wrap: self.wrap,
            view: self.view,
            hit_buffer: self.hit_buffer,
            shading: ShadingOptions {
                depth_out: self.depth_out,
                conservative_depth: self.depth_out && self.conservative_depth,
                shadows: Shadows::Off,
                albedo: false,
                roughness_map: false,
                lod: false,
            },
        }
    }

    /// The preprocessor defines (`Err` for `exact` and the `error` view).
    pub fn defines(&self) -> Result<Vec<&'static str>, GpuError> {
        self.as_quad().defines()
    }

    /// Whether the shading frames are bound (views that need the normal).
    pub fn needs_frames(&self) -> bool {
        matches!(self.view, None | Some(DebugView::Normal))
    }

    /// The composed WGSL: the library, the walk's constants, the mesh host.
    pub fn source(&self) -> Result<String, GpuError> {
        let defines = self.defines()?;
        debug_assert!(defines.iter().all(|d| KNOWN_DEFINES.contains(d)));
        let mut out = compose_library(self.method, &defines)?;
        out.push_str(&mesh_constants());
        push_file(&mut out, MESH_HOST.0, MESH_HOST.1, &defines)?;
        Ok(out)
    }

    /// The variants the naga test validates: every method and zone-map
    /// option, every view, with and without the hit buffer, normal map and
    /// wrap border together or not, depth written; plus, per method, no
    /// depth output and conservative depth.
    pub fn all() -> Vec<MeshVariant> {
        let mut v = Vec::new();
        for method in Method::MARCHERS {
            let zone_opts: &[(bool, bool)] = if method == Method::Zones {
                &[(false, false), (true, false), (true, true)]
            } else {
                &[(false, false)]
            };
            for &(dilation, erosion) in zone_opts {
                for nw in [false, true] {
                    for view in super::shader::GPU_VIEWS {
                        for hit_buffer in [false, true] {
                            v.push(MeshVariant {
                                method,
                                dilation,
                                erosion,
                                normal_map: nw,
                                wrap: nw,
                                view,
                                hit_buffer,
                                depth_out: true,
                                conservative_depth: false,
                            });
                        }
                    }
                }
            }
            let base = MeshVariant {
                method,
                dilation: false,
                erosion: false,
                normal_map: false,
                wrap: false,
                view: None,
                hit_buffer: false,
                depth_out: false,
                conservative_depth: false,
            };
            v.push(base);
            v.push(MeshVariant {
                depth_out: true,
                conservative_depth: true,
                ..base
            });
        }
        v
    }
}

/// The walk's constants as WGSL declarations (from the Rust values of
/// [`crate::mesh::walk`]).
pub fn mesh_constants() -> String {
    let u = |v: u32| format!("{v}u");
    let c = [
        ("SZ_MAX_WALK_SEGMENTS", "u32", u(MAX_WALK_SEGMENTS)),
        ("SZ_BVH_STACK", "u32", u(BVH_STACK)),
        ("SZ_FACE_EPS", "f32", f32_literal(FACE_EPS)),
        ("SZ_SAME_POINT", "f32", f32_literal(SAME_POINT)),
        ("SZ_NO_NEIGHBOUR", "u32", u(NO_NEIGHBOUR)),
        ("SZ_HIT_FLAG_WALL", "u32", u(HIT_FLAG_WALL)),
        ("SZ_FACE_BASE", "u32", u(FACE_BASE)),
        ("SZ_FACE_LID", "u32", u(FACE_LID)),
        ("SZ_FACE_SIDE", "u32", u(FACE_SIDE)),
    ];
    let mut out = String::from("// file: mesh constants (generated from view::mesh::walk)\n");
    for (name, ty, lit) in c {
        out.push_str(&format!("const {name}: {ty} = {lit};\n"));
    }
    out
}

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
            camera: SzCamera {
                inv_view_proj: c.inv_view_proj,
                prism_scale: [1.0; 4],
                viewport: [c.width as f32, c.height as f32],
                _pad: [0.0; 2],
            },
            surface: *surface,
            march: SzMarchParams::of(&cfg.params),
            light: SzLight::of(&cfg.light),
            scales: SzDebugScales::of(scales),
            box_lo: [lo[0] - pad, lo[1] - pad, lo[2] - pad, 1.0],
            box_hi: [hi[0] + pad, hi[1] + pad, hi[2] + pad, 1.0],
        })
    }
}

fn texture_entry(binding: u32) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::FRAGMENT,
        ty: wgpu::BindingType::Texture {
            sample_type: wgpu::TextureSampleType::Float { filterable: false },
            view_dimension: wgpu::TextureViewDimension::D2,
            multisampled: false,
        },
        count: None,
    }
}

fn storage_entry(binding: u32, read_only: bool) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::FRAGMENT,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

/// The bind group layout entries of a mesh variant (module docs of `mesh.wgsl`).
pub fn layout_entries(v: &MeshVariant) -> Vec<wgpu::BindGroupLayoutEntry> {
    let mut e = vec![
        wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: wgpu::BufferSize::new(std::mem::size_of::<MeshParams>() as u64),
            },
            count: None,
        },
        texture_entry(1),
    ];
    if v.dilation {
        e.push(texture_entry(2));
    }
    if v.erosion {
        e.push(texture_entry(3));
    }
    if v.method == Method::Cone {
        e.push(texture_entry(5));
    }
    if v.method == Method::MaxMip {
        e.push(texture_entry(6));
    }
    e.push(storage_entry(PRISMS_BINDING, true));
    e.push(storage_entry(NODES_BINDING, true));
    if v.needs_frames() {
        e.push(storage_entry(FRAMES_BINDING, true));
    }
    if v.hit_buffer {
        e.push(storage_entry(MESH_HITS_BINDING, false));
    }
    e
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
            depth_stencil: targets.depth.map(|format| wgpu::DepthStencilState {
                format,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: Default::default(),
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
        let q = self.quad.variant(cfg, hit_buffer)?;
        Ok(MeshVariant {
            method: q.method,
            dilation: q.dilation,
            erosion: q.erosion,
            normal_map: q.normal_map,
            wrap: q.wrap,
            view: q.view,
            hit_buffer,
            depth_out: q.shading.depth_out,
            conservative_depth: q.shading.conservative_depth,
        })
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
        let view = |b: u32| {
            wgpu::BindingResource::TextureView(
                self.quad
                    .map_view(b)
                    .expect("variant checked against the maps"),
            )
        };
        let mut entries = vec![
            wgpu::BindGroupEntry {
                binding: 0,
                resource: uniforms.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: view(1),
            },
        ];
        for (on, b) in [
            (v.dilation, 2),
            (v.erosion, 3),
            (v.method == Method::Cone, 5),
            (v.method == Method::MaxMip, 6),
        ] {
            if on {
                entries.push(wgpu::BindGroupEntry {
                    binding: b,
                    resource: view(b),
                });
            }
        }
        entries.push(wgpu::BindGroupEntry {
            binding: PRISMS_BINDING,
            resource: self.prisms.as_entire_binding(),
        });
        entries.push(wgpu::BindGroupEntry {
            binding: NODES_BINDING,
            resource: self.nodes.as_entire_binding(),
        });
        if v.needs_frames() {
            entries.push(wgpu::BindGroupEntry {
                binding: FRAMES_BINDING,
                resource: self.frames.as_entire_binding(),
            });
        }
        if let (true, Some(b)) = (v.hit_buffer, hits) {
            entries.push(wgpu::BindGroupEntry {
                binding: MESH_HITS_BINDING,
                resource: b.as_entire_binding(),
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
