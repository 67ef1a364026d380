//! `maxmip`: maximum mipmaps / quadtree displacement mapping (Tevs, Ihrke &
//! Seidel 2008; Drobot 2009) — a hierarchical walk over the bundle's maximum
//! pyramid ([`crate::MaxMip`]) down to the exact bilinear patch, in f32
//! (`docs/design.md`, "Maximum mipmaps"). WGSL twin: `shaders/march_maxmip.wgsl`.
//!
//! Texel coordinates `x = s·W − 0.5`, `y = t·H − 0.5`; cell (patch) `i ∈
//! [−1, W − 1]` spans `x ∈ [i, i + 1]` (likewise `j`). A level-`k` block is
//! a run of cells ([`maxmip_block_lo`], [`maxmip_block_hi`]) whose bound is
//! level-`k` texel `resolve(i) >> k` ([`maxmip_texel_index`]).
//!
//! The walk, from the top level at `α = 0`: the ray is tested against the
//! current block's box `[cells] × [0, max]` over the block's `α`-range
//! `[α, α_exit]` (the ray's `z` is linear there, so its lowest point is at an
//! end). If the lowest point is at or below `max + MAXMIP_EPS` the walk
//! descends (at level 0 it solves the patch, [`maxmip_patch_hit`]); otherwise
//! it advances to `α_exit`, steps into the neighbouring cell, and ascends
//! while the new cell's parent block differs from the old one's (it left the
//! parent: the standard "ascend after crossing a parent boundary" rule).
//!
//! Counting: one pyramid texel read is one **zone fetch**; one patch test
//! reads the four corner texels of a cell at once (one gathered read, like a
//! bilinear sample) and is one **height fetch**; the entry test `f(0)` is one
//! more. `iterations` counts walk steps and bisection steps.

use super::{MarchParams, MarchResult, Probe, FAR};
use crate::{Border, PrismRay, Surface};

/// Most walk steps (pyramid reads) one ray may take. A ray crosses at most
/// `W + H + 2` cells and climbs and descends at most `top` levels per
/// crossing; measured rays take 10–60.
pub const MAX_MAXMIP_STEPS: u32 = 65_536;
/// Most bisection steps when a patch's crossing must be bracketed (f32 has 24
/// bits; a bracket that stops shrinking ends the loop earlier).
pub const MAXMIP_BISECT: u32 = 40;
/// A block is skipped only when the ray clears its maximum by more than this
/// (2⁻²⁰, 8 ulps of 1): the ray's `z` at the block ends is rounded (≤ 1.5 ulp
/// each, and the patch test computes it in a different order, ≤ 1.5 ulp
/// more) and the f32 bilinear of the corners can exceed the largest corner by
/// 1 ulp; with the patch's `u, v` clamped to the cell the patch never exceeds
/// its bound by more. Derivation in `docs/design.md`. Costs work, never accuracy.
pub const MAXMIP_EPS: f32 = 1.0 / 1_048_576.0;

/// First cell of the level-`k` block holding cell `i` on an axis of `n`
/// texels: the cell itself at level 0; under wrap cell −1 is a block of its
/// own at every level (its bound is the seam texel's chain), under clamp it
/// joins block 0 (its corners are column 0's). Twin of `sz_maxmip_block_lo`.
#[inline]
pub fn maxmip_block_lo(i: i32, k: u32, wrap: bool) -> i32 {
    if k == 0 {
        return i;
    }
    if i < 0 {
        return -1;
    }
    let lo = (i >> k) << k;
    if lo == 0 && !wrap {
        return -1;
    }
    lo
}

/// Last cell of the level-`k` block holding cell `i` (see [`maxmip_block_lo`]).
/// Twin of `sz_maxmip_block_hi`.
#[inline]
pub fn maxmip_block_hi(i: i32, k: u32, n: i32, wrap: bool) -> i32 {
    if k == 0 {
        return i;
    }
    if i < 0 && wrap {
        return -1;
    }
    let a = i.max(0) >> k;
    ((a + 1) << k).min(n) - 1
}

/// Level-`k` texel column bounding cell `i`: `resolve(i) >> k` (cell −1 is
/// the seam `n − 1` under wrap, column 0 under clamp). Twin of
/// `sz_maxmip_texel_index`.
#[inline]
pub fn maxmip_texel_index(i: i32, k: u32, n: i32, wrap: bool) -> i32 {
    let r = if i < 0 {
        if wrap {
            n - 1
        } else {
            0
        }
    } else {
        i
    };
    r >> k
}

