//! `linear`: uniform steps on the global grid; the first sample with `f ≤ 0`
//! is the hit (`docs/design.md` §6). Also the search every refining method
//! (relief, pom) starts with.

use super::{grid_alpha, MarchParams, MarchResult, Probe, MAX_STEPS};
use crate::{PrismRay, Surface};

/// Outcome of the linear search over `[0, α_X]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Search {
    /// `f(0) < 0`: the ray enters through a side wall below the surface.
    EnteredBelow,
    /// No grid sample is below the surface (or the step cap was reached,
    /// then `Probe::capped` is set).
    Miss,
    /// `f(0) = 0`: the entry point lies on the surface (hit at `α = 0`, no
    /// interval to refine).
    AtEntry,
    /// First sample below the surface at `hi = α_k`; `lo = α_{k−1}` with
    /// `f_lo > 0 ≥ f_hi`.
    Bracket {
        /// Last sample above the surface.
        lo: f32,
        /// `f(lo) > 0`.
        f_lo: f32,
        /// First sample on or below the surface.
        hi: f32,
        /// `f(hi) ≤ 0`.
        f_hi: f32,
    },
}

/// Samples `α_k = k·Δ` (`k = 0, 1, …`, the last clamped to `α_X`) until
/// `f(α_k) ≤ 0`, at most [`MAX_STEPS`] samples. Twin of `sz_linear_search`
/// with `sz_next_sample` = the grid point in WGSL.
pub fn linear_search(probe: &mut Probe, params: &MarchParams) -> Search {
    linear_search_with(probe, params, |_, k, _, _, delta, end| {
        grid_alpha(k, delta, end)
    })
}

/// The search loop of [`linear_search`] and of the cone search
/// ([`super::cone_search`]): from `f(0)`, samples `α = next(probe, k, lo,
/// f(lo), Δ, α_X)` (`k = 1, 2, …`; `lo` the last sample, above the surface)
/// until `f(α) ≤ 0`, at most [`MAX_STEPS`] samples with `f(0)`; `next` must
/// return a point in `(lo, α_X]`. Twin of `sz_linear_search` in WGSL, whose
/// next sample is the hook `sz_next_sample` (the grid point, or the cone
/// step in the cone variant).
pub fn linear_search_with(
    probe: &mut Probe,
    params: &MarchParams,
    mut next: impl FnMut(&mut Probe, u32, f32, f32, f32, f32) -> f32,
) -> Search {
    let delta = params.delta();
    let end = probe.ray.alpha_exit;
    if !(delta > 0.0 && delta.is_finite()) {
        // Unvalidated parameters: refuse to sample rather than produce NaN.
        probe.capped = true;
        return Search::Miss;
    }
    probe.iterations += 1;
    let f0 = probe.f(0.0);
    if f0 < 0.0 {
        return Search::EnteredBelow;
    }
    if f0 == 0.0 {
        return Search::AtEntry;
    }
    let mut lo = 0.0f32;
    let mut f_lo = f0;
    let mut k = 1u32;
    // `f(0)` was sample number one.
    while k < MAX_STEPS {
        if lo >= end {
            return Search::Miss;
        }
        probe.iterations += 1;
        let a = next(probe, k, lo, f_lo, delta, end);
        let fa = probe.f(a);
        if fa <= 0.0 {
            return Search::Bracket {
                lo,
                f_lo,
                hi: a,
                f_hi: fa,
            };
        }
        lo = a;
        f_lo = fa;
        k += 1;
    }
    if lo < end {
        probe.capped = true;
    }
    Search::Miss
}

/// `linear`: the hit is the first grid sample with `f ≤ 0`.
pub fn march_linear(surface: &Surface, ray: &PrismRay, params: &MarchParams) -> MarchResult {
    let mut probe = Probe::new(surface, ray);
    match linear_search(&mut probe, params) {
        Search::EnteredBelow | Search::Miss => probe.miss(),
        Search::AtEntry => probe.hit(0.0),
        Search::Bracket { hi, .. } => probe.hit(hi),
    }
}
