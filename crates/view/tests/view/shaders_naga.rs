//! Every shader variant parses and validates with naga (no GPU needed), binds
//! exactly the resources its pipeline layout declares, compiles only what its
//! scene needs, the WGSL structs the host writes or reads have the layout of
//! their `#[repr(C)]` Rust twins, and the constants shared with Rust have the
//! Rust values in the compiled module.

use std::collections::BTreeSet;

use view::gpu::pipeline::layout_entries;
use view::gpu::uniforms::{
    GpuHit, Params, SzCamera, SzDebugScales, SzLight, SzMarchParams, SzSurface,
};
use view::gpu::ShaderVariant;
use view::gpu::ShadingOptions;
use view::wgsl::shared_constants;
use view::DebugView;
use view::Method;

fn validate(v: &ShaderVariant) -> (naga::Module, String) {
    let src = v.source().unwrap_or_else(|e| panic!("{v:?}: {e}"));
    let module = naga::front::wgsl::parse_str(&src)
        .unwrap_or_else(|e| panic!("{v:?} does not parse:\n{}", e.emit_to_string(&src)));
    // Conservative depth needs the capability the device feature
    // SHADER_EARLY_DEPTH_TEST grants; every other variant validates without it.
    let caps = if v.shading.conservative_depth {
        naga::valid::Capabilities::EARLY_DEPTH_TEST
    } else {
        naga::valid::Capabilities::default()
    };
    naga::valid::Validator::new(naga::valid::ValidationFlags::all(), caps)
        .validate(&module)
        .unwrap_or_else(|e| panic!("{v:?} does not validate:\n{}", e.emit_to_string(&src)));
    (module, src)
}

#[test]
fn every_variant_parses_and_validates() {
    let all = ShaderVariant::all();
    assert!(all.len() >= 4 * 5 * 2, "variants enumerated: {}", all.len());
    for v in &all {
        validate(v);
    }
}

/// Bindings the module declares.
fn bindings(module: &naga::Module) -> BTreeSet<u32> {
    module
        .global_variables
        .iter()
        .filter_map(|(_, g)| g.binding.as_ref().map(|b| b.binding))
        .collect()
}

#[test]
fn variants_declare_exactly_the_bindings_their_layout_has() {
    for v in ShaderVariant::all() {
        let (module, _) = validate(&v);
        let declared = bindings(&module);
        let layout: BTreeSet<u32> = layout_entries(&v).iter().map(|e| e.binding).collect();
        assert_eq!(declared, layout, "{v:?}");
    }
    // And the maps are left out where the scene does not need them.
    let base = ShaderVariant {
        method: Method::Relief,
        dilation: false,
        erosion: false,
        certificates: view::Certificates::Pyramid,
        cone: false,
        normal_map: false,
        wrap: true,
        view: Some(DebugView::Hits),
        hit_buffer: false,
        shading: Default::default(),
    };
    assert_eq!(bindings(&validate(&base).0), BTreeSet::from([0, 1]));
    let albedo = ShaderVariant {
        view: None,
        shading: ShadingOptions {
            albedo: true,
            ..Default::default()
        },
        ..base
    };
    assert_eq!(bindings(&validate(&albedo).0), BTreeSet::from([0, 1, 7]));
    let zones = ShaderVariant {
        method: Method::Zones,
        dilation: true,
        ..base
    };
    assert_eq!(bindings(&validate(&zones).0), BTreeSet::from([0, 1, 2]));
    let both = ShaderVariant {
        erosion: true,
        hit_buffer: true,
        ..zones
    };
    assert_eq!(
        bindings(&validate(&both).0),
        BTreeSet::from([0, 1, 2, 3, 4])
    );
    // The pyramid is declared for maxmip only, at binding 6.
    let maxmip = ShaderVariant {
        method: Method::MaxMip,
        hit_buffer: true,
        ..base
    };
    assert_eq!(bindings(&validate(&maxmip).0), BTreeSet::from([0, 1, 4, 6]));
    for v in ShaderVariant::all() {
        let b = bindings(&validate(&v).0);
        assert_eq!(b.contains(&6), v.method == Method::MaxMip, "{v:?}");
    }
    let cone = ShaderVariant {
        method: Method::Cone,
        ..base
    };
    assert_eq!(bindings(&validate(&cone).0), BTreeSet::from([0, 1, 5]));
    // combined binds the pyramid and, where the bundle has them, the
    // dilation and cone maps its entry step reads (never the erosion map).
    let combined = ShaderVariant {
        certificates: view::Certificates::All,
        ..maxmip
    };
    assert_eq!(
        bindings(&validate(&combined).0),
        BTreeSet::from([0, 1, 4, 6])
    );
    let combined_all = ShaderVariant {
        dilation: true,
        cone: true,
        ..combined
    };
    assert_eq!(
        bindings(&validate(&combined_all).0),
        BTreeSet::from([0, 1, 2, 4, 5, 6])
    );
    assert!(ShaderVariant::all().contains(&ShaderVariant {
        hit_buffer: false,
        shading: ShadingOptions {
            depth_out: true,
            ..Default::default()
        },
        ..combined_all
    }));
}

