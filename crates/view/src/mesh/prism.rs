//! The prism over one base triangle (`docs/meshes.md`, "Prisms").
//!
//! With vertices `V_i`, unit vertex normals `n_i` and displacement depth `D`,
//! the prism is the image of the map
//!
//! ```text
//! P(b, h) = Σ b_i (V_i + h·D·n_i),   b on the simplex (Σ b_i = 1, b_i ≥ 0),   h ∈ [0, 1]
//! ```
//!
//! whose texture coordinates are `(s, t) = Σ b_i uv_i` and height `h`: the
//! displaced surface is `h = M(s, t)` (the bilinear height map) inside it.
//! Its boundary: the base triangle (`h = 0`), the lid triangle (`h = 1`) and
//! three side faces, one per edge `(i, j)`, each the bilinear patch
//! `Q(u, h) = (1−u)(V_i + h·D·n_i) + u(V_j + h·D·n_j)` — not planar when the
//! normals differ. A side face depends only on its edge's two vertices, so
//! neighbouring triangles that share an edge (same positions, same normals)
//! share the face exactly: a ray leaving one prism through it enters the other.
//!
//! Everything here is f64: this is the CPU reference geometry.

// `!(a > b)` is deliberate: it is true when either side is NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::{cross, dot, sub, Mesh};

/// Which part of the prism boundary a crossing is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Face {
    /// The base triangle, `h = 0`.
    Base,
    /// The lid triangle, `h = 1`.
    Lid,
    /// The side over edge `k` (vertices `k` and `(k + 1) % 3`).
    Side(u8),
}

/// A point of the prism in its own coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PrismPoint {
    /// Barycentric coordinates `(b_0, b_1, b_2)`.
    pub bary: [f64; 3],
    /// Height fraction `h` (0 on the base, 1 on the lid).
    pub h: f64,
}

/// Where a ray crosses the prism boundary.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Crossing {
    /// Ray parameter (world, the ray's own scale).
    pub alpha: f64,
    /// The face crossed.
    pub face: Face,
    /// The point in prism coordinates, exactly on the face (`h = 0`, `h = 1`,
    /// or the opposite barycentric `= 0`).
    pub at: PrismPoint,
}

/// One base triangle's prism.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prism {
    /// Base vertices.
    pub v: [[f64; 3]; 3],
    /// Lid offsets `D·m_i` (`m` the shell normals, [`Mesh::shell_normals`]).
    pub a: [[f64; 3]; 3],
    /// Texture coordinates of the vertices (scaled by the scene's uv scale).
    pub uv: [[f64; 2]; 3],
    /// The triangle's index in the mesh.
    pub triangle: u32,
}

impl Prism {
    /// The prism of triangle `k` of `mesh` at depth `depth` (world units).
    pub fn of(mesh: &Mesh, k: usize, depth: f64, uv_scale: f64) -> Prism {
        let t = mesh.triangles[k];
        let v = t.map(|i| mesh.positions[i as usize]);
        let a = t.map(|i| {
            let n = mesh.shell_normals[i as usize];
            [n[0] * depth, n[1] * depth, n[2] * depth]
        });
        let uv = t.map(|i| {
            let u = mesh.uvs[i as usize];
            [u[0] * uv_scale, u[1] * uv_scale]
        });
        Prism {
            v,
            a,
            uv,
            triangle: k as u32,
        }
    }

    /// The six corners (base then lid): the prism lies in their convex hull
    /// (each face is a triangle or a bilinear patch of its corners).
    pub fn corners(&self) -> [[f64; 3]; 6] {
        let l = |i: usize| {
            [
                self.v[i][0] + self.a[i][0],
                self.v[i][1] + self.a[i][1],
                self.v[i][2] + self.a[i][2],
            ]
        };
        [self.v[0], self.v[1], self.v[2], l(0), l(1), l(2)]
    }

    /// `P(b, h)`.
    pub fn point(&self, p: &PrismPoint) -> [f64; 3] {
        let mut out = [0.0; 3];
        for i in 0..3 {
            for (k, o) in out.iter_mut().enumerate() {
                *o += p.bary[i] * (self.v[i][k] + p.h * self.a[i][k]);
            }
        }
        out
    }

    /// Texture coordinates `(s, t)` of a prism point.
    pub fn st(&self, p: &PrismPoint) -> [f64; 2] {
        let b = p.bary;
        [
            b[0] * self.uv[0][0] + b[1] * self.uv[1][0] + b[2] * self.uv[2][0],
            b[0] * self.uv[0][1] + b[1] * self.uv[1][1] + b[2] * self.uv[2][1],
        ]
    }

