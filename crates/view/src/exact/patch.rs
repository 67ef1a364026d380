//! The ray against one bilinear patch: first `α` in a cell with `f(α) ≤ 0`.
//!
//! Inside cell `(i0, j0)` (between texel centres `i0, i0+1` and `j0, j0+1`)
//! the surface is `M(u, v) = lerp(lerp(h00, h10, u), lerp(h01, h11, u), v)`
//! with `u = x − i0`, `v = y − j0`, `x = s·W − 0.5`, `y = t·H − 0.5`.
//! Writing `B = h10 − h00`, `C = h01 − h00`, `D = h11 − h10 − h01 + h00`,
//! `M = h00 + B·u + C·v + D·u·v`. Along the ray, with `τ = α − α0` measured
//! from the cell entry `α0` and `u = u0 + τ·du`, `v = v0 + τ·dv`,
//! `z = z0 + τ·dz`:
//!
//! ```text
//! f(τ) = z − M = c0 + c1·τ + c2·τ²
//!   c0 = f(α0)
//!   c1 = dz − (B·du + C·dv + D·(u0·dv + v0·du))
//!   c2 = −D·du·dv
//! ```
//!
//! The roots come from the cancellation-free pair `q = −(c1 + sign(c1)·√disc)/2`,
//! `τ1 = q/c2`, `τ2 = c0/q` (never `−c1 ± √disc` with like-magnitude terms).
//! A quadratic's minimum over an interval lies at an end or at the vertex
//! `−c1/(2·c2)`, so evaluating `f` (directly, not through the coefficients)
//! at the roots, the vertex and the cell exit, in increasing order, finds the
//! first point of the cell with `f ≤ 0` whatever rounding did to the
//! coefficients: a degenerate quadratic (flat or planar patch, `c2 ≈ 0`), a
//! tangent touch (`disc ≈ 0`, accepted when `f(vertex) ≤ 0`) or a root pushed
//! just outside the cell only change which candidate is the first one with
//! `f ≤ 0`. When that candidate is not itself a computed root, the crossing is
//! bracketed by the previous candidate (`f > 0`) and it (`f ≤ 0`) on a
//! monotone piece of `f` and is located by bisection.

/// Bisection steps when a crossing must be bracketed (f64 has 53 bits; a
/// bracket that stops shrinking ends the loop earlier).
const MAX_BISECT: u32 = 80;

/// A ray expressed in the local coordinates of one bilinear cell.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PatchRay {
    /// Corner heights `h00, h10, h01, h11` (u first, then v).
    pub h: [f64; 4],
    /// `u` at `α = 0` (`x_E − i0`) and its rate `du/dα`.
    pub u0: f64,
    /// `du/dα = d_s·W`.
    pub du: f64,
    /// `v` at `α = 0` (`y_E − j0`).
    pub v0: f64,
    /// `dv/dα = d_t·H`.
    pub dv: f64,
    /// `z` at `α = 0`.
    pub z0: f64,
    /// `dz/dα`.
    pub dz: f64,
}

impl PatchRay {
    /// `f(α) = z(α) − M(u(α), v(α))`, the patch extended bilinearly.
    #[inline]
    pub(crate) fn f(&self, alpha: f64) -> f64 {
        let u = self.u0 + alpha * self.du;
        let v = self.v0 + alpha * self.dv;
        let [h00, h10, h01, h11] = self.h;
        let top = h00 + (h10 - h00) * u;
        let bottom = h01 + (h11 - h01) * u;
        let m = top + (bottom - top) * v;
        self.z0 + alpha * self.dz - m
    }

    /// Smallest `α ∈ [a0, a1]` with `f(α) ≤ 0`, if any (`a0 ≤ a1`).
    pub(crate) fn first_hit(&self, a0: f64, a1: f64) -> Option<f64> {
        let c0 = self.f(a0);
        if c0 <= 0.0 {
            return Some(a0);
        }
        let len = a1 - a0;
        if len.is_nan() || len <= 0.0 {
            return None;
        }
        let [h00, h10, h01, h11] = self.h;
        let b = h10 - h00;
        let c = h01 - h00;
        let d = h11 - h10 - h01 + h00;
        let ua = self.u0 + a0 * self.du;
        let va = self.v0 + a0 * self.dv;
        let c1 = self.dz - (b * self.du + c * self.dv + d * (ua * self.dv + va * self.du));
        let c2 = -d * self.du * self.dv;

        // Candidates τ in (0, len): (τ, is_root). At most two roots and a vertex.
        let mut cand = [(0.0f64, false); 3];
        let mut n = 0usize;
        let mut push = |tau: f64, is_root: bool| {
            if tau.is_finite() && tau > 0.0 && tau < len {
                cand[n] = (tau, is_root);
                n += 1;
            }
        };
        if c2 == 0.0 {
            // Linear (planar or flat patch, or a ray along u or v only).
            if c1 < 0.0 {
                push(-c0 / c1, true);
            }
        } else {
            let disc = c1 * c1 - 4.0 * c2 * c0;
            if disc >= 0.0 {
                let q = -0.5 * (c1 + disc.sqrt().copysign(c1));
                // c0 > 0 and c2 ≠ 0 make q ≠ 0 unless it underflowed.
                if q != 0.0 {
                    push(q / c2, true);
                    push(c0 / q, true);
                }
            }
            // Vertex: the minimum when c2 > 0 (a tangent touch lives here).
            push(-c1 / (2.0 * c2), false);
        }
        let cand = &mut cand[..n];
        cand.sort_by(|x, y| x.0.total_cmp(&y.0));

        let mut lo = a0; // last point known to have f > 0
        for &(tau, is_root) in cand.iter().chain(std::iter::once(&(len, false))) {
            let alpha = if tau == len { a1 } else { a0 + tau };
            if self.f(alpha) <= 0.0 {
                return Some(if is_root {
                    alpha
                } else {
                    self.bisect(lo, alpha)
                });
            }
            lo = alpha;
        }
        None
    }

