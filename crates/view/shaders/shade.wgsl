#define_import_path safezone::shade
#import safezone::constants::{SZ_MIN_ROUGHNESS}
#import safezone::hooks::{sz_material_size, sz_material_texel, sz_normal_texel}
#import safezone::light::{SzLight}
#import safezone::march_common::{SzMarchParams, SzMarchResult}
#import safezone::ray::{SzCamera, SzPrismRay}
#ifdef SHADOWS
#import safezone::shadow::{sz_hit_visibility}
#endif
#import safezone::surface::{SzSurface, sz_lerp, sz_resolve_index, sz_texel}

// Shading and debug views. Twin of crates/view/src/shade.rs and of the colour
// code of render_cpu in crates/view/src/render.rs (keep in sync). Library
// file: every name starts with `sz_`; light, camera and debug scales come as
// arguments, normal-map texels through the host's hook sz_normal_texel.

// Debug-view scales; twin of `SzDebugScales` in crates/view/src/gpu/uniforms.rs
// (#[repr(C)], keep in sync), made from render::DebugScales.
struct SzDebugScales {
    // Depth view: the range (min, max) of the written depth, near white → far black.
    depth_range: vec2<f32>,
    // Steps view: the iteration count drawn white (≥ 1).
    steps: f32,
    // Padding to the struct's 16-byte alignment.
    _pad: f32,
}

// Hits view: a ray in the prism without a hit (render.rs draws [96, 96, 96]).
// The shaded, depth and normal views discard such pixels (the offscreen target
// keeps its clear colour, opaque black); the CPU paints them render::MISS, the
// same black.
const SZ_MISS_GREY: vec4<f32> = vec4<f32>(96.0 / 255.0, 96.0 / 255.0, 96.0 / 255.0, 1.0);
// Hits view: a loop reached its cap.
const SZ_CAP_COLOUR: vec4<f32> = vec4<f32>(1.0, 0.0, 0.0, 1.0);

#ifdef NEEDS_NORMAL
#ifdef NORMAL_MAP
// Normal of texel (i, j) from the normal map (stored biased, (n + 1)/2, in
// (s, t, up) axes: the bundle reader undoes the convention, the renderer
// re-encodes what it got), as the CPU holds it (2v − 1, not renormalized).
fn sz_texel_normal(surf: SzSurface, i: i32, j: i32) -> vec3<f32> {
    return sz_normal_texel(sz_resolve_index(i, surf.size_i.x), sz_resolve_index(j, surf.size_i.y));
}
#else
// Normal of texel (i, j) by central differences of the stored heights (design
// §4); twin of shade::height_normals: k = depth·W/2, n = normalize(−gx, −gy, 1).
fn sz_texel_normal(surf: SzSurface, i: i32, j: i32) -> vec3<f32> {
    let k = surf.depth * surf.size.x * 0.5;
    let gx = k * (sz_texel(surf, i + 1, j) - sz_texel(surf, i - 1, j));
    let gy = k * (sz_texel(surf, i, j + 1) - sz_texel(surf, i, j - 1));
    return sz_normalize_vec(vec3<f32>(-gx, -gy, 1.0));
}
#endif
// v / |v| with the CPU's operation order (sqrt of the left-to-right sum).
fn sz_normalize_vec(v: vec3<f32>) -> vec3<f32> {
    let l = sqrt(v.x * v.x + v.y * v.y + v.z * v.z);
    return vec3<f32>(v.x / l, v.y / l, v.z / l);
}

// Bilinear normal at (s, t) from the texel normals, same taps and weights as
// height_bilinear, renormalized; straight up if it degenerates. Twin of
// shade::normal_at.
fn sz_normal_at(surf: SzSurface, s: f32, t: f32) -> vec3<f32> {
    let x = s * surf.size.x - 0.5;
    let y = t * surf.size.y - 0.5;
    let x0 = floor(x);
    let y0 = floor(y);
    let fx = x - x0;
    let fy = y - y0;
    let i0 = i32(x0);
    let j0 = i32(y0);
    let n00 = sz_texel_normal(surf, i0, j0);
    let n10 = sz_texel_normal(surf, i0 + 1, j0);
    let n01 = sz_texel_normal(surf, i0, j0 + 1);
    let n11 = sz_texel_normal(surf, i0 + 1, j0 + 1);
    var n: vec3<f32>;
    for (var k = 0; k < 3; k++) {
        n[k] = sz_lerp(sz_lerp(n00[k], n10[k], fx), sz_lerp(n01[k], n11[k], fx), fy);
    }
    let l = sqrt(n.x * n.x + n.y * n.y + n.z * n.z);
    if l > 1e-12 {
        return vec3<f32>(n.x / l, n.y / l, n.z / l);
    }
    return vec3<f32>(0.0, 0.0, 1.0);
}
#endif
// The colour attachment's value of a view's colour: the shaded view's is
// already encoded (sz_shaded_out); a debug view's display colour is decoded to
// linear under OUTPUT_LINEAR, so it looks the same on an sRGB or HDR target.
fn sz_view_out(c: vec4<f32>) -> vec4<f32> {
#ifdef VIEW_SHADED
    return c;
#else
#ifdef OUTPUT_LINEAR
    return vec4<f32>(sz_display_to_linear(c.x), sz_display_to_linear(c.y), sz_display_to_linear(c.z), c.w);
#else
    return c;
#endif
#endif
}

