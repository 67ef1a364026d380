// `zones`: the paper's safety-zone marcher (§3) re-derived: forward and
// backward skips through the zone maps, regular sampling of what is left on
// the global grid, secant refinement. Twin of crates/view/src/march/zones.rs
// (keep in sync; derivations there). Composed for zones only. Zone texels
// come through the host's hooks sz_dilation_texel / sz_erosion_texel
// (surface.wgsl); SZ_ZONE_EPS is march::ZONE_EPS, written into the composed
// source from the Rust value.

// Safe step of one zone channel; twin of march::zone_step. Both limits are
// compared, never multiplied; SZ_FAR stands for "unbounded".
fn sz_zone_step(gap: f32, rate: f32, delta: f32, h: f32) -> f32 {
    if !(gap > SZ_ZONE_EPS) {
        return 0.0;
    }
    let half = delta - SZ_ZONE_EPS;
    if !(half > 0.0) {
        return 0.0;
    }
    var wall = SZ_FAR;
    if h > 0.0 {
        wall = min(half / h, SZ_FAR);
    }
    var face = SZ_FAR;
    if rate > 0.0 {
        face = min((gap - SZ_ZONE_EPS) / rate, SZ_FAR);
    }
    return min(wall, face);
}

// Zone texel of the map a skip kind reads (0, 1: dilation; 2: erosion), one
// zone fetch; twin of Probe::zone_texel (texels through the host's hooks).
fn sz_zone_texel(probe: ptr<function, SzProbe>, kind: u32, p: vec3<f32>) -> vec4<f32> {
    (*probe).zone_fetches += 1u;
    let c = sz_nearest_index((*probe).surface, p.x, p.y);
//#if EROSION
    if kind == 2u {
        return sz_erosion_texel(c.x, c.y);
    }
//#endif
//#if DILATION
    return sz_dilation_texel(c.x, c.y);
//#else
    return vec4<f32>(1.0);
//#endif
}

// Largest step over the zone channels at p (one zone fetch); kind selects the
// row of the table in zones.rs: 0 forward dilation, 1 backward dilation,
// 2 backward erosion. Twin of union_step.
fn sz_union_step(probe: ptr<function, SzProbe>, kind: u32, p: vec3<f32>) -> f32 {
    let texel = sz_zone_texel(probe, kind, p);
    let d = (*probe).ray.dir;
    let h = sz_horizontal_rate(d);
    let surf = (*probe).surface;
    var deltas = surf.dil_deltas;
    var channels = surf.dil_channels;
    if kind == 2u {
        deltas = surf.ero_deltas;
        channels = surf.ero_channels;
    }
    var step = 0.0;
    for (var c = 0u; c < min(channels, 4u); c++) {
        var gap = p.z - texel[c];
        var rate = -d.z;
        if kind == 1u {
            rate = d.z;
        } else if kind == 2u {
            gap = texel[c] - p.z;
        }
        step = max(step, sz_zone_step(gap, rate, deltas[c], h));
    }
    return step;
}

// What is known about f(α2); twin of march::EndState.
const SZ_END_UNKNOWN: u32 = 0u;
const SZ_END_ABOVE: u32 = 1u;
const SZ_END_BELOW: u32 = 2u;

// The segment [α1, α2] the skips leave; twin of march::ZoneSegment.
struct SzZoneSegment {
    alpha1: f32,
    alpha2: f32,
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

//#if DILATION
// Forward skips from α1 through the dilation zones; twin of forward_skips.
fn sz_forward_skips(probe: ptr<function, SzProbe>, seg: ptr<function, SzZoneSegment>, budget: u32, over: bool) {
    let end = (*probe).ray.alpha_exit;
    var n = 0u;
    while n < budget {
        if (*seg).alpha1 >= end {
            break;
        }
        (*probe).iterations += 1u;
        let p = sz_ray_at((*probe).ray, (*seg).alpha1);
        let step = sz_union_step(probe, 0u, p);
        let next = (*seg).alpha1 + step;
        if !(next > (*seg).alpha1) {
            return;
        }
        n += 1u;
        (*seg).forward += 1u;
        if next >= end {
            // The whole rest of the ray is empty space.
            (*seg).alpha1 = end;
            (*seg).empty = true;
            (*seg).start_fetched = false;
            return;
        }
        (*seg).alpha1 = next;
        (*seg).start_fetched = false;
    }
    if n == budget && over {
        (*probe).capped = true;
    }
}

// Backward skips from α2 = α_X: dilation when f(α_X) > 0, erosion when
// f(α_X) < 0 and bound, none when f(α_X) = 0; twin of backward_skips.
fn sz_backward_skips(probe: ptr<function, SzProbe>, seg: ptr<function, SzZoneSegment>, budget: u32, over: bool) {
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
//#if EROSION
        kind = 2u;
//#else
        return;
//#endif
    } else {
        return;
    }
    var n = 0u;
    while n < budget {
        (*probe).iterations += 1u;
        let p = sz_ray_at((*probe).ray, (*seg).alpha2);
        let step = sz_union_step(probe, kind, p);
        let next = (*seg).alpha2 - step;
        if !(next < (*seg).alpha2) {
            return;
        }
        n += 1u;
        (*seg).backward += 1u;
        (*seg).end_fetched = false;
        if next <= (*seg).alpha1 {
            (*seg).alpha2 = (*seg).alpha1;
            if kind == 1u {
                // Above the surface from α1 to α_X: nothing to hit.
                (*seg).empty = true;
            }
            return;
        }
        (*seg).alpha2 = next;
    }
    if n == budget && over {
        (*probe).capped = true;
    }
}
//#endif

