#define_import_path safezone::march_maxmip
#import safezone::constants::{SZ_FAR, SZ_MAXMIP_BISECT, SZ_MAXMIP_EPS, SZ_MAX_MAXMIP_STEPS}
#import safezone::hooks::{sz_maxmip_texel, sz_maxmip_top}
#import safezone::march_common::{SzMarchParams, SzMarchResult, SzProbe, sz_f, sz_hit, sz_miss, sz_probe_new}
#import safezone::ray::{SzPrismRay, sz_ray_at}
#import safezone::surface::{SzSurface, sz_lerp, sz_texel}
#ifdef CERTIFICATES_ALL
#import safezone::constants::{SZ_COMBINED_CONE_SLOPE}
#import safezone::cone_step::{sz_cone_ratio, sz_cone_step}
#import safezone::march_common::{sz_horizontal_rate}
#import safezone::zone_step::{sz_union_step, sz_zone_ray}
#endif

// `maxmip`: maximum mipmaps / quadtree displacement mapping (Tevs, Ihrke &
// Seidel 2008; Drobot 2009): a hierarchical walk over the bundle's maximum
// pyramid down to the exact bilinear patch. Twin of
// crates/view/src/march/maxmip.rs (keep in sync; derivations there and in
// docs/design.md, "Maximum mipmaps"). Composed for maxmip only; with
// CERTIFICATES_ALL also `combined` (sz_march_combined, twin of
// crates/view/src/march/combined.rs, design §13), whose entry step reads the
// dilation map (DILATION) or the cone map (CONE_MAP) where the variant binds
// them (zone_step.wgsl, cone_step.wgsl). Pyramid texels
// come through the host's hooks (prism.wgsl):
//
//   fn sz_maxmip_texel(level: u32, i: i32, j: i32) -> f32   level-k texel (i, j)
//   fn sz_maxmip_top() -> u32                                index of the 1×1 level
//
// SZ_MAX_MAXMIP_STEPS, SZ_MAXMIP_BISECT and SZ_MAXMIP_EPS are
// march::MAX_MAXMIP_STEPS, MAXMIP_BISECT and MAXMIP_EPS, written into the
// composed source from the Rust values.

fn sz_maxmip_wrap() -> bool {
#ifdef BORDER_WRAP
    return true;
#else
    return false;
#endif
}

// First cell of the level-k block holding cell i; twin of maxmip_block_lo.
fn sz_maxmip_block_lo(i: i32, k: u32, wrap: bool) -> i32 {
    if k == 0u {
        return i;
    }
    if i < 0 {
        return -1;
    }
    let lo = (i >> k) << k;
    if lo == 0 && !wrap {
        return -1;
    }
    return lo;
}

// Last cell of the level-k block holding cell i; twin of maxmip_block_hi.
fn sz_maxmip_block_hi(i: i32, k: u32, n: i32, wrap: bool) -> i32 {
    if k == 0u {
        return i;
    }
    if i < 0 && wrap {
        return -1;
    }
    let a = max(i, 0) >> k;
    return min((a + 1) << k, n) - 1;
}

// Level-k texel index bounding cell i: resolve(i) >> k; twin of maxmip_texel_index.
fn sz_maxmip_texel_index(i: i32, k: u32, n: i32, wrap: bool) -> i32 {
    var r = i;
    if i < 0 {
        r = select(0, n - 1, wrap);
    }
    return r >> k;
}

// Cell of coordinate x moving with rate d: clamped to [-1, n - 1] under clamp,
// unbounded (within ±2^24) under wrap; twin of maxmip_cell_of.
fn sz_maxmip_cell_of(x: f32, d: f32, n: i32, wrap: bool) -> i32 {
    var c = floor(x);
    if d < 0.0 {
        c = ceil(x) - 1.0;
    }
    if wrap {
        return i32(clamp(c, -16777216.0, 16777216.0));
    }
    return i32(min(max(c, -1.0), f32(n - 1)));
}

// Under wrap the first cell m·n of the period holding cell i (i = m·n + c,
// 0 ≤ c < n); under clamp 0; twin of maxmip_period.
fn sz_maxmip_period(i: i32, n: i32, wrap: bool) -> i32 {
    if !wrap {
        return 0;
    }
    let q = i / n;
    return select(q, q - 1, i < 0 && q * n != i) * n;
}

