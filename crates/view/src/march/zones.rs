//! `zones`: the paper's safety-zone marcher (§3), re-derived from the zone
//! definition (`docs/design.md` §2, §6) rather than copied from the printed
//! formulas, which contain errors.
//!
//! # The zones
//!
//! Dilation channel `c` (box half-width `δ_c`) at texel `T` holds `D_c` with
//! `M(q) ≤ D_c` for every `q` in the box `B(p) = [p_s−δ_c, p_s+δ_c] ×
//! [p_t−δ_c, p_t+δ_c]` of every `p` in `T` (mapgen's window radius
//! `R = ceil(δN + 0.5)` guarantees this for the bilinear `M`). So, for a ray
//! point `p = P(α)` whose nearest texel is `T`, the set `B(p) × (D_c, 1]` is
//! empty of surface: every ray point in it has `f > 0`. Erosion channel `c`
//! holds `E_c` with `M(q) ≥ E_c` on the same boxes, so `B(p) × [0, E_c)` is
//! solid: every ray point in it has `f < 0`.
//!
//! # How long the ray stays in a zone
//!
//! Moving by `β ≥ 0` along `±d` from `p`, the horizontal offset is `β·|d_s|`,
//! `β·|d_t|`; the ray stays in the box while `β·max(|d_s|,|d_t|) ≤ δ_c`, i.e.
//! `β ≤ δ_c / max(|d_s|,|d_t|)` — unbounded for a vertical ray (the quotient
//! is never formed then: it is a comparison against zero, never `0·∞`). (The
//! paper's Cg code takes `max(ray.x, ray.y)` without the absolute values, which
//! is wrong for rays going towards −s or −t.)
//!
//! The height changes by `β·d_z` forwards and `−β·d_z` backwards. Writing
//! `gap` for the distance from the ray height to the zone's horizontal face
//! (positive inside the zone) and `rate` for how fast that gap shrinks per unit
//! `β`, the ray stays inside while `β ≤ gap/rate` when `rate > 0`, forever
//! otherwise:
//!
//! | skip | zone | gap | rate |
//! |---|---|---|---|
//! | forward  | dilation | `z − D_c` | `−d_z` |
//! | backward | dilation | `z − D_c` | `+d_z` |
//! | backward | erosion  | `E_c − z` | `−d_z` |
//!
//! (The paper prints the backward steps as a `min` of negative quantities; the
//! table is that with the signs fixed.) The step of one channel is the smaller
//! of the wall and face distances; `gap ≤ 0` (outside, or a tie `z = D_c`)
//! gives no step, because a ray *on* the face may touch the surface at once.
//! The zones of all channels are empty (or solid), so their union is too: the
//! skip is the **largest** channel step.
//!
//! # Safety margin against f32 rounding
//!
//! Every zone is shrunk by [`ZONE_EPS`] = 2⁻¹⁹ ≈ 1.9e-6 (prism units) on every
//! face before the step is computed: the box half-width becomes `δ_c − ε` and
//! the gap `gap − ε` (a gap not above `ε` gives no step). The rounding this has
//! to absorb, per coordinate, with `u = 2⁻²⁴`: the ray point `E + α·d` (two
//! roundings of values ≤ √3: ≤ 3u·√3 ≈ 3.1e-7), the step quotient (≤ 2u·√3 ≈
//! 2.1e-7), the sum `α + step` (≤ u·√3 ≈ 1.0e-7), the nearest-texel `floor(s·W)`
//! (≤ u ≈ 6e-8 in `s`) and the f32 bilinear evaluation exceeding the largest of
//! its taps (≤ 2u ≈ 1.2e-7 in height): ≈ 8e-7 in all, under half of `ε`. So
//! the ray from the old to the new `α`, evaluated exactly (f64) on the same f32
//! ray and texels, stays strictly inside the zone. The tests check exactly that
//! with an f64 referee. A zone narrower than `ε` (δ < 2⁻¹⁹) gives no step.

use super::{
    first_grid_index_after, grid_alpha, horizontal_rate, MarchParams, MarchResult, Probe, Skips,
    FAR, MAX_STEPS,
};
use crate::{PrismRay, Surface, ZoneMap};

/// Shrink of every zone face, in prism units (see the module docs).
pub const ZONE_EPS: f32 = 1.0 / 524_288.0;