    /// The inverse map: the prism coordinates of world point `x`, if it lies
    /// in the prism (within `tol` in `h` and in the barycentrics).
    ///
    /// Derivation: with `r = x − V_0`, `e_i = V_i − V_0`, `f_i = a_i − a_0`,
    /// `P(b, h) = x` reads `r − h·a_0 = b_1 (e_1 + h f_1) + b_2 (e_2 + h f_2)`:
    /// for the right `h` the left side lies in the plane of the slice triangle
    /// at `h`, i.e. `c(h) = det(r − h a_0, e_1 + h f_1, e_2 + h f_2) = 0`, a
    /// cubic in `h`. Its coefficients come exactly from four evaluations
    /// (`h = 0, 1/3, 2/3, 1`); its real roots in `[−tol, 1 + tol]` are
    /// bracketed between the roots of `c'` and bisected; `b_1, b_2` then solve
    /// the (consistent) 3×2 system by least squares. When several roots are
    /// valid the prism folds over itself (depth larger than the radius of
    /// curvature of a concave region); the lowest `h` is taken.
    pub fn inverse(&self, x: [f64; 3], tol: f64) -> Option<PrismPoint> {
        let r = sub(x, self.v[0]);
        let e1 = sub(self.v[1], self.v[0]);
        let e2 = sub(self.v[2], self.v[0]);
        let f1 = sub(self.a[1], self.a[0]);
        let f2 = sub(self.a[2], self.a[0]);
        let a0 = self.a[0];
        let c = |h: f64| {
            let p = [r[0] - h * a0[0], r[1] - h * a0[1], r[2] - h * a0[2]];
            let q1 = [e1[0] + h * f1[0], e1[1] + h * f1[1], e1[2] + h * f1[2]];
            let q2 = [e2[0] + h * f2[0], e2[1] + h * f2[1], e2[2] + h * f2[2]];
            dot(p, cross(q1, q2))
        };
        let (lo, hi) = (-tol, 1.0 + tol);
        for h in cubic_roots_in(&c, lo, hi) {
            let q1 = [e1[0] + h * f1[0], e1[1] + h * f1[1], e1[2] + h * f1[2]];
            let q2 = [e2[0] + h * f2[0], e2[1] + h * f2[1], e2[2] + h * f2[2]];
            let p = [r[0] - h * a0[0], r[1] - h * a0[1], r[2] - h * a0[2]];
            let (g11, g12, g22) = (dot(q1, q1), dot(q1, q2), dot(q2, q2));
            let (r1, r2) = (dot(q1, p), dot(q2, p));
            let det = g11 * g22 - g12 * g12;
            if !(det.abs() > 0.0) {
                continue;
            }
            let b1 = (r1 * g22 - r2 * g12) / det;
            let b2 = (r2 * g11 - r1 * g12) / det;
            let b0 = 1.0 - b1 - b2;
            if b0 >= -tol && b1 >= -tol && b2 >= -tol {
                return Some(PrismPoint {
                    bary: [b0, b1, b2],
                    h: h.clamp(0.0, 1.0),
                });
            }
        }
        None
    }

    /// Every crossing of the ray `o + α·w` (`α ≥ 0`) with the prism's
    /// boundary, sorted by `α`.
    pub fn crossings(&self, o: [f64; 3], w: [f64; 3]) -> Vec<Crossing> {
        let mut out = Vec::with_capacity(8);
        // Base and lid: Möller–Trumbore against the triangle.
        for (face, h) in [(Face::Base, 0.0), (Face::Lid, 1.0)] {
            let p = |i: usize| {
                [
                    self.v[i][0] + h * self.a[i][0],
                    self.v[i][1] + h * self.a[i][1],
                    self.v[i][2] + h * self.a[i][2],
                ]
            };
            if let Some((alpha, b1, b2)) = ray_triangle(o, w, p(0), p(1), p(2)) {
                out.push(Crossing {
                    alpha,
                    face,
                    at: PrismPoint {
                        bary: [1.0 - b1 - b2, b1, b2],
                        h,
                    },
                });
            }
        }
        for k in 0..3u8 {
            let (i, j) = (k as usize, (k as usize + 1) % 3);
            for (alpha, u, h) in ray_bilinear_side(o, w, self.v[i], self.v[j], self.a[i], self.a[j])
            {
                let mut bary = [0.0; 3];
                bary[i] = 1.0 - u;
                bary[j] = u;
                out.push(Crossing {
                    alpha,
                    face: Face::Side(k),
                    at: PrismPoint { bary, h },
                });
            }
        }
        out.sort_by(|a, b| a.alpha.total_cmp(&b.alpha));
        out
    }
}

