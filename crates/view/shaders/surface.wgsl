#define_import_path safezone::surface
#import safezone::hooks::{sz_height_texel}

// The surface as the renderer reconstructs it. Twin of crates/view/src/surface.rs
// (keep in sync): heights bilinear from the stored texels (texel centres at
// (i + 0.5)/W), zone maps by nearest texel, indices resolved by the border mode
// (docs/design.md §1).
//
// Library file: every name starts with `sz_`. Texels are read only through
// the host's hooks, called with indices already resolved by the border mode
// (0 ≤ i < W, 0 ≤ j < H):
//
//   fn sz_height_texel(i: i32, j: i32) -> f32              always
//   fn sz_dilation_texel(i: i32, j: i32) -> vec4<f32>      with DILATION
//   fn sz_erosion_texel(i: i32, j: i32) -> vec4<f32>       with EROSION
//   fn sz_cone_texel(i: i32, j: i32) -> f32                with METHOD_CONE (the stored √c)
//   fn sz_normal_texel(i: i32, j: i32) -> vec3<f32>        with NORMAL_MAP and NEEDS_NORMAL
//                                                          (the stored (s, t, up) normal, 2v − 1)
//
// Why the bilinear filter is done by hand from four texel reads and not by a
// filtering sampler: the hardware filter computes its fractional weights in
// fixed point (8 bits of sub-texel precision on many GPUs, and the texel
// coordinate is itself snapped), so a sampled height differs from the CPU's
// f32 lerp by up to 1/512 of the height difference between neighbours. That
// moves hits by whole samples near silhouettes and breaks per-pixel agreement
// with the CPU reference (and the zone maps' guarantees, which are derived for
// the exact bilinear surface). Four loads cost more bandwidth but give the
// CPU's f32 arithmetic operation for operation. Unfiltered loads also let
// Rgba32Float textures be used without the FLOAT32_FILTERABLE feature.

// The scalars of a surface; twin of `SzSurface` in crates/view/src/gpu/uniforms.rs
// (#[repr(C)], keep in sync; the naga test compares the layouts).
struct SzSurface {
    // Box half-widths δ of the dilation channels (first dil_channels used).
    dil_deltas: vec4<f32>,
    // Box half-widths δ of the erosion channels (first ero_channels used).
    ero_deltas: vec4<f32>,
    // Map size W, H as f32 and as i32.
    size: vec2<f32>,
    size_i: vec2<i32>,
    // Channels in use of the dilation and erosion maps.
    dil_channels: u32,
    ero_channels: u32,
    // Height of the prism relative to the quad width (Surface::depth).
    depth: f32,
    // Padding to the struct's 16-byte alignment.
    _pad: f32,
}

// Resolves texel index i on an axis of n texels by the border mode; twin of
// Border::resolve. Wrap: i.rem_euclid(n); clamp: clamp(i, 0, n − 1).
fn sz_resolve_index(i: i32, n: i32) -> i32 {
#ifdef BORDER_WRAP
    let r = i % n;
    return select(r, r + n, r < 0);
#else
    return clamp(i, 0, n - 1);
#endif
}

// Stored height of texel (i, j), indices resolved by the border mode; twin of
// Surface::texel.
fn sz_texel(surf: SzSurface, i: i32, j: i32) -> f32 {
    return sz_height_texel(sz_resolve_index(i, surf.size_i.x), sz_resolve_index(j, surf.size_i.y));
}

// a + (b − a)·f; twin of surface::lerp (not mix(), whose evaluation order is
// implementation-defined).
fn sz_lerp(a: f32, b: f32, f: f32) -> f32 {
    return a + (b - a) * f;
}

// Bilinear height at (s, t); twin of Surface::height_bilinear.
fn sz_height_bilinear(surf: SzSurface, s: f32, t: f32) -> f32 {
    let x = s * surf.size.x - 0.5;
    let y = t * surf.size.y - 0.5;
    let x0 = floor(x);
    let y0 = floor(y);
    let fx = x - x0;
    let fy = y - y0;
    let i0 = i32(x0);
    let j0 = i32(y0);
    let h00 = sz_texel(surf, i0, j0);
    let h10 = sz_texel(surf, i0 + 1, j0);
    let h01 = sz_texel(surf, i0, j0 + 1);
    let h11 = sz_texel(surf, i0 + 1, j0 + 1);
    let top = sz_lerp(h00, h10, fx);
    let bottom = sz_lerp(h01, h11, fx);
    return sz_lerp(top, bottom, fy);
}

// Texel nearest to (s, t) (zone-map lookup), resolved; twin of
// Surface::nearest_index (which returns the flat index j·W + i).
fn sz_nearest_index(surf: SzSurface, s: f32, t: f32) -> vec2<i32> {
    let i = i32(floor(s * surf.size.x));
    let j = i32(floor(t * surf.size.y));
    return vec2<i32>(sz_resolve_index(i, surf.size_i.x), sz_resolve_index(j, surf.size_i.y));
}
