//! `pom` (parallax occlusion mapping, Tatarchuk 2006): linear search, then one
//! linear interpolation between the last two samples (`docs/design.md` §6).

use super::{linear_search, MarchParams, MarchResult, Probe, Search};
use crate::{PrismRay, Surface};

/// Root of the chord through `(lo, f_lo)` and `(hi, f_hi)`:
/// `α = lo + (hi − lo)·f_lo/(f_lo − f_hi)`. With `f_lo > 0 ≥ f_hi` the
/// denominator is `≥ f_lo > 0` (f32 subtraction is monotone), so the fraction
/// lies in `(0, 1]`; the result is clamped to `hi` because the rounded product
/// may overshoot it by an ulp. Twin of `chord_root` in WGSL.
#[inline]
pub fn chord_root(lo: f32, f_lo: f32, hi: f32, f_hi: f32) -> f32 {
    let frac = f_lo / (f_lo - f_hi);
    (lo + (hi - lo) * frac).min(hi)
}

/// `pom`: linear search, then the chord root of the bracketing samples (no
/// extra fetch; `params.refine` is ignored).
pub fn march_pom(surface: &Surface, ray: &PrismRay, params: &MarchParams) -> MarchResult {
    let mut probe = Probe::new(surface, ray);
    match linear_search(&mut probe, params) {
        Search::EnteredBelow | Search::Miss => probe.miss(),
        Search::AtEntry => probe.hit(0.0),
        Search::Bracket { lo, f_lo, hi, f_hi } => probe.hit(chord_root(lo, f_lo, hi, f_hi)),
    }
}
