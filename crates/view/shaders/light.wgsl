#define_import_path safezone::light


// The light, shared by shading (shade.wgsl) and shadow rays (shadow.wgsl).
// Twin of shade::Light and shade::facing.

// Light and material; twin of `SzLight` in crates/view/src/gpu/uniforms.rs
// (#[repr(C)], keep in sync), made from shade::Light.
struct SzLight {
    // Unit vector towards the light, world axes (xyz); w unused (Light::dir).
    dir: vec4<f32>,
    // Blinn-Phong: ambient, diffuse, specular weights, shininess.
    material: vec4<f32>,
    // Shadow rays: the light's prism direction (xyz, shadow::light_in_prism)
    // and the penumbra in prism units (w, 0 for hard shadows).
    shadow: vec4<f32>,
}

// (n·l)⁺; twin of shade::facing.
fn sz_facing(normal: vec3<f32>, light: SzLight) -> f32 {
    return max(dot(normal, light.dir.xyz), 0.0);
}
