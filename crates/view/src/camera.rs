//! Camera: orbit or look-at, a perspective projection, and the per-pixel ray
//! in world and prism coordinates (`docs/design.md` §1).
//!
//! World space (right-handed, `Z` up): the base quad spans `x ∈ [0, 1]`,
//! `y ∈ [−H/W, 0]` — the image's top-left corner at the origin, rows running
//! towards −y (`y = −t·H/W`) — and world height `= z·depth`. The image's row
//! order makes (s, t, z) a left-handed frame, so this mirror is what lets a
//! proper-rotation camera (right × up = back) show the map as the image file
//! shows it: seen from straight above at the default azimuth (−90°, camera on
//! the −y side, screen up = +y) `s` runs right and row 0 is at the top.
//! The mirror is in `world_to_prism` (a negative y scale), so every prism
//! quantity is unchanged; normals in (s, t, up) axes become world normals by
//! negating their t component, and the rasterized prism's winding flips.
//!
//! # Per-pixel op order (the WGSL twins `sz_unproject` and `sz_pixel_ray` in `shaders/ray.wgsl` replicate it)
//!
//! 1. `nx = ((px + 0.5)/w)·2 − 1`, `ny = 1 − ((py + 0.5)/h)·2` (f32, in that order).
//! 2. `a = M·(nx, ny, 0, 1)`, `b = M·(nx, ny, 1, 1)` with `M = inv_view_proj`
//!    column-major (`M[c]` is column `c`) and each row summed left to right:
//!    `v_r = M[0][r]·nx + M[1][r]·ny + M[2][r]·z + M[3][r]`.
//! 3. `near = a.xyz / a.w`, `far = b.xyz / b.w` (three divisions each).
//! 4. World ray: `origin = near`, `dir = far − near`.
//! 5. Prism ray: `origin·k`, `dir·k` componentwise with `k = prism_scale =
//!    (1, −W/H, 1/depth)` (computed once: `-(W as f32 / H as f32)`, `1.0 / depth`),
//!    then [`PrismRay::clip`] (normalizes `dir`, slab test).
//!
//! The projection maps depth to `[0, 1]` (wgpu convention) with near plane at
//! `distance/100` and far plane at `100·distance`: anything closer to the eye
//! than the near plane is not rendered.
//!
//! # Ranges (the same rule for the CPU and the GPU, `docs/design.md` §1)
//!
//! Both backends unproject with the same f32 `inv_view_proj`, so a camera is
//! refused where that f32 arithmetic is not sound rather than rendered
//! differently: the field of view must lie from [`MIN_FOV_DEG`] (inclusive)
//! to 180 degrees (exclusive), the eye must be [`MIN_DISTANCE`] to
//! [`MAX_DISTANCE`] quad widths from the prism centre (orbit `distance`, or
//! `|eye − centre|` for a look-at), and the depth must lie from [`MIN_DEPTH`]
//! to [`MAX_DEPTH`] (inclusive; beyond
//! them the prism coordinates of the eye, ≈ distance/depth, or their squares
//! in the slab clip overflow f32, and the near plane falls below f32
//! resolution of the eye's coordinates). A matrix that still does not invert
//! or round to finite f32 is [`CameraError::Overflow`].

// `!(a > b)` is deliberate throughout: it is true when either side is NaN,
// so a NaN can never pass a guard.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::PrismRay;

/// Smallest field of view, degrees (module docs, "Ranges").
pub const MIN_FOV_DEG: f32 = 0.1;
/// Smallest distance of the eye from the prism centre, quad widths.
pub const MIN_DISTANCE: f32 = 0.01;
/// Largest distance of the eye from the prism centre, quad widths.
pub const MAX_DISTANCE: f32 = 1e4;
/// Smallest displacement depth the camera accepts, quad widths: mapgen's
/// (one range for both tools; a bundle mapgen builds the viewer can show).
pub const MIN_DEPTH: f32 = mapgen::MIN_DEPTH;
/// Largest displacement depth the camera accepts, quad widths: mapgen's.
pub const MAX_DEPTH: f32 = mapgen::MAX_DEPTH;