// Steps 1–4: f(0), forward skips, backward skips; twin of zones_segment_probe.
// Without DILATION (no skips asked for) this is [0, α_X] with an unknown end.
fn sz_zones_segment_probe(probe: ptr<function, SzProbe>, params: SzMarchParams) -> SzZoneSegment {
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
//#if DILATION
    sz_forward_skips(probe, &seg, budget, over);
    if seg.empty {
        return seg;
    }
    sz_backward_skips(probe, &seg, budget, over);
//#endif
    return seg;
}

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

// Step 5: the global grid restricted to (α1, α2), then α2 itself; twin of
// regular_sampling.
fn sz_regular_sampling(probe: ptr<function, SzProbe>, seg: SzZoneSegment, params: SzMarchParams) -> SzBracket {
    let delta = sz_delta(params);
    var b = SzBracket(false, seg.alpha1, seg.f_start, seg.start_fetched, seg.alpha2, 0.0, false);
    if !(delta > 0.0) {
        (*probe).capped = true;
        return b;
    }
    let a2 = seg.alpha2;
    var k = sz_first_grid_index_after(seg.alpha1, delta);
    // The CPU returns from inside the loop at the segment's last point; here
    // the loop only breaks there and the end is handled after it (same
    // samples, same counts), so the loop body has a single height fetch —
    // divergent lanes on SIMD rasterizers otherwise run both fetch sites.
    var at_end = false;
    while (*probe).height_fetches < SZ_MAX_STEPS {
        (*probe).iterations += 1u;
        let a = sz_grid_alpha(k, delta, a2);
        if a >= a2 {
            at_end = true;
            break;
        }
        let fa = sz_f(probe, a);
        if fa <= 0.0 {
            b.found = true;
            b.hi = a;
            b.f_hi = fa;
            b.hi_fetched = true;
            return b;
        }
        b.lo = a;
        b.f_lo = fa;
        b.lo_fetched = true;
        k += 1u;
    }
    if !at_end {
        (*probe).capped = true;
        return b;
    }
    // The last point of the segment.
    if seg.end == SZ_END_ABOVE {
        return b;
    }
    if seg.end == SZ_END_BELOW {
        b.found = true;
        b.hi = a2;
        b.f_hi = seg.f_end;
        b.hi_fetched = seg.end_fetched;
        return b;
    }
    var fa = seg.f_end;
    if !seg.end_fetched {
        fa = sz_f(probe, a2);
    }
    if fa <= 0.0 {
        b.found = true;
        b.hi = a2;
        b.f_hi = fa;
        b.hi_fetched = true;
    }
    return b;
}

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

// zones: segment by skips, regular sampling, secant refinement; twin of
// march_zones.
fn sz_march_zones(surf: SzSurface, r: SzPrismRay, params: SzMarchParams) -> SzMarchResult {
    var probe = sz_probe_new(surf, r);
    let budget = sz_refine_budget(params);
    probe.capped = probe.capped || budget.y != 0u;
    let seg = sz_zones_segment_probe(&probe, params);
    if seg.empty {
        return sz_miss(&probe);
    }
    if seg.f_start == 0.0 && seg.start_fetched && seg.alpha1 == 0.0 {
        return sz_hit(&probe, 0.0);
    }
    let b = sz_regular_sampling(&probe, seg, params);
    if !b.found {
        return sz_miss(&probe);
    }
    let a = sz_secant_refine(&probe, b, budget.x);
    return sz_hit(&probe, a);
}
