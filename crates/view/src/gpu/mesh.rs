//! Mesh draws of the [`Renderer`]: the same renderer over a base mesh
//! (`docs/meshes.md` §6) — [`Renderer::mesh`], [`Renderer::with_mesh`]
//! (maps shared with the bundle's other renderers). [`Renderer::prepare`]
//! writes one draw's parameters into a slot, [`Renderer::draw`] records it
//! into the host's pass: the prisms' faces (the shell draw: each fragment
//! walks its pixel's ray from the prism whose face it is, the depth test
//! keeps the nearest hit) where [`Renderer::shell_allowed`], else the
//! padded root box of the prism hierarchy (the box draw: one fragment per
//! pixel that searches the hierarchy) — `shaders/mesh.wgsl`, whose CPU twin
//! is [`crate::mesh::walk`].
//!
//! The maps are the bundle's [`GpuMaps`] (the same encodings and textures as
//! the quad); the mesh adds three read-only storage buffers — prisms,
//! hierarchy nodes, shading frames — each checked against the device's
//! storage-buffer limits (an over-large mesh is
//! [`GpuError::BufferTooLarge`], not a panic). Mesh variants compose the
//! library with the mesh host instead of the prism host
//! ([`ShaderVariant::for_mesh`] clears what mesh draws do not have): mesh code and buffers exist only in
//! mesh draws.
//!
//! Not in mesh draws (as on the CPU mesh path): shadow rays and the material
//! map (shaded view only; both are defined in the quad's prism space).

use bytemuck::{Pod, Zeroable};

use super::bindings::Host;
use super::renderer::{GpuMaps, Renderer, Targets};
use super::textures::MapEncodings;
use super::uniforms::{SzCamera, SzDebugScales, SzLight, SzMarchParams, SzSurface};
use super::GpuError;
use crate::mesh::walk::{GpuBvhNode, GpuMeshHit, GpuPrism, GpuPrismFrame, WalkScene};
use crate::mesh::MeshScene;
use crate::render::{DebugScales, DebugView, RenderConfig};
use crate::wgsl::ShaderVariant;
use crate::Surface;
use std::sync::Arc;

/// The rasterized box is the root box grown by this fraction of its largest
/// side on every side, so that pixels whose centre ray grazes the shell are
/// not lost to the rasterizer's edge rule; the walk decides.
pub const BOX_PAD: f32 = 1.0e-3;

pub use crate::wgsl::{mesh_constants, MESH_HOST};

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
pub fn layout_entries(v: &ShaderVariant) -> Vec<wgpu::BindGroupLayoutEntry> {
    super::bindings::layout_entries(v, Host::Mesh)
}

/// How a mesh [`Renderer`] rasterizes its draws (`docs/meshes.md` §6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum MeshDraw {
    /// The prism shell ([`super::pipeline::Geometry::Shell`]) wherever its fragments can be
    /// resolved by the depth test — [`Renderer::shell_allowed`] — else
    /// the root box.
    #[default]
    Auto,
    /// Always the root box ([`super::pipeline::Geometry::Hull`]): one fragment per pixel that
    /// searches the hierarchy (the first round's path; the referee of the
    /// shell draws in tests).
    Hull,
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

/// A base mesh's buffers on the device (read-only storage): prisms in
/// hierarchy order, hierarchy nodes, shading frames.
pub(crate) struct MeshBuffers {
    pub(crate) root: ([f32; 3], [f32; 3]),
    pub(crate) prisms: wgpu::Buffer,
    pub(crate) nodes: wgpu::Buffer,
    pub(crate) frames: wgpu::Buffer,
    pub(crate) prism_count: usize,
    pub(crate) has_border: bool,
}