/// The cell `[c, c + 1]` that a ray at coordinate `x` moving with rate `d`
/// occupies (on a boundary: the one it moves into): under clamp within
/// `[−1, n − 1]` (the prism's cells); under wrap unbounded — a mesh segment's
/// texture coordinates may lie in any period — within `±2²⁴` (where f32
/// coordinates stop resolving cells). Twin of `sz_maxmip_cell_of`.
#[inline]
pub fn maxmip_cell_of(x: f32, d: f32, n: i32, wrap: bool) -> i32 {
    let c = if d < 0.0 { x.ceil() - 1.0 } else { x.floor() };
    // `as` saturates (NaN → 0); the clamp keeps the cell in the grid.
    if wrap {
        c.clamp(-16_777_216.0, 16_777_216.0) as i32
    } else {
        (c.max(-1.0).min((n - 1) as f32)) as i32
    }
}

/// Under wrap the first cell `m·n` of the period holding cell `i` (`i = m·n + c`,
/// `0 ≤ c < n`: the surface repeats every `n` cells, cell −1 being cell
/// `n − 1` of period −1); under clamp 0 (cells stay in `[−1, n − 1]`). The
/// walk reads blocks and bounds at the canonical cell `c` and places them at
/// `m·n + …`; the patch test takes the cell as it is (its corners resolve by
/// the border mode). Twin of `sz_maxmip_period`.
#[inline]
pub fn maxmip_period(i: i32, n: i32, wrap: bool) -> i32 {
    if wrap {
        i.div_euclid(n) * n
    } else {
        0
    }
}

/// `α` at which `e + α·d` leaves `[lo, hi]` ([`FAR`] when `d = 0`). Twin of
/// `sz_maxmip_exit`.
#[inline]
pub fn maxmip_exit(e: f32, d: f32, lo: f32, hi: f32) -> f32 {
    if d > 0.0 {
        (hi - e) / d
    } else if d < 0.0 {
        (lo - e) / d
    } else {
        FAR
    }
}

/// One pyramid read: level `k`'s bound of cell `(i, j)` (one zone fetch).
/// Twin of `sz_maxmip_read` (which calls the host hook `sz_maxmip_texel`).
#[inline]
pub fn maxmip_read(probe: &mut Probe, mm: &crate::MaxMip, k: u32, i: i32, j: i32) -> f32 {
    let s = probe.surface;
    let wrap = s.border == Border::Wrap;
    let a = maxmip_texel_index(i, k, s.width as i32, wrap);
    let b = maxmip_texel_index(j, k, s.height as i32, wrap);
    probe.zone_fetches += 1;
    mm.get(k as usize, a as usize, b as usize)
}

/// `f` on one patch at `τ` from the cell entry: `z0 + τ·dz` minus the bilinear
/// of the corners `h = [h00, h10, h01, h11]` at `u, v` clamped to the cell (so
/// it never exceeds the pyramid's bound). Twin of `sz_maxmip_patch_f`.
#[inline]
pub fn maxmip_patch_f(h: [f32; 4], u0: f32, v0: f32, z0: f32, d: [f32; 3], tau: f32) -> f32 {
    let u = (u0 + tau * d[0]).clamp(0.0, 1.0);
    let v = (v0 + tau * d[1]).clamp(0.0, 1.0);
    let top = crate::surface::lerp(h[0], h[1], u);
    let bottom = crate::surface::lerp(h[2], h[3], u);
    z0 + tau * d[2] - crate::surface::lerp(top, bottom, v)
}

/// What [`maxmip_patch_solve`] finds on one patch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PatchSolve {
    /// First `α ∈ [a0, a1]` with `f ≤ 0`, or −1 when there is none.
    pub alpha: f32,
    /// When there is none (`alpha < 0`): `f` at the end `a1` as the patch
    /// test evaluated it ([`maxmip_patch_f`] at `τ = a1 − a0`; at `τ = 0`
    /// when the segment is empty), `> 0`; `u_end`, `v_end` the clamped patch
    /// coordinates of that point. The combined traversal takes the known
    /// height of the exit from these and `corners` without another fetch
    /// (`docs/design.md` §13).
    pub f_end: f32,
    /// `u ∈ [0, 1]` of the end point in the cell.
    pub u_end: f32,
    /// `v ∈ [0, 1]` of the end point in the cell.
    pub v_end: f32,
    /// The patch's stored corners `[h00, h10, h01, h11]` (the one fetch).
    pub corners: [f32; 4],
}