/// What is known about `f(α2)` at the far end of the zones segment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EndState {
    /// Nothing: `α2 = α_X` and no backward skip was tried (sample it).
    Unknown,
    /// Above the surface (`f(α2) > 0`): from a dilation skip, or `f(α_X) > 0`.
    Above,
    /// On or below the surface (`f(α2) ≤ 0`): from an erosion skip, or `f(α_X) ≤ 0`.
    Below,
}

/// The segment `[α1, α2]` the zone skips leave for regular sampling.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZoneSegment {
    /// Lower end: `f > 0` on `[0, α1)` (skipped forwards through dilation zones).
    pub alpha1: f32,
    /// Upper end: `(α2, α_X]` is above the surface (dilation) or below it (erosion).
    pub alpha2: f32,
    /// No hit is possible: `f(0) < 0`, or the skips left nothing (`α1 ≥ α2`
    /// with dilation at the far end).
    pub empty: bool,
    /// The ray enters below the surface (`f(0) < 0`, a miss by §6).
    pub entered_below: bool,
    /// `f(α1)` when it has been fetched (`α1 = 0`), see `start_fetched`.
    pub f_start: f32,
    /// Whether `f_start` holds `f(α1)`.
    pub start_fetched: bool,
    /// What is known about `f(α2)`.
    pub end: EndState,
    /// `f(α2)` when it has been fetched, see `end_fetched`.
    pub f_end: f32,
    /// Whether `f_end` holds `f(α2)`.
    pub end_fetched: bool,
    /// Forward skips that made progress.
    pub forward: u32,
    /// Backward skips that made progress.
    pub backward: u32,
}

/// Safe step of one zone channel (module docs): `gap` from the ray height to
/// the zone's face (positive inside), `rate` at which that gap shrinks per unit
/// step, `delta` the box half-width, `h = max(|d_s|, |d_t|)`. Both limits are
/// compared, never multiplied, and [`FAR`] stands for "unbounded".
/// Twin of `zone_step` in WGSL.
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

/// Largest step over the zone channels at `p` (one zone fetch).
/// `kind` selects the table row: 0 forward dilation, 1 backward dilation,
/// 2 backward erosion.
fn union_step(probe: &mut Probe, map: &ZoneMap, p: [f32; 3], kind: u32) -> f32 {
    let texel = probe.zone_texel(map, p);
    let d = probe.ray.dir;
    let h = horizontal_rate(d);
    let mut step = 0.0f32;
    for (c, &delta) in map.deltas.iter().enumerate().take(4) {
        let (gap, rate) = match kind {
            0 => (p[2] - texel[c], -d[2]),
            1 => (p[2] - texel[c], d[2]),
            _ => (texel[c] - p[2], -d[2]),
        };
        step = step.max(zone_step(gap, rate, delta, h));
    }
    step
}

/// Forward skips from `α1` through the dilation zones: at most `budget` skips,
/// stopping when a step makes no progress (`α1 + step == α1`) or passes `α_X`
/// (then the segment is empty). Updates `seg.alpha1`, `seg.forward`,
/// `seg.empty`. Twin of `forward_skips` in WGSL.
pub fn forward_skips(
    probe: &mut Probe,
    seg: &mut ZoneSegment,
    map: &ZoneMap,
    budget: u32,
    over: bool,
) {
    let end = probe.ray.alpha_exit;
    let mut n = 0u32;
    while n < budget {
        if seg.alpha1 >= end {
            break;
        }
        probe.iterations += 1;
        let p = probe.ray.at(seg.alpha1);
        let step = union_step(probe, map, p, 0);
        let next = seg.alpha1 + step;
        if !(next > seg.alpha1) {
            return;
        }
        n += 1;
        seg.forward += 1;
        if next >= end {
            // The whole rest of the ray is empty space.
            seg.alpha1 = end;
            seg.empty = true;
            seg.start_fetched = false;
            return;
        }
        seg.alpha1 = next;
        seg.start_fetched = false;
    }
    if n == budget && over {
        probe.capped = true;
    }
}

