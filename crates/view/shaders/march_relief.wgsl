#define_import_path safezone::march_relief
#import safezone::march_common::{SzMarchParams, SzMarchResult, SzProbe, sz_f, sz_hit, sz_miss, sz_probe_new, sz_refine_budget}
#import safezone::march_linear::{SZ_SEARCH_AT_ENTRY, SZ_SEARCH_BRACKET, sz_linear_search}
#import safezone::ray::{SzPrismRay}
#import safezone::surface::{SzSurface}

// `relief` (Policarpo et al. 2005): linear search, then bisection of the
// bracketing grid interval. Twin of crates/view/src/march/relief.rs (keep in
// sync). Composed for relief and cone (cone's refinement is sz_bisect_refine,
// as cone.rs uses relief::bisect_refine).

// refine bisections of [lo, hi] with f(lo) > 0 ≥ f(hi); stops early when mid
// rounds to an end. Returns the final hi; twin of march::bisect_refine.
fn sz_bisect_refine(probe: ptr<function, SzProbe>, lo_in: f32, hi_in: f32, refine: u32) -> f32 {
    var lo = lo_in;
    var hi = hi_in;
    for (var n = 0u; n < refine; n++) {
        let mid = (lo + hi) * 0.5;
        if !(mid > lo && mid < hi) {
            break;
        }
        (*probe).iterations += 1u;
        if sz_f(probe, mid) <= 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    return hi;
}

#ifdef METHOD_RELIEF
// relief: linear search, then sz_bisect_refine; twin of march_relief.
fn sz_march_relief(surf: SzSurface, r: SzPrismRay, params: SzMarchParams) -> SzMarchResult {
    var probe = sz_probe_new(surf, r);
    let budget = sz_refine_budget(params);
    probe.capped = probe.capped || budget.y != 0u;
    let s = sz_linear_search(&probe, params);
    if s.kind == SZ_SEARCH_AT_ENTRY {
        return sz_hit(&probe, 0.0);
    }
    if s.kind == SZ_SEARCH_BRACKET {
        let a = sz_bisect_refine(&probe, s.lo, s.hi, budget.x);
        return sz_hit(&probe, a);
    }
    return sz_miss(&probe);
}
#endif