/// First `α ∈ [a0, a1]` with `f ≤ 0` on the patch of cell `(i, j)`, or −1
/// (one height fetch: the four corners): [`maxmip_patch_solve`]'s `alpha`.
/// Twin of `sz_maxmip_patch_hit`.
pub fn maxmip_patch_hit(probe: &mut Probe, i: i32, j: i32, a0: f32, a1: f32) -> f32 {
    maxmip_patch_solve(probe, i, j, a0, a1).alpha
}

/// The exact patch solve (one height fetch: the four corners). With `B = h10 − h00`, `C = h01 −
/// h00`, `D = h11 − h10 − h01 + h00` and `τ = α − a0`, `f(τ) = c0 + c1·τ +
/// c2·τ²`, `c1 = dz − (B·du + C·dv + D·(u0·dv + v0·du))`, `c2 = −D·du·dv`;
/// roots from the cancellation-free pair `q = −(c1 + sign(c1)·√disc)/2`,
/// `q/c2`, `c0/q`; the roots, the vertex and the cell exit are checked in
/// increasing order by evaluating `f` itself, and a first non-positive point
/// that is not a root is bracketed and bisected.
pub fn maxmip_patch_solve(probe: &mut Probe, i: i32, j: i32, a0: f32, a1: f32) -> PatchSolve {
    let s = probe.surface;
    let (i, j) = (i as i64, j as i64);
    let h = [
        s.texel(i, j),
        s.texel(i + 1, j),
        s.texel(i, j + 1),
        s.texel(i + 1, j + 1),
    ];
    probe.height_fetches += 1;
    let r = probe.ray;
    let (w, hh) = (s.width as f32, s.height as f32);
    let d = [r.dir[0] * w, r.dir[1] * hh, r.dir[2]];
    let u0 = (r.entry[0] * w - 0.5 + a0 * d[0]) - i as f32;
    let v0 = (r.entry[1] * hh - 0.5 + a0 * d[1]) - j as f32;
    let z0 = r.entry[2] + a0 * d[2];
    let found = |alpha: f32| PatchSolve {
        alpha,
        f_end: 0.0,
        u_end: 0.0,
        v_end: 0.0,
        corners: h,
    };
    let none = |tau: f32, f_end: f32| PatchSolve {
        alpha: -1.0,
        f_end,
        u_end: (u0 + tau * d[0]).clamp(0.0, 1.0),
        v_end: (v0 + tau * d[1]).clamp(0.0, 1.0),
        corners: h,
    };
    let c0 = maxmip_patch_f(h, u0, v0, z0, d, 0.0);
    if c0 <= 0.0 {
        return found(a0);
    }
    let len = a1 - a0;
    if !(len > 0.0) {
        return none(0.0, c0);
    }
    let b = h[1] - h[0];
    let c = h[2] - h[0];
    let dd = (h[3] - h[1]) - (h[2] - h[0]);
    let c1 = d[2] - (b * d[0] + c * d[1] + dd * (u0 * d[1] + v0 * d[0]));
    let c2 = -dd * d[0] * d[1];
    // Candidates τ in (0, len) and whether each is a root.
    let mut ct = [0.0f32; 3];
    let mut cr = [false; 3];
    let mut n = 0usize;
    let mut push = |tau: f32, root: bool, n: &mut usize| {
        if tau > 0.0 && tau < len {
            ct[*n] = tau;
            cr[*n] = root;
            *n += 1;
        }
    };
    if c2 == 0.0 {
        if c1 < 0.0 {
            push(-c0 / c1, true, &mut n);
        }
    } else {
        let disc = c1 * c1 - 4.0 * c2 * c0;
        if disc >= 0.0 {
            let sq = disc.sqrt();
            let q = -0.5 * (c1 + if c1 >= 0.0 { sq } else { -sq });
            if q != 0.0 {
                push(q / c2, true, &mut n);
                push(c0 / q, true, &mut n);
            }
        }
        push(-c1 / (2.0 * c2), false, &mut n);
    }
    // Insertion sort of at most three candidates.
    for a in 1..n {
        let mut k = a;
        while k > 0 && ct[k - 1] > ct[k] {
            ct.swap(k - 1, k);
            cr.swap(k - 1, k);
            k -= 1;
        }
    }
    let mut lo = 0.0f32;
    let mut f_end = c0;
    for m in 0..=n {
        let (tau, root) = if m < n { (ct[m], cr[m]) } else { (len, false) };
        let f_tau = maxmip_patch_f(h, u0, v0, z0, d, tau);
        if f_tau <= 0.0 {
            if root {
                return found(a0 + tau);
            }
            // Bisect (lo, tau]: f(lo) > 0 ≥ f(tau), f monotone between.
            let mut hi = tau;
            for _ in 0..MAXMIP_BISECT {
                let mid = (lo + hi) * 0.5;
                if !(mid > lo && mid < hi) {
                    break;
                }
                probe.iterations += 1;
                if maxmip_patch_f(h, u0, v0, z0, d, mid) <= 0.0 {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            return found(if hi == len { a1 } else { a0 + hi });
        }
        lo = tau;
        f_end = f_tau;
    }
    none(len, f_end)
}

/// The walk's per-ray constants and state (module docs): texel-space entry
/// `e = (x_E, y_E)` and rate `d = (d_s·W, d_t·H)`, the grid size, the top
/// level, and the current cell, level and `α` (`f > 0` on `[0, α)`).
/// [`march_maxmip`] and the combined traversal share it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MaxMipWalk {
    /// Whether the border wraps.
    pub wrap: bool,
    /// `[W, H]`.
    pub n: [i32; 2],
    /// `[x_E, y_E]`, texel coordinates of the entry.
    pub e: [f32; 2],
    /// `[d_s·W, d_t·H]`.
    pub d: [f32; 2],
    /// `α_X`.
    pub alpha_x: f32,
    /// The pyramid's top level.
    pub top: u32,
    /// The current cell `(i, j)`.
    pub cell: [i32; 2],
    /// The current level.
    pub k: u32,
    /// The current `α`.
    pub a: f32,
}

/// The current block of a [`MaxMipWalk`] and where the ray leaves it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MaxMipBlock {
    /// First cells of the block, `[x_lo, y_lo]`.
    pub lo: [i32; 2],
    /// Last cells of the block, `[x_hi, y_hi]`.
    pub hi: [i32; 2],
    /// `α` at which the ray leaves the block's column, `[α_x, α_y]`.
    pub exits: [f32; 2],
    /// `min(α_x, α_y, α_X)`, never below the walk's `α`.
    pub a_exit: f32,
}