impl MeshBuffers {
    fn upload(
        device: &wgpu::Device,
        adapter_name: &str,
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
        let storage = |label: &str, data: &[u8]| {
            use wgpu::util::DeviceExt;
            device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents: data,
                usage: wgpu::BufferUsages::STORAGE,
            })
        };
        Ok(MeshBuffers {
            root: walk.root_box(),
            prisms: storage("mesh prisms", bytemuck::cast_slice(&walk.prisms)),
            nodes: storage("mesh hierarchy", bytemuck::cast_slice(&walk.nodes)),
            frames: storage("mesh frames", bytemuck::cast_slice(&walk.frames)),
            prism_count: n,
            has_border: walk.has_border(),
        })
    }
}

/// Mesh draws: the same [`Renderer`] over a base mesh (`docs/meshes.md` §6).
impl Renderer {
    /// Uploads `surface` (maps in `encodings`) and the flattened `scene` to
    /// `device` for passes with `targets`: a renderer of the displaced mesh.
    pub fn mesh(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        targets: Targets,
        adapter_name: &str,
        surface: &Surface,
        encodings: &MapEncodings,
        scene: &MeshScene,
    ) -> Result<Self, GpuError> {
        let walk = WalkScene::new(scene);
        Self::mesh_from_walk(
            device,
            queue,
            targets,
            adapter_name,
            surface,
            encodings,
            &walk,
        )
    }

    /// As [`Renderer::mesh`], from an already flattened scene.
    pub fn mesh_from_walk(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        targets: Targets,
        adapter_name: &str,
        surface: &Surface,
        encodings: &MapEncodings,
        walk: &WalkScene,
    ) -> Result<Self, GpuError> {
        let maps = GpuMaps::upload(device, queue, adapter_name, surface, encodings)?;
        Self::with_mesh(device, queue, targets, maps, walk)
    }

    /// A mesh renderer over maps already on `device` (shared with every
    /// other renderer of the bundle, quads' included; not uploaded again):
    /// only the mesh's buffers are created, each checked against the
    /// device's storage-buffer limits (an over-large mesh is
    /// [`GpuError::BufferTooLarge`]).
    pub fn with_mesh(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        targets: Targets,
        maps: Arc<GpuMaps>,
        walk: &WalkScene,
    ) -> Result<Self, GpuError> {
        let mesh = MeshBuffers::upload(device, maps.adapter_name(), walk)?;
        let mut r = Renderer::with_maps(device, queue, targets, maps);
        r.mesh = Some(mesh);
        Ok(r)
    }

    /// Whether this renderer draws a mesh (else the quad).
    pub fn is_mesh(&self) -> bool {
        self.mesh.is_some()
    }

    /// Number of prisms uploaded (0: the quad).
    pub fn prism_count(&self) -> usize {
        self.mesh.as_ref().map_or(0, |m| m.prism_count)
    }

    /// Rasterizes the following mesh draws as `mode` says.
    pub fn with_draw(mut self, mode: MeshDraw) -> Self {
        self.draw_mode = mode;
        self
    }

    /// As [`Renderer::with_draw`], in place (takes effect at the next
    /// [`Renderer::prepare`]).
    pub fn set_draw(&mut self, mode: MeshDraw) {
        self.draw_mode = mode;
    }

    /// Whether a mesh draw of `variant` with `cfg`'s camera can rasterize
    /// the prism shell (never for the quad): its fragments are then resolved by the depth test, so
    /// the draw must write the hit's depth into a depth attachment with an
    /// ordering test (its pipelines make no conservative-depth promise: a
    /// shell fragment's hit may lie in front of its face), have no hit
    /// buffer and no view
    /// that colours the misses inside the shell (both are per pixel, not per
    /// fragment), and see the whole padded root box in front of the near
    /// plane and before the far plane (the eye outside the shell, no face
    /// clipped away). Otherwise the draw rasterizes the root box.
    pub fn shell_allowed(&self, variant: &ShaderVariant, cfg: &RenderConfig) -> bool {
        use wgpu::CompareFunction as C;
        let Some(mesh) = &self.mesh else {
            return false;
        };
        let t = self.targets();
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
        let (lo, hi) = mesh.root;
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
}

/// Bytes of one mesh hit-buffer pixel.
pub const MESH_HIT_BYTES: u64 = std::mem::size_of::<GpuMeshHit>() as u64;
