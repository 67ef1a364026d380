//! `relief` (Policarpo et al. 2005): linear search, then bisection of the
//! bracketing grid interval (`docs/design.md` §6).

use super::{linear_search, MarchParams, MarchResult, Probe, Search};
use crate::{PrismRay, Surface};

/// `refine` bisections of `[lo, hi]` with `f(lo) > 0 ≥ f(hi)`: `mid = (lo + hi)/2`,
/// `f(mid) ≤ 0 → hi = mid`, else `lo = mid`. Returns the final `hi` (always a
/// point on or below the surface). Stops early when `mid` rounds to an end
/// (no progress is possible; further iterations would only repeat it).
/// Twin of `bisect_refine` in WGSL.
pub fn bisect_refine(probe: &mut Probe, lo: f32, hi: f32, refine: u32) -> f32 {
    let mut lo = lo;
    let mut hi = hi;
    for _ in 0..refine {
        let mid = (lo + hi) * 0.5;
        if !(mid > lo && mid < hi) {
            break;
        }
        probe.iterations += 1;
        if probe.f(mid) <= 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi
}

/// `relief`: linear search, then [`bisect_refine`]; hit `α = hi`.
pub fn march_relief(surface: &Surface, ray: &PrismRay, params: &MarchParams) -> MarchResult {
    let mut probe = Probe::new(surface, ray);
    let (refine, over) = params.refine_budget();
    probe.capped |= over;
    match linear_search(&mut probe, params) {
        Search::EnteredBelow | Search::Miss => probe.miss(),
        Search::AtEntry => probe.hit(0.0),
        Search::Bracket { lo, hi, .. } => {
            let a = bisect_refine(&mut probe, lo, hi, refine);
            probe.hit(a)
        }
    }
}
