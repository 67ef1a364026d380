//! `combined`: one exact traversal that takes, at every point of the ray,
//! the largest step a certificate it can read there allows — a safety-zone
//! box (the dilation map's four δ, [`union_step`]), a cone (the cone map,
//! [`cone_step`]), a max-mip block (the pyramid, [`MaxMipWalk`]) — and where
//! none certifies empty space solves the bilinear patch exactly as `maxmip`
//! does ([`maxmip_patch_solve`]). Selected as `Method::MaxMip` with
//! [`super::Certificates::All`] (`mapview --method combined`). Derivation:
//! `docs/design.md` §13; measurements: `docs/combined.md`. WGSL twin:
//! `sz_march_combined` in `shaders/march_maxmip.wgsl` (define
//! `CERTIFICATES_ALL`).
//!
//! The traversal (every loop capped; `capped` reports a cap):
//!
//! 1. §6's entry rule on `f(0)` (one height fetch).
//! 2. **Entry step** at `α = 0`, one read: the cone step from `P(0)` (its
//!    apex is the surface below the entry, whose `f(0)` is already fetched:
//!    one cone fetch) for rays steeper than [`COMBINED_CONE_SLOPE`] or
//!    without a dilation map, else the forward zone step (one dilation
//!    fetch). Measured, reading both, a second zone step, and cone steps
//!    from patch exits all cost more fetches than they saved
//!    (`docs/combined.md`).
//! 3. **The max-mip walk** from there, on the level whose blocks are about as
//!    wide as the entry step was long horizontally ([`combined_level`]; the
//!    top level without a step), with `maxmip`'s descend / advance / ascend
//!    rules, and descents taken without reading the block (descending is
//!    always safe: it never passes anything):
//!    * a block the ray leaves at or below height 0 is met (every bound is
//!      a stored height, ≥ 0): descend without reading it;
//!    * a block whose closure holds a surface point the ray has evaluated
//!      ([`KnownHeight`]: the entry's, or the largest corner on the edge the
//!      ray left the last solved patch by) and that the
//!      ray leaves at or below that point's height is met: descend unread;
//!    * level 1 is always descended unread, and at level 0 the patch is
//!      solved without reading its bound (a level-0 read would cost the
//!      fetch it could save; a level-1 read passes about half the time and
//!      saves about as many patch tests as it costs, `docs/combined.md`).
//!
//! Maps: the pyramid is required (without it: a capped miss, which the
//! callers refuse first, `Method::needs`); the dilation map and the cone map
//! are used when present (for the entry step). The result is the
//! first intersection with the bilinear surface up to f32, as `maxmip`'s:
//! every step taken is certified empty with the certificates' own ε margins,
//! every descent is safe, and the only place a hit is found is the exact
//! patch solve.

use super::maxmip::{maxmip_patch_solve, MaxMipBlock, MaxMipWalk};
use super::zones::{log_skip, union_step, zone_ray};
use super::{cone_step, horizontal_rate, MarchParams, MarchResult, Probe, MAX_MAXMIP_STEPS};
use crate::{PrismRay, Surface};

/// The entry step reads the cone map instead of the dilation map when the
/// ray is steeper than this in prism units (`max(|d_s|, |d_t|) < 0.03·(−d_z)`;
/// at depth 0.05 a world angle below about 31° from the normal): measured
/// on the four shipped maps, the cone's step is then the longer one per
/// fetch, the zone box's on flatter rays (docs/combined.md). A heuristic:
/// either choice is exact.
pub const COMBINED_CONE_SLOPE: f32 = 0.03;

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
    // floor(log2) from the exponent bits (texels ≥ 2 is normal or +∞):
    // exact, where `log2` rounds up just below a power of two and GPUs'
    // `log2` is not exactly rounded — the WGSL twin does the same.
    ((texels.to_bits() >> 23) - 127).min(top)
}

/// `combined` (module docs). `params` are unused: the traversal is exact up
/// to f32 and has no sampling rate. Twin of `sz_march_combined`.
pub fn march_combined(surface: &Surface, ray: &PrismRay, params: &MarchParams) -> MarchResult {
    let mut probe = Probe::new(surface, ray);
    march_combined_probe(&mut probe, params)
}

