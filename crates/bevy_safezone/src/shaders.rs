//! The WGSL: the library's modules (`view::wgsl::MODULES`, the generated
//! `safezone::constants`) and this crate's own `safezone::hooks` (the
//! library's hooks over the material's bindings, `shaders/bindings.wgsl`) and
//! material shader (`shaders/material.wgsl`), as Bevy [`Shader`] assets.

use bevy::asset::{uuid_handle, Assets, Handle};
use bevy::prelude::{Resource, World};
use bevy::shader::Shader;

/// The material's fragment and prepass fragment shader.
pub const MATERIAL_SHADER: Handle<Shader> = uuid_handle!("5f0d3a4e-6d5b-4a39-9a8e-2b9f3c1e7a01");

/// `shaders/material.wgsl`.
pub const MATERIAL_WGSL: &str = include_str!("../shaders/material.wgsl");

/// `shaders/bindings.wgsl`: the material's texture bindings.
pub const BINDINGS_WGSL: &str = include_str!("../shaders/bindings.wgsl");

/// This crate's `safezone::hooks`: the library's hooks
/// ([`view::wgsl::HOOKS`], whose contract is written there) with the
/// material's bindings right below the import path.
pub fn hooks_module() -> String {
    let mut lines = view::wgsl::HOOKS.lines();
    let mut out = String::new();
    if let Some(first) = lines.next() {
        out.push_str(first);
        out.push('\n');
    }
    out.push_str(BINDINGS_WGSL);
    for l in lines {
        out.push_str(l);
        out.push('\n');
    }
    out
}

/// Every shader module this crate registers: (file path, source), in
/// dependency order (constants, hooks, the library's modules).
pub fn library_modules() -> Vec<(String, String)> {
    let mut v = vec![
        (
            "safezone/constants.wgsl".to_string(),
            view::wgsl::constants_module(),
        ),
        ("safezone/hooks.wgsl".to_string(), hooks_module()),
    ];
    for m in view::wgsl::MODULES {
        v.push((format!("safezone/{}", m.file), m.source.to_string()));
    }
    v
}

/// Keeps the library modules' shader assets alive.
#[derive(Resource, Debug, Default)]
pub struct SafezoneShaders {
    /// One handle per module of [`library_modules`].
    pub modules: Vec<Handle<Shader>>,
}

/// Adds every module and the material shader to `Assets<Shader>` (a warning
/// and nothing else when there is none: Bevy's render plugin is missing).
pub fn register_shaders(world: &mut World) {
    let Some(mut shaders) = world.get_resource_mut::<Assets<Shader>>() else {
        bevy::log::warn!(
            "bevy_safezone: no Assets<Shader> (add DefaultPlugins before SafezonePlugin)"
        );
        return;
    };
    let modules = library_modules()
        .into_iter()
        .map(|(path, src)| shaders.add(Shader::from_wgsl(src, path)))
        .collect();
    // A fixed id: an insert into a live asset collection cannot fail.
    let _ = shaders.insert(
        &MATERIAL_SHADER,
        Shader::from_wgsl(MATERIAL_WGSL, "bevy_safezone/material.wgsl"),
    );
    world.insert_resource(SafezoneShaders { modules });
}
