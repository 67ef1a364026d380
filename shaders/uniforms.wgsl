// Per-frame parameters. Twin of `Params` in crates/view/src/gpu/uniforms.rs
// (#[repr(C)], bytemuck): keep the field order, types and padding in sync —
// the naga test checks the WGSL layout against the Rust size and offsets.
struct Params {
    // World → clip (rasterizing the prism, writing the hit depth).
    view_proj: mat4x4<f32>,
    // Clip → world (per-pixel rays; Camera::inv_view_proj).
    inv_view_proj: mat4x4<f32>,
    // Unit vector towards the light, world axes (xyz); w unused (shade::Light::dir).
    light_dir: vec4<f32>,
    // World → prism scaling (1, W/H, 1/depth); w unused.
    prism_scale: vec4<f32>,
    // Box half-widths δ of the dilation channels (first dil_channels used).
    dil_deltas: vec4<f32>,
    // Box half-widths δ of the erosion channels (first ero_channels used).
    ero_deltas: vec4<f32>,
    // Blinn-Phong: ambient, diffuse, specular weights, shininess (shade::Light).
    material: vec4<f32>,
    // Image size in pixels.
    viewport: vec2<f32>,
    // Map size W, H as f32 and as i32.
    map_size: vec2<f32>,
    map_size_i: vec2<i32>,
    // Depth debug view: the frame's α range (min, max), near white → far black.
    depth_range: vec2<f32>,
    // Samples per unit prism length (Δ = 1/samples).
    samples: f32,
    // Refinement iterations (relief: bisections, zones: secant steps).
    refine: u32,
    // Zone skips each way (Skips::budget) and whether the request exceeded the cap.
    skip_budget: u32,
    skip_over: u32,
    // Channels in use of the dilation and erosion maps.
    dil_channels: u32,
    ero_channels: u32,
    // Steps debug view: the frame's largest iteration count (≥ 1).
    steps_scale: f32,
    // Padding to the struct's 16-byte alignment.
    _pad: f32,
}

@group(0) @binding(0) var<uniform> params: Params;
