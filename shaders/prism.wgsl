// Entry points: the bounding prism is rasterized and every fragment marches
// the ray of its own pixel centre (not interpolated varyings), computed
// exactly as Camera::pixel_ray on the CPU, so both backends march the same ray.

// The 8 prism corners are (x, y, z) ∈ {0,1}³ with index x | y<<1 | z<<2;
// 12 triangles, counter-clockwise seen from outside (right-handed axes).
const PRISM_INDEX = array<u32, 36>(
    4u, 6u, 2u, 4u, 2u, 0u, 1u, 3u, 7u, 1u, 7u, 5u, 1u, 5u, 4u, 1u, 4u, 0u,
    2u, 6u, 7u, 2u, 7u, 3u, 2u, 3u, 1u, 2u, 1u, 0u, 4u, 5u, 7u, 4u, 7u, 6u);

// The rasterized box is the prism grown by this much (prism units) on every
// side, so that pixels whose centre ray grazes the prism boundary are not
// lost to the rasterizer's edge rule; the ray clip decides, as on the CPU.
const PRISM_PAD: f32 = 1.0e-3;

// Prism coordinates → world (inverse of the diagonal world → prism scaling).
fn prism_to_world(p: vec3<f32>) -> vec3<f32> {
    return p / params.prism_scale.xyz;
}

@vertex
fn vs_main(@builtin(vertex_index) vi: u32) -> @builtin(position) vec4<f32> {
    let i = PRISM_INDEX[vi];
    let corner = vec3<f32>(f32(i & 1u), f32((i >> 1u) & 1u), f32((i >> 2u) & 1u));
    let p = corner * (1.0 + 2.0 * PRISM_PAD) - vec3<f32>(PRISM_PAD);
    return params.view_proj * vec4<f32>(prism_to_world(p), 1.0);
}

//#if HIT_BUFFER
// One pixel of the hit buffer; twin of `GpuHit` in crates/view/src/gpu/uniforms.rs.
struct GpuHit {
    // Entry point E (xyz) and α_X (w), prism coordinates.
    entry: vec4<f32>,
    // Unit direction (xyz); w unused.
    dir: vec4<f32>,
    // Hit parameter α (x) and hit point P (yzw); entry point and 0 for a miss.
    hit: vec4<f32>,
    // Height fetches, zone fetches, loop iterations, flags (HIT_FLAG_*).
    counts: vec4<u32>,
}

// Flags of GpuHit::counts.w; twins of the HIT_FLAG_* constants in uniforms.rs.
const HIT_FLAG_RAY: u32 = 1u;
const HIT_FLAG_HIT: u32 = 2u;
const HIT_FLAG_CAPPED: u32 = 4u;

@group(0) @binding(4) var<storage, read_write> hits: array<GpuHit>;
//#endif

struct FragOut {
    @location(0) color: vec4<f32>,
    @builtin(frag_depth) depth: f32,
}

@fragment
fn fs_main(@builtin(position) frag: vec4<f32>) -> FragOut {
    // frag.xy is the pixel centre (px + 0.5, py + 0.5), exactly representable.
    let r = pixel_ray(frag.xy);
    var res = MarchResult(false, 0.0, r.entry, 0u, 0u, 0u, false);
    if r.valid {
        res = march_method(r);
    }
//#if HIT_BUFFER
    let px = vec2<u32>(frag.xy);
    var flags = 0u;
    if r.valid {
        flags |= HIT_FLAG_RAY;
    }
    if res.hit {
        flags |= HIT_FLAG_HIT;
    }
    if res.capped {
        flags |= HIT_FLAG_CAPPED;
    }
    hits[px.y * u32(params.viewport.x) + px.x] = GpuHit(
        vec4<f32>(r.entry, r.alpha_exit),
        vec4<f32>(r.dir, 0.0),
        vec4<f32>(res.alpha, res.point),
        vec4<u32>(res.height_fetches, res.zone_fetches, res.iterations, flags));
//#endif
    var out: FragOut;
    if !res.hit {
//#if VIEW_STEPS
        if r.valid {
            out.color = shade_pixel(res, r);
            out.depth = frag.z;
            return out;
        }
//#endif
//#if VIEW_HITS
        if r.valid {
            out.color = shade_pixel(res, r);
            out.depth = frag.z;
            return out;
        }
//#endif
        discard;
    }
    out.color = shade_pixel(res, r);
    let clip = params.view_proj * vec4<f32>(prism_to_world(res.point), 1.0);
    out.depth = clamp(clip.z / clip.w, 0.0, 1.0);
    return out;
}