#[test]
fn only_the_chosen_method_is_compiled() {
    for v in ShaderVariant::all() {
        let (module, _) = validate(&v);
        let names: BTreeSet<String> = module
            .functions
            .iter()
            .filter_map(|(_, f)| f.name.clone())
            .collect();
        for m in Method::MARCHERS {
            let f = format!("sz_march_{}", m.name());
            assert_eq!(names.contains(&f), m == v.method, "{v:?}: {f}");
        }
        // The search relief, pom, cone and zones (without skips) share with
        // linear, and the chord root pom shares with zones (written once, in
        // march_pom.wgsl).
        assert_eq!(
            names.contains("sz_linear_search"),
            matches!(
                v.method,
                Method::Linear | Method::Relief | Method::Pom | Method::Cone
            ) || (v.method == Method::Zones && !v.dilation),
            "{v:?}"
        );
        assert_eq!(
            names.contains("sz_regular_sampling"),
            v.method == Method::Zones && v.dilation,
            "{v:?}"
        );
        assert_eq!(
            names.contains("sz_chord_root"),
            matches!(v.method, Method::Pom | Method::Zones),
            "{v:?}"
        );
        assert_eq!(
            names.contains("sz_bisect_refine"),
            matches!(v.method, Method::Relief | Method::Cone),
            "{v:?}"
        );
        // The cone step only where cone marches or combined may take it at
        // its entry (cone_step.wgsl is composed for maxmip; its map's
        // binding: above), the combined traversal only with its define.
        assert_eq!(
            names.contains("sz_cone_step"),
            matches!(v.method, Method::Cone | Method::MaxMip),
            "{v:?}"
        );
        assert_eq!(
            names.contains("sz_march_combined"),
            v.is_combined(),
            "{v:?}"
        );
        assert_eq!(
            names.contains("sz_union_step"),
            matches!(v.method, Method::Zones | Method::MaxMip),
            "{v:?}"
        );
        // Every hook is defined in every variant (safezone::hooks: a default
        // where the map is not bound), so a partial host still composes.
        for hook in [
            "sz_height_texel",
            "sz_dilation_texel",
            "sz_erosion_texel",
            "sz_maxmip_texel",
            "sz_maxmip_top",
            "sz_cone_texel",
            "sz_normal_texel",
            "sz_material_texel",
            "sz_material_size",
            "sz_set_lod_level",
        ] {
            assert!(names.contains(hook), "{v:?}: hook {hook} missing");
        }
        assert_eq!(
            names.contains("sz_backward_skips"),
            v.method == Method::Zones && v.dilation,
            "{v:?}"
        );
        assert_eq!(
            names.contains("sz_normal_at"),
            matches!(v.view, None | Some(DebugView::Normal))
        );
        // Shadow rays, their skips, the material map: only where asked for.
        let sh = v.shading;
        let shadows = sh.shadows != view::Shadows::Off;
        assert_eq!(names.contains("sz_march_shadow"), shadows, "{v:?}");
        assert_eq!(
            names.contains("sz_shadow_forward_skips"),
            shadows && v.dilation,
            "{v:?}"
        );
        assert_eq!(names.contains("sz_material_at"), sh.albedo, "{v:?}");
        assert_eq!(
            names.contains("sz_roughness_shininess"),
            sh.albedo && sh.roughness_map,
            "{v:?}"
        );
        // frag_depth and the early-depth declaration only with DEPTH_OUT.
        let ep = module
            .entry_points
            .iter()
            .find(|e| e.name == "fs_main")
            .expect("fs_main");
        let writes_depth = ep.function.result.as_ref().is_some_and(|r| {
            let ty = &module.types[r.ty].inner;
            match ty {
                naga::TypeInner::Struct { members, .. } => members.iter().any(|m| {
                    matches!(
                        m.binding,
                        Some(naga::Binding::BuiltIn(naga::BuiltIn::FragDepth))
                    )
                }),
                _ => false,
            }
        });
        assert_eq!(writes_depth, sh.depth_out, "{v:?}");
        assert_eq!(
            ep.early_depth_test.is_some(),
            sh.depth_out && sh.conservative_depth,
            "{v:?}"
        );
    }
}

