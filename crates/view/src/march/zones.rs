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
//! # How long the ray stays in a zone (texel-aligned walls)
//!
//! The lookup reads the texel `T = (i, j)`, `i = floor(s·W)`, `j = floor(t·H)`
//! of `p`, and by the radius rule (`docs/design.md` §2) `D_c(T)` bounds `M`
//! not only on the box of `p` but on the box of *every* point of `T`: on
//! `[i/W − δ_c, (i+1)/W + δ_c] × [j/H − δ_c, (j+1)/H + δ_c]`. So the ray stays
//! in the zone while its horizontal position stays in that rectangle, not
//! only while it is within `δ_c` of `p`: moving by `β ≥ 0` along `±d`, the
//! distance to the wall it moves towards is `off_s + δ_c` with `off_s` the
//! distance from `p_s` to the texel's own wall on that side (`(i+1)/W − p_s`
//! going towards +s, `p_s − i/W` towards −s), so the wall limit is
//! `β ≤ (off_s + δ_c)/|d_s|`, and the same in `t`; the smaller decides. (The
//! paper measures `δ` from the sample point, which wastes up to a texel per
//! skip; its Cg code also takes `max(ray.x, ray.y)` without absolute values,
//! wrong for rays going towards −s or −t.) A consequence the marcher uses:
//! the exit `α + β` of a (texel, channel) box is the same for every start
//! point in the texel (the walls are fixed planes, the face a fixed height),
//! so a second probe in the texel of a failed one would land where it did.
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
//! skip is the **largest** channel step. The four channels are one `vec4` in
//! WGSL ([`zone_steps`]); the quotients are products with reciprocals
//! computed once per ray ([`ZoneRay`]: `1/|d_s|`, `1/|d_t|`, `1/(∓d_z)`, [`FAR`]
//! for a zero or wrong-signed component), so the hot loop has no division.
//! Every product has finite factors (`≤ 1.25·FAR`), so no infinity or NaN.
//!
//! # Safety margin against f32 rounding
//!
//! Every zone is shrunk by [`ZONE_EPS`] = 2⁻¹⁹ ≈ 1.9e-6 (prism units) on every
//! face before the step is computed: the wall distance becomes `off + δ_c − ε`
//! and the gap `gap − ε` (a gap not above `ε`, or `δ_c ≤ ε`, gives no step).
//! The rounding this has to absorb, per coordinate, with `u = 2⁻²⁴`: the ray
//! point `E + α·d` (two roundings of values ≤ √3: ≤ 3u·√3 ≈ 3.1e-7); the
//! texel choice `floor(fl(s·W))` (`p` may lie up to `u` outside the texel it
//! reads, ≈ 6e-8); the wall offset `(i + 1 − x)·(1/W)` from `x = fl(s·W)` (the
//! subtraction is exact, `x` and the product `·(1/W)` round: ≤ 2u ≈ 1.2e-7);
//! the sum `off + δ − ε` (≤ u·1.25); the step product with a reciprocal
//! that is itself rounded (≤ 2 roundings relative, up to 2.5 ulp for a WGSL
//! division: ≤ 3.5u·(off + δ) ≤ 2.7e-7 horizontally, ≤ 3.5u·gap ≤ 2.1e-7
//! vertically); the sum `α + step` (≤ u·√3 ≈ 1.0e-7); and the f32 bilinear
//! evaluation exceeding the largest of its taps (≤ 2u ≈ 1.2e-7 in height).
//! Horizontally ≈ 3.1 + 0.6 + 1.2 + 0.1 + 2.7 + 1.0 ≈ 8.7e-7, vertically
//! ≈ 3.1 + 2.1 + 1.0 + 1.2 ≈ 7.4e-7: each under half of `ε`. So the ray from
//! the old to the new `α`, evaluated exactly (f64) on the same f32 ray and
//! texels, stays strictly inside the zone. The tests check exactly that with
//! an f64 referee, for every skip of every [`ZoneMode`] (`march_safety`);
//! with `ε = 0`, or a wall half a texel too far, they fail.
//!
//! # Skips between samples ([`ZoneMode`])
//!
//! `ends` is the paper: skips at the two ends of the ray, plain sampling in
//! between. `reprobe` and `boxes` also probe the dilation map after a regular
//! sample `α_k` with `f(α_k) > 0` (see [`regular_sampling`]): the zone at
//! `P(α_k)` is empty, so `(α_k, α_k + step]` holds no crossing and every grid
//! point in it is above the surface. The grid resumes at the first grid point
//! after the exit: the samples are still `α_k = f32(k)·Δ`, a subset of plain
//! sampling's, so every method keeps sharing sample parameters and the first
//! grid point on or below the surface is the same as without the probes.