impl MaxMipWalk {
    /// The walk of `ray` over `surface` (pyramid top level `top`) at `α = 0`,
    /// on the top level.
    pub fn new(surface: &Surface, ray: &PrismRay, top: u32) -> Self {
        let (w, h) = (surface.width as f32, surface.height as f32);
        let mut walk = MaxMipWalk {
            wrap: surface.border == Border::Wrap,
            n: [surface.width as i32, surface.height as i32],
            e: [ray.entry[0] * w - 0.5, ray.entry[1] * h - 0.5],
            d: [ray.dir[0] * w, ray.dir[1] * h],
            alpha_x: ray.alpha_exit,
            top,
            cell: [0, 0],
            k: top,
            a: 0.0,
        };
        walk.relocate(0.0, top);
        walk
    }

    /// Moves the walk to `α = a` on level `k` (clamped to the top): the cell
    /// the ray occupies there ([`maxmip_cell_of`]). The caller guarantees
    /// `f > 0` on `[0, a)`.
    pub fn relocate(&mut self, a: f32, k: u32) {
        self.a = a;
        self.k = k.min(self.top);
        for ax in 0..2 {
            let x = self.e[ax] + a * self.d[ax];
            self.cell[ax] = maxmip_cell_of(x, self.d[ax], self.n[ax], self.wrap);
        }
    }

    /// The level-`k` block of cell `c` on axis `ax`, as its first cell:
    /// period + canonical block.
    fn block_of(&self, c: i32, k: u32, ax: usize) -> i32 {
        let p = maxmip_period(c, self.n[ax], self.wrap);
        p + maxmip_block_lo(c - p, k, self.wrap)
    }

    /// The current block and its exit (walk step 1).
    pub fn block(&self) -> MaxMipBlock {
        let mut lo = [0i32; 2];
        let mut hi = [0i32; 2];
        let mut exits = [0.0f32; 2];
        for ax in 0..2 {
            let c = self.cell[ax];
            let p = maxmip_period(c, self.n[ax], self.wrap);
            lo[ax] = p + maxmip_block_lo(c - p, self.k, self.wrap);
            hi[ax] = p + maxmip_block_hi(c - p, self.k, self.n[ax], self.wrap);
            exits[ax] = maxmip_exit(self.e[ax], self.d[ax], lo[ax] as f32, (hi[ax] + 1) as f32);
        }
        let a_exit = exits[0].min(exits[1]).min(self.alpha_x).max(self.a);
        MaxMipBlock {
            lo,
            hi,
            exits,
            a_exit,
        }
    }