#[test]
fn library_names_carry_the_prefix() {
    // Everything the library files declare starts with sz_/Sz/SZ_; the host
    // (prism.wgsl) declares the rest.
    let host = [
        "Params",
        "GpuHit",
        "FragOut",
        "PRISM_INDEX",
        "PRISM_PAD",
        "prism_to_world",
        "hit_depth",
        "vs_main",
        "fs_main",
        "params",
        "height_map",
        "dilation_map",
        "erosion_map",
        "maxmip_map",
        "cone_map",
        "material_map",
        "hits",
        "lod_level",
    ];
    let prefixed = |n: &str| n.starts_with("sz_") || n.starts_with("Sz") || n.starts_with("SZ_");
    for v in ShaderVariant::all() {
        let (module, _) = validate(&v);
        let mut names: Vec<String> = module
            .functions
            .iter()
            .filter_map(|(_, f)| f.name.clone())
            .collect();
        names.extend(module.entry_points.iter().map(|e| e.name.clone()));
        names.extend(module.constants.iter().filter_map(|(_, c)| c.name.clone()));
        names.extend(
            module
                .global_variables
                .iter()
                .filter_map(|(_, g)| g.name.clone()),
        );
        names.extend(
            module
                .types
                .iter()
                .filter(|(_, t)| matches!(t.inner, naga::TypeInner::Struct { .. }))
                .filter_map(|(_, t)| t.name.clone()),
        );
        for n in names {
            assert!(
                prefixed(&n) || host.contains(&n.as_str()),
                "{v:?}: `{n}` has no sz_ prefix"
            );
        }
    }
}

#[test]
fn shared_constants_have_the_rust_values() {
    let v = ShaderVariant {
        method: Method::Zones,
        dilation: true,
        erosion: true,
        certificates: view::Certificates::Pyramid,
        cone: false,
        normal_map: false,
        wrap: false,
        view: Some(DebugView::Hits),
        hit_buffer: true,
        shading: Default::default(),
    };
    let (module, _) = validate(&v);
    let shared = shared_constants();
    assert!(shared.len() >= 9);
    for (name, _, lit) in shared {
        let c = module
            .constants
            .iter()
            .find(|(_, c)| c.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("constant {name} not in the module"))
            .1;
        let got = match module.global_expressions[c.init] {
            naga::Expression::Literal(naga::Literal::U32(x)) => format!("{x}u"),
            naga::Expression::Literal(naga::Literal::F32(x)) => format!("{:e}", x as f64),
            ref e => panic!("{name}: not a literal: {e:?}"),
        };
        assert_eq!(got, lit, "{name}");
    }
    // And spot checks against the Rust constants themselves.
    let val = |name: &str| {
        let c = module
            .constants
            .iter()
            .find(|(_, c)| c.name.as_deref() == Some(name))
            .unwrap()
            .1;
        module.global_expressions[c.init].clone()
    };
    assert!(matches!(
        val("SZ_ZONE_EPS"),
        naga::Expression::Literal(naga::Literal::F32(x)) if x == view::low_level::march::ZONE_EPS
    ));
    assert!(matches!(
        val("SZ_PRISM_FLOOR"),
        naga::Expression::Literal(naga::Literal::F32(x)) if x == view::low_level::ray::PRISM_FLOOR
    ));
    assert!(matches!(
        val("SZ_MAX_STEPS"),
        naga::Expression::Literal(naga::Literal::U32(x)) if x == view::low_level::march::MAX_STEPS
    ));
}

