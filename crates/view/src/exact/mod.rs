//! Exact ground truth: the first intersection of a prism ray with the bilinear
//! surface, in f64 (`docs/design.md` §6, §7).
//!
//! # Definition
//! The ray is `P(α) = E + α·d`, `α ∈ [0, α_X]`, with `E`, `d`, `α_X` the
//! [`PrismRay`]'s f32 fields converted to f64. `M` is the bilinear
//! reconstruction of the stored f32 heights (§1: texel centres at
//! `(i + 0.5)/W`, indices resolved by the border mode), evaluated in f64, and
//! `f(α) = z(α) − M(s(α), t(α))`. The hit is the smallest `α ∈ [0, α_X]`
//! with `f(α) ≤ 0`; if `f(0) < 0` the ray enters through a side wall below the
//! surface and the result is a miss (the marchers' rule).
//!
//! # Cells
//! In texel coordinates `x = s·W − 0.5`, `y = t·H − 0.5` the texel centres are
//! the integers. Cell `cx ∈ [0, W]` covers `x ∈ [cx − 1, cx]` and uses texel
//! columns `cx − 1` and `cx` resolved by the border mode (likewise rows), so
//! the prism's `x ∈ [−0.5, W − 0.5]` is covered by `W + 1` cells, the outer two
//! half used. Under clamp both columns of cell 0 (and of cell `W`) resolve to
//! the same edge texel: the outer half-texel strip is constant across that
//! axis. Under wrap cells 0 and `W` both span texels `W − 1 → 0`: the seam
//! patch. Rays never wrap: the prism is `[0, 1]²`, a ray leaves it at a side.
//! Inside a cell `M` is one bilinear patch, and `f` along the ray is a
//! quadratic solved in `patch`.
//!
//! # Walk
//! A 2-D DDA over cells, accelerated by a maximum pyramid over cells
//! (`pyramid`): at the current `α` the walk looks at the block of the current
//! level containing the current cell; over the block's `α`-range the ray's
//! `z` is linear, so its minimum is at an end, and if that minimum is above the
//! block maximum the whole block is skipped and the walk climbs a level;
//! otherwise it descends, and at level 0 it solves the cell's patch.
//! Boundary crossings are computed from the boundary's coordinate each time
//! (`α = (k − x_E)/d_x`, no accumulated increments); a zero direction
//! component gives an infinite crossing parameter that is only compared. The
//! cell a ray occupies when it sits exactly on a boundary is the one it moves
//! into (direction-aware floor); ties (corners) advance both axes.

mod patch;
mod pyramid;

use crate::{PrismRay, Surface};
use patch::PatchRay;
use pyramid::MaxPyramid;

/// A block is skipped only when the ray clears its maximum by this much. The
/// f64 evaluation of a bilinear patch can exceed its largest corner by a few
/// ulps (lerp rounding); the margin keeps the skip from ever jumping a point
/// where the evaluated `f` is `≤ 0`. Unskipped blocks are solved exactly, so
/// the margin only costs work, never accuracy.
const SKIP_MARGIN: f64 = 1e-14;

/// Result of [`ExactTracer::trace`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExactHit {
    /// Whether the ray meets the surface in `[0, α_X]` (and `f(0) ≥ 0`).
    pub hit: bool,
    /// Hit parameter. On a miss: `α_X` (the exit), or 0 for a ray with a
    /// non-finite field or a negative `α_X`.
    pub alpha: f64,
    /// `E + α·d` in prism coordinates (f64), at `alpha` above.
    pub point: [f64; 3],
    /// Pyramid nodes examined, all levels together, including the level-0
    /// cells whose patch was solved (a work measure, not a fetch count).
    pub cells_visited: u32,
}

/// Exact ray caster over one surface: the texels, the cell-to-texel index
/// tables and the maximum pyramid over cells.
#[derive(Debug, Clone)]
pub struct ExactTracer {
    width: usize,
    height: usize,
    /// Stored heights, row-major, as in [`Surface::heights`].
    heights: Vec<f32>,
    /// Per cell column `cx ∈ [0, W]`: texel columns of its `u = 0` and `u = 1` edges.
    cols: Vec<[u32; 2]>,
    /// Per cell row `cy ∈ [0, H]`: texel rows of its `v = 0` and `v = 1` edges.
    rows: Vec<[u32; 2]>,
    pyramid: MaxPyramid,
}