#ifdef OUTPUT_LINEAR
#ifndef VIEW_SHADED
// sRGB-encoded value → linear (the inverse of sz_to_srgb).
fn sz_display_to_linear(v: f32) -> f32 {
    if v <= 0.04045 {
        return v / 12.92;
    }
    return pow((v + 0.055) / 1.055, 2.4);
}
#endif
#endif
#ifdef VIEW_SHADED
// The attachment value of a linear shaded colour (ColorOutput): display
// encoding (sz_to_srgb, clamped), linear clamped to [0, 1] for an sRGB target,
// or linear clamped at 0 only for an HDR target.
fn sz_shaded_out(c: vec3<f32>) -> vec4<f32> {
#ifdef OUTPUT_LINEAR
#ifdef OUTPUT_HDR
    return vec4<f32>(max(c.x, 0.0), max(c.y, 0.0), max(c.z, 0.0), 1.0);
#else
    return vec4<f32>(clamp(c.x, 0.0, 1.0), clamp(c.y, 0.0, 1.0), clamp(c.z, 0.0, 1.0), 1.0);
#endif
#else
    return vec4<f32>(sz_to_srgb(c.x), sz_to_srgb(c.y), sz_to_srgb(c.z), 1.0);
#endif
}

// Linear [0, 1] → sRGB-encoded value (the target is Rgba8Unorm, so the
// shader encodes, as shade::to_srgb8 does before its 8-bit rounding).
fn sz_to_srgb(v_in: f32) -> f32 {
    let v = clamp(v_in, 0.0, 1.0);
    if v <= 0.0031308 {
        return 12.92 * v;
    }
    return 1.055 * pow(v, 1.0 / 2.4) - 0.055;
}

// The built-in albedo, a warm grey brightened with the height; twin of
// shade::default_albedo.
fn sz_default_albedo(z: f32) -> vec3<f32> {
    let bright = 0.6 + 0.4 * clamp(z, 0.0, 1.0);
    return vec3<f32>(0.78 * bright, 0.72 * bright, 0.64 * bright);
}

// Blinn-Phong with albedo, exponent and light visibility; twin of
// shade::shade_lit. `view` points from the hit to the eye.
fn sz_shade_lit(normal: vec3<f32>, view: vec3<f32>, light: SzLight, albedo: vec3<f32>, shininess: f32, visibility: f32) -> vec3<f32> {
    let l = light.dir.xyz;
    let m = light.material;
    let ndl = max(dot(normal, l), 0.0);
    let h = sz_normalize_vec(l + view);
    var spec = 0.0;
    if ndl > 0.0 {
        spec = pow(max(dot(normal, h), 0.0), shininess);
    }
    return albedo * (m.x + m.y * ndl * visibility) + vec3<f32>(m.z * spec * visibility);
}

// Blinn-Phong with the built-in albedo, unshadowed; twin of shade::shade.
fn sz_shade(normal: vec3<f32>, view: vec3<f32>, light: SzLight, z: f32) -> vec3<f32> {
    return sz_shade_lit(normal, view, light, sz_default_albedo(z), light.material.w, 1.0);
}

#ifdef ROUGHNESS_MAP
// Blinn-Phong exponent of a roughness; twin of shade::roughness_shininess
// (SZ_MIN_ROUGHNESS is shade::MIN_ROUGHNESS).
fn sz_roughness_shininess(r_in: f32) -> f32 {
    let r = clamp(r_in, SZ_MIN_ROUGHNESS, 1.0);
    let r2 = r * r;
    let r4 = r2 * r2;
    return max(2.0 / r4 - 2.0, 1.0);
}
#endif
#ifdef ALBEDO
// Material texel (i, j) resolved by the border mode; twin of Material::texel
// (the host's hooks sz_material_texel and sz_material_size).
fn sz_material_texel_at(surf: SzSurface, i: i32, j: i32) -> vec4<f32> {
    let n = sz_material_size();
    return sz_material_texel(sz_resolve_index(i, n.x), sz_resolve_index(j, n.y));
}