/// Bad camera parameters (the caller's fault).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CameraError {
    /// Field of view outside `[MIN_FOV_DEG, 180)` degrees.
    #[error("field of view must be in [0.1, 180) degrees, got {0:?}")]
    Fov(f32),
    /// Eye distance from the prism centre outside `[MIN_DISTANCE, MAX_DISTANCE]`.
    #[error(
        "camera distance from the prism centre must be in [0.01, 10000] quad widths, got {0:?}"
    )]
    Distance(f32),
    /// Depth outside `[MIN_DEPTH, MAX_DEPTH]`: the f32 camera maths would
    /// overflow or lose the map.
    #[error(
        "depth {0:?} is outside [1e-6, 10000] quad widths: the f32 camera maths would overflow"
    )]
    Depth(f32),
    /// The view and projection matrices do not invert, or not to finite f32.
    #[error("the camera maths overflows f32 (depth {depth:?}, eye {distance:?} quad widths from the prism centre)")]
    Overflow {
        /// Depth of the map.
        depth: f32,
        /// Eye distance from the prism centre.
        distance: f64,
    },
    /// Angle from the normal outside `[0, 180]` degrees.
    #[error("angle from the normal must be in [0, 180] degrees, got {0:?}")]
    Angle(f32),
    /// A non-finite value.
    #[error("camera parameter `{0}` is not finite")]
    NotFinite(&'static str),
    /// Eye and target coincide.
    #[error("look-at eye and target coincide")]
    Degenerate,
    /// Image size zero.
    #[error("image size must be at least 1x1, got {0}x{1}")]
    Size(u32, u32),
}

/// How the camera is placed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CameraSpec {
    /// Orbit around the prism centre, world `(0.5, −0.5·H/W, depth/2)`.
    Orbit {
        /// Angle between the view direction and the surface normal, degrees (0 = straight down).
        angle_deg: f32,
        /// Azimuth of the eye around the normal, degrees from +x towards +y.
        azimuth_deg: f32,
        /// Distance from the eye to the prism centre, in quad widths.
        distance: f32,
        /// Vertical field of view, degrees.
        fov_deg: f32,
    },
    /// Eye and target in world coordinates.
    LookAt {
        /// Eye position.
        eye: [f32; 3],
        /// Point looked at.
        target: [f32; 3],
        /// Vertical field of view, degrees.
        fov_deg: f32,
    },
}

impl CameraSpec {
    /// Checks what does not need the map: finite values, the angle in
    /// `[0, 180]`, an orbit's distance in `[MIN_DISTANCE, MAX_DISTANCE]`, the
    /// field of view in `[MIN_FOV_DEG, 180)`, a look-at's eye and target
    /// apart. [`Camera::new`] checks these and the rest (depth, a look-at's
    /// distance from the prism centre, the matrices).
    pub fn check(&self) -> Result<(), CameraError> {
        let fov = match *self {
            CameraSpec::Orbit {
                angle_deg,
                azimuth_deg,
                distance,
                fov_deg,
            } => {
                let th = check(angle_deg, "angle")?;
                check(azimuth_deg, "azimuth")?;
                let dist = check(distance, "distance")?;
                if !(0.0..=180.0).contains(&th) {
                    return Err(CameraError::Angle(angle_deg));
                }
                if !(MIN_DISTANCE..=MAX_DISTANCE).contains(&dist) {
                    return Err(CameraError::Distance(distance));
                }
                fov_deg
            }
            CameraSpec::LookAt {
                eye,
                target,
                fov_deg,
            } => {
                for v in eye {
                    check(v, "eye")?;
                }
                for v in target {
                    check(v, "target")?;
                }
                if eye == target {
                    return Err(CameraError::Degenerate);
                }
                fov_deg
            }
        };
        let fov = check(fov, "fov")?;
        if !(MIN_FOV_DEG..180.0).contains(&fov) {
            return Err(CameraError::Fov(fov));
        }
        Ok(())
    }
}

/// A placed camera for one image size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Eye position (world).
    pub eye: [f32; 3],
    /// Inverse of projection·view, column-major (`m[c][r]`), f32.
    pub inv_view_proj: [[f32; 4]; 4],
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Host world directions → this camera's (the tile's) world directions,
    /// column-major 3×3: the linear part of `model⁻¹` of
    /// [`Camera::with_model`] (the identity for a camera placed in the tile's
    /// own world). Lights are given in the host's world and brought into the
    /// tile's frame with it ([`Camera::local_dir`]).
    pub light_to_local: [[f32; 3]; 3],
    /// The NDC depths of the two points each pixel's ray is unprojected from
    /// (`[near, far]` of the projection: `[0, 1]` for [`Camera::new`]'s; a
    /// reverse-Z projection's near plane is at 1; an infinite far plane is
    /// replaced by a finite depth close to it, [`Camera::from_matrices`]).
    pub ray_ndc: [f32; 2],
    /// Where the image's top-left pixel lies in the host's render target
    /// (framebuffer pixels; the host's viewport rectangle is `origin`,
    /// `width × height`). Only the GPU layer reads it: the CPU renders the
    /// viewport's `width × height` image.
    pub viewport_origin: [f32; 2],
}

/// NDC depth standing in for an infinite far plane at depth 0 (reverse Z):
/// the point `10⁶` near-plane distances from the eye.
pub const INFINITE_FAR_REVERSE: f32 = 1.0e-6;
/// NDC depth standing in for an infinite far plane at depth 1: `1 − 2⁻²⁰`,
/// about `10⁶` near-plane distances from the eye.
pub const INFINITE_FAR_STANDARD: f32 = 1.0 - 1.0 / 1_048_576.0;