// The level-k block of cell c as its first cell: period + canonical block
// (the closure `block` in march_maxmip).
fn sz_maxmip_block(c: i32, k: u32, n: i32, wrap: bool) -> i32 {
    let p = sz_maxmip_period(c, n, wrap);
    return p + sz_maxmip_block_lo(c - p, k, wrap);
}

// α at which e + α·d leaves [lo, hi] (SZ_FAR when d = 0); twin of maxmip_exit.
fn sz_maxmip_exit(e: f32, d: f32, lo: f32, hi: f32) -> f32 {
    if d > 0.0 {
        return (hi - e) / d;
    } else if d < 0.0 {
        return (lo - e) / d;
    }
    return SZ_FAR;
}

// One pyramid read (one zone fetch); twin of maxmip_read.
fn sz_maxmip_read(probe: ptr<function, SzProbe>, k: u32, i: i32, j: i32) -> f32 {
    let n = (*probe).surface.size_i;
    let wrap = sz_maxmip_wrap();
    let a = sz_maxmip_texel_index(i, k, n.x, wrap);
    let b = sz_maxmip_texel_index(j, k, n.y, wrap);
    (*probe).zone_fetches += 1u;
    return sz_maxmip_texel(k, a, b);
}

// f on one patch at τ from the cell entry, u and v clamped to the cell; twin
// of maxmip_patch_f.
fn sz_maxmip_patch_f(h: vec4<f32>, u0: f32, v0: f32, z0: f32, d: vec3<f32>, tau: f32) -> f32 {
    let u = clamp(u0 + tau * d.x, 0.0, 1.0);
    let v = clamp(v0 + tau * d.y, 0.0, 1.0);
    let top = sz_lerp(h.x, h.y, u);
    let bottom = sz_lerp(h.z, h.w, u);
    return z0 + tau * d.z - sz_lerp(top, bottom, v);
}

// What sz_maxmip_patch_solve finds on one patch; twin of march::PatchSolve
// (alpha: first α with f ≤ 0 or -1; without one, f at the end as the solve
// evaluated it, the clamped (u, v) of that point, and the corners fetched).
struct SzPatchSolve {
    alpha: f32,
    f_end: f32,
    u_end: f32,
    v_end: f32,
    corners: vec4<f32>,
}

// First α in [a0, a1] with f ≤ 0 on the patch of cell (i, j), or -1 (one
// height fetch: the four corners); twin of maxmip_patch_hit.
fn sz_maxmip_patch_hit(probe: ptr<function, SzProbe>, i: i32, j: i32, a0: f32, a1: f32) -> f32 {
    return sz_maxmip_patch_solve(probe, i, j, a0, a1).alpha;
}

