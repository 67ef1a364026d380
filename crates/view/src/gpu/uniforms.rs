//! `#[repr(C)]` twins of the WGSL structs the host writes or reads.
//!
//! Keep in sync with `shaders/uniforms.wgsl` (`Params`) and `shaders/prism.wgsl`
//! (`GpuHit`): same fields, same order, same types. `tests/shaders_naga.rs`
//! compares the WGSL layouts (naga's offsets and sizes) with these structs, so
//! a drift fails a plain `cargo test`.

use bytemuck::{Pod, Zeroable};

/// What the colour target shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DebugView {
    /// Blinn-Phong shading.
    Shaded,
    /// Loop iterations, black to white.
    Steps,
    /// Hit parameter α, black to white over a range.
    Depth,
    /// Surface normal as colour.
    Normal,
    /// Hit pixels white.
    Hits,
}

impl DebugView {
    /// Every view (for tests that cover every variant).
    pub const ALL: [DebugView; 5] = [
        DebugView::Shaded,
        DebugView::Steps,
        DebugView::Depth,
        DebugView::Normal,
        DebugView::Hits,
    ];

    /// The name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            DebugView::Shaded => "shaded",
            DebugView::Steps => "steps",
            DebugView::Depth => "depth",
            DebugView::Normal => "normal",
            DebugView::Hits => "hits",
        }
    }
}

/// Per-frame parameters. Twin of `struct Params` in `shaders/uniforms.wgsl`
/// (keep in sync; field comments there).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct Params {
    /// World → clip, column-major.
    pub view_proj: [[f32; 4]; 4],
    /// Clip → world, column-major.
    pub inv_view_proj: [[f32; 4]; 4],
    /// Unit vector towards the light (world), w unused.
    pub light_dir: [f32; 4],
    /// World → prism scaling `(1, W/H, 1/depth)`, w unused.
    pub prism_scale: [f32; 4],
    /// Dilation channel half-widths δ.
    pub dil_deltas: [f32; 4],
    /// Erosion channel half-widths δ.
    pub ero_deltas: [f32; 4],
    /// Blinn-Phong ambient, diffuse, specular weights and shininess.
    pub material: [f32; 4],
    /// Image size in pixels.
    pub viewport: [f32; 2],
    /// Map size as f32.
    pub map_size: [f32; 2],
    /// Map size as i32.
    pub map_size_i: [i32; 2],
    /// Depth view range of α.
    pub depth_range: [f32; 2],
    /// Samples per unit prism length.
    pub samples: f32,
    /// Refinement iterations.
    pub refine: u32,
    /// Zone skips each way.
    pub skip_budget: u32,
    /// 1 when more skips were requested than the cap.
    pub skip_over: u32,
    /// Dilation channels in use.
    pub dil_channels: u32,
    /// Erosion channels in use.
    pub ero_channels: u32,
    /// Steps view: iterations mapped to white.
    pub steps_scale: f32,
    /// Padding (WGSL struct alignment).
    pub _pad: f32,
}

/// Flag of [`GpuHit::counts`]`[3]`: the pixel's ray meets the prism.
pub const HIT_FLAG_RAY: u32 = 1;
/// Flag: the method reports a hit.
pub const HIT_FLAG_HIT: u32 = 2;
/// Flag: a loop reached its cap.
pub const HIT_FLAG_CAPPED: u32 = 4;

/// One pixel of the hit buffer. Twin of `struct GpuHit` in `shaders/prism.wgsl`
/// (keep in sync). A pixel the prism does not cover stays zero (no flags).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuHit {
    /// Entry point (xyz) and α_X (w).
    pub entry: [f32; 4],
    /// Unit direction (xyz).
    pub dir: [f32; 4],
    /// α (x) and the hit point (yzw).
    pub hit: [f32; 4],
    /// Height fetches, zone fetches, iterations, flags.
    pub counts: [u32; 4],
}
