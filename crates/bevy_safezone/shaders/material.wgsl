// bevy_safezone's material: the fragment (main pass) and prepass fragment of
// `ExtendedMaterial<StandardMaterial, SafezoneExtension>`. The mesh is the top
// of the displacement prism (height 1 of the bundle lies on the mesh, height 0
// `depth` quad widths below it, along the side the uv frame faces); each
// fragment marches the bundle with the library's marcher (`sz_march`, the
// method chosen by the shader defs of `view::wgsl::ShaderVariant::defines`),
// then hands the hit's uv and position to StandardMaterial's PBR inputs and
// writes the hit's depth. The same marching code runs in the prepass and the
// shadow passes (PREPASS_PIPELINE), so the depth prepass, SSAO and the shadow
// maps see the displaced surface.
//
// The prism frame comes from the screen-space derivatives of the world
// position and the uv (exact for any mesh whose uv is affine on each
// triangle, such as planes and boxes): P_u = ∂P/∂u, P_v = ∂P/∂v, up =
// normalize(P_v × P_u) (the library's (s, t, up) frame is left-handed: image
// row 0 at t = 0), height axis up · depth · |P_u|.

#import safezone::march::sz_march
#import safezone::march_common::SzMarchParams
#import safezone::ray::sz_prism_entry_exit
#import safezone::surface::{SzSurface, sz_resolve_index}
#import safezone::hooks::height_map
#import safezone::constants::SZ_PRISM_FLOOR
#import bevy_pbr::mesh_view_bindings::view

#ifdef PREPASS_PIPELINE
// Not `bevy_pbr::prepass_io::VertexOutput`: importing prepass_io composes its
// `FragmentOutput`, an empty struct in a depth-only prepass, which a
// validating composer (Bevy's in debug builds) refuses. This is its twin
// (Bevy 0.19.1 prepass_io.wgsl, same locations).
#import bevy_pbr::prepass_bindings::previous_view_uniforms
struct VertexOutput {
    @builtin(position) position: vec4<f32>,
#ifdef VERTEX_UVS_A
    @location(0) uv: vec2<f32>,
#endif
#ifdef VERTEX_UVS_B
    @location(1) uv_b: vec2<f32>,
#endif
#ifdef NORMAL_PREPASS_OR_DEFERRED_PREPASS
    @location(2) world_normal: vec3<f32>,
#ifdef VERTEX_TANGENTS
    @location(3) world_tangent: vec4<f32>,
#endif
#endif
    @location(4) world_position: vec4<f32>,
#ifdef MOTION_VECTOR_PREPASS
    @location(5) previous_world_position: vec4<f32>,
#endif
#ifdef UNCLIPPED_DEPTH_ORTHO_EMULATION
    @location(6) unclipped_depth: f32,
#endif
#ifdef VERTEX_OUTPUT_INSTANCE_INDEX
    @location(7) instance_index: u32,
#endif
#ifdef VERTEX_COLORS
    @location(8) color: vec4<f32>,
#endif
#ifdef VISIBILITY_RANGE_DITHER
    @location(9) @interpolate(flat) visibility_range_dither: i32,
#endif
}
#else
#import bevy_pbr::forward_io::VertexOutput
#import bevy_pbr::pbr_fragment::pbr_input_from_standard_material
#import bevy_pbr::pbr_functions::{alpha_discard, apply_pbr_lighting, main_pass_post_lighting_processing}
#import bevy_pbr::pbr_types::STANDARD_MATERIAL_FLAGS_UNLIT_BIT
#endif

// Twin of `SafezoneUniform` in src/material.rs.
struct SafezoneMaterial {
    surface: SzSurface,
    march: SzMarchParams,
    // Tiles of a tiled uv a ray may cross (1: uv is one tile, [0, 1]²).
    max_tiles: u32,
    // SZ_FLAG_* bits.
    flags: u32,
    // The depth scale the material applies to the bundle's depth (normals
    // are tilted to match).
    depth_scale: f32,
    _pad: u32,
}

// Keep the StandardMaterial's normal (its normal map or the mesh normal)
// instead of the bundle's.
const SZ_FLAG_KEEP_NORMAL: u32 = 1u;
// uv is tiled: prism coordinates are fract(uv), rays cross into neighbours.
const SZ_FLAG_TILED: u32 = 2u;

