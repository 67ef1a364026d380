//! Self-shadowing: a shadow ray from the hit towards the light, through the
//! same zone maps as the `zones` marcher (`docs/design.md` §11). WGSL twin:
//! `shaders/shadow.wgsl` (same names with the `sz_` prefix, same loops, same
//! caps, same fetch counting).
//!
//! # The shadow ray
//!
//! From the hit `P` (prism coordinates) along the light's prism direction `l`
//! ([`light_in_prism`]): `Q(β) = P + β·l`, `β ∈ [Δ, β_X]`, where `β_X` is where
//! it leaves the prism through the lid or a side (or the floor, below every
//! surface) and `Δ = 1/samples` is the marcher's sample spacing: the first
//! sample is one step from the hit, which clears the surface the hit lies on
//! (the hit itself is only known to the marcher's tolerance). With
//! `g(β) = z(β) − M(s(β), t(β))`:
//!
//! * **hard**: shadowed (visibility 0) iff a sample has `g ≤ 0`, else 1;
//! * **soft**: with the elevation of the surface over the ray seen from the
//!   hit, `φ = max_k (−g(β_k))/β_k`, and `r` the tangent of the light's
//!   angular radius in the same units ([`penumbra_in_prism`]), the visibility
//!   is `clamp(1/2 − φ/(2r), 0, 1)`: the fraction of the light's angular
//!   extent `[−r, r]` above the occluder's edge, linearly (φ ≥ r: the whole
//!   light is behind the surface; φ ≤ −r: all of it is clear).
//!
//! # Skips through the dilation zones
//!
//! A dilation zone `B(p) × (D_c, 1]` is empty of surface. For the soft rule a
//! sample contributes nothing (visibility 1) when `z − M ≥ r·β`; inside the
//! zone `M ≤ D_c`, so every point with `z(β) − D_c − r·β > 0` in the box is
//! harmless. That gap changes by `(l_z − r)` per unit `β` forwards and
//! `−(l_z − r)` backwards, so with `zone_step(gap, rate, δ, h)` of the
//! marcher (walls `δ/max(|l_s|, |l_t|)`, face `gap/rate` when `rate > 0`, every
//! face moved in by `ZONE_EPS`):
//!
//! | skip | gap at `β` | rate |
//! |---|---|---|
//! | forward from `Δ` | `z(β) − D_c − r·β` | `r − l_z` |
//! | backward from `β_X` | `z(β) − D_c − r·β` | `l_z − r` |
//!
//! (hard: `r = 0`). A shadow ray rising faster than `r` (`l_z > r`) never
//! meets the face going forwards: it jumps box after box, limited by the walls
//! only, and the backward skips from where it leaves the lid descend until the
//! face. Samples are then taken on `[β1, β2]` at `β1 + k·Δ` (the last clamped
//! to `β2`), at most `MAX_STEPS`.

#![allow(clippy::neg_cmp_op_on_partial_ord)]

use rayon::prelude::*;

use crate::camera::{stu_normal_to_world, world_to_prism};
use crate::exact::ExactTracer;
use crate::march::{horizontal_rate, MarchParams, Method, Probe, FAR, MAX_STEPS, ZONE_EPS};
use crate::ray::PRISM_FLOOR;
use crate::render::{Frame, RenderConfig};
use crate::shade::{facing, height_normals, normal_at};
use crate::shade::{Light, Shadows};
use crate::{PrismRay, Surface, ZoneMap};

/// Safe step of one zone channel: `gap` from the ray height to the zone's
/// face (positive inside), `rate` at which that gap shrinks per unit step,
/// `delta` the box half-width, `h = max(|d_s|, |d_t|)`. Both limits are
/// compared, never multiplied, and [`FAR`] stands for "unbounded" (the
/// zone marcher's step before its 4-channel form; the shadow ray measures its
/// walls from the sample point). Twin of `sz_zone_step` in `shadow.wgsl`.
#[inline]
pub fn zone_step(gap: f32, rate: f32, delta: f32, h: f32) -> f32 {
    if !(gap > ZONE_EPS) {
        return 0.0;
    }
    let half = delta - ZONE_EPS;
    if !(half > 0.0) {
        return 0.0;
    }
    let wall = if h > 0.0 { (half / h).min(FAR) } else { FAR };
    let face = if rate > 0.0 {
        ((gap - ZONE_EPS) / rate).min(FAR)
    } else {
        FAR
    };
    wall.min(face)
}

