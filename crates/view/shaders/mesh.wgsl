#import safezone::constants::{SZ_BVH_STACK, SZ_FACE_BASE, SZ_FACE_EPS, SZ_FACE_LID, SZ_FACE_SIDE, SZ_HIT_FLAG_CAPPED, SZ_HIT_FLAG_HIT, SZ_HIT_FLAG_RAY, SZ_HIT_FLAG_WALL, SZ_MAX_WALK_SEGMENTS, SZ_NO_NEIGHBOUR, SZ_NO_START, SZ_PRISM_FLOOR, SZ_SAME_POINT}
#import safezone::light::{SzLight}
#import safezone::march::{sz_march}
#import safezone::march_common::{SzMarchParams}
#import safezone::ray::{SzCamera, SzPrismRay, sz_pixel_world_ray, sz_viewport_pixel}
#import safezone::shade::{SZ_CAP_COLOUR, SZ_MISS_GREY, SzDebugScales, sz_normal_at, sz_normalize_vec, sz_ramp, sz_shade, sz_shaded_out, sz_view_out}
#import safezone::surface::{SzSurface, sz_height_bilinear}

// The mesh host: displaced triangle meshes (docs/meshes.md §6). A second host
// of the WGSL library (surface.wgsl, ray.wgsl, march*.wgsl, shade.wgsl),
// composed only for mesh draws (view::gpu::mesh::MeshVariant): the mesh's
// buffers are declared here and nowhere else. Two draws: vs_shell rasterizes
// the prisms' faces (front faces; a fragment walks from its own face and
// ends where the ray leaves the shell, the depth test resolves), vs_main the
// padded root box of the prism hierarchy (back faces: one fragment per
// covered pixel that searches, the eye may be inside); every fragment walks
// the ray of its own pixel centre. Twin of crates/view/src/mesh/walk.rs (keep in sync): the same
// functions (sz_ prefix), loops, caps and f32 operations in the same order.
//
// Bindings (group 0): declared by the composer from the binding table,
// crates/view/src/wgsl/bindings.rs (numbers, types, which variants have them).
//
// SZ_MAX_WALK_SEGMENTS, SZ_BVH_STACK, SZ_FACE_EPS, SZ_SAME_POINT,
// SZ_NO_NEIGHBOUR, SZ_HIT_FLAG_WALL and the face codes are walk.rs's
// constants, written into the composed source from the Rust values.

// One prism; twin of `GpuPrism` in crates/view/src/mesh/walk.rs.
struct SzMeshPrism {
    // Base vertices (xyz).
    v: array<vec4<f32>, 3>,
    // Lid offsets D·n_i (xyz).
    a: array<vec4<f32>, 3>,
    // Texture coordinates × uv scale.
    uv: array<vec2<f32>, 3>,
    // The triangle's index in the mesh.
    triangle: u32,
    _pad: u32,
    // Per side: neighbour | side << 24 | flip << 26, or SZ_NO_NEIGHBOUR.
    neighbour: vec4<u32>,
}

// A prism's shading frame; twin of `GpuPrismFrame`.
struct SzMeshFrame {
    // Vertex normals (xyz).
    n: array<vec4<f32>, 3>,
    // Vertex tangents (xyz) and bitangent sign (w).
    t: array<vec4<f32>, 3>,
}

// A hierarchy node; twin of `GpuBvhNode`.
struct SzBvhNode {
    lo: vec3<f32>,
    // Leaf: first prism; inner: first child.
    first: u32,
    hi: vec3<f32>,
    // Leaf: prism count; inner: 0.
    count: u32,
}

// One pixel of the mesh hit buffer; twin of `GpuMeshHit`.
struct SzMeshHit {
    // t along the unit ray (x), world hit point (yzw).
    hit: vec4<f32>,
    // Texture-space hit (xyz), the depth written (w).
    stu: vec4<f32>,
    // Barycentrics (xyz).
    bary: vec4<f32>,
    // Height fetches, zone fetches, iterations, flags.
    counts: vec4<u32>,
    // Triangle (u32 max for a miss), segments, prism position of the hit, 0.
    ids: vec4<u32>,
}

// Per-draw parameters. Twin of `MeshParams` in crates/view/src/gpu/mesh.rs
// (#[repr(C)], bytemuck): the naga test checks the layout.
struct MeshParams {
    // World → clip (rasterizing the box, writing the hit depth).
    view_proj: mat4x4<f32>,
    // Clip → world (inv_view_proj) and the viewport; prism_scale unused.
    camera: SzCamera,
    surface: SzSurface,
    march: SzMarchParams,
    light: SzLight,
    scales: SzDebugScales,
    // The rasterized box (the root box, padded; xyz).
    box_lo: vec4<f32>,
    box_hi: vec4<f32>,
    // Shell draws: x = 1 when the bases are rasterized too (a shell with a
    // border); yzw unused.
    shell: vec4<u32>,
}


