//! `combined`: one exact traversal that takes, at every point of the ray,
//! the largest step a certificate it can read there allows — a safety-zone
//! box (the dilation map's four δ, [`union_step`]), a cone (the cone map,
//! [`cone_step`]), a max-mip block (the pyramid, [`MaxMipWalk`]) — and where
//! none certifies empty space solves the bilinear patch exactly as `maxmip`
//! does ([`maxmip_patch_solve`]). Selected as `Method::MaxMip` with
//! [`super::Certificates::All`] (`mapview --method combined`). Derivation:
//! `docs/design.md` §13; measurements: `docs/combined.md`. CPU only: no
//! WGSL twin yet (the names below say what the twin's would be).
//!
//! The traversal (every loop capped; `capped` reports a cap):
//!
//! 1. §6's entry rule on `f(0)` (one height fetch).
//! 2. **Entry step** at `α = 0`: the cone step from `P(0)` (its apex is the
//!    surface below the entry, whose `f(0)` is already fetched: one cone
//!    fetch) and the forward zone step (one dilation fetch); the longer wins.
//! 3. **The max-mip walk** from there, on the level whose blocks are about as
//!    wide as the entry step was long horizontally ([`combined_level`]; the
//!    top level without a step), with `maxmip`'s descend / advance / ascend
//!    rules and three savings that change no decision of maxmip's rule:
//!    * a block the ray leaves at or below height 0 is met (every bound is
//!      a stored height, ≥ 0): descend without reading it;
//!    * a block whose closure holds a surface point the ray has evaluated
//!      ([`KnownHeight`]: the entry's, or the last patch exit's) and that the
//!      ray leaves at or below that point's height is met: descend unread;
//!    * at level 0 the patch is solved without reading its bound first (the
//!      read would cost the fetch it could save).
//! 4. At a level-0 cell whose patch has no root on the ray's segment, the
//!    patch test has evaluated `f` at the cell exit from the four corners
//!    already: a cone step from that point costs one cone fetch and no
//!    height fetch, and is taken when even the widest cone could pass the
//!    next cell ([`combined_cone_may_pay`]). When it makes progress the walk
//!    is moved there (on [`combined_level`] of the cone step).
//!
//! Maps: the pyramid is required (without it: a capped miss, which the
//! callers refuse first, `Method::needs`); the dilation map and the cone map
//! are used when present (2 and 4 drop out without them). The result is the
//! first intersection with the bilinear surface up to f32, as `maxmip`'s:
//! every step taken is certified empty with the certificates' own ε margins,
//! every descent is safe, and the only place a hit is found is the exact
//! patch solve.

use super::maxmip::{maxmip_patch_solve, MaxMipBlock, MaxMipWalk};
use super::zones::{log_skip, union_step, zone_ray};
use super::{cone_step, horizontal_rate, MarchParams, MarchResult, Probe, MAX_MAXMIP_STEPS};
use crate::{PrismRay, Surface};

/// The walk level for a certified step of `len` prism units along a ray
/// leaving boxes at horizontal rate `rate` (`max(|d_s|, |d_t|)`) on a
/// `W × H` map: `floor(log2(len·rate·max(W, H)))`, the level whose blocks
/// are at most as wide (in texels) as the step was long, 0 below one texel,
/// at most `top`. Twin of `sz_combined_level`.
#[inline]
pub fn combined_level(len: f32, rate: f32, size: f32, top: u32) -> u32 {
    let texels = len * rate * size;
    if !(texels >= 2.0) {
        return 0;
    }
    (texels.log2().floor() as u32).min(top)
}

/// The cone step from the end point of a patch test that found no root in
/// cell `(i, j)` (`f_end > 0` at the clamped patch coordinates `u, v`): the
/// cone ratio of the texel whose nearest-lookup footprint holds the point
/// `(i + u, j + v)` (texel `i + [u ≥ ½]`, `j + [v ≥ ½]`: one cone fetch).
/// Twin of `sz_combined_patch_cone`.
pub fn combined_patch_cone(
    probe: &mut Probe,
    cone: &crate::ConeMap,
    cell: [i32; 2],
    u: f32,
    v: f32,
    f_end: f32,
) -> f32 {
    let s = probe.surface;
    let ti = i64::from(cell[0]) + i64::from(u >= 0.5);
    let tj = i64::from(cell[1]) + i64::from(v >= 0.5);
    let idx = s.border.resolve(tj, s.height) * s.width + s.border.resolve(ti, s.width);
    probe.zone_fetches += 1;
    cone_step(cone.ratio(idx), f_end, probe.ray.dir)
}

