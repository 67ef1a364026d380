//! Bind group layouts and render pipelines, one per host ([`Host`]: the
//! quad's prism, a mesh), [`ShaderVariant`] and [`super::Targets`], and the
//! cache that shares them between every renderer on one device
//! ([`PipelineCache`]).
//!
//! Bindings: the table in [`super::bindings`].

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use super::bindings::Host;
use super::{GpuError, ShaderVariant};

/// Depth format of the targets this crate's hosts create (an embedding host
/// passes its own to [`super::Renderer::new`]).
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

/// What a pipeline rasterizes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[non_exhaustive]
pub enum Geometry {
    /// A convex hull around everything the draw may hit — the quad's prism,
    /// a mesh's padded root box — back faces only (`vs_main`): one fragment
    /// per covered pixel, the eye may be inside.
    #[default]
    Hull,
    /// A mesh's prism faces (`vs_shell`, instanced per prism), front faces
    /// only: every fragment starts its walk in the prism whose face it is
    /// (`docs/meshes.md` §6, "Shell draws").
    Shell,
}

/// A compiled variant.
pub struct Pipeline {
    /// What was compiled.
    pub variant: ShaderVariant,
    /// For which host shader.
    pub host: Host,
    /// What it rasterizes.
    pub geometry: Geometry,
    /// Its bind group layout.
    pub layout: wgpu::BindGroupLayout,
    /// The pipeline.
    pub pipeline: wgpu::RenderPipeline,
    /// The colour target format it was built for.
    pub color_format: wgpu::TextureFormat,
    /// The depth target format it was built for (`None`: no depth attachment).
    pub depth_format: Option<wgpu::TextureFormat>,
}

/// The bind group layout entries of `v` (the binding table, [`super::bindings`]).
pub fn layout_entries(v: &ShaderVariant) -> Vec<wgpu::BindGroupLayoutEntry> {
    super::bindings::layout_entries(v, super::bindings::Host::Prism)
}

impl Pipeline {
    /// Composes, compiles and links `variant` of `host` for the host's
    /// `targets` (formats, depth test, sample count; no depth attachment:
    /// the variant must not write depth).
    pub fn new(
        device: &wgpu::Device,
        variant: ShaderVariant,
        host: Host,
        targets: &super::Targets,
    ) -> Result<Self, GpuError> {
        Self::with_geometry(device, variant, host, Geometry::Hull, targets)
    }

    /// As [`Pipeline::new`], rasterizing `geometry` (a [`Geometry::Shell`]
    /// needs the mesh host).
    pub fn with_geometry(
        device: &wgpu::Device,
        variant: ShaderVariant,
        host: Host,
        geometry: Geometry,
        targets: &super::Targets,
    ) -> Result<Self, GpuError> {
        targets.check()?;
        if geometry == Geometry::Shell && host != Host::Mesh {
            return Err(GpuError::Params(
                "shell draws rasterize a mesh's prisms; the quad's host has none".into(),
            ));
        }
        let (color_format, depth_format) = (targets.color, targets.depth);
        let source = crate::wgsl::compose(&variant, host)?;
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("safezone prism"),
            source: wgpu::ShaderSource::Wgsl(source.into()),
        });
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("safezone bindings"),
            entries: &super::bindings::layout_entries(&variant, host),
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("safezone layout"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("safezone prism"),
            layout: Some(&pipeline_layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some(match geometry {
                    Geometry::Hull => "vs_main",
                    Geometry::Shell => "vs_shell",
                }),
                compilation_options: Default::default(),
                buffers: &[],
            },
            primitive: wgpu::PrimitiveState {
                topology: wgpu::PrimitiveTopology::TriangleList,
                // The prism's triangles are counter-clockwise seen from
                // outside in prism axes; world_to_prism mirrors y (image
                // row 0 at the top), which makes them clockwise in world.
                // The mesh's box is counter-clockwise seen from outside in
                // world axes (no mirror).
                front_face: match host {
                    Host::Prism => wgpu::FrontFace::Cw,
                    Host::Mesh => wgpu::FrontFace::Ccw,
                },
                // Hull: back faces only, exactly one fragment per covered
                // pixel (the prism and the box are convex), and the camera
                // may be inside. Shell: front faces, the entries into the
                // shell (the prisms' faces are wound counter-clockwise seen
                // from outside).
                cull_mode: Some(match geometry {
                    Geometry::Hull => wgpu::Face::Front,
                    Geometry::Shell => wgpu::Face::Back,
                }),
                ..Default::default()
            },
            depth_stencil: targets.depth_stencil(),
            multisample: targets.multisample(),
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some("fs_main"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format: color_format,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });
        if let Some(err) = pollster::block_on(scope.pop()) {
            return Err(GpuError::Shader(format!(
                "{host:?} variant {variant:?}: {err}"
            )));
        }
        Ok(Pipeline {
            variant,
            host,
            geometry,
            layout,
            pipeline,
            color_format,
            depth_format,
        })
    }
}

/// What a pipeline is compiled for: host, geometry, variant, targets.
type PipelineKey = (Host, Geometry, ShaderVariant, super::Targets);

/// The pipelines of one device, shared by every renderer on it that is given
/// the cache ([`super::Renderer::with_pipeline_cache`],
/// [`super::Renderer::with_mesh`]): a variant is compiled
/// once per device, host and targets, however many bundles, tiles and meshes
/// draw it. A renderer without one gets its own.
#[derive(Default)]
pub struct PipelineCache {
    pipelines: Mutex<HashMap<PipelineKey, Arc<Pipeline>>>,
}

impl PipelineCache {
    /// An empty cache.
    pub fn new() -> Arc<PipelineCache> {
        Arc::new(PipelineCache::default())
    }

    /// The pipeline of `variant` for `host` and `targets`, compiled on first
    /// use (by whichever renderer asks first).
    pub fn get(
        &self,
        device: &wgpu::Device,
        variant: ShaderVariant,
        host: Host,
        targets: &super::Targets,
    ) -> Result<Arc<Pipeline>, GpuError> {
        self.get_geometry(device, variant, host, Geometry::Hull, targets)
    }

    /// As [`PipelineCache::get`], rasterizing `geometry`.
    pub fn get_geometry(
        &self,
        device: &wgpu::Device,
        variant: ShaderVariant,
        host: Host,
        geometry: Geometry,
        targets: &super::Targets,
    ) -> Result<Arc<Pipeline>, GpuError> {
        let key = (host, geometry, variant, *targets);
        if let Some(p) = self.lock().get(&key) {
            return Ok(p.clone());
        }
        // Compiled outside the lock (another renderer may compile another
        // variant meanwhile; a race on the same one compiles it twice and
        // keeps the first).
        let p = Arc::new(Pipeline::with_geometry(
            device, variant, host, geometry, targets,
        )?);
        Ok(self.lock().entry(key).or_insert(p).clone())
    }

    /// Pipelines compiled so far.
    pub fn len(&self) -> usize {
        self.lock().len()
    }

    /// Whether none is compiled yet.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, HashMap<PipelineKey, Arc<Pipeline>>> {
        // A panic while holding the lock leaves the map consistent (inserts
        // are single calls): recover it.
        self.pipelines.lock().unwrap_or_else(|e| e.into_inner())
    }
}