/// [`march_combined`] that also returns every certified step that made
/// progress (the entry's zone or cone step, `kind` 0: `[from, to]` above the surface),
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
    // 2. The entry step: the zone's, or the cone's without a dilation map.
    let zr = zone_ray(surface, ray, params);
    let mut a = 0.0f32;
    let mut last = 0.0f32;
    let mut best = 0.0f32;
    // One read, not both: a cone read beside the zone step never paid for
    // itself (docs/combined.md). The cone where there is no dilation map or
    // the ray is steep, the zone box otherwise.
    let use_cone = surface.cone.is_some()
        && (surface.dilation.is_none() || rate < COMBINED_CONE_SLOPE * (-ray.dir[2]));
    if let (Some(cone), true) = (surface.cone.as_ref(), use_cone) {
        let ratio = probe.cone_ratio(cone, ray.at(0.0));
        best = cone_step(ratio, f0, ray.dir);
    }
    if let (Some(dil), false) = (surface.dilation.as_ref(), use_cone) {
        // One zone step, not a chain: the walk with its free descents is
        // cheaper than the next box (docs/combined.md measures both).
        probe.iterations += 1;
        best = union_step(probe, &zr, dil, ray.at(0.0), 0);
    }
    if best > 0.0 {
        log_skip(probe, 0.0, best, 0);
        if best >= end {
            return probe.miss();
        }
        a = best;
        last = best;
    }
    // 3. The walk, on the level of the last certified step (the top level
    // when none was taken).
    let mut walk = MaxMipWalk::new(surface, ray, top);
    // A surface point the ray has evaluated (its cell, its patch coordinates
    // and its height): every block whose closure holds it is bounded above
    // by at least that height (design §13, "known heights").
    let mut known = Some(KnownHeight::at(walk.e, walk.cell, ray.entry[2] - f0));
    if a > 0.0 {
        walk.relocate(a, combined_level(last, rate, size, top));
    }
    for _ in 0..MAX_MAXMIP_STEPS {
        probe.iterations += 1;
        let b = walk.block();
        if walk.k > 0 {
            // 4. Descents without a read: a block the ray leaves at or
            // below height 0 (every bound is a stored height, ≥ 0) or below
            // a known height in its closure is met for sure; level 1 is
            // descended unread as a rule (its read saves about what it
            // costs, docs/combined.md).
            let z_lo = ray.at(walk.a)[2].min(ray.at(b.a_exit)[2]);
            let below_known = known.is_some_and(|kh| kh.in_block(&b) && z_lo <= kh.height);
            if z_lo <= 0.0 || below_known || walk.k == 1 {
                walk.k -= 1;
                continue;
            }
            let bound = walk.bound(probe, mm);
            if walk.may_meet(ray, &b, bound) {
                walk.k -= 1;
                continue;
            }
        } else {
            // Level 0: the patch itself, unread (reading the cell's
            // bound first would cost the fetch it could save).
            let ps = maxmip_patch_solve(probe, walk.cell[0], walk.cell[1], walk.a, b.a_exit);
            if ps.alpha >= 0.0 {
                return probe.hit(ps.alpha);
            }
            // The largest stored corner on the edge(s) the ray leaves the
            // cell by: a corner of the next cell's patch too, so a lower
            // bound of every block holding that cell (design §13, 4.).
            known = Some(
                KnownHeight::exit_corner(&walk, &b, ps.corners).unwrap_or(KnownHeight {
                    cell: walk.cell,
                    uv: [ps.u_end, ps.v_end],
                    height: ray.at(b.a_exit)[2] - ps.f_end,
                }),
            );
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

    /// The largest stored corner of `corners` (`[h00, h10, h01, h11]` of
    /// the walk's current cell) on the edges the ray leaves the cell by at
    /// the exit of block `b` (level 0): on one edge its larger end, at a
    /// corner crossing the corner. `None` when no axis is crossed (the ray
    /// leaves the prism inside the cell).
    pub fn exit_corner(walk: &MaxMipWalk, b: &MaxMipBlock, corners: [f32; 4]) -> Option<Self> {
        let mut best: Option<KnownHeight> = None;
        // Corner (a, c) of the cell, a, c ∈ {0, 1}: index a + 2c.
        let side = |ax: usize| -> Option<u8> {
            (b.exits[ax] <= b.a_exit && walk.d[ax] != 0.0).then_some(u8::from(walk.d[ax] > 0.0))
        };
        let (sx, sy) = (side(0), side(1));
        for a in 0..2u8 {
            for c in 0..2u8 {
                let on_x = sx.is_some_and(|v| v == a);
                let on_y = sy.is_some_and(|v| v == c);
                // On every crossed edge.
                if !((sx.is_none() || on_x) && (sy.is_none() || on_y))
                    || (sx.is_none() && sy.is_none())
                {
                    continue;
                }
                let h = corners[usize::from(a + 2 * c)];
                if best.is_none_or(|k| h > k.height) {
                    best = Some(KnownHeight {
                        cell: walk.cell,
                        uv: [f32::from(a), f32::from(c)],
                        height: h,
                    });
                }
            }
        }
        best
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
