#define_import_path safezone::ray
#import safezone::constants::{SZ_PRISM_FLOOR}

// Rays in prism coordinates. Twin of crates/view/src/ray.rs (PrismRay::clip)
// and of Camera::pixel_ray in crates/view/src/camera.rs (keep in sync).
// Library file: every name starts with `sz_`; the camera comes as an argument.

// The per-pixel part of a camera; twin of `SzCamera` in
// crates/view/src/gpu/uniforms.rs (#[repr(C)], keep in sync).
struct SzCamera {
    // Clip → prism-local world (Camera::inv_view_proj, model transform folded in).
    inv_view_proj: mat4x4<f32>,
    // World → prism scaling (1, −W/H, 1/depth) (camera::world_to_prism); w unused.
    prism_scale: vec4<f32>,
    // The host's viewport rectangle in framebuffer pixels: origin (xy), image
    // size (zw). Hosts pass sz_pixel_ray etc. the pixel position relative to
    // the origin (sz_viewport_pixel).
    viewport: vec4<f32>,
    // NDC depths the pixel rays are unprojected from (xy: Camera::ray_ndc;
    // [0, 1] standard, [1, ·] reverse Z, a finite stand-in for an infinite far
    // plane); zw unused.
    ray_ndc: vec4<f32>,
}

// A fragment's position relative to the viewport's origin: the image pixel
// centre (px + 0.5, py + 0.5), exact (integer origin, half-integer centres).
fn sz_viewport_pixel(cam: SzCamera, frag_xy: vec2<f32>) -> vec2<f32> {
    return vec2<f32>(frag_xy.x - cam.viewport.x, frag_xy.y - cam.viewport.y);
}

// The world points (near, far) the ray through image position `centre` is
// unprojected from; twin of the unprojection in Camera::pixel_ray.
struct SzWorldRay {
    near: vec3<f32>,
    far: vec3<f32>,
}

fn sz_pixel_world_ray(cam: SzCamera, centre: vec2<f32>) -> SzWorldRay {
    let nx = (centre.x / cam.viewport.z) * 2.0 - 1.0;
    let ny = 1.0 - (centre.y / cam.viewport.w) * 2.0;
    return SzWorldRay(
        sz_unproject(cam.inv_view_proj, nx, ny, cam.ray_ndc.x),
        sz_unproject(cam.inv_view_proj, nx, ny, cam.ray_ndc.y));
}

// A ray clipped to the prism [0,1]³: P(α) = entry + α·dir, α ∈ [0, alpha_exit].
// Twin of PrismRay (plus `valid`, the CPU's Option).
struct SzPrismRay {
    entry: vec3<f32>,
    dir: vec3<f32>,
    alpha_exit: f32,
    valid: bool,
}

// Larger than any slab distance inside the prism; stands for the CPU's
// initial f32::INFINITY (WGSL has no infinity literal). With |dir| = 1 at
// least one component is non-zero, so t_far always ends finite, as on the CPU.
const SZ_SLAB_FAR: f32 = 3.0e38;

// Point at parameter alpha; twin of PrismRay::at.
fn sz_ray_at(r: SzPrismRay, alpha: f32) -> vec3<f32> {
    return vec3<f32>(r.entry.x + alpha * r.dir.x, r.entry.y + alpha * r.dir.y, r.entry.z + alpha * r.dir.z);
}

// Clips origin + τ·dir (τ ≥ 0) to the unit cube; twin of PrismRay::clip.
// A zero direction component gives no slab (compared, never multiplied).
// The z slab is [SZ_PRISM_FLOOR, 1]: a hair below the floor so that a ray
// reaching a height-0 surface is still inside when it does (SZ_PRISM_FLOOR is
// ray::PRISM_FLOOR, written into the composed source from the Rust value).

fn sz_prism_entry_exit(origin: vec3<f32>, dir_in: vec3<f32>) -> SzPrismRay {
    var r: SzPrismRay;
    r.valid = false;
    let len = sqrt(dir_in.x * dir_in.x + dir_in.y * dir_in.y + dir_in.z * dir_in.z);
    if !(len > 0.0) {
        return r;
    }
    let d = vec3<f32>(dir_in.x / len, dir_in.y / len, dir_in.z / len);
    var t_near = 0.0;
    var t_far = SZ_SLAB_FAR;
    // The slab that sets t_near: the face the ray enters by (3: none, the
    // origin is inside); twin of entry_axis in PrismRay::clip.
    var entry_axis = 3;
    let lower = vec3<f32>(0.0, 0.0, SZ_PRISM_FLOOR);
    for (var k = 0; k < 3; k++) {
        if d[k] == 0.0 {
            if origin[k] < lower[k] || origin[k] > 1.0 {
                return r;
            }
            continue;
        }
        let inv = 1.0 / d[k];
        let a = (lower[k] - origin[k]) * inv;
        let b = (1.0 - origin[k]) * inv;
        let lo = select(b, a, a < b);
        let hi = select(a, b, a < b);
        if lo > t_near {
            t_near = lo;
            entry_axis = k;
        }
        t_far = min(t_far, hi);
    }
    if !(t_near <= t_far) {
        return r;
    }
    let e = vec3<f32>(origin.x + t_near * d.x, origin.y + t_near * d.y, origin.z + t_near * d.z);
    r.entry = clamp(e, lower, vec3<f32>(1.0));
    // E exactly on its entry face (twin of PrismRay::clip; design §6).
    if entry_axis < 3 {
        r.entry[entry_axis] = select(1.0, lower[entry_axis], d[entry_axis] > 0.0);
    }
    r.dir = d;
    // α_X measured from E (twin of PrismRay::clip: t_far − t_near loses the
    // SZ_PRISM_FLOOR margin when the eye is far away in prism units).
    var a_exit = SZ_SLAB_FAR;
    for (var k = 0; k < 3; k++) {
        if d[k] != 0.0 {
            let bound = select(lower[k], 1.0, d[k] > 0.0);
            a_exit = min(a_exit, (bound - r.entry[k]) / d[k]);
        }
    }
    r.alpha_exit = max(a_exit, 0.0);
    r.valid = true;
    return r;
}

// Clip → world of the NDC point (nx, ny, z); twin of the unprojection in
// Camera::pixel_ray: each row summed left to right, M column-major.
fn sz_unproject(m: mat4x4<f32>, nx: f32, ny: f32, z: f32) -> vec3<f32> {
    var v: vec4<f32>;
    for (var r = 0; r < 4; r++) {
        v[r] = m[0][r] * nx + m[1][r] * ny + m[2][r] * z + m[3][r];
    }
    return vec3<f32>(v.x / v.w, v.y / v.w, v.z / v.w);
}

// The prism ray through a pixel centre (px + 0.5, py + 0.5); twin of
// Camera::pixel_ray + camera::prism_ray: NDC from the centre, near and far
// points unprojected, world → prism scaling, then the slab clip.
fn sz_pixel_ray(cam: SzCamera, centre: vec2<f32>) -> SzPrismRay {
    let wr = sz_pixel_world_ray(cam, centre);
    let near = wr.near;
    let far = wr.far;
    let k = cam.prism_scale.xyz;
    let origin = vec3<f32>(near.x * k.x, near.y * k.y, near.z * k.z);
    let d = vec3<f32>(far.x - near.x, far.y - near.y, far.z - near.z);
    return sz_prism_entry_exit(origin, vec3<f32>(d.x * k.x, d.y * k.y, d.z * k.z));
}
