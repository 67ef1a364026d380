//! The binding table of bind group 0: every resource either host shader
//! (`prism.wgsl`, `mesh.wgsl`) may declare, its number, WGSL declaration and
//! which variants declare it — in one place. The WGSL files declare no
//! bindings themselves: the composer puts the texture bindings
//! ([`Part::Hooks`]) into the generated `safezone::hooks` module and the
//! host's buffers ([`Part::Host`]) after the host; the GPU layer builds its
//! layouts and bind groups from the same list (`gpu::bindings`), so a binding
//! number is written once (here) and a layout cannot drift from its shader
//! (the naga test `variants_declare_exactly_the_bindings_their_layout_has`
//! checks it).

use super::{ParamsBuffer, ShaderVariant};
use crate::march::{Method, RuntimeMap};

/// Which host shader a variant composes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Host {
    /// The quad's prism host (`prism.wgsl`).
    Prism,
    /// The mesh host (`mesh.wgsl`).
    Mesh,
}

/// Where a binding is declared.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Part {
    /// In `safezone::hooks` (the maps the hooks read; an engine's own hooks
    /// module declares its own).
    Hooks,
    /// After the host (its uniform block and buffers).
    Host,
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

    /// The texture binding that reads a runtime map (the one place a map
    /// kind meets its binding).
    pub const fn of_map(map: RuntimeMap) -> Binding {
        match map {
            RuntimeMap::Dilation => Binding::Dilation,
            RuntimeMap::Erosion => Binding::Erosion,
            RuntimeMap::MaxMip => Binding::MaxMip,
            RuntimeMap::Cone => Binding::Cone,
        }
    }

    /// Where it is declared: the maps with the hooks, the rest with the host.
    pub const fn part(self) -> Part {
        match self {
            Binding::Height
            | Binding::Dilation
            | Binding::Erosion
            | Binding::Cone
            | Binding::MaxMip
            | Binding::Material => Part::Hooks,
            Binding::Params
            | Binding::Hits
            | Binding::Prisms
            | Binding::Nodes
            | Binding::Frames => Part::Host,
        }
    }

    /// Whether it is a texture (else a buffer).
    pub const fn is_texture(self) -> bool {
        matches!(self.part(), Part::Hooks)
    }

    /// The WGSL variable declared for it in `host` (name and type; the hooks
    /// and entry points of the host files use these names).
    pub fn wgsl_var(self, host: Host, params: ParamsBuffer) -> &'static str {
        match (self, host) {
            (Binding::Params, Host::Prism) => match params {
                ParamsBuffer::Uniform => "var<uniform> params: Params",
                ParamsBuffer::Storage => "var<storage, read> params: Params",
            },
            (Binding::Params, Host::Mesh) => match params {
                ParamsBuffer::Uniform => "var<uniform> params: MeshParams",
                ParamsBuffer::Storage => "var<storage, read> params: MeshParams",
            },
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
}

/// The bindings `v` declares in `host`, in number order: params and heights
/// always; the zone maps with zones' skips; the pyramid or the cone map with
/// their methods; `combined`'s dilation and cone maps where the bundle has
/// them (the renderer sets `dilation` and `cone` from
/// [`Method::needs`]' optional maps); the material map with albedo (prism host); the mesh's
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
            Binding::Cone => v.method == Method::Cone || v.cone,
            Binding::MaxMip => v.method == Method::MaxMip,
            Binding::Material => !mesh && v.shading.albedo,
            Binding::Prisms | Binding::Nodes => mesh,
            Binding::Frames => mesh && v.needs_normal(),
        })
        .collect()
}

/// The WGSL declarations (group 0) of `v`'s bindings in `host` that belong
/// to `part`, one line each.
pub fn declarations(v: &ShaderVariant, host: Host, part: Part) -> String {
    let mut out =
        String::from("// bindings (generated by view::wgsl::bindings from the binding table)\n");
    for b in bindings(v, host).into_iter().filter(|b| b.part() == part) {
        out.push_str(&format!(
            "@group(0) @binding({}) {};\n",
            b.index(),
            b.wgsl_var(host, v.shading.params)
        ));
    }
    out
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
