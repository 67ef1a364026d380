//! The CPU reference tracer over a mesh (`docs/meshes.md`, "Tracing"):
//!
//! 1. The pixel's world ray `o + α·w` is intersected with every prism whose
//!    box it meets ([`super::bvh`]); each prism gives the α-intervals where
//!    the ray is inside it (consecutive boundary crossings whose midpoint the
//!    inverse map places inside), with exact prism coordinates at both ends.
//! 2. The intervals are visited in order of entry. In each, the ray is
//!    replaced by the straight segment between its end points in texture
//!    space `(s, t, h)` — the paper's interpolation of E and X — and marched
//!    by the quad's marchers unchanged ([`crate::march::march`]). A hit at
//!    segment parameter `λ` is the world point `o + (α_E + λ(α_X − α_E))·w`.
//!    The first hit in world order wins; later intervals are skipped once
//!    they start behind it.
//! 3. Entry rules. Through the lid `f(E) ≥ 0` always. Through a side face
//!    *shared* with a neighbour, `f(E) < 0` means the neighbour's surface
//!    was above the ray and this one is below it at the common face: a
//!    texture seam's wall, hit at `E` (no hole at UV seams) — provided the
//!    ray arrives from open space: the previous segment ended exactly there
//!    with the ray above its surface. Through a side
//!    on the mesh boundary or through the base, `f(E) < 0` is a miss, as on
//!    the quad (design §6): the shell has no walls at open borders and no
//!    back faces.
//! 4. A segment that leaves through the base is extended to
//!    `h = PRISM_FLOOR` (`crate::ray` module docs), so a height-0 surface at
//!    the exit is found whatever the rounding: every ray that meets the base
//!    mesh hits the displaced surface at or before it (closed meshes are
//!    watertight).
//!
//! Error of the straight texture-space segment: inside a prism the exact
//! texture-space path of a straight world ray is curved (the inverse map is
//! not affine when the normals differ); the segment agrees with it at both
//! ends. `tests/view/mesh.rs` measures the difference against the exact
//! oracle ([`super::oracle`]).

// `!(a > b)` is deliberate: it is true when either side is NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use rayon::prelude::*;

use super::bvh::Bvh;
use super::prism::{Crossing, Face, PrismPoint};
use super::{cross, normalized, Mesh, Prism};
use crate::camera::Camera;
use crate::exact::ExactTracer;
use crate::march::{exact_result, march, MarchParams, Method};
use crate::ray::PRISM_FLOOR;
use crate::render::{DebugView, Frame, PixelHit, RenderConfig, MISS};
use crate::shade::{height_normals, normal_at, shade, to_srgb8};
use crate::{PrismRay, Surface};

/// Most prism intervals one ray visits (a cap, so a pathological mesh
/// cannot stall a pixel; reaching it sets `capped`).
pub const MAX_SEGMENTS: usize = 256;

/// Two segments are one continuous path when the second starts this close
/// (world ray parameter) to where the first ended: the same shared face,
/// intersected independently from both prisms in f64.
pub const CONTIGUOUS: f64 = 1e-9;

/// A mesh ready to trace: its prisms at one depth and uv scale, their
/// hierarchy, and which side faces are shared.
#[derive(Debug, Clone)]
pub struct MeshScene {
    /// The base mesh.
    pub mesh: Mesh,
    /// One prism per triangle.
    pub prisms: Vec<Prism>,
    /// Hierarchy over the prisms.
    pub bvh: Bvh,
    /// Displacement depth, world units.
    pub depth: f64,
    /// Multiplier of the mesh's texture coordinates.
    pub uv_scale: f64,
    /// Per prism, per side `k`: whether another triangle has the same edge
    /// (same two positions and shell normals, bit for bit), i.e. the face is shared.
    pub shared: Vec<[bool; 3]>,
}

impl MeshScene {
    /// Prisms of `mesh` at `depth` (world units) with texture coordinates × `uv_scale`.
    pub fn new(mesh: Mesh, depth: f64, uv_scale: f64) -> MeshScene {
        let prisms: Vec<Prism> = (0..mesh.triangles.len())
            .map(|k| Prism::of(&mesh, k, depth, uv_scale))
            .collect();
        let bvh = Bvh::new(&prisms);
        let key = |i: u32| {
            let p = mesh.positions[i as usize].map(f64::to_bits);
            let n = mesh.shell_normals[i as usize].map(f64::to_bits);
            [p[0], p[1], p[2], n[0], n[1], n[2]]
        };
        let mut count = std::collections::HashMap::new();
        let edge = |t: &[u32; 3], k: usize| {
            let (a, b) = (key(t[k]), key(t[(k + 1) % 3]));
            if a <= b {
                (a, b)
            } else {
                (b, a)
            }
        };
        for t in &mesh.triangles {
            for k in 0..3 {
                *count.entry(edge(t, k)).or_insert(0u32) += 1;
            }
        }
        let shared = mesh
            .triangles
            .iter()
            .map(|t| std::array::from_fn(|k| count[&edge(t, k)] >= 2))
            .collect();
        MeshScene {
            mesh,
            prisms,
            bvh,
            depth,
            uv_scale,
            shared,
        }
    }

