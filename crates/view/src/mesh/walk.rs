//! The f32 prism walk: the GPU mesh renderer's loop on the CPU, its referee
//! (`docs/meshes.md` §6). Twin of `shaders/mesh.wgsl` (keep in sync): the
//! same functions under the same names (WGSL with the `sz_` prefix), the same
//! loops with the same caps, the same f32 operations in the same order.
//!
//! * [`WalkScene::new`] flattens a [`MeshScene`] into the storage buffers the
//!   shader reads: the prisms in hierarchy order ([`GpuPrism`]: base
//!   vertices, lid offsets, texture coordinates, the neighbour across each
//!   side), their shading frames ([`GpuPrismFrame`]) and the hierarchy's
//!   nodes ([`GpuBvhNode`], f32 boxes rounded outward and padded).
//! * [`walk_ray`] follows one pixel's ray: a capped-stack hierarchy search
//!   for the first prism interval ([`search`]), the quad's marcher on the
//!   straight texture-space segment of the interval (as `trace.rs`), then,
//!   leaving through a shared side, straight into the neighbour with the
//!   same face point as entry (no new search); leaving through the lid, the
//!   base or a border side, a new search after the exit.
//!
//! Every loop is capped ([`MAX_WALK_SEGMENTS`], [`BVH_STACK`], the marchers'
//! own caps); reaching a cap sets [`HIT_FLAG_CAPPED`]. No NaN leaves: a
//! degenerate crossing is dropped, a zero-length segment is not marched.

// `!(a > b)` is deliberate: it is true when either side is NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use bytemuck::{Pod, Zeroable};

use super::trace::{MeshHit, MeshScene};
use crate::camera::Camera;
use crate::march::{march, MarchParams, Method};
use crate::ray::PRISM_FLOOR;
use crate::{PrismRay, Surface};

/// Most prism segments one ray visits (walk steps and searches together).
pub const MAX_WALK_SEGMENTS: u32 = 256;
/// Depth of the hierarchy search's stack. Median splits give a depth of
/// about `log2(n / 4) + 1` (23 for the 2²² triangles [`super::MAX_TRIANGLES`]
/// allows), and the search keeps at most one pending sibling per level.
pub const BVH_STACK: u32 = 32;
/// No neighbour across a side (a border side, or an edge of more than two triangles).
pub const NO_NEIGHBOUR: u32 = u32::MAX;
/// Tolerance of the crossing tests in the face's own parameters (barycentrics,
/// `u`, `h`): points this far outside a face still count as on it, so that a
/// ray through a shared edge is found by at least one of its faces whatever
/// the f32 rounding (`docs/meshes.md` §6, "f32").
pub const FACE_EPS: f32 = 1.0e-5;
/// A crossing of the entry face within this distance (world units, times
/// `max(1, t)`) of the entry is the entry itself, not an exit.
pub const SAME_POINT: f32 = 1.0e-5;

/// Flag of [`GpuMeshHit::counts`]`[3]`: the ray met the shell (some prism interval).
pub const HIT_FLAG_RAY: u32 = crate::render::HIT_FLAG_RAY;
/// Flag: a hit.
pub const HIT_FLAG_HIT: u32 = crate::render::HIT_FLAG_HIT;
/// Flag: a cap was reached (segments, stack or a marcher's).
pub const HIT_FLAG_CAPPED: u32 = crate::render::HIT_FLAG_CAPPED;
/// Flag: the hit is a seam wall taken at a walked entry (`trace.rs` step 3).
pub const HIT_FLAG_WALL: u32 = 8;

/// Face codes of a crossing.
pub const FACE_BASE: u32 = 0;
/// The lid.
pub const FACE_LID: u32 = 1;
/// Side `k` is `FACE_SIDE + k`.
pub const FACE_SIDE: u32 = 2;

/// One prism as the shader reads it. Twin of `struct SzMeshPrism` in
/// `shaders/mesh.wgsl` (keep in sync; the naga test compares the layouts).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuPrism {
    /// Base vertices (xyz; w = 0).
    pub v: [[f32; 4]; 3],
    /// Lid offsets `D·n_i` (xyz; w = 0).
    pub a: [[f32; 4]; 3],
    /// Texture coordinates × uv scale.
    pub uv: [[f32; 2]; 3],
    /// The triangle's index in the mesh.
    pub triangle: u32,
    /// Padding.
    pub _pad: u32,
    /// Per side `k` (xyz; w unused): the neighbour across it, packed by
    /// [`pack_neighbour`], or [`NO_NEIGHBOUR`].
    pub neighbour: [u32; 4],
}

/// A prism's shading frame. Twin of `struct SzMeshFrame` in `shaders/mesh.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuPrismFrame {
    /// Unit vertex normals (xyz; w = 0).
    pub n: [[f32; 4]; 3],
    /// Unit vertex tangents (xyz) and bitangent sign (w).
    pub t: [[f32; 4]; 3],
}

/// A hierarchy node. Twin of `struct SzBvhNode` in `shaders/mesh.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuBvhNode {
    /// Box minimum (rounded down, padded).
    pub lo: [f32; 3],
    /// Leaf: first prism (in [`WalkScene::prisms`]); inner: first child.
    pub first: u32,
    /// Box maximum (rounded up, padded).
    pub hi: [f32; 3],
    /// Leaf: prism count (≥ 1); inner: 0 (children `first`, `first + 1`).
    pub count: u32,
}

/// One pixel of the mesh hit buffer, written by the shader and by [`walk_ray`].
/// Twin of `struct SzMeshHit` in `shaders/mesh.wgsl`. A pixel whose ray meets
/// no prism has only zero counts and flags (the rest is unspecified).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuMeshHit {
    /// Hit distance `t` along the unit ray from its origin (x), world hit point (yzw).
    pub hit: [f32; 4],
    /// Texture-space hit `(s, t, h)` (xyz) and the depth it writes (w).
    pub stu: [f32; 4],
    /// Barycentrics of the hit in its triangle (xyz); w unused.
    pub bary: [f32; 4],
    /// Height fetches, zone fetches, loop iterations, flags (`HIT_FLAG_*`).
    pub counts: [u32; 4],
    /// Triangle of the hit (`u32::MAX` for a miss), segments marched, the hit's
    /// prism position in [`WalkScene::prisms`] (its shading frame), 0.
    pub ids: [u32; 4],
}