/// What one shadow ray found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShadowResult {
    /// Light visibility in `[0, 1]` (1: fully lit).
    pub visibility: f32,
    /// Hard rule: a sample with `g ≤ 0` was found (soft: `φ ≥ r`, fully shadowed).
    pub occluded: bool,
    /// Height fetches.
    pub height_fetches: u32,
    /// Zone fetches.
    pub zone_fetches: u32,
    /// Loop iterations (skips and samples).
    pub iterations: u32,
    /// A loop stopped at its cap.
    pub capped: bool,
}

/// Parameters of one shadow ray.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShadowParams {
    /// Sample spacing `Δ` (the marcher's `1/samples`); also the start `β`.
    pub delta: f32,
    /// Soft: `r > 0`, the penumbra half-width in prism units; hard: 0.
    pub penumbra: f32,
    /// Zone skips each way ([`crate::march::Skips::budget`]).
    pub skip_budget: u32,
    /// More skips were requested than the cap.
    pub skip_over: bool,
}

/// Unit direction towards the light in prism coordinates: the world direction
/// scaled by `scale` ([`world_to_prism`]) and renormalized. Computed on the
/// host for both backends (the GPU gets it in `SzLight::shadow`).
pub fn light_in_prism(scale: [f32; 3], dir: [f32; 3]) -> [f32; 3] {
    let u = [dir[0] * scale[0], dir[1] * scale[1], dir[2] * scale[2]];
    let len = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt();
    [u[0] / len, u[1] / len, u[2] / len]
}

/// The world penumbra `r_w` (tan of the light's angular radius) in prism
/// units: a prism step `β` along `l` is `β/|u|` in the world (`u` the scaled,
/// unnormalized direction of [`light_in_prism`]) and a height excess `e` is
/// `e/scale_z`, so `e·|u|/(β·scale_z) ≥ r_w ⟺ e/β ≥ r_w·scale_z/|u|`.
pub fn penumbra_in_prism(scale: [f32; 3], dir: [f32; 3], r_world: f32) -> f32 {
    let u = [dir[0] * scale[0], dir[1] * scale[1], dir[2] * scale[2]];
    let len = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt();
    r_world * scale[2] / len
}

/// The shadow ray from `p` along unit `l`, as a [`PrismRay`] with entry `p`
/// and `α_X` = where it leaves `[0, 1]² × [PRISM_FLOOR, 1]` (0 if `p` is on
/// or outside the boundary it moves across). Twin of `sz_shadow_ray`.
pub fn shadow_ray(p: [f32; 3], l: [f32; 3]) -> PrismRay {
    let mut exit = FAR;
    for k in 0..3 {
        let lo = if k == 2 { PRISM_FLOOR } else { 0.0 };
        if l[k] > 0.0 {
            exit = exit.min((1.0 - p[k]) / l[k]);
        } else if l[k] < 0.0 {
            exit = exit.min((lo - p[k]) / l[k]);
        }
    }
    PrismRay {
        entry: p,
        dir: l,
        alpha_exit: exit.max(0.0),
    }
}

/// Largest safe step over the dilation channels at `β` (one zone fetch):
/// `forward` selects the row of the module table. Twin of `sz_shadow_step`.
fn shadow_step(probe: &mut Probe, map: &ZoneMap, beta: f32, r: f32, forward: bool) -> f32 {
    let p = probe.ray.at(beta);
    let texel = probe.zone_texel(map, p);
    let d = probe.ray.dir;
    let h = horizontal_rate(d);
    let rate = if forward { r - d[2] } else { d[2] - r };
    let mut step = 0.0f32;
    for (c, &delta) in map.deltas.iter().enumerate().take(4) {
        let gap = p[2] - texel[c] - r * beta;
        step = step.max(zone_step(gap, rate, delta, h));
    }
    step
}

