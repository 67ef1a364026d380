#define_import_path safezone::march_cone
#import safezone::march_common::{SzMarchParams, SzMarchResult, sz_hit, sz_miss, sz_probe_new, sz_refine_budget}
#import safezone::march_linear::{SZ_SEARCH_AT_ENTRY, SZ_SEARCH_BRACKET, sz_linear_search}
#import safezone::march_relief::{sz_bisect_refine}
#import safezone::ray::{SzPrismRay}
#import safezone::surface::{SzSurface}

// `cone`: conservative cone step mapping with the footprint-robust cones of
// docs/design.md §10, grid steps where the cones are narrower, bisection of the
// bracket. Twin of crates/view/src/march/cone.rs (keep in sync). Composed for
// cone only (with march_linear.wgsl for the search loop and march_relief.wgsl
// for sz_bisect_refine, as cone.rs uses linear::linear_search_with and
// relief::bisect_refine).
// The cone map is read through the host's hook sz_cone_texel(i, j) -> f32
// (the stored √c of texel (i, j), indices resolved by the border mode).

// cone: sz_linear_search with the cone step (= march::cone_search), then
// sz_bisect_refine; twin of march_cone.
fn sz_march_cone(surf: SzSurface, r: SzPrismRay, params: SzMarchParams) -> SzMarchResult {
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