    /// The current block's bound (one pyramid read, one zone fetch).
    pub fn bound(&self, probe: &mut Probe, mm: &crate::MaxMip) -> f32 {
        let px = maxmip_period(self.cell[0], self.n[0], self.wrap);
        let py = maxmip_period(self.cell[1], self.n[1], self.wrap);
        maxmip_read(probe, mm, self.k, self.cell[0] - px, self.cell[1] - py)
    }

    /// Whether the ray may meet the box `block × [0, bound]` on `[α, α_e]`
    /// (walk step 2: its lowest point there is within `MAXMIP_EPS` of the bound).
    pub fn may_meet(&self, ray: &PrismRay, b: &MaxMipBlock, bound: f32) -> bool {
        let z_lo = ray.at(self.a)[2].min(ray.at(b.a_exit)[2]);
        z_lo <= bound + MAXMIP_EPS
    }

    /// Walk step 3 after `b` was passed: `α = α_e`, the neighbour cell on
    /// each crossed axis, ascend while the parent changed. `false` when the
    /// ray left the clamp domain (a miss).
    pub fn advance(&mut self, b: &MaxMipBlock) -> bool {
        let old = self.cell;
        self.a = b.a_exit;
        // Step into the neighbour on each crossed axis; the other axis keeps
        // its cell, moved to where the ray is but never backwards.
        for ax in 0..2 {
            let d = self.d[ax];
            if b.exits[ax] <= b.a_exit {
                self.cell[ax] = if d > 0.0 { b.hi[ax] + 1 } else { b.lo[ax] - 1 };
            } else if d != 0.0 {
                let c = maxmip_cell_of(self.e[ax] + self.a * d, d, self.n[ax], self.wrap)
                    .clamp(b.lo[ax], b.hi[ax]);
                let cur = self.cell[ax];
                self.cell[ax] = if d > 0.0 { c.max(cur) } else { c.min(cur) };
            }
        }
        if !self.wrap && (0..2).any(|ax| self.cell[ax] < -1 || self.cell[ax] > self.n[ax] - 1) {
            return false;
        }
        // Ascend while the new cell's parent is not the old cell's.
        while self.k < self.top
            && (0..2).any(|ax| {
                self.block_of(self.cell[ax], self.k + 1, ax)
                    != self.block_of(old[ax], self.k + 1, ax)
            })
        {
            self.k += 1;
        }
        true
    }
}

/// `maxmip`: the hierarchical walk of the module docs. `f(0) < 0` is a miss
/// (design §6's entry rule), `f(0) = 0` a hit at 0. A surface without a
/// pyramid (`surface.maxmip` is `None`) gives a capped miss: the callers
/// (CLI, renderer) refuse that case with an error first. `params` are unused
/// (the walk is exact up to f32; it has no sampling rate).
pub fn march_maxmip(surface: &Surface, ray: &PrismRay, _params: &MarchParams) -> MarchResult {
    let mut probe = Probe::new(surface, ray);
    let Some(mm) = surface.maxmip.as_ref() else {
        probe.capped = true;
        return probe.miss();
    };
    let f0 = probe.f(0.0);
    if !(f0 >= 0.0) {
        return probe.miss();
    }
    if f0 == 0.0 {
        return probe.hit(0.0);
    }
    let mut walk = MaxMipWalk::new(surface, ray, mm.top() as u32);
    for _ in 0..MAX_MAXMIP_STEPS {
        probe.iterations += 1;
        let b = walk.block();
        let bound = walk.bound(&mut probe, mm);
        if walk.may_meet(ray, &b, bound) {
            if walk.k > 0 {
                walk.k -= 1;
                continue;
            }
            let hit = maxmip_patch_hit(&mut probe, walk.cell[0], walk.cell[1], walk.a, b.a_exit);
            if hit >= 0.0 {
                return probe.hit(hit);
            }
        }
        if b.a_exit >= walk.alpha_x || !walk.advance(&b) {
            return probe.miss();
        }
    }
    probe.capped = true;
    probe.miss()
}