use super::{
    first_grid_index_after, grid_alpha, linear_search, MarchParams, MarchResult, Probe, Search,
    Skips, ZoneMode, FAR, MAX_STEPS,
};
use crate::{PrismRay, Surface, ZoneMap};

/// Shrink of every zone face, in prism units (see the module docs).
pub const ZONE_EPS: f32 = 1.0 / 524_288.0;

/// `reprobe`: a regular sample at `α_k` is followed by a zone probe when
/// `f(α_k) > REPROBE_GATE·Δ·(−d_z)` (see [`zone_ray`]).
pub const REPROBE_GATE: f32 = 3.0;

/// `boxes`: the probe gate of [`ZoneMode::Boxes`]; 1 is the least value at
/// which a skip can pass the next grid point at all (see [`zone_ray`]).
pub const BOXES_GATE: f32 = 1.0;

/// One zone skip that made progress (recorded when `Probe::skip_log` is set).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SkipRecord {
    /// Where the skip starts (the probed point's `α`).
    pub from: f32,
    /// Where it lands (`from + step` forwards, `from − step` backwards,
    /// before any clamping to the segment).
    pub to: f32,
    /// 0 forward dilation (ends and between samples), 1 backward dilation,
    /// 2 backward erosion: `(from, to)` is above the surface for 0 and 1,
    /// below it for 2.
    pub kind: u32,
}

/// Per-ray constants of the zone steps (reciprocals computed once per ray,
/// so that the hot loop has no division), the probe gate between samples
/// and the length of a probe chain. Twin of `SzZoneRay` in WGSL.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZoneRay {
    /// `1/|d_s|`, or [`FAR`] when `d_s = 0`.
    pub inv_s: f32,
    /// `1/|d_t|`, or [`FAR`] when `d_t = 0`.
    pub inv_t: f32,
    /// `1/(−d_z)` when `d_z < 0` (the ray drops), else [`FAR`].
    pub inv_down: f32,
    /// `1/d_z` when `d_z > 0` (the ray rises), else [`FAR`].
    pub inv_up: f32,
    /// `1/W` and `1/H` (texel size in prism units).
    pub texel: [f32; 2],
    /// `d_s ≥ 0` and `d_t ≥ 0`: which texel wall a forward step meets.
    pub pos: [bool; 2],
    /// Between samples, probe the zones at `α_k` only when `f(α_k) > gate`
    /// ([`FAR`]: never).
    pub gate: f32,
    /// Most probes chained after one sample (0: no probes between samples).
    pub chain: u32,
}

/// `1/x` for `x > 0`, else [`FAR`].
#[inline]
fn recip_or_far(x: f32) -> f32 {
    if x > 0.0 {
        (1.0 / x).min(FAR)
    } else {
        FAR
    }
}

/// The per-ray zone constants of `ray` over `surface` under `params`.
///
/// The gate: a zone step from `α_k` is at most the face distance
/// `(z − D_c − ε)/(−d_z)` of its best channel, and `z − D_c ≤ z − M = f(α_k)`
/// (`D_c` bounds `M` at the point), so a step can pass the next grid point
/// `α_k + Δ` only if `f(α_k) > Δ·(−d_z)`. Probing only above
/// `G·Δ·(−d_z)` (`G` = [`REPROBE_GATE`] or [`BOXES_GATE`]) skips probes that
/// cannot (G = 1) or rarely (G > 1) pay; the gate is per ray, from its slope.
/// A ray that does not drop (`d_z ≥ 0`) has no face limit: gate 0.
/// `Ends`, no skips or no dilation map: no probes between samples.
/// Twin of `sz_zone_ray` in WGSL.
pub fn zone_ray(surface: &Surface, ray: &PrismRay, params: &MarchParams) -> ZoneRay {
    let d = ray.dir;
    let (budget, _) = params.skips.budget();
    let (g, chain) = params.zone_mode.probes();
    let mid = chain > 0 && budget > 0 && surface.dilation.is_some();
    let drop = (-d[2]).max(0.0);
    ZoneRay {
        inv_s: recip_or_far(d[0].abs()),
        inv_t: recip_or_far(d[1].abs()),
        inv_down: recip_or_far(-d[2]),
        inv_up: recip_or_far(d[2]),
        texel: [1.0 / surface.width as f32, 1.0 / surface.height as f32],
        pos: [d[0] >= 0.0, d[1] >= 0.0],
        gate: if mid { g * params.delta() * drop } else { FAR },
        chain: if mid { chain } else { 0 },
    }
}