    /// Every interval of the ray `o + α·w`, `α ∈ [0, 1]`, inside some prism,
    /// sorted by entry (module docs, step 1); `false` in the second field if
    /// the hierarchy's stack cap was reached.
    pub fn intervals(&self, o: [f64; 3], w: [f64; 3]) -> (Vec<Segment>, bool) {
        let mut out = Vec::new();
        let complete = self.bvh.visit(o, w, 1.0, |k| {
            let pr = &self.prisms[k as usize];
            let mut xs: Vec<Option<Crossing>> = Vec::with_capacity(9);
            if let Some(at) = pr.inverse(o, 1e-12) {
                xs.push(None);
                let _ = at;
            }
            xs.extend(
                pr.crossings(o, w)
                    .into_iter()
                    .filter(|c| c.alpha <= 1.0)
                    .map(Some),
            );
            let alpha = |c: &Option<Crossing>| c.map_or(0.0, |c| c.alpha);
            for pair in xs.windows(2) {
                let (a, b) = (alpha(&pair[0]), alpha(&pair[1]));
                if !(b > a) {
                    continue;
                }
                let m = 0.5 * (a + b);
                let mid = [o[0] + m * w[0], o[1] + m * w[1], o[2] + m * w[2]];
                if pr.inverse(mid, 1e-9).is_none() {
                    continue;
                }
                let enter = match pair[0] {
                    Some(c) => c,
                    None => Crossing {
                        alpha: 0.0,
                        face: Face::Base,
                        at: pr.inverse(o, 1e-12).expect("origin inside"),
                    },
                };
                let Some(exit) = pair[1] else { continue };
                out.push(Segment {
                    prism: k,
                    enter,
                    exit,
                    from_inside: pair[0].is_none(),
                });
            }
        });
        out.sort_by(|a, b| {
            a.enter
                .alpha
                .total_cmp(&b.enter.alpha)
                .then(a.prism.cmp(&b.prism))
        });
        (out, complete)
    }
}

/// One interval of a ray inside one prism.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// The prism (= triangle) index.
    pub prism: u32,
    /// Where the ray enters (or its origin, if it starts inside).
    pub enter: Crossing,
    /// Where it leaves.
    pub exit: Crossing,
    /// The ray starts inside this prism (`enter` is the origin).
    pub from_inside: bool,
}

/// What one pixel's ray found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeshHit {
    /// The ray meets the shell (some prism).
    pub in_shell: bool,
    /// The method reports a hit.
    pub hit: bool,
    /// World ray parameter of the hit (NaN for a miss).
    pub alpha: f64,
    /// World hit point `o + α·w` (NaN for a miss).
    pub point: [f64; 3],
    /// Triangle of the hit (`u32::MAX` for a miss).
    pub triangle: u32,
    /// Barycentrics of the hit in its triangle.
    pub bary: [f64; 3],
    /// Texture-space hit point `(s, t, h)`.
    pub stu: [f32; 3],
    /// Height fetches over all segments.
    pub height_fetches: u32,
    /// Zone fetches over all segments.
    pub zone_fetches: u32,
    /// Loop iterations over all segments.
    pub iterations: u32,
    /// Prism segments marched.
    pub segments: u32,
    /// A cap was reached (a marcher's, [`MAX_SEGMENTS`] or the hierarchy's).
    pub capped: bool,
    /// The hit is a seam wall taken at a segment's entry (module docs, step 3).
    pub wall: bool,
}

impl MeshHit {
    fn miss(in_shell: bool) -> MeshHit {
        MeshHit {
            in_shell,
            hit: false,
            alpha: f64::NAN,
            point: [f64::NAN; 3],
            triangle: u32::MAX,
            bary: [f64::NAN; 3],
            stu: [f32::NAN; 3],
            height_fetches: 0,
            zone_fetches: 0,
            iterations: 0,
            segments: 0,
            capped: false,
            wall: false,
        }
    }
}

fn stu(pr: &Prism, p: &PrismPoint) -> [f32; 3] {
    let st = pr.st(p);
    [st[0] as f32, st[1] as f32, p.h as f32]
}

