//! Displacement over triangle meshes (`docs/meshes.md`): the built-in shapes,
//! glTF reading, the prism tracer against an independent base-mesh test
//! (watertightness) and against the exact mesh oracle (silhouettes and hits).

use std::path::Path;

use view::mesh::oracle::trace_exact;
use view::mesh::prism::Face;
use view::mesh::trace::{pixel_ray, trace_ray};
use view::mesh::{gltf_io, MeshScene, Shape};
use view::{Border, Surface};
use view::{Camera, CameraSpec};
use view::{MarchParams, Method, Skips};

use crate::common::with_zones;

/// A bumpy 32×32 map (values on the 8-bit grid), with brute-force zones.
pub(crate) fn bumps(border: Border, depth: f32) -> Surface {
    let (w, h) = (32usize, 32usize);
    let heights = (0..w * h)
        .map(|k| {
            let (i, j) = ((k % w) as f32, (k / w) as f32);
            let v =
                0.5 + 0.25 * (i * 0.7).sin() * (j * 0.9).cos() + 0.2 * ((i + 2.0 * j) * 0.37).sin();
            (v.clamp(0.0, 1.0) * 255.0).round() / 255.0
        })
        .collect();
    with_zones(
        Surface::from_heights(w, h, border, heights, depth),
        &[1.0 / 32.0, 1.0 / 16.0, 1.0 / 8.0, 1.0 / 4.0],
    )
}

pub(crate) fn camera(angle: f32, azimuth: f32, depth: f32, size: u32) -> Camera {
    let spec = CameraSpec::Orbit {
        angle_deg: angle,
        azimuth_deg: azimuth,
        distance: 2.2,
        fov_deg: 40.0,
    };
    Camera::about(&spec, view::mesh::shapes::CENTRE, depth, size, size).expect("camera")
}

/// Independent base-mesh test: does the ray meet any base triangle (plane
/// intersection, then edge-function signs), at `α ∈ [0, 1]`?
pub(crate) fn hits_base(scene: &MeshScene, o: [f64; 3], w: [f64; 3]) -> bool {
    let m = &scene.mesh;
    m.triangles.iter().any(|t| {
        let [a, b, c] = t.map(|i| m.positions[i as usize]);
        let sub = |x: [f64; 3], y: [f64; 3]| [x[0] - y[0], x[1] - y[1], x[2] - y[2]];
        let cr = |x: [f64; 3], y: [f64; 3]| {
            [
                x[1] * y[2] - x[2] * y[1],
                x[2] * y[0] - x[0] * y[2],
                x[0] * y[1] - x[1] * y[0],
            ]
        };
        let dt = |x: [f64; 3], y: [f64; 3]| x[0] * y[0] + x[1] * y[1] + x[2] * y[2];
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
        let s1 = dt(cr(sub(b, a), sub(p, a)), n);
        let s2 = dt(cr(sub(c, b), sub(p, b)), n);
        let s3 = dt(cr(sub(a, c), sub(p, c)), n);
        // Strictly inside (a margin keeps edge-grazing rays out of the test).
        let e = 1e-9 * dt(n, n);
        s1 > e && s2 > e && s3 > e
    })
}

#[test]
fn shapes_are_outward_closed_and_tangent_framed() {
    for shape in Shape::ALL {
        let m = shape.mesh(24);
        assert_eq!(m.dropped, 0, "{}", shape.name());
        for t in &m.triangles {
            let [a, b, c] = t.map(|i| m.positions[i as usize]);
            let e1 = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
            let e2 = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
            let n = [
                e1[1] * e2[2] - e1[2] * e2[1],
                e1[2] * e2[0] - e1[0] * e2[2],
                e1[0] * e2[1] - e1[1] * e2[0],
            ];
            let vn = t.iter().fold([0.0; 3], |acc, &i| {
                let x = m.normals[i as usize];
                [acc[0] + x[0], acc[1] + x[1], acc[2] + x[2]]
            });
            assert!(
                n[0] * vn[0] + n[1] * vn[1] + n[2] * vn[2] > 0.0,
                "{}: inward triangle {t:?}",
                shape.name()
            );
        }
        for (k, tg) in m.tangents.iter().enumerate() {
            let n = m.normals[k];
            let d = tg[0] * n[0] + tg[1] * n[1] + tg[2] * n[2];
            let l = (tg[0] * tg[0] + tg[1] * tg[1] + tg[2] * tg[2]).sqrt();
            assert!(
                d.abs() < 1e-6 && (l - 1.0).abs() < 1e-6 && tg[3].abs() == 1.0,
                "{}",
                shape.name()
            );
        }
        let scene = MeshScene::new(m, 0.05, 1.0);
        let closed = shape != Shape::Plane;
        let all_shared = scene.shared.iter().flatten().all(|&s| s);
        assert_eq!(
            all_shared,
            closed,
            "{}: every side face shared iff closed",
            shape.name()
        );
    }
}

