// The material's texture bindings, put by bevy_safezone::shaders::hooks_module
// right below the `#define_import_path safezone::hooks` line of the library's
// hooks (crates/view/shaders/hooks.wgsl), which read them. They are the
// `#[texture(…)]` fields of `SafezoneExtension` (crates/bevy_safezone/src/material.rs),
// in Bevy's material bind group; every one is always declared (a map the
// bundle lacks is bound to Bevy's fallback image and never read: the hooks
// read a map only under the define that says it is bound).
@group(#{MATERIAL_BIND_GROUP}) @binding(101) var height_map: texture_2d<f32>;
@group(#{MATERIAL_BIND_GROUP}) @binding(102) var dilation_map: texture_2d<f32>;
@group(#{MATERIAL_BIND_GROUP}) @binding(103) var erosion_map: texture_2d<f32>;
@group(#{MATERIAL_BIND_GROUP}) @binding(104) var maxmip_map: texture_2d<f32>;
@group(#{MATERIAL_BIND_GROUP}) @binding(105) var cone_map: texture_2d<f32>;