/// Forward skips from `*b1` towards `b2`: at most `budget`, stopping when a
/// step makes no progress. Returns true when the skips reach `b2` (nothing
/// left to sample). Twin of `sz_shadow_forward_skips`.
pub fn shadow_forward_skips(
    probe: &mut Probe,
    map: &ZoneMap,
    b1: &mut f32,
    b2: f32,
    params: &ShadowParams,
) -> bool {
    let mut n = 0u32;
    while n < params.skip_budget {
        probe.iterations += 1;
        let step = shadow_step(probe, map, *b1, params.penumbra, true);
        let next = *b1 + step;
        if !(next > *b1) {
            return false;
        }
        n += 1;
        if next >= b2 {
            *b1 = b2;
            return true;
        }
        *b1 = next;
    }
    if params.skip_over {
        probe.capped = true;
    }
    false
}

/// Backward skips from `*b2` towards `b1`; true when they reach `b1`. Twin of
/// `sz_shadow_backward_skips`.
pub fn shadow_backward_skips(
    probe: &mut Probe,
    map: &ZoneMap,
    b1: f32,
    b2: &mut f32,
    params: &ShadowParams,
) -> bool {
    let mut n = 0u32;
    while n < params.skip_budget {
        probe.iterations += 1;
        let step = shadow_step(probe, map, *b2, params.penumbra, false);
        let next = *b2 - step;
        if !(next < *b2) {
            return false;
        }
        n += 1;
        if next <= b1 {
            *b2 = b1;
            return true;
        }
        *b2 = next;
    }
    if params.skip_over {
        probe.capped = true;
    }
    false
}

fn result(probe: &Probe, visibility: f32, occluded: bool) -> ShadowResult {
    ShadowResult {
        visibility,
        occluded,
        height_fetches: probe.height_fetches,
        zone_fetches: probe.zone_fetches,
        iterations: probe.iterations,
        capped: probe.capped,
    }
}

/// Marches one shadow ray (module docs): skips through `dilation` when given,
/// then samples. Twin of `sz_march_shadow`.
pub fn march_shadow(
    surface: &Surface,
    ray: &PrismRay,
    params: &ShadowParams,
    dilation: Option<&ZoneMap>,
) -> ShadowResult {
    let mut probe = Probe::new(surface, ray);
    let delta = params.delta;
    let r = params.penumbra;
    let soft = r > 0.0;
    let mut b1 = delta;
    let mut b2 = ray.alpha_exit;
    if !(b1 < b2) {
        return result(&probe, 1.0, false);
    }
    if let Some(map) = dilation {
        if shadow_forward_skips(&mut probe, map, &mut b1, b2, params) {
            return result(&probe, 1.0, false);
        }
        if shadow_backward_skips(&mut probe, map, b1, &mut b2, params) {
            return result(&probe, 1.0, false);
        }
    }
    let mut phi = -FAR;
    let mut k = 0u32;
    while k < MAX_STEPS {
        let beta = (b1 + k as f32 * delta).min(b2);
        probe.iterations += 1;
        let g = probe.f(beta);
        if !soft {
            if g <= 0.0 {
                return result(&probe, 0.0, true);
            }
        } else {
            phi = phi.max(-g / beta);
            if phi >= r {
                return result(&probe, 0.0, true);
            }
        }
        if beta >= b2 {
            break;
        }
        k += 1;
    }
    if k == MAX_STEPS {
        probe.capped = true;
    }
    let vis = if soft {
        (0.5 - phi / (2.0 * r)).clamp(0.0, 1.0)
    } else {
        1.0
    };
    result(&probe, vis, false)
}

/// The shadow parameters of a frame: spacing from `params`, the penumbra of
/// `light` in prism units for soft shadows (0 for hard), the skip budget.
pub fn shadow_params(surface: &Surface, light: &Light, params: &MarchParams) -> ShadowParams {
    let scale = world_to_prism(surface.width, surface.height, surface.depth);
    let (skip_budget, skip_over) = params.skips.budget();
    let penumbra = if light.shadows == Shadows::Soft && light.penumbra > 0.0 {
        penumbra_in_prism(scale, light.dir, light.penumbra)
    } else {
        0.0
    };
    ShadowParams {
        delta: params.delta(),
        penumbra,
        skip_budget,
        skip_over,
    }
}