/// Every pixel whose ray meets the base mesh hits the displaced surface
/// (the base is the height-0 floor), for every marcher, at many views.
#[test]
fn closed_meshes_are_watertight() {
    let depth = 0.08;
    let s = bumps(Border::Wrap, depth);
    let params = MarchParams::new(24.0, 2, Skips::Count(2)).unwrap();
    let mut checked = 0;
    for shape in [Shape::Sphere, Shape::Cube, Shape::Torus, Shape::Cylinder] {
        let scene = MeshScene::new(shape.mesh(16), depth as f64, 2.0);
        for (angle, az) in [
            (0.0, -90.0),
            (35.0, 10.0),
            (70.0, 200.0),
            (89.0, 45.0),
            (150.0, 300.0),
        ] {
            let cam = camera(angle, az, depth, 40);
            for method in [Method::Linear, Method::Relief, Method::Pom, Method::Zones] {
                for i in 0..(40 * 40) {
                    let (o, w) = pixel_ray(&cam, i);
                    if !hits_base(&scene, o, w) {
                        continue;
                    }
                    checked += 1;
                    let h = trace_ray(&s, &scene, method, &params, None, o, w);
                    assert!(
                        h.hit,
                        "{} {angle}/{az} {method:?} pixel {i}: ray meets the base mesh but not the surface ({h:?})",
                        shape.name()
                    );
                }
            }
        }
    }
    assert!(checked > 10_000, "only {checked} base-mesh rays checked");
}

/// Hit/miss of the tracer (relief at a high sample rate) against the exact
/// mesh oracle, and the hit distance, on sphere and torus views.
#[test]
fn tracer_agrees_with_the_mesh_oracle() {
    let depth = 0.06;
    let s = bumps(Border::Wrap, depth);
    let params = MarchParams::new(256.0, 8, Skips::Count(2)).unwrap();
    for shape in [Shape::Sphere, Shape::Torus] {
        let scene = MeshScene::new(shape.mesh(24), depth as f64, 1.0);
        for (angle, az) in [(0.0, -90.0), (60.0, 30.0), (85.0, 120.0)] {
            let n = 48u32;
            let cam = camera(angle, az, depth, n);
            let (mut agree, mut total, mut far) = (0, 0, 0);
            for i in 0..(n * n) as usize {
                let (o, w) = pixel_ray(&cam, i);
                let a = trace_ray(&s, &scene, Method::Relief, &params, None, o, w);
                let e = trace_exact(&s, &scene, o, w);
                total += 1;
                if a.hit == e.hit {
                    agree += 1;
                }
                if a.hit && e.hit {
                    // World distance between the two hits, in depths.
                    let wl = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
                    if (a.alpha - e.alpha).abs() * wl > 0.1 * depth as f64 {
                        far += 1;
                    }
                }
            }
            let rate = agree as f64 / total as f64;
            eprintln!("{} {angle}/{az}: hit/miss agree {agree}/{total}, {far} hits farther than 0.1 depth", shape.name());
            assert!(
                rate >= 0.995,
                "{} {angle}/{az}: agreement {rate}",
                shape.name()
            );
            assert!(
                far as f64 <= 0.01 * total as f64,
                "{} {angle}/{az}: {far} far hits",
                shape.name()
            );
        }
    }
}