// The texel hooks are the library's defaults (safezone::hooks, hooks.wgsl).

// ------------------------------------------------------------ f32 vectors
fn sz_dot3(a: vec3<f32>, b: vec3<f32>) -> f32 {
    return a.x * b.x + a.y * b.y + a.z * b.z;
}

fn sz_cross3(a: vec3<f32>, b: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
}

// ------------------------------------------------------------- crossings
struct SzCrossing {
    t: f32,
    face: u32,
    bary: vec3<f32>,
    h: f32,
    enter: bool,
}

fn sz_no_crossing() -> SzCrossing {
    return SzCrossing(0.0, 0u, vec3<f32>(0.0), 0.0, false);
}

struct SzTri {
    ok: bool,
    t: f32,
    b1: f32,
    b2: f32,
    det: f32,
}

// Möller–Trumbore with SZ_FACE_EPS; twin of walk::ray_triangle.
fn sz_ray_triangle(o: vec3<f32>, d: vec3<f32>, p0: vec3<f32>, p1: vec3<f32>, p2: vec3<f32>) -> SzTri {
    var r = SzTri(false, 0.0, 0.0, 0.0, 0.0);
    let e1 = p1 - p0;
    let e2 = p2 - p0;
    let pv = sz_cross3(d, e2);
    let det = sz_dot3(e1, pv);
    let scale = sqrt(sz_dot3(e1, e1)) * sqrt(sz_dot3(e2, e2));
    if !(abs(det) > 1.0e-7 * scale) {
        return r;
    }
    let inv = 1.0 / det;
    let tv = o - p0;
    let b1 = sz_dot3(tv, pv) * inv;
    let qv = sz_cross3(tv, e1);
    let b2 = sz_dot3(d, qv) * inv;
    let t = sz_dot3(e2, qv) * inv;
    if !(b1 >= -SZ_FACE_EPS && b2 >= -SZ_FACE_EPS && b1 + b2 <= 1.0 + SZ_FACE_EPS && t >= 0.0) {
        return r;
    }
    var c1 = max(b1, 0.0);
    var c2 = max(b2, 0.0);
    let sum = c1 + c2;
    if sum > 1.0 {
        c1 = c1 / sum;
        c2 = c2 / sum;
    }
    return SzTri(true, t, c1, c2, det);
}

struct SzRoots {
    n: u32,
    r: vec2<f32>,
}

// Twin of walk::quadratic_roots.
fn sz_quadratic_roots(a: f32, b: f32, c: f32) -> SzRoots {
    let scale = max(max(abs(a), abs(b)), abs(c));
    if !(scale > 0.0) || !(scale < 3.0e38) {
        return SzRoots(0u, vec2<f32>(0.0));
    }
    if abs(a) <= 1.0e-10 * scale {
        if abs(b) > 1.0e-30 {
            return SzRoots(1u, vec2<f32>(-c / b, 0.0));
        }
        return SzRoots(0u, vec2<f32>(0.0));
    }
    let disc = b * b - 4.0 * a * c;
    if disc < 0.0 {
        return SzRoots(0u, vec2<f32>(0.0));
    }
    let sgn = select(-1.0, 1.0, b >= 0.0);
    let q = -0.5 * (b + sgn * sqrt(disc));
    if q == 0.0 {
        return SzRoots(1u, vec2<f32>(0.0));
    }
    return SzRoots(2u, vec2<f32>(c / q, q / a));
}

struct SzSide {
    n: u32,
    t: vec2<f32>,
    u: vec2<f32>,
    h: vec2<f32>,
    enter: vec2<u32>,
}