/// Texel indices `(resolve(c − 1), resolve(c))` for every cell `c ∈ [0, n]`.
fn cell_texels(n: usize, border: mapgen::Border) -> Vec<[u32; 2]> {
    (0..=n as i64)
        .map(|c| [border.resolve(c - 1, n) as u32, border.resolve(c, n) as u32])
        .collect()
}

/// The cell `[c − 1, c]` that a ray at coordinate `x` moving with rate `d`
/// occupies (on a boundary: the one it moves into), clamped to `[0, n)`.
#[inline]
fn cell_of(x: f64, d: f64, n: usize) -> usize {
    let c = if d < 0.0 { x.ceil() } else { x.floor() + 1.0 };
    // `as` saturates (and maps NaN to 0); inputs are finite here anyway.
    (c.max(0.0) as usize).min(n - 1)
}

impl ExactTracer {
    /// Builds the tracer: copies the heights and builds the maximum pyramid
    /// over the `(W + 1) × (H + 1)` cells.
    pub fn new(surface: &Surface) -> ExactTracer {
        let (w, h) = (surface.width, surface.height);
        assert!(
            w > 0 && h > 0 && surface.heights.len() == w * h,
            "surface must hold width*height heights"
        );
        assert!(
            w < u32::MAX as usize && h < u32::MAX as usize,
            "surface too large for u32 indices"
        );
        let cols = cell_texels(w, surface.border);
        let rows = cell_texels(h, surface.border);
        let heights = surface.heights.clone();
        let (nx, ny) = (w + 1, h + 1);
        let mut cell_max = Vec::with_capacity(nx * ny);
        for r in &rows {
            let (r0, r1) = (r[0] as usize * w, r[1] as usize * w);
            for c in &cols {
                let (c0, c1) = (c[0] as usize, c[1] as usize);
                let m = heights[r0 + c0]
                    .max(heights[r0 + c1])
                    .max(heights[r1 + c0])
                    .max(heights[r1 + c1]);
                cell_max.push(m);
            }
        }
        let pyramid = MaxPyramid::build(nx, ny, cell_max);
        ExactTracer {
            width: w,
            height: h,
            heights,
            cols,
            rows,
            pyramid,
        }
    }

    /// The patch of cell `(cx, cy)` with the ray in its local coordinates.
    #[inline]
    fn patch(&self, cx: usize, cy: usize, ray: &Walk) -> PatchRay {
        let [c0, c1] = self.cols[cx].map(|c| c as usize);
        let [r0, r1] = self.rows[cy].map(|r| r as usize * self.width);
        let hh = |k: usize| f64::from(self.heights[k]);
        PatchRay {
            h: [hh(r0 + c0), hh(r0 + c1), hh(r1 + c0), hh(r1 + c1)],
            // u = x − i0 with i0 = cx − 1 (exact: both are short binary numbers).
            u0: ray.xe - (cx as f64 - 1.0),
            du: ray.dx,
            v0: ray.ye - (cy as f64 - 1.0),
            dv: ray.dy,
            z0: ray.ze,
            dz: ray.dz,
        }
    }