pub(crate) fn write_gltf(dir: &Path, glb: bool, with_uv: bool) -> std::path::PathBuf {
    // A unit quad of two triangles with a texture seam down the middle: the
    // vertices on the seam are duplicated (same position and normal, other u).
    let pos: [[f32; 3]; 6] = [
        [0.0, 0.0, 0.0],
        [0.5, 0.0, 0.0],
        [0.5, 1.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.5, 0.0, 0.0],
        [0.5, 1.0, 0.0],
    ];
    let uv: [[f32; 2]; 6] = [
        [0.0, 1.0],
        [0.5, 1.0],
        [0.5, 0.0],
        [0.0, 0.0],
        [0.25, 1.0],
        [0.25, 0.0],
    ];
    let idx: [u16; 12] = [0, 1, 2, 0, 2, 3, 4, 6, 5, 6, 7, 5];
    // Right half: vertices 4, 5 (seam), 6 = (1, 0), 7 = (1, 1).
    let mut pos = pos.to_vec();
    pos.push([1.0, 0.0, 0.0]);
    pos.push([1.0, 1.0, 0.0]);
    let mut uv = uv.to_vec();
    uv.push([0.75, 1.0]);
    uv.push([0.75, 0.0]);
    let mut bin = Vec::new();
    for p in &pos {
        for x in p {
            bin.extend_from_slice(&x.to_le_bytes());
        }
    }
    let uv_off = bin.len();
    for t in &uv {
        for x in t {
            bin.extend_from_slice(&x.to_le_bytes());
        }
    }
    let idx_off = bin.len();
    for i in idx {
        bin.extend_from_slice(&i.to_le_bytes());
    }
    let total = bin.len();
    let attrs = if with_uv {
        r#""POSITION": 0, "TEXCOORD_0": 1"#
    } else {
        r#""POSITION": 0"#
    };
    let uri = if glb {
        String::new()
    } else {
        r#", "uri": "quad.bin""#.to_string()
    };
    let json = format!(
        r#"{{"asset": {{"version": "2.0"}}, "scene": 0, "scenes": [{{"nodes": [0]}}], "nodes": [{{"mesh": 0}}],
"meshes": [{{"primitives": [{{"attributes": {{{attrs}}}, "indices": 2}}]}}],
"buffers": [{{"byteLength": {total}{uri}}}],
"bufferViews": [{{"buffer": 0, "byteOffset": 0, "byteLength": {uv_off}}}, {{"buffer": 0, "byteOffset": {uv_off}, "byteLength": {}}}, {{"buffer": 0, "byteOffset": {idx_off}, "byteLength": 24}}],
"accessors": [{{"bufferView": 0, "componentType": 5126, "count": 8, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]}},
{{"bufferView": 1, "componentType": 5126, "count": 8, "type": "VEC2"}},
{{"bufferView": 2, "componentType": 5123, "count": 12, "type": "SCALAR"}}]}}"#,
        idx_off - uv_off
    );
    if glb {
        let mut j = json.into_bytes();
        while j.len() % 4 != 0 {
            j.push(b' ');
        }
        let mut b = bin.clone();
        while b.len() % 4 != 0 {
            b.push(0);
        }
        let len = 12 + 8 + j.len() + 8 + b.len();
        let mut out = Vec::new();
        out.extend_from_slice(b"glTF");
        out.extend_from_slice(&2u32.to_le_bytes());
        out.extend_from_slice(&(len as u32).to_le_bytes());
        out.extend_from_slice(&(j.len() as u32).to_le_bytes());
        out.extend_from_slice(b"JSON");
        out.extend_from_slice(&j);
        out.extend_from_slice(&(b.len() as u32).to_le_bytes());
        out.extend_from_slice(b"BIN\0");
        out.extend_from_slice(&b);
        let p = dir.join("quad.glb");
        std::fs::write(&p, out).unwrap();
        p
    } else {
        std::fs::write(dir.join("quad.bin"), &bin).unwrap();
        let p = dir.join("quad.gltf");
        std::fs::write(&p, json).unwrap();
        p
    }
}