// Side patch crossings; twin of walk::ray_side.
fn sz_ray_side(o: vec3<f32>, d: vec3<f32>, vi: vec3<f32>, vj: vec3<f32>, ai: vec3<f32>, aj: vec3<f32>) -> SzSide {
    var out = SzSide(0u, vec2<f32>(0.0), vec2<f32>(0.0), vec2<f32>(0.0), vec2<u32>(0u));
    var helper = vec3<f32>(0.0, 0.0, 1.0);
    if abs(d.x) < 0.6 {
        helper = vec3<f32>(1.0, 0.0, 0.0);
    } else if abs(d.y) < 0.6 {
        helper = vec3<f32>(0.0, 1.0, 0.0);
    }
    let c = sz_cross3(d, helper);
    let cl = sqrt(sz_dot3(c, c));
    let p1 = vec3<f32>(c.x / cl, c.y / cl, c.z / cl);
    let p2 = sz_cross3(d, p1);
    let q0 = vi - o;
    let q1 = vj - vi;
    let q3 = aj - ai;
    let a1 = sz_dot3(p1, q0);
    let b1 = sz_dot3(p1, q1);
    let c1 = sz_dot3(p1, ai);
    let d1 = sz_dot3(p1, q3);
    let a2 = sz_dot3(p2, q0);
    let b2 = sz_dot3(p2, q1);
    let c2 = sz_dot3(p2, ai);
    let d2 = sz_dot3(p2, q3);
    let qa = b2 * d1 - d2 * b1;
    let qb = a2 * d1 + b2 * c1 - c2 * b1 - d2 * a1;
    let qc = a2 * c1 - c2 * a1;
    let roots = sz_quadratic_roots(qa, qb, qc);
    for (var r = 0u; r < roots.n; r++) {
        let u0 = roots.r[r];
        if !(u0 >= -SZ_FACE_EPS && u0 <= 1.0 + SZ_FACE_EPS) {
            continue;
        }
        let den1 = c1 + u0 * d1;
        let den2 = c2 + u0 * d2;
        var h0: f32;
        if abs(den1) >= abs(den2) {
            h0 = -(a1 + u0 * b1) / den1;
        } else {
            h0 = -(a2 + u0 * b2) / den2;
        }
        if !(h0 >= -SZ_FACE_EPS && h0 <= 1.0 + SZ_FACE_EPS) {
            continue;
        }
        let u = clamp(u0, 0.0, 1.0);
        let h = clamp(h0, 0.0, 1.0);
        let q = (vi + q1 * u) + (ai * h + q3 * (u * h));
        let t = sz_dot3(q - o, d);
        if !(t >= 0.0) {
            continue;
        }
        let qu = q1 + q3 * h;
        let qh = ai + q3 * u;
        out.t[out.n] = t;
        out.u[out.n] = u;
        out.h[out.n] = h;
        out.enter[out.n] = u32(sz_dot3(d, sz_cross3(qu, qh)) < 0.0);
        out.n += 1u;
    }
    return out;
}

struct SzCrossings {
    n: u32,
    xs: array<SzCrossing, 8>,
}

struct SzFaceCrossings {
    n: u32,
    x0: SzCrossing,
    x1: SzCrossing,
}

// The crossings (at most two) with one face; twin of walk::face_crossings.
fn sz_face_crossings(pr: SzMeshPrism, o: vec3<f32>, d: vec3<f32>, face: u32) -> SzFaceCrossings {
    var out = SzFaceCrossings(0u, sz_no_crossing(), sz_no_crossing());
    if face == SZ_FACE_BASE || face == SZ_FACE_LID {
        let hf = select(0.0, 1.0, face == SZ_FACE_LID);
        let p0 = pr.v[0].xyz + pr.a[0].xyz * hf;
        let p1 = pr.v[1].xyz + pr.a[1].xyz * hf;
        let p2 = pr.v[2].xyz + pr.a[2].xyz * hf;
        let tri = sz_ray_triangle(o, d, p0, p1, p2);
        if tri.ok {
            var enter = tri.det < 0.0;
            if face == SZ_FACE_LID {
                enter = tri.det > 0.0;
            }
            out.x0 = SzCrossing(tri.t, face, vec3<f32>(1.0 - tri.b1 - tri.b2, tri.b1, tri.b2), hf, enter);
            out.n = 1u;
        }
        return out;
    }
    let k = face - SZ_FACE_SIDE;
    let j = (k + 1u) % 3u;
    let side = sz_ray_side(o, d, pr.v[k].xyz, pr.v[j].xyz, pr.a[k].xyz, pr.a[j].xyz);
    out.n = side.n;
    var bary = vec3<f32>(0.0);
    if side.n > 0u {
        bary[k] = 1.0 - side.u[0];
        bary[j] = side.u[0];
        out.x0 = SzCrossing(side.t[0], face, bary, side.h[0], side.enter[0] == 1u);
    }
    if side.n > 1u {
        bary[k] = 1.0 - side.u[1];
        bary[j] = side.u[1];
        out.x1 = SzCrossing(side.t[1], face, bary, side.h[1], side.enter[1] == 1u);
    }
    return out;
}

