//! CPU renderer: one ray per pixel through [`crate::march`], rayon-parallel
//! over pixels, shaded with [`crate::shade`] or drawn as a debug view.
//!
//! Deterministic: every pixel is computed independently and collected in
//! pixel order, so the bytes do not depend on the thread count. Debug views
//! that normalize by a frame maximum take it after all pixels are known.

use rayon::prelude::*;

use crate::camera::{prism_ray, stu_normal_to_world, world_to_prism, Camera};
use crate::exact::ExactTracer;
use crate::march::{exact_result, march, MarchParams, MarchResult, Method};
use crate::shade::{
    default_albedo, facing, height_normals, normal_at, normalize, shade_lit, to_srgb8, Light,
    Shadows,
};
use crate::Surface;

/// What the image shows instead of the shaded surface.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DebugView {
    /// Loop iterations per pixel, black → red → yellow → white, scaled to the frame maximum.
    Steps,
    /// The depth the hit writes (`clip.z/clip.w` of the hit point, the
    /// fragment's `frag_depth`), near white → far black, scaled to the
    /// frame's range of it.
    Depth,
    /// Normal at the hit, `(n + 1)/2` as RGB.
    Normal,
    /// White: hit; grey: ray in the prism but no hit; black: outside; red: a loop cap was reached.
    Hits,
    /// Difference to the exact hit: green (≤ 1e-6) through yellow to red (≥ 1e-1) on a log scale of
    /// `|α − α_exact|`; magenta: missed an exact hit; cyan: hit where the exact ray misses.
    Error,
}

impl DebugView {
    /// Every view.
    pub const ALL: [DebugView; 5] = [
        DebugView::Steps,
        DebugView::Depth,
        DebugView::Normal,
        DebugView::Hits,
        DebugView::Error,
    ];

    /// The name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            DebugView::Steps => "steps",
            DebugView::Depth => "depth",
            DebugView::Normal => "normal",
            DebugView::Hits => "hits",
            DebugView::Error => "error",
        }
    }

    /// The name of an optional view (`None` is `shaded`).
    pub fn name_of(view: Option<DebugView>) -> &'static str {
        view.map_or("shaded", DebugView::name)
    }
}

/// How the steps and depth views map values to grey levels. The CPU renderer
/// takes them from the frame it draws ([`DebugScales::of_hits`]); the GPU,
/// which draws every pixel at once, is given them (the offscreen host measures
/// them from a first pass's hit buffer; the window keeps them fixed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DebugScales {
    /// Steps view: the iteration count drawn white (≥ 1).
    pub steps: f32,
    /// Depth view: the range of the hits' written depth ([`HitRecord::depth`])
    /// drawn white to black (`lo < hi`, else all white).
    pub depth: [f32; 2],
}

impl Default for DebugScales {
    fn default() -> Self {
        DebugScales {
            steps: 1.0,
            depth: [0.0, 0.0],
        }
    }
}

impl DebugScales {
    /// The scales of a frame: its largest iteration count (at least 1) and the
    /// range of the written depth over its hits (`[0, 0]` without hits).
    pub fn of_hits(hits: &[HitRecord]) -> DebugScales {
        let steps = hits.iter().map(|h| h.iterations).max().unwrap_or(0).max(1) as f32;
        let (lo, hi) = hits
            .iter()
            .filter(|h| h.hit && h.depth.is_finite())
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), h| {
                (a.min(h.depth), b.max(h.depth))
            });
        DebugScales {
            steps,
            depth: if lo <= hi { [lo, hi] } else { [0.0, 0.0] },
        }
    }
}

impl std::str::FromStr for DebugView {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "steps" => Ok(DebugView::Steps),
            "depth" => Ok(DebugView::Depth),
            "normal" => Ok(DebugView::Normal),
            "hits" => Ok(DebugView::Hits),
            "error" => Ok(DebugView::Error),
            o => Err(format!(
                "unknown debug view `{o}` (expected steps, depth, normal, hits or error)"
            )),
        }
    }
}

