//! `#[repr(C)]` twins of the WGSL structs the host writes or reads, and the
//! conversion of a [`RenderConfig`] into them ([`Params::new`]).
//!
//! Keep in sync with the WGSL (same fields, same order, same types):
//! [`SzCamera`] with `shaders/ray.wgsl`, [`SzSurface`] with
//! `shaders/surface.wgsl`, [`SzMarchParams`] with `shaders/march.wgsl`,
//! [`SzLight`] and [`SzDebugScales`] with `shaders/shade.wgsl`, [`Params`] and
//! [`GpuHit`] with `shaders/prism.wgsl`. `tests/view/shaders_naga.rs` compares
//! the WGSL layouts (naga's offsets and sizes) with these structs, so a drift
//! fails a plain `cargo test`.

use bytemuck::{Pod, Zeroable};

use super::GpuError;
use crate::camera::world_to_prism;
use crate::march::MarchParams;
use crate::render::{DebugScales, RenderConfig};
use crate::shade::Light;

/// The per-pixel part of a camera. Twin of `struct SzCamera` in `shaders/ray.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct SzCamera {
    /// Clip → prism-local world (`Camera::inv_view_proj`), column-major.
    pub inv_view_proj: [[f32; 4]; 4],
    /// World → prism scaling `(1, −W/H, 1/depth)` ([`world_to_prism`]), w unused.
    pub prism_scale: [f32; 4],
    /// The host's viewport rectangle in framebuffer pixels: origin (xy,
    /// [`crate::camera::Camera::viewport_origin`]) and the image size (zw).
    pub viewport: [f32; 4],
    /// The NDC depths the pixel rays are unprojected from (xy,
    /// [`crate::camera::Camera::ray_ndc`]); zw unused.
    pub ray_ndc: [f32; 4],
}

pub use crate::wgsl::UNIFORM_LAYOUT;

impl SzCamera {
    /// The GPU form of `c` with the world → prism scaling `prism_scale`.
    pub fn of(c: &crate::camera::Camera, prism_scale: [f32; 3]) -> SzCamera {
        let k = prism_scale;
        SzCamera {
            inv_view_proj: c.inv_view_proj,
            prism_scale: [k[0], k[1], k[2], 1.0],
            viewport: [
                c.viewport_origin[0],
                c.viewport_origin[1],
                c.width as f32,
                c.height as f32,
            ],
            ray_ndc: [c.ray_ndc[0], c.ray_ndc[1], 0.0, 0.0],
        }
    }
}

/// The scalars of a surface. Twin of `struct SzSurface` in `shaders/surface.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct SzSurface {
    /// Dilation channel half-widths δ.
    pub dil_deltas: [f32; 4],
    /// Erosion channel half-widths δ.
    pub ero_deltas: [f32; 4],
    /// Map size as f32.
    pub size: [f32; 2],
    /// Map size as i32.
    pub size_i: [i32; 2],
    /// Dilation channels in use.
    pub dil_channels: u32,
    /// Erosion channels in use.
    pub ero_channels: u32,
    /// Prism height relative to the quad width.
    pub depth: f32,
    /// Padding (WGSL struct alignment).
    pub _pad: f32,
}

impl SzSurface {
    /// The scalars of `surface`.
    pub fn of(surface: &crate::Surface) -> SzSurface {
        let deltas = |m: Option<&crate::ZoneMap>| {
            let mut a = [0.0f32; 4];
            let d = m.map(|m| m.deltas.as_slice()).unwrap_or_default();
            for (k, &x) in d.iter().take(4).enumerate() {
                a[k] = x;
            }
            (a, d.len().min(4) as u32)
        };
        let (dil_deltas, dil_channels) = deltas(surface.dilation.as_ref());
        let (ero_deltas, ero_channels) = deltas(surface.erosion.as_ref());
        SzSurface {
            dil_deltas,
            ero_deltas,
            size: [surface.width as f32, surface.height as f32],
            size_i: [surface.width as i32, surface.height as i32],
            dil_channels,
            ero_channels,
            depth: surface.depth,
            _pad: 0.0,
        }
    }
}

/// Marcher parameters. Twin of `struct SzMarchParams` in `shaders/march.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct SzMarchParams {
    /// Samples per unit prism length.
    pub samples: f32,
    /// Refinement iterations (as asked for; the shader clamps like the CPU).
    pub refine: u32,
    /// Zone skips each way ([`crate::march::Skips::budget`]).
    pub skip_budget: u32,
    /// 1 when more skips were requested than the cap.
    pub skip_over: u32,
    /// Zones' probes between samples, gate factor ([`crate::march::ZoneMode::probes`]).
    pub zone_gate: f32,
    /// Zones' probes between samples, chain length ([`crate::march::ZoneMode::probes`]).
    pub zone_chain: u32,
    /// Level of detail (with the `LOD` define; design §12): the levels in
    /// the uploaded chains ([`crate::Surface::level_count`]; written by the
    /// renderer, 0 here). Also pads `Params` to its next member's alignment.
    pub lod_levels: u32,
    /// Level of detail: the bias factor `f32(2^B)` ([`crate::lod::Lod::scale`];
    /// 1 without LOD).
    pub lod_scale: f32,
}

