// Ray marchers. Twin of crates/view/src/march/ (keep in sync): the same
// functions under the same names, the same loops with the same caps, the same
// step placement and the same fetch counting, so that CPU and GPU sample
// bit-identical parameters α_k = f32(k)·Δ (docs/design.md §6). Only the code of
// the compiled method is kept (//#if METHOD_*).

// Caps; twins of march::MAX_STEPS, MAX_REFINE, MAX_SKIPS, FAR.
const MAX_STEPS: u32 = 4096u;
const MAX_REFINE: u32 = 32u;
const MAX_SKIPS: u32 = 64u;
const FAR: f32 = 1.0e30;

// Outcome of marching one ray; twin of march::MarchResult.
struct MarchResult {
    hit: bool,
    alpha: f32,
    point: vec3<f32>,
    height_fetches: u32,
    zone_fetches: u32,
    iterations: u32,
    capped: bool,
}

// The per-ray state (twin of march::Probe): the ray and the counters. f_at is
// the only way to read heights, so counting is exact.
var<private> probe_ray: PrismRay;
var<private> probe_height_fetches: u32;
var<private> probe_zone_fetches: u32;
var<private> probe_iterations: u32;
var<private> probe_capped: bool;

// Probe::new.
fn probe_begin(r: PrismRay) {
    probe_ray = r;
    probe_height_fetches = 0u;
    probe_zone_fetches = 0u;
    probe_iterations = 0u;
    probe_capped = false;
}

// Probe::f: f(α) = z(α) − M(s(α), t(α)), one height fetch.
fn f_at(alpha: f32) -> f32 {
    let p = ray_at(probe_ray, alpha);
    probe_height_fetches += 1u;
    return p.z - height_bilinear(p.x, p.y);
}

// Probe::miss.
fn probe_miss() -> MarchResult {
    return MarchResult(false, 0.0, probe_ray.entry, probe_height_fetches, probe_zone_fetches, probe_iterations, probe_capped);
}

// Probe::hit.
fn probe_hit(alpha: f32) -> MarchResult {
    return MarchResult(true, alpha, ray_at(probe_ray, alpha), probe_height_fetches, probe_zone_fetches, probe_iterations, probe_capped);
}

// Grid point α_k = f32(k)·Δ clamped to end; twin of march::grid_alpha.
fn grid_alpha(k: u32, delta: f32, end: f32) -> f32 {
    return min(f32(k) * delta, end);
}

// Grid spacing; twin of MarchParams::delta (f32 division).
fn march_delta() -> f32 {
    return 1.0 / params.samples;
}

// Refinements to run; twin of MarchParams::refine_budget (sets the cap flag
// when more were asked for than MAX_REFINE; the host validates, so it is not).
fn refine_budget() -> u32 {
    probe_capped = probe_capped || params.refine > MAX_REFINE;
    return min(params.refine, MAX_REFINE);
}

//#if !METHOD_ZONES
// Search kinds; twin of march::Search.
const SEARCH_ENTERED_BELOW: u32 = 0u;
const SEARCH_MISS: u32 = 1u;
const SEARCH_AT_ENTRY: u32 = 2u;
const SEARCH_BRACKET: u32 = 3u;

// Outcome of linear_search; lo/f_lo/hi/f_hi meaningful for SEARCH_BRACKET.
struct Search {
    kind: u32,
    lo: f32,
    f_lo: f32,
    hi: f32,
    f_hi: f32,
}