/// Everything one CPU frame needs besides the surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderConfig {
    /// Placed camera (its width/height are the image size).
    pub camera: Camera,
    /// Marching method.
    pub method: Method,
    /// Marcher parameters.
    pub params: MarchParams,
    /// Light and material.
    pub light: Light,
    /// Debug view, or `None` for the shaded image.
    pub debug: Option<DebugView>,
}

impl RenderConfig {
    /// The light in the frame the surface is marched and shaded in: the
    /// host's world light brought into the tile's frame by the camera's model
    /// transform ([`Camera::local_dir`]; the light itself without one).
    pub fn local_light(&self) -> Light {
        Light {
            dir: self.camera.local_dir(self.light.dir),
            ..self.light
        }
    }
}

/// Flag of a GPU hit-buffer pixel (`gpu::uniforms::GpuHit::counts[3]`, and
/// the mesh walk's `GpuMeshHit`): the pixel's ray meets the prism (shell).
pub const HIT_FLAG_RAY: u32 = 1;
/// Flag: the method reports a hit.
pub const HIT_FLAG_HIT: u32 = 2;
/// Flag: a loop reached its cap.
pub const HIT_FLAG_CAPPED: u32 = 4;
/// The marched mip level is stored in the flags from this bit up (with `LOD`;
/// [`HitRecord::level`]).
pub const HIT_LEVEL_SHIFT: u32 = 8;

/// Per-pixel result, in prism coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HitRecord {
    /// Whether the pixel's ray meets the prism at all.
    pub in_prism: bool,
    /// Whether the method reports a hit.
    pub hit: bool,
    /// Entry point `E` (NaN when the ray misses the prism).
    pub entry: [f32; 3],
    /// Unit direction (NaN when the ray misses the prism).
    pub dir: [f32; 3],
    /// Hit parameter, NaN for a miss.
    pub alpha: f32,
    /// Hit point, NaN for a miss.
    pub point: [f32; 3],
    /// Height fetches.
    pub height_fetches: u32,
    /// Zone fetches.
    pub zone_fetches: u32,
    /// Loop iterations.
    pub iterations: u32,
    /// A loop cap was reached.
    pub capped: bool,
    /// Depth the hit writes: `clip.z/clip.w` of the hit point mapped through
    /// the camera's `view_proj`, clamped to `[0, 1]` ([`hit_depth`]); NaN for
    /// a miss.
    pub depth: f32,
    /// The mip level the ray marched (0 without level of detail; design §12).
    pub level: u32,
}

impl HitRecord {
    /// Height plus zone fetches.
    pub fn fetches(&self) -> u32 {
        self.height_fetches + self.zone_fetches
    }

    fn outside() -> HitRecord {
        let n = f32::NAN;
        HitRecord {
            in_prism: false,
            hit: false,
            entry: [n; 3],
            dir: [n; 3],
            alpha: n,
            point: [n; 3],
            height_fetches: 0,
            zone_fetches: 0,
            iterations: 0,
            capped: false,
            depth: n,
            level: 0,
        }
    }

    fn from_result(ray: &crate::PrismRay, r: &MarchResult, depth: f32, level: u32) -> HitRecord {
        let n = f32::NAN;
        HitRecord {
            in_prism: true,
            hit: r.hit,
            entry: ray.entry,
            dir: ray.dir,
            alpha: if r.hit { r.alpha } else { n },
            point: if r.hit { r.point } else { [n; 3] },
            height_fetches: r.height_fetches,
            zone_fetches: r.zone_fetches,
            iterations: r.iterations,
            capped: r.capped,
            depth: if r.hit { depth } else { n },
            level,
        }
    }
}

/// The depth a hit at prism point `p` writes: prism → prism-local world
/// (`p / scale`, componentwise), then `view_proj` (column-major), then
/// `clamp(z/w, 0, 1)`. The same f32 operations as `prism.wgsl`'s fragment.
pub fn hit_depth(view_proj: &[[f32; 4]; 4], scale: [f32; 3], p: [f32; 3]) -> f32 {
    let q = [p[0] / scale[0], p[1] / scale[1], p[2] / scale[2], 1.0];
    let row = |r: usize| {
        view_proj[0][r] * q[0]
            + view_proj[1][r] * q[1]
            + view_proj[2][r] * q[2]
            + view_proj[3][r] * q[3]
    };
    (row(2) / row(3)).clamp(0.0, 1.0)
}

