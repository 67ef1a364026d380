//! The binding table of bind group 0: every resource either host shader
//! (`prism.wgsl`, `mesh.wgsl`) may declare, its number, WGSL declaration and
//! layout entry, and which variants declare it — in one place. The WGSL files
//! declare no bindings themselves: the composer appends
//! [`declarations`] of exactly the variant's bindings, the pipelines build
//! their layouts from [`layout_entries`], and the hosts fill their bind
//! groups by iterating the same list, so a binding number is written once
//! (here) and a layout cannot drift from its shader (the naga test
//! `variants_declare_exactly_the_bindings_their_layout_has` checks it).

use super::shader::ShaderVariant;
use crate::march::Method;

/// Which host shader a variant composes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Host {
    /// The quad's prism host (`prism.wgsl`).
    Prism,
    /// The mesh host (`mesh.wgsl`).
    Mesh,
}

/// A resource of bind group 0.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Binding {
    /// The draw's uniform block (`Params`, or `MeshParams` in mesh draws).
    Params,
    /// Heights (with a normal map: biased normals in RGB, height in A).
    Height,
    /// The dilation zone map (zones with skips).
    Dilation,
    /// The erosion zone map (zones with skips, when the bundle has it).
    Erosion,
    /// The per-pixel hit buffer (when a readback is asked for).
    Hits,
    /// The cone map (`cone`).
    Cone,
    /// The maximum pyramid, level k in mip level k (`maxmip`).
    MaxMip,
    /// The material map: albedo and roughness (prism host, shaded view).
    Material,
    /// The mesh's prisms in hierarchy order (mesh host).
    Prisms,
    /// The mesh's hierarchy nodes (mesh host).
    Nodes,
    /// The mesh's shading frames (mesh host, views that need normals).
    Frames,
}

impl Binding {
    /// Every binding, in number order.
    pub const ALL: [Binding; 11] = [
        Binding::Params,
        Binding::Height,
        Binding::Dilation,
        Binding::Erosion,
        Binding::Hits,
        Binding::Cone,
        Binding::MaxMip,
        Binding::Material,
        Binding::Prisms,
        Binding::Nodes,
        Binding::Frames,
    ];

    /// The binding number: the only place it is written.
    pub const fn index(self) -> u32 {
        match self {
            Binding::Params => 0,
            Binding::Height => 1,
            Binding::Dilation => 2,
            Binding::Erosion => 3,
            Binding::Hits => 4,
            Binding::Cone => 5,
            Binding::MaxMip => 6,
            Binding::Material => 7,
            Binding::Prisms => 8,
            Binding::Nodes => 9,
            Binding::Frames => 10,
        }
    }

    /// The WGSL variable declared for it in `host` (name and type; the hooks
    /// and entry points of the host files use these names).
    pub fn wgsl_var(self, host: Host) -> &'static str {
        match (self, host) {
            (Binding::Params, Host::Prism) => "var<uniform> params: Params",
            (Binding::Params, Host::Mesh) => "var<uniform> params: MeshParams",
            (Binding::Height, _) => "var height_map: texture_2d<f32>",
            (Binding::Dilation, _) => "var dilation_map: texture_2d<f32>",
            (Binding::Erosion, _) => "var erosion_map: texture_2d<f32>",
            (Binding::Hits, Host::Prism) => "var<storage, read_write> hits: array<GpuHit>",
            (Binding::Hits, Host::Mesh) => "var<storage, read_write> hits: array<SzMeshHit>",
            (Binding::Cone, _) => "var cone_map: texture_2d<f32>",
            (Binding::MaxMip, _) => "var maxmip_map: texture_2d<f32>",
            (Binding::Material, _) => "var material_map: texture_2d<f32>",
            (Binding::Prisms, _) => "var<storage, read> prisms: array<SzMeshPrism>",
            (Binding::Nodes, _) => "var<storage, read> nodes: array<SzBvhNode>",
            (Binding::Frames, _) => "var<storage, read> frames: array<SzMeshFrame>",
        }
    }

    /// Its layout entry in `host` (the uniform block's size from the Rust twin).
    pub fn layout_entry(self, host: Host) -> wgpu::BindGroupLayoutEntry {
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
        let (visibility, ty) = match self {
            Binding::Params => {
                let size = match host {
                    Host::Prism => std::mem::size_of::<super::uniforms::Params>(),
                    Host::Mesh => std::mem::size_of::<super::mesh::MeshParams>(),
                };
                (
                    wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT,
                    wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: wgpu::BufferSize::new(size as u64),
                    },
                )
            }
            Binding::Hits => (wgpu::ShaderStages::FRAGMENT, storage(false)),
            Binding::Prisms | Binding::Nodes | Binding::Frames => {
                (wgpu::ShaderStages::FRAGMENT, storage(true))
            }
            _ => (wgpu::ShaderStages::FRAGMENT, texture),
        };
        wgpu::BindGroupLayoutEntry {
            binding: self.index(),
            visibility,
            ty,
            count: None,
        }
    }
}

/// The bindings `v` declares in `host`, in number order: params and heights
/// always; the zone maps with zones' skips; the pyramid or the cone map with
/// their methods; the material map with albedo (prism host); the mesh's
/// prisms and nodes, and its frames for views that need normals (mesh host);
/// the hit buffer when asked for.
pub fn bindings(v: &ShaderVariant, host: Host) -> Vec<Binding> {
    let mesh = host == Host::Mesh;
    Binding::ALL
        .into_iter()
        .filter(|b| match b {
            Binding::Params | Binding::Height => true,
            Binding::Dilation => v.dilation,
            Binding::Erosion => v.erosion,
            Binding::Hits => v.hit_buffer,
            Binding::Cone => v.method == Method::Cone,
            Binding::MaxMip => v.method == Method::MaxMip,
            Binding::Material => !mesh && v.shading.albedo,
            Binding::Prisms | Binding::Nodes => mesh,
            Binding::Frames => mesh && v.needs_normal(),
        })
        .collect()
}

/// The WGSL declarations of `v`'s bindings in `host` (group 0), one line each.
pub fn declarations(v: &ShaderVariant, host: Host) -> String {
    let mut out = String::from(
        "// file: bindings (generated by view::gpu::bindings from the binding table)\n",
    );
    for b in bindings(v, host) {
        out.push_str(&format!(
            "@group(0) @binding({}) {};\n",
            b.index(),
            b.wgsl_var(host)
        ));
    }
    out
}

/// The layout entries of `v`'s bindings in `host`.
pub fn layout_entries(v: &ShaderVariant, host: Host) -> Vec<wgpu::BindGroupLayoutEntry> {
    bindings(v, host)
        .into_iter()
        .map(|b| b.layout_entry(host))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_distinct_and_in_table_order() {
        let idx: Vec<u32> = Binding::ALL.iter().map(|b| b.index()).collect();
        assert_eq!(idx, (0..Binding::ALL.len() as u32).collect::<Vec<_>>());
    }
}
