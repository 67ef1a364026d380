// The surface as the renderer reconstructs it. Twin of crates/view/src/surface.rs
// (keep in sync): heights bilinear from the stored texels (texel centres at
// (i + 0.5)/W), zone maps by nearest texel, indices resolved by the border mode
// (docs/design.md §1).
//
// Why the bilinear filter is done by hand from four textureLoad calls and not
// by a filtering sampler: the hardware filter computes its fractional weights in
// fixed point (8 bits of sub-texel precision on many GPUs, and the texel
// coordinate is itself snapped), so a sampled height differs from the CPU's
// f32 lerp by up to 1/512 of the height difference between neighbours. That
// moves hits by whole samples near silhouettes and breaks per-pixel agreement
// with the CPU reference (and the zone maps' guarantees, which are derived for
// the exact bilinear surface). Four loads cost more bandwidth but give the
// CPU's f32 arithmetic operation for operation. Unfiltered loads also let
// Rgba32Float textures be used without the FLOAT32_FILTERABLE feature.

// Heights (and, with NORMAL_MAP, biased normals in RGB, height in A).
@group(0) @binding(1) var height_map: texture_2d<f32>;
//#if DILATION
@group(0) @binding(2) var dilation_map: texture_2d<f32>;
//#endif
//#if EROSION
@group(0) @binding(3) var erosion_map: texture_2d<f32>;
//#endif

// Resolves texel index i on an axis of n texels by the border mode.
// Wrap: i.rem_euclid(n); clamp: clamp(i, 0, n - 1).
fn resolve_index(i: i32, n: i32) -> i32 {
//#if BORDER_WRAP
    let r = i % n;
    return select(r, r + n, r < 0);
//#else
    return clamp(i, 0, n - 1);
//#endif
}

// Stored height of texel (i, j), indices resolved by the border mode.
fn texel_height(i: i32, j: i32) -> f32 {
    let c = vec2<i32>(resolve_index(i, params.map_size_i.x), resolve_index(j, params.map_size_i.y));
//#if NORMAL_MAP
    return textureLoad(height_map, c, 0).a;
//#else
    return textureLoad(height_map, c, 0).r;
//#endif
}

// a + (b − a)·f, the CPU's lerp (not mix(), whose evaluation order is
// implementation-defined).
fn lerp(a: f32, b: f32, f: f32) -> f32 {
    return a + (b - a) * f;
}

// Bilinear height at (s, t); twin of Surface::height_bilinear.
fn height_bilinear(s: f32, t: f32) -> f32 {
    let x = s * params.map_size.x - 0.5;
    let y = t * params.map_size.y - 0.5;
    let x0 = floor(x);
    let y0 = floor(y);
    let fx = x - x0;
    let fy = y - y0;
    let i0 = i32(x0);
    let j0 = i32(y0);
    let h00 = texel_height(i0, j0);
    let h10 = texel_height(i0 + 1, j0);
    let h01 = texel_height(i0, j0 + 1);
    let h11 = texel_height(i0 + 1, j0 + 1);
    let top = lerp(h00, h10, fx);
    let bottom = lerp(h01, h11, fx);
    return lerp(top, bottom, fy);
}

// Texel nearest to (s, t) (zone-map lookup); twin of Surface::nearest_index.
fn zone_texel(s: f32, t: f32) -> vec2<i32> {
    let i = i32(floor(s * params.map_size.x));
    let j = i32(floor(t * params.map_size.y));
    return vec2<i32>(resolve_index(i, params.map_size_i.x), resolve_index(j, params.map_size_i.y));
}