/// The dilation map the shadow rays skip through: the one the method's
/// marcher reads ([`Method::needs`]: zones with a skip budget, `combined`
/// where the surface has it), so that the shader binds nothing more for
/// shadows.
pub fn shadow_zones<'a>(
    surface: &'a Surface,
    method: Method,
    params: &MarchParams,
) -> Option<&'a ZoneMap> {
    let needs = method.needs(params);
    let reads = |m: &[crate::march::RuntimeMap]| m.contains(&crate::march::RuntimeMap::Dilation);
    if reads(needs.required) || reads(needs.optional) {
        surface.dilation.as_ref()
    } else {
        None
    }
}

/// Visibility of the light from the hit `point` (prism coordinates) under
/// `light.shadows` (`Off`: 1 without a ray), the frame's `method` and `params`.
pub fn shadow_visibility(
    surface: &Surface,
    point: [f32; 3],
    light: &Light,
    method: Method,
    params: &MarchParams,
) -> ShadowResult {
    let none = ShadowResult {
        visibility: 1.0,
        occluded: false,
        height_fetches: 0,
        zone_fetches: 0,
        iterations: 0,
        capped: false,
    };
    if light.shadows == Shadows::Off {
        return none;
    }
    let scale = world_to_prism(surface.width, surface.height, surface.depth);
    let l = light_in_prism(scale, light.dir);
    let ray = shadow_ray(point, l);
    let sp = shadow_params(surface, light, params);
    march_shadow(surface, &ray, &sp, shadow_zones(surface, method, params))
}

/// The exact shadow oracle: whether the shadow ray from `p` along `l`, on
/// `[delta, β_X]` (the marcher's segment, [`shadow_ray`]), meets the bilinear
/// surface: its first intersection by the exact tracer ([`ExactTracer`],
/// f64 per-cell quadratics) on the ray started at `β = delta`, or `g < 0`
/// already there (which the tracer reports as a miss, its entry rule), in
/// f64. Shares no rule with [`march_shadow`] (no samples, no zones).
pub fn exact_occluded(
    tracer: &ExactTracer,
    surface: &Surface,
    p: [f32; 3],
    l: [f32; 3],
    delta: f32,
) -> bool {
    let full = shadow_ray(p, l);
    if !(delta < full.alpha_exit) {
        return false;
    }
    let start = full.at(delta);
    let ray = PrismRay {
        entry: start,
        dir: l,
        alpha_exit: full.alpha_exit - delta,
    };
    let g0 = start[2] as f64 - bilinear64(surface, start[0] as f64, start[1] as f64);
    g0 < 0.0 || tracer.trace(&ray).hit
}

/// `M(s, t)` in f64 from the stored texels (design §1).
fn bilinear64(s: &Surface, u: f64, v: f64) -> f64 {
    let x = u * s.width as f64 - 0.5;
    let y = v * s.height as f64 - 0.5;
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let (i, j) = (x0 as i64, y0 as i64);
    let h = |a: i64, b: i64| s.texel(a, b) as f64;
    let top = h(i, j) + (h(i + 1, j) - h(i, j)) * fx;
    let bottom = h(i, j + 1) + (h(i + 1, j + 1) - h(i, j + 1)) * fx;
    top + (bottom - top) * fy
}

/// Hard-shadow error of a frame against the exact oracle ([`shadow_error`]).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ShadowError {
    /// Hits facing the light (`n·l > 0`), where a shadow ray is traced.
    pub traced: usize,
    /// Marcher shadowed, oracle lit.
    pub false_shadow: usize,
    /// Marcher lit, oracle shadowed (an occluder thinner than the sampling).
    pub missed_shadow: usize,
    /// Shadow-ray height fetches, all traced pixels together.
    pub height_fetches: u64,
    /// Shadow-ray zone fetches, all traced pixels together.
    pub zone_fetches: u64,
}

impl ShadowError {
    /// Mismatched pixels over traced pixels (0 when none traced).
    pub fn rate(&self) -> f64 {
        (self.false_shadow + self.missed_shadow) as f64 / self.traced.max(1) as f64
    }
}

