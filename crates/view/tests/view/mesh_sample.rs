//! A real glTF sample model (`testdata/meshes/BoxTextured.glb`, Khronos'
//! glTF-Sample-Models via Debian's `assimp-testmodels`; `testdata/SOURCES.md`)
//! and the hard-edge rule it needs (`docs/meshes.md` §1, "Hard edges"): a
//! flat-shaded box splits every corner into three vertices with three face
//! normals. Extruded along those, neighbouring prisms would not share their
//! side faces and the shell would open a wedge along every edge; the shell
//! normals weld them.

use std::path::Path;

use view::mesh::trace::{pixel_ray, trace_ray};
use view::mesh::{gltf_io, shapes, MeshScene, Shape};
use view::{Border, Surface};
use view::{Camera, CameraSpec};
use view::{MarchParams, Method, Skips};

use crate::common::with_zones;

fn sample() -> view::mesh::Mesh {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../testdata/meshes/BoxTextured.glb");
    gltf_io::load(&p, shapes::CENTRE).expect("the sample loads")
}

/// Smooth 24×24 bumps on the 8-bit grid, with brute-force zones.
fn bumps(depth: f32) -> Surface {
    let n = 24usize;
    let heights = (0..n * n)
        .map(|k| {
            let (i, j) = ((k % n) as f32, (k / n) as f32);
            let v = 0.5 + 0.3 * (i * 0.8).sin() * (j * 0.6).cos();
            (v.clamp(0.0, 1.0) * 255.0).round() / 255.0
        })
        .collect();
    with_zones(
        Surface::from_heights(n, n, Border::Wrap, heights, depth),
        &[1.0 / 24.0, 1.0 / 12.0, 1.0 / 6.0, 1.0 / 3.0],
    )
}

/// Independent test of the base mesh: does the ray meet a base triangle
/// strictly inside (plane, then edge signs), at `α ∈ [0, 1]`?
fn hits_base(m: &view::mesh::Mesh, o: [f64; 3], w: [f64; 3]) -> bool {
    let sub = |x: [f64; 3], y: [f64; 3]| [x[0] - y[0], x[1] - y[1], x[2] - y[2]];
    let cr = |x: [f64; 3], y: [f64; 3]| {
        [
            x[1] * y[2] - x[2] * y[1],
            x[2] * y[0] - x[0] * y[2],
            x[0] * y[1] - x[1] * y[0],
        ]
    };
    let dt = |x: [f64; 3], y: [f64; 3]| x[0] * y[0] + x[1] * y[1] + x[2] * y[2];
    m.triangles.iter().any(|t| {
        let [a, b, c] = t.map(|i| m.positions[i as usize]);
        let n = cr(sub(b, a), sub(c, a));
        let den = dt(n, w);
        if den == 0.0 {
            return false;
        }
        let al = dt(n, sub(a, o)) / den;
        if !(0.0..=1.0).contains(&al) {
            return false;
        }
        let p = [o[0] + al * w[0], o[1] + al * w[1], o[2] + al * w[2]];
        let e = 1e-6 * dt(n, n);
        dt(cr(sub(b, a), sub(p, a)), n) > e
            && dt(cr(sub(c, b), sub(p, b)), n) > e
            && dt(cr(sub(a, c), sub(p, c)), n) > e
    })
}

#[test]
fn sample_model_loads_with_welded_shell_normals() {
    let m = sample();
    assert_eq!(m.triangles.len(), 12, "a box: 6 faces × 2");
    assert_eq!(m.positions.len(), 24, "flat shaded: 4 vertices per face");
    assert_eq!(m.dropped, 0);
    for (k, (n, s)) in m.normals.iter().zip(&m.shell_normals).enumerate() {
        // Shading normals are the file's face normals: one axis.
        let axes = n.iter().filter(|x| x.abs() > 0.999).count();
        assert_eq!(axes, 1, "vertex {k}: shading normal {n:?} is a face normal");
        // Shell normals are the corners' diagonals (the three faces welded).
        for x in s {
            assert!(
                (x.abs() - 1.0 / 3f64.sqrt()).abs() < 1e-12,
                "vertex {k}: shell normal {s:?} is not a corner diagonal"
            );
        }
        let dot: f64 = (0..3).map(|c| n[c] * s[c]).sum();
        assert!(dot > 0.5, "vertex {k}: shell normal points outward");
    }
    let scene = MeshScene::new(m, 0.08, 1.0);
    let shared = scene.shared.iter().flatten().filter(|&&x| x).count();
    assert_eq!(
        shared, 36,
        "a closed box: every side face of every prism is shared"
    );
}