// Every crossing with the prism, sorted by (t, face); twin of walk::prism_crossings.
fn sz_prism_crossings(pr: SzMeshPrism, o: vec3<f32>, d: vec3<f32>) -> SzCrossings {
    var out: SzCrossings;
    out.n = 0u;
    for (var face = SZ_FACE_BASE; face < SZ_FACE_SIDE + 3u; face++) {
        let fx = sz_face_crossings(pr, o, d, face);
        if fx.n > 0u {
            out.xs[out.n] = fx.x0;
            out.n += 1u;
        }
        if fx.n > 1u {
            out.xs[out.n] = fx.x1;
            out.n += 1u;
        }
    }
    for (var i = 1u; i < out.n; i++) {
        let x = out.xs[i];
        var j = i;
        while j > 0u && (out.xs[j - 1u].t > x.t || (out.xs[j - 1u].t == x.t && out.xs[j - 1u].face > x.face)) {
            out.xs[j] = out.xs[j - 1u];
            j -= 1u;
        }
        out.xs[j] = x;
    }
    return out;
}

struct SzInterval {
    ok: bool,
    enter: SzCrossing,
    exit: SzCrossing,
}

// Twin of walk::prism_interval.
fn sz_prism_interval(pr: SzMeshPrism, o: vec3<f32>, d: vec3<f32>, t_min: f32) -> SzInterval {
    let c = sz_prism_crossings(pr, o, d);
    var inside = false;
    var enter = sz_no_crossing();
    for (var i = 0u; i < c.n; i++) {
        let x = c.xs[i];
        if !inside {
            if x.enter {
                inside = true;
                enter = x;
            }
        } else if !x.enter {
            inside = false;
            if x.t > t_min {
                return SzInterval(true, enter, x);
            }
        }
    }
    return SzInterval(false, enter, enter);
}

// Whether exit candidate x beats best (found: there is one); twin of the
// choice in walk::prism_exit.
fn sz_exit_better(x: SzCrossing, enter: SzCrossing, tol: f32, found: bool, best: SzCrossing) -> bool {
    if x.enter || !(x.t > enter.t) {
        return false;
    }
    if x.face == enter.face && x.t - enter.t <= tol {
        return false;
    }
    return !found || x.t < best.t;
}

// Twin of walk::prism_exit (ok: false when none): the first leaving
// crossing in (t, face) order, kept while the crossings are made.
fn sz_prism_exit(pr: SzMeshPrism, o: vec3<f32>, d: vec3<f32>, enter: SzCrossing) -> SzInterval {
    let tol = SZ_SAME_POINT * max(enter.t, 1.0);
    var found = false;
    var best = sz_no_crossing();
    for (var face = SZ_FACE_BASE; face < SZ_FACE_SIDE + 3u; face++) {
        let fx = sz_face_crossings(pr, o, d, face);
        if fx.n > 0u && sz_exit_better(fx.x0, enter, tol, found, best) {
            found = true;
            best = fx.x0;
        }
        if fx.n > 1u && sz_exit_better(fx.x1, enter, tol, found, best) {
            found = true;
            best = fx.x1;
        }
    }
    return SzInterval(found, enter, best);
}

// Slab test; twin of walk::box_entry (a negative result: no crossing).
fn sz_box_entry(n: SzBvhNode, o: vec3<f32>, d: vec3<f32>, t_max: f32) -> f32 {
    var t0 = 0.0;
    var t1 = t_max;
    for (var k = 0; k < 3; k++) {
        if d[k] == 0.0 {
            if o[k] < n.lo[k] || o[k] > n.hi[k] {
                return -1.0;
            }
            continue;
        }
        let inv = 1.0 / d[k];
        let a = (n.lo[k] - o[k]) * inv;
        let b = (n.hi[k] - o[k]) * inv;
        t0 = max(t0, min(a, b));
        t1 = min(t1, max(a, b));
    }
    if t0 <= t1 {
        return t0;
    }
    return -1.0;
}

struct SzMeshSearch {
    found: bool,
    prism: u32,
    enter: SzCrossing,
    exit: SzCrossing,
    capped: bool,
}

// The first interval ending after t_min; twin of walk::search.
fn sz_search(o: vec3<f32>, d: vec3<f32>, t_min: f32, t_max: f32) -> SzMeshSearch {
    var best = SzMeshSearch(false, 0u, sz_no_crossing(), sz_no_crossing(), false);
    let count = arrayLength(&nodes);
    var stack: array<u32, SZ_BVH_STACK>;
    var top = 0u;
    if sz_box_entry(nodes[0], o, d, t_max) >= 0.0 {
        stack[0] = 0u;
        top = 1u;
    }
    var guard = 0u;
    while top > 0u && guard < 2u * count + 1u {
        guard += 1u;
        top -= 1u;
        let node = nodes[stack[top]];
        if node.count > 0u {
            for (var p = node.first; p < node.first + node.count; p++) {
                let iv = sz_prism_interval(prisms[p], o, d, t_min);
                if iv.ok {
                    if !best.found || iv.enter.t < best.enter.t || (iv.enter.t == best.enter.t && p < best.prism) {
                        best.found = true;
                        best.prism = p;
                        best.enter = iv.enter;
                        best.exit = iv.exit;
                    }
                }
            }
            continue;
        }
        for (var ci = 0u; ci < 2u; ci++) {
            let c = node.first + ci;
            let t0 = sz_box_entry(nodes[c], o, d, t_max);
            if t0 >= 0.0 {
                if best.found && t0 > best.enter.t {
                    continue;
                }
                if top == SZ_BVH_STACK {
                    best.capped = true;
                    continue;
                }
                stack[top] = c;
                top += 1u;
            }
        }
    }
    return best;
}

