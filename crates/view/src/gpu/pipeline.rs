//! Bind group layouts and render pipelines, one per [`ShaderVariant`] and
//! target formats.
//!
//! Bindings (group 0), each present only when the variant uses it:
//! 0 `params` (uniform, one buffer per draw slot), 1 height(-normal) map,
//! 2 dilation map (zones with skips), 3 erosion map (zones with skips, bundle
//! has erosion), 4 hit buffer (storage, when a hit readback is asked for),
//! 6 maximum pyramid (`maxmip` only; one texture, level k in mip level k).
//! 5 cone map (method cone).
//! 7 material map (albedo and roughness, `Rgba32Float`, when the scene has one).

use super::{GpuError, ShaderVariant};

/// Depth format of the targets this crate's hosts create (an embedding host
/// passes its own to [`super::Renderer::new`]).
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

/// Binding of the maximum pyramid (`maxmip` variants only).
pub const MAXMIP_BINDING: u32 = 6;
/// Binding of the material map (albedo and roughness; `ALBEDO` variants only).
pub const MATERIAL_BINDING: u32 = 7;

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

/// The bind group layout entries of `v`.
pub fn layout_entries(v: &ShaderVariant) -> Vec<wgpu::BindGroupLayoutEntry> {
    let mut e = vec![
        wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: wgpu::BufferSize::new(
                    std::mem::size_of::<super::uniforms::Params>() as u64,
                ),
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
    if v.method == crate::march::Method::MaxMip {
        e.push(texture_entry(MAXMIP_BINDING));
    }
    if v.method == crate::march::Method::Cone {
        e.push(texture_entry(5));
    }
    if v.shading.albedo {
        e.push(texture_entry(MATERIAL_BINDING));
    }
    if v.hit_buffer {
        e.push(wgpu::BindGroupLayoutEntry {
            binding: 4,
            visibility: wgpu::ShaderStages::FRAGMENT,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Storage { read_only: false },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        });
    }
    e
}

impl Pipeline {
    /// Composes, compiles and links `variant` for targets of `color_format`
    /// and `depth_format` (depth test `Less`, depth written; `None`: no depth
    /// attachment, and the variant must not write depth).
    pub fn new(
        device: &wgpu::Device,
        variant: ShaderVariant,
        color_format: wgpu::TextureFormat,
        depth_format: Option<wgpu::TextureFormat>,
    ) -> Result<Self, GpuError> {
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
            depth_stencil: depth_format.map(|format| wgpu::DepthStencilState {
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