/// Safe steps of the four zone channels at once (module docs, "texel-aligned
/// walls"): `gap[c]` from the ray height to channel `c`'s face (positive
/// inside), `inv_rate` the reciprocal of the rate at which the gap shrinks
/// ([`FAR`] when it does not), `off` the distances from the point to the
/// texel walls the step moves towards (prism units, s and t), `inv_h` the
/// reciprocals `1/|d_s|`, `1/|d_t|`. A channel with `gap ≤ ε` or `δ ≤ ε`
/// (unused channels have `δ = 0`) gives 0. No division; every product is of
/// finite factors (≤ 2·FAR). Twin of `sz_zone_steps` in WGSL (one `vec4`).
#[inline]
pub fn zone_steps(
    gap: [f32; 4],
    deltas: [f32; 4],
    off: [f32; 2],
    inv_h: [f32; 2],
    inv_rate: f32,
) -> [f32; 4] {
    let mut out = [0.0f32; 4];
    for c in 0..4 {
        let wall_s = (off[0] + deltas[c] - ZONE_EPS) * inv_h[0];
        let wall_t = (off[1] + deltas[c] - ZONE_EPS) * inv_h[1];
        let face = (gap[c] - ZONE_EPS) * inv_rate;
        let ok = gap[c] > ZONE_EPS && deltas[c] > ZONE_EPS;
        out[c] = if ok {
            wall_s.min(wall_t).min(face)
        } else {
            0.0
        };
    }
    out
}

/// Largest zone step at `p` (one zone fetch): the union of the channels'
/// zones is empty (solid) too. `kind` selects the table row: 0 forward
/// dilation, 1 backward dilation, 2 backward erosion. The walls are those of
/// the texel `p` reads, widened by `δ_c` (module docs). Twin of
/// `sz_union_step` in WGSL.
pub fn union_step(probe: &mut Probe, zr: &ZoneRay, map: &ZoneMap, p: [f32; 3], kind: u32) -> f32 {
    let texel = probe.zone_texel(map, p);
    let mut deltas = [0.0f32; 4];
    for (k, &x) in map.deltas.iter().take(4).enumerate() {
        deltas[k] = x;
    }
    let x = p[0] * probe.surface.width as f32;
    let y = p[1] * probe.surface.height as f32;
    let fx = x.floor();
    let fy = y.floor();
    // Forwards the step moves towards +s when d_s ≥ 0; backwards the opposite.
    let fwd = kind == 0;
    let off_s = if zr.pos[0] == fwd {
        fx + 1.0 - x
    } else {
        x - fx
    } * zr.texel[0];
    let off_t = if zr.pos[1] == fwd {
        fy + 1.0 - y
    } else {
        y - fy
    } * zr.texel[1];
    let mut gap = [0.0f32; 4];
    for c in 0..4 {
        gap[c] = if kind == 2 {
            texel[c] - p[2]
        } else {
            p[2] - texel[c]
        };
    }
    let inv_rate = if kind == 1 { zr.inv_up } else { zr.inv_down };
    let st = zone_steps(gap, deltas, [off_s, off_t], [zr.inv_s, zr.inv_t], inv_rate);
    st[0].max(st[1]).max(st[2].max(st[3]))
}

/// `[floor(s·W), floor(t·H)]` of `p`, unresolved: the texel the zone lookup
/// at `p` reads, as f32 (the same products and floors as [`union_step`]).
/// Twin of `sz_texel_cell` in WGSL.
#[inline]
pub fn texel_cell(surface: &Surface, p: [f32; 3]) -> [f32; 2] {
    [
        (p[0] * surface.width as f32).floor(),
        (p[1] * surface.height as f32).floor(),
    ]
}

/// Appends a skip to the probe's log when it has one.
#[inline]
pub(super) fn log_skip(probe: &mut Probe, from: f32, to: f32, kind: u32) {
    if let Some(log) = probe.skip_log.as_mut() {
        log.push(SkipRecord { from, to, kind });
    }
}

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