// Samples α_k = k·Δ (k = 0, 1, …, the last clamped to α_X) until f(α_k) ≤ 0,
// at most MAX_STEPS samples; twin of march::linear_search.
fn linear_search() -> Search {
    let delta = march_delta();
    let end = probe_ray.alpha_exit;
    if !(delta > 0.0) {
        probe_capped = true;
        return Search(SEARCH_MISS, 0.0, 0.0, 0.0, 0.0);
    }
    probe_iterations += 1u;
    let f0 = f_at(0.0);
    if f0 < 0.0 {
        return Search(SEARCH_ENTERED_BELOW, 0.0, 0.0, 0.0, 0.0);
    }
    if f0 == 0.0 {
        return Search(SEARCH_AT_ENTRY, 0.0, 0.0, 0.0, 0.0);
    }
    var lo = 0.0;
    var f_lo = f0;
    var k = 1u;
    // f(0) was sample number one.
    while k < MAX_STEPS {
        if lo >= end {
            return Search(SEARCH_MISS, 0.0, 0.0, 0.0, 0.0);
        }
        probe_iterations += 1u;
        let a = grid_alpha(k, delta, end);
        let fa = f_at(a);
        if fa <= 0.0 {
            return Search(SEARCH_BRACKET, lo, f_lo, a, fa);
        }
        lo = a;
        f_lo = fa;
        k += 1u;
    }
    if lo < end {
        probe_capped = true;
    }
    return Search(SEARCH_MISS, 0.0, 0.0, 0.0, 0.0);
}
//#endif

//#if METHOD_LINEAR
// linear: the hit is the first grid sample with f ≤ 0; twin of march_linear.
fn march_linear(r: PrismRay) -> MarchResult {
    probe_begin(r);
    let s = linear_search();
    if s.kind == SEARCH_AT_ENTRY {
        return probe_hit(0.0);
    }
    if s.kind == SEARCH_BRACKET {
        return probe_hit(s.hi);
    }
    return probe_miss();
}

fn march_method(r: PrismRay) -> MarchResult {
    return march_linear(r);
}
//#endif