impl GpuMeshHit {
    /// This GPU mesh hit as the CPU reference's record (the twin of the
    /// quad's [`crate::gpu::uniforms::hit_record`]): `α = t / ray_len` on
    /// the camera's ray `o + α·w` (`ray_len` = `|far − near|` of the pixel,
    /// [`walk_pixel_ray`]).
    pub fn record(&self, ray_len: f32) -> MeshHit {
        let g = self;
        let hit = g.is_hit();
        let n = f64::NAN;
        MeshHit {
            in_shell: g.in_shell(),
            hit,
            alpha: if hit {
                g.hit[0] as f64 / ray_len as f64
            } else {
                n
            },
            point: if hit {
                [g.hit[1] as f64, g.hit[2] as f64, g.hit[3] as f64]
            } else {
                [n; 3]
            },
            triangle: if hit { g.ids[0] } else { u32::MAX },
            bary: if hit {
                [g.bary[0] as f64, g.bary[1] as f64, g.bary[2] as f64]
            } else {
                [n; 3]
            },
            stu: if hit {
                [g.stu[0], g.stu[1], g.stu[2]]
            } else {
                [f32::NAN; 3]
            },
            height_fetches: g.counts[0],
            zone_fetches: g.counts[1],
            iterations: g.counts[2],
            segments: g.ids[1],
            capped: g.capped(),
            wall: g.counts[3] & HIT_FLAG_WALL != 0,
        }
    }

    /// The ray met the shell.
    pub fn in_shell(&self) -> bool {
        self.counts[3] & HIT_FLAG_RAY != 0
    }
    /// A hit.
    pub fn is_hit(&self) -> bool {
        self.counts[3] & HIT_FLAG_HIT != 0
    }
    /// A cap was reached.
    pub fn capped(&self) -> bool {
        self.counts[3] & HIT_FLAG_CAPPED != 0
    }
}

/// `n | side << 24 | flip << 26`: the neighbour prism `n` (its position in
/// [`WalkScene::prisms`], below 2²⁴), the side `k'` of it that is the shared
/// face, and whether its edge runs the other way (`u' = 1 − u`).
pub fn pack_neighbour(n: u32, side: u32, flip: bool) -> u32 {
    n | (side << 24) | ((flip as u32) << 26)
}

/// The f32 scene the walk and the shader read (module docs).
#[derive(Debug, Clone)]
pub struct WalkScene {
    /// Prisms in hierarchy order.
    pub prisms: Vec<GpuPrism>,
    /// Their shading frames, same order.
    pub frames: Vec<GpuPrismFrame>,
    /// Hierarchy nodes, root first.
    pub nodes: Vec<GpuBvhNode>,
}

/// `x − pad` rounded down to f32 (`pad > 0`, finite `x`).
fn f32_down(x: f64, pad: f64) -> f32 {
    let y = (x - pad) as f32;
    if (y as f64) > x - pad {
        // One ulp towards −∞.
        if y == 0.0 {
            -f32::from_bits(1)
        } else if y > 0.0 {
            f32::from_bits(y.to_bits() - 1)
        } else {
            f32::from_bits(y.to_bits() + 1)
        }
    } else {
        y
    }
}

/// `x + pad` rounded up to f32.
fn f32_up(x: f64, pad: f64) -> f32 {
    -f32_down(-x, pad)
}

impl WalkScene {
    /// Flattens `scene` (module docs). Boxes are the f64 boxes rounded
    /// outward and padded by `1e-5 ×` the root box's largest side, more than
    /// the f32 rounding of the prism corners and the crossings' [`FACE_EPS`]
    /// reach (`docs/meshes.md` §6).
    pub fn new(scene: &MeshScene) -> WalkScene {
        let (nodes64, order) = scene.bvh.flat();
        let mut position = vec![0u32; order.len()];
        for (p, &k) in order.iter().enumerate() {
            position[k as usize] = p as u32;
        }
        let mesh = &scene.mesh;
        // Edges keyed like MeshScene::shared: both vertices' positions and normals, bit for bit.
        let key = |i: u32| {
            let p = mesh.positions[i as usize].map(f64::to_bits);
            let n = mesh.normals[i as usize].map(f64::to_bits);
            [p[0], p[1], p[2], n[0], n[1], n[2]]
        };
        let mut edges: std::collections::HashMap<_, Vec<(u32, u32, bool)>> =
            std::collections::HashMap::new();
        for (k, t) in mesh.triangles.iter().enumerate() {
            for side in 0..3u32 {
                let (a, b) = (key(t[side as usize]), key(t[(side as usize + 1) % 3]));
                let (lo, hi, forward) = if a <= b { (a, b, true) } else { (b, a, false) };
                edges
                    .entry((lo, hi))
                    .or_default()
                    .push((k as u32, side, forward));
            }
        }
        let mut neighbour = vec![[NO_NEIGHBOUR; 4]; order.len()];
        for list in edges.values() {
            if let [(p, sp, fp), (q, sq, fq)] = list[..] {
                let flip = fp != fq;
                neighbour[p as usize][sp as usize] = pack_neighbour(position[q as usize], sq, flip);
                neighbour[q as usize][sq as usize] = pack_neighbour(position[p as usize], sp, flip);
            }
        }
        let v4 = |v: [f64; 3]| [v[0] as f32, v[1] as f32, v[2] as f32, 0.0];
        let prisms = order
            .iter()
            .map(|&k| {
                let pr = &scene.prisms[k as usize];
                GpuPrism {
                    v: pr.v.map(v4),
                    a: pr.a.map(v4),
                    uv: pr.uv.map(|u| [u[0] as f32, u[1] as f32]),
                    triangle: pr.triangle,
                    _pad: 0,
                    neighbour: neighbour[k as usize],
                }
            })
            .collect();
        let frames = order
            .iter()
            .map(|&k| {
                let t = mesh.triangles[k as usize];
                GpuPrismFrame {
                    n: t.map(|i| v4(mesh.normals[i as usize])),
                    t: t.map(|i| {
                        let g = mesh.tangents[i as usize];
                        [g[0] as f32, g[1] as f32, g[2] as f32, g[3] as f32]
                    }),
                }
            })
            .collect();
        let extent = nodes64.first().map_or(1.0, |(lo, hi, _, _)| {
            (0..3).map(|k| hi[k] - lo[k]).fold(0.0f64, f64::max)
        });
        let pad = 1e-5 * extent.max(1e-3);
        let nodes = nodes64
            .iter()
            .map(|&(lo, hi, first, count)| GpuBvhNode {
                lo: lo.map(|x| f32_down(x, pad)),
                first,
                hi: hi.map(|x| f32_up(x, pad)),
                count,
            })
            .collect();
        WalkScene {
            prisms,
            frames,
            nodes,
        }
    }

