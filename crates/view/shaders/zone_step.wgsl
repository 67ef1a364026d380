#define_import_path safezone::zone_step
#import safezone::constants::{SZ_FAR, SZ_ZONE_EPS}
#import safezone::hooks::{sz_dilation_texel, sz_erosion_texel}
#import safezone::march_common::{SzMarchParams, SzProbe, sz_delta}
#import safezone::ray::{SzPrismRay}
#import safezone::surface::{SzSurface, sz_nearest_index}

// The zone step (march_zones.wgsl's skip, a module of its own so that the
// combined traversal in march_maxmip.wgsl takes it at its entry without the
// rest of zones). Twin of march::zone_ray and march::union_step
// (crates/view/src/march/zones.rs). Zone texels come through the host's
// hooks sz_dilation_texel / sz_erosion_texel (their defaults where a variant
// binds no zone map: a dilation of 1, no step); SZ_ZONE_EPS is
// march::ZONE_EPS, written into the composed source from the Rust value.

// Per-ray constants of the zone steps (reciprocals once per ray: no division
// in the hot loop), the probe gate between samples and the chain length;
// twin of march::ZoneRay.
struct SzZoneRay {
    inv_s: f32,
    inv_t: f32,
    inv_down: f32,
    inv_up: f32,
    texel: vec2<f32>,
    pos: vec2<bool>,
    gate: f32,
    chain: u32,
}

// 1/x for x > 0, else SZ_FAR; twin of recip_or_far.
fn sz_recip_or_far(x: f32) -> f32 {
    if x > 0.0 {
        return min(1.0 / x, SZ_FAR);
    }
    return SZ_FAR;
}

// The per-ray zone constants; twin of march::zone_ray (the gate factor and
// chain length come from ZoneMode::probes through SzMarchParams; without
// DILATION, i.e. no skips, there are no probes between samples).
fn sz_zone_ray(surf: SzSurface, r: SzPrismRay, params: SzMarchParams) -> SzZoneRay {
    let d = r.dir;
    let budget = params.skip_budget;
    let g = params.zone_gate;
    let chain = params.zone_chain;
    let mid = chain > 0u && budget > 0u;
    let drop = max(-d.z, 0.0);
    var zr = SzZoneRay(
        sz_recip_or_far(abs(d.x)),
        sz_recip_or_far(abs(d.y)),
        sz_recip_or_far(-d.z),
        sz_recip_or_far(d.z),
        vec2<f32>(1.0 / surf.size.x, 1.0 / surf.size.y),
        vec2<bool>(d.x >= 0.0, d.y >= 0.0),
        SZ_FAR,
        0u,
    );
    if mid {
        zr.gate = g * sz_delta(params) * drop;
        zr.chain = chain;
    }
    return zr;
}

// Safe steps of the four zone channels at once (texel-aligned walls, no
// division, products of finite factors only); twin of march::zone_steps.
fn sz_zone_steps(gap: vec4<f32>, deltas: vec4<f32>, off: vec2<f32>, inv_h: vec2<f32>, inv_rate: f32) -> vec4<f32> {
    let wall_s = (vec4<f32>(off.x) + deltas - SZ_ZONE_EPS) * inv_h.x;
    let wall_t = (vec4<f32>(off.y) + deltas - SZ_ZONE_EPS) * inv_h.y;
    let face = (gap - SZ_ZONE_EPS) * inv_rate;
    let ok = (gap > vec4<f32>(SZ_ZONE_EPS)) & (deltas > vec4<f32>(SZ_ZONE_EPS));
    return select(vec4<f32>(0.0), min(min(wall_s, wall_t), face), ok);
}

// Zone texel of the map a skip kind reads (0, 1: dilation; 2: erosion), one
// zone fetch; twin of Probe::zone_texel (texels through the host's hooks).
fn sz_zone_texel(probe: ptr<function, SzProbe>, kind: u32, p: vec3<f32>) -> vec4<f32> {
    (*probe).zone_fetches += 1u;
    let c = sz_nearest_index((*probe).surface, p.x, p.y);
#ifdef EROSION
    if kind == 2u {
        return sz_erosion_texel(c.x, c.y);
    }
#endif
    return sz_dilation_texel(c.x, c.y);
}

// Largest zone step at p (one zone fetch); kind: 0 forward dilation,
// 1 backward dilation, 2 backward erosion; walls of the texel p reads,
// widened by δ_c. Twin of union_step.
fn sz_union_step(probe: ptr<function, SzProbe>, zr: SzZoneRay, kind: u32, p: vec3<f32>) -> f32 {
    let texel = sz_zone_texel(probe, kind, p);
    let surf = (*probe).surface;
    var deltas = surf.dil_deltas;
    if kind == 2u {
        deltas = surf.ero_deltas;
    }
    let x = p.x * surf.size.x;
    let y = p.y * surf.size.y;
    let fx = floor(x);
    let fy = floor(y);
    // Forwards the step moves towards +s when d_s ≥ 0; backwards the opposite.
    let fwd = kind == 0u;
    let off_s = select(x - fx, fx + 1.0 - x, zr.pos.x == fwd) * zr.texel.x;
    let off_t = select(y - fy, fy + 1.0 - y, zr.pos.y == fwd) * zr.texel.y;
    let gap = select(vec4<f32>(p.z) - texel, texel - vec4<f32>(p.z), kind == 2u);
    var inv_rate = zr.inv_down;
    if kind == 1u {
        inv_rate = zr.inv_up;
    }
    let st = sz_zone_steps(gap, deltas, vec2<f32>(off_s, off_t), vec2<f32>(zr.inv_s, zr.inv_t), inv_rate);
    return max(max(st.x, st.y), max(st.z, st.w));
}
