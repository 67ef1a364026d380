//! The library's WGSL as naga_oil modules, composed exactly as Bevy 0.19
//! composes a material's shader (naga_oil 0.22, naga 29): every module added
//! with `add_composable_module`, the host made with `make_naga_module` and the
//! variant's defines as shader defs, validated. The modules and generated
//! parts are the ones the project's own composer concatenates
//! (`view::wgsl::compose`), so the two composers must agree on the result:
//! the same entry points, bindings and marcher. An engine's own hooks module
//! (other bindings, another group) replaces the library's.

use std::collections::{BTreeSet, HashMap};

use naga29 as naga;
use naga_oil::compose::{
    ComposableModuleDescriptor, Composer, NagaModuleDescriptor, ShaderDefValue, ShaderLanguage,
    ShaderType,
};
use view::wgsl::bindings::{declarations, Host, Part};
use view::wgsl::{
    constants_module, hooks_module, ColorOutput, ShaderVariant, ShadingOptions, HOOKS, MESH_HOST,
    MODULES, PRISM_HOST,
};
use view::DebugView;
use view::Method;
use view::Shadows;

fn defs(v: &ShaderVariant) -> HashMap<String, ShaderDefValue> {
    v.defines()
        .unwrap()
        .into_iter()
        .map(|d| (d.to_string(), ShaderDefValue::Bool(true)))
        .collect()
}

/// A composer holding `constants`, the given hooks module and every library
/// module, added as a material plugin adds its shader library.
fn composer(hooks: &str, caps: naga::valid::Capabilities) -> Composer {
    let mut c = Composer::default().with_capabilities(caps);
    let constants = constants_module();
    let mut add = |file: &str, source: &str| {
        c.add_composable_module(ComposableModuleDescriptor {
            source,
            file_path: file,
            language: ShaderLanguage::Wgsl,
            ..Default::default()
        })
        .unwrap_or_else(|e| panic!("{file}: {}", e.emit_to_string(&Composer::default())));
    };
    add("constants.wgsl", &constants);
    add("hooks.wgsl", hooks);
    for m in MODULES {
        add(m.file, m.source);
    }
    c
}

fn caps(v: &ShaderVariant) -> naga::valid::Capabilities {
    if v.shading.conservative_depth {
        naga::valid::Capabilities::EARLY_DEPTH_TEST
    } else {
        naga::valid::Capabilities::default()
    }
}

/// The host of `v` composed by naga_oil over the library's own hooks.
fn naga_oil_module(v: &ShaderVariant, host: Host) -> naga::Module {
    let mut c = composer(&hooks_module(v, host), caps(v));
    let (file, text) = match host {
        Host::Prism => PRISM_HOST,
        Host::Mesh => MESH_HOST,
    };
    let source = format!("{text}\n{}", declarations(v, host, Part::Host));
    let module = c
        .make_naga_module(NagaModuleDescriptor {
            source: &source,
            file_path: file,
            shader_type: ShaderType::Wgsl,
            shader_defs: defs(v),
            ..Default::default()
        })
        .unwrap_or_else(|e| panic!("{v:?} ({file}): {}", e.emit_to_string(&c)));
    naga::valid::Validator::new(naga::valid::ValidationFlags::all(), caps(v))
        .validate(&module)
        .unwrap_or_else(|e| panic!("{v:?} does not validate: {e:?}"));
    module
}

/// What both composers must agree on: entry points, (group, binding) of every
/// bound global, whether each marcher is present.
fn summary(entry: Vec<String>, globals: BTreeSet<(u32, u32)>, fns: Vec<String>) -> String {
    let marchers: Vec<&str> = Method::MARCHERS
        .iter()
        .map(|m| m.name())
        .filter(|m| {
            let f = format!("sz_march_{m}");
            fns.iter()
                .any(|n| n == &f || n.starts_with(&format!("{f}X")))
        })
        .collect();
    format!("entry points {entry:?}, bindings {globals:?}, marchers {marchers:?}")
}

fn summary_oil(m: &naga::Module) -> String {
    summary(
        m.entry_points.iter().map(|e| e.name.clone()).collect(),
        m.global_variables
            .iter()
            .filter_map(|(_, g)| g.binding.as_ref().map(|b| (b.group, b.binding)))
            .collect(),
        m.functions
            .iter()
            .filter_map(|(_, f)| f.name.clone())
            .collect(),
    )
}

fn summary_own(src: &str) -> String {
    let m = ::naga::front::wgsl::parse_str(src).expect("the project's composition parses");
    summary(
        m.entry_points.iter().map(|e| e.name.clone()).collect(),
        m.global_variables
            .iter()
            .filter_map(|(_, g)| g.binding.as_ref().map(|b| (b.group, b.binding)))
            .collect(),
        m.functions
            .iter()
            .filter_map(|(_, f)| f.name.clone())
            .collect(),
    )
}