@group(#{MATERIAL_BIND_GROUP}) @binding(100) var<uniform> sz_material: SafezoneMaterial;

// What one fragment's march found.
struct SzDisplaced {
    hit: bool,
    // The hit's uv (tile included) and world position.
    uv: vec2<f32>,
    world_position: vec3<f32>,
    // The bundle's normal at the hit, in world space.
    world_normal: vec3<f32>,
    // The hit's NDC depth in the current view.
    depth: f32,
}

// The bundle's normal at prism (s, t): bilinear over the four texels (as the
// heights), 2v − 1, in (s, t, up) axes.
fn sz_normal_at(s: f32, t: f32) -> vec3<f32> {
    let surf = sz_material.surface;
    let x = s * surf.size.x - 0.5;
    let y = t * surf.size.y - 0.5;
    let x0 = floor(x);
    let y0 = floor(y);
    let fx = x - x0;
    let fy = y - y0;
    let i0 = sz_resolve_index(i32(x0), surf.size_i.x);
    let i1 = sz_resolve_index(i32(x0) + 1, surf.size_i.x);
    let j0 = sz_resolve_index(i32(y0), surf.size_i.y);
    let j1 = sz_resolve_index(i32(y0) + 1, surf.size_i.y);
    let n00 = textureLoad(height_map, vec2<i32>(i0, j0), 0).xyz;
    let n10 = textureLoad(height_map, vec2<i32>(i1, j0), 0).xyz;
    let n01 = textureLoad(height_map, vec2<i32>(i0, j1), 0).xyz;
    let n11 = textureLoad(height_map, vec2<i32>(i1, j1), 0).xyz;
    let n = mix(mix(n00, n10, fx), mix(n01, n11, fx), fy) * 2.0 - 1.0;
    return n;
}

// Marches the fragment at `world_position` with mesh uv `uv`; the
// derivatives are taken here, so call it in uniform control flow.
fn sz_displace(world_position: vec3<f32>, uv: vec2<f32>) -> SzDisplaced {
    var out: SzDisplaced;
    out.hit = false;
    let dpx = dpdx(world_position);
    let dpy = dpdy(world_position);
    let dux = dpdx(uv);
    let duy = dpdy(uv);
    let det = dux.x * duy.y - dux.y * duy.x;
    if det == 0.0 {
        return out;
    }
    // dP = P_u du + P_v dv on both screen axes, solved for P_u and P_v.
    let pu = (duy.y * dpx - dux.y * dpy) / det;
    let pv = (dux.x * dpy - duy.x * dpx) / det;
    let up = normalize(cross(pv, pu));
    let nd = up * (sz_material.surface.depth * length(pu));
    // World → prism: the inverse of the basis (P_u, P_v, nd).
    let c0 = cross(pv, nd);
    let det3 = dot(pu, c0);
    if !(abs(det3) > 0.0) {
        return out;
    }
    let r0 = c0 / det3;
    let r1 = cross(nd, pu) / det3;
    let r2 = cross(pu, pv) / det3;
    // Perspective: from the eye; orthographic (directional shadows): along
    // the view's forward axis.
    let ortho = view.clip_from_view[3].w == 1.0;
    let dir_w = select(world_position - view.world_position, -view.world_from_view[2].xyz, ortho);
    let d = vec3<f32>(dot(r0, dir_w), dot(r1, dir_w), dot(r2, dir_w));

    let tiled = (sz_material.flags & SZ_FLAG_TILED) != 0u;
    var tile = select(vec2<f32>(0.0), floor(uv), tiled);
    var o = vec3<f32>(uv - tile, 1.0);
    let tiles = max(sz_material.max_tiles, 1u);
    for (var k = 0u; k < tiles; k++) {
        let r = sz_prism_entry_exit(o, d);
        if !r.valid {
            break;
        }
        let res = sz_march(sz_material.surface, r, sz_material.march);
        if res.hit {
            let p = res.point;
            out.hit = true;
            out.uv = p.xy + tile;
            out.world_position = world_position + (out.uv.x - uv.x) * pu
                + (out.uv.y - uv.y) * pv + (p.z - 1.0) * nd;
            let n = sz_normal_at(p.x, p.y);
            let s = sz_material.depth_scale;
            let nw = (n.x * s) * normalize(pu) + (n.y * s) * normalize(pv) + n.z * up;
            out.world_normal = normalize(nw);
            let clip = view.clip_from_world * vec4<f32>(out.world_position, 1.0);
            out.depth = clip.z / clip.w;
            return out;
        }
        if !tiled {
            break;
        }
        // Left through a side wall: continue in the neighbouring tile.
        let e = r.entry + r.alpha_exit * r.dir;
        var step = vec2<f32>(0.0);
        if e.x >= 1.0 && r.dir.x > 0.0 {
            step.x = 1.0;
        } else if e.x <= 0.0 && r.dir.x < 0.0 {
            step.x = -1.0;
        }
        if e.y >= 1.0 && r.dir.y > 0.0 {
            step.y = 1.0;
        } else if e.y <= 0.0 && r.dir.y < 0.0 {
            step.y = -1.0;
        }
        if (step.x == 0.0 && step.y == 0.0) || e.z <= SZ_PRISM_FLOOR {
            break;
        }
        tile += step;
        o = vec3<f32>(e.xy - step, e.z);
    }
    return out;
}

#ifdef PREPASS_PIPELINE

struct SzPrepassOutput {
#ifdef NORMAL_PREPASS
    @location(0) normal: vec4<f32>,
#endif
#ifdef MOTION_VECTOR_PREPASS
    @location(1) motion_vector: vec2<f32>,
#endif
    @builtin(frag_depth) frag_depth: f32,
}

@fragment
fn fragment(in: VertexOutput) -> SzPrepassOutput {
    var out: SzPrepassOutput;
#ifdef VERTEX_UVS_A
    let d = sz_displace(in.world_position.xyz, in.uv);
    if !d.hit {
        discard;
    }
    out.frag_depth = d.depth;
#ifdef NORMAL_PREPASS
    out.normal = vec4<f32>(d.world_normal * 0.5 + vec3<f32>(0.5), 1.0);
#endif
#ifdef MOTION_VECTOR_PREPASS
    // The hit moves with the mesh point it was marched from.
    let prev = in.previous_world_position.xyz + (d.world_position - in.world_position.xyz);
    let c = view.unjittered_clip_from_world * vec4<f32>(d.world_position, 1.0);
    let pc = previous_view_uniforms.clip_from_world * vec4<f32>(prev, 1.0);
    out.motion_vector = (c.xy / c.w - pc.xy / pc.w) * vec2<f32>(0.5, -0.5);
#endif
#else
    out.frag_depth = in.position.z;
#endif
    return out;
}

#else

struct SzFragmentOutput {
    @location(0) color: vec4<f32>,
    @builtin(frag_depth) frag_depth: f32,
}

@fragment
fn fragment(in: VertexOutput, @builtin(front_facing) is_front: bool) -> SzFragmentOutput {
    var out: SzFragmentOutput;
#ifdef VERTEX_UVS_A
    let d = sz_displace(in.world_position.xyz, in.uv);
    // StandardMaterial's inputs at the hit: its textures read at the hit's
    // uv, lighting and shadows at the hit's position.
    var vin = in;
    vin.uv = d.uv;
    vin.world_position = vec4<f32>(d.world_position, 1.0);
    vin.position.z = d.depth;
    if (sz_material.flags & SZ_FLAG_KEEP_NORMAL) == 0u {
        vin.world_normal = d.world_normal;
    }
    var pbr_input = pbr_input_from_standard_material(vin, is_front);
    if (sz_material.flags & SZ_FLAG_KEEP_NORMAL) == 0u {
        pbr_input.N = d.world_normal;
    }
    pbr_input.material.base_color = alpha_discard(pbr_input.material, pbr_input.material.base_color);
    // As Bevy's pbr.wgsl: unlit materials show their base colour.
    var color = pbr_input.material.base_color;
    if (pbr_input.material.flags & STANDARD_MATERIAL_FLAGS_UNLIT_BIT) == 0u {
        color = apply_pbr_lighting(pbr_input);
    }
    color = main_pass_post_lighting_processing(pbr_input, color);
    if !d.hit {
        discard;
    }
    out.color = color;
    out.frag_depth = d.depth;
#else
    // No uv: nothing to march.
    out.color = vec4<f32>(1.0, 0.0, 1.0, 1.0);
    out.frag_depth = in.position.z;
#endif
    return out;
}

#endif
