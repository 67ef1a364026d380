#define_import_path safezone::march_pom
#import safezone::march_common::{SzMarchParams, SzMarchResult, sz_hit, sz_miss, sz_probe_new}
#import safezone::march_linear::{SZ_SEARCH_AT_ENTRY, SZ_SEARCH_BRACKET, sz_linear_search}
#import safezone::ray::{SzPrismRay}
#import safezone::surface::{SzSurface}

// `pom` (parallax occlusion mapping, Tatarchuk 2006): linear search, then one
// linear interpolation between the last two samples. Twin of
// crates/view/src/march/pom.rs (keep in sync). Composed for pom and zones
// (zones' secant refinement uses sz_chord_root, as zones.rs uses chord_root).

// Root of the chord through (lo, f_lo) and (hi, f_hi), clamped to hi; twin of
// march::chord_root.
fn sz_chord_root(lo: f32, f_lo: f32, hi: f32, f_hi: f32) -> f32 {
    let frac = f_lo / (f_lo - f_hi);
    return min(lo + (hi - lo) * frac, hi);
}

#ifdef METHOD_POM
// pom: linear search, then the chord root (no extra fetch); twin of march_pom.
fn sz_march_pom(surf: SzSurface, r: SzPrismRay, params: SzMarchParams) -> SzMarchResult {
    var probe = sz_probe_new(surf, r);
    let s = sz_linear_search(&probe, params);
    if s.kind == SZ_SEARCH_AT_ENTRY {
        return sz_hit(&probe, 0.0);
    }
    if s.kind == SZ_SEARCH_BRACKET {
        return sz_hit(&probe, sz_chord_root(s.lo, s.f_lo, s.hi, s.f_hi));
    }
    return sz_miss(&probe);
}
#endif