//#if METHOD_RELIEF
// refine bisections of [lo, hi] with f(lo) > 0 ≥ f(hi); stops early when mid
// rounds to an end. Returns the final hi; twin of march::bisect_refine.
fn bisect_refine(lo_in: f32, hi_in: f32, refine: u32) -> f32 {
    var lo = lo_in;
    var hi = hi_in;
    for (var n = 0u; n < refine; n++) {
        let mid = (lo + hi) * 0.5;
        if !(mid > lo && mid < hi) {
            break;
        }
        probe_iterations += 1u;
        if f_at(mid) <= 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    return hi;
}

// relief: linear search, then bisect_refine; twin of march_relief.
fn march_relief(r: PrismRay) -> MarchResult {
    probe_begin(r);
    let refine = refine_budget();
    let s = linear_search();
    if s.kind == SEARCH_AT_ENTRY {
        return probe_hit(0.0);
    }
    if s.kind == SEARCH_BRACKET {
        let a = bisect_refine(s.lo, s.hi, refine);
        return probe_hit(a);
    }
    return probe_miss();
}

fn march_method(r: PrismRay) -> MarchResult {
    return march_relief(r);
}
//#endif

//#if METHOD_POM
// Root of the chord through (lo, f_lo) and (hi, f_hi), clamped to hi; twin of
// march::chord_root.
fn chord_root(lo: f32, f_lo: f32, hi: f32, f_hi: f32) -> f32 {
    let frac = f_lo / (f_lo - f_hi);
    return min(lo + (hi - lo) * frac, hi);
}

// pom: linear search, then the chord root (no extra fetch); twin of march_pom.
fn march_pom(r: PrismRay) -> MarchResult {
    probe_begin(r);
    let s = linear_search();
    if s.kind == SEARCH_AT_ENTRY {
        return probe_hit(0.0);
    }
    if s.kind == SEARCH_BRACKET {
        return probe_hit(chord_root(s.lo, s.f_lo, s.hi, s.f_hi));
    }
    return probe_miss();
}

fn march_method(r: PrismRay) -> MarchResult {
    return march_pom(r);
}
//#endif

//#if METHOD_ZONES
// Smallest k with f32(k)·Δ > alpha; twin of march::first_grid_index_after
// (floor(alpha/Δ) is a guess corrected both ways, at most 4 times each).
fn first_grid_index_after(alpha: f32, delta: f32) -> u32 {
    let guess = floor(alpha / delta);
    var k = 0u;
    if guess > 0.0 {
        k = u32(min(guess, 2147483647.0));
    }
    var n = 0;
    while k > 0u && f32(k - 1u) * delta > alpha && n < 4 {
        k -= 1u;
        n += 1;
    }
    n = 0;
    while f32(k) * delta <= alpha && n < 4 {
        k += 1u;
        n += 1;
    }
    return k;
}

// max(|d_s|, |d_t|); twin of march::horizontal_rate.
fn horizontal_rate(d: vec3<f32>) -> f32 {
    return max(abs(d.x), abs(d.y));
}

// Shrink of every zone face in prism units, 2⁻¹⁹; twin of march::ZONE_EPS
// (derivation in crates/view/src/march/zones.rs).
const ZONE_EPS: f32 = 1.9073486328125e-6;

// Safe step of one zone channel; twin of march::zone_step. Both limits are
// compared, never multiplied; FAR stands for "unbounded".
fn zone_step(gap: f32, rate: f32, delta: f32, h: f32) -> f32 {
    if !(gap > ZONE_EPS) {
        return 0.0;
    }
    let half = delta - ZONE_EPS;
    if !(half > 0.0) {
        return 0.0;
    }
    var wall = FAR;
    if h > 0.0 {
        wall = min(half / h, FAR);
    }
    var face = FAR;
    if rate > 0.0 {
        face = min((gap - ZONE_EPS) / rate, FAR);
    }
    return min(wall, face);
}

// Zone texel of the map a skip kind reads (0, 1: dilation; 2: erosion), one
// zone fetch; twin of Probe::zone_texel.
fn zone_fetch(kind: u32, p: vec3<f32>) -> vec4<f32> {
    probe_zone_fetches += 1u;
    let c = zone_texel(p.x, p.y);
//#if EROSION
    if kind == 2u {
        return textureLoad(erosion_map, c, 0);
    }
//#endif
//#if DILATION
    return textureLoad(dilation_map, c, 0);
//#else
    return vec4<f32>(1.0);
//#endif
}

// Largest step over the zone channels at p (one zone fetch); kind selects the
// row of the table in zones.rs: 0 forward dilation, 1 backward dilation,
// 2 backward erosion. Twin of union_step.
fn union_step(kind: u32, p: vec3<f32>) -> f32 {
    let texel = zone_fetch(kind, p);
    let d = probe_ray.dir;
    let h = horizontal_rate(d);
    var deltas = params.dil_deltas;
    var channels = params.dil_channels;
    if kind == 2u {
        deltas = params.ero_deltas;
        channels = params.ero_channels;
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
        step = max(step, zone_step(gap, rate, deltas[c], h));
    }
    return step;
}

// What is known about f(α2); twin of march::EndState.
const END_UNKNOWN: u32 = 0u;
const END_ABOVE: u32 = 1u;
const END_BELOW: u32 = 2u;

// The segment [α1, α2] the skips leave; twin of march::ZoneSegment.
struct ZoneSegment {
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
fn forward_skips(seg: ptr<function, ZoneSegment>, budget: u32, over: bool) {
    let end = probe_ray.alpha_exit;
    var n = 0u;
    while n < budget {
        if (*seg).alpha1 >= end {
            break;
        }
        probe_iterations += 1u;
        let p = ray_at(probe_ray, (*seg).alpha1);
        let step = union_step(0u, p);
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
        probe_capped = true;
    }
}

// Backward skips from α2 = α_X: dilation when f(α_X) > 0, erosion when
// f(α_X) < 0 and bound, none when f(α_X) = 0; twin of backward_skips.
fn backward_skips(seg: ptr<function, ZoneSegment>, budget: u32, over: bool) {
    let end = probe_ray.alpha_exit;
    probe_iterations += 1u;
    let fx = f_at(end);
    (*seg).f_end = fx;
    (*seg).end_fetched = true;
    (*seg).end = select(END_BELOW, END_ABOVE, fx > 0.0);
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
        probe_iterations += 1u;
        let p = ray_at(probe_ray, (*seg).alpha2);
        let step = union_step(kind, p);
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
        probe_capped = true;
    }
}
//#endif

// Steps 1–4: f(0), forward skips, backward skips; twin of zones_segment_probe.
// Without DILATION (no skips asked for) this is [0, α_X] with an unknown end.
fn zones_segment_probe() -> ZoneSegment {
    let end = probe_ray.alpha_exit;
    probe_iterations += 1u;
    let f0 = f_at(0.0);
    var seg = ZoneSegment(0.0, end, false, false, f0, true, END_UNKNOWN, 0.0, false, 0u, 0u);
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
    forward_skips(&seg, budget, over);
    if seg.empty {
        return seg;
    }
    backward_skips(&seg, budget, over);
//#endif
    return seg;
}

// A bracket [lo, hi] with f(lo) > 0 ≥ f(hi), values fetched lazily; twin of
// march::Bracket (plus `found`, the CPU's Option).
struct Bracket {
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
fn regular_sampling(seg: ZoneSegment) -> Bracket {
    let delta = march_delta();
    var b = Bracket(false, seg.alpha1, seg.f_start, seg.start_fetched, seg.alpha2, 0.0, false);
    if !(delta > 0.0) {
        probe_capped = true;
        return b;
    }
    let a2 = seg.alpha2;
    var k = first_grid_index_after(seg.alpha1, delta);
    // The CPU returns from inside the loop at the segment's last point; here
    // the loop only breaks there and the end is handled after it (same
    // samples, same counts), so the loop body has a single height fetch —
    // divergent lanes on SIMD rasterizers otherwise run both fetch sites.
    var at_end = false;
    while probe_height_fetches < MAX_STEPS {
        probe_iterations += 1u;
        let a = grid_alpha(k, delta, a2);
        if a >= a2 {
            at_end = true;
            break;
        }
        let fa = f_at(a);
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
        probe_capped = true;
        return b;
    }
    // The last point of the segment.
    if seg.end == END_ABOVE {
        return b;
    }
    if seg.end == END_BELOW {
        b.found = true;
        b.hi = a2;
        b.f_hi = seg.f_end;
        b.hi_fetched = seg.end_fetched;
        return b;
    }
    var fa = seg.f_end;
    if !seg.end_fetched {
        fa = f_at(a2);
    }
    if fa <= 0.0 {
        b.found = true;
        b.hi = a2;
        b.f_hi = fa;
        b.hi_fetched = true;
    }
    return b;
}

// Root of the chord, clamped to hi; twin of march::chord_root.
fn chord_root(lo: f32, f_lo: f32, hi: f32, f_hi: f32) -> f32 {
    let frac = f_lo / (f_lo - f_hi);
    return min(lo + (hi - lo) * frac, hi);
}

// Step 6: refine regula-falsi steps; twin of secant_refine.
fn secant_refine(b: Bracket, refine: u32) -> f32 {
    if refine == 0u || !(b.hi > b.lo) {
        return b.hi;
    }
    var lo = b.lo;
    var hi = b.hi;
    var f_lo = b.f_lo;
    if !b.lo_fetched {
        f_lo = f_at(lo);
    }
    if f_lo <= 0.0 {
        return lo;
    }
    var f_hi = b.f_hi;
    if !b.hi_fetched {
        f_hi = f_at(hi);
    }
    f_hi = min(f_hi, 0.0);
    var a = hi;
    for (var n = 0u; n < refine; n++) {
        a = chord_root(lo, f_lo, hi, f_hi);
        if !(a > lo && a < hi) {
            break;
        }
        probe_iterations += 1u;
        let fa = f_at(a);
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
fn march_zones(r: PrismRay) -> MarchResult {
    probe_begin(r);
    let refine = refine_budget();
    let seg = zones_segment_probe();
    if seg.empty {
        return probe_miss();
    }
    if seg.f_start == 0.0 && seg.start_fetched && seg.alpha1 == 0.0 {
        return probe_hit(0.0);
    }
    let b = regular_sampling(seg);
    if !b.found {
        return probe_miss();
    }
    let a = secant_refine(b, refine);
    return probe_hit(a);
}

fn march_method(r: PrismRay) -> MarchResult {
    return march_zones(r);
}
//#endif
