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

/// First `α ∈ [a0, a1]` with `f ≤ 0` on the patch of cell `(i, j)`, or −1
/// (one height fetch: the four corners). With `B = h10 − h00`, `C = h01 −
/// h00`, `D = h11 − h10 − h01 + h00` and `τ = α − a0`, `f(τ) = c0 + c1·τ +
/// c2·τ²`, `c1 = dz − (B·du + C·dv + D·(u0·dv + v0·du))`, `c2 = −D·du·dv`;
/// roots from the cancellation-free pair `q = −(c1 + sign(c1)·√disc)/2`,
/// `q/c2`, `c0/q`; the roots, the vertex and the cell exit are checked in
/// increasing order by evaluating `f` itself, and a first non-positive point
/// that is not a root is bracketed and bisected. Twin of `sz_maxmip_patch_hit`.
pub fn maxmip_patch_hit(probe: &mut Probe, i: i32, j: i32, a0: f32, a1: f32) -> f32 {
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
    let c0 = maxmip_patch_f(h, u0, v0, z0, d, 0.0);
    if c0 <= 0.0 {
        return a0;
    }
    let len = a1 - a0;
    if !(len > 0.0) {
        return -1.0;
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
    for m in 0..=n {
        let (tau, root) = if m < n { (ct[m], cr[m]) } else { (len, false) };
        if maxmip_patch_f(h, u0, v0, z0, d, tau) <= 0.0 {
            if root {
                return a0 + tau;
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
            return if hi == len { a1 } else { a0 + hi };
        }
        lo = tau;
    }
    -1.0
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
    let wrap = surface.border == Border::Wrap;
    let (nx, ny) = (surface.width as i32, surface.height as i32);
    let (w, h) = (surface.width as f32, surface.height as f32);
    let xe = ray.entry[0] * w - 0.5;
    let ye = ray.entry[1] * h - 0.5;
    let (dx, dy) = (ray.dir[0] * w, ray.dir[1] * h);
    let alpha_x = ray.alpha_exit;
    let top = mm.top() as u32;
    let mut ci = maxmip_cell_of(xe, dx, nx, wrap);
    let mut cj = maxmip_cell_of(ye, dy, ny, wrap);
    let mut k = top;
    let mut a = 0.0f32;
    // The level-`k` block of a cell, as its first cell: period + canonical block.
    let block = |c: i32, k: u32, n: i32| {
        let p = maxmip_period(c, n, wrap);
        p + maxmip_block_lo(c - p, k, wrap)
    };
    for _ in 0..MAX_MAXMIP_STEPS {
        probe.iterations += 1;
        let (px, py) = (maxmip_period(ci, nx, wrap), maxmip_period(cj, ny, wrap));
        let (xlo, xhi) = (
            px + maxmip_block_lo(ci - px, k, wrap),
            px + maxmip_block_hi(ci - px, k, nx, wrap),
        );
        let (ylo, yhi) = (
            py + maxmip_block_lo(cj - py, k, wrap),
            py + maxmip_block_hi(cj - py, k, ny, wrap),
        );
        let ax = maxmip_exit(xe, dx, xlo as f32, (xhi + 1) as f32);
        let ay = maxmip_exit(ye, dy, ylo as f32, (yhi + 1) as f32);
        let a_exit = ax.min(ay).min(alpha_x).max(a);
        let bound = maxmip_read(&mut probe, mm, k, ci - px, cj - py);
        let z_lo = ray.at(a)[2].min(ray.at(a_exit)[2]);
        if z_lo <= bound + MAXMIP_EPS {
            if k > 0 {
                k -= 1;
                continue;
            }
            let hit = maxmip_patch_hit(&mut probe, ci, cj, a, a_exit);
            if hit >= 0.0 {
                return probe.hit(hit);
            }
        }
        if a_exit >= alpha_x {
            return probe.miss();
        }
        let (oi, oj) = (ci, cj);
        a = a_exit;
        // Step into the neighbour on each crossed axis; the other axis keeps
        // its cell, moved to where the ray is but never backwards.
        if ax <= a_exit {
            ci = if dx > 0.0 { xhi + 1 } else { xlo - 1 };
        } else if dx != 0.0 {
            let c = maxmip_cell_of(xe + a * dx, dx, nx, wrap).clamp(xlo, xhi);
            ci = if dx > 0.0 { c.max(ci) } else { c.min(ci) };
        }
        if ay <= a_exit {
            cj = if dy > 0.0 { yhi + 1 } else { ylo - 1 };
        } else if dy != 0.0 {
            let c = maxmip_cell_of(ye + a * dy, dy, ny, wrap).clamp(ylo, yhi);
            cj = if dy > 0.0 { c.max(cj) } else { c.min(cj) };
        }
        if !wrap && (ci < -1 || ci > nx - 1 || cj < -1 || cj > ny - 1) {
            return probe.miss();
        }
        // Ascend while the new cell's parent is not the old cell's.
        while k < top
            && (block(ci, k + 1, nx) != block(oi, k + 1, nx)
                || block(cj, k + 1, ny) != block(oj, k + 1, ny))
        {
            k += 1;
        }
    }
    probe.capped = true;
    probe.miss()
}
