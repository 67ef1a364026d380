#define_import_path safezone::march_zones
#import safezone::constants::{SZ_FAR, SZ_MAX_STEPS}
#import safezone::march_common::{SzMarchParams, SzMarchResult, SzProbe, sz_delta, sz_f, sz_first_grid_index_after, sz_grid_alpha, sz_hit, sz_miss, sz_probe_new, sz_refine_budget}
#import safezone::march_linear::{SZ_SEARCH_AT_ENTRY, SZ_SEARCH_BRACKET, sz_linear_search}
#import safezone::march_pom::{sz_chord_root}
#import safezone::zone_step::{SzZoneRay, sz_union_step, sz_zone_ray}
#import safezone::ray::{SzPrismRay, sz_ray_at}
#import safezone::surface::{SzSurface}

// `zones`: the paper's safety-zone marcher (§3) re-derived: forward and
// backward skips through the zone maps, regular sampling of what is left on
// the global grid, secant refinement. Twin of crates/view/src/march/zones.rs
// (keep in sync; derivations there). Composed for zones only. The zone step
// itself (sz_zone_ray, sz_union_step, the zone texel hooks) is in
// zone_step.wgsl, which the combined traversal shares.

#ifdef DILATION
// floor(s·W), floor(t·H) of p, unresolved (the texel a zone lookup at p
// reads); twin of march::texel_cell.
fn sz_texel_cell(surf: SzSurface, p: vec3<f32>) -> vec2<f32> {
    return vec2<f32>(floor(p.x * surf.size.x), floor(p.y * surf.size.y));
}

// What is known about f(α2); twin of march::EndState.
const SZ_END_UNKNOWN: u32 = 0u;
const SZ_END_ABOVE: u32 = 1u;
const SZ_END_BELOW: u32 = 2u;

// The segment [α1, α2] the skips leave; twin of march::ZoneSegment (its
// alpha1, alpha2 are alpha_start, alpha_end here: naga_oil refuses module
// identifiers that end in a digit).
struct SzZoneSegment {
    alpha_start: f32,
    alpha_end: f32,
    empty: bool,
    entered_below: bool,
    f_start: f32,
    start_fetched: bool,
    end: u32,
    f_end: f32,
    end_fetched: bool,
    forward: u32,
    backward: u32,
}

// Forward skips from α1 through the dilation zones; twin of forward_skips.
fn sz_forward_skips(probe: ptr<function, SzProbe>, seg: ptr<function, SzZoneSegment>, zr: SzZoneRay, budget: u32, over: bool) {
    let end = (*probe).ray.alpha_exit;
    var n = 0u;
    while n < budget {
        if (*seg).alpha_start >= end {
            break;
        }
        (*probe).iterations += 1u;
        let p = sz_ray_at((*probe).ray, (*seg).alpha_start);
        let step = sz_union_step(probe, zr, 0u, p);
        let next = (*seg).alpha_start + step;
        if !(next > (*seg).alpha_start) {
            return;
        }
        n += 1u;
        (*seg).forward += 1u;
        if next >= end {
            // The whole rest of the ray is empty space.
            (*seg).alpha_start = end;
            (*seg).empty = true;
            (*seg).start_fetched = false;
            return;
        }
        (*seg).alpha_start = next;
        (*seg).start_fetched = false;
    }
    if n == budget && over {
        (*probe).capped = true;
    }
}

// Backward skips from α2 = α_X: dilation when f(α_X) > 0, erosion when
// f(α_X) < 0 and bound, none when f(α_X) = 0; twin of backward_skips.
fn sz_backward_skips(probe: ptr<function, SzProbe>, seg: ptr<function, SzZoneSegment>, zr: SzZoneRay, budget: u32, over: bool) {
    let end = (*probe).ray.alpha_exit;
    (*probe).iterations += 1u;
    let fx = sz_f(probe, end);
    (*seg).f_end = fx;
    (*seg).end_fetched = true;
    (*seg).end = select(SZ_END_BELOW, SZ_END_ABOVE, fx > 0.0);
    var kind = 1u;
    if fx > 0.0 {
        kind = 1u;
    } else if fx < 0.0 {
#ifdef EROSION
        kind = 2u;
#else
        return;
#endif
    } else {
        return;
    }
    var n = 0u;
    while n < budget {
        (*probe).iterations += 1u;
        let p = sz_ray_at((*probe).ray, (*seg).alpha_end);
        let step = sz_union_step(probe, zr, kind, p);
        let next = (*seg).alpha_end - step;
        if !(next < (*seg).alpha_end) {
            return;
        }
        n += 1u;
        (*seg).backward += 1u;
        (*seg).end_fetched = false;
        if next <= (*seg).alpha_start {
            (*seg).alpha_end = (*seg).alpha_start;
            if kind == 1u {
                // Above the surface from α1 to α_X: nothing to hit.
                (*seg).empty = true;
            }
            return;
        }
        (*seg).alpha_end = next;
    }
    if n == budget && over {
        (*probe).capped = true;
    }
}