/// A representative set: every method with its maps, every view, the hit
/// buffer, the normal map and wrap border, every shading option once.
fn representative() -> Vec<ShaderVariant> {
    let base = ShaderVariant {
        method: Method::Linear,
        dilation: false,
        erosion: false,
        certificates: view::Certificates::Pyramid,
        cone: false,
        normal_map: false,
        wrap: false,
        view: None,
        hit_buffer: false,
        shading: ShadingOptions {
            depth_out: true,
            ..Default::default()
        },
    };
    let mut v = Vec::new();
    for method in Method::MARCHERS {
        let zones = method == Method::Zones;
        v.push(ShaderVariant {
            method,
            dilation: zones,
            erosion: zones,
            ..base
        });
        v.push(ShaderVariant {
            method,
            normal_map: true,
            wrap: true,
            hit_buffer: true,
            ..base
        });
    }
    for view in view::wgsl::GPU_VIEWS {
        v.push(ShaderVariant {
            method: Method::Zones,
            dilation: true,
            view,
            ..base
        });
    }
    let shaded = |shading: ShadingOptions| ShaderVariant {
        method: Method::Zones,
        dilation: true,
        erosion: true,
        normal_map: true,
        shading,
        ..base
    };
    let d = base.shading;
    v.push(shaded(ShadingOptions::default()));
    v.push(shaded(ShadingOptions {
        conservative_depth: true,
        reverse_z: true,
        ..d
    }));
    v.push(shaded(ShadingOptions {
        shadows: Shadows::Soft,
        albedo: true,
        roughness_map: true,
        output: ColorOutput::LinearHdr,
        ..d
    }));
    v.push(shaded(ShadingOptions {
        shadows: Shadows::Hard,
        lod: true,
        output: ColorOutput::Linear,
        ..d
    }));
    v.push(ShaderVariant {
        method: Method::Relief,
        shading: ShadingOptions { lod: true, ..d },
        ..base
    });
    v
}

#[test]
fn naga_oil_composes_the_prism_host_as_the_project_does() {
    for v in representative() {
        let oil = naga_oil_module(&v, Host::Prism);
        let own = v.source().unwrap();
        assert_eq!(summary_oil(&oil), summary_own(&own), "{v:?}");
    }
}

#[test]
fn naga_oil_composes_the_mesh_host_as_the_project_does() {
    for v in representative() {
        let v = v.for_mesh();
        let oil = naga_oil_module(&v, Host::Mesh);
        let own = v.mesh_source().unwrap();
        assert_eq!(summary_oil(&oil), summary_own(&own), "{v:?}");
    }
}

/// An engine's material: its own hooks (its textures in group 2, as a Bevy
/// material binds them) and its own fragment entry point calling the
/// library's marcher; nothing of the viewer's hosts or bindings.
#[test]
fn an_engine_replaces_the_hooks_and_writes_its_own_host() {
    // The engine's hooks: the library's file with every `textureLoad` of the
    // viewer's maps kept, but its own binding declarations (group 2).
    let engine_hooks = {
        let mut lines = HOOKS.lines();
        let mut s = format!("{}\n", lines.next().unwrap());
        s.push_str(
            "@group(2) @binding(0) var height_map: texture_2d<f32>;\n\
             #ifdef DILATION\n@group(2) @binding(1) var dilation_map: texture_2d<f32>;\n#endif\n\
             #ifdef EROSION\n@group(2) @binding(2) var erosion_map: texture_2d<f32>;\n#endif\n\
             #ifdef METHOD_MAXMIP\n@group(2) @binding(3) var maxmip_map: texture_2d<f32>;\n#endif\n\
             #ifdef METHOD_CONE\n@group(2) @binding(4) var cone_map: texture_2d<f32>;\n#endif\n\
             #ifdef ALBEDO\n@group(2) @binding(5) var material_map: texture_2d<f32>;\n#endif\n",
        );
        for l in lines {
            s.push_str(l);
            s.push('\n');
        }
        s
    };
    let material = "\
#import safezone::march::{sz_march}
#import safezone::march_common::{SzMarchParams, SzMarchResult}
#import safezone::ray::{SzPrismRay}
#import safezone::surface::{SzSurface}

struct Material {
    surface: SzSurface,
    march: SzMarchParams,
}
@group(2) @binding(100) var<uniform> material: Material;

@fragment
fn fragment(@location(0) entry: vec3<f32>, @location(1) dir: vec3<f32>) -> @location(0) vec4<f32> {
    var r: SzPrismRay;
    r.valid = true;
    r.entry = entry;
    r.dir = dir;
    r.alpha_exit = 1.0;
    let res = sz_march(material.surface, r, material.march);
    if !res.hit {
        discard;
    }
    return vec4<f32>(res.point, 1.0);
}
";
    for method in Method::MARCHERS {
        let zones = method == Method::Zones;
        let v = ShaderVariant {
            method,
            dilation: zones,
            erosion: zones,
            certificates: view::Certificates::Pyramid,
            cone: false,
            normal_map: true,
            wrap: false,
            view: Some(DebugView::Hits),
            hit_buffer: false,
            shading: ShadingOptions::default(),
        };
        let mut c = composer(&engine_hooks, naga::valid::Capabilities::default());
        let m = c
            .make_naga_module(NagaModuleDescriptor {
                source: material,
                file_path: "material.wgsl",
                shader_type: ShaderType::Wgsl,
                shader_defs: defs(&v),
                ..Default::default()
            })
            .unwrap_or_else(|e| panic!("{method:?}: {}", e.emit_to_string(&c)));
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::default(),
        )
        .validate(&m)
        .unwrap_or_else(|e| panic!("{method:?} does not validate: {e:?}"));
        let groups: BTreeSet<u32> = m
            .global_variables
            .iter()
            .filter_map(|(_, g)| g.binding.as_ref().map(|b| b.group))
            .collect();
        assert_eq!(
            groups,
            BTreeSet::from([2]),
            "{method:?}: only the engine's bindings"
        );
    }
}
