#define_import_path safezone::shadow
#import safezone::constants::{SZ_FAR, SZ_MAX_STEPS, SZ_PRISM_FLOOR, SZ_ZONE_EPS}
#import safezone::light::{SzLight, sz_facing}
#import safezone::march_common::{SzMarchParams, SzProbe, sz_delta, sz_f, sz_horizontal_rate, sz_probe_new}
#ifdef DILATION
#import safezone::zone_step::{sz_zone_texel}
#endif
#import safezone::ray::{SzPrismRay, sz_ray_at}
#import safezone::surface::{SzSurface}

// Self-shadowing: a shadow ray from the hit towards the light through the
// same zone maps as the zones marcher. Twin of crates/view/src/shadow.rs
// (keep in sync; definitions and derivations there and in docs/design.md §11):
// the same functions under the same names with the `sz_` prefix, the same
// loops with the same caps, the same fetch counting. Composed only for
// variants with shadows (SHADOWS); the soft rule only with SHADOWS_SOFT; the
// skips only where the marcher has the dilation map bound (DILATION).
//
// The light comes in SzLight.shadow: its prism direction (xyz,
// shadow::light_in_prism) and the penumbra in prism units (w,
// shadow::penumbra_in_prism; 0 for hard shadows), computed on the host.

#ifdef SHADOWS
// What one shadow ray found; twin of shadow::ShadowResult.
struct SzShadowResult {
    visibility: f32,
    occluded: bool,
    height_fetches: u32,
    zone_fetches: u32,
    iterations: u32,
    capped: bool,
}

// Parameters of one shadow ray; twin of shadow::ShadowParams.
struct SzShadowParams {
    delta: f32,
    penumbra: f32,
    skip_budget: u32,
    skip_over: bool,
}

// The shadow ray from p along unit l, leaving [0,1]² × [SZ_PRISM_FLOOR, 1];
// twin of shadow::shadow_ray.
fn sz_shadow_ray(p: vec3<f32>, l: vec3<f32>) -> SzPrismRay {
    var exit = SZ_FAR;
    for (var k = 0; k < 3; k++) {
        var lo = 0.0;
        if k == 2 {
            lo = SZ_PRISM_FLOOR;
        }
        if l[k] > 0.0 {
            exit = min(exit, (1.0 - p[k]) / l[k]);
        } else if l[k] < 0.0 {
            exit = min(exit, (lo - p[k]) / l[k]);
        }
    }
    return SzPrismRay(p, l, max(exit, 0.0), true);
}

#ifdef DILATION
// Safe step of one zone channel; twin of shadow::zone_step. Both limits are
// compared, never multiplied; SZ_FAR stands for "unbounded".
fn sz_zone_step(gap: f32, rate: f32, delta: f32, h: f32) -> f32 {
    if !(gap > SZ_ZONE_EPS) {
        return 0.0;
    }
    let half = delta - SZ_ZONE_EPS;
    if !(half > 0.0) {
        return 0.0;
    }
    var wall = SZ_FAR;
    if h > 0.0 {
        wall = min(half / h, SZ_FAR);
    }
    var face = SZ_FAR;
    if rate > 0.0 {
        face = min((gap - SZ_ZONE_EPS) / rate, SZ_FAR);
    }
    return min(wall, face);
}

// Largest safe step over the dilation channels at beta (one zone fetch);
// twin of shadow::shadow_step.
fn sz_shadow_step(probe: ptr<function, SzProbe>, beta: f32, r: f32, forward: bool) -> f32 {
    let p = sz_ray_at((*probe).ray, beta);
    let texel = sz_zone_texel(probe, 0u, p);
    let d = (*probe).ray.dir;
    let h = sz_horizontal_rate(d);
    var rate = d.z - r;
    if forward {
        rate = r - d.z;
    }
    let surf = (*probe).surface;
    var deltas = surf.dil_deltas;
    var step = 0.0;
    for (var c = 0u; c < min(surf.dil_channels, 4u); c++) {
        let gap = p.z - texel[c] - r * beta;
        step = max(step, sz_zone_step(gap, rate, deltas[c], h));
    }
    return step;
}

