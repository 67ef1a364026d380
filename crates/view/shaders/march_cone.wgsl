// `cone`: conservative cone step mapping with the footprint-robust cones of
// docs/design.md §10, grid steps where the cones are narrower, bisection of the
// bracket. Twin of crates/view/src/march/cone.rs (keep in sync). Composed for
// cone only (with march_linear.wgsl for the search loop and march_relief.wgsl
// for sz_bisect_refine, as cone.rs uses linear::linear_search_with and
// relief::bisect_refine).
// The cone map is read through the host's hook sz_cone_texel(i, j) -> f32
// (the stored √c of texel (i, j), indices resolved by the border mode).

// Cone ratio c = root² of the texel nearest to p: one zone fetch; twin of
// Probe::cone_ratio.
fn sz_cone_ratio(probe: ptr<function, SzProbe>, p: vec3<f32>) -> f32 {
    (*probe).zone_fetches += 1u;
    let ij = sz_nearest_index((*probe).surface, p.x, p.y);
    let r = sz_cone_texel(ij.x, ij.y);
    return r * r;
}

// The cone step from f > 0 above the surface along d: (c·(f − ε) − ε)/(r − c·d_z),
// 0 when the numerator is not positive, SZ_FAR when the ray climbs at least as
// steeply as the cone; twin of march::cone_step.
fn sz_cone_step(ratio: f32, f: f32, d: vec3<f32>) -> f32 {
    let num = ratio * (f - SZ_CONE_EPS) - SZ_CONE_EPS;
    if !(num > 0.0) {
        return 0.0;
    }
    let den = sz_horizontal_rate(d) - ratio * d.z;
    if !(den > 0.0) {
        return SZ_FAR;
    }
    return min(num / den, SZ_FAR);
}

// The cone search's next sample from lo (f(lo) = f_lo > 0): the cone step, at
// least to the first grid point after lo, at most α_X (one zone fetch); the
// hook sz_linear_search calls in the cone variant, so that search is
// march::cone_search. Twin of march::cone_next.
fn sz_next_sample(probe: ptr<function, SzProbe>, k: u32, lo: f32, f_lo: f32, delta: f32, end: f32) -> f32 {
    let ratio = sz_cone_ratio(probe, sz_ray_at((*probe).ray, lo));
    let step = sz_cone_step(ratio, f_lo, (*probe).ray.dir);
    let g = sz_grid_alpha(sz_first_grid_index_after(lo, delta), delta, end);
    return min(max(lo + step, g), end);
}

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