    /// The root box (minimum, maximum), or a unit box for an empty scene.
    pub fn root_box(&self) -> ([f32; 3], [f32; 3]) {
        self.nodes
            .first()
            .map_or(([0.0; 3], [1.0; 3]), |n| (n.lo, n.hi))
    }
}

// ------------------------------------------------------------ f32 vectors ---
// Explicit component formulas (the WGSL twin spells them the same way).

fn sub3(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn add3(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn dot3(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross3(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn scale3(a: [f32; 3], s: f32) -> [f32; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

fn xyz(v: [f32; 4]) -> [f32; 3] {
    [v[0], v[1], v[2]]
}

/// A crossing of the ray with a prism face. Twin of `SzCrossing`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Crossing {
    /// Distance along the unit ray.
    pub t: f32,
    /// [`FACE_BASE`], [`FACE_LID`] or [`FACE_SIDE`]` + k`.
    pub face: u32,
    /// Barycentrics of the point.
    pub bary: [f32; 3],
    /// Height fraction of the point.
    pub h: f32,
    /// The ray enters the prism here (it moves against the face's outward normal).
    pub enter: bool,
}

const NO_CROSSING: Crossing = Crossing {
    t: 0.0,
    face: 0,
    bary: [0.0; 3],
    h: 0.0,
    enter: false,
};

/// Möller–Trumbore in f32 with the tolerance [`FACE_EPS`]: `(t, b1, b2, det)`
/// of the ray `o + t·d` (`d` unit) and triangle `(p0, p1, p2)`, barycentrics
/// clamped onto the triangle. `det = −d·((p1 − p0) × (p2 − p0))`. Twin of
/// `sz_ray_triangle`.
pub fn ray_triangle(
    o: [f32; 3],
    d: [f32; 3],
    p0: [f32; 3],
    p1: [f32; 3],
    p2: [f32; 3],
) -> Option<(f32, f32, f32, f32)> {
    let e1 = sub3(p1, p0);
    let e2 = sub3(p2, p0);
    let pv = cross3(d, e2);
    let det = dot3(e1, pv);
    let scale = dot3(e1, e1).sqrt() * dot3(e2, e2).sqrt();
    if !(det.abs() > 1.0e-7 * scale) {
        return None;
    }
    let inv = 1.0 / det;
    let tv = sub3(o, p0);
    let b1 = dot3(tv, pv) * inv;
    let qv = cross3(tv, e1);
    let b2 = dot3(d, qv) * inv;
    let t = dot3(e2, qv) * inv;
    if !(b1 >= -FACE_EPS && b2 >= -FACE_EPS && b1 + b2 <= 1.0 + FACE_EPS && t >= 0.0) {
        return None;
    }
    let mut c1 = b1.max(0.0);
    let mut c2 = b2.max(0.0);
    let sum = c1 + c2;
    if sum > 1.0 {
        c1 /= sum;
        c2 /= sum;
    }
    Some((t, c1, c2, det))
}

/// Real roots of `a x² + b x + c` without cancellation (none when all
/// vanish, one when `a` is negligible). Twin of `sz_quadratic_roots`;
/// returns the count and the roots.
pub fn quadratic_roots(a: f32, b: f32, c: f32) -> (u32, [f32; 2]) {
    let scale = a.abs().max(b.abs()).max(c.abs());
    if !(scale > 0.0) || !(scale < 3.0e38) {
        return (0, [0.0; 2]);
    }
    if a.abs() <= 1.0e-10 * scale {
        if b.abs() > 1.0e-30 {
            return (1, [-c / b, 0.0]);
        }
        return (0, [0.0; 2]);
    }
    let disc = b * b - 4.0 * a * c;
    if disc < 0.0 {
        return (0, [0.0; 2]);
    }
    let sign = if b >= 0.0 { 1.0 } else { -1.0 };
    let q = -0.5 * (b + sign * disc.sqrt());
    if q == 0.0 {
        return (1, [0.0, 0.0]);
    }
    (2, [c / q, q / a])
}

/// Crossings of the unit ray with the side patch over edge `(i, j)`,
/// `Q(u, h) = V_i + u (V_j − V_i) + h a_i + u h (a_j − a_i)`: the f32 form of
/// `prism::ray_bilinear_side` (docs/meshes.md §2), with the tolerance
/// [`FACE_EPS`] on `u` and `h`. Each as `(t, u, h, enter)`; `enter` from
/// the sign of `d · (Q_u × Q_h)` (outward for a counter-clockwise triangle).
/// Twin of `sz_ray_side`.
pub fn ray_side(
    o: [f32; 3],
    d: [f32; 3],
    vi: [f32; 3],
    vj: [f32; 3],
    ai: [f32; 3],
    aj: [f32; 3],
) -> (u32, [(f32, f32, f32, bool); 2]) {
    let mut out = [(0.0f32, 0.0f32, 0.0f32, false); 2];
    let mut n = 0u32;
    let helper = if d[0].abs() < 0.6 {
        [1.0, 0.0, 0.0]
    } else if d[1].abs() < 0.6 {
        [0.0, 1.0, 0.0]
    } else {
        [0.0, 0.0, 1.0]
    };
    let c = cross3(d, helper);
    let cl = dot3(c, c).sqrt();
    let p1 = [c[0] / cl, c[1] / cl, c[2] / cl];
    let p2 = cross3(d, p1);
    let q0 = sub3(vi, o);
    let q1 = sub3(vj, vi);
    let q3 = sub3(aj, ai);
    let (a1, b1, c1, d1) = (dot3(p1, q0), dot3(p1, q1), dot3(p1, ai), dot3(p1, q3));
    let (a2, b2, c2, d2) = (dot3(p2, q0), dot3(p2, q1), dot3(p2, ai), dot3(p2, q3));
    let qa = b2 * d1 - d2 * b1;
    let qb = a2 * d1 + b2 * c1 - c2 * b1 - d2 * a1;
    let qc = a2 * c1 - c2 * a1;
    let (count, roots) = quadratic_roots(qa, qb, qc);
    for &u0 in roots.iter().take(count as usize) {
        if !(-FACE_EPS..=1.0 + FACE_EPS).contains(&u0) {
            continue;
        }
        let den1 = c1 + u0 * d1;
        let den2 = c2 + u0 * d2;
        let h0 = if den1.abs() >= den2.abs() {
            -(a1 + u0 * b1) / den1
        } else {
            -(a2 + u0 * b2) / den2
        };
        if !(-FACE_EPS..=1.0 + FACE_EPS).contains(&h0) {
            continue;
        }
        let u = u0.clamp(0.0, 1.0);
        let h = h0.clamp(0.0, 1.0);
        let q = add3(
            add3(vi, scale3(q1, u)),
            add3(scale3(ai, h), scale3(q3, u * h)),
        );
        let t = dot3(sub3(q, o), d);
        if !(t >= 0.0) {
            continue;
        }
        let qu = add3(q1, scale3(q3, h));
        let qh = add3(ai, scale3(q3, u));
        let enter = dot3(d, cross3(qu, qh)) < 0.0;
        out[n as usize] = (t, u, h, enter);
        n += 1;
    }
    (n, out)
}

/// The crossings (at most two) of the unit ray `o + t·d` with face `face`
/// of prism `pr` (base, lid: Möller–Trumbore; a side: the bilinear patch),
/// roots in the side solver's order. Twin of `sz_face_crossings`.
pub fn face_crossings(pr: &GpuPrism, o: [f32; 3], d: [f32; 3], face: u32) -> (u32, [Crossing; 2]) {
    let mut xs = [NO_CROSSING; 2];
    if face == FACE_BASE || face == FACE_LID {
        let hf = if face == FACE_LID { 1.0 } else { 0.0 };
        let p = |i: usize| add3(xyz(pr.v[i]), scale3(xyz(pr.a[i]), hf));
        if let Some((t, b1, b2, det)) = ray_triangle(o, d, p(0), p(1), p(2)) {
            // det = −d·N: entering the base from below means d·N > 0 (det < 0);
            // entering the lid from above means d·N < 0 (det > 0).
            let enter = if face == FACE_LID {
                det > 0.0
            } else {
                det < 0.0
            };
            xs[0] = Crossing {
                t,
                face,
                bary: [1.0 - b1 - b2, b1, b2],
                h: hf,
                enter,
            };
            return (1, xs);
        }
        return (0, xs);
    }
    let k = (face - FACE_SIDE) as usize;
    let j = (k + 1) % 3;
    let (count, sides) = ray_side(o, d, xyz(pr.v[k]), xyz(pr.v[j]), xyz(pr.a[k]), xyz(pr.a[j]));
    for (r, &(t, u, h, enter)) in sides.iter().take(count as usize).enumerate() {
        let mut bary = [0.0f32; 3];
        bary[k] = 1.0 - u;
        bary[j] = u;
        xs[r] = Crossing {
            t,
            face,
            bary,
            h,
            enter,
        };
    }
    (count, xs)
}

/// Every crossing of the unit ray `o + t·d` with prism `pr`, sorted by `t`
/// (ties by face code; insertion sort). Twin of `sz_prism_crossings`.
pub fn prism_crossings(pr: &GpuPrism, o: [f32; 3], d: [f32; 3]) -> (u32, [Crossing; 8]) {
    let mut xs = [NO_CROSSING; 8];
    let mut n = 0usize;
    for face in FACE_BASE..FACE_SIDE + 3 {
        let (c, fx) = face_crossings(pr, o, d, face);
        for x in fx.iter().take(c as usize) {
            xs[n] = *x;
            n += 1;
        }
    }
    // Insertion sort by (t, face).
    for i in 1..n {
        let x = xs[i];
        let mut j = i;
        while j > 0 && (xs[j - 1].t > x.t || (xs[j - 1].t == x.t && xs[j - 1].face > x.face)) {
            xs[j] = xs[j - 1];
            j -= 1;
        }
        xs[j] = x;
    }
    (n as u32, xs)
}

/// The ray's interval in a prism ending after `t_min`, earliest entry first:
/// the crossings are scanned in order with an inside/outside state (outside:
/// an entering crossing opens an interval; inside: the next leaving crossing
/// closes it; other crossings are rounding echoes at shared edges and are
/// skipped). An interval the ray starts in (the eye inside the shell) is not
/// opened (`docs/meshes.md` §6). Twin of `sz_prism_interval`.
pub fn prism_interval(
    pr: &GpuPrism,
    o: [f32; 3],
    d: [f32; 3],
    t_min: f32,
) -> Option<(Crossing, Crossing)> {
    let (n, xs) = prism_crossings(pr, o, d);
    let mut inside = false;
    let mut enter = NO_CROSSING;
    for x in xs.iter().take(n as usize) {
        if !inside {
            if x.enter {
                inside = true;
                enter = *x;
            }
        } else if !x.enter {
            inside = false;
            if x.t > t_min {
                return Some((enter, *x));
            }
        }
    }
    None
}

/// The exit of the ray from prism `pr` entered at `enter` (a walked entry):
/// the first leaving crossing after it, not the entry itself (a crossing of
/// the entry face within [`SAME_POINT`]). Twin of `sz_prism_exit`.
///
/// The first in `(t, face)` order, as a scan of [`prism_crossings`] would
/// find it, kept while the crossings are made (no sorted list: the walk
/// calls this once per prism it crosses).
pub fn prism_exit(pr: &GpuPrism, o: [f32; 3], d: [f32; 3], enter: &Crossing) -> Option<Crossing> {
    let tol = SAME_POINT * enter.t.max(1.0);
    let mut best: Option<Crossing> = None;
    for face in FACE_BASE..FACE_SIDE + 3 {
        let (c, fx) = face_crossings(pr, o, d, face);
        for x in fx.iter().take(c as usize) {
            if x.enter || !(x.t > enter.t) {
                continue;
            }
            if x.face == enter.face && x.t - enter.t <= tol {
                continue;
            }
            // Faces come in increasing code, so a tie in t keeps the earlier.
            if best.is_none_or(|b| x.t < b.t) {
                best = Some(*x);
            }
        }
    }
    best
}

/// Slab test of the unit ray against a node's box over `t ∈ [0, t_max]`:
/// the entry distance, or `None`. A zero direction component is compared,
/// never divided. Twin of `sz_box_entry`.
pub fn box_entry(n: &GpuBvhNode, o: [f32; 3], d: [f32; 3], t_max: f32) -> Option<f32> {
    let mut t0 = 0.0f32;
    let mut t1 = t_max;
    for k in 0..3 {
        if d[k] == 0.0 {
            if o[k] < n.lo[k] || o[k] > n.hi[k] {
                return None;
            }
            continue;
        }
        let inv = 1.0 / d[k];
        let a = (n.lo[k] - o[k]) * inv;
        let b = (n.hi[k] - o[k]) * inv;
        t0 = t0.max(a.min(b));
        t1 = t1.min(a.max(b));
    }
    (t0 <= t1).then_some(t0)
}

/// What a hierarchy search found. Twin of `SzMeshSearch`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Search {
    /// An interval was found.
    pub found: bool,
    /// Its prism (position in [`WalkScene::prisms`]).
    pub prism: u32,
    /// Entry crossing.
    pub enter: Crossing,
    /// Exit crossing.
    pub exit: Crossing,
    /// The stack cap was reached (some boxes unvisited).
    pub capped: bool,
}

/// The first prism interval of the unit ray ending after `t_min`: the one
/// with the smallest entry (ties: the lower prism position), over every
/// prism whose box the ray meets before the best entry so far. Capped stack
/// of [`BVH_STACK`] nodes. Twin of `sz_search`.
pub fn search(scene: &WalkScene, o: [f32; 3], d: [f32; 3], t_min: f32, t_max: f32) -> Search {
    let mut best = Search {
        found: false,
        prism: 0,
        enter: NO_CROSSING,
        exit: NO_CROSSING,
        capped: false,
    };
    if scene.nodes.is_empty() {
        return best;
    }
    let mut stack = [0u32; BVH_STACK as usize];
    let mut top = 0usize;
    if box_entry(&scene.nodes[0], o, d, t_max).is_some() {
        stack[0] = 0;
        top = 1;
    }
    // Each node is pushed at most once, so the loop ends; the cap is a guard.
    let mut guard = 0usize;
    while top > 0 && guard < 2 * scene.nodes.len() + 1 {
        guard += 1;
        top -= 1;
        let node = scene.nodes[stack[top] as usize];
        if node.count > 0 {
            for p in node.first..node.first + node.count {
                if let Some((e, x)) = prism_interval(&scene.prisms[p as usize], o, d, t_min) {
                    if !best.found || e.t < best.enter.t || (e.t == best.enter.t && p < best.prism)
                    {
                        best.found = true;
                        best.prism = p;
                        best.enter = e;
                        best.exit = x;
                    }
                }
            }
            continue;
        }
        for c in [node.first, node.first + 1] {
            if let Some(t0) = box_entry(&scene.nodes[c as usize], o, d, t_max) {
                if best.found && t0 > best.enter.t {
                    continue;
                }
                if top == BVH_STACK as usize {
                    best.capped = true;
                    continue;
                }
                stack[top] = c;
                top += 1;
            }
        }
    }
    best
}

/// Texture-space point `(s, t, h)` of prism coordinates. Twin of `sz_prism_stu`.
pub fn prism_stu(pr: &GpuPrism, bary: [f32; 3], h: f32) -> [f32; 3] {
    [
        bary[0] * pr.uv[0][0] + bary[1] * pr.uv[1][0] + bary[2] * pr.uv[2][0],
        bary[0] * pr.uv[0][1] + bary[1] * pr.uv[1][1] + bary[2] * pr.uv[2][1],
        h,
    ]
}

/// The entry into the neighbour across side `face` of the prism left at
/// `exit` (packed neighbour `nb`): the same point, its barycentrics moved to
/// the neighbour's side. Twin of `sz_neighbour_entry`.
pub fn neighbour_entry(exit: &Crossing, nb: u32) -> (u32, Crossing) {
    let k = (exit.face - FACE_SIDE) as usize;
    let u = exit.bary[(k + 1) % 3];
    let side = (nb >> 24) & 3;
    let flip = (nb >> 26) & 1 == 1;
    let u2 = if flip { 1.0 - u } else { u };
    let mut bary = [0.0f32; 3];
    bary[side as usize] = 1.0 - u2;
    bary[(side as usize + 1) % 3] = u2;
    (
        nb & 0x00FF_FFFF,
        Crossing {
            t: exit.t,
            face: FACE_SIDE + side,
            bary,
            h: exit.h,
            enter: true,
        },
    )
}

/// The pixel ray of the walk: origin on the near plane, unit direction and
/// length of `far − near` (`Camera::pixel_ray`, normalized). Twin of
/// `sz_mesh_pixel_ray`.
pub fn walk_pixel_ray(camera: &Camera, i: usize) -> ([f32; 3], [f32; 3], f32) {
    let w = camera.width as usize;
    let (o, v) = camera.pixel_ray((i % w) as u32, (i / w) as u32, camera.width, camera.height);
    let len = dot3(v, v).sqrt();
    (o, [v[0] / len, v[1] / len, v[2] / len], len)
}

/// The depth a world point writes (`view_proj`, column-major; `clamp(z/w,
/// 0, 1)`), the f32 operations of `sz_mesh_hit_depth`.
pub fn mesh_hit_depth(view_proj: &[[f32; 4]; 4], p: [f32; 3]) -> f32 {
    let row = |r: usize| {
        view_proj[0][r] * p[0] + view_proj[1][r] * p[1] + view_proj[2][r] * p[2] + view_proj[3][r]
    };
    (row(2) / row(3)).clamp(0.0, 1.0)
}

fn miss_record() -> GpuMeshHit {
    GpuMeshHit {
        hit: [0.0; 4],
        stu: [0.0; 4],
        bary: [0.0; 4],
        counts: [0; 4],
        ids: [u32::MAX, 0, 0, 0],
    }
}

/// Follows the unit ray `o + t·d`, `t ∈ [0, t_max]`, through `scene` with
/// the marcher `method` (module docs; `docs/meshes.md` §6). The depth field
/// is left 0 (the host writes it from the hit point). Twin of `sz_walk`.
#[allow(clippy::too_many_arguments)]
pub fn walk_ray(
    surface: &Surface,
    scene: &WalkScene,
    method: Method,
    params: &MarchParams,
    o: [f32; 3],
    d: [f32; 3],
    t_max: f32,
) -> GpuMeshHit {
    walk_ray_from(surface, scene, method, params, o, d, t_max, NO_START)
}

/// `start` of [`walk_ray_from`] for a walk that begins with a search (the
/// box draw, [`walk_ray`]). Twin of `SZ_NO_START`.
pub const NO_START: u32 = u32::MAX;

/// `start` of a shell walk: prism `p` (its position in
/// [`WalkScene::prisms`], below 2²⁴) entered through its rasterized `face`.
/// Twin of the packing in `vs_shell`.
pub fn pack_start(p: u32, face: u32) -> u32 {
    (p << 3) | face
}

/// Where the shell walk of a fragment of `start` ([`pack_start`]) begins:
/// the ray's entering crossing of that face and the prism's exit after it;
/// where the pixel-centre ray misses the face (an edge's rounding, a sample
/// of an MSAA pixel), the ray's first interval in the prism, else in one of
/// its three neighbours. Twin of `sz_shell_start`.
pub fn shell_start(
    scene: &WalkScene,
    start: u32,
    o: [f32; 3],
    d: [f32; 3],
) -> Option<(u32, Crossing, Crossing)> {
    let (p, face) = (start >> 3, start & 7);
    let pr = &scene.prisms[p as usize];
    let (c, fx) = face_crossings(pr, o, d, face);
    if let Some(e) = fx.iter().take(c as usize).find(|x| x.enter) {
        if let Some(x) = prism_exit(pr, o, d, e) {
            return Some((p, *e, x));
        }
    }
    if let Some((e, x)) = prism_interval(pr, o, d, 0.0) {
        return Some((p, e, x));
    }
    for k in 0..3 {
        let nb = pr.neighbour[k];
        if nb != NO_NEIGHBOUR {
            let q = nb & 0x00FF_FFFF;
            if let Some((e, x)) = prism_interval(&scene.prisms[q as usize], o, d, 0.0) {
                return Some((q, e, x));
            }
        }
    }
    None
}

/// The walk of [`walk_ray`] from a rasterized shell face (`start`,
/// [`pack_start`]; `docs/meshes.md` §6, "Shell draws"), or from a search
/// ([`NO_START`]). A shell walk begins where the ray enters through that
/// face ([`shell_start`]; if nowhere, it searches as [`walk_ray`] does) and
/// ends where the ray leaves the shell — through a lid, a base or a border
/// side — instead of searching again: a later entry into the shell is a
/// rasterized face of its own, a fragment of its own, and the depth test
/// keeps the nearest hit. Twin of `sz_walk`.
#[allow(clippy::too_many_arguments)]
pub fn walk_ray_from(
    surface: &Surface,
    scene: &WalkScene,
    method: Method,
    params: &MarchParams,
    o: [f32; 3],
    d: [f32; 3],
    t_max: f32,
    start: u32,
) -> GpuMeshHit {
    let mut shell = start != NO_START;
    let mut first = shell;
    let mut out = miss_record();
    let mut flags = 0u32;
    let mut t_min = 0.0f32;
    // The prism the walk continues in and its entry (walked), or none (search).
    let mut walking = false;
    let mut cur = 0u32;
    let mut cur_enter = NO_CROSSING;
    // Whether the previous segment left the ray above the surface (step 3 of trace.rs).
    let mut open = false;
    let mut done = false;
    let mut seg = 0u32;
    while seg < MAX_WALK_SEGMENTS {
        seg += 1;
        let (prism, enter, exit, walked);
        if walking {
            walking = false;
            match prism_exit(&scene.prisms[cur as usize], o, d, &cur_enter) {
                Some(x) => {
                    prism = cur;
                    enter = cur_enter;
                    exit = x;
                    walked = true;
                }
                None => {
                    // Lost the chain (a grazing ray): search after the entry.
                    t_min = cur_enter.t;
                    open = false;
                    continue;
                }
            }
        } else {
            let mut started = None;
            if first {
                first = false;
                started = shell_start(scene, start, o, d);
                if started.is_none() {
                    // Not even a neighbour: the whole walk of a box draw.
                    shell = false;
                }
            }
            match started {
                Some((p, e, x)) => {
                    prism = p;
                    enter = e;
                    exit = x;
                }
                None => {
                    let s = search(scene, o, d, t_min, t_max);
                    if s.capped {
                        flags |= HIT_FLAG_CAPPED;
                    }
                    if !s.found {
                        done = true;
                        break;
                    }
                    prism = s.prism;
                    enter = s.enter;
                    exit = s.exit;
                }
            }
            walked = false;
        }
        flags |= HIT_FLAG_RAY;
        out.ids[1] += 1;
        let pr = &scene.prisms[prism as usize];
        let e = prism_stu(pr, enter.bary, enter.h);
        let mut x = prism_stu(pr, exit.bary, exit.h);
        let mut span = 1.0f32;
        if exit.face == FACE_BASE && e[2] > 0.0 {
            // Step 4 of trace.rs: continue to h = PRISM_FLOOR.
            let lam = (e[2] - PRISM_FLOOR) / (e[2] - x[2]);
            x = [
                e[0] + (x[0] - e[0]) * lam,
                e[1] + (x[1] - e[1]) * lam,
                PRISM_FLOOR,
            ];
            span = lam;
        }
        let f0 = e[2] - surface.height_bilinear(e[0], e[1]);
        if f0 < 0.0 {
            out.counts[0] += 1;
            out.counts[2] += 1;
            if walked && open {
                // A seam's wall at the shared face (trace.rs step 3).
                flags |= HIT_FLAG_HIT | HIT_FLAG_WALL;
                out.hit[0] = enter.t;
                out.bary = [enter.bary[0], enter.bary[1], enter.bary[2], 0.0];
                out.stu = [e[0], e[1], e[2], 0.0];
                out.ids[0] = pr.triangle;
                out.ids[2] = prism;
                done = true;
                break;
            }
            open = false;
        } else {
            open = true;
            let dv = sub3(x, e);
            let len = (dv[0] * dv[0] + dv[1] * dv[1] + dv[2] * dv[2]).sqrt();
            if len > 0.0 && len < 3.0e38 {
                let ray = PrismRay {
                    entry: e,
                    dir: [dv[0] / len, dv[1] / len, dv[2] / len],
                    alpha_exit: len,
                };
                let r = march(surface, &ray, method, params);
                out.counts[0] += r.height_fetches;
                out.counts[1] += r.zone_fetches;
                out.counts[2] += r.iterations;
                if r.capped {
                    flags |= HIT_FLAG_CAPPED;
                }
                if r.hit {
                    let lam = (r.alpha / len).clamp(0.0, 1.0) * span;
                    flags |= HIT_FLAG_HIT;
                    out.hit[0] = enter.t + lam * (exit.t - enter.t);
                    out.bary = [
                        enter.bary[0] + lam * (exit.bary[0] - enter.bary[0]),
                        enter.bary[1] + lam * (exit.bary[1] - enter.bary[1]),
                        enter.bary[2] + lam * (exit.bary[2] - enter.bary[2]),
                        0.0,
                    ];
                    out.stu = [r.point[0], r.point[1], r.point[2], 0.0];
                    out.ids[0] = pr.triangle;
                    out.ids[2] = prism;
                    done = true;
                    break;
                }
            }
        }
        // Leave the prism: into the neighbour across a shared side, or search again.
        let mut nb = NO_NEIGHBOUR;
        if exit.face >= FACE_SIDE {
            nb = pr.neighbour[(exit.face - FACE_SIDE) as usize];
        }
        if nb != NO_NEIGHBOUR {
            let (p2, e2) = neighbour_entry(&exit, nb);
            walking = true;
            cur = p2;
            cur_enter = e2;
        } else if shell {
            // Out of the shell: the rest of the ray is other fragments'.
            done = true;
            break;
        } else {
            t_min = exit.t;
        }
    }
    if !done {
        flags |= HIT_FLAG_CAPPED;
    }
    if flags & HIT_FLAG_HIT != 0 {
        let t = out.hit[0];
        out.hit = [t, o[0] + t * d[0], o[1] + t * d[1], o[2] + t * d[2]];
    }
    out.counts[3] = flags;
    out
}

impl WalkScene {
    /// Whether some prism side has no neighbour (an open border, or an edge
    /// of more than two triangles): then the shell draw rasterizes the bases
    /// too (a ray may enter the shell from below). A closed shell's bases are
    /// reached only through the shell, whose walk has already hit at
    /// `h = PRISM_FLOOR` (docs/meshes.md §3, step 4).
    pub fn has_border(&self) -> bool {
        self.prisms
            .iter()
            .any(|p| p.neighbour[..3].contains(&NO_NEIGHBOUR))
    }
}

/// Whether the shell draw rasterizes `face` of `pr` (`docs/meshes.md` §6,
/// "Shell draws"): the lid always, the base when the shell has a border
/// (`bases`), a side when it has no neighbour. Twin of the face choice of
/// `vs_shell`.
pub fn shell_face(pr: &GpuPrism, face: u32, bases: bool) -> bool {
    match face {
        FACE_LID => true,
        FACE_BASE => bases,
        f => pr.neighbour[(f - FACE_SIDE) as usize] == NO_NEIGHBOUR,
    }
}

/// The shell draw of one pixel on the CPU: every rasterized face the ray
/// enters (exact crossings standing in for the rasterizer's coverage)
/// starts a walk of its own ([`walk_ray_from`]), and the nearest
/// hit wins, as the depth test resolves the fragments on the GPU. The
/// referee of the rule "a fragment's walk ends where the ray leaves the
/// shell" against [`walk_ray`] (tests/view/mesh_shell.rs).
#[allow(clippy::too_many_arguments)]
pub fn shell_ray(
    surface: &Surface,
    scene: &WalkScene,
    bases: bool,
    method: Method,
    params: &MarchParams,
    o: [f32; 3],
    d: [f32; 3],
    t_max: f32,
) -> GpuMeshHit {
    let mut best: Option<GpuMeshHit> = None;
    let mut met = false;
    let mut stack = Vec::new();
    if !scene.nodes.is_empty() && box_entry(&scene.nodes[0], o, d, t_max).is_some() {
        stack.push(0u32);
    }
    while let Some(i) = stack.pop() {
        let node = scene.nodes[i as usize];
        if node.count == 0 {
            for c in [node.first, node.first + 1] {
                if box_entry(&scene.nodes[c as usize], o, d, t_max).is_some() {
                    stack.push(c);
                }
            }
            continue;
        }
        for p in node.first..node.first + node.count {
            let pr = &scene.prisms[p as usize];
            for face in FACE_BASE..FACE_SIDE + 3 {
                if !shell_face(pr, face, bases) {
                    continue;
                }
                let (c, fx) = face_crossings(pr, o, d, face);
                let covered = fx
                    .iter()
                    .take(c as usize)
                    .any(|x| x.enter && x.t > 0.0 && x.t <= t_max);
                if !covered {
                    continue;
                }
                let start = pack_start(p, face);
                let h = walk_ray_from(surface, scene, method, params, o, d, t_max, start);
                met |= h.in_shell();
                if h.is_hit() && best.is_none_or(|b| h.hit[0] < b.hit[0]) {
                    best = Some(h);
                }
            }
        }
    }
    best.unwrap_or_else(|| {
        let mut m = miss_record();
        if met {
            m.counts[3] = HIT_FLAG_RAY;
        }
        m
    })
}

/// Walks every pixel of `camera` (row-major), rayon-parallel, deterministic;
/// the depth of each hit filled in from `camera.view_proj()`. The CPU twin
/// of the GPU mesh renderer's hit buffer.
pub fn walk_frame(
    surface: &Surface,
    scene: &WalkScene,
    camera: &Camera,
    method: Method,
    params: &MarchParams,
) -> Vec<GpuMeshHit> {
    use rayon::prelude::*;
    let vp = camera.view_proj().unwrap_or([[0.0; 4]; 4]);
    let n = camera.width as usize * camera.height as usize;
    (0..n)
        .into_par_iter()
        .map(|i| {
            let (o, d, len) = walk_pixel_ray(camera, i);
            let mut h = walk_ray(surface, scene, method, params, o, d, len);
            if h.is_hit() {
                h.stu[3] = mesh_hit_depth(&vp, [h.hit[1], h.hit[2], h.hit[3]]);
            }
            h
        })
        .collect()
}

/// The world normal at a hit: the map's `(s, t, up)` normal in the frame
/// `(T, B = w·(N × T), N)` interpolated at the hit's barycentrics (f32; the
/// convention of `trace::tbn`). Twin of `sz_mesh_world_normal`.
pub fn mesh_world_normal(
    surface: &Surface,
    normals: &[[f32; 3]],
    scene: &WalkScene,
    h: &GpuMeshHit,
) -> [f32; 3] {
    let ns = crate::shade::normal_at(surface, normals, h.stu[0], h.stu[1]);
    let f = &scene.frames[h.ids[2] as usize];
    let b = h.bary;
    let mix = |v: &[[f32; 4]; 3]| {
        add3(
            add3(scale3(xyz(v[0]), b[0]), scale3(xyz(v[1]), b[1])),
            scale3(xyz(v[2]), b[2]),
        )
    };
    let n = crate::shade::normalize(mix(&f.n));
    let t = crate::shade::normalize(mix(&f.t));
    let sign = f.t[0][3] * b[0] + f.t[1][3] * b[1] + f.t[2][3] * b[2];
    let bt = scale3(cross3(n, t), if sign < 0.0 { -1.0 } else { 1.0 });
    crate::shade::normalize(add3(
        add3(scale3(t, ns[0]), scale3(bt, ns[1])),
        scale3(n, ns[2]),
    ))
}

/// The 8-bit colour of a pixel (`None`: the fragment is discarded, the
/// target keeps its clear colour). Twin of `sz_mesh_colour` and of the
/// fragment's discard rule in `shaders/mesh.wgsl`; the GPU's steps and hits
/// views are the quad's GPU views (`sz_ramp`, grey misses, red caps).
pub fn mesh_colour(
    surface: &Surface,
    normals: &[[f32; 3]],
    scene: &WalkScene,
    cfg: &crate::render::RenderConfig,
    scales: &crate::render::DebugScales,
    h: &GpuMeshHit,
    d: [f32; 3],
) -> Option<[u8; 4]> {
    use crate::render::DebugView;
    use crate::shade::to_srgb8;
    let unorm = |v: f32| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
    let drawn = h.is_hit()
        || (h.in_shell() && matches!(cfg.debug, Some(DebugView::Steps | DebugView::Hits)));
    if !drawn {
        return None;
    }
    Some(match cfg.debug {
        Some(DebugView::Hits) | Some(DebugView::Error) => {
            if h.capped() {
                [255, 0, 0, 255]
            } else if h.is_hit() {
                [255, 255, 255, 255]
            } else {
                [96, 96, 96, 255]
            }
        }
        Some(DebugView::Steps) => {
            let x = (h.counts[2] as f32 / scales.steps.max(1.0)).clamp(0.0, 1.0) * 3.0;
            [
                unorm(x.min(1.0)),
                unorm((x - 1.0).clamp(0.0, 1.0)),
                unorm((x - 2.0).clamp(0.0, 1.0)),
                255,
            ]
        }
        Some(DebugView::Depth) => {
            let r = scales.depth;
            let x = if r[1] > r[0] {
                (h.stu[3] - r[0]) / (r[1] - r[0])
            } else {
                0.0
            };
            let g = unorm(1.0 - x);
            [g, g, g, 255]
        }
        Some(DebugView::Normal) => {
            let n = mesh_world_normal(surface, normals, scene, h);
            [
                unorm(n[0] * 0.5 + 0.5),
                unorm(n[1] * 0.5 + 0.5),
                unorm(n[2] * 0.5 + 0.5),
                255,
            ]
        }
        None => {
            let n = mesh_world_normal(surface, normals, scene, h);
            let c = crate::shade::shade(n, [-d[0], -d[1], -d[2]], &cfg.local_light(), h.stu[2]);
            [to_srgb8(c[0]), to_srgb8(c[1]), to_srgb8(c[2]), 255]
        }
    })
}

/// The CPU twin of a GPU mesh frame: the hit buffer ([`walk_frame`]) and the
/// RGBA8 image (discarded pixels opaque black, the offscreen clear colour).
pub fn walk_render(
    surface: &Surface,
    scene: &WalkScene,
    cfg: &crate::render::RenderConfig,
    scales: &crate::render::DebugScales,
) -> (Vec<GpuMeshHit>, Vec<u8>) {
    let hits = walk_frame(surface, scene, &cfg.camera, cfg.method, &cfg.params);
    let computed;
    let normals: &[[f32; 3]] = match &surface.normals {
        Some(n) => n,
        None => {
            computed = crate::shade::height_normals(surface);
            &computed
        }
    };
    let mut rgba = Vec::with_capacity(hits.len() * 4);
    for (i, h) in hits.iter().enumerate() {
        let (_, d, _) = walk_pixel_ray(&cfg.camera, i);
        let px = mesh_colour(surface, normals, scene, cfg, scales, h, d).unwrap_or([0, 0, 0, 255]);
        rgba.extend_from_slice(&px);
    }
    (hits, rgba)
}

/// The debug scales of a mesh frame (largest iteration count, range of the
/// written depth over the hits), as [`crate::render::DebugScales::of_hits`].
pub fn mesh_scales(hits: &[GpuMeshHit]) -> crate::render::DebugScales {
    let steps = hits
        .iter()
        .filter(|h| h.in_shell())
        .map(|h| h.counts[2])
        .max()
        .unwrap_or(0)
        .max(1) as f32;
    let (lo, hi) = hits
        .iter()
        .filter(|h| h.is_hit())
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), h| {
            (a.min(h.stu[3]), b.max(h.stu[3]))
        });
    crate::render::DebugScales {
        steps,
        depth: if lo <= hi { [lo, hi] } else { [0.0, 0.0] },
    }
}
