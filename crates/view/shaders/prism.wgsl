#import safezone::constants::{SZ_HIT_FLAG_CAPPED, SZ_HIT_FLAG_HIT, SZ_HIT_FLAG_RAY, SZ_HIT_LEVEL_SHIFT}
#import safezone::hooks::{sz_set_lod_level}
#import safezone::light::{SzLight}
#ifdef LOD
#import safezone::lod::{sz_lod_footprint, sz_lod_level, sz_lod_surface}
#endif
#import safezone::march::{sz_march}
#import safezone::march_common::{SzMarchParams, SzMarchResult}
#import safezone::ray::{SzCamera, sz_pixel_ray, sz_viewport_pixel}
#import safezone::shade::{SzDebugScales, sz_pixel_colour}
#import safezone::surface::{SzSurface}

// The viewer's prism shader: one host of the WGSL library (surface.wgsl,
// ray.wgsl, march*.wgsl, shade.wgsl). It uses the bindings, defines the
// library's texel hooks and the entry points: the bounding prism is
// rasterized and every fragment marches the ray of its own pixel centre (not
// interpolated varyings), computed exactly as Camera::pixel_ray on the CPU, so
// both backends march the same ray.
//
// Bindings (group 0): declared by the composer from the binding table,
// crates/view/src/wgsl/bindings.rs (numbers, types, which variants have them).

// Per-draw parameters. Twin of `Params` in crates/view/src/gpu/uniforms.rs
// (#[repr(C)], bytemuck): keep the field order, types and padding in sync —
// the naga test checks the WGSL layout against the Rust size and offsets.
struct Params {
    // Prism-local world → clip (rasterizing the prism, writing the hit depth):
    // the host's view·projection times the draw's model transform.
    view_proj: mat4x4<f32>,
    // Clip → prism-local world and the world → prism scaling (per-pixel rays).
    camera: SzCamera,
    // Map size, zone half-widths, depth.
    surface: SzSurface,
    // Samples, refinements, skips.
    march: SzMarchParams,
    // Light and material.
    light: SzLight,
    // Steps and depth debug-view scales.
    scales: SzDebugScales,
}

// The bindings (params, height_map, dilation_map, erosion_map, hits, cone_map,
// maxmip_map, material_map) are declared by the composer from the binding
// table in crates/view/src/wgsl/bindings.rs: only those the variant uses.

// The texel hooks (safezone::hooks, crates/view/shaders/hooks.wgsl) are the
// library's defaults over the viewer's bindings.

// The 8 prism corners are (x, y, z) ∈ {0,1}³ with index x | y<<1 | z<<2;
// 12 triangles, counter-clockwise seen from outside (right-handed axes).
const PRISM_INDEX = array<u32, 36>(
    4u, 6u, 2u, 4u, 2u, 0u, 1u, 3u, 7u, 1u, 7u, 5u, 1u, 5u, 4u, 1u, 4u, 0u,
    2u, 6u, 7u, 2u, 7u, 3u, 2u, 3u, 1u, 2u, 1u, 0u, 4u, 5u, 7u, 4u, 7u, 6u);

// The rasterized box is the prism grown by this much (prism units) on every
// side, so that pixels whose centre ray grazes the prism boundary are not
// lost to the rasterizer's edge rule; the ray clip decides, as on the CPU.
const PRISM_PAD: f32 = 1.0e-3;

// Prism coordinates → prism-local world (inverse of the diagonal world → prism scaling).
fn prism_to_world(p: vec3<f32>) -> vec3<f32> {
    return p / params.camera.prism_scale.xyz;
}

@vertex
fn vs_main(@builtin(vertex_index) vi: u32) -> @builtin(position) vec4<f32> {
    let i = PRISM_INDEX[vi];
    let corner = vec3<f32>(f32(i & 1u), f32((i >> 1u) & 1u), f32((i >> 2u) & 1u));
    let p = corner * (1.0 + 2.0 * PRISM_PAD) - vec3<f32>(PRISM_PAD);
    return params.view_proj * vec4<f32>(prism_to_world(p), 1.0);
}