/// `combined` (module docs). `params` are unused: the traversal is exact up
/// to f32 and has no sampling rate. Twin of `sz_march_combined`.
pub fn march_combined(surface: &Surface, ray: &PrismRay, params: &MarchParams) -> MarchResult {
    let mut probe = Probe::new(surface, ray);
    march_combined_probe(&mut probe, params)
}

/// [`march_combined`] that also returns every certified step that made
/// progress (zone and cone steps, `kind` 0: `[from, to]` above the surface),
/// in order, for the safety tests.
pub fn march_combined_logged(
    surface: &Surface,
    ray: &PrismRay,
    params: &MarchParams,
) -> (MarchResult, Vec<super::SkipRecord>) {
    let mut probe = Probe::new(surface, ray);
    probe.skip_log = Some(Vec::new());
    let r = march_combined_probe(&mut probe, params);
    (r, probe.skip_log.take().unwrap_or_default())
}

fn march_combined_probe(probe: &mut Probe, params: &MarchParams) -> MarchResult {
    let surface = probe.surface;
    let ray = probe.ray;
    let Some(mm) = surface.maxmip.as_ref() else {
        probe.capped = true;
        return probe.miss();
    };
    // 1. The entry rule.
    probe.iterations += 1;
    let f0 = probe.f(0.0);
    if !(f0 >= 0.0) {
        return probe.miss();
    }
    if f0 == 0.0 {
        return probe.hit(0.0);
    }
    let end = ray.alpha_exit;
    let rate = horizontal_rate(ray.dir);
    let size = surface.width.max(surface.height) as f32;
    let top = mm.top() as u32;
    // 2. The entry step: the longer of the cone's and the zone's.
    let zr = zone_ray(surface, ray, params);
    let mut a = 0.0f32;
    let mut last = 0.0f32;
    let mut best = 0.0f32;
    if let Some(cone) = surface.cone.as_ref() {
        let ratio = probe.cone_ratio(cone, ray.at(0.0));
        best = cone_step(ratio, f0, ray.dir);
    }
    if let Some(dil) = surface.dilation.as_ref() {
        // 3. The entry's zone step (one dilation fetch). One, not a chain:
        // the walk with its free descents is cheaper than the next box
        // (docs/combined.md measures both).
        probe.iterations += 1;
        best = best.max(union_step(probe, &zr, dil, ray.at(0.0), 0));
    }
    if best > 0.0 {
        log_skip(probe, 0.0, best, 0);
        if best >= end {
            return probe.miss();
        }
        a = best;
        last = best;
    }
    // 4. The walk, on the level of the last certified step (the top level
    // when none was taken).
    let mut walk = MaxMipWalk::new(surface, ray, top);
    // A surface point the ray has evaluated (its cell, its patch coordinates
    // and its height): every block whose closure holds it is bounded above
    // by at least that height (design §13, "known heights").
    let mut known = if a > 0.0 {
        walk.relocate(a, combined_level(last, rate, size, top));
        None
    } else {
        let x = walk.e;
        Some(KnownHeight::at(x, walk.cell, ray.entry[2] - f0))
    };
    for _ in 0..MAX_MAXMIP_STEPS {
        probe.iterations += 1;
        let b = walk.block();
        if walk.k > 0 {
            // 4a. A block the ray leaves at or below height 0 is met for
            // sure (every bound is a stored height, ≥ 0): descend unread.
            let z_lo = ray.at(walk.a)[2].min(ray.at(b.a_exit)[2]);
            let below_known = known.is_some_and(|kh| kh.in_block(&b) && z_lo <= kh.height);
            if z_lo <= 0.0 || below_known {
                walk.k -= 1;
                continue;
            }
            let bound = walk.bound(probe, mm);
            if walk.may_meet(ray, &b, bound) {
                walk.k -= 1;
                continue;
            }
        } else {
            // 4b. Level 0: the patch itself, unread (reading the cell's
            // bound first would cost the fetch it could save).
            let ps = maxmip_patch_solve(probe, walk.cell[0], walk.cell[1], walk.a, b.a_exit);
            if ps.alpha >= 0.0 {
                return probe.hit(ps.alpha);
            }
            // The exit point lies on the cell's edge on every axis the ray
            // leaves it by (snapped there: `u_end` may round short of it).
            let mut uv = [ps.u_end, ps.v_end];
            for ax in 0..2 {
                if b.exits[ax] <= b.a_exit && walk.d[ax] != 0.0 {
                    uv[ax] = if walk.d[ax] > 0.0 { 1.0 } else { 0.0 };
                }
            }
            known = Some(KnownHeight {
                cell: walk.cell,
                uv,
                height: ray.at(b.a_exit)[2] - ps.f_end,
            });
            // 5. A cone step from the cell exit, on the patch test's own f,
            // when even the widest cone (ratio 1) could pass the next cell.
            if let Some(cone) = surface.cone.as_ref() {
                if b.a_exit < end && combined_cone_may_pay(&walk, &b, ps.f_end, ray.dir) {
                    let step =
                        combined_patch_cone(probe, cone, walk.cell, ps.u_end, ps.v_end, ps.f_end);
                    let next = b.a_exit + step;
                    if next > b.a_exit {
                        log_skip(probe, b.a_exit, next, 0);
                        if next >= end {
                            return probe.miss();
                        }
                        walk.relocate(next, combined_level(step, rate, size, top));
                        known = None;
                        continue;
                    }
                }
            }
        }
        if b.a_exit >= walk.alpha_x || !walk.advance(&b) {
            return probe.miss();
        }
    }
    probe.capped = true;
    probe.miss()
}

