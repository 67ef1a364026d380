//! Every shader variant parses and validates with naga (no GPU needed), binds
//! exactly the resources its pipeline layout declares, and the WGSL structs the
//! host writes or reads have the layout of their `#[repr(C)]` Rust twins.

use std::collections::BTreeSet;

use view::gpu::pipeline::layout_entries;
use view::gpu::uniforms::{GpuHit, Params};
use view::gpu::{DebugView, GpuMethod, ShaderVariant};

fn validate(v: &ShaderVariant) -> (naga::Module, String) {
    let src = v.source().unwrap_or_else(|e| panic!("{v:?}: {e}"));
    let module = naga::front::wgsl::parse_str(&src)
        .unwrap_or_else(|e| panic!("{v:?} does not parse:\n{}", e.emit_to_string(&src)));
    naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::default(),
    )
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
        method: GpuMethod::Relief,
        dilation: false,
        erosion: false,
        normal_map: false,
        wrap: true,
        view: DebugView::Hits,
        hit_buffer: false,
    };
    assert_eq!(bindings(&validate(&base).0), BTreeSet::from([0, 1]));
    let zones = ShaderVariant {
        method: GpuMethod::Zones,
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
        for m in GpuMethod::ALL {
            let f = format!("march_{}", m.name());
            assert_eq!(names.contains(&f), m == v.method, "{v:?}: {f}");
        }
        assert_eq!(names.contains("backward_skips"), v.dilation, "{v:?}");
        assert_eq!(
            names.contains("normal_at"),
            matches!(v.view, DebugView::Shaded | DebugView::Normal)
        );
    }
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
        method: GpuMethod::Zones,
        dilation: true,
        erosion: true,
        normal_map: true,
        wrap: false,
        view: DebugView::Shaded,
        hit_buffer: true,
    };
    let (module, _) = validate(&v);
    let (members, span) = wgsl_layout(&module, "Params");
    let rust = rust_offsets!(
        Params,
        view_proj,
        inv_view_proj,
        light_dir,
        prism_scale,
        dil_deltas,
        ero_deltas,
        material,
        viewport,
        map_size,
        map_size_i,
        depth_range,
        samples,
        refine,
        skip_budget,
        skip_over,
        dil_channels,
        ero_channels,
        steps_scale,
        _pad,
    );
    assert_eq!(members, rust, "Params field order/offsets");
    assert_eq!(span as usize, std::mem::size_of::<Params>(), "Params size");

    let (members, span) = wgsl_layout(&module, "GpuHit");
    assert_eq!(
        members,
        rust_offsets!(GpuHit, entry, dir, hit, counts),
        "GpuHit field order/offsets"
    );
    assert_eq!(span as usize, std::mem::size_of::<GpuHit>(), "GpuHit size");
}
