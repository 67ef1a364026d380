//! The sweep's views: orbit cameras around the prism centre at the paper's
//! angles from the normal, and a close-up. Cameras, rays and shading are the
//! viewer's own (`view::low_level::camera`, `view::low_level::render`), so the report measures
//! exactly what `mapview` renders.

use serde::{Deserialize, Serialize};
use view::Surface;
use view::{Camera, CameraSpec};

use super::ReportError;

/// One camera of the sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ViewSpec {
    /// Label in tables (`"45°"`, `"close-up"`).
    pub label: String,
    /// Angle between the view direction and the surface normal, degrees.
    pub angle_deg: f64,
    /// Azimuth of the eye around the normal, degrees from +x.
    pub azimuth_deg: f64,
    /// Eye distance from the target, in quad widths.
    pub distance: f64,
    /// Vertical field of view, degrees.
    pub fov_deg: f64,
}

/// The sweep's views: the paper's angles from the normal (all eight in the
/// full sweep, four in the quick one), plus a close-up (60° at 0.3 quad
/// widths, so texels are large on screen).
pub fn views(quick: bool) -> Vec<ViewSpec> {
    let angles: &[f64] = if quick {
        &[0.0, 30.0, 60.0, 85.0]
    } else {
        &[0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 85.0]
    };
    let mut v: Vec<ViewSpec> = angles
        .iter()
        .map(|&a| ViewSpec {
            label: format!("{a}°"),
            angle_deg: a,
            azimuth_deg: 30.0,
            distance: 1.6,
            fov_deg: 40.0,
        })
        .collect();
    v.push(ViewSpec {
        label: "close-up".into(),
        angle_deg: 60.0,
        azimuth_deg: 30.0,
        distance: 0.3,
        fov_deg: 40.0,
    });
    v
}

impl ViewSpec {
    /// The viewer's camera for this view over `surface` and a `width × height` image.
    pub fn camera(
        &self,
        surface: &Surface,
        width: u32,
        height: u32,
    ) -> Result<Camera, ReportError> {
        let spec = CameraSpec::Orbit {
            angle_deg: self.angle_deg as f32,
            azimuth_deg: self.azimuth_deg as f32,
            distance: self.distance as f32,
            fov_deg: self.fov_deg as f32,
        };
        Camera::new(
            &spec,
            surface.width,
            surface.height,
            surface.depth,
            width,
            height,
        )
        .map_err(|e| ReportError::Params(format!("view {}: {e}", self.label)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use view::Border;

    #[test]
    fn every_view_sees_the_prism_centre() {
        let s = Surface::from_heights(8, 4, Border::Wrap, vec![0.5; 32], 0.1);
        for v in views(false).into_iter().chain(views(true)) {
            let cam = v.camera(&s, 33, 33).unwrap();
            let (o, d) = cam.pixel_ray(16, 16, 33, 33);
            let scale = view::low_level::camera::world_to_prism(s.width, s.height, s.depth);
            assert!(
                view::low_level::camera::prism_ray(scale, o, d).is_some(),
                "{}",
                v.label
            );
        }
        assert!(views(true).len() < views(false).len());
    }
}