/// A point of the surface whose height the traversal has evaluated: in
/// cell `cell` at patch coordinates `uv ∈ [0, 1]²`, height `height` (the f32
/// bilinear there). A block whose closure holds the point has a bound of at
/// least about `height` (the bound is the largest corner of every patch in
/// the block, `M` is continuous), so a block the ray leaves at or below
/// `height` is met and the walk descends without reading it — which is what
/// reading it would decide (up to the f32 rounding of `height`; descending
/// is safe either way, it never skips anything). Twin of `SzKnownHeight`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KnownHeight {
    /// The cell (patch) holding the point.
    pub cell: [i32; 2],
    /// Patch coordinates of the point in the cell, in `[0, 1]`.
    pub uv: [f32; 2],
    /// The surface height there.
    pub height: f32,
}

impl KnownHeight {
    /// The point at texel coordinates `x` in cell `cell` (coordinates
    /// clamped into the cell), of height `height`.
    pub fn at(x: [f32; 2], cell: [i32; 2], height: f32) -> Self {
        KnownHeight {
            cell,
            uv: [
                (x[0] - cell[0] as f32).clamp(0.0, 1.0),
                (x[1] - cell[1] as f32).clamp(0.0, 1.0),
            ],
            height,
        }
    }

    /// Whether the closure of block `b` holds the point: on each axis the
    /// cell is inside `[lo, hi]`, or the point lies on the block's edge
    /// from the neighbouring cell (`u = 1` left of it, `u = 0` right of
    /// it). Integer comparisons, no rounding.
    pub fn in_block(&self, b: &MaxMipBlock) -> bool {
        (0..2).all(|ax| {
            let c = self.cell[ax];
            let u = self.uv[ax];
            (c >= b.lo[ax] || (c == b.lo[ax] - 1 && u == 1.0))
                && (c <= b.hi[ax] || (c == b.hi[ax] + 1 && u == 0.0))
        })
    }
}

/// Whether a cone step from the exit of the level-0 block `b` (where
/// `f = f_end`) can pass the exit of the next cell at all: the widest cone
/// the map stores has ratio 1 (`C_MAX`, design §10), whose step
/// `(f − ε) − ε)/(r − d_z)` bounds every cone step from there; when that
/// does not reach past the next cell (whose exit is at most
/// `1/max(|d_x|, |d_y|)` beyond, `d` in texels per unit α), the cone read
/// cannot save a patch test and is not made. Twin of `sz_combined_cone_may_pay`.
pub fn combined_cone_may_pay(
    walk: &MaxMipWalk,
    b: &MaxMipBlock,
    f_end: f32,
    dir: [f32; 3],
) -> bool {
    let widest = cone_step(1.0, f_end, dir);
    let cross = walk.d[0].abs().max(walk.d[1].abs());
    // The next cell's exit lies within 1/cross of this one's.
    !(cross > 0.0) || widest * cross > 1.0 || b.a_exit + widest >= walk.alpha_x
}