impl SzMarchParams {
    /// The GPU form of `p` (validated once, by [`MarchParams::new`]).
    pub fn of(p: &MarchParams) -> SzMarchParams {
        let (skip_budget, skip_over) = p.skips.budget();
        let (zone_gate, zone_chain) = p.zone_mode.probes();
        SzMarchParams {
            samples: p.samples,
            refine: p.refine,
            skip_budget,
            skip_over: skip_over as u32,
            zone_gate,
            zone_chain,
            lod_levels: 0,
            lod_scale: p.lod.map_or(1.0, |l| l.scale()),
        }
    }
}

/// Light and material. Twin of `struct SzLight` in `shaders/shade.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct SzLight {
    /// Unit vector towards the light (world), w unused.
    pub dir: [f32; 4],
    /// Blinn-Phong ambient, diffuse, specular weights and shininess.
    pub material: [f32; 4],
    /// Shadow rays: the light's prism direction (xyz,
    /// [`crate::shadow::light_in_prism`]) and the penumbra in prism units (w,
    /// [`crate::shadow::shadow_params`]; 0 for hard shadows).
    pub shadow: [f32; 4],
}

impl SzLight {
    /// The GPU form of `l`, without the shadow part (see [`SzLight::for_surface`]).
    pub fn of(l: &Light) -> SzLight {
        SzLight {
            dir: [l.dir[0], l.dir[1], l.dir[2], 0.0],
            material: [l.ambient, l.diffuse, l.specular, l.shininess],
            shadow: [0.0; 4],
        }
    }

    /// The GPU form of `cfg`'s light over a `width × height` surface at
    /// `depth`, with the shadow rays' direction and penumbra computed by the
    /// CPU's own functions.
    pub fn for_surface(cfg: &RenderConfig, width: usize, height: usize, depth: f32) -> SzLight {
        let l = &cfg.local_light();
        let mut out = SzLight::of(l);
        let scale = world_to_prism(width, height, depth);
        let dir = crate::shadow::light_in_prism(scale, l.dir);
        let pen = if l.shadows == crate::shade::Shadows::Soft && l.penumbra > 0.0 {
            crate::shadow::penumbra_in_prism(scale, l.dir, l.penumbra)
        } else {
            0.0
        };
        out.shadow = [dir[0], dir[1], dir[2], pen];
        out
    }
}

/// Debug-view scales. Twin of `struct SzDebugScales` in `shaders/shade.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct SzDebugScales {
    /// Depth view: the α range drawn white to black.
    pub depth_range: [f32; 2],
    /// Steps view: iterations mapped to white (≥ 1).
    pub steps: f32,
    /// Padding (WGSL struct alignment).
    pub _pad: f32,
}

impl SzDebugScales {
    /// The GPU form of `s` (steps at least 1).
    pub fn of(s: &DebugScales) -> SzDebugScales {
        SzDebugScales {
            depth_range: s.depth,
            steps: s.steps.max(1.0),
            _pad: 0.0,
        }
    }
}

/// Per-draw parameters (one uniform slot per draw). Twin of `struct Params`
/// in `shaders/prism.wgsl` (keep in sync; field comments there).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct Params {
    /// Prism-local world → clip, column-major ([`crate::camera::Camera::view_proj`]).
    pub view_proj: [[f32; 4]; 4],
    /// Per-pixel rays.
    pub camera: SzCamera,
    /// The surface's scalars.
    pub surface: SzSurface,
    /// Samples, refinements, skips.
    pub march: SzMarchParams,
    /// Light and material.
    pub light: SzLight,
    /// Debug-view scales.
    pub scales: SzDebugScales,
}

impl Params {
    /// The uniform block of one draw of `surface` (its scalars, [`SzSurface::of`])
    /// with `cfg` (its camera already the tile's, see
    /// [`crate::camera::Camera::with_model`]) and `scales`.
    pub fn new(
        surface: &SzSurface,
        cfg: &RenderConfig,
        scales: &DebugScales,
    ) -> Result<Params, GpuError> {
        let c = &cfg.camera;
        let view_proj = c
            .view_proj()
            .map_err(|_| GpuError::Params("camera matrix is singular".into()))?;
        let (w, h) = (surface.size_i[0] as usize, surface.size_i[1] as usize);
        let k = world_to_prism(w, h, surface.depth);
        Ok(Params {
            view_proj,
            camera: SzCamera::of(c, k),
            surface: *surface,
            march: SzMarchParams::of(&cfg.params),
            light: SzLight::for_surface(cfg, w, h, surface.depth),
            scales: SzDebugScales::of(scales),
        })
    }
}

