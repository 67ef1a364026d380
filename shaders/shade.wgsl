// Shading and debug views. Twin of crates/view/src/shade.rs (keep in sync).

// Colour of pixels whose loops reached a cap (any debug view and shaded).
const CAP_COLOUR: vec4<f32> = vec4<f32>(1.0, 0.0, 1.0, 1.0);

//#if NEEDS_NORMAL
// Unit surface normal at prism point p, world axes (s, t, up).
fn surface_normal(p: vec3<f32>) -> vec3<f32> {
//#if NORMAL_MAP
    return normal_from_map(p.x, p.y);
//#else
    // Central differences of the bilinear surface one texel apart (design §4).
    let ex = 1.0 / params.map_size.x;
    let ey = 1.0 / params.map_size.y;
    let depth = 1.0 / params.prism_scale.z;
    let gx = depth * params.map_size.x * (height_bilinear(p.x + ex, p.y) - height_bilinear(p.x - ex, p.y)) * 0.5;
    let gy = depth * params.map_size.x * (height_bilinear(p.x, p.y + ey) - height_bilinear(p.x, p.y - ey)) * 0.5;
    return normalize(vec3<f32>(-gx, -gy, 1.0));
//#endif
}
//#endif

// Colour of a hit.
fn shade_hit(res: MarchResult) -> vec4<f32> {
    if res.capped {
        return CAP_COLOUR;
    }
//#if VIEW_SHADED
    let n = surface_normal(res.point);
    let l = params.light_dir.xyz;
    let v = normalize(params.eye.xyz - prism_to_world(res.point));
    let hv = normalize(l + v);
    let diffuse = max(dot(n, l), 0.0);
    let spec = pow(max(dot(n, hv), 0.0), params.material.w);
    let c = params.albedo.rgb * (params.material.x + params.material.y * diffuse) + vec3<f32>(params.material.z * spec);
    return vec4<f32>(clamp(c, vec3<f32>(0.0), vec3<f32>(1.0)), 1.0);
//#endif
//#if VIEW_STEPS
    let g = clamp(f32(res.iterations) / params.steps_scale, 0.0, 1.0);
    return vec4<f32>(g, g, g, 1.0);
//#endif
//#if VIEW_DEPTH
    let g = clamp((res.alpha - params.depth_range.x) / (params.depth_range.y - params.depth_range.x), 0.0, 1.0);
    return vec4<f32>(g, g, g, 1.0);
//#endif
//#if VIEW_NORMAL
    let n = surface_normal(res.point);
    return vec4<f32>(n * 0.5 + 0.5, 1.0);
//#endif
//#if VIEW_HITS
    return vec4<f32>(1.0, 1.0, 1.0, 1.0);
//#endif
}