// Twin of walk::prism_stu.
fn sz_prism_stu(pr: SzMeshPrism, bary: vec3<f32>, h: f32) -> vec3<f32> {
    return vec3<f32>(
        bary.x * pr.uv[0].x + bary.y * pr.uv[1].x + bary.z * pr.uv[2].x,
        bary.x * pr.uv[0].y + bary.y * pr.uv[1].y + bary.z * pr.uv[2].y,
        h);
}

struct SzWalkEntry {
    prism: u32,
    enter: SzCrossing,
}

// Twin of walk::neighbour_entry.
fn sz_neighbour_entry(exit: SzCrossing, nb: u32) -> SzWalkEntry {
    let k = exit.face - SZ_FACE_SIDE;
    let u = exit.bary[(k + 1u) % 3u];
    let side = (nb >> 24u) & 3u;
    let flip = ((nb >> 26u) & 1u) == 1u;
    var u2 = u;
    if flip {
        u2 = 1.0 - u;
    }
    var bary = vec3<f32>(0.0);
    bary[side] = 1.0 - u2;
    bary[(side + 1u) % 3u] = u2;
    return SzWalkEntry(nb & 0x00FFFFFFu, SzCrossing(exit.t, SZ_FACE_SIDE + side, bary, exit.h, true));
}

struct SzMeshRay {
    o: vec3<f32>,
    d: vec3<f32>,
    len: f32,
}

// Twin of walk::walk_pixel_ray (Camera::pixel_ray, then normalized).
fn sz_mesh_pixel_ray(cam: SzCamera, centre: vec2<f32>) -> SzMeshRay {
    let wr = sz_pixel_world_ray(cam, centre);
    let near = wr.near;
    let far = wr.far;
    let v = vec3<f32>(far.x - near.x, far.y - near.y, far.z - near.z);
    let len = sqrt(sz_dot3(v, v));
    return SzMeshRay(near, vec3<f32>(v.x / len, v.y / len, v.z / len), len);
}

// Twin of walk::mesh_hit_depth.
fn sz_mesh_hit_depth(p: vec3<f32>) -> f32 {
    let m = params.view_proj;
    let z = m[0][2] * p.x + m[1][2] * p.y + m[2][2] * p.z + m[3][2];
    let w = m[0][3] * p.x + m[1][3] * p.y + m[2][3] * p.z + m[3][3];
    return clamp(z / w, 0.0, 1.0);
}

// Where the shell walk of a fragment of `start` (prism << 3 | face)
// begins: the entering crossing of its face and the prism's exit after it,
// else the first interval of the prism, else of a neighbour; twin of
// walk::shell_start (found: false when none).
fn sz_shell_start(o: vec3<f32>, d: vec3<f32>, start: u32) -> SzMeshSearch {
    let p = start >> 3u;
    let face = start & 7u;
    let pr = prisms[p];
    let fx = sz_face_crossings(pr, o, d, face);
    var e = fx.x0;
    var entered = fx.n > 0u && fx.x0.enter;
    if !entered && fx.n > 1u && fx.x1.enter {
        e = fx.x1;
        entered = true;
    }
    if entered {
        let x = sz_prism_exit(pr, o, d, e);
        if x.ok {
            return SzMeshSearch(true, p, e, x.exit, false);
        }
    }
    let iv = sz_prism_interval(pr, o, d, 0.0);
    if iv.ok {
        return SzMeshSearch(true, p, iv.enter, iv.exit, false);
    }
    for (var k = 0u; k < 3u; k++) {
        let nb = pr.neighbour[k];
        if nb != SZ_NO_NEIGHBOUR {
            let q = nb & 0x00FFFFFFu;
            let iq = sz_prism_interval(prisms[q], o, d, 0.0);
            if iq.ok {
                return SzMeshSearch(true, q, iq.enter, iq.exit, false);
            }
        }
    }
    return SzMeshSearch(false, 0u, sz_no_crossing(), sz_no_crossing(), false);
}

