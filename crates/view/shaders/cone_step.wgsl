#define_import_path safezone::cone_step
#import safezone::constants::{SZ_CONE_EPS, SZ_FAR}
#import safezone::hooks::{sz_cone_texel}
#import safezone::march_common::{SzProbe, sz_first_grid_index_after, sz_grid_alpha, sz_horizontal_rate}
#import safezone::ray::{sz_ray_at}
#import safezone::surface::{sz_nearest_index}

// The cone step (march_cone.wgsl's search step, a module of its own so that
// march_linear.wgsl's search loop can take it as its next sample in the cone
// variant without a cycle). Twin of the cone-step functions of
// crates/view/src/march/cone.rs and march::cone_next.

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