/// Backward skips from `α2` (initially `α_X`): dilation when `f(α_X) > 0`,
/// erosion when `f(α_X) < 0` and the surface has an erosion map; no skip when
/// `f(α_X) = 0` (the exit lies on the surface). A dilation skip reaching `α1`
/// empties the segment; an erosion skip reaching `α1` leaves `α2 = α1`, a
/// known-below end (the hit is `α1` itself). Costs the fetch of `f(α_X)`.
/// Twin of `backward_skips` in WGSL.
pub fn backward_skips(probe: &mut Probe, seg: &mut ZoneSegment, budget: u32, over: bool) {
    let end = probe.ray.alpha_exit;
    probe.iterations += 1;
    let fx = probe.f(end);
    seg.f_end = fx;
    seg.end_fetched = true;
    seg.end = if fx > 0.0 {
        EndState::Above
    } else {
        EndState::Below
    };
    let surface = probe.surface;
    let (map, kind) = if fx > 0.0 {
        match surface.dilation.as_ref() {
            Some(m) => (m, 1),
            None => return,
        }
    } else if fx < 0.0 {
        match surface.erosion.as_ref() {
            Some(m) => (m, 2),
            None => return,
        }
    } else {
        return;
    };
    let mut n = 0u32;
    while n < budget {
        probe.iterations += 1;
        let p = probe.ray.at(seg.alpha2);
        let step = union_step(probe, map, p, kind);
        let next = seg.alpha2 - step;
        if !(next < seg.alpha2) {
            return;
        }
        n += 1;
        seg.backward += 1;
        seg.end_fetched = false;
        if next <= seg.alpha1 {
            seg.alpha2 = seg.alpha1;
            if kind == 1 {
                // Above the surface from α1 to α_X: nothing to hit.
                seg.empty = true;
            }
            return;
        }
        seg.alpha2 = next;
    }
    if n == budget && over {
        probe.capped = true;
    }
}

/// Steps 1–4 of the zones method: `f(0)`, forward skips, backward skips.
/// Returns the segment that regular sampling must search; `probe` carries the
/// fetch counts. With `Skips::Count(0)` (or no dilation map) this is
/// `[0, α_X]` with an unknown end, i.e. plain sampling.
pub fn zones_segment_probe(probe: &mut Probe, skips: Skips) -> ZoneSegment {
    let end = probe.ray.alpha_exit;
    probe.iterations += 1;
    let f0 = probe.f(0.0);
    let mut seg = ZoneSegment {
        alpha1: 0.0,
        alpha2: end,
        empty: false,
        entered_below: false,
        f_start: f0,
        start_fetched: true,
        end: EndState::Unknown,
        f_end: 0.0,
        end_fetched: false,
        forward: 0,
        backward: 0,
    };
    if f0 < 0.0 {
        seg.empty = true;
        seg.entered_below = true;
        return seg;
    }
    let (budget, over) = skips.budget();
    if budget == 0 || f0 == 0.0 {
        // No skips asked for, or the entry is the hit (skipping could only lose it).
        return seg;
    }
    if let Some(dil) = probe.surface.dilation.as_ref() {
        forward_skips(probe, &mut seg, dil, budget, over);
    }
    if seg.empty {
        return seg;
    }
    if probe.surface.dilation.is_some() || probe.surface.erosion.is_some() {
        backward_skips(probe, &mut seg, budget, over);
    }
    seg
}

/// The zones segment `[α1, α2]` of `ray` after `skips` skips each way (for
/// the safety tests and debug views). See [`zones_segment_probe`].
pub fn zones_segment(surface: &Surface, ray: &PrismRay, skips: Skips) -> ZoneSegment {
    let mut probe = Probe::new(surface, ray);
    zones_segment_probe(&mut probe, skips)
}

/// A bracket `[lo, hi]` with `f(lo) > 0`, `f(hi) ≤ 0`, values fetched lazily.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bracket {
    /// Lower end (last point known above the surface).
    pub lo: f32,
    /// `f(lo)` if `lo_fetched`.
    pub f_lo: f32,
    /// Whether `f_lo` is valid.
    pub lo_fetched: bool,
    /// Upper end (first point known on or below the surface).
    pub hi: f32,
    /// `f(hi)` if `hi_fetched`.
    pub f_hi: f32,
    /// Whether `f_hi` is valid.
    pub hi_fetched: bool,
}

