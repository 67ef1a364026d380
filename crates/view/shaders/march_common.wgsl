#define_import_path safezone::march_common
#import safezone::constants::{SZ_MAX_REFINE}
#import safezone::ray::{SzPrismRay, sz_ray_at}
#import safezone::surface::{SzSurface, sz_height_bilinear}

// Ray marchers, shared part (the dispatch sz_march is in march.wgsl). Twin of crates/view/src/march/mod.rs (keep in
// sync); the methods are in march_linear.wgsl, march_relief.wgsl,
// march_pom.wgsl, march_zones.wgsl and march_cone.wgsl, twins of linear.rs,
// relief.rs, pom.rs, zones.rs and cone.rs. The same functions under the same names (with the library's
// `sz_` prefix), the same loops with the same caps, the same step placement
// and the same fetch counting, so that CPU and GPU sample bit-identical
// parameters α_k = f32(k)·Δ (docs/design.md §6).
//
// Library file: configuration comes as arguments (SzSurface, SzMarchParams),
// texels through the host's hooks (surface.wgsl). The caps SZ_MAX_STEPS,
// SZ_MAX_REFINE, SZ_MAX_SKIPS and SZ_FAR are march::MAX_STEPS, MAX_REFINE,
// MAX_SKIPS and FAR, written into the composed source from the Rust values.

// Marcher parameters; twin of `SzMarchParams` in crates/view/src/gpu/uniforms.rs
// (#[repr(C)], keep in sync), made from march::MarchParams (skips resolved by
// Skips::budget).
struct SzMarchParams {
    // Samples per unit prism length (Δ = 1/samples).
    samples: f32,
    // Refinement iterations (relief: bisections, zones: secant steps).
    refine: u32,
    // Zone skips each way (Skips::budget) and whether the request exceeded the cap.
    skip_budget: u32,
    skip_over: u32,
    // Zones' probes between samples (march::ZoneMode::probes): gate factor
    // (probe after f(α_k) > zone_gate·Δ·(−d_z); SZ_FAR: never) and most probes
    // chained after one sample (0: none).
    zone_gate: f32,
    zone_chain: u32,
    // Level of detail (with LOD; lod.wgsl, docs/design.md §12): levels in the
    // uploaded chains and the bias factor f32(2^B). They also pad to the next
    // member's 16-byte alignment in Params.
    lod_levels: u32,
    lod_scale: f32,
}

// Outcome of marching one ray; twin of march::MarchResult.
struct SzMarchResult {
    hit: bool,
    alpha: f32,
    point: vec3<f32>,
    height_fetches: u32,
    zone_fetches: u32,
    iterations: u32,
    capped: bool,
}

// The per-ray state every marcher threads through (twin of march::Probe): the
// surface, the ray and the counters. sz_f is the only way to read heights, so
// counting is exact.
struct SzProbe {
    surface: SzSurface,
    ray: SzPrismRay,
    height_fetches: u32,
    zone_fetches: u32,
    iterations: u32,
    capped: bool,
}

// Probe::new.
fn sz_probe_new(surf: SzSurface, r: SzPrismRay) -> SzProbe {
    return SzProbe(surf, r, 0u, 0u, 0u, false);
}

// Probe::f: f(α) = z(α) − M(s(α), t(α)), one height fetch.
fn sz_f(probe: ptr<function, SzProbe>, alpha: f32) -> f32 {
    let p = sz_ray_at((*probe).ray, alpha);
    (*probe).height_fetches += 1u;
    return p.z - sz_height_bilinear((*probe).surface, p.x, p.y);
}

// Probe::miss.
fn sz_miss(probe: ptr<function, SzProbe>) -> SzMarchResult {
    let q = *probe;
    return SzMarchResult(false, 0.0, q.ray.entry, q.height_fetches, q.zone_fetches, q.iterations, q.capped);
}

// Probe::hit.
fn sz_hit(probe: ptr<function, SzProbe>, alpha: f32) -> SzMarchResult {
    let q = *probe;
    return SzMarchResult(true, alpha, sz_ray_at(q.ray, alpha), q.height_fetches, q.zone_fetches, q.iterations, q.capped);
}

// Grid point α_k = f32(k)·Δ clamped to end; twin of march::grid_alpha.
fn sz_grid_alpha(k: u32, delta: f32, end: f32) -> f32 {
    return min(f32(k) * delta, end);
}

// Grid spacing; twin of MarchParams::delta (f32 division).
fn sz_delta(params: SzMarchParams) -> f32 {
    return 1.0 / params.samples;
}

// Refinements to run and whether more were asked for than SZ_MAX_REFINE; twin
// of MarchParams::refine_budget (the caller ORs the flag into probe.capped).
fn sz_refine_budget(params: SzMarchParams) -> vec2<u32> {
    return vec2<u32>(min(params.refine, SZ_MAX_REFINE), u32(params.refine > SZ_MAX_REFINE));
}

#ifdef NEEDS_GRID_INDEX
// Smallest k with f32(k)·Δ > alpha; twin of march::first_grid_index_after
// (floor(alpha/Δ) is a guess corrected both ways, at most 4 times each).
fn sz_first_grid_index_after(alpha: f32, delta: f32) -> u32 {
    let guess = floor(alpha / delta);
    var k = 0u;
    if guess > 0.0 {
        k = u32(min(guess, 2147483647.0));
    }
    var n = 0;
    while k > 0u && f32(k - 1u) * delta > alpha && n < 4 {
        k -= 1u;
        n += 1;
    }
    n = 0;
    while f32(k) * delta <= alpha && n < 4 {
        k += 1u;
        n += 1;
    }
    return k;
}
#endif
// max(|d_s|, |d_t|); twin of march::horizontal_rate (cone steps, shadow skips).
fn sz_horizontal_rate(d: vec3<f32>) -> f32 {
    return max(abs(d.x), abs(d.y));
}