// Follows the ray through the prisms, from a search (start = SZ_NO_START) or
// from the rasterized shell face of prism `start` (ends where the ray leaves
// the shell); twin of walk::walk_ray_from.
fn sz_walk(surf: SzSurface, o: vec3<f32>, d: vec3<f32>, t_max: f32, mp: SzMarchParams, start: u32) -> SzMeshHit {
    var shell = start != SZ_NO_START;
    var first = shell;
    var out = SzMeshHit(vec4<f32>(0.0), vec4<f32>(0.0), vec4<f32>(0.0), vec4<u32>(0u), vec4<u32>(0xFFFFFFFFu, 0u, 0u, 0u));
    var flags = 0u;
    var t_min = 0.0;
    var walking = false;
    var cur = 0u;
    var cur_enter = sz_no_crossing();
    var open = false;
    var done = false;
    var seg = 0u;
    while seg < SZ_MAX_WALK_SEGMENTS {
        seg += 1u;
        var prism: u32;
        var enter: SzCrossing;
        var exit: SzCrossing;
        var walked: bool;
        if walking {
            walking = false;
            let iv = sz_prism_exit(prisms[cur], o, d, cur_enter);
            if iv.ok {
                prism = cur;
                enter = cur_enter;
                exit = iv.exit;
                walked = true;
            } else {
                t_min = cur_enter.t;
                open = false;
                continue;
            }
        } else {
            var started = false;
            if first {
                first = false;
                let st = sz_shell_start(o, d, start);
                if st.found {
                    started = true;
                    prism = st.prism;
                    enter = st.enter;
                    exit = st.exit;
                } else {
                    shell = false;
                }
            }
            if !started {
                let s = sz_search(o, d, t_min, t_max);
                if s.capped {
                    flags |= SZ_HIT_FLAG_CAPPED;
                }
                if !s.found {
                    done = true;
                    break;
                }
                prism = s.prism;
                enter = s.enter;
                exit = s.exit;
            }
            walked = false;
        }
        flags |= SZ_HIT_FLAG_RAY;
        out.ids.y += 1u;
        let pr = prisms[prism];
        let e = sz_prism_stu(pr, enter.bary, enter.h);
        var x = sz_prism_stu(pr, exit.bary, exit.h);
        var span = 1.0;
        if exit.face == SZ_FACE_BASE && e.z > 0.0 {
            let lam = (e.z - SZ_PRISM_FLOOR) / (e.z - x.z);
            x = vec3<f32>(e.x + (x.x - e.x) * lam, e.y + (x.y - e.y) * lam, SZ_PRISM_FLOOR);
            span = lam;
        }
        let f0 = e.z - sz_height_bilinear(surf, e.x, e.y);
        if f0 < 0.0 {
            out.counts.x += 1u;
            out.counts.z += 1u;
            if walked && open {
                flags |= SZ_HIT_FLAG_HIT | SZ_HIT_FLAG_WALL;
                out.hit.x = enter.t;
                out.bary = vec4<f32>(enter.bary, 0.0);
                out.stu = vec4<f32>(e, 0.0);
                out.ids.x = pr.triangle;
                out.ids.z = prism;
                done = true;
                break;
            }
            open = false;
        } else {
            open = true;
            let dv = x - e;
            let len = sqrt(dv.x * dv.x + dv.y * dv.y + dv.z * dv.z);
            if len > 0.0 && len < 3.0e38 {
                var ray: SzPrismRay;
                ray.entry = e;
                ray.dir = vec3<f32>(dv.x / len, dv.y / len, dv.z / len);
                ray.alpha_exit = len;
                ray.valid = true;
                let r = sz_march(surf, ray, mp);
                out.counts.x += r.height_fetches;
                out.counts.y += r.zone_fetches;
                out.counts.z += r.iterations;
                if r.capped {
                    flags |= SZ_HIT_FLAG_CAPPED;
                }
                if r.hit {
                    let lam = clamp(r.alpha / len, 0.0, 1.0) * span;
                    flags |= SZ_HIT_FLAG_HIT;
                    out.hit.x = enter.t + lam * (exit.t - enter.t);
                    out.bary = vec4<f32>(
                        enter.bary.x + lam * (exit.bary.x - enter.bary.x),
                        enter.bary.y + lam * (exit.bary.y - enter.bary.y),
                        enter.bary.z + lam * (exit.bary.z - enter.bary.z),
                        0.0);
                    out.stu = vec4<f32>(r.point, 0.0);
                    out.ids.x = pr.triangle;
                    out.ids.z = prism;
                    done = true;
                    break;
                }
            }
        }
        var nb = SZ_NO_NEIGHBOUR;
        if exit.face >= SZ_FACE_SIDE {
            nb = pr.neighbour[exit.face - SZ_FACE_SIDE];
        }
        if nb != SZ_NO_NEIGHBOUR {
            let w = sz_neighbour_entry(exit, nb);
            walking = true;
            cur = w.prism;
            cur_enter = w.enter;
        } else if shell {
            done = true;
            break;
        } else {
            t_min = exit.t;
        }
    }
    if !done {
        flags |= SZ_HIT_FLAG_CAPPED;
    }
    if (flags & SZ_HIT_FLAG_HIT) != 0u {
        let t = out.hit.x;
        out.hit = vec4<f32>(t, o.x + t * d.x, o.y + t * d.y, o.z + t * d.z);
    }
    out.counts.w = flags;
    return out;
}

