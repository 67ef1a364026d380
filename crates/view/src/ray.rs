//! Rays in prism coordinates and their entry/exit by a slab test.
//!
//! The prism is the unit cube `[0,1]³` in (s, t, z). A ray is kept as its entry
//! point `E`, unit direction `d` and the exit parameter `α_X`, so that
//! `P(α) = E + α·d` for `α ∈ [0, α_X]`. WGSL twin: `prism_entry_exit` in
//! `shaders/ray.wgsl` (keep in sync).
//!
//! # The floor sits a hair below z = 0
//!
//! The slab test clips `z` to `[PRISM_FLOOR, 1]` with `PRISM_FLOOR = −2⁻²⁰`,
//! not `[0, 1]`. A ray that reaches a height-0 part of the surface meets it
//! exactly where it would leave a `[0, 1]` prism, and `z(α_X) = E_z + α_X·d_z`
//! then rounds to ±1 ulp: hit or miss would be decided by rounding (and by
//! whether a GPU contracts the expression into an fma), leaving speckled holes
//! in every 0-height groove of an 8-bit map. Continuing the ray ≈ 16 ulps
//! below the floor makes `f(α_X) ≤ −2⁻²⁰ < 0` there for every surface
//! (heights are ≥ 0), so the hit is found and refined back to `z ≈ 0`.
//!
//! # The entry point lies exactly on its face
//!
//! The same kind of rounding at the other end: `E = o + τ_near·d` lands within
//! an ulp or so of the face the ray enters by, on either side. Through the lid
//! that gave `E_z = 1 − ε`, below a surface at full height, so the ray counted
//! as entering below it and was discarded (holes on every plateau at h = 1).
//! The coordinate of the entry face is therefore set to the face's value
//! (`z = 1` for the lid): a lid entry has `f(0) = 1 − M ≥ 0` always.

// `!(a > b)` is deliberate: it is true when either side is NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

/// Lower `z` bound of the slab test (module docs): just below the floor so
/// that a ray reaching a height-0 surface is inside the prism when it does.
pub const PRISM_FLOOR: f32 = -1.0 / 1_048_576.0;

/// A ray clipped to the prism.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PrismRay {
    /// Entry point `E` (on the prism boundary, or the origin if it starts inside).
    pub entry: [f32; 3],
    /// Unit direction in prism coordinates.
    pub dir: [f32; 3],
    /// Exit parameter `α_X ≥ 0` (distance from `E` to the exit `X`).
    pub alpha_exit: f32,
}

impl PrismRay {
    /// The ray aimed at the floor point `(s, t, 0)` of a `width × height` map at
    /// `depth`, coming from `angle` degrees off the normal at `azimuth` degrees
    /// (world axes, as the camera's orbit): the world direction is mapped to
    /// prism coordinates (`docs/design.md` §1), the origin backed off above the
    /// lid (or far outside for grazing rays), and the ray clipped to the prism.
    /// Exact zeros for the axis-aligned cases. `None` when it misses the prism.
    pub fn aimed(
        width: usize,
        height: usize,
        depth: f32,
        target: [f64; 2],
        angle: f64,
        azimuth: f64,
    ) -> Option<PrismRay> {
        let (th, ph) = (angle.to_radians(), azimuth.to_radians());
        let clean = |v: f64| if v.abs() < 1e-15 { 0.0 } else { v };
        let world = [
            clean(th.sin() * ph.cos()),
            clean(th.sin() * ph.sin()),
            -th.cos(),
        ];
        let d = [
            world[0],
            world[1] * width as f64 / height as f64,
            world[2] / depth as f64,
        ];
        let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        let d = d.map(|v| v / len);
        let back = if d[2] < -1e-6 {
            (1.5 / -d[2]).min(1e4)
        } else {
            10.0
        };
        let o = [
            target[0] - back * d[0],
            target[1] - back * d[1],
            -back * d[2],
        ];
        PrismRay::clip(o.map(|v| v as f32), d.map(|v| v as f32))
    }

    /// Point at parameter `alpha`.
    #[inline]
    pub fn at(&self, alpha: f32) -> [f32; 3] {
        [
            self.entry[0] + alpha * self.dir[0],
            self.entry[1] + alpha * self.dir[1],
            self.entry[2] + alpha * self.dir[2],
        ]
    }