// The flags of `GpuHit::counts[3]` (defined beside the CPU's hit records,
// shared with the mesh walk's CPU twin, which builds without the GPU layer).
pub use crate::render::{HIT_FLAG_CAPPED, HIT_FLAG_HIT, HIT_FLAG_RAY, HIT_LEVEL_SHIFT};

/// One pixel of the hit buffer. Twin of `struct GpuHit` in `shaders/prism.wgsl`
/// (keep in sync). A pixel the prism does not cover stays zero (no flags).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuHit {
    /// Entry point (xyz) and α_X (w).
    pub entry: [f32; 4],
    /// Unit direction (xyz) and, for a hit, the depth it writes (w).
    pub dir: [f32; 4],
    /// α (x) and the hit point (yzw).
    pub hit: [f32; 4],
    /// Height fetches, zone fetches, iterations, flags.
    pub counts: [u32; 4],
}

/// The CPU's [`crate::render::HitRecord`] of one hit-buffer pixel (NaN where the CPU has NaN).
pub fn hit_record(g: &GpuHit) -> crate::render::HitRecord {
    let n = f32::NAN;
    let flags = g.counts[3];
    let in_prism = flags & HIT_FLAG_RAY != 0;
    let hit = flags & HIT_FLAG_HIT != 0;
    crate::render::HitRecord {
        in_prism,
        hit,
        entry: if in_prism {
            [g.entry[0], g.entry[1], g.entry[2]]
        } else {
            [n; 3]
        },
        dir: if in_prism {
            [g.dir[0], g.dir[1], g.dir[2]]
        } else {
            [n; 3]
        },
        alpha: if hit { g.hit[0] } else { n },
        point: if hit {
            [g.hit[1], g.hit[2], g.hit[3]]
        } else {
            [n; 3]
        },
        height_fetches: g.counts[0],
        zone_fetches: g.counts[1],
        iterations: g.counts[2],
        capped: flags & HIT_FLAG_CAPPED != 0,
        depth: if hit { g.dir[3] } else { n },
        level: flags >> HIT_LEVEL_SHIFT,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{Camera, CameraSpec};
    use crate::march::{MarchParams, Method, Skips, ZoneMode, MAX_SKIPS};
    use crate::{Border, Surface, ZoneMap};

    #[test]
    fn params_of_a_config() {
        let mut s = Surface::from_heights(8, 4, Border::Clamp, vec![0.5; 32], 0.2);
        s.dilation = Some(ZoneMap::new(8, 4, &[0.125f32, 0.25], vec![[1.0; 4]; 32]).unwrap());
        let spec = CameraSpec::Orbit {
            angle_deg: 30.0,
            azimuth_deg: -90.0,
            distance: 2.0,
            fov_deg: 40.0,
        };
        let camera = Camera::new(&spec, 8, 4, 0.2, 20, 10).unwrap();
        let cfg = RenderConfig {
            camera,
            method: Method::Zones,
            params: MarchParams::new(50.0, 3, Skips::UntilNoProgress).unwrap(),
            light: Light::default(),
            debug: None,
        };
        let p = Params::new(&SzSurface::of(&s), &cfg, &DebugScales::default()).unwrap();
        let k = world_to_prism(8, 4, 0.2);
        assert_eq!(p.camera.prism_scale, [k[0], k[1], k[2], 1.0]);
        assert!(p.camera.prism_scale[1] < 0.0, "the y mirror");
        assert_eq!(p.camera.inv_view_proj, camera.inv_view_proj);
        assert_eq!(p.view_proj, camera.view_proj().unwrap());
        assert_eq!(p.camera.viewport, [0.0, 0.0, 20.0, 10.0]);
        assert_eq!(p.camera.ray_ndc, [0.0, 1.0, 0.0, 0.0]);
        assert_eq!(
            (p.surface.size, p.surface.size_i, p.surface.depth),
            ([8.0, 4.0], [8, 4], 0.2)
        );
        assert_eq!(p.surface.dil_deltas, [0.125, 0.25, 0.0, 0.0]);
        assert_eq!((p.surface.dil_channels, p.surface.ero_channels), (2, 0));
        assert_eq!(
            p.march,
            SzMarchParams {
                samples: 50.0,
                refine: 3,
                skip_budget: MAX_SKIPS,
                skip_over: 1,
                zone_gate: ZoneMode::default().probes().0,
                zone_chain: ZoneMode::default().probes().1,
                lod_levels: 0,
                lod_scale: 1.0,
            }
        );
        assert_eq!(p.scales.steps, 1.0);
        // A singular camera is a parameter error, not a panic.
        let mut bad = cfg;
        bad.camera.inv_view_proj = [[0.0; 4]; 4];
        assert!(matches!(
            Params::new(&SzSurface::of(&s), &bad, &DebugScales::default()),
            Err(GpuError::Params(_))
        ));
    }
}