/// What every per-pixel record says whatever the geometry it was traced
/// over — the quad's [`HitRecord`] (prism-space entry, direction and hit),
/// a mesh's [`crate::mesh::trace::MeshHit`] (world hit, triangle,
/// barycentrics): summaries, images and counts are written once against it.
pub trait PixelHit {
    /// The ray meets the volume marched: the prism (quad) or the shell (mesh).
    fn in_volume(&self) -> bool;
    /// The method reports a hit.
    fn is_hit(&self) -> bool;
    /// Height fetches.
    fn height_fetches(&self) -> u32;
    /// Zone (and other runtime-map) fetches.
    fn zone_fetches(&self) -> u32;
    /// Loop iterations.
    fn iterations(&self) -> u32;
    /// A loop cap was reached.
    fn is_capped(&self) -> bool;
}

impl PixelHit for HitRecord {
    fn in_volume(&self) -> bool {
        self.in_prism
    }
    fn is_hit(&self) -> bool {
        self.hit
    }
    fn height_fetches(&self) -> u32 {
        self.height_fetches
    }
    fn zone_fetches(&self) -> u32 {
        self.zone_fetches
    }
    fn iterations(&self) -> u32 {
        self.iterations
    }
    fn is_capped(&self) -> bool {
        self.capped
    }
}

/// A rendered frame: the image and one record per pixel, of the quad
/// ([`HitRecord`], the default) or of a mesh
/// ([`crate::mesh::trace::MeshFrame`] = `Frame<MeshHit>`).
#[derive(Debug, Clone, PartialEq)]
pub struct Frame<H = HitRecord> {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Per-pixel results, row-major from the top-left pixel.
    pub hits: Vec<H>,
    /// 8-bit sRGB RGBA, row-major from the top-left pixel.
    pub rgba: Vec<u8>,
}

/// The range of depths a hit can write under `camera`: the min and max of
/// [`hit_depth`] over the prism's 8 corners (the prism is convex and the
/// projection's depth is monotone along every ray in front of the eye), for
/// hosts that draw the depth view with fixed scales (the window).
pub fn prism_depth_range(camera: &Camera, surface: &Surface) -> [f32; 2] {
    let Ok(vp) = camera.view_proj() else {
        return [0.0, 1.0];
    };
    let scale = world_to_prism(surface.width, surface.height, surface.depth);
    let (mut lo, mut hi) = (1.0f32, 0.0f32);
    for c in 0..8 {
        let p = [(c & 1) as f32, ((c >> 1) & 1) as f32, ((c >> 2) & 1) as f32];
        let z = hit_depth(&vp, scale, p);
        lo = lo.min(z);
        hi = hi.max(z);
    }
    if lo < hi {
        [lo, hi]
    } else {
        [0.0, 1.0]
    }
}

impl<H: PixelHit> Frame<H> {
    /// Pixels whose ray met the volume, hits, mean height and zone fetches
    /// over the former, and capped pixels among them.
    pub fn counts(&self) -> FrameCounts {
        let inside: Vec<&H> = self.hits.iter().filter(|h| h.in_volume()).collect();
        let n = inside.len().max(1) as f64;
        FrameCounts {
            in_volume: inside.len(),
            hits: inside.iter().filter(|h| h.is_hit()).count(),
            // `+ 0.0`: an empty f64 sum is −0.0, printed "-0.00".
            mean_fetches: (
                inside
                    .iter()
                    .map(|h| h.height_fetches() as f64)
                    .sum::<f64>()
                    / n
                    + 0.0,
                inside.iter().map(|h| h.zone_fetches() as f64).sum::<f64>() / n + 0.0,
            ),
            capped: inside.iter().filter(|h| h.is_capped()).count(),
        }
    }
}

/// What [`Frame::counts`] counts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameCounts {
    /// Pixels whose ray met the prism or shell.
    pub in_volume: usize,
    /// Pixels with a hit.
    pub hits: usize,
    /// Mean height and zone fetches over the pixels in the volume.
    pub mean_fetches: (f64, f64),
    /// Pixels in the volume where a loop cap was reached.
    pub capped: usize,
}