/// Traces one world ray `o + α·w` (`α ∈ [0, 1]`) through `scene` (module docs).
///
/// `tracer` must be given for `Method::Exact` (build one per frame:
/// [`ExactTracer::new`] owns a pyramid); it is ignored otherwise.
pub fn trace_ray(
    surface: &Surface,
    scene: &MeshScene,
    method: Method,
    params: &MarchParams,
    tracer: Option<&ExactTracer>,
    o: [f64; 3],
    w: [f64; 3],
) -> MeshHit {
    let (segs, complete) = scene.intervals(o, w);
    let mut out = MeshHit::miss(!segs.is_empty());
    out.capped = !complete || segs.len() > MAX_SEGMENTS;
    let mut best = f64::INFINITY;
    // Whether the ray was above the surface where the previous segment ended,
    // and where that was (step 3: a seam wall needs the ray to arrive from
    // open space through the shared face).
    let (mut open, mut prev_exit) = (false, f64::NAN);
    for seg in segs.iter().take(MAX_SEGMENTS) {
        if seg.enter.alpha >= best {
            break;
        }
        let contiguous = (seg.enter.alpha - prev_exit).abs() <= CONTIGUOUS;
        prev_exit = seg.exit.alpha;
        let pr = &scene.prisms[seg.prism as usize];
        let e = stu(pr, &seg.enter.at);
        let mut x = stu(pr, &seg.exit.at);
        let mut span = 1.0f64;
        if seg.exit.face == Face::Base && e[2] > 0.0 {
            // Step 4: continue to h = PRISM_FLOOR.
            let lam = (e[2] - PRISM_FLOOR) / (e[2] - x[2]);
            x = [
                e[0] + (x[0] - e[0]) * lam,
                e[1] + (x[1] - e[1]) * lam,
                PRISM_FLOOR,
            ];
            span = lam as f64;
        }
        out.segments += 1;
        let f0 = e[2] - surface.height_bilinear(e[0], e[1]);
        if f0 < 0.0 && !seg.from_inside {
            out.height_fetches += 1;
            out.iterations += 1;
            let shared = match seg.enter.face {
                Face::Side(k) => scene.shared[seg.prism as usize][k as usize],
                _ => false,
            };
            if shared && contiguous && open {
                best = seg.enter.alpha;
                out.hit = true;
                out.wall = true;
                out.alpha = best;
                out.triangle = pr.triangle;
                out.bary = seg.enter.at.bary;
                out.stu = e;
            }
            open = false;
            continue;
        }
        // A marcher that finds no crossing leaves the ray above the surface.
        open = true;
        let d = [x[0] - e[0], x[1] - e[1], x[2] - e[2]];
        let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if !(len > 0.0) || !len.is_finite() {
            continue;
        }
        let ray = PrismRay {
            entry: e,
            dir: [d[0] / len, d[1] / len, d[2] / len],
            alpha_exit: len,
        };
        let r = match (method, tracer) {
            (Method::Exact, Some(t)) => exact_result(&ray, &t.trace(&ray)),
            _ => march(surface, &ray, method, params),
        };
        out.height_fetches += r.height_fetches;
        out.zone_fetches += r.zone_fetches;
        out.iterations += r.iterations;
        out.capped |= r.capped;
        if r.hit {
            let lam = (r.alpha / len).clamp(0.0, 1.0) as f64 * span;
            let alpha = seg.enter.alpha + lam * (seg.exit.alpha - seg.enter.alpha);
            if alpha < best {
                best = alpha;
                out.hit = true;
                out.wall = false;
                out.alpha = alpha;
                out.triangle = pr.triangle;
                let (b0, b1) = (seg.enter.at.bary, seg.exit.at.bary);
                out.bary = std::array::from_fn(|i| b0[i] + lam * (b1[i] - b0[i]));
                out.stu = r.point;
            }
        }
    }
    if out.hit {
        out.point = std::array::from_fn(|k| o[k] + out.alpha * w[k]);
    }
    out
}

/// A frame of a mesh scene: the renderer's one [`Frame`] type with the
/// mesh's records.
pub type MeshFrame = Frame<MeshHit>;

impl PixelHit for MeshHit {
    fn in_volume(&self) -> bool {
        self.in_shell
    }
    fn is_hit(&self) -> bool {
        self.hit
    }
    fn height_fetches(&self) -> u32 {
        self.height_fetches
    }
    fn zone_fetches(&self) -> u32 {
        self.zone_fetches
    }
    fn iterations(&self) -> u32 {
        self.iterations
    }
    fn is_capped(&self) -> bool {
        self.capped
    }
}

