#define_import_path safezone::march_maxmip
#import safezone::constants::{SZ_FAR, SZ_MAXMIP_BISECT, SZ_MAXMIP_EPS, SZ_MAX_MAXMIP_STEPS}
#import safezone::hooks::{sz_maxmip_texel, sz_maxmip_top}
#import safezone::march_common::{SzMarchParams, SzMarchResult, SzProbe, sz_f, sz_hit, sz_miss, sz_probe_new}
#import safezone::ray::{SzPrismRay, sz_ray_at}
#import safezone::surface::{SzSurface, sz_lerp, sz_texel}

// `maxmip`: maximum mipmaps / quadtree displacement mapping (Tevs, Ihrke &
// Seidel 2008; Drobot 2009): a hierarchical walk over the bundle's maximum
// pyramid down to the exact bilinear patch. Twin of
// crates/view/src/march/maxmip.rs (keep in sync; derivations there and in
// docs/design.md, "Maximum mipmaps"). Composed for maxmip only. Pyramid texels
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

// First α in [a0, a1] with f ≤ 0 on the patch of cell (i, j), or -1 (one
// height fetch: the four corners); twin of maxmip_patch_hit.
fn sz_maxmip_patch_hit(probe: ptr<function, SzProbe>, i: i32, j: i32, a0: f32, a1: f32) -> f32 {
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
        return a0;
    }
    let len = a1 - a0;
    if !(len > 0.0) {
        return -1.0;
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
    for (var m = 0u; m <= n; m++) {
        var tau = len;
        var root = false;
        if m < n {
            tau = ct[m];
            root = cr[m];
        }
        if sz_maxmip_patch_f(h, u0, v0, z0, d, tau) <= 0.0 {
            if root {
                return a0 + tau;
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
                return a1;
            }
            return a0 + hi;
        }
        lo = tau;
    }
    return -1.0;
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
        let oi = ci;
        let oj = cj;
        a = a_exit;
        if ax <= a_exit {
            ci = select(xlo - 1, xhi + 1, dx > 0.0);
        } else if dx != 0.0 {
            let c = clamp(sz_maxmip_cell_of(xe + a * dx, dx, nx, wrap), xlo, xhi);
            ci = select(min(c, ci), max(c, ci), dx > 0.0);
        }
        if ay <= a_exit {
            cj = select(ylo - 1, yhi + 1, dy > 0.0);
        } else if dy != 0.0 {
            let c = clamp(sz_maxmip_cell_of(ye + a * dy, dy, ny, wrap), ylo, yhi);
            cj = select(min(c, cj), max(c, cj), dy > 0.0);
        }
        if !wrap && (ci < -1 || ci > nx - 1 || cj < -1 || cj > ny - 1) {
            return sz_miss(&probe);
        }
        // Ascend while the new cell's parent is not the old cell's (at most top times).
        while k < top
            && (sz_maxmip_block(ci, k + 1u, nx, wrap) != sz_maxmip_block(oi, k + 1u, nx, wrap)
                || sz_maxmip_block(cj, k + 1u, ny, wrap) != sz_maxmip_block(oj, k + 1u, ny, wrap)) {
            k += 1u;
        }
    }
    probe.capped = true;
    return sz_miss(&probe);
}
