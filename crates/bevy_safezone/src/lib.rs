//! Bevy 0.19 integration of safezone: bundles as Bevy assets
//! ([`SafezoneBundle`], loaded by [`SafezoneBundleLoader`] through Bevy's
//! asset reader with mapgen's checks) and a material ([`SafezoneMaterial`],
//! `ExtendedMaterial<StandardMaterial, SafezoneExtension>`) that marches them
//! with the library's WGSL and lights the hit with Bevy's PBR.
//!
//! ```no_run
//! use bevy::prelude::*;
//! use bevy_safezone::{SafezoneBundle, SafezonePlugin};
//!
//! App::new()
//!     .add_plugins((DefaultPlugins, SafezonePlugin))
//!     .run();
//! ```
//!
//! [`SafezoneAssetPlugin`] alone registers the bundle asset and its loader
//! (no rendering needed); [`SafezonePlugin`] adds it, the shaders and the
//! material.

pub mod asset;
pub mod material;
pub mod shaders;

pub use asset::{SafezoneBundle, SafezoneBundleLoader, SafezoneLoadError, SafezoneLoaderSettings};
pub use bevy;
pub use material::{
    MarchMethod, MarchSettings, SafezoneExtension, SafezoneKey, SafezoneMaterial,
    SafezoneMaterialError,
};

use bevy::app::{App, Plugin};
use bevy::asset::AssetApp;

/// Registers [`SafezoneBundle`] and its loader. Needs `AssetPlugin` and the
/// `Image` asset (`ImagePlugin`).
#[derive(Debug, Default, Clone, Copy)]
pub struct SafezoneAssetPlugin;

impl Plugin for SafezoneAssetPlugin {
    fn build(&self, app: &mut App) {
        app.init_asset::<SafezoneBundle>()
            .register_asset_loader(SafezoneBundleLoader);
    }
}

/// [`SafezoneAssetPlugin`], the shader modules and the material plugin of
/// [`SafezoneMaterial`]. Needs Bevy's render and PBR plugins (`DefaultPlugins`).
#[derive(Debug, Default, Clone, Copy)]
pub struct SafezonePlugin;

impl Plugin for SafezonePlugin {
    fn build(&self, app: &mut App) {
        app.add_plugins(SafezoneAssetPlugin);
        shaders::register_shaders(app.world_mut());
        app.add_plugins(bevy::pbr::MaterialPlugin::<SafezoneMaterial>::default());
    }
}