    /// First intersection of `ray` with the surface (see the module docs for
    /// the definition and the miss rule). Never panics and never returns NaN.
    pub fn trace(&self, ray: &PrismRay) -> ExactHit {
        let e = ray.entry.map(f64::from);
        let d = ray.dir.map(f64::from);
        let alpha_x = f64::from(ray.alpha_exit);
        let finite = e.iter().chain(d.iter()).all(|v| v.is_finite()) && alpha_x.is_finite();
        if !finite || alpha_x < 0.0 {
            return ExactHit {
                hit: false,
                alpha: 0.0,
                point: [0.0; 3],
                cells_visited: 0,
            };
        }
        let at = |a: f64| [e[0] + a * d[0], e[1] + a * d[1], e[2] + a * d[2]];
        let (w, h) = (self.width as f64, self.height as f64);
        let r = Walk {
            xe: e[0] * w - 0.5,
            ye: e[1] * h - 0.5,
            ze: e[2],
            dx: d[0] * w,
            dy: d[1] * h,
            dz: d[2],
        };
        let (nx, ny) = (self.width + 1, self.height + 1);
        let mut cx = cell_of(r.xe, r.dx, nx);
        let mut cy = cell_of(r.ye, r.dy, ny);

        let hit = |a: f64, visited: u32| ExactHit {
            hit: true,
            alpha: a,
            point: at(a),
            cells_visited: visited,
        };
        let miss = |visited: u32| ExactHit {
            hit: false,
            alpha: alpha_x,
            point: at(alpha_x),
            cells_visited: visited,
        };

        let f0 = self.patch(cx, cy, &r).f(0.0);
        if f0 < 0.0 {
            return miss(1);
        }
        if f0 == 0.0 {
            return hit(0.0, 1);
        }

        let top = self.pyramid.top();
        let mut level = top;
        let mut a = 0.0f64;
        let mut visited = 0u32;
        // Each iteration descends a level or advances past a block. Every
        // advance moves the crossed axis' cell index strictly forward (and the
        // other one never back), so there are at most nx + ny advances, and
        // each climbs at most one level, hence at most top + nx + ny descents.
        let cap = 2 * (nx + ny) + top + 8;
        for _ in 0..cap {
            let (bx, by) = (cx >> level, cy >> level);
            let (x_lo, x_hi) = (bx << level, (((bx + 1) << level).min(nx)) - 1);
            let (y_lo, y_hi) = (by << level, (((by + 1) << level).min(ny)) - 1);
            // Cell c spans [c − 1, c]: the block spans [x_lo − 1, x_hi].
            let ax_exit = exit_alpha(r.xe, r.dx, x_lo as f64 - 1.0, x_hi as f64);
            let ay_exit = exit_alpha(r.ye, r.dy, y_lo as f64 - 1.0, y_hi as f64);
            let a_exit = ax_exit.min(ay_exit).min(alpha_x).max(a);
            visited = visited.saturating_add(1);

            let z_lo = (r.ze + a * r.dz).min(r.ze + a_exit * r.dz);
            let block_max = f64::from(self.pyramid.max(level, bx, by));
            if z_lo <= block_max + SKIP_MARGIN {
                if level > 0 {
                    level -= 1;
                    continue;
                }
                if let Some(a_hit) = self.patch(cx, cy, &r).first_hit(a, a_exit) {
                    return hit(a_hit, visited);
                }
            }
            // Advance past the block.
            if a_exit >= alpha_x {
                return miss(visited);
            }
            let cross_x = ax_exit <= a_exit;
            let cross_y = ay_exit <= a_exit;
            a = a_exit;
            cx = match advance(cx, x_lo, x_hi, cross_x, r.xe + a * r.dx, r.dx, nx) {
                Some(c) => c,
                None => return miss(visited),
            };
            cy = match advance(cy, y_lo, y_hi, cross_y, r.ye + a * r.dy, r.dy, ny) {
                Some(c) => c,
                None => return miss(visited),
            };
            level = (level + 1).min(top);
        }
        debug_assert!(false, "exact walk exceeded its cap of {cap} iterations");
        miss(visited)
    }
}

/// The ray in texel coordinates: `x(α) = xe + α·dx`, `y(α) = ye + α·dy`,
/// `z(α) = ze + α·dz`.
#[derive(Debug, Clone, Copy)]
struct Walk {
    xe: f64,
    ye: f64,
    ze: f64,
    dx: f64,
    dy: f64,
    dz: f64,
}

/// `α` at which `e + α·d` leaves `[lo, hi]` (∞ when `d = 0`).
#[inline]
fn exit_alpha(e: f64, d: f64, lo: f64, hi: f64) -> f64 {
    if d > 0.0 {
        (hi - e) / d
    } else if d < 0.0 {
        (lo - e) / d
    } else {
        f64::INFINITY
    }
}

/// Next cell index on one axis after leaving a block spanning cells
/// `[lo, hi]`: the neighbour block's first cell if this axis was crossed
/// (`None` past the grid), else the cell at `x` clamped to the block and never
/// behind `c` (keeps indices monotone whatever the rounding).
#[inline]
fn advance(
    c: usize,
    lo: usize,
    hi: usize,
    crossed: bool,
    x: f64,
    d: f64,
    n: usize,
) -> Option<usize> {
    if crossed {
        if d > 0.0 {
            (hi + 1 < n).then_some(hi + 1)
        } else {
            lo.checked_sub(1)
        }
    } else if d > 0.0 {
        Some(cell_of(x, d, n).clamp(lo, hi).max(c))
    } else if d < 0.0 {
        Some(cell_of(x, d, n).clamp(lo, hi).min(c))
    } else {
        Some(c)
    }
}
