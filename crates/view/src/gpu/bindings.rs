//! The GPU side of the binding table ([`crate::wgsl::bindings`], where every
//! binding's number, WGSL declaration and condition is written once): its
//! layout entries. The pipelines build their layouts from
//! [`layout_entries`], and the hosts fill their bind groups by iterating the
//! same list, so a layout cannot drift from its shader (the naga test
//! `variants_declare_exactly_the_bindings_their_layout_has` checks it).

pub use crate::wgsl::bindings::{bindings, declarations, Binding, Host, Part};
use crate::wgsl::{ParamsBuffer, ShaderVariant};

/// The layout entry of `b` in `host` (the uniform block's size from the Rust
/// twin).
pub fn layout_entry(b: Binding, host: Host, params: ParamsBuffer) -> wgpu::BindGroupLayoutEntry {
    let texture = wgpu::BindingType::Texture {
        sample_type: wgpu::TextureSampleType::Float { filterable: false },
        view_dimension: wgpu::TextureViewDimension::D2,
        multisampled: false,
    };
    let storage = |read_only| wgpu::BindingType::Buffer {
        ty: wgpu::BufferBindingType::Storage { read_only },
        has_dynamic_offset: false,
        min_binding_size: None,
    };
    let (visibility, ty) = match b {
        Binding::Params => {
            let size = match host {
                Host::Prism => std::mem::size_of::<super::uniforms::Params>(),
                Host::Mesh => std::mem::size_of::<super::mesh::MeshParams>(),
            };
            (
                wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT,
                wgpu::BindingType::Buffer {
                    ty: match params {
                        ParamsBuffer::Uniform => wgpu::BufferBindingType::Uniform,
                        ParamsBuffer::Storage => {
                            wgpu::BufferBindingType::Storage { read_only: true }
                        }
                    },
                    has_dynamic_offset: false,
                    min_binding_size: wgpu::BufferSize::new(size as u64),
                },
            )
        }
        Binding::Hits => (wgpu::ShaderStages::FRAGMENT, storage(false)),
        // Read by the shell draw's vertex stage too (the prisms' faces).
        Binding::Prisms => (
            wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT,
            storage(true),
        ),
        b if b.is_texture() => (wgpu::ShaderStages::FRAGMENT, texture),
        _ => (wgpu::ShaderStages::FRAGMENT, storage(true)),
    };
    wgpu::BindGroupLayoutEntry {
        binding: b.index(),
        visibility,
        ty,
        count: None,
    }
}

/// The layout entries of `v`'s bindings in `host`.
pub fn layout_entries(v: &ShaderVariant, host: Host) -> Vec<wgpu::BindGroupLayoutEntry> {
    bindings(v, host)
        .into_iter()
        .map(|b| layout_entry(b, host, v.shading.params))
        .collect()
}
