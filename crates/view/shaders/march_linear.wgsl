#define_import_path safezone::march_linear
#import safezone::constants::{SZ_MAX_STEPS}
#import safezone::march_common::{SzMarchParams, SzMarchResult, SzProbe, sz_delta, sz_f, sz_grid_alpha, sz_hit, sz_miss, sz_probe_new}
#import safezone::ray::{SzPrismRay}
#import safezone::surface::{SzSurface}
#ifdef METHOD_CONE
#import safezone::cone_step::{sz_next_sample}
#endif

// `linear`: uniform steps on the global grid; the first sample with f ≤ 0 is
// the hit. Also the search relief and pom start with, and the loop of cone's
// search (its next sample is the hook sz_next_sample: the grid point here,
// the cone step in march_cone.wgsl). Twin of crates/view/src/march/linear.rs
// (keep in sync). Composed for linear, relief, pom, zones (zones without
// skips) and cone.

#ifndef DILATION
// (Zones with skips, the only variant with DILATION, does not use it.)
// Search kinds; twin of march::Search.
const SZ_SEARCH_ENTERED_BELOW: u32 = 0u;
const SZ_SEARCH_MISS: u32 = 1u;
const SZ_SEARCH_AT_ENTRY: u32 = 2u;
const SZ_SEARCH_BRACKET: u32 = 3u;

// Outcome of sz_linear_search; lo/f_lo/hi/f_hi meaningful for SZ_SEARCH_BRACKET.
struct SzSearch {
    kind: u32,
    lo: f32,
    f_lo: f32,
    hi: f32,
    f_hi: f32,
}

// From f(0), samples α = sz_next_sample(probe, k, lo, f(lo), Δ, α_X) (k = 1,
// 2, …) until f(α) ≤ 0, at most SZ_MAX_STEPS samples with f(0); twin of
// march::linear_search_with (march::linear_search with the grid point,
// march::cone_search with the cone step).
fn sz_linear_search(probe: ptr<function, SzProbe>, params: SzMarchParams) -> SzSearch {
    let delta = sz_delta(params);
    let end = (*probe).ray.alpha_exit;
    if !(delta > 0.0) {
        (*probe).capped = true;
        return SzSearch(SZ_SEARCH_MISS, 0.0, 0.0, 0.0, 0.0);
    }
    (*probe).iterations += 1u;
    let f0 = sz_f(probe, 0.0);
    if f0 < 0.0 {
        return SzSearch(SZ_SEARCH_ENTERED_BELOW, 0.0, 0.0, 0.0, 0.0);
    }
    if f0 == 0.0 {
        return SzSearch(SZ_SEARCH_AT_ENTRY, 0.0, 0.0, 0.0, 0.0);
    }
    var lo = 0.0;
    var f_lo = f0;
    var k = 1u;
    // f(0) was sample number one.
    while k < SZ_MAX_STEPS {
        if lo >= end {
            return SzSearch(SZ_SEARCH_MISS, 0.0, 0.0, 0.0, 0.0);
        }
        (*probe).iterations += 1u;
        let a = sz_next_sample(probe, k, lo, f_lo, delta, end);
        let fa = sz_f(probe, a);
        if fa <= 0.0 {
            return SzSearch(SZ_SEARCH_BRACKET, lo, f_lo, a, fa);
        }
        lo = a;
        f_lo = fa;
        k += 1u;
    }
    if lo < end {
        (*probe).capped = true;
    }
    return SzSearch(SZ_SEARCH_MISS, 0.0, 0.0, 0.0, 0.0);
}

#ifndef METHOD_CONE
// The linear search's next sample: grid point k (twin of the closure in
// march::linear_search). The cone variant defines its own (march_cone.wgsl).
fn sz_next_sample(probe: ptr<function, SzProbe>, k: u32, lo: f32, f_lo: f32, delta: f32, end: f32) -> f32 {
    return sz_grid_alpha(k, delta, end);
}
#endif
#endif
#ifdef METHOD_LINEAR
// linear: the hit is the first grid sample with f ≤ 0; twin of march_linear.
fn sz_march_linear(surf: SzSurface, r: SzPrismRay, params: SzMarchParams) -> SzMarchResult {
    var probe = sz_probe_new(surf, r);
    let s = sz_linear_search(&probe, params);
    if s.kind == SZ_SEARCH_AT_ENTRY {
        return sz_hit(&probe, 0.0);
    }
    if s.kind == SZ_SEARCH_BRACKET {
        return sz_hit(&probe, s.hi);
    }
    return sz_miss(&probe);
}
#endif