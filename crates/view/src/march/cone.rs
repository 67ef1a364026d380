//! `cone`: conservative cone step mapping (Dummer 2006, with the footprint-
//! robust cones of `docs/design.md` §10), stepping on the global grid where the
//! cones are too narrow to help, then bisection of the bracket.
//!
//! Every loop body at `α = lo` (with `f(lo) > 0`) reads the cone ratio `c` of
//! the texel nearest to `P(lo)` (one zone fetch) and moves to
//! `next = min(max(lo + β, α_k), α_X)`, where `β` is the cone step (no point of
//! `[lo, lo + β)` is on or below the surface) and `α_k` the first grid point
//! after `lo`. So the search never steps past a crossing a cone proves absent,
//! and never takes a step longer than a cone allows or shorter than the grid's:
//! wherever `linear` with the same `samples` finds a first sample below the
//! surface, this search finds one no later (every grid point it jumps over
//! lies inside a cone, above the surface). The first `next` with `f ≤ 0`
//! brackets the hit, refined by [`bisect_refine`] (`refine` bisections; the
//! hit is the bracket's lower-surface end, as in relief).
//!
//! The cone step (§10): the ray point `P(lo + β)` stays strictly inside the cone
//! of slope `1/c` with its apex on the surface below `P(lo)` while
//! `β·(r − c·d_z) < c·f`, with `r = max(|d_s|, |d_t|)` (the cone is square:
//! L∞ distances); every f32 rounding of the ray point, the bilinear height and
//! the quotient is covered by moving the cone in by [`CONE_EPS`] vertically and
//! horizontally: `β = (c·(f − ε) − ε)/(r − c·d_z)`, 0 when that is not positive,
//! [`FAR`] when the ray climbs at least as steeply as the cone (`r − c·d_z ≤ 0`).

use super::linear::linear_search_with;
use super::{
    bisect_refine, first_grid_index_after, grid_alpha, horizontal_rate, MarchParams, MarchResult,
    Probe, Search, FAR, ZONE_EPS,
};
use crate::{ConeMap, PrismRay, Surface};

/// Margin by which every cone is moved in (vertically and horizontally, prism
/// units): the zone marcher's `ZONE_EPS = 2⁻¹⁹`, twice the worst f32 rounding
/// of the ray point and the bilinear evaluation (see `zones.rs`), also above
/// the rounding of `lo + β` for `β ≤ 2`.
pub const CONE_EPS: f32 = ZONE_EPS;

/// The cone step from a point `f > 0` above the surface along `dir` with cone
/// ratio `ratio` (see the module docs). Twin of `sz_cone_step` in WGSL.
#[inline]
pub fn cone_step(ratio: f32, f: f32, dir: [f32; 3]) -> f32 {
    let num = ratio * (f - CONE_EPS) - CONE_EPS;
    if !(num > 0.0) {
        return 0.0;
    }
    let den = horizontal_rate(dir) - ratio * dir[2];
    if !(den > 0.0) {
        return FAR;
    }
    (num / den).min(FAR)
}

/// The cone search over `[0, α_X]` (at most [`super::MAX_STEPS`] samples, `f(0)`
/// included), returning the bracket of the first sample on or below the
/// surface: [`linear_search_with`] whose next sample is [`cone_next`]. Twin of
/// `sz_linear_search` in the cone variant (whose `sz_next_sample` is the cone step).
pub fn cone_search(probe: &mut Probe, cone: &ConeMap, params: &MarchParams) -> Search {
    linear_search_with(probe, params, |p, _, lo, f_lo, delta, end| {
        cone_next(p, cone, lo, f_lo, delta, end)
    })
}

/// The cone search's next sample from `lo` (`f(lo) = f_lo > 0`): the cone
/// step, at least to the first grid point after `lo`, at most `α_X` (module
/// docs; one zone fetch). Twin of the cone variant's `sz_next_sample` in WGSL.
pub fn cone_next(
    probe: &mut Probe,
    cone: &ConeMap,
    lo: f32,
    f_lo: f32,
    delta: f32,
    end: f32,
) -> f32 {
    let ratio = probe.cone_ratio(cone, probe.ray.at(lo));
    let step = cone_step(ratio, f_lo, probe.ray.dir);
    let g = grid_alpha(first_grid_index_after(lo, delta), delta, end);
    (lo + step).max(g).min(end)
}

/// `cone`: [`cone_search`], then [`bisect_refine`]; hit `α = hi`. A surface
/// without a cone map gives a capped miss (the CLI and the GPU renderer refuse
/// such a bundle before marching).
pub fn march_cone(surface: &Surface, ray: &PrismRay, params: &MarchParams) -> MarchResult {
    let mut probe = Probe::new(surface, ray);
    let (refine, over) = params.refine_budget();
    probe.capped |= over;
    let Some(cone) = surface.cone.as_ref() else {
        probe.capped = true;
        return probe.miss();
    };
    match cone_search(&mut probe, cone, params) {
        Search::EnteredBelow | Search::Miss => probe.miss(),
        Search::AtEntry => probe.hit(0.0),
        Search::Bracket { lo, hi, .. } => {
            let a = bisect_refine(&mut probe, lo, hi, refine);
            probe.hit(a)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cone_step_edges() {
        // No room above the margin: no step.
        assert_eq!(cone_step(1.0, CONE_EPS, [0.0, 0.0, -1.0]), 0.0);
        assert_eq!(cone_step(0.0, 0.5, [0.6, 0.0, -0.8]), 0.0);
        // Climbing inside the cone: unbounded.
        assert_eq!(cone_step(1.0, 0.5, [0.6, 0.0, 0.8]), FAR);
        // Straight down: the step is the height above the apex less the margins.
        let b = cone_step(0.25, 0.5, [0.0, 0.0, -1.0]);
        let want = (0.25 * (0.5 - CONE_EPS) - CONE_EPS) / 0.25;
        assert_eq!(b, want);
        assert!(b < 0.5);
        // NaN never escapes.
        assert_eq!(cone_step(f32::NAN, 0.5, [0.0, 0.0, -1.0]), 0.0);
    }
}