    /// Clips the ray `origin + τ·dir` (τ ≥ 0, `dir` non-zero) to the unit cube.
    /// `dir` is normalized here. Returns `None` when the ray misses the cube.
    /// A zero direction component gives infinite slab distances, handled by
    /// comparison only (never multiplied).
    pub fn clip(origin: [f32; 3], dir: [f32; 3]) -> Option<PrismRay> {
        let len = (dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]).sqrt();
        if !(len > 0.0) || !len.is_finite() {
            return None;
        }
        let d = [dir[0] / len, dir[1] / len, dir[2] / len];
        let mut t_near = 0.0f32;
        let mut t_far = f32::INFINITY;
        // The slab that sets t_near: the face the ray enters by (none when the
        // origin is inside the prism).
        let mut entry_axis = usize::MAX;
        let lower = [0.0, 0.0, PRISM_FLOOR];
        for k in 0..3 {
            if d[k] == 0.0 {
                if origin[k] < lower[k] || origin[k] > 1.0 {
                    return None;
                }
                continue;
            }
            let inv = 1.0 / d[k];
            let a = (lower[k] - origin[k]) * inv;
            let b = (1.0 - origin[k]) * inv;
            let (lo, hi) = if a < b { (a, b) } else { (b, a) };
            if lo > t_near {
                t_near = lo;
                entry_axis = k;
            }
            t_far = t_far.min(hi);
        }
        if !(t_near <= t_far) || !t_far.is_finite() {
            return None;
        }
        let mut entry = [
            origin[0] + t_near * d[0],
            origin[1] + t_near * d[1],
            origin[2] + t_near * d[2],
        ];
        for (v, lo) in entry.iter_mut().zip(lower) {
            *v = v.clamp(lo, 1.0);
        }
        // E lies exactly on the face it enters by (design §6, the entry rule):
        // `o + τ·d` rounds to either side of it, and a lid entry at
        // z = 1 − ulp would be "below" a full-height surface and discarded.
        if entry_axis < 3 {
            let k = entry_axis;
            entry[k] = if d[k] > 0.0 { lower[k] } else { 1.0 };
        }
        // α_X measured from E, not as t_far − t_near: an eye far away in prism
        // units (the z scale is 1/depth) makes both large, and their
        // difference would carry an error of their ulp (≈ 4e-6 at 32), more
        // than the PRISM_FLOOR margin.
        let mut alpha_exit = f32::INFINITY;
        for k in 0..3 {
            if d[k] != 0.0 {
                let bound = if d[k] > 0.0 { 1.0 } else { lower[k] };
                alpha_exit = alpha_exit.min((bound - entry[k]) / d[k]);
            }
        }
        Some(PrismRay {
            entry,
            dir: d,
            alpha_exit: alpha_exit.max(0.0),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rays_reaching_the_floor_end_below_it() {
        // A ray ending on z = 0 continues to PRISM_FLOOR, so f(α_X) < 0 on a
        // height-0 surface whatever the rounding of E_z + α_X·d_z.
        for k in 0..200 {
            let a = k as f32 * 0.037;
            let dir = [a.cos() * 0.7, a.sin() * 0.7, -0.3 - 0.002 * k as f32];
            let r = PrismRay::clip([0.5, 0.5, 1.0], dir).unwrap();
            // Leaves through the floor (not a side wall), decided in f64 with margin.
            let (e, d) = (r.entry.map(f64::from), r.dir.map(f64::from));
            let floor = (e[2] - f64::from(PRISM_FLOOR)) / -d[2];
            let wall = |k: usize| {
                if d[k] > 0.0 {
                    (1.0 - e[k]) / d[k]
                } else {
                    -e[k] / d[k]
                }
            };
            if floor < wall(0).min(wall(1)) - 1e-4 {
                let x = r.at(r.alpha_exit);
                assert!(x[2] < 0.0 && x[2] > 2.0 * PRISM_FLOOR, "exit z {}", x[2]);
            }
        }
    }

    #[test]
    fn vertical_ray_through_lid() {
        let r = PrismRay::clip([0.3, 0.7, 2.0], [0.0, 0.0, -1.0]).unwrap();
        assert_eq!(r.entry, [0.3, 0.7, 1.0]);
        assert_eq!(r.alpha_exit, 1.0 - PRISM_FLOOR);
        assert!(PrismRay::clip([1.3, 0.7, 2.0], [0.0, 0.0, -1.0]).is_none());
    }

    #[test]
    fn oblique_ray_exits_side() {
        let r = PrismRay::clip([-1.0, 0.5, 0.5], [1.0, 0.0, 0.0]).unwrap();
        assert_eq!(r.entry, [0.0, 0.5, 0.5]);
        assert!((r.alpha_exit - 1.0).abs() < 1e-6);
    }
}
