#define_import_path safezone::hooks
// The library's texel hooks: the only place the library reads a texture. The
// default hooks below are the viewer's (`prism.wgsl`, `mesh.wgsl`); the
// composer puts the variant's texture bindings (from the binding table,
// crates/view/src/wgsl/bindings.rs) above them. An engine replaces this
// module with its own `safezone::hooks` (same names and signatures, its own
// bindings), e.g. crates/bevy_safezone/shaders/hooks.wgsl.
//
// The contract, for every hook (indices already resolved by the border mode,
// 0 ≤ i < W, 0 ≤ j < H of the level read; the library never calls a hook
// outside these ranges):
//
//   sz_height_texel(i, j) -> f32            stored height of texel (i, j), in [0, 1]
//                                           (with NORMAL_MAP the A channel)
//   sz_dilation_texel(i, j) -> vec4<f32>    the dilation map's texel (DILATION)
//   sz_erosion_texel(i, j) -> vec4<f32>     the erosion map's texel (EROSION)
//   sz_maxmip_texel(level, i, j) -> f32     max of the level-`level` cell (METHOD_MAXMIP)
//   sz_maxmip_top() -> u32                  the pyramid's top level (METHOD_MAXMIP)
//   sz_cone_texel(i, j) -> f32              the stored √c of the cone map (CONE_MAP)
//   sz_normal_texel(i, j) -> vec3<f32>      the (s, t, up) normal, 2v − 1, not
//                                           renormalized (NORMAL_MAP and NEEDS_NORMAL)
//   sz_material_texel(i, j) -> vec4<f32>    albedo (rgb, linear) and roughness (a) (ALBEDO)
//   sz_material_size() -> vec2<i32>         the material map's size (ALBEDO)
//   sz_set_lod_level(level: i32)            the mip level the height and zone
//                                           hooks read until the next call (LOD)
//
// Every hook is defined in every variant: where the variant does not bind its
// map, the default is what makes the library's use of it safe and visible —
// a dilation of 1 and an erosion of 0 (no box is empty: zones never skip), a
// max-mip of 1 over a 0-level pyramid (no cell is empty), a cone of 0 (no
// cone step), the up normal, a white albedo of roughness 1 over a 1×1 map.
// The library only calls a hook whose map its defines say is bound, so the
// defaults are never read by the viewer; they make a partial host compile.

// The mip level the height and zone hooks read. With LOD (docs/design.md
// §12) the maps are bound with their mip chains and the host sets the level
// its footprint picks before marching, and 0 again before shading (shading is
// level 0's); without LOD it is always 0.
#ifdef LOD
var<private> sz_lod_level_now: i32;
#endif

fn sz_set_lod_level(level: i32) {
#ifdef LOD
    sz_lod_level_now = level;
#endif
}

fn sz_hook_level() -> i32 {
#ifdef LOD
    return sz_lod_level_now;
#else
    return 0;
#endif
}

fn sz_height_texel(i: i32, j: i32) -> f32 {
#ifdef NORMAL_MAP
    return textureLoad(height_map, vec2<i32>(i, j), sz_hook_level()).a;
#else
    return textureLoad(height_map, vec2<i32>(i, j), sz_hook_level()).r;
#endif
}

fn sz_dilation_texel(i: i32, j: i32) -> vec4<f32> {
#ifdef DILATION
    return textureLoad(dilation_map, vec2<i32>(i, j), sz_hook_level());
#else
    return vec4<f32>(1.0);
#endif
}

fn sz_erosion_texel(i: i32, j: i32) -> vec4<f32> {
#ifdef EROSION
    return textureLoad(erosion_map, vec2<i32>(i, j), sz_hook_level());
#else
    return vec4<f32>(0.0);
#endif
}

fn sz_maxmip_texel(level: u32, i: i32, j: i32) -> f32 {
#ifdef METHOD_MAXMIP
    return textureLoad(maxmip_map, vec2<i32>(i, j), i32(level)).r;
#else
    return 1.0;
#endif
}

fn sz_maxmip_top() -> u32 {
#ifdef METHOD_MAXMIP
    return textureNumLevels(maxmip_map) - 1u;
#else
    return 0u;
#endif
}

fn sz_cone_texel(i: i32, j: i32) -> f32 {
#ifdef CONE_MAP
    return textureLoad(cone_map, vec2<i32>(i, j), 0).r;
#else
    return 0.0;
#endif
}

// The normal map stores (n + 1)/2 in (s, t, up) axes (the bundle reader undoes
// its convention, the renderer re-encodes what it got); the CPU holds 2v − 1,
// not renormalized.
fn sz_normal_texel(i: i32, j: i32) -> vec3<f32> {
#ifdef NEEDS_NORMAL
#ifdef NORMAL_MAP
    return textureLoad(height_map, vec2<i32>(i, j), 0).xyz * 2.0 - 1.0;
#else
    return vec3<f32>(0.0, 0.0, 1.0);
#endif
#else
    return vec3<f32>(0.0, 0.0, 1.0);
#endif
}

fn sz_material_texel(i: i32, j: i32) -> vec4<f32> {
#ifdef ALBEDO
    return textureLoad(material_map, vec2<i32>(i, j), 0);
#else
    return vec4<f32>(1.0);
#endif
}

fn sz_material_size() -> vec2<i32> {
#ifdef ALBEDO
    return vec2<i32>(textureDimensions(material_map));
#else
    return vec2<i32>(1, 1);
#endif
}