    /// First crossing in `(lo, hi]` with `f(lo) > 0 ≥ f(hi)` and `f` monotone
    /// there; returns the smallest `hi` found with `f(hi) ≤ 0`.
    fn bisect(&self, mut lo: f64, mut hi: f64) -> f64 {
        for _ in 0..MAX_BISECT {
            let mid = lo + 0.5 * (hi - lo);
            if mid <= lo || mid >= hi {
                break;
            }
            if self.f(mid) <= 0.0 {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        hi
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ray(h: [f64; 4], u0: f64, du: f64, v0: f64, dv: f64, z0: f64, dz: f64) -> PatchRay {
        PatchRay {
            h,
            u0,
            du,
            v0,
            dv,
            z0,
            dz,
        }
    }

    /// Brute force: first of 10^6 samples with f ≤ 0.
    fn dense(p: &PatchRay, a0: f64, a1: f64) -> Option<f64> {
        let n = 1_000_000;
        (0..=n)
            .map(|k| a0 + (a1 - a0) * k as f64 / n as f64)
            .find(|&a| p.f(a) <= 0.0)
    }

    #[test]
    fn saddle_two_roots_picks_first() {
        // Saddle h = u·v (h00 = h10 = h01 = 0, h11 = 1), ray along the diagonal
        // at constant z = 0.25: f = 0.25 − τ², root at τ = 0.5.
        let p = ray([0.0, 0.0, 0.0, 1.0], 0.0, 1.0, 0.0, 1.0, 0.25, 0.0);
        let a = p.first_hit(0.0, 1.0).unwrap();
        assert!((a - 0.5).abs() < 1e-15, "{a}");
        let want = dense(&p, 0.0, 1.0).unwrap();
        assert!(a <= want && want - a < 2e-6);
    }

    #[test]
    fn tangent_touch_of_concave_patch() {
        // Saddle M = u·v with u = τ, v = 1 − τ: M = τ − τ², and z = 0.25
        // gives f = (τ − 0.5)², a double root (disc = 0).
        let p = ray([0.0, 0.0, 0.0, 1.0], 0.0, 1.0, 1.0, -1.0, 0.25, 0.0);
        let a = p.first_hit(0.0, 1.0).unwrap();
        assert!((a - 0.5).abs() < 1e-7, "{a}");
        assert!(p.f(a) <= 0.0);
        // Lift it by 1e-12: no touch.
        let q = ray([0.0, 0.0, 0.0, 1.0], 0.0, 1.0, 1.0, -1.0, 0.25 + 1e-12, 0.0);
        assert_eq!(q.first_hit(0.0, 1.0), None);
    }

    #[test]
    fn linear_and_flat() {
        // Flat patch at 0.25, descending ray: f = 0.5 − 0.5τ, root 1.0 (all exact).
        let p = ray([0.25; 4], 0.1, 0.2, 0.1, 0.3, 0.75, -0.5);
        assert_eq!(p.first_hit(0.0, 2.0), Some(1.0));
        assert_eq!(p.first_hit(0.0, 0.999), None);
        // Root exactly at the exit.
        assert_eq!(p.first_hit(0.0, 1.0), Some(1.0));
        // Entry on the surface.
        let e = ray([0.25; 4], 0.1, 0.2, 0.1, 0.3, 0.25, 0.1);
        assert_eq!(e.first_hit(0.0, 1.0), Some(0.0));
    }

    #[test]
    fn nearly_linear_quadratic_keeps_precision() {
        // c2 tiny: D = 1e-12 ramp; the root must still satisfy |f| tiny.
        let p = ray([0.0, 1.0, 0.0, 1.0 + 1e-12], 0.0, 1.0, 0.0, 1.0, 0.7, -0.1);
        let a = p.first_hit(0.0, 1.0).unwrap();
        assert!(p.f(a).abs() < 1e-15, "f = {}", p.f(a));
        let want = dense(&p, 0.0, 1.0).unwrap();
        assert!(a <= want && want - a < 2e-6);
    }
}