/// The real roots of the cubic `c` in `[lo, hi]`, ascending (module docs of
/// [`Prism::inverse`]). `c` must be a polynomial of degree ≤ 3.
fn cubic_roots_in(c: &dyn Fn(f64) -> f64, lo: f64, hi: f64) -> Vec<f64> {
    let (y0, y1, y2, y3) = (c(0.0), c(1.0 / 3.0), c(2.0 / 3.0), c(1.0));
    // Newton's divided differences on the nodes 0, 1/3, 2/3, 1 → monomial coefficients.
    let d1 = (y1 - y0) * 3.0;
    let d2 = ((y2 - y1) * 3.0 - d1) * 1.5;
    let d3 = (((y3 - y2) * 3.0 - (y2 - y1) * 3.0) * 1.5 - d2) * 1.0;
    // c(h) = y0 + d1 h + d2 h (h − 1/3) + d3 h (h − 1/3)(h − 2/3)
    let k3 = d3;
    let k2 = d2 - d3;
    let k1 = d1 - d2 / 3.0 + d3 * 2.0 / 9.0;
    // Critical points: roots of 3 k3 h² + 2 k2 h + k1 inside (lo, hi).
    let mut cuts = vec![lo];
    for x in quadratic_roots(3.0 * k3, 2.0 * k2, k1) {
        if x > lo && x < hi {
            cuts.push(x);
        }
    }
    cuts.push(hi);
    cuts.sort_by(f64::total_cmp);
    let mut roots = Vec::new();
    for w in cuts.windows(2) {
        let (mut a, mut b) = (w[0], w[1]);
        let (mut fa, fb) = (c(a), c(b));
        if fa == 0.0 {
            roots.push(a);
            continue;
        }
        if fa.signum() == fb.signum() {
            continue;
        }
        for _ in 0..64 {
            let m = 0.5 * (a + b);
            let fm = c(m);
            if fm == 0.0 || m == a || m == b {
                a = m;
                b = m;
                break;
            }
            if fm.signum() == fa.signum() {
                a = m;
                fa = fm;
            } else {
                b = m;
            }
        }
        roots.push(0.5 * (a + b));
    }
    if c(hi) == 0.0 {
        roots.push(hi);
    }
    roots.dedup_by(|a, b| (*a - *b).abs() < 1e-12);
    roots
}

/// Real roots of `a x² + b x + c` (degree drops handled), without cancellation.
fn quadratic_roots(a: f64, b: f64, c: f64) -> Vec<f64> {
    let scale = a.abs().max(b.abs()).max(c.abs());
    if !(scale > 0.0) || !scale.is_finite() {
        return vec![];
    }
    if a.abs() <= 1e-14 * scale {
        return if b.abs() > 1e-300 {
            vec![-c / b]
        } else {
            vec![]
        };
    }
    let disc = b * b - 4.0 * a * c;
    if disc < 0.0 {
        return vec![];
    }
    let sign = if b >= 0.0 { 1.0 } else { -1.0 };
    let q = -0.5 * (b + sign * disc.sqrt());
    if q == 0.0 {
        // b = 0 and disc = 0, so c = 0: a double root at 0.
        return vec![0.0];
    }
    vec![c / q, q / a]
}

/// Möller–Trumbore: `(α, b_1, b_2)` of the ray's crossing with triangle
/// `(p0, p1, p2)`, if `α ≥ 0` and the point lies in the closed triangle.
fn ray_triangle(
    o: [f64; 3],
    w: [f64; 3],
    p0: [f64; 3],
    p1: [f64; 3],
    p2: [f64; 3],
) -> Option<(f64, f64, f64)> {
    let e1 = sub(p1, p0);
    let e2 = sub(p2, p0);
    let pv = cross(w, e2);
    let det = dot(e1, pv);
    let scale = dot(e1, e1).sqrt() * dot(e2, e2).sqrt() * dot(w, w).sqrt();
    if !(det.abs() > 1e-14 * scale) {
        return None;
    }
    let tv = sub(o, p0);
    let b1 = dot(tv, pv) / det;
    let qv = cross(tv, e1);
    let b2 = dot(w, qv) / det;
    let alpha = dot(e2, qv) / det;
    let inside = b1 >= 0.0 && b2 >= 0.0 && b1 + b2 <= 1.0;
    (inside && alpha >= 0.0).then_some((alpha, b1, b2))
}