#ifdef NEEDS_NORMAL
// The world normal at a hit: the map's (s, t, up) normal in the interpolated
// frame (T, B = w·(N × T), N); twin of walk::mesh_world_normal.
fn sz_mesh_world_normal(surf: SzSurface, h: SzMeshHit) -> vec3<f32> {
    let ns = sz_normal_at(surf, h.stu.x, h.stu.y);
    let f = frames[h.ids.z];
    let b = h.bary;
    let n = sz_normalize_vec(f.n[0].xyz * b.x + f.n[1].xyz * b.y + f.n[2].xyz * b.z);
    let t = sz_normalize_vec(f.t[0].xyz * b.x + f.t[1].xyz * b.y + f.t[2].xyz * b.z);
    let sgn = f.t[0].w * b.x + f.t[1].w * b.y + f.t[2].w * b.z;
    let bt = sz_cross3(n, t) * select(1.0, -1.0, sgn < 0.0);
    return sz_normalize_vec(t * ns.x + bt * ns.y + n * ns.z);
}
#endif
// Colour of a pixel whose ray met the shell (misses only for the steps and
// hits views); twin of walk::mesh_colour.
fn sz_mesh_colour(surf: SzSurface, h: SzMeshHit, d: vec3<f32>, depth: f32) -> vec4<f32> {
    return sz_view_out(sz_mesh_view_colour(surf, h, d, depth));
}

// The colour of sz_mesh_colour before the output encoding of debug views.
fn sz_mesh_view_colour(surf: SzSurface, h: SzMeshHit, d: vec3<f32>, depth: f32) -> vec4<f32> {
#ifdef VIEW_HITS
    if (h.counts.w & SZ_HIT_FLAG_CAPPED) != 0u {
        return SZ_CAP_COLOUR;
    }
    if (h.counts.w & SZ_HIT_FLAG_HIT) != 0u {
        return vec4<f32>(1.0, 1.0, 1.0, 1.0);
    }
    return SZ_MISS_GREY;
#endif
#ifdef VIEW_STEPS
    return sz_ramp(f32(h.counts.z) / params.scales.steps);
#endif
#ifdef VIEW_DEPTH
    var x = 0.0;
    let range = params.scales.depth_range;
    if range.y > range.x {
        x = (depth - range.x) / (range.y - range.x);
    }
    let g = 1.0 - x;
    return vec4<f32>(g, g, g, 1.0);
#endif
#ifdef VIEW_NORMAL
    let n = sz_mesh_world_normal(surf, h);
    return vec4<f32>(n * 0.5 + 0.5, 1.0);
#endif
#ifdef VIEW_SHADED
    let n = sz_mesh_world_normal(surf, h);
    let c = sz_shade(n, -d, params.light, h.stu.z);
    return sz_shaded_out(c);
#endif
}

// The box's 8 corners (x, y, z) ∈ {0,1}³, index x | y<<1 | z<<2; 12
// triangles counter-clockwise seen from outside (the quad's PRISM_INDEX).
const SZ_BOX_INDEX = array<u32, 36>(
    4u, 6u, 2u, 4u, 2u, 0u, 1u, 3u, 7u, 1u, 7u, 5u, 1u, 5u, 4u, 1u, 4u, 0u,
    2u, 6u, 7u, 2u, 7u, 3u, 2u, 3u, 1u, 2u, 1u, 0u, 4u, 5u, 7u, 4u, 7u, 6u);

struct SzVertexOut {
    @builtin(position) clip: vec4<f32>,
    // The face this is, prism << 3 | face (shell draws), or SZ_NO_START (the box).
    @location(0) @interpolate(flat) prism: u32,
}

// The box draw: the padded root box, back faces (docs/meshes.md §6).
@vertex
fn vs_main(@builtin(vertex_index) vi: u32) -> SzVertexOut {
    let i = SZ_BOX_INDEX[vi];
    let c = vec3<f32>(f32(i & 1u), f32((i >> 1u) & 1u), f32((i >> 2u) & 1u));
    let lo = params.box_lo.xyz;
    let hi = params.box_hi.xyz;
    let p = lo + (hi - lo) * c;
    return SzVertexOut(params.view_proj * vec4<f32>(p, 1.0), SZ_NO_START);
}

