// Rays in prism coordinates. Twin of crates/view/src/ray.rs (PrismRay::clip)
// and of Camera::pixel_ray in crates/view/src/camera.rs (keep in sync).

// A ray clipped to the prism [0,1]³: P(α) = entry + α·dir, α ∈ [0, alpha_exit].
// Twin of PrismRay (plus `valid`, the CPU's Option).
struct PrismRay {
    entry: vec3<f32>,
    dir: vec3<f32>,
    alpha_exit: f32,
    valid: bool,
}

// Larger than any slab distance inside the prism; stands for the CPU's
// initial f32::INFINITY (WGSL has no infinity literal). With |dir| = 1 at
// least one component is non-zero, so t_far always ends finite, as on the CPU.
const SLAB_FAR: f32 = 3.0e38;

// Point at parameter alpha; twin of PrismRay::at.
fn ray_at(r: PrismRay, alpha: f32) -> vec3<f32> {
    return vec3<f32>(r.entry.x + alpha * r.dir.x, r.entry.y + alpha * r.dir.y, r.entry.z + alpha * r.dir.z);
}

// Clips origin + τ·dir (τ ≥ 0) to the unit cube; twin of PrismRay::clip.
// A zero direction component gives no slab (compared, never multiplied).
// The z slab is [PRISM_FLOOR, 1]: a hair below the floor so that a ray reaching
// a height-0 surface is still inside when it does (twin of ray.rs PRISM_FLOOR).
const PRISM_FLOOR: f32 = -9.5367431640625e-7;

fn prism_entry_exit(origin: vec3<f32>, dir_in: vec3<f32>) -> PrismRay {
    var r: PrismRay;
    r.valid = false;
    let len = sqrt(dir_in.x * dir_in.x + dir_in.y * dir_in.y + dir_in.z * dir_in.z);
    if !(len > 0.0) {
        return r;
    }
    let d = vec3<f32>(dir_in.x / len, dir_in.y / len, dir_in.z / len);
    var t_near = 0.0;
    var t_far = SLAB_FAR;
    // The slab that sets t_near: the face the ray enters by (3: none, the
    // origin is inside); twin of entry_axis in PrismRay::clip.
    var entry_axis = 3;
    let lower = vec3<f32>(0.0, 0.0, PRISM_FLOOR);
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
    // PRISM_FLOOR margin when the eye is far away in prism units).
    var a_exit = SLAB_FAR;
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
fn unproject(nx: f32, ny: f32, z: f32) -> vec3<f32> {
    let m = params.inv_view_proj;
    var v: vec4<f32>;
    for (var r = 0; r < 4; r++) {
        v[r] = m[0][r] * nx + m[1][r] * ny + m[2][r] * z + m[3][r];
    }
    return vec3<f32>(v.x / v.w, v.y / v.w, v.z / v.w);
}

// The prism ray through a pixel centre (px + 0.5, py + 0.5); twin of
// Camera::pixel_ray + camera::prism_ray: NDC from the centre, near and far
// points unprojected, world → prism scaling, then the slab clip.
fn pixel_ray(centre: vec2<f32>) -> PrismRay {
    let nx = (centre.x / params.viewport.x) * 2.0 - 1.0;
    let ny = 1.0 - (centre.y / params.viewport.y) * 2.0;
    let near = unproject(nx, ny, 0.0);
    let far = unproject(nx, ny, 1.0);
    let k = params.prism_scale.xyz;
    let origin = vec3<f32>(near.x * k.x, near.y * k.y, near.z * k.z);
    let d = vec3<f32>(far.x - near.x, far.y - near.y, far.z - near.z);
    return prism_entry_exit(origin, vec3<f32>(d.x * k.x, d.y * k.y, d.z * k.z));
}
