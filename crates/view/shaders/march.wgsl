#define_import_path safezone::march
#import safezone::march_common::{SzMarchParams, SzMarchResult}
#ifdef METHOD_CONE
#import safezone::march_cone::{sz_march_cone}
#endif
#ifdef METHOD_LINEAR
#import safezone::march_linear::{sz_march_linear}
#endif
#ifdef METHOD_MAXMIP
#import safezone::march_maxmip::{sz_march_maxmip}
#endif
#ifdef CERTIFICATES_ALL
#import safezone::march_maxmip::{sz_march_combined}
#endif
#ifdef METHOD_POM
#import safezone::march_pom::{sz_march_pom}
#endif
#ifdef METHOD_RELIEF
#import safezone::march_relief::{sz_march_relief}
#endif
#ifdef METHOD_ZONES
#import safezone::march_zones::{sz_march_zones}
#endif
#import safezone::ray::{SzPrismRay}
#import safezone::surface::{SzSurface}

// The marcher dispatch: sz_march runs the method the variant compiles (the
// METHOD_* define); twin of march::march. The shared part is march_common.wgsl.

// Marches r over surf with the compiled method; twin of march::march (the
// method is chosen at composition time: only its code is in the module).
fn sz_march(surf: SzSurface, r: SzPrismRay, params: SzMarchParams) -> SzMarchResult {
#ifdef METHOD_LINEAR
    return sz_march_linear(surf, r, params);
#endif
#ifdef METHOD_RELIEF
    return sz_march_relief(surf, r, params);
#endif
#ifdef METHOD_POM
    return sz_march_pom(surf, r, params);
#endif
#ifdef METHOD_ZONES
    return sz_march_zones(surf, r, params);
#endif
#ifdef METHOD_MAXMIP
#ifdef CERTIFICATES_ALL
    return sz_march_combined(surf, r, params);
#else
    return sz_march_maxmip(surf, r, params);
#endif
#endif
#ifdef METHOD_CONE
    return sz_march_cone(surf, r, params);
#endif
}