#[test]
fn gltf_with_a_seam_loads_and_has_no_hole_at_the_seam() {
    let tmp = tempfile::tempdir().unwrap();
    let depth = 0.05;
    let s = bumps(Border::Wrap, depth);
    let params = MarchParams::new(48.0, 4, Skips::Count(2)).unwrap();
    for glb in [false, true] {
        let path = write_gltf(tmp.path(), glb, true);
        let mesh = gltf_io::load(&path, view::mesh::shapes::CENTRE).expect("loads");
        assert_eq!(mesh.triangles.len(), 4);
        let scene = MeshScene::new(mesh, depth as f64, 1.0);
        // The seam's two side faces are shared (same positions and normals).
        let shared = scene.shared.iter().flatten().filter(|&&x| x).count();
        assert_eq!(
            shared, 6,
            "two diagonals + the seam, each seen from both sides"
        );
        let mut checked = 0;
        for (angle, az) in [(0.0, -90.0), (40.0, 0.0), (60.0, 180.0)] {
            let cam = camera(angle, az, depth, 48);
            for i in 0..48 * 48 {
                let (o, w) = pixel_ray(&cam, i);
                // An open mesh has no walls at its border (as the quad, design §6):
                // rays entering through a border side face are not required to hit.
                let (segs, _) = scene.intervals(o, w);
                let border = segs.iter().any(|g| match g.enter.face {
                    Face::Side(k) => !scene.shared[g.prism as usize][k as usize],
                    _ => false,
                });
                if hits_base(&scene, o, w) && !border {
                    checked += 1;
                    let h = trace_ray(&s, &scene, Method::Zones, &params, None, o, w);
                    assert!(h.hit, "glb={glb} {angle}/{az} pixel {i}: hole");
                }
            }
        }
        assert!(checked > 2000, "{checked}");
    }
}