/// Forward skips from `α1` through the dilation zones: at most `budget` skips,
/// stopping when a step makes no progress (`α1 + step == α1`) or passes `α_X`
/// (then the segment is empty). Updates `seg.alpha1`, `seg.forward`,
/// `seg.empty`. Twin of `forward_skips` in WGSL.
pub fn forward_skips(
    probe: &mut Probe,
    seg: &mut ZoneSegment,
    zr: &ZoneRay,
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
        let step = union_step(probe, zr, map, p, 0);
        let next = seg.alpha1 + step;
        if !(next > seg.alpha1) {
            return;
        }
        log_skip(probe, seg.alpha1, next, 0);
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
pub fn backward_skips(
    probe: &mut Probe,
    seg: &mut ZoneSegment,
    zr: &ZoneRay,
    budget: u32,
    over: bool,
) {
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
        let step = union_step(probe, zr, map, p, kind);
        let next = seg.alpha2 - step;
        if !(next < seg.alpha2) {
            return;
        }
        log_skip(probe, seg.alpha2, next, kind);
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
pub fn zones_segment_probe(probe: &mut Probe, zr: &ZoneRay, skips: Skips) -> ZoneSegment {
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
        forward_skips(probe, &mut seg, zr, dil, budget, over);
    }
    if seg.empty {
        return seg;
    }
    if probe.surface.dilation.is_some() || probe.surface.erosion.is_some() {
        backward_skips(probe, &mut seg, zr, budget, over);
    }
    seg
}

/// The zones segment `[α1, α2]` of `ray` after `skips` skips each way (for
/// the safety tests and debug views). See [`zones_segment_probe`].
pub fn zones_segment(surface: &Surface, ray: &PrismRay, skips: Skips) -> ZoneSegment {
    let mut probe = Probe::new(surface, ray);
    let params = MarchParams {
        samples: 1.0,
        refine: 0,
        skips,
        zone_mode: ZoneMode::Ends,
        lod: None,
        certificates: super::Certificates::Pyramid,
    };
    let zr = zone_ray(surface, ray, &params);
    zones_segment_probe(&mut probe, &zr, skips)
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
/// [`MAX_STEPS`] samples in all (counting `f(0)`).
///
/// Between samples (`zr.chain > 0`, modes `reprobe` and `boxes`): after a
/// sample `α_k` above the surface with `f(α_k) > zr.gate`, a forward
/// dilation probe at `P(α_k)`; if its exit `α' = α_k + step` passes the next
/// grid point, `(α_k, α']` is above the surface, so the bracket's lower end
/// becomes `α'` (value not fetched) and sampling resumes at the first grid
/// point after `α'` — the same global grid, only points proven above are left
/// out. `boxes` probes again at `α'` (up to `zr.chain` probes in a row).
/// A probe in the texel of the previous probe is not made: with texel-aligned
/// walls the box exit of a (texel, channel) is a fixed `α` whatever the
/// start point in the texel (the walls are fixed planes, the face a fixed
/// height), so it would land where the failed one did.
/// Probes stop for the rest of the ray once it has made [`MAX_STEPS`] zone
/// fetches (plain sampling goes on; the answer is unaffected).
/// An exit at or past `α2` leaves no grid point: a miss unless `α2` is
/// known below.
///
/// Loop structure (the shader's, for SIMD rasterizers): an inner loop as
/// tight as linear search's (one height-fetch site) runs until a hit, the
/// end, or a sample that passes the gate; the probes run in the outer loop,
/// which re-enters it. (llvmpipe executes an `if` block inside a loop on every
/// iteration, masked, even when no lane takes it: a probe block inside the
/// sampling loop made `ends`, which never probes, 1.3× slower.) The end is
/// handled after the loops. Twin of `sz_regular_sampling`.
pub fn regular_sampling(
    probe: &mut Probe,
    seg: &ZoneSegment,
    zr: &ZoneRay,
    params: &MarchParams,
) -> Option<Bracket> {
    let delta = params.delta();
    let mut b = Bracket {
        lo: seg.alpha1,
        f_lo: seg.f_start,
        lo_fetched: seg.start_fetched,
        hi: seg.alpha2,
        f_hi: 0.0,
        hi_fetched: false,
    };
    if !(delta > 0.0 && delta.is_finite()) {
        probe.capped = true;
        return None;
    }
    let a2 = seg.alpha2;
    let mut end = seg.end;
    let mut k = first_grid_index_after(seg.alpha1, delta);
    let mut at_end = false;
    let mut found = false;
    let mut a = 0.0f32;
    let mut fa = 0.0f32;
    // Texel of the last probe between samples (none yet: FAR).
    let mut last_cell = [FAR, FAR];
    // Outer loop: plain sampling (the inner loop, as tight as linear search's)
    // until a hit, the end, or a sample worth a probe; then the probes.
    while probe.height_fetches < MAX_STEPS {
        let mut probe_now = false;
        while probe.height_fetches < MAX_STEPS {
            probe.iterations += 1;
            a = grid_alpha(k, delta, a2);
            if a >= a2 {
                at_end = true;
                break;
            }
            fa = probe.f(a);
            if fa <= 0.0 {
                found = true;
                break;
            }
            b.lo = a;
            b.f_lo = fa;
            b.lo_fetched = true;
            k += 1;
            if fa > zr.gate {
                probe_now = true;
                break;
            }
        }
        if !probe_now {
            break;
        }
        // Probes between samples (zr.chain > 0 only: the gate is FAR otherwise).
        let Some(map) = probe.surface.dilation.as_ref() else {
            break;
        };
        let mut start = a;
        let mut n = 0u32;
        while n < zr.chain && probe.zone_fetches < MAX_STEPS {
            let p = probe.ray.at(start);
            let cell = texel_cell(probe.surface, p);
            if cell == last_cell {
                // Same texel as the last probe: same box exit (module docs),
                // which did not pass the grid point it had to.
                break;
            }
            last_cell = cell;
            probe.iterations += 1;
            let step = union_step(probe, zr, map, p, 0);
            let next = start + step;
            if !(next > grid_alpha(k, delta, a2)) {
                break;
            }
            log_skip(probe, start, next, 0);
            n += 1;
            if next >= a2 {
                // (α_k, α2] is above the surface.
                if end == EndState::Unknown {
                    end = EndState::Above;
                }
                k = first_grid_index_after(a2, delta);
                break;
            }
            b.lo = next;
            b.lo_fetched = false;
            k = first_grid_index_after(next, delta);
            start = next;
        }
    }
    if found {
        b.hi = a;
        b.f_hi = fa;
        b.hi_fetched = true;
        return Some(b);
    }
    if !at_end {
        probe.capped = true;
        return None;
    }
    // The last point of the segment.
    match end {
        EndState::Above => None,
        EndState::Below => {
            b.hi = a2;
            b.f_hi = seg.f_end;
            b.hi_fetched = seg.end_fetched;
            Some(b)
        }
        EndState::Unknown => {
            let fe = if seg.end_fetched {
                seg.f_end
            } else {
                probe.f(a2)
            };
            if fe <= 0.0 {
                b.hi = a2;
                b.f_hi = fe;
                b.hi_fetched = true;
                return Some(b);
            }
            None
        }
    }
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

/// `zones`: segment by skips, regular sampling (with the zone mode's probes
/// between samples), secant refinement; with no skips ([`Skips::Count`]`(0)`)
/// linear search (relief's loop: the same samples as regular sampling over
/// `[0, α_X]`, so equal fetches cost equal time) and the secant. Twin of
/// `sz_march_zones` in WGSL.
pub fn march_zones(surface: &Surface, ray: &PrismRay, params: &MarchParams) -> MarchResult {
    let mut probe = Probe::new(surface, ray);
    march_zones_probe(&mut probe, params)
}

/// [`march_zones`] that also returns every skip that made progress, in
/// order (for the safety tests: each is checked against an oracle).
pub fn march_zones_logged(
    surface: &Surface,
    ray: &PrismRay,
    params: &MarchParams,
) -> (MarchResult, Vec<SkipRecord>) {
    let mut probe = Probe::new(surface, ray);
    probe.skip_log = Some(Vec::new());
    let r = march_zones_probe(&mut probe, params);
    (r, probe.skip_log.take().unwrap_or_default())
}

fn march_zones_probe(probe: &mut Probe, params: &MarchParams) -> MarchResult {
    let (refine, over) = params.refine_budget();
    probe.capped |= over;
    if params.skips.budget().0 == 0 {
        // No skips: the samples of regular sampling over [0, α_X] are exactly
        // those of linear search, so this is relief's loop, then the secant
        // (the shader compiles only this without DILATION).
        return match linear_search(probe, params) {
            Search::EnteredBelow | Search::Miss => probe.miss(),
            Search::AtEntry => probe.hit(0.0),
            Search::Bracket { lo, f_lo, hi, f_hi } => {
                let b = Bracket {
                    lo,
                    f_lo,
                    lo_fetched: true,
                    hi,
                    f_hi,
                    hi_fetched: true,
                };
                let a = secant_refine(probe, b, refine);
                probe.hit(a)
            }
        };
    }
    let zr = zone_ray(probe.surface, probe.ray, params);
    let seg = zones_segment_probe(probe, &zr, params.skips);
    if seg.empty {
        return probe.miss();
    }
    if seg.f_start == 0.0 && seg.start_fetched && seg.alpha1 == 0.0 {
        return probe.hit(0.0);
    }
    match regular_sampling(probe, &seg, &zr, params) {
        None => probe.miss(),
        Some(b) => {
            let a = secant_refine(probe, b, refine);
            probe.hit(a)
        }
    }
}