/// Crossings `(α, u, h)` of the ray with the side patch
/// `Q(u, h) = V_i + u (V_j − V_i) + h a_i + u h (a_j − a_i)`, `u, h ∈ [0, 1]`.
///
/// Derivation: `Q(u, h) − o = α w`; dotting with two unit vectors `p_1, p_2`
/// perpendicular to `w` removes `α`: `A_k + u B_k + h C_k + u h D_k = 0`
/// (`k = 1, 2`, with `A = p·(V_i − o)`, `B = p·(V_j − V_i)`, `C = p·a_i`,
/// `D = p·(a_j − a_i)`). Eliminating `h` between the two:
/// `(A_2 + u B_2)(C_1 + u D_1) − (A_1 + u B_1)(C_2 + u D_2) = 0`, a quadratic
/// in `u`; `h` follows from the equation with the larger denominator and `α`
/// from the projection on `w`.
fn ray_bilinear_side(
    o: [f64; 3],
    w: [f64; 3],
    vi: [f64; 3],
    vj: [f64; 3],
    ai: [f64; 3],
    aj: [f64; 3],
) -> Vec<(f64, f64, f64)> {
    let ww = dot(w, w);
    if !(ww > 0.0) {
        return vec![];
    }
    let wn = [w[0] / ww.sqrt(), w[1] / ww.sqrt(), w[2] / ww.sqrt()];
    let helper = if wn[0].abs() < 0.6 {
        [1.0, 0.0, 0.0]
    } else if wn[1].abs() < 0.6 {
        [0.0, 1.0, 0.0]
    } else {
        [0.0, 0.0, 1.0]
    };
    let p1 = super::normalized(cross(wn, helper));
    let p2 = cross(wn, p1);
    let q0 = sub(vi, o);
    let q1 = sub(vj, vi);
    let q3 = sub(aj, ai);
    let co = |p: [f64; 3]| (dot(p, q0), dot(p, q1), dot(p, ai), dot(p, q3));
    let (a1, b1, c1, d1) = co(p1);
    let (a2, b2, c2, d2) = co(p2);
    let qa = b2 * d1 - d2 * b1;
    let qb = a2 * d1 + b2 * c1 - c2 * b1 - d2 * a1;
    let qc = a2 * c1 - c2 * a1;
    let mut out = Vec::with_capacity(2);
    const EPS: f64 = 1e-12;
    for u in quadratic_roots(qa, qb, qc) {
        if !(-EPS..=1.0 + EPS).contains(&u) {
            continue;
        }
        let den1 = c1 + u * d1;
        let den2 = c2 + u * d2;
        let h = if den1.abs() >= den2.abs() {
            -(a1 + u * b1) / den1
        } else {
            -(a2 + u * b2) / den2
        };
        if !(-EPS..=1.0 + EPS).contains(&h) {
            continue;
        }
        let (u, h) = (u.clamp(0.0, 1.0), h.clamp(0.0, 1.0));
        let q = [
            vi[0] + u * q1[0] + h * ai[0] + u * h * q3[0],
            vi[1] + u * q1[1] + h * ai[1] + u * h * q3[1],
            vi[2] + u * q1[2] + h * ai[2] + u * h * q3[2],
        ];
        let alpha = dot(sub(q, o), w) / ww;
        if alpha >= 0.0 {
            out.push((alpha, u, h));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::Shape;

    #[test]
    fn inverse_round_trips_points_of_curved_prisms() {
        let mesh = Shape::Sphere.mesh(12);
        for k in (0..mesh.triangles.len()).step_by(7) {
            let pr = Prism::of(&mesh, k, 0.1, 1.0);
            for (b1, b2, h) in [
                (0.2, 0.3, 0.0),
                (0.1, 0.1, 0.5),
                (0.6, 0.3, 1.0),
                (0.33, 0.33, 0.77),
            ] {
                let p = PrismPoint {
                    bary: [1.0 - b1 - b2, b1, b2],
                    h,
                };
                let x = pr.point(&p);
                let q = pr.inverse(x, 1e-9).expect("inside");
                assert!((q.h - h).abs() < 1e-9, "{k}: h {} vs {h}", q.h);
                for i in 0..3 {
                    assert!((q.bary[i] - p.bary[i]).abs() < 1e-9);
                }
            }
        }
    }

    #[test]
    fn crossings_of_a_ray_through_the_prism_lie_on_faces() {
        let mesh = Shape::Torus.mesh(16);
        let pr = Prism::of(&mesh, 5, 0.05, 1.0);
        // Aim from far outside at an interior point.
        let inner = pr.point(&PrismPoint {
            bary: [0.3, 0.3, 0.4],
            h: 0.4,
        });
        let o = [inner[0] + 2.0, inner[1] + 1.0, inner[2] + 3.0];
        let w = sub(inner, o);
        let xs = pr.crossings(o, w);
        assert!(xs.len() >= 2, "{xs:?}");
        for x in &xs {
            let world = [
                o[0] + x.alpha * w[0],
                o[1] + x.alpha * w[1],
                o[2] + x.alpha * w[2],
            ];
            let on = pr.point(&x.at);
            assert!(super::super::norm(sub(world, on)) < 1e-9, "{x:?}");
        }
        assert!(xs[0].alpha < 1.0 && xs[xs.len() - 1].alpha > 1.0);
    }
}