impl Frame {
    /// The depth buffer the frame leaves: [`HitRecord::depth`] of every hit,
    /// 1 (the clear value) elsewhere, row-major.
    pub fn depth_buffer(&self) -> Vec<f32> {
        self.hits
            .iter()
            .map(|h| if h.hit { h.depth } else { 1.0 })
            .collect()
    }
}

/// Marches every pixel's ray with `method` (exact: one tracer for the frame).
/// With `params.lod` and a method that [uses it](Method::uses_lod), each
/// pixel marches the level [`crate::lod::pixel_level`] picks
/// ([`Surface::level`]; level 0 where the surface has no levels).
pub fn trace_pixels(
    surface: &Surface,
    camera: &Camera,
    method: Method,
    params: &MarchParams,
) -> Vec<HitRecord> {
    let (w, h) = (camera.width, camera.height);
    let scale = world_to_prism(surface.width, surface.height, surface.depth);
    let tracer = (method == Method::Exact).then(|| ExactTracer::new(surface));
    let view_proj = camera.view_proj().ok();
    let lod = params.lod.filter(|_| method.uses_lod());
    (0..w as usize * h as usize)
        .into_par_iter()
        .map(|i| {
            let (px, py) = ((i % w as usize) as u32, (i / w as usize) as u32);
            let (o, d) = camera.pixel_ray(px, py, w, h);
            let Some(ray) = prism_ray(scale, o, d) else {
                return HitRecord::outside();
            };
            let level = match &lod {
                Some(l) => crate::lod::pixel_level(
                    camera,
                    scale,
                    px,
                    py,
                    ray.entry[2],
                    [surface.width, surface.height],
                    surface.level_count(),
                    l,
                ),
                None => 0,
            };
            let r = match &tracer {
                Some(t) => exact_result(&ray, &t.trace(&ray)),
                None => march(surface.level(level), &ray, method, params),
            };
            let depth = match &view_proj {
                Some(vp) if r.hit => hit_depth(vp, scale, r.point),
                _ => f32::NAN,
            };
            HitRecord::from_result(&ray, &r, depth, level)
        })
        .collect()
}

/// Error view: neither the method nor the exact tracer hits (CPU only).
const BACKGROUND: [u8; 4] = [28, 30, 38, 255];

/// A pixel without a hit in the shaded, depth and normal views, in the prism
/// or not: the GPU discards such fragments and the offscreen target is
/// cleared to opaque black, so the CPU paints them the same (design §8,
/// "Misses").
pub const MISS: [u8; 4] = [0, 0, 0, 255];

fn ramp(x: f32) -> [u8; 4] {
    // Black → red → yellow → white.
    let x = x.clamp(0.0, 1.0) * 3.0;
    let r = x.min(1.0);
    let g = (x - 1.0).clamp(0.0, 1.0);
    let b = (x - 2.0).clamp(0.0, 1.0);
    [
        (r * 255.0 + 0.5) as u8,
        (g * 255.0 + 0.5) as u8,
        (b * 255.0 + 0.5) as u8,
        255,
    ]
}