#[test]
fn bad_meshes_get_clear_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let p = write_gltf(tmp.path(), false, false);
    let e = gltf_io::load(&p, [0.0; 3]).unwrap_err().to_string();
    assert!(e.contains("quad.gltf") && e.contains("TEXCOORD_0"), "{e}");
    let junk = tmp.path().join("junk.glb");
    std::fs::write(&junk, b"glTF\x02\0\0\0garbage").unwrap();
    let e = gltf_io::load(&junk, [0.0; 3]).unwrap_err().to_string();
    assert!(e.contains("junk.glb") && !e.contains('\n'), "{e}");
    let e = gltf_io::load(tmp.path(), [0.0; 3]).unwrap_err().to_string();
    assert!(e.contains("not a regular file"), "{e}");
    // Truncated buffer: the declared length exceeds the file.
    let p = write_gltf(tmp.path(), false, true);
    std::fs::write(tmp.path().join("quad.bin"), [0u8; 10]).unwrap();
    let e = gltf_io::load(&p, [0.0; 3]).unwrap_err().to_string();
    assert!(e.contains("buffer 0 has 10 bytes"), "{e}");

    use view::mesh::Mesh;
    let quad = |pos: Vec<[f64; 3]>, uv: Vec<[f64; 2]>, tri: Vec<[u32; 3]>| {
        Mesh::new("t", pos, None, uv, None, tri)
    };
    // Degenerate triangles are dropped and counted; none left is an error.
    let m = quad(
        vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [2.0, 0.0, 0.0]],
        vec![[0.0; 2], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]],
        vec![[0, 1, 2], [0, 1, 3]],
    )
    .unwrap();
    assert_eq!((m.triangles.len(), m.dropped), (1, 1));
    assert!(
        m.normals.iter().all(|n| n[2] == 1.0),
        "normals computed from the faces"
    );
    let zero_uv = quad(
        vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        vec![[0.5; 2]; 3],
        vec![[0, 1, 2]],
    );
    assert!(zero_uv
        .unwrap_err()
        .to_string()
        .contains("no usable triangle"));
    let nan = quad(
        vec![[f64::NAN; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        vec![[0.0; 2]; 3],
        vec![[0, 1, 2]],
    );
    assert!(nan.unwrap_err().to_string().contains("non-finite"));
    let oob = quad(vec![[0.0; 3]; 3], vec![[0.0; 2]; 3], vec![[0, 1, 7]]);
    assert!(oob.unwrap_err().to_string().contains("vertex index 7"));
    assert!(Shape::from_name("teapot")
        .unwrap_err()
        .to_string()
        .contains("unknown mesh"));
}

/// The built-in plane is the quad: the same prism and the same texture
/// mapping, so the mesh tracer must reproduce `render_cpu` (the quad
/// renderer) — hit for hit, colour within 2 levels (f64 vs f32 entry points).
#[test]
fn plane_mesh_reproduces_the_quad() {
    use view::cpu::render_cpu;
    use view::mesh::render_mesh_cpu;
    use view::Light;
    use view::RenderConfig;
    let depth = 0.07;
    let s = bumps(Border::Wrap, depth);
    let scene = MeshScene::new(Shape::Plane.mesh(1), depth as f64, 1.0);
    for (angle, az) in [(0.0, -90.0), (45.0, -60.0), (75.0, 20.0)] {
        let camera = camera(angle, az, depth, 64);
        for method in [Method::Relief, Method::Zones] {
            let cfg = RenderConfig {
                camera,
                method,
                params: MarchParams::new(40.0, 4, Skips::Count(2)).unwrap(),
                light: Light::default(),
                debug: None,
            };
            let quad = render_cpu(&s, &cfg);
            let mesh = render_mesh_cpu(&s, &scene, &cfg);
            let hits_differ = quad
                .hits
                .iter()
                .zip(&mesh.hits)
                .filter(|(q, m)| q.hit != m.hit)
                .count();
            let far = quad
                .rgba
                .chunks(4)
                .zip(mesh.rgba.chunks(4))
                .filter(|(a, b)| a.iter().zip(b.iter()).any(|(x, y)| x.abs_diff(*y) > 2))
                .count();
            eprintln!("{angle}/{az} {method:?}: {hits_differ} hit/miss differences, {far} pixels beyond 2 levels");
            // Measured: 0 and 0 at every view. Allowed: 0.1% of the pixels, for
            // rays whose f64 (mesh) and f32 (quad) entry points round to
            // different sides of a face or of the surface.
            assert!(hits_differ <= 4, "{angle}/{az} {method:?}: {hits_differ}");
            assert!(far <= 4, "{angle}/{az} {method:?}: {far}");
        }
    }
}

/// The built-in cube at grazing views (the viewer's mesh: 64 segments, uv
/// scale 1, depth 0.08, 128²): every ray that meets the base cube meets the
/// displaced surface. Found by comparing `--depth 0.08` with `--depth 0.0001`
/// hit buffers: 101 pixels at 70°/35°, 52 at 60°/35°, 43 at 70°/0° lost, all
/// near a cube edge, with no prism interval found.
#[test]
fn the_cube_is_watertight_at_grazing_views() {
    let depth = 0.08;
    let s = bumps(Border::Wrap, depth);
    let params = MarchParams::new(24.0, 2, Skips::Count(2)).unwrap();
    let scene = MeshScene::new(Shape::Cube.mesh(64), depth as f64, 1.0);
    let size = 128;
    let mut lost = Vec::new();
    let mut checked = 0;
    for (angle, az) in [(70.0, 35.0), (60.0, 35.0), (70.0, 0.0)] {
        let cam = camera(angle, az, depth, size);
        for i in 0..(size * size) as usize {
            let (o, w) = pixel_ray(&cam, i);
            if !hits_base(&scene, o, w) {
                continue;
            }
            checked += 1;
            let h = trace_ray(&s, &scene, Method::Linear, &params, None, o, w);
            if !h.hit {
                lost.push((angle, az, i, h.segments));
            }
        }
    }
    assert!(checked > 10_000, "only {checked} base-mesh rays checked");
    assert!(
        lost.is_empty(),
        "{} of {checked} rays meet the base cube but not the surface, e.g. {:?}",
        lost.len(),
        &lost[..lost.len().min(8)]
    );
}