// Bilinear material sample at (s, t) on the material's own grid; twin of
// Material::sample.
fn sz_material_at(surf: SzSurface, s: f32, t: f32) -> vec4<f32> {
    let size = vec2<f32>(sz_material_size());
    let x = s * size.x - 0.5;
    let y = t * size.y - 0.5;
    let x0 = floor(x);
    let y0 = floor(y);
    let fx = x - x0;
    let fy = y - y0;
    let i0 = i32(x0);
    let j0 = i32(y0);
    let a = sz_material_texel_at(surf, i0, j0);
    let b = sz_material_texel_at(surf, i0 + 1, j0);
    let c = sz_material_texel_at(surf, i0, j0 + 1);
    let d = sz_material_texel_at(surf, i0 + 1, j0 + 1);
    var out: vec4<f32>;
    for (var k = 0; k < 4; k++) {
        out[k] = sz_lerp(sz_lerp(a[k], b[k], fx), sz_lerp(c[k], d[k], fx), fy);
    }
    return out;
}
#endif
#endif
#ifdef VIEW_STEPS
// Black → red → yellow → white; twin of render.rs `ramp`.
fn sz_ramp(x_in: f32) -> vec4<f32> {
    let x = clamp(x_in, 0.0, 1.0) * 3.0;
    return vec4<f32>(min(x, 1.0), clamp(x - 1.0, 0.0, 1.0), clamp(x - 2.0, 0.0, 1.0), 1.0);
}
#endif
// Colour of an in-prism pixel; misses reach here only for the views that draw
// them (steps, hits). Twin of the per-pixel colour of render_cpu.
// `march`: the draw's marcher parameters (the shadow rays' spacing and skips);
// `depth`: the depth the hit writes (render::hit_depth).
fn sz_pixel_colour(res: SzMarchResult, r: SzPrismRay, surf: SzSurface, cam: SzCamera, light: SzLight, scales: SzDebugScales, march: SzMarchParams, depth: f32) -> vec4<f32> {
    return sz_view_out(sz_pixel_view_colour(res, r, surf, cam, light, scales, march, depth));
}

// The colour of sz_pixel_colour before the output encoding of debug views.
fn sz_pixel_view_colour(res: SzMarchResult, r: SzPrismRay, surf: SzSurface, cam: SzCamera, light: SzLight, scales: SzDebugScales, march: SzMarchParams, depth: f32) -> vec4<f32> {
#ifdef VIEW_HITS
    if res.capped {
        return SZ_CAP_COLOUR;
    }
    if res.hit {
        return vec4<f32>(1.0, 1.0, 1.0, 1.0);
    }
    return SZ_MISS_GREY;
#endif
#ifdef VIEW_STEPS
    return sz_ramp(f32(res.iterations) / scales.steps);
#endif
#ifdef VIEW_DEPTH
    var x = 0.0;
    if scales.depth_range.y > scales.depth_range.x {
        x = (depth - scales.depth_range.x) / (scales.depth_range.y - scales.depth_range.x);
    }
    let g = 1.0 - x;
    return vec4<f32>(g, g, g, 1.0);
#endif
#ifdef VIEW_NORMAL
    let n = sz_normal_at(surf, res.point.x, res.point.y);
    return vec4<f32>(n * 0.5 + 0.5, 1.0);
#endif
#ifdef VIEW_SHADED
    // (s, t, up) normal → world: the y mirror of world_to_prism negates t
    // (twin of camera::stu_normal_to_world).
    let n_stu = sz_normal_at(surf, res.point.x, res.point.y);
    let n = vec3<f32>(n_stu.x, -n_stu.y, n_stu.z);
    // View vector: the prism direction back in world units, reversed.
    let s = cam.prism_scale.xyz;
    let dw = sz_normalize_vec(vec3<f32>(-r.dir.x / s.x, -r.dir.y / s.y, -r.dir.z / s.z));
    var albedo = sz_default_albedo(res.point.z);
    var shininess = light.material.w;
#ifdef ALBEDO
    let m = sz_material_at(surf, res.point.x, res.point.y);
    albedo = m.xyz;
#ifdef ROUGHNESS_MAP
    shininess = sz_roughness_shininess(m.w);
#endif
#endif
    var vis = 1.0;
#ifdef SHADOWS
    vis = sz_hit_visibility(surf, light, march, res.point, n);
#endif
    let c = sz_shade_lit(n, dw, light, albedo, shininess, vis);
    return sz_shaded_out(c);
#endif
}
