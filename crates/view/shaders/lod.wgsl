#define_import_path safezone::lod
#import safezone::constants::{SZ_FAR, SZ_MAX_LOD_LEVELS}
#import safezone::ray::{SzCamera, sz_pixel_world_ray}
#import safezone::surface::{SzSurface}

// Level of detail: which mip level a pixel's ray marches. Twin of
// crates/view/src/lod.rs (keep in sync: same names with the `sz_` prefix,
// same f32 operations in the same order; docs/design.md §12). Compiled only
// with the LOD define.
//
// Library file: the camera and surface come as arguments. The footprint is
// measured on the plane z = E_z through the ray's entry point from the lines
// through the pixel centre and its neighbours (+1, 0) and (0, +1): no dpdx,
// whose precision is implementation-defined, no log2/exp2/sqrt, which are
// not correctly rounded in WGSL, so the CPU twin picks the same level from
// the same rays.

// Where the line through pixel position `centre` meets the prism plane
// z = plane_z: (s, t, 1), or (0, 0, 0) when it is parallel to the plane or
// meets it behind the near plane. Twin of lod::lod_plane_point.
fn sz_lod_plane_point(cam: SzCamera, centre: vec2<f32>, plane_z: f32) -> vec3<f32> {
    let wr = sz_pixel_world_ray(cam, centre);
    let near = wr.near;
    let far = wr.far;
    let k = cam.prism_scale.xyz;
    let o = vec3<f32>(near.x * k.x, near.y * k.y, near.z * k.z);
    let d = vec3<f32>((far.x - near.x) * k.x, (far.y - near.y) * k.y, (far.z - near.z) * k.z);
    if !(d.z != 0.0) {
        return vec3<f32>(0.0);
    }
    let tau = (plane_z - o.z) / d.z;
    if !(tau > 0.0 && tau < SZ_FAR) {
        return vec3<f32>(0.0);
    }
    let s = o.x + tau * d.x;
    let t = o.y + tau * d.y;
    if !(abs(s) < SZ_FAR && abs(t) < SZ_FAR) {
        return vec3<f32>(0.0);
    }
    return vec3<f32>(s, t, 1.0);
}

// The pixel's footprint in level-0 texels on the plane z = plane_z:
// max over the two screen axes of the L∞ length of the neighbour offset in
// texels; SZ_FAR when a line misses the plane. Twin of lod::lod_footprint.
fn sz_lod_footprint(cam: SzCamera, centre: vec2<f32>, plane_z: f32, size: vec2<f32>) -> f32 {
    let p0 = sz_lod_plane_point(cam, centre, plane_z);
    let p1 = sz_lod_plane_point(cam, vec2<f32>(centre.x + 1.0, centre.y), plane_z);
    let p2 = sz_lod_plane_point(cam, vec2<f32>(centre.x, centre.y + 1.0), plane_z);
    if p0.z == 0.0 || p1.z == 0.0 || p2.z == 0.0 {
        return SZ_FAR;
    }
    let ax = max(abs(p1.x - p0.x) * size.x, abs(p1.y - p0.y) * size.y);
    let ay = max(abs(p2.x - p0.x) * size.x, abs(p2.y - p0.y) * size.y);
    let fp = max(ax, ay);
    if !(fp < SZ_FAR) {
        return SZ_FAR;
    }
    return fp;
}

// The largest L ≤ levels − 1 with footprint·scale ≥ 2^L (0 below 2 or for
// NaN), at most SZ_MAX_LOD_LEVELS iterations. Twin of lod::lod_level.
fn sz_lod_level(footprint: f32, scale: f32, levels: u32) -> u32 {
    let x = footprint * scale;
    let top = clamp(levels, 1u, SZ_MAX_LOD_LEVELS) - 1u;
    var level = 0u;
    var next = 2.0;
    while level < top && x >= next {
        level += 1u;
        next *= 2.0;
    }
    return level;
}

// The scalars of mip level `level` of `surf`: the size max(1, ⌊W/2^L⌋) ×
// max(1, ⌊H/2^L⌋) (design §9; δ is in prism units, the same at every level).
// Twin of Surface::level (whose level surfaces have these sizes).
fn sz_lod_surface(surf: SzSurface, level: u32) -> SzSurface {
    var out = surf;
    let w = max(surf.size_i.x >> level, 1);
    let h = max(surf.size_i.y >> level, 1);
    out.size_i = vec2<i32>(w, h);
    out.size = vec2<f32>(f32(w), f32(h));
    return out;
}