/// The 3×3 identity (column-major).
pub const IDENTITY3: [[f32; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

fn check(v: f32, name: &'static str) -> Result<f32, CameraError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(CameraError::NotFinite(name))
    }
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn normalize(a: [f64; 3]) -> [f64; 3] {
    let l = dot(a, a).sqrt();
    [a[0] / l, a[1] / l, a[2] / l]
}

/// Inverse of a column-major 4×4 matrix (`m[c][r]`) by Gauss–Jordan with
/// partial pivoting; `None` when a pivot is below 1e-300 or NaN (singular or
/// not finite). Used for the camera's `inv_view_proj`, its GPU `view_proj`
/// ([`Camera::view_proj`]) and model transforms ([`Camera::with_model`]).
pub fn invert4(m: [[f64; 4]; 4]) -> Option<[[f64; 4]; 4]> {
    // Work row-major: a[r][c] = m[c][r], augmented with the identity.
    let mut a = [[0.0f64; 8]; 4];
    for (r, row) in a.iter_mut().enumerate() {
        for c in 0..4 {
            row[c] = m[c][r];
        }
        row[4 + r] = 1.0;
    }
    for col in 0..4 {
        let piv = (col..4).max_by(|&x, &y| a[x][col].abs().total_cmp(&a[y][col].abs()))?;
        if !(a[piv][col].abs() > 1e-300) {
            return None;
        }
        a.swap(col, piv);
        let p = a[col][col];
        for v in a[col].iter_mut() {
            *v /= p;
        }
        let pivot_row = a[col];
        for (r, row) in a.iter_mut().enumerate() {
            let f = row[col];
            if r != col && f != 0.0 {
                for (v, p) in row.iter_mut().zip(pivot_row) {
                    *v -= f * p;
                }
            }
        }
    }
    let mut out = [[0.0f64; 4]; 4];
    for (c, col) in out.iter_mut().enumerate() {
        for (r, v) in col.iter_mut().enumerate() {
            *v = a[r][4 + c];
        }
    }
    Some(out)
}

/// Product `a·b` of column-major 4×4 matrices.
pub fn mul4(a: [[f64; 4]; 4], b: [[f64; 4]; 4]) -> [[f64; 4]; 4] {
    let mut o = [[0.0f64; 4]; 4];
    for (c, col) in o.iter_mut().enumerate() {
        for (r, v) in col.iter_mut().enumerate() {
            *v = (0..4).map(|k| a[k][r] * b[c][k]).sum();
        }
    }
    o
}

impl Camera {
    /// Places a camera for a `map_width × map_height` map of `depth` and an
    /// image of `width × height` pixels.
    pub fn new(
        spec: &CameraSpec,
        map_width: usize,
        map_height: usize,
        depth: f32,
        width: u32,
        height: u32,
    ) -> Result<Camera, CameraError> {
        let centre = [
            0.5f64,
            -0.5 * map_height as f64 / map_width as f64,
            0.5 * depth as f64,
        ];
        Camera::about(spec, centre, depth, width, height)
    }

    /// A camera whose orbit (and look-at distance check) is about `centre`
    /// (world) rather than the quad's prism centre: for meshes, whose centre
    /// does not move with the displacement depth (a thicker shell must be
    /// seen through the same pixel rays as a thinner one). `depth` is checked
    /// as by [`Camera::new`].
    pub fn about(
        spec: &CameraSpec,
        centre: [f64; 3],
        depth: f32,
        width: u32,
        height: u32,
    ) -> Result<Camera, CameraError> {
        if width == 0 || height == 0 {
            return Err(CameraError::Size(width, height));
        }
        spec.check()?;
        if !(MIN_DEPTH..=MAX_DEPTH).contains(&depth) {
            return Err(CameraError::Depth(depth));
        }
        if centre.iter().any(|c| !c.is_finite()) {
            return Err(CameraError::NotFinite("centre"));
        }
        let (eye, back, right, fov) = match *spec {
            CameraSpec::Orbit {
                angle_deg,
                azimuth_deg,
                distance,
                fov_deg,
            } => {
                let th = check(angle_deg, "angle")? as f64;
                let ph = check(azimuth_deg, "azimuth")? as f64;
                let dist = check(distance, "distance")? as f64;
                if !(0.0..=180.0).contains(&th) {
                    return Err(CameraError::Angle(angle_deg));
                }
                if !(MIN_DISTANCE as f64..=MAX_DISTANCE as f64).contains(&dist) {
                    return Err(CameraError::Distance(distance));
                }
                let (th, ph) = (th.to_radians(), ph.to_radians());
                // Back vector (towards the eye) and the azimuth tangent; at θ = 0
                // the tangent still fixes the roll, so there is no singularity.
                let back = [th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()];
                let right = [-ph.sin(), ph.cos(), 0.0];
                let eye = [
                    centre[0] + dist * back[0],
                    centre[1] + dist * back[1],
                    centre[2] + dist * back[2],
                ];
                (eye, back, right, fov_deg)
            }
            CameraSpec::LookAt {
                eye,
                target,
                fov_deg,
            } => {
                let e = [
                    check(eye[0], "eye")? as f64,
                    check(eye[1], "eye")? as f64,
                    check(eye[2], "eye")? as f64,
                ];
                let t = [
                    check(target[0], "target")? as f64,
                    check(target[1], "target")? as f64,
                    check(target[2], "target")? as f64,
                ];
                let bv = sub(e, t);
                if dot(bv, bv) == 0.0 {
                    return Err(CameraError::Degenerate);
                }
                let back = normalize(bv);
                // right ∝ forward × Z = (−back_y, back_x, 0) (forward = −back);
                // looking straight down, fall back to +x (the orbit's azimuth −90°).
                let h = [-back[1], back[0], 0.0];
                let right = if dot(h, h) > 1e-20 {
                    normalize(h)
                } else {
                    [1.0, 0.0, 0.0]
                };
                (e, back, right, fov_deg)
            }
        };
        let fov = check(fov, "fov")?;
        if !(MIN_FOV_DEG..180.0).contains(&fov) {
            return Err(CameraError::Fov(fov));
        }
        let up = cross(back, right);
        let dist = dot(sub(eye, centre), sub(eye, centre)).sqrt();
        // An orbit's distance was checked above (rounding may move |eye − centre|).
        if matches!(spec, CameraSpec::LookAt { .. })
            && !(MIN_DISTANCE as f64..=MAX_DISTANCE as f64).contains(&dist)
        {
            return Err(CameraError::Distance(dist as f32));
        }
        let overflow = CameraError::Overflow {
            depth,
            distance: dist,
        };
        let (near, far) = (dist / 100.0, dist * 100.0);
        let aspect = width as f64 / height as f64;
        let f = 1.0 / (fov as f64 * 0.5).to_radians().tan();
        // View: rows right, up, back; translation −(r·e, u·e, b·e). Column-major.
        let view = [
            [right[0], up[0], back[0], 0.0],
            [right[1], up[1], back[1], 0.0],
            [right[2], up[2], back[2], 0.0],
            [-dot(right, eye), -dot(up, eye), -dot(back, eye), 1.0],
        ];
        // Right-handed perspective, depth in [0, 1] (near → 0, far → 1).
        let proj = [
            [f / aspect, 0.0, 0.0, 0.0],
            [0.0, f, 0.0, 0.0],
            [0.0, 0.0, far / (near - far), -1.0],
            [0.0, 0.0, near * far / (near - far), 0.0],
        ];
        let inv = invert4(mul4(proj, view)).ok_or(overflow.clone())?;
        let mut inv32 = [[0.0f32; 4]; 4];
        for c in 0..4 {
            for r in 0..4 {
                inv32[c][r] = inv[c][r] as f32;
            }
        }
        if inv32.iter().flatten().any(|x| !x.is_finite()) {
            return Err(overflow);
        }
        let camera = Camera {
            eye: [eye[0] as f32, eye[1] as f32, eye[2] as f32],
            inv_view_proj: inv32,
            width,
            height,
            light_to_local: IDENTITY3,
            ray_ndc: [0.0, 1.0],
            viewport_origin: [0.0, 0.0],
        };
        // The GPU rasterizes with the inverse of the rounded matrix.
        match camera.view_proj() {
            Ok(vp) if vp.iter().flatten().all(|x| x.is_finite()) => Ok(camera),
            _ => Err(overflow),
        }
    }

    /// World → clip, column-major, for rasterizing (the GPU's prism and depth):
    /// the f64 inverse of `inv_view_proj` rounded to f32, so both backends
    /// unproject rays with the same f32 `inv_view_proj`.
    pub fn view_proj(&self) -> Result<[[f32; 4]; 4], CameraError> {
        let m = self.inv_view_proj.map(|col| col.map(|x| x as f64));
        let inv = invert4(m).ok_or(CameraError::Degenerate)?;
        Ok(inv.map(|col| col.map(|x| x as f32)))
    }

    /// The camera as seen from a tile placed in the world by `model`
    /// (column-major, tile world → host world; the tile's own world space is
    /// the one in the module docs). A pixel's ray in the host world is
    /// `IVP·ndc` (homogeneous, then divided); in the tile's space it is
    /// `model⁻¹·IVP·ndc`, and the division commutes with the (affine or
    /// projective) `model⁻¹` because it only scales the homogeneous vector.
    /// So the tile's camera is this one with `inv_view_proj' =
    /// f32(model⁻¹·IVP)` (f64 products, one rounding) and the eye mapped by
    /// `model⁻¹`; its [`Camera::view_proj`] is `VP·model` up to rounding.
    /// Rendering the tile's [`Camera`] on the CPU (`render_cpu`) and on the
    /// GPU (the same f32 matrix in the uniforms) gives the same rays, as for
    /// an untransformed tile. `Err(Degenerate)` when `model` is singular.
    pub fn with_model(&self, model: &[[f32; 4]; 4]) -> Result<Camera, CameraError> {
        let m = model.map(|col| col.map(|x| x as f64));
        if m.iter().flatten().any(|x| !x.is_finite()) {
            return Err(CameraError::NotFinite("model"));
        }
        let inv_model = invert4(m).ok_or(CameraError::Degenerate)?;
        let ivp = self.inv_view_proj.map(|col| col.map(|x| x as f64));
        let local = mul4(inv_model, ivp);
        let e = [
            self.eye[0] as f64,
            self.eye[1] as f64,
            self.eye[2] as f64,
            1.0,
        ];
        let mut el = [0.0f64; 4];
        for (r, out) in el.iter_mut().enumerate() {
            *out = (0..4).map(|c| inv_model[c][r] * e[c]).sum();
        }
        // Directions: the linear part of model⁻¹ after the camera's own.
        let prev = self.light_to_local.map(|col| col.map(|x| x as f64));
        let mut l2l = [[0.0f32; 3]; 3];
        for (c, col) in l2l.iter_mut().enumerate() {
            for (r, v) in col.iter_mut().enumerate() {
                *v = (0..3).map(|k| inv_model[k][r] * prev[c][k]).sum::<f64>() as f32;
            }
        }
        Ok(Camera {
            eye: [
                (el[0] / el[3]) as f32,
                (el[1] / el[3]) as f32,
                (el[2] / el[3]) as f32,
            ],
            inv_view_proj: local.map(|col| col.map(|x| x as f32)),
            width: self.width,
            height: self.height,
            light_to_local: l2l,
            ray_ndc: self.ray_ndc,
            viewport_origin: self.viewport_origin,
        })
    }

    /// A unit direction of the host's world (a light's) in this camera's
    /// frame: `normalize(light_to_local · d)`, `d` itself (bit for bit) when
    /// the camera has no model transform. For a similarity model (rotation,
    /// uniform scale, translation) angles are kept, so shading in the tile's
    /// frame equals shading in the host's world; under a non-uniform scale the
    /// tile's shading is that of the unscaled tile (docs/design.md §1).
    pub fn local_dir(&self, d: [f32; 3]) -> [f32; 3] {
        if self.light_to_local == IDENTITY3 {
            return d;
        }
        let m = &self.light_to_local;
        let v: [f32; 3] = std::array::from_fn(|r| m[0][r] * d[0] + m[1][r] * d[1] + m[2][r] * d[2]);
        let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if l > 0.0 && l.is_finite() {
            [v[0] / l, v[1] / l, v[2] / l]
        } else {
            d
        }
    }

    /// World-space ray through the centre of pixel `(px, py)` of a `w × h`
    /// image: `(origin on the near plane, far − near)` (op order in the module docs).
    pub fn pixel_ray(&self, px: u32, py: u32, w: u32, h: u32) -> ([f32; 3], [f32; 3]) {
        let nx = ((px as f32 + 0.5) / w as f32) * 2.0 - 1.0;
        let ny = 1.0 - ((py as f32 + 0.5) / h as f32) * 2.0;
        let m = &self.inv_view_proj;
        let un = |z: f32| -> [f32; 3] {
            let mut v = [0.0f32; 4];
            for (r, out) in v.iter_mut().enumerate() {
                *out = m[0][r] * nx + m[1][r] * ny + m[2][r] * z + m[3][r];
            }
            [v[0] / v[3], v[1] / v[3], v[2] / v[3]]
        };
        let near = un(self.ray_ndc[0]);
        let far = un(self.ray_ndc[1]);
        (near, [far[0] - near[0], far[1] - near[1], far[2] - near[2]])
    }

    /// This camera drawn into the host's viewport rectangle at `(x, y)`
    /// (framebuffer pixels, the rectangle `width × height`): the GPU layer
    /// takes pixel `(x + px, y + py)` of the target as the image's `(px, py)`.
    pub fn with_viewport_origin(mut self, x: u32, y: u32) -> Camera {
        self.viewport_origin = [x as f32, y as f32];
        self
    }

    /// A camera from the host's view and projection matrices (column-major,
    /// `m[c][r]`; world → view and view → clip, wgpu's clip space: NDC depth
    /// in `[0, 1]`) for a `width × height` viewport. Any depth convention:
    /// standard (near plane at NDC depth 0) or reverse Z (near at 1), a finite
    /// or an infinite far plane, perspective or orthographic.
    ///
    /// Derivation (docs/design.md §1, "Host cameras"): with `P⁻¹` the inverse
    /// projection, the view-space points of NDC depth 0 and 1 on the axis are
    /// `P⁻¹(0, 0, z, 1)`; one whose homogeneous `w` vanishes (relative to its
    /// `xyz`) is the plane at infinity. The near plane is the finite one
    /// nearer the eye; the pixel ray is unprojected from the near plane's
    /// depth and the far plane's, or, where the far plane is at infinity,
    /// from [`INFINITE_FAR_REVERSE`] / [`INFINITE_FAR_STANDARD`] (finite,
    /// ≈ 10⁶ near distances away: the ray's direction and reach). The
    /// hit's written depth is `clip.z/clip.w` of `proj·view`, so the host's
    /// depth test orders it in whichever convention the host uses.
    pub fn from_matrices(
        view: &[[f32; 4]; 4],
        proj: &[[f32; 4]; 4],
        width: u32,
        height: u32,
    ) -> Result<Camera, CameraError> {
        if width == 0 || height == 0 {
            return Err(CameraError::Size(width, height));
        }
        let v = view.map(|col| col.map(|x| x as f64));
        let p = proj.map(|col| col.map(|x| x as f64));
        if v.iter().chain(p.iter()).flatten().any(|x| !x.is_finite()) {
            return Err(CameraError::NotFinite("view/projection matrix"));
        }
        let inv_view = invert4(v).ok_or(CameraError::Degenerate)?;
        let inv_proj = invert4(p).ok_or(CameraError::Degenerate)?;
        // View-space points on the axis at NDC depth z: (distance, finite).
        let axis = |z: f64| -> (f64, bool) {
            let q: [f64; 4] = std::array::from_fn(|r| inv_proj[2][r] * z + inv_proj[3][r]);
            let size = q[0].abs() + q[1].abs() + q[2].abs();
            if !(q[3].abs() > 1e-12 * size) {
                return (f64::INFINITY, false);
            }
            ((q[2] / q[3]).abs(), true)
        };
        let (d0, f0) = axis(0.0);
        let (d1, f1) = axis(1.0);
        let ray_ndc = match (f0, f1) {
            (true, true) if d0 <= d1 => [0.0, 1.0],
            (true, true) => [1.0, 0.0],
            (true, false) => [0.0, INFINITE_FAR_STANDARD],
            (false, true) => [1.0, INFINITE_FAR_REVERSE],
            (false, false) => return Err(CameraError::Degenerate),
        };
        let overflow = CameraError::Overflow {
            depth: 0.0,
            distance: d0.min(d1),
        };
        let inv = invert4(mul4(p, v)).ok_or(CameraError::Degenerate)?;
        let inv32 = inv.map(|col| col.map(|x| x as f32));
        if inv32.iter().flatten().any(|x| !x.is_finite()) {
            return Err(overflow);
        }
        let e = inv_view[3];
        let camera = Camera {
            eye: [
                (e[0] / e[3]) as f32,
                (e[1] / e[3]) as f32,
                (e[2] / e[3]) as f32,
            ],
            inv_view_proj: inv32,
            width,
            height,
            light_to_local: IDENTITY3,
            ray_ndc,
            viewport_origin: [0.0, 0.0],
        };
        match camera.view_proj() {
            Ok(vp) if vp.iter().flatten().all(|x| x.is_finite()) => Ok(camera),
            _ => Err(overflow),
        }
    }

    /// Whether the near plane is at NDC depth 1 (reverse Z): hits nearer the
    /// eye write larger depths, so the host compares with `Greater`.
    pub fn reverse_z(&self) -> bool {
        self.ray_ndc[0] > self.ray_ndc[1]
    }
}

/// The world → prism scaling `(1, −W/H, 1/depth)` of design §1, in f32 (the
/// negative y is the mirror that puts image row 0 at the top; module docs).
pub fn world_to_prism(map_width: usize, map_height: usize, depth: f32) -> [f32; 3] {
    [1.0, -(map_width as f32 / map_height as f32), 1.0 / depth]
}

/// A normal in (s, t, up) axes (bundle normals, `shade::normal_at`) as a world
/// normal: the y mirror of [`world_to_prism`] negates the t component.
/// Twin of the `VIEW_SHADED` branch of `sz_pixel_colour` in `shaders/shade.wgsl`.
#[inline]
pub fn stu_normal_to_world(n: [f32; 3]) -> [f32; 3] {
    [n[0], -n[1], n[2]]
}

/// A world ray in prism coordinates, clipped to the prism (`None`: it misses).
pub fn prism_ray(scale: [f32; 3], origin: [f32; 3], dir: [f32; 3]) -> Option<PrismRay> {
    let o = [
        origin[0] * scale[0],
        origin[1] * scale[1],
        origin[2] * scale[2],
    ];
    let d = [dir[0] * scale[0], dir[1] * scale[1], dir[2] * scale[2]];
    PrismRay::clip(o, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn orbit(angle: f32, az: f32) -> Camera {
        let spec = CameraSpec::Orbit {
            angle_deg: angle,
            azimuth_deg: az,
            distance: 2.0,
            fov_deg: 40.0,
        };
        Camera::new(&spec, 64, 64, 0.1, 64, 48).unwrap()
    }

    #[test]
    fn centre_pixel_looks_at_the_prism_centre() {
        for (angle, az) in [
            (0.0f32, -90.0f32),
            (60.0, -90.0),
            (30.0, 10.0),
            (89.0, 200.0),
        ] {
            let c = orbit(angle, az);
            // Even image sizes: the centre lies between pixels; average the four.
            let mut dir = [0.0f64; 3];
            for (px, py) in [(31, 23), (32, 23), (31, 24), (32, 24)] {
                let (_, d) = c.pixel_ray(px, py, 64, 48);
                let l = (d.iter().map(|v| (*v as f64).powi(2)).sum::<f64>()).sqrt();
                for k in 0..3 {
                    dir[k] += d[k] as f64 / l;
                }
            }
            let want = [
                0.5 - c.eye[0] as f64,
                -0.5 - c.eye[1] as f64,
                0.05 - c.eye[2] as f64,
            ];
            let wl = want.iter().map(|v| v * v).sum::<f64>().sqrt();
            let dl = dir.iter().map(|v| v * v).sum::<f64>().sqrt();
            let cos = (0..3).map(|k| dir[k] * want[k]).sum::<f64>() / (wl * dl);
            assert!(cos > 0.99999, "angle {angle} az {az}: cos {cos}");
            // The near point lies between eye and target, 1/100 of the way.
            let (o, _) = c.pixel_ray(31, 23, 64, 48);
            let de =
                ((o[0] - c.eye[0]).powi(2) + (o[1] - c.eye[1]).powi(2) + (o[2] - c.eye[2]).powi(2))
                    .sqrt();
            assert!((de - 0.02).abs() < 2e-3, "near distance {de}");
        }
    }

    #[test]
    fn screen_axes_follow_the_basis() {
        // From straight above at azimuth −90°: right = +x, up = +y.
        let c = orbit(0.0, -90.0);
        let (_, l) = c.pixel_ray(0, 24, 64, 48);
        let (_, r) = c.pixel_ray(63, 24, 64, 48);
        assert!(r[0] / r[2].abs() > l[0] / l[2].abs());
        let (_, top) = c.pixel_ray(32, 0, 64, 48);
        let (_, bottom) = c.pixel_ray(32, 47, 64, 48);
        assert!(top[1] / top[2].abs() > bottom[1] / bottom[2].abs());
        // Look-at straight down agrees with the orbit's roll.
        let spec = CameraSpec::LookAt {
            eye: [0.5, -0.5, 2.05],
            target: [0.5, -0.5, 0.05],
            fov_deg: 40.0,
        };
        let la = Camera::new(&spec, 64, 64, 0.1, 64, 48).unwrap();
        for k in 0..4 {
            for r in 0..4 {
                assert!((la.inv_view_proj[k][r] - c.inv_view_proj[k][r]).abs() < 1e-4);
            }
        }
    }

    #[test]
    fn top_down_view_shows_the_image_unmirrored() {
        // Straight down at the default azimuth: the top-left pixel sees texel
        // row 0, column 0 (s ≈ 0, t ≈ 0), as the image file shows it.
        let c = orbit(0.0, -90.0);
        let k = world_to_prism(64, 64, 0.1);
        let at = |px, py| {
            let (o, d) = c.pixel_ray(px, py, 64, 48);
            prism_ray(k, o, d).map(|r| [r.entry[0], r.entry[1]])
        };
        let centre = at(32, 24).unwrap();
        let left = at(20, 24).unwrap();
        let up = at(32, 12).unwrap();
        assert!(left[0] < centre[0], "screen left is −s");
        assert!(up[1] < centre[1], "screen up is −t (towards image row 0)");
    }

    #[test]
    fn rejects_bad_parameters() {
        let bad = [
            CameraSpec::Orbit {
                angle_deg: 30.0,
                azimuth_deg: 0.0,
                distance: 0.0,
                fov_deg: 40.0,
            },
            CameraSpec::Orbit {
                angle_deg: 30.0,
                azimuth_deg: 0.0,
                distance: 1.0,
                fov_deg: 180.0,
            },
            CameraSpec::Orbit {
                angle_deg: f32::NAN,
                azimuth_deg: 0.0,
                distance: 1.0,
                fov_deg: 40.0,
            },
            CameraSpec::LookAt {
                eye: [1.0, 1.0, 1.0],
                target: [1.0, 1.0, 1.0],
                fov_deg: 40.0,
            },
        ];
        for s in bad {
            assert!(Camera::new(&s, 8, 8, 0.1, 8, 8).is_err(), "{s:?}");
        }
    }

    #[test]
    fn ranges_are_enforced_at_their_bounds() {
        let orbit = |distance: f32, fov_deg: f32| CameraSpec::Orbit {
            angle_deg: 30.0,
            azimuth_deg: -90.0,
            distance,
            fov_deg,
        };
        let new = |s: &CameraSpec, depth: f32| Camera::new(s, 8, 8, depth, 8, 8);
        // Bounds themselves pass.
        for (d, f, depth) in [
            (MIN_DISTANCE, MIN_FOV_DEG, 0.1),
            (MAX_DISTANCE, 179.9, 0.1),
            (1.6, 40.0, MIN_DEPTH),
            (1.6, 40.0, MAX_DEPTH),
        ] {
            assert!(new(&orbit(d, f), depth).is_ok(), "{d} {f} {depth}");
        }
        assert_eq!(
            new(&orbit(1e-30, 40.0), 0.1),
            Err(CameraError::Distance(1e-30))
        );
        assert_eq!(
            new(&orbit(0.009, 40.0), 0.1),
            Err(CameraError::Distance(0.009))
        );
        assert_eq!(new(&orbit(2e4, 40.0), 0.1), Err(CameraError::Distance(2e4)));
        assert_eq!(new(&orbit(1.6, 1e-30), 0.1), Err(CameraError::Fov(1e-30)));
        assert_eq!(new(&orbit(1.6, 0.09), 0.1), Err(CameraError::Fov(0.09)));
        for depth in [1e38, 2e4, 1e-7, 0.0, -1.0, f32::NAN, f32::INFINITY] {
            assert!(
                matches!(new(&orbit(1.6, 40.0), depth), Err(CameraError::Depth(_))),
                "{depth}"
            );
        }
        // A look-at eye at the prism centre, or absurdly far, is a distance error.
        let la = |eye: [f32; 3]| CameraSpec::LookAt {
            eye,
            target: [0.5, 0.5, 0.0],
            fov_deg: 40.0,
        };
        assert!(matches!(
            new(&la([0.5, -0.5, 0.05]), 0.1),
            Err(CameraError::Distance(_))
        ));
        assert!(matches!(
            new(&la([1e30, 0.0, 0.0]), 0.1),
            Err(CameraError::Distance(_))
        ));
    }

    #[test]
    fn view_proj_inverts_and_identity_model_keeps_the_camera() {
        let c = orbit(30.0, 10.0);
        let vp = c.view_proj().unwrap();
        let m = mul4(
            vp.map(|col| col.map(|x| x as f64)),
            c.inv_view_proj.map(|col| col.map(|x| x as f64)),
        );
        for (i, col) in m.iter().enumerate() {
            for (j, v) in col.iter().enumerate() {
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((v - want).abs() < 1e-4, "{i},{j}: {v}");
            }
        }
        let id = [
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ];
        assert_eq!(c.with_model(&id).unwrap(), c);
        let zero = [[0.0f32; 4]; 4];
        assert_eq!(c.with_model(&zero), Err(CameraError::Degenerate));
    }

    #[test]
    fn model_transform_moves_the_rays_into_the_tile() {
        // A tile translated by (2, 0, 0) and scaled by 2: the camera placed for
        // the transformed tile, seen through with_model, equals a camera
        // placed for the untransformed tile with the eye mapped back.
        let c = orbit(40.0, -60.0);
        let model = [
            [2.0, 0.0, 0.0, 0.0],
            [0.0, 2.0, 0.0, 0.0],
            [0.0, 0.0, 2.0, 0.0],
            [2.0, 0.0, 0.0, 1.0],
        ];
        let local = c.with_model(&model).unwrap();
        let (o, d) = c.pixel_ray(20, 30, 64, 48);
        let (ol, dl) = local.pixel_ray(20, 30, 64, 48);
        for k in 0..3 {
            let back = (o[k] - if k == 0 { 2.0 } else { 0.0 }) / 2.0;
            assert!(
                (ol[k] - back).abs() < 1e-4,
                "origin {k}: {} vs {back}",
                ol[k]
            );
            let (a, b) = (dl[k] / dl[2], d[k] / d[2]);
            assert!((a - b).abs() < 1e-4, "direction {k}: {a} vs {b}");
        }
        assert!((local.eye[0] - (c.eye[0] - 2.0) / 2.0).abs() < 1e-5);
    }

    #[test]
    fn prism_scaling_of_non_square_maps() {
        let k = world_to_prism(200, 100, 0.05);
        assert_eq!(k, [1.0, -2.0, 20.0]);
        // The quad's corner (1, −H/W, depth) is the prism's (1, 1, 1).
        let r = prism_ray(k, [1.0, -0.5, 0.1], [0.0, 0.0, -1.0]).unwrap();
        assert_eq!(r.entry, [1.0, 1.0, 1.0]);
    }
}