#ifdef HIT_BUFFER
// One pixel of the hit buffer; twin of `GpuHit` in crates/view/src/gpu/uniforms.rs.
struct GpuHit {
    // Entry point E (xyz) and α_X (w), prism coordinates.
    entry: vec4<f32>,
    // Unit direction (xyz); the depth a hit writes (w; 0 for a miss).
    dir: vec4<f32>,
    // Hit parameter α (x) and hit point P (yzw); entry point and 0 for a miss.
    hit: vec4<f32>,
    // Height fetches, zone fetches, loop iterations, flags (SZ_HIT_FLAG_*,
    // the HIT_FLAG_* values of uniforms.rs written into the composed source).
    counts: vec4<u32>,
}

#endif
struct FragOut {
    @location(0) color: vec4<f32>,
#ifdef DEPTH_OUT
    @builtin(frag_depth) depth: f32,
#endif
}

// The depth a hit at prism point p writes: prism → prism-local world → clip,
// z/w clamped to [0, 1]. Twin of render::hit_depth.
fn hit_depth(p: vec3<f32>) -> f32 {
    let clip = params.view_proj * vec4<f32>(prism_to_world(p), 1.0);
    return clamp(clip.z / clip.w, 0.0, 1.0);
}

// With DEPTH_OUT the fragment writes the hit's depth (the rasterized depth is
// the prism's back face); the hit lies on the pixel's ray in front of that
// face, so the written depth is never farther than the rasterized one:
// conservative depth `less_equal` holds (CONSERVATIVE_DEPTH, where the device
// has SHADER_EARLY_DEPTH_TEST), `greater_equal` under reverse Z (REVERSE_Z:
// nearer is larger).
@fragment
#ifdef CONSERVATIVE_DEPTH
#ifdef REVERSE_Z
@early_depth_test(greater_equal)
#else
@early_depth_test(less_equal)
#endif
#endif
fn fs_main(@builtin(position) frag: vec4<f32>) -> FragOut {
    // frag.xy is the framebuffer pixel centre; relative to the viewport's
    // origin it is the image pixel centre (px + 0.5, py + 0.5), exactly.
    let cam = params.camera;
    let centre = sz_viewport_pixel(cam, frag.xy);
    let surf = params.surface;
    let r = sz_pixel_ray(cam, centre);
    var res = SzMarchResult(false, 0.0, r.entry, 0u, 0u, 0u, false);
#ifdef LOD
    // Twin of the level choice in render::trace_pixels (lod::pixel_level).
    var level = 0u;
    if r.valid {
        level = sz_lod_level(sz_lod_footprint(cam, centre, r.entry.z, surf.size), params.march.lod_scale, params.march.lod_levels);
        sz_set_lod_level(i32(level));
        res = sz_march(sz_lod_surface(surf, level), r, params.march);
        sz_set_lod_level(0);
    }
#else
    if r.valid {
        res = sz_march(surf, r, params.march);
    }
#endif
    var depth = 0.0;
    if res.hit {
        depth = hit_depth(res.point);
    }
#ifdef HIT_BUFFER
    let px = vec2<u32>(centre);
    var flags = 0u;
    if r.valid {
        flags |= SZ_HIT_FLAG_RAY;
    }
    if res.hit {
        flags |= SZ_HIT_FLAG_HIT;
    }
    if res.capped {
        flags |= SZ_HIT_FLAG_CAPPED;
    }
#ifdef LOD
    flags |= level << SZ_HIT_LEVEL_SHIFT;
#endif
    hits[px.y * u32(cam.viewport.z) + px.x] = GpuHit(
        vec4<f32>(r.entry, r.alpha_exit),
        vec4<f32>(r.dir, depth),
        vec4<f32>(res.alpha, res.point),
        vec4<u32>(res.height_fetches, res.zone_fetches, res.iterations, flags));
#endif
    var out: FragOut;
    if !res.hit {
#ifdef VIEW_STEPS
        if r.valid {
            out.color = sz_pixel_colour(res, r, surf, cam, params.light, params.scales, params.march, depth);
#ifdef DEPTH_OUT
            out.depth = frag.z;
#endif
            return out;
        }
#endif
#ifdef VIEW_HITS
        if r.valid {
            out.color = sz_pixel_colour(res, r, surf, cam, params.light, params.scales, params.march, depth);
#ifdef DEPTH_OUT
            out.depth = frag.z;
#endif
            return out;
        }
#endif
        discard;
    }
    out.color = sz_pixel_colour(res, r, surf, cam, params.light, params.scales, params.march, depth);
#ifdef DEPTH_OUT
    out.depth = depth;
#endif
    return out;
}
