//! Bind group layouts and render pipelines, one per [`ShaderVariant`] and
//! target formats.
//!
//! Bindings: the table in [`super::bindings`].

use super::{GpuError, ShaderVariant};

/// Depth format of the targets this crate's hosts create (an embedding host
/// passes its own to [`super::Renderer::new`]).
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

/// A compiled variant.
pub struct Pipeline {
    /// What was compiled.
    pub variant: ShaderVariant,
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
    /// Composes, compiles and links `variant` for the host's `targets`
    /// (formats, depth test, sample count; no depth attachment: the variant
    /// must not write depth).
    pub fn new(
        device: &wgpu::Device,
        variant: ShaderVariant,
        targets: &super::Targets,
    ) -> Result<Self, GpuError> {
        targets.check()?;
        let (color_format, depth_format) = (targets.color, targets.depth);
        let source = variant.source()?;
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("safezone prism"),
            source: wgpu::ShaderSource::Wgsl(source.into()),
        });
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("safezone bindings"),
            entries: &layout_entries(&variant),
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
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            primitive: wgpu::PrimitiveState {
                topology: wgpu::PrimitiveTopology::TriangleList,
                // The prism's triangles are counter-clockwise seen from
                // outside in prism axes; world_to_prism mirrors y (image
                // row 0 at the top), which makes them clockwise in world.
                front_face: wgpu::FrontFace::Cw,
                // Back faces only: exactly one fragment per covered pixel
                // (the prism is convex), and the camera may be inside it.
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
                    format: color_format,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });
        if let Some(err) = pollster::block_on(scope.pop()) {
            return Err(GpuError::Shader(format!("variant {variant:?}: {err}")));
        }
        Ok(Pipeline {
            variant,
            layout,
            pipeline,
            color_format,
            depth_format,
        })
    }
}