// The exact patch solve (one height fetch); twin of maxmip_patch_solve.
fn sz_maxmip_patch_solve(probe: ptr<function, SzProbe>, i: i32, j: i32, a0: f32, a1: f32) -> SzPatchSolve {
    let surf = (*probe).surface;
    let h = vec4<f32>(sz_texel(surf, i, j), sz_texel(surf, i + 1, j), sz_texel(surf, i, j + 1), sz_texel(surf, i + 1, j + 1));
    (*probe).height_fetches += 1u;
    let r = (*probe).ray;
    let w = surf.size.x;
    let hh = surf.size.y;
    let d = vec3<f32>(r.dir.x * w, r.dir.y * hh, r.dir.z);
    let u0 = (r.entry.x * w - 0.5 + a0 * d.x) - f32(i);
    let v0 = (r.entry.y * hh - 0.5 + a0 * d.y) - f32(j);
    let z0 = r.entry.z + a0 * d.z;
    let c0 = sz_maxmip_patch_f(h, u0, v0, z0, d, 0.0);
    if c0 <= 0.0 {
        return SzPatchSolve(a0, 0.0, 0.0, 0.0, h);
    }
    let len = a1 - a0;
    if !(len > 0.0) {
        return sz_patch_none(h, u0, v0, d, 0.0, c0);
    }
    let b = h.y - h.x;
    let c = h.z - h.x;
    let dd = (h.w - h.y) - (h.z - h.x);
    let c1 = d.z - (b * d.x + c * d.y + dd * (u0 * d.y + v0 * d.x));
    let c2 = -dd * d.x * d.y;
    var ct = array<f32, 3>(0.0, 0.0, 0.0);
    var cr = array<bool, 3>(false, false, false);
    var n = 0u;
    if c2 == 0.0 {
        if c1 < 0.0 {
            let t = -c0 / c1;
            if t > 0.0 && t < len {
                ct[n] = t;
                cr[n] = true;
                n += 1u;
            }
        }
    } else {
        let disc = c1 * c1 - 4.0 * c2 * c0;
        if disc >= 0.0 {
            let sq = sqrt(disc);
            let q = -0.5 * (c1 + select(-sq, sq, c1 >= 0.0));
            if q != 0.0 {
                let t1 = q / c2;
                if t1 > 0.0 && t1 < len {
                    ct[n] = t1;
                    cr[n] = true;
                    n += 1u;
                }
                let t2 = c0 / q;
                if t2 > 0.0 && t2 < len {
                    ct[n] = t2;
                    cr[n] = true;
                    n += 1u;
                }
            }
        }
        let tv = -c1 / (2.0 * c2);
        if tv > 0.0 && tv < len {
            ct[n] = tv;
            cr[n] = false;
            n += 1u;
        }
    }
    // Insertion sort of at most three candidates.
    for (var a = 1u; a < n; a++) {
        var k = a;
        while k > 0u && ct[k - 1u] > ct[k] {
            let t = ct[k - 1u];
            ct[k - 1u] = ct[k];
            ct[k] = t;
            let q = cr[k - 1u];
            cr[k - 1u] = cr[k];
            cr[k] = q;
            k -= 1u;
        }
    }
    var lo = 0.0;
    var f_end = c0;
    for (var m = 0u; m <= n; m++) {
        var tau = len;
        var root = false;
        if m < n {
            tau = ct[m];
            root = cr[m];
        }
        let f_tau = sz_maxmip_patch_f(h, u0, v0, z0, d, tau);
        if f_tau <= 0.0 {
            if root {
                return SzPatchSolve(a0 + tau, 0.0, 0.0, 0.0, h);
            }
            var hi = tau;
            for (var s = 0u; s < SZ_MAXMIP_BISECT; s++) {
                let mid = (lo + hi) * 0.5;
                if !(mid > lo && mid < hi) {
                    break;
                }
                (*probe).iterations += 1u;
                if sz_maxmip_patch_f(h, u0, v0, z0, d, mid) <= 0.0 {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            if hi == len {
                return SzPatchSolve(a1, 0.0, 0.0, 0.0, h);
            }
            return SzPatchSolve(a0 + hi, 0.0, 0.0, 0.0, h);
        }
        lo = tau;
        f_end = f_tau;
    }
    return sz_patch_none(h, u0, v0, d, len, f_end);
}

// No f ≤ 0 on the patch: the end point at τ; twin of the closure `none` in
// maxmip_patch_solve.
fn sz_patch_none(h: vec4<f32>, u0: f32, v0: f32, d: vec3<f32>, tau: f32, f_end: f32) -> SzPatchSolve {
    return SzPatchSolve(-1.0, f_end, clamp(u0 + tau * d.x, 0.0, 1.0), clamp(v0 + tau * d.y, 0.0, 1.0), h);
}

struct SzMaxMipStep {
    cell: vec2<i32>,
    level: u32,
    // The ray left a clamped map.
    out: bool,
}

// One step of the pyramid walk past the exit of cell (ci, cj) at level k
// (x, y: its block [xlo, xhi] × [ylo, yhi], exit distances ax, ay): the next
// cell, then ascend while its parent is not the old cell's (at most top
// times). Twin of MaxMipWalk::advance; shared by maxmip and combined.
fn sz_maxmip_advance(cell: vec2<i32>, k0: u32, top: u32, a_exit: f32, ax_y: vec2<f32>, e: vec2<f32>, d: vec2<f32>, block: vec4<i32>, n: vec2<i32>, wrap: bool) -> SzMaxMipStep {
    let oi = cell.x;
    let oj = cell.y;
    var ci = cell.x;
    var cj = cell.y;
    let a = a_exit;
    if ax_y.x <= a_exit {
        ci = select(block.x - 1, block.y + 1, d.x > 0.0);
    } else if d.x != 0.0 {
        let c = clamp(sz_maxmip_cell_of(e.x + a * d.x, d.x, n.x, wrap), block.x, block.y);
        ci = select(min(c, ci), max(c, ci), d.x > 0.0);
    }
    if ax_y.y <= a_exit {
        cj = select(block.z - 1, block.w + 1, d.y > 0.0);
    } else if d.y != 0.0 {
        let c = clamp(sz_maxmip_cell_of(e.y + a * d.y, d.y, n.y, wrap), block.z, block.w);
        cj = select(min(c, cj), max(c, cj), d.y > 0.0);
    }
    if !wrap && (ci < -1 || ci > n.x - 1 || cj < -1 || cj > n.y - 1) {
        return SzMaxMipStep(vec2<i32>(ci, cj), k0, true);
    }
    var k = k0;
    while k < top
        && (sz_maxmip_block(ci, k + 1u, n.x, wrap) != sz_maxmip_block(oi, k + 1u, n.x, wrap)
            || sz_maxmip_block(cj, k + 1u, n.y, wrap) != sz_maxmip_block(oj, k + 1u, n.y, wrap)) {
        k += 1u;
    }
    return SzMaxMipStep(vec2<i32>(ci, cj), k, false);
}

// maxmip: the hierarchical walk; twin of march_maxmip.
fn sz_march_maxmip(surf: SzSurface, r: SzPrismRay, params: SzMarchParams) -> SzMarchResult {
    var probe = sz_probe_new(surf, r);
    let f0 = sz_f(&probe, 0.0);
    if !(f0 >= 0.0) {
        return sz_miss(&probe);
    }
    if f0 == 0.0 {
        return sz_hit(&probe, 0.0);
    }
    let wrap = sz_maxmip_wrap();
    let nx = surf.size_i.x;
    let ny = surf.size_i.y;
    let w = surf.size.x;
    let h = surf.size.y;
    let xe = r.entry.x * w - 0.5;
    let ye = r.entry.y * h - 0.5;
    let dx = r.dir.x * w;
    let dy = r.dir.y * h;
    let alpha_x = r.alpha_exit;
    let top = sz_maxmip_top();
    var ci = sz_maxmip_cell_of(xe, dx, nx, wrap);
    var cj = sz_maxmip_cell_of(ye, dy, ny, wrap);
    var k = top;
    var a = 0.0;
    for (var step = 0u; step < SZ_MAX_MAXMIP_STEPS; step++) {
        probe.iterations += 1u;
        let px = sz_maxmip_period(ci, nx, wrap);
        let py = sz_maxmip_period(cj, ny, wrap);
        let xlo = px + sz_maxmip_block_lo(ci - px, k, wrap);
        let xhi = px + sz_maxmip_block_hi(ci - px, k, nx, wrap);
        let ylo = py + sz_maxmip_block_lo(cj - py, k, wrap);
        let yhi = py + sz_maxmip_block_hi(cj - py, k, ny, wrap);
        let ax = sz_maxmip_exit(xe, dx, f32(xlo), f32(xhi + 1));
        let ay = sz_maxmip_exit(ye, dy, f32(ylo), f32(yhi + 1));
        let a_exit = max(min(min(ax, ay), alpha_x), a);
        let bound = sz_maxmip_read(&probe, k, ci - px, cj - py);
        let z_lo = min(sz_ray_at(r, a).z, sz_ray_at(r, a_exit).z);
        if z_lo <= bound + SZ_MAXMIP_EPS {
            if k > 0u {
                k -= 1u;
                continue;
            }
            let hit = sz_maxmip_patch_hit(&probe, ci, cj, a, a_exit);
            if hit >= 0.0 {
                return sz_hit(&probe, hit);
            }
        }
        if a_exit >= alpha_x {
            return sz_miss(&probe);
        }
        a = a_exit;
        let step = sz_maxmip_advance(vec2<i32>(ci, cj), k, top, a_exit, vec2<f32>(ax, ay), vec2<f32>(xe, ye), vec2<f32>(dx, dy), vec4<i32>(xlo, xhi, ylo, yhi), vec2<i32>(nx, ny), wrap);
        if step.out {
            return sz_miss(&probe);
        }
        ci = step.cell.x;
        cj = step.cell.y;
        k = step.level;
    }
    probe.capped = true;
    return sz_miss(&probe);
}

#ifdef CERTIFICATES_ALL
// The walk level for a certified step of len prism units at horizontal rate
// rate on a map of size texels: floor(log2(len·rate·size)) from the exponent
// bits (exact; 0 below two texels, at most top); twin of combined_level.
fn sz_combined_level(len: f32, rate: f32, size: f32, top: u32) -> u32 {
    let texels = len * rate * size;
    if !(texels >= 2.0) {
        return 0u;
    }
    return min((bitcast<u32>(texels) >> 23u) - 127u, top);
}

// A surface point the traversal has evaluated: cell, patch coordinates in
// [0, 1] and height; twin of march::KnownHeight.
struct SzKnownHeight {
    cell: vec2<i32>,
    uv: vec2<f32>,
    height: f32,
}

// KnownHeight::at: the point at texel coordinates x in cell c.
fn sz_known_at(x: vec2<f32>, c: vec2<i32>, height: f32) -> SzKnownHeight {
    return SzKnownHeight(c, vec2<f32>(clamp(x.x - f32(c.x), 0.0, 1.0), clamp(x.y - f32(c.y), 0.0, 1.0)), height);
}

// KnownHeight::in_block on one axis: cell c at coordinate u against [lo, hi].
fn sz_known_in_axis(c: i32, u: f32, lo: i32, hi: i32) -> bool {
    return (c >= lo || (c == lo - 1 && u == 1.0)) && (c <= hi || (c == hi + 1 && u == 0.0));
}

// Corner (a, c) of the patch, index a + 2c of (h00, h10, h01, h11).
fn sz_corner(h: vec4<f32>, k: u32) -> f32 {
    var v = h.x;
    if k == 1u {
        v = h.y;
    } else if k == 2u {
        v = h.z;
    } else if k == 3u {
        v = h.w;
    }
    return v;
}

// combined: the entry step (a cone or a zone box), then the max-mip walk with
// descents taken unread where the block is met for sure; twin of
// march_combined (same steps, caps and fetch counting).
fn sz_march_combined(surf: SzSurface, r: SzPrismRay, params: SzMarchParams) -> SzMarchResult {
    var probe = sz_probe_new(surf, r);
    // 1. The entry rule.
    probe.iterations += 1u;
    let f0 = sz_f(&probe, 0.0);
    if !(f0 >= 0.0) {
        return sz_miss(&probe);
    }
    if f0 == 0.0 {
        return sz_hit(&probe, 0.0);
    }
    let end = r.alpha_exit;
    let rate = sz_horizontal_rate(r.dir);
    let size = f32(max(surf.size_i.x, surf.size_i.y));
    let top = sz_maxmip_top();
    // 2. The entry step: one read, the cone's on steep rays or without a
    // dilation map, else the zone box's.
    let zr = sz_zone_ray(surf, r, params);
    var a = 0.0;
    var last = 0.0;
    var best = 0.0;
    var has_dil = false;
    var has_cone = false;
#ifdef DILATION
    has_dil = true;
#endif
#ifdef CONE_MAP
    has_cone = true;
#endif
    let use_cone = has_cone && (!has_dil || rate < SZ_COMBINED_CONE_SLOPE * (-r.dir.z));
    if has_cone && use_cone {
        let ratio = sz_cone_ratio(&probe, sz_ray_at(r, 0.0));
        best = sz_cone_step(ratio, f0, r.dir);
    }
    if has_dil && !use_cone {
        probe.iterations += 1u;
        best = sz_union_step(&probe, zr, 0u, sz_ray_at(r, 0.0));
    }
    if best > 0.0 {
        if best >= end {
            return sz_miss(&probe);
        }
        a = best;
        last = best;
    }
    // 3. The walk (MaxMipWalk::new: the top level at α = 0).
    let wrap = sz_maxmip_wrap();
    let nx = surf.size_i.x;
    let ny = surf.size_i.y;
    let w = surf.size.x;
    let h = surf.size.y;
    let xe = r.entry.x * w - 0.5;
    let ye = r.entry.y * h - 0.5;
    let dx = r.dir.x * w;
    let dy = r.dir.y * h;
    let alpha_x = r.alpha_exit;
    var ci = sz_maxmip_cell_of(xe + 0.0 * dx, dx, nx, wrap);
    var cj = sz_maxmip_cell_of(ye + 0.0 * dy, dy, ny, wrap);
    var k = top;
    var kh = sz_known_at(vec2<f32>(xe, ye), vec2<i32>(ci, cj), r.entry.z - f0);
    if a > 0.0 {
        // MaxMipWalk::relocate.
        k = min(sz_combined_level(last, rate, size, top), top);
        ci = sz_maxmip_cell_of(xe + a * dx, dx, nx, wrap);
        cj = sz_maxmip_cell_of(ye + a * dy, dy, ny, wrap);
    }
    for (var step = 0u; step < SZ_MAX_MAXMIP_STEPS; step++) {
        probe.iterations += 1u;
        let px = sz_maxmip_period(ci, nx, wrap);
        let py = sz_maxmip_period(cj, ny, wrap);
        let xlo = px + sz_maxmip_block_lo(ci - px, k, wrap);
        let xhi = px + sz_maxmip_block_hi(ci - px, k, nx, wrap);
        let ylo = py + sz_maxmip_block_lo(cj - py, k, wrap);
        let yhi = py + sz_maxmip_block_hi(cj - py, k, ny, wrap);
        let ax = sz_maxmip_exit(xe, dx, f32(xlo), f32(xhi + 1));
        let ay = sz_maxmip_exit(ye, dy, f32(ylo), f32(yhi + 1));
        let a_exit = max(min(min(ax, ay), alpha_x), a);
        if k > 0u {
            // 4. Descents without a read: met for sure (the ray leaves the
            // block at or below 0, or below a known height in its closure),
            // and level 1 as a rule.
            let z_lo = min(sz_ray_at(r, a).z, sz_ray_at(r, a_exit).z);
            let in_block = sz_known_in_axis(kh.cell.x, kh.uv.x, xlo, xhi) && sz_known_in_axis(kh.cell.y, kh.uv.y, ylo, yhi);
            let below_known = in_block && z_lo <= kh.height;
            if z_lo <= 0.0 || below_known || k == 1u {
                k -= 1u;
                continue;
            }
            let bound = sz_maxmip_read(&probe, k, ci - px, cj - py);
            if z_lo <= bound + SZ_MAXMIP_EPS {
                k -= 1u;
                continue;
            }
        } else {
            // Level 0: the patch itself, unread.
            let ps = sz_maxmip_patch_solve(&probe, ci, cj, a, a_exit);
            if ps.alpha >= 0.0 {
                return sz_hit(&probe, ps.alpha);
            }
            // KnownHeight::exit_corner: the largest corner on the edge(s) the
            // ray leaves the cell by; else the end point of the solve.
            let cx = ax <= a_exit && dx != 0.0;
            let cy = ay <= a_exit && dy != 0.0;
            let sx = u32(dx > 0.0);
            let sy = u32(dy > 0.0);
            var found = false;
            var best_kh = SzKnownHeight(vec2<i32>(ci, cj), vec2<f32>(0.0), 0.0);
            for (var ca = 0u; ca < 2u; ca++) {
                for (var cc = 0u; cc < 2u; cc++) {
                    let on_x = cx && sx == ca;
                    let on_y = cy && sy == cc;
                    if !((!cx || on_x) && (!cy || on_y)) || (!cx && !cy) {
                        continue;
                    }
                    let hc = sz_corner(ps.corners, ca + 2u * cc);
                    if !found || hc > best_kh.height {
                        found = true;
                        best_kh = SzKnownHeight(vec2<i32>(ci, cj), vec2<f32>(f32(ca), f32(cc)), hc);
                    }
                }
            }
            if found {
                kh = best_kh;
            } else {
                kh = SzKnownHeight(vec2<i32>(ci, cj), vec2<f32>(ps.u_end, ps.v_end), sz_ray_at(r, a_exit).z - ps.f_end);
            }
        }
        if a_exit >= alpha_x {
            return sz_miss(&probe);
        }
        // MaxMipWalk::advance.
        a = a_exit;
        let step = sz_maxmip_advance(vec2<i32>(ci, cj), k, top, a_exit, vec2<f32>(ax, ay), vec2<f32>(xe, ye), vec2<f32>(dx, dy), vec4<i32>(xlo, xhi, ylo, yhi), vec2<i32>(nx, ny), wrap);
        if step.out {
            return sz_miss(&probe);
        }
        ci = step.cell.x;
        cj = step.cell.y;
        k = step.level;
    }
    probe.capped = true;
    return sz_miss(&probe);
}
#endif