/// Renders one frame on the CPU. The `Error` view also traces the exact
/// ground truth for every pixel.
pub fn render_cpu(surface: &Surface, cfg: &RenderConfig) -> Frame {
    let cam = &cfg.camera;
    let hits = trace_pixels(surface, cam, cfg.method, &cfg.params);
    let exact = (cfg.debug == Some(DebugView::Error)).then(|| {
        if cfg.method == Method::Exact {
            hits.clone()
        } else {
            trace_pixels(surface, cam, Method::Exact, &cfg.params)
        }
    });
    // Shading is level 0's at the hit's (s, t) with or without LOD (design
    // §12): only the march uses the level.
    let computed;
    let normals: &[[f32; 3]] = match &surface.normals {
        Some(n) => n,
        None => {
            computed = height_normals(surface);
            &computed
        }
    };
    let scale = world_to_prism(surface.width, surface.height, surface.depth);
    let scales = DebugScales::of_hits(&hits);
    let max_iter = scales.steps;
    let [amin, amax] = scales.depth;
    let rgba: Vec<u8> = hits
        .par_iter()
        .enumerate()
        .flat_map_iter(|(i, h)| {
            let px = match cfg.debug {
                _ if !h.in_prism => MISS,
                Some(DebugView::Hits) => {
                    if h.capped {
                        [255, 0, 0, 255]
                    } else if h.hit {
                        [255, 255, 255, 255]
                    } else {
                        [96, 96, 96, 255]
                    }
                }
                Some(DebugView::Steps) => ramp(h.iterations as f32 / max_iter),
                Some(DebugView::Depth) if h.hit => {
                    let x = if amax > amin {
                        (h.depth - amin) / (amax - amin)
                    } else {
                        0.0
                    };
                    let v = ((1.0 - x) * 255.0 + 0.5) as u8;
                    [v, v, v, 255]
                }
                Some(DebugView::Normal) if h.hit => {
                    let n = normal_at(surface, normals, h.point[0], h.point[1]);
                    let c = |v: f32| ((v * 0.5 + 0.5) * 255.0 + 0.5) as u8;
                    [c(n[0]), c(n[1]), c(n[2]), 255]
                }
                Some(DebugView::Error) => {
                    let e = &exact.as_ref().expect("exact traced for the error view")[i];
                    match (h.hit, e.hit) {
                        (true, true) => {
                            let err = (h.alpha - e.alpha).abs().max(1e-6);
                            let x = (err.log10() + 6.0) / 5.0;
                            let x = x.clamp(0.0, 1.0);
                            [
                                (x.min(0.5) * 2.0 * 255.0 + 0.5) as u8,
                                ((1.0 - (x - 0.5).max(0.0) * 2.0) * 255.0) as u8,
                                0,
                                255,
                            ]
                        }
                        (false, true) => [255, 0, 255, 255],
                        (true, false) => [0, 255, 255, 255],
                        (false, false) => BACKGROUND,
                    }
                }
                _ if !h.hit => MISS,
                Some(DebugView::Depth) | Some(DebugView::Normal) => MISS,
                None => {
                    let c = shaded_colour(surface, normals, cfg, h, scale);
                    [to_srgb8(c[0]), to_srgb8(c[1]), to_srgb8(c[2]), 255]
                }
            };
            px
        })
        .collect();
    Frame {
        width: cam.width,
        height: cam.height,
        hits,
        rgba,
    }
}

/// Linear RGB of a hit in the shaded view: the normal at the hit, the albedo
/// (the surface's material map, else the built-in one), the light's
/// visibility ([`hit_visibility`]). Twin of the `VIEW_SHADED` part of
/// `sz_pixel_colour`.
fn shaded_colour(
    surface: &Surface,
    normals: &[[f32; 3]],
    cfg: &RenderConfig,
    h: &HitRecord,
    scale: [f32; 3],
) -> [f32; 3] {
    let light = &cfg.local_light();
    let n = stu_normal_to_world(normal_at(surface, normals, h.point[0], h.point[1]));
    // View vector: the prism direction back in world units, reversed.
    let dw = normalize([
        -h.dir[0] / scale[0],
        -h.dir[1] / scale[1],
        -h.dir[2] / scale[2],
    ]);
    let (albedo, shininess) = match &surface.material {
        Some(m) => m.albedo_shininess(surface.border, h.point[0], h.point[1], light.shininess),
        None => (default_albedo(h.point[2]), light.shininess),
    };
    let vis = hit_visibility(surface, cfg, h, n);
    shade_lit(n, dw, light, albedo, shininess, vis)
}