// Steps 1–4: f(0), forward skips, backward skips; twin of zones_segment_probe.
// Without DILATION (no skips asked for) this is [0, α_X] with an unknown end.
fn sz_zones_segment_probe(probe: ptr<function, SzProbe>, zr: SzZoneRay, params: SzMarchParams) -> SzZoneSegment {
    let end = (*probe).ray.alpha_exit;
    (*probe).iterations += 1u;
    let f0 = sz_f(probe, 0.0);
    var seg = SzZoneSegment(0.0, end, false, false, f0, true, SZ_END_UNKNOWN, 0.0, false, 0u, 0u);
    if f0 < 0.0 {
        seg.empty = true;
        seg.entered_below = true;
        return seg;
    }
    let budget = params.skip_budget;
    let over = params.skip_over != 0u;
    if budget == 0u || f0 == 0.0 {
        return seg;
    }
    sz_forward_skips(probe, &seg, zr, budget, over);
    if seg.empty {
        return seg;
    }
    sz_backward_skips(probe, &seg, zr, budget, over);
    return seg;
}

#endif
// A bracket [lo, hi] with f(lo) > 0 ≥ f(hi), values fetched lazily; twin of
// march::Bracket (plus `found`, the CPU's Option).
struct SzBracket {
    found: bool,
    lo: f32,
    f_lo: f32,
    lo_fetched: bool,
    hi: f32,
    f_hi: f32,
    hi_fetched: bool,
}

#ifdef DILATION
// Step 5: the global grid restricted to (α1, α2), then α2 itself, with the
// zone mode's probes between samples; twin of regular_sampling.
fn sz_regular_sampling(probe: ptr<function, SzProbe>, seg: SzZoneSegment, zr: SzZoneRay, params: SzMarchParams) -> SzBracket {
    let delta = sz_delta(params);
    var b = SzBracket(false, seg.alpha_start, seg.f_start, seg.start_fetched, seg.alpha_end, 0.0, false);
    if !(delta > 0.0) {
        (*probe).capped = true;
        return b;
    }
    let a2 = seg.alpha_end;
    var end = seg.end;
    var k = sz_first_grid_index_after(seg.alpha_start, delta);
    // The CPU loop likewise only breaks at the segment's last point and
    // handles it after the loop, so the loop body has a single height fetch
    // (divergent lanes on SIMD rasterizers otherwise run both fetch sites).
    var at_end = false;
    var found = false;
    var a = 0.0;
    var fa = 0.0;
    // Texel of the last probe between samples (none yet: SZ_FAR).
    var last_cell = vec2<f32>(SZ_FAR);
    // Outer loop: plain sampling (the inner loop, as tight as linear search's)
    // until a hit, the end, or a sample worth a probe; then the probes.
    while (*probe).height_fetches < SZ_MAX_STEPS {
        var probe_now = false;
        while (*probe).height_fetches < SZ_MAX_STEPS {
            (*probe).iterations += 1u;
            a = sz_grid_alpha(k, delta, a2);
            if a >= a2 {
                at_end = true;
                break;
            }
            fa = sz_f(probe, a);
            if fa <= 0.0 {
                found = true;
                break;
            }
            b.lo = a;
            b.f_lo = fa;
            b.lo_fetched = true;
            k += 1u;
            if fa > zr.gate {
                probe_now = true;
                break;
            }
        }
        if !probe_now {
            break;
        }
        // Probes between samples (zr.chain > 0 only: the gate is SZ_FAR otherwise).
        var start = a;
        var n = 0u;
        while n < zr.chain && (*probe).zone_fetches < SZ_MAX_STEPS {
            let p = sz_ray_at((*probe).ray, start);
            let cell = sz_texel_cell((*probe).surface, p);
            if all(cell == last_cell) {
                // Same texel as the last probe: same box exit.
                break;
            }
            last_cell = cell;
            (*probe).iterations += 1u;
            let step = sz_union_step(probe, zr, 0u, p);
            let next = start + step;
            if !(next > sz_grid_alpha(k, delta, a2)) {
                break;
            }
            n += 1u;
            if next >= a2 {
                // (α_k, α2] is above the surface.
                if end == SZ_END_UNKNOWN {
                    end = SZ_END_ABOVE;
                }
                k = sz_first_grid_index_after(a2, delta);
                break;
            }
            b.lo = next;
            b.lo_fetched = false;
            k = sz_first_grid_index_after(next, delta);
            start = next;
        }
    }
    if found {
        b.found = true;
        b.hi = a;
        b.f_hi = fa;
        b.hi_fetched = true;
        return b;
    }
    if !at_end {
        (*probe).capped = true;
        return b;
    }
    // The last point of the segment.
    if end == SZ_END_ABOVE {
        return b;
    }
    if end == SZ_END_BELOW {
        b.found = true;
        b.hi = a2;
        b.f_hi = seg.f_end;
        b.hi_fetched = seg.end_fetched;
        return b;
    }
    var fe = seg.f_end;
    if !seg.end_fetched {
        fe = sz_f(probe, a2);
    }
    if fe <= 0.0 {
        b.found = true;
        b.hi = a2;
        b.f_hi = fe;
        b.hi_fetched = true;
    }
    return b;
}