// The shell draw (docs/meshes.md §6, "Shell draws"): instance = prism,
// 8 triangles of it, counter-clockwise seen from outside the prism, front
// faces drawn: 0 the lid; 1 the base (only when params.shell.x = 1); 2..7
// two per side k = (t − 2) / 2, only for a side without a neighbour, split
// along the diagonal that keeps both triangles outside the bilinear patch.
// A face not drawn is a zero-area triangle (no fragment).
@vertex
fn vs_shell(@builtin(vertex_index) vi: u32, @builtin(instance_index) ii: u32) -> SzVertexOut {
    let pr = prisms[ii];
    let tri = vi / 3u;
    let corner = vi % 3u;
    var p = vec3<f32>(0.0);
    var drawn = true;
    var face = SZ_FACE_LID;
    if tri == 0u {
        p = pr.v[corner].xyz + pr.a[corner].xyz;
    } else if tri == 1u {
        let k = (3u - corner) % 3u;
        p = pr.v[k].xyz;
        drawn = params.shell.x == 1u;
        face = SZ_FACE_BASE;
    } else {
        let k = (tri - 2u) / 2u;
        face = SZ_FACE_SIDE + k;
        let j = (k + 1u) % 3u;
        drawn = pr.neighbour[k] == SZ_NO_NEIGHBOUR;
        // The side quad, counter-clockwise seen from outside.
        let p00 = pr.v[k].xyz;
        let p10 = pr.v[j].xyz;
        let p11 = pr.v[j].xyz + pr.a[j].xyz;
        let p01 = pr.v[k].xyz + pr.a[k].xyz;
        // Diagonal p00–p11 keeps both triangles outside the patch iff p01
        // lies on the inner side of the plane of (p00, p10, p11).
        let n1 = sz_cross3(p10 - p00, p11 - p00);
        let first_diagonal = sz_dot3(p01 - p00, n1) <= 0.0;
        var quad = array<vec3<f32>, 6>(p00, p10, p11, p00, p11, p01);
        if !first_diagonal {
            quad = array<vec3<f32>, 6>(p00, p10, p01, p10, p11, p01);
        }
        p = quad[(tri - 2u - 2u * k) * 3u + corner];
    }
    if !drawn {
        return SzVertexOut(vec4<f32>(0.0, 0.0, 0.0, 1.0), SZ_NO_START);
    }
    return SzVertexOut(params.view_proj * vec4<f32>(p, 1.0), (ii << 3u) | face);
}

struct FragOut {
    @location(0) color: vec4<f32>,
#ifdef DEPTH_OUT
    @builtin(frag_depth) depth: f32,
#endif
}

@fragment
#ifdef CONSERVATIVE_DEPTH
#ifdef REVERSE_Z
@early_depth_test(greater_equal)
#else
@early_depth_test(less_equal)
#endif
#endif
fn fs_main(@builtin(position) frag: vec4<f32>, @location(0) @interpolate(flat) start: u32) -> FragOut {
    let surf = params.surface;
    let centre = sz_viewport_pixel(params.camera, frag.xy);
    let ray = sz_mesh_pixel_ray(params.camera, centre);
    var h = sz_walk(surf, ray.o, ray.d, ray.len, params.march, start);
    let is_hit = (h.counts.w & SZ_HIT_FLAG_HIT) != 0u;
    let in_shell = (h.counts.w & SZ_HIT_FLAG_RAY) != 0u;
    var depth = 0.0;
    if is_hit {
        depth = sz_mesh_hit_depth(h.hit.yzw);
        h.stu.w = depth;
    }
#ifdef HIT_BUFFER
    let px = vec2<u32>(centre);
    hits[px.y * u32(params.camera.viewport.z) + px.x] = h;
#endif
    var out: FragOut;
    if !is_hit {
#ifdef VIEW_STEPS
        if in_shell {
            out.color = sz_mesh_colour(surf, h, ray.d, depth);
#ifdef DEPTH_OUT
            out.depth = frag.z;
#endif
            return out;
        }
#endif
#ifdef VIEW_HITS
        if in_shell {
            out.color = sz_mesh_colour(surf, h, ray.d, depth);
#ifdef DEPTH_OUT
            out.depth = frag.z;
#endif
            return out;
        }
#endif
        discard;
    }
    out.color = sz_mesh_colour(surf, h, ray.d, depth);
#ifdef DEPTH_OUT
    out.depth = depth;
#endif
    return out;
}