/// Step 5: samples the global grid `α_k` restricted to `(α1, α2)`, then `α2`
/// itself, until a sample is on or below the surface. `α2` is not fetched when
/// its state is known (above: miss; below: it closes the bracket) or its value
/// was fetched by the backward skips. Returns `None` for a miss. At most
/// [`MAX_STEPS`] samples in all (counting `f(0)`). Twin of `regular_sampling`.
pub fn regular_sampling(
    probe: &mut Probe,
    seg: &ZoneSegment,
    params: &MarchParams,
) -> Option<Bracket> {
    let delta = params.delta();
    if !(delta > 0.0 && delta.is_finite()) {
        probe.capped = true;
        return None;
    }
    let a2 = seg.alpha2;
    let mut b = Bracket {
        lo: seg.alpha1,
        f_lo: seg.f_start,
        lo_fetched: seg.start_fetched,
        hi: a2,
        f_hi: 0.0,
        hi_fetched: false,
    };
    let mut k = first_grid_index_after(seg.alpha1, delta);
    while probe.height_fetches < MAX_STEPS {
        probe.iterations += 1;
        let a = grid_alpha(k, delta, a2);
        if a >= a2 {
            // The last point of the segment.
            match seg.end {
                EndState::Above => return None,
                EndState::Below => {
                    b.hi = a2;
                    b.f_hi = seg.f_end;
                    b.hi_fetched = seg.end_fetched;
                    return Some(b);
                }
                EndState::Unknown => {
                    let fa = if seg.end_fetched {
                        seg.f_end
                    } else {
                        probe.f(a2)
                    };
                    if fa <= 0.0 {
                        b.hi = a2;
                        b.f_hi = fa;
                        b.hi_fetched = true;
                        return Some(b);
                    }
                    return None;
                }
            }
        }
        let fa = probe.f(a);
        if fa <= 0.0 {
            b.hi = a;
            b.f_hi = fa;
            b.hi_fetched = true;
            return Some(b);
        }
        b.lo = a;
        b.f_lo = fa;
        b.lo_fetched = true;
        k += 1;
    }
    probe.capped = true;
    None
}

/// Step 6: `refine` regula-falsi steps on the bracket. Each step takes the
/// chord root `α_s = lo + (hi − lo)·f_lo/(f_lo − f_hi)` (fraction in `(0, 1]`,
/// result clamped to `hi`), samples it and keeps the sub-interval with the sign
/// change. Returns the last secant point, or `hi` when `refine = 0`.
///
/// Missing end values are fetched first. If `f(lo) ≤ 0` (possible only by
/// rounding at a skip end) `lo` is the first known point on the surface and is
/// returned. A known-below end whose f32 value rounds above zero is taken as
/// 0 (it is below by the erosion zone's proof; this keeps the fraction in
/// `(0, 1]`). When `α_s` rounds to an end of the bracket the bracket would not
/// change again, so the loop stops there with the same answer it would give
/// after all iterations. Twin of `secant_refine` in WGSL.
pub fn secant_refine(probe: &mut Probe, b: Bracket, refine: u32) -> f32 {
    if refine == 0 || !(b.hi > b.lo) {
        return b.hi;
    }
    let mut lo = b.lo;
    let mut hi = b.hi;
    let mut f_lo = if b.lo_fetched { b.f_lo } else { probe.f(lo) };
    if f_lo <= 0.0 {
        return lo;
    }
    let mut f_hi = if b.hi_fetched { b.f_hi } else { probe.f(hi) };
    f_hi = f_hi.min(0.0);
    let mut a = hi;
    for _ in 0..refine {
        a = super::pom::chord_root(lo, f_lo, hi, f_hi);
        if !(a > lo && a < hi) {
            break;
        }
        probe.iterations += 1;
        let fa = probe.f(a);
        if fa <= 0.0 {
            hi = a;
            f_hi = fa;
        } else {
            lo = a;
            f_lo = fa;
        }
    }
    a
}

/// `zones`: segment by skips, regular sampling, secant refinement.
pub fn march_zones(surface: &Surface, ray: &PrismRay, params: &MarchParams) -> MarchResult {
    let mut probe = Probe::new(surface, ray);
    let (refine, over) = params.refine_budget();
    probe.capped |= over;
    let seg = zones_segment_probe(&mut probe, params.skips);
    if seg.empty {
        return probe.miss();
    }
    if seg.f_start == 0.0 && seg.start_fetched && seg.alpha1 == 0.0 {
        return probe.hit(0.0);
    }
    match regular_sampling(&mut probe, &seg, params) {
        None => probe.miss(),
        Some(b) => {
            let a = secant_refine(&mut probe, b, refine);
            probe.hit(a)
        }
    }
}