/// Smooth shapes already carry one normal per position: welding leaves
/// them bit for bit.
#[test]
fn welding_leaves_smooth_shapes_unchanged() {
    for shape in [
        Shape::Sphere,
        Shape::Torus,
        Shape::Cylinder,
        Shape::Cube,
        Shape::Plane,
    ] {
        let m = shape.mesh(12);
        let same = m
            .normals
            .iter()
            .zip(&m.shell_normals)
            .all(|(a, b)| a.map(f64::to_bits) == b.map(f64::to_bits));
        assert!(
            same,
            "{}: shell normals differ from the normals",
            shape.name()
        );
    }
    // Opposite normals at one position (a two-sided sheet) are kept as they are.
    let p = vec![[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]];
    let n = vec![[0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [0.0, 0.0, 1.0]];
    assert_eq!(view::mesh::weld_normals(&p, &n), n);
}

/// Every ray that meets the sample's base box hits the displaced surface:
/// no crack along its hard edges, at views onto faces, edges and corners.
#[test]
fn sample_model_is_watertight_along_its_hard_edges() {
    let depth = 0.08;
    let s = bumps(depth);
    let scene = MeshScene::new(sample(), depth as f64, 1.0);
    let params = MarchParams::new(24.0, 2, Skips::Count(2)).unwrap();
    let size = 40u32;
    let mut checked = 0;
    for (angle, az) in [
        (0.0, -90.0),
        (45.0, 45.0),
        (55.0, 135.0),
        (89.0, 0.0),
        (135.0, 225.0),
    ] {
        let spec = CameraSpec::Orbit {
            angle_deg: angle,
            azimuth_deg: az,
            distance: 2.2,
            fov_deg: 40.0,
        };
        let cam = Camera::new(&spec, 1, 1, depth, size, size).expect("camera");
        for method in [Method::Relief, Method::Zones] {
            for i in 0..(size * size) as usize {
                let (o, w) = pixel_ray(&cam, i);
                if !hits_base(&scene.mesh, o, w) {
                    continue;
                }
                checked += 1;
                let h = trace_ray(&s, &scene, method, &params, None, o, w);
                assert!(
                    h.hit,
                    "{angle}/{az} {method:?} pixel {i}: ray meets the base box but not the surface"
                );
            }
        }
    }
    assert!(checked > 3000, "only {checked} base-mesh rays checked");
}

/// Normals against the winding (`docs/meshes.md` §1, "Inconsistent normals"):
/// kept and counted; the shell follows the normals, so an inward-facing quad
/// shows from its normals' side and not from its winding's; a triangle with
/// one flipped vertex normal folds its prism — hits stay finite, no NaN.
#[test]
fn normals_against_the_winding_are_counted_and_follow_the_normals() {
    use view::mesh::Mesh;
    let depth = 0.08;
    let s = bumps(depth);
    let params = MarchParams::new(24.0, 2, Skips::Count(2)).unwrap();
    let pos = vec![
        [0.0, -1.0, 0.0],
        [1.0, -1.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 0.0, 0.0],
    ];
    let uv = vec![[0.0, 1.0], [1.0, 1.0], [1.0, 0.0], [0.0, 0.0]];
    // Counter-clockwise seen from +z: the winding's side is up.
    let tri = vec![[0, 1, 2], [0, 2, 3]];
    let mesh = |normals: Vec<[f64; 3]>| {
        Mesh::new(
            "t",
            pos.clone(),
            Some(normals),
            uv.clone(),
            None,
            tri.clone(),
        )
        .unwrap()
    };
    let up = mesh(vec![[0.0, 0.0, 1.0]; 4]);
    assert_eq!(up.against_winding, 0);
    let down = mesh(vec![[0.0, 0.0, -1.0]; 4]);
    assert_eq!(down.against_winding, 2);
    let mut folded = vec![[0.0, 0.0, 1.0]; 4];
    folded[1] = [0.0, 0.0, -1.0];
    let folded = mesh(folded);
    assert_eq!(folded.against_winding, 1, "only triangle 0 has vertex 1");

    let size = 32u32;
    let hits = |m: &Mesh, angle: f32| {
        let scene = MeshScene::new(m.clone(), depth as f64, 1.0);
        let spec = CameraSpec::Orbit {
            angle_deg: angle,
            azimuth_deg: -90.0,
            distance: 2.0,
            fov_deg: 30.0,
        };
        let cam = Camera::new(&spec, 1, 1, depth, size, size).expect("camera");
        let mut n = 0;
        for i in 0..(size * size) as usize {
            let (o, w) = pixel_ray(&cam, i);
            let h = trace_ray(&s, &scene, Method::Zones, &params, None, o, w);
            if h.hit {
                assert!(
                    h.alpha.is_finite() && h.point.iter().all(|x| x.is_finite()),
                    "{}: pixel {i}: non-finite hit {h:?}",
                    m.name
                );
                n += 1;
            } else {
                assert!(h.alpha.is_nan(), "a miss has no distance: {h:?}");
            }
        }
        n
    };
    let pixels = (size * size) as usize;
    // From above (angle 0) and from below (angle 180).
    assert!(
        hits(&up, 0.0) > pixels / 2,
        "the upward quad shows from above"
    );
    assert_eq!(hits(&up, 180.0), 0, "…and not from below");
    assert_eq!(
        hits(&down, 0.0),
        0,
        "the inward quad does not show from above"
    );
    assert!(
        hits(&down, 180.0) > pixels / 2,
        "…but from its normals' side"
    );
    // Folded: finite, whatever it shows.
    let _ = hits(&folded, 0.0) + hits(&folded, 180.0) + hits(&folded, 60.0);
}

/// The mesh oracle on a floor at height 0 (the inverted cube's deepest parts):
/// the displaced solid `{0 ≤ h ≤ M}` is then the base alone, which no sample
/// can land on; the oracle must still hit every ray that meets the base mesh,
/// where the tracer does (at the base), instead of counting them as the
/// tracer's false hits.
#[test]
fn the_mesh_oracle_sees_a_floor_at_height_zero() {
    use view::mesh::oracle::trace_exact;
    let depth = 0.08f32;
    let n = 8usize;
    let mut heights = vec![0.0f32; n * n];
    heights[3 * n + 3] = 1.0; // one bump, so the map is not all floor
    let s = with_zones(
        Surface::from_heights(n, n, Border::Wrap, heights, depth),
        &[1.0 / 8.0, 1.0 / 4.0],
    );
    let scene = MeshScene::new(Shape::Sphere.mesh(12), depth as f64, 1.0);
    let params = MarchParams::new(32.0, 2, Skips::Count(2)).unwrap();
    let size = 24u32;
    let spec = CameraSpec::Orbit {
        angle_deg: 40.0,
        azimuth_deg: 20.0,
        distance: 2.2,
        fov_deg: 40.0,
    };
    let cam = Camera::new(&spec, 1, 1, depth, size, size).expect("camera");
    let (mut checked, mut agree) = (0, 0);
    for i in 0..(size * size) as usize {
        let (o, w) = pixel_ray(&cam, i);
        if !hits_base(&scene.mesh, o, w) {
            continue;
        }
        checked += 1;
        let e = trace_exact(&s, &scene, o, w);
        assert!(
            e.hit,
            "pixel {i}: the ray meets the base mesh, the oracle misses"
        );
        let h = trace_ray(&s, &scene, Method::Relief, &params, None, o, w);
        agree += (h.hit && (h.alpha - e.alpha).abs() < 1e-3) as usize;
    }
    assert!(checked > 150, "{checked}");
    assert!(agree * 100 >= checked * 99, "{agree} of {checked} agree");
}