/// Hard-shadow error of `frame` (rendered from `cfg`, any shadow mode): for
/// every hit facing the light, the marcher's hard shadow ray (`cfg`'s
/// method's zones and sampling) against [`exact_occluded`]. For the report.
pub fn shadow_error(surface: &Surface, cfg: &RenderConfig, frame: &Frame) -> ShadowError {
    let computed;
    let normals: &[[f32; 3]] = match &surface.normals {
        Some(n) => n,
        None => {
            computed = height_normals(surface);
            &computed
        }
    };
    let tracer = ExactTracer::new(surface);
    let light = Light {
        shadows: Shadows::Hard,
        ..cfg.local_light()
    };
    let scale = world_to_prism(surface.width, surface.height, surface.depth);
    let l = light_in_prism(scale, light.dir);
    let delta = cfg.params.delta();
    frame
        .hits
        .par_iter()
        .filter(|h| h.hit)
        .map(|h| {
            let n = stu_normal_to_world(normal_at(surface, normals, h.point[0], h.point[1]));
            let mut e = ShadowError::default();
            if facing(n, &light) <= 0.0 {
                return e;
            }
            let r = shadow_visibility(surface, h.point, &light, cfg.method, &cfg.params);
            let exact = exact_occluded(&tracer, surface, h.point, l, delta);
            e.traced = 1;
            e.false_shadow = (r.occluded && !exact) as usize;
            e.missed_shadow = (!r.occluded && exact) as usize;
            e.height_fetches = r.height_fetches as u64;
            e.zone_fetches = r.zone_fetches as u64;
            e
        })
        .reduce(ShadowError::default, |a, b| ShadowError {
            traced: a.traced + b.traced,
            false_shadow: a.false_shadow + b.false_shadow,
            missed_shadow: a.missed_shadow + b.missed_shadow,
            height_fetches: a.height_fetches + b.height_fetches,
            zone_fetches: a.zone_fetches + b.zone_fetches,
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::march::Skips;
    use crate::Border;

    #[test]
    fn a_wall_shadows_the_floor_behind_it() {
        // A wall at columns 8..10 of a 32x4 map, floor 0 elsewhere; light from +s, 45° up in prism axes.
        let hs: Vec<f32> = (0..4 * 32)
            .map(|i| {
                if (8..10).contains(&(i % 32)) {
                    1.0
                } else {
                    0.0
                }
            })
            .collect();
        let s = Surface::from_heights(32, 4, Border::Clamp, hs, 1.0);
        let l = [
            std::f32::consts::FRAC_1_SQRT_2,
            0.0,
            std::f32::consts::FRAC_1_SQRT_2,
        ];
        let p = ShadowParams {
            delta: 1.0 / 256.0,
            penumbra: 0.0,
            skip_budget: 0,
            skip_over: false,
        };
        // Just before the wall (s = 4/32): shadowed; behind it (s = 20/32): lit.
        let before = march_shadow(&s, &shadow_ray([4.0 / 32.0, 0.5, 0.0], l), &p, None);
        assert!(before.occluded && before.visibility == 0.0, "{before:?}");
        let after = march_shadow(&s, &shadow_ray([20.0 / 32.0, 0.5, 0.0], l), &p, None);
        assert!(!after.occluded && after.visibility == 1.0, "{after:?}");
        // Soft: full shadow deep behind the wall, partial near its top's grazing line.
        let soft = ShadowParams { penumbra: 0.2, ..p };
        let deep = march_shadow(&s, &shadow_ray([4.0 / 32.0, 0.5, 0.0], l), &soft, None);
        assert_eq!(deep.visibility, 0.0);
        let v = march_shadow(&s, &shadow_ray([20.0 / 32.0, 0.5, 0.0], l), &soft, None);
        assert_eq!(v.visibility, 1.0, "far from the wall's shadow line");
        let edge = march_shadow(&s, &shadow_ray([0.0, 0.5, 0.73], l), &soft, None);
        assert!(edge.visibility > 0.0 && edge.visibility < 1.0, "{edge:?}");
    }

    #[test]
    fn off_traces_nothing() {
        let s = Surface::from_heights(4, 4, Border::Wrap, vec![0.5; 16], 0.1);
        let r = shadow_visibility(
            &s,
            [0.5, 0.5, 0.5],
            &Light::default(),
            Method::Linear,
            &MarchParams::new(32.0, 0, Skips::Count(0)).unwrap(),
        );
        assert_eq!((r.visibility, r.height_fetches), (1.0, 0));
    }
}