/// The light's visibility at a hit with world shading normal `n`: 1 without
/// shadows; 0 where the hit faces away from the light (`n·l ≤ 0`: attached
/// shadow, where the visibility multiplies nothing, so no ray is traced);
/// else the shadow ray's ([`crate::shadow::shadow_visibility`]).
pub fn hit_visibility(surface: &Surface, cfg: &RenderConfig, h: &HitRecord, n: [f32; 3]) -> f32 {
    if cfg.light.shadows == Shadows::Off {
        return 1.0;
    }
    if facing(n, &cfg.local_light()) <= 0.0 {
        return 0.0;
    }
    crate::shadow::shadow_visibility(
        surface,
        h.point,
        &cfg.local_light(),
        cfg.method,
        &cfg.params,
    )
    .visibility
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::CameraSpec;
    use crate::march::Skips;
    use crate::Border;

    fn scene() -> (Surface, RenderConfig) {
        let hs: Vec<f32> = (0..16 * 16)
            .map(|i| (((i * 37) % 11) as f32) / 10.0)
            .collect();
        let s = Surface::from_heights(16, 16, Border::Wrap, hs, 0.1);
        let spec = CameraSpec::Orbit {
            angle_deg: 40.0,
            azimuth_deg: -90.0,
            distance: 2.0,
            fov_deg: 35.0,
        };
        let camera = Camera::new(&spec, 16, 16, 0.1, 24, 16).unwrap();
        let cfg = RenderConfig {
            camera,
            method: Method::Linear,
            params: MarchParams::new(64.0, 4, Skips::Count(0)).unwrap(),
            light: Light::default(),
            debug: None,
        };
        (s, cfg)
    }

    #[test]
    fn frame_matches_per_pixel_marching() {
        let (s, cfg) = scene();
        let f = render_cpu(&s, &cfg);
        assert_eq!(f.rgba.len(), 24 * 16 * 4);
        assert!(f.hits.iter().any(|h| h.hit), "the prism is in view");
        let scale = world_to_prism(16, 16, 0.1);
        for (i, h) in f.hits.iter().enumerate() {
            let (o, d) = cfg
                .camera
                .pixel_ray((i % 24) as u32, (i / 24) as u32, 24, 16);
            match prism_ray(scale, o, d) {
                None => assert!(!h.in_prism),
                Some(r) => {
                    let m = march(&s, &r, Method::Linear, &cfg.params);
                    assert_eq!(m.hit, h.hit);
                    if m.hit {
                        assert_eq!(m.alpha, h.alpha);
                    } else {
                        assert!(h.alpha.is_nan());
                    }
                }
            }
        }
    }

    #[test]
    fn debug_scales_of_a_frame() {
        let (s, cfg) = scene();
        let f = render_cpu(&s, &cfg);
        let d = DebugScales::of_hits(&f.hits);
        let max = f.hits.iter().map(|h| h.iterations).max().unwrap();
        assert_eq!(d.steps, max.max(1) as f32);
        let hit_depths: Vec<f32> = f.hits.iter().filter(|h| h.hit).map(|h| h.depth).collect();
        assert!(hit_depths.len() > 1);
        assert!(d.depth[0] < d.depth[1]);
        assert!(hit_depths
            .iter()
            .all(|&a| d.depth[0] <= a && a <= d.depth[1]));
        assert!(hit_depths.contains(&d.depth[0]) && hit_depths.contains(&d.depth[1]));
        assert_eq!(DebugScales::of_hits(&[]), DebugScales::default());
    }

    #[test]
    fn depth_is_the_projected_hit_point() {
        let (s, cfg) = scene();
        let f = render_cpu(&s, &cfg);
        let vp = cfg.camera.view_proj().unwrap();
        let scale = world_to_prism(16, 16, 0.1);
        let buf = f.depth_buffer();
        for (i, h) in f.hits.iter().enumerate() {
            if h.hit {
                assert_eq!(h.depth, hit_depth(&vp, scale, h.point));
                assert!(h.depth > 0.0 && h.depth < 1.0, "{}", h.depth);
                assert_eq!(buf[i], h.depth);
            } else {
                assert!(h.depth.is_nan());
                assert_eq!(buf[i], 1.0);
            }
        }
        // Depth grows along a ray: the entry point projects nearer than the hit.
        let h = f.hits.iter().find(|h| h.hit && h.alpha > 0.01).unwrap();
        assert!(hit_depth(&vp, scale, h.entry) < h.depth);
    }

    #[test]
    fn deterministic_across_thread_counts() {
        let (s, mut cfg) = scene();
        cfg.debug = Some(DebugView::Steps);
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let a = one.install(|| render_cpu(&s, &cfg));
        let b = render_cpu(&s, &cfg);
        assert_eq!(a.rgba, b.rgba);
    }
}