// Forward skips from *b1 towards b2; true when they reach b2. Twin of
// shadow::shadow_forward_skips.
fn sz_shadow_forward_skips(probe: ptr<function, SzProbe>, b1: ptr<function, f32>, b2: f32, params: SzShadowParams) -> bool {
    var n = 0u;
    while n < params.skip_budget {
        (*probe).iterations += 1u;
        let step = sz_shadow_step(probe, *b1, params.penumbra, true);
        let next = *b1 + step;
        if !(next > *b1) {
            return false;
        }
        n += 1u;
        if next >= b2 {
            *b1 = b2;
            return true;
        }
        *b1 = next;
    }
    if params.skip_over {
        (*probe).capped = true;
    }
    return false;
}

// Backward skips from *b2 towards b1; true when they reach b1. Twin of
// shadow::shadow_backward_skips.
fn sz_shadow_backward_skips(probe: ptr<function, SzProbe>, b1: f32, b2: ptr<function, f32>, params: SzShadowParams) -> bool {
    var n = 0u;
    while n < params.skip_budget {
        (*probe).iterations += 1u;
        let step = sz_shadow_step(probe, *b2, params.penumbra, false);
        let next = *b2 - step;
        if !(next < *b2) {
            return false;
        }
        n += 1u;
        if next <= b1 {
            *b2 = b1;
            return true;
        }
        *b2 = next;
    }
    if params.skip_over {
        (*probe).capped = true;
    }
    return false;
}
#endif
// Twin of shadow::result.
fn sz_shadow_result(probe: ptr<function, SzProbe>, visibility: f32, occluded: bool) -> SzShadowResult {
    let q = *probe;
    return SzShadowResult(visibility, occluded, q.height_fetches, q.zone_fetches, q.iterations, q.capped);
}

// Marches one shadow ray; twin of shadow::march_shadow.
fn sz_march_shadow(surf: SzSurface, r: SzPrismRay, params: SzShadowParams) -> SzShadowResult {
    var probe = sz_probe_new(surf, r);
    let delta = params.delta;
    let pen = params.penumbra;
    var soft = false;
#ifdef SHADOWS_SOFT
    soft = pen > 0.0;
#endif
    var b1 = delta;
    var b2 = r.alpha_exit;
    if !(b1 < b2) {
        return sz_shadow_result(&probe, 1.0, false);
    }
#ifdef DILATION
    if sz_shadow_forward_skips(&probe, &b1, b2, params) {
        return sz_shadow_result(&probe, 1.0, false);
    }
    if sz_shadow_backward_skips(&probe, b1, &b2, params) {
        return sz_shadow_result(&probe, 1.0, false);
    }
#endif
    var phi = -SZ_FAR;
    var k = 0u;
    while k < SZ_MAX_STEPS {
        let beta = min(b1 + f32(k) * delta, b2);
        probe.iterations += 1u;
        let g = sz_f(&probe, beta);
        if !soft {
            if g <= 0.0 {
                return sz_shadow_result(&probe, 0.0, true);
            }
        } else {
            phi = max(phi, -g / beta);
            if phi >= pen {
                return sz_shadow_result(&probe, 0.0, true);
            }
        }
        if beta >= b2 {
            break;
        }
        k += 1u;
    }
    if k == SZ_MAX_STEPS {
        probe.capped = true;
    }
    var vis = 1.0;
    if soft {
        vis = clamp(0.5 - phi / (2.0 * pen), 0.0, 1.0);
    }
    return sz_shadow_result(&probe, vis, false);
}

// The shadow parameters of a draw; twin of shadow::shadow_params (the
// penumbra comes precomputed in light.shadow.w).
fn sz_shadow_params(light: SzLight, march: SzMarchParams) -> SzShadowParams {
    return SzShadowParams(sz_delta(march), light.shadow.w, march.skip_budget, march.skip_over != 0u);
}

// Visibility of the light from the hit point; twin of shadow::shadow_visibility.
fn sz_shadow_visibility(surf: SzSurface, light: SzLight, march: SzMarchParams, point: vec3<f32>) -> SzShadowResult {
    let ray = sz_shadow_ray(point, light.shadow.xyz);
    return sz_march_shadow(surf, ray, sz_shadow_params(light, march));
}

// 0 where the hit faces away from the light, else the shadow ray's
// visibility; twin of render::hit_visibility.
fn sz_hit_visibility(surf: SzSurface, light: SzLight, march: SzMarchParams, point: vec3<f32>, n: vec3<f32>) -> f32 {
    if !(sz_facing(n, light) > 0.0) {
        return 0.0;
    }
    return sz_shadow_visibility(surf, light, march, point).visibility;
}
#endif