#endif
// Step 6: refine regula-falsi steps; twin of secant_refine.
fn sz_secant_refine(probe: ptr<function, SzProbe>, b: SzBracket, refine: u32) -> f32 {
    if refine == 0u || !(b.hi > b.lo) {
        return b.hi;
    }
    var lo = b.lo;
    var hi = b.hi;
    var f_lo = b.f_lo;
    if !b.lo_fetched {
        f_lo = sz_f(probe, lo);
    }
    if f_lo <= 0.0 {
        return lo;
    }
    var f_hi = b.f_hi;
    if !b.hi_fetched {
        f_hi = sz_f(probe, hi);
    }
    f_hi = min(f_hi, 0.0);
    var a = hi;
    for (var n = 0u; n < refine; n++) {
        a = sz_chord_root(lo, f_lo, hi, f_hi);
        if !(a > lo && a < hi) {
            break;
        }
        (*probe).iterations += 1u;
        let fa = sz_f(probe, a);
        if fa <= 0.0 {
            hi = a;
            f_hi = fa;
        } else {
            lo = a;
            f_lo = fa;
        }
    }
    return a;
}

// zones: segment by skips, regular sampling, secant refinement; without
// skips relief's sampling loop and the secant; twin of march_zones. The skip
// code is compiled only with DILATION (the variant of skips > 0).
fn sz_march_zones(surf: SzSurface, r: SzPrismRay, params: SzMarchParams) -> SzMarchResult {
    var probe = sz_probe_new(surf, r);
    let budget = sz_refine_budget(params);
    probe.capped = probe.capped || budget.y != 0u;
#ifdef DILATION
    let zr = sz_zone_ray(surf, r, params);
    let seg = sz_zones_segment_probe(&probe, zr, params);
    if seg.empty {
        return sz_miss(&probe);
    }
    if seg.f_start == 0.0 && seg.start_fetched && seg.alpha_start == 0.0 {
        return sz_hit(&probe, 0.0);
    }
    let b = sz_regular_sampling(&probe, seg, zr, params);
    if !b.found {
        return sz_miss(&probe);
    }
    let a = sz_secant_refine(&probe, b, budget.x);
    return sz_hit(&probe, a);
#else
    // No skips: the samples of regular sampling over [0, α_X] are exactly
    // those of linear search, so this is relief's loop, then the secant.
    let s = sz_linear_search(&probe, params);
    if s.kind == SZ_SEARCH_AT_ENTRY {
        return sz_hit(&probe, 0.0);
    }
    if s.kind == SZ_SEARCH_BRACKET {
        let a = sz_secant_refine(&probe, SzBracket(true, s.lo, s.f_lo, true, s.hi, s.f_hi, true), budget.x);
        return sz_hit(&probe, a);
    }
    return sz_miss(&probe);
#endif
}