/// (name, offset) of every member of WGSL struct `name`, and its size.
fn wgsl_layout(module: &naga::Module, name: &str) -> (Vec<(String, u32)>, u32) {
    let ty = module
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("struct {name} not in the module"))
        .1;
    match &ty.inner {
        naga::TypeInner::Struct { members, span } => (
            members
                .iter()
                .map(|m| (m.name.clone().unwrap_or_default(), m.offset))
                .collect(),
            *span,
        ),
        other => panic!("{name} is not a struct: {other:?}"),
    }
}

macro_rules! rust_offsets {
    ($t:ty, $($f:ident),* $(,)?) => {
        vec![$((stringify!($f).to_string(), std::mem::offset_of!($t, $f) as u32)),*]
    };
}

#[test]
fn wgsl_structs_match_their_rust_twins() {
    let v = ShaderVariant {
        method: Method::Zones,
        dilation: true,
        erosion: true,
        certificates: view::Certificates::Pyramid,
        cone: false,
        normal_map: true,
        wrap: false,
        view: None,
        hit_buffer: true,
        shading: ShadingOptions {
            shadows: view::Shadows::Soft,
            albedo: true,
            ..Default::default()
        },
    };
    let (module, _) = validate(&v);
    let check = |name: &str, rust: Vec<(String, u32)>, size: usize| {
        let (members, span) = wgsl_layout(&module, name);
        assert_eq!(members, rust, "{name} field order/offsets");
        assert_eq!(span as usize, size, "{name} size");
    };
    check(
        "Params",
        rust_offsets!(Params, view_proj, camera, surface, march, light, scales),
        std::mem::size_of::<Params>(),
    );
    check(
        "SzCamera",
        rust_offsets!(SzCamera, inv_view_proj, prism_scale, viewport, ray_ndc),
        std::mem::size_of::<SzCamera>(),
    );
    check(
        "SzSurface",
        rust_offsets!(
            SzSurface,
            dil_deltas,
            ero_deltas,
            size,
            size_i,
            dil_channels,
            ero_channels,
            depth,
            _pad
        ),
        std::mem::size_of::<SzSurface>(),
    );
    check(
        "SzMarchParams",
        rust_offsets!(
            SzMarchParams,
            samples,
            refine,
            skip_budget,
            skip_over,
            zone_gate,
            zone_chain,
            lod_levels,
            lod_scale
        ),
        std::mem::size_of::<SzMarchParams>(),
    );
    check(
        "SzLight",
        rust_offsets!(SzLight, dir, material, shadow),
        std::mem::size_of::<SzLight>(),
    );
    check(
        "SzDebugScales",
        rust_offsets!(SzDebugScales, depth_range, steps, _pad),
        std::mem::size_of::<SzDebugScales>(),
    );

    let (members, span) = wgsl_layout(&module, "GpuHit");
    assert_eq!(
        members,
        rust_offsets!(GpuHit, entry, dir, hit, counts),
        "GpuHit field order/offsets"
    );
    assert_eq!(span as usize, std::mem::size_of::<GpuHit>(), "GpuHit size");
}