/// The world ray of pixel `i` in f64 (the camera's f32 ray, widened).
pub fn pixel_ray(camera: &Camera, i: usize) -> ([f64; 3], [f64; 3]) {
    let w = camera.width as usize;
    let (o, d) = camera.pixel_ray((i % w) as u32, (i / w) as u32, camera.width, camera.height);
    (o.map(f64::from), d.map(f64::from))
}

/// The shading frame (T, B, N) at a hit, interpolated from the vertices.
pub fn tbn(mesh: &Mesh, triangle: u32, bary: [f64; 3]) -> [[f64; 3]; 3] {
    let t = mesh.triangles[triangle as usize];
    let mut n = [0.0; 3];
    let mut tg = [0.0; 3];
    let mut sign = 0.0;
    for (k, &i) in t.iter().enumerate() {
        let b = bary[k];
        for c in 0..3 {
            n[c] += b * mesh.normals[i as usize][c];
            tg[c] += b * mesh.tangents[i as usize][c];
        }
        sign += b * mesh.tangents[i as usize][3];
    }
    let n = normalized(n);
    let tg = normalized(tg);
    let bt = cross(n, tg);
    let s = if sign < 0.0 { -1.0 } else { 1.0 };
    [tg, [bt[0] * s, bt[1] * s, bt[2] * s], n]
}

/// Renders `scene` with the camera, method, light and debug view of `cfg`
/// (views: shaded, `hits`, `steps`, `normal`, `depth`; `error` is not defined
/// for meshes and draws as `hits`). Deterministic, rayon-parallel.
pub fn render_mesh_cpu(surface: &Surface, scene: &MeshScene, cfg: &RenderConfig) -> MeshFrame {
    let cam = &cfg.camera;
    let n = cam.width as usize * cam.height as usize;
    let tracer = (cfg.method == Method::Exact).then(|| ExactTracer::new(surface));
    let hits: Vec<MeshHit> = (0..n)
        .into_par_iter()
        .map(|i| {
            let (o, w) = pixel_ray(cam, i);
            trace_ray(
                surface,
                scene,
                cfg.method,
                &cfg.params,
                tracer.as_ref(),
                o,
                w,
            )
        })
        .collect();
    let computed;
    let normals: &[[f32; 3]] = match &surface.normals {
        Some(n) => n,
        None => {
            computed = height_normals(surface);
            &computed
        }
    };
    let max_iter = hits.iter().map(|h| h.iterations).max().unwrap_or(0).max(1) as f32;
    let (amin, amax) = hits
        .iter()
        .filter(|h| h.hit)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), h| {
            (a.min(h.alpha), b.max(h.alpha))
        });
    let rgba = hits
        .par_iter()
        .enumerate()
        .flat_map_iter(|(i, h)| {
            let px: [u8; 4] = match cfg.debug {
                _ if !h.in_shell => MISS,
                Some(DebugView::Hits) | Some(DebugView::Error) => {
                    if h.capped {
                        [255, 0, 0, 255]
                    } else if h.hit {
                        [255, 255, 255, 255]
                    } else {
                        [96, 96, 96, 255]
                    }
                }
                Some(DebugView::Steps) => {
                    let v = (h.iterations as f32 / max_iter * 255.0 + 0.5) as u8;
                    [v, v / 2, 0, 255]
                }
                _ if !h.hit => MISS,
                Some(DebugView::Depth) => {
                    let x = if amax > amin {
                        (h.alpha - amin) / (amax - amin)
                    } else {
                        0.0
                    };
                    let v = ((1.0 - x) * 255.0 + 0.5) as u8;
                    [v, v, v, 255]
                }
                Some(DebugView::Normal) | None => {
                    let ns = normal_at(surface, normals, h.stu[0], h.stu[1]);
                    let [t, b, nn] = tbn(&scene.mesh, h.triangle, h.bary);
                    let wn: [f64; 3] = std::array::from_fn(|c| {
                        ns[0] as f64 * t[c] + ns[1] as f64 * b[c] + ns[2] as f64 * nn[c]
                    });
                    let wn = normalized(wn).map(|x| x as f32);
                    if cfg.debug == Some(DebugView::Normal) {
                        let c = |v: f32| ((v * 0.5 + 0.5) * 255.0 + 0.5) as u8;
                        [c(wn[0]), c(wn[1]), c(wn[2]), 255]
                    } else {
                        let (_, w) = pixel_ray(cam, i);
                        let v = normalized([-w[0], -w[1], -w[2]]).map(|x| x as f32);
                        let c = shade(wn, v, &cfg.local_light(), h.stu[2]);
                        [to_srgb8(c[0]), to_srgb8(c[1]), to_srgb8(c[2]), 255]
                    }
                }
            };
            px
        })
        .collect();
    MeshFrame {
        width: cam.width,
        height: cam.height,
        hits,
        rgba,
    }
}
