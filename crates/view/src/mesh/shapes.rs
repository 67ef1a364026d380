//! Built-in preview shapes: `plane`, `cube`, `cylinder`, `sphere`, `torus`,
//! each fitting the unit box centred on [`CENTRE`] (the quad's footprint), with
//! texture coordinates, unit normals and MikkTSpace tangents.
//!
//! Where a texture seam splits a vertex (the sphere's and cylinder's `u = 0/1`
//! meridian, the torus' two seams, the cube's and cylinder's edges), both
//! copies get the *same* position and the *same* normal: neighbouring prisms
//! then share their side faces exactly, so no crack opens between their lids
//! (`docs/meshes.md`, "Seams"). On the cube and the cylinder's rims that
//! normal is the average of the faces meeting there (the shell is rounded at
//! the edges; the base surface is still the flat-faced shape).

use super::{normalized, Mesh, MeshError};

/// Where the built-in shapes are centred: the quad's centre, so that the
/// camera's orbit flags mean the same for a shape as for the quad.
pub const CENTRE: [f64; 3] = [0.5, -0.5, 0.0];

/// A built-in shape.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Shape {
    /// The unit quad (two triangles), as the quad renderer's tile.
    Plane,
    /// A unit cube, one (u, v) square per face.
    Cube,
    /// A cylinder of diameter 1 and height 1 with caps, `u` around, `v` along.
    Cylinder,
    /// A sphere of diameter 1, `u` = longitude, `v` = latitude.
    Sphere,
    /// A torus (major radius 0.35, minor 0.15), `u` around the axis, `v` around the tube.
    Torus,
}

impl Shape {
    /// Every shape.
    pub const ALL: [Shape; 5] = [
        Shape::Plane,
        Shape::Cube,
        Shape::Cylinder,
        Shape::Sphere,
        Shape::Torus,
    ];

    /// The name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Shape::Plane => "plane",
            Shape::Cube => "cube",
            Shape::Cylinder => "cylinder",
            Shape::Sphere => "sphere",
            Shape::Torus => "torus",
        }
    }

    /// The shape by its command-line name.
    pub fn from_name(name: &str) -> Result<Shape, MeshError> {
        Shape::ALL
            .into_iter()
            .find(|s| s.name() == name)
            .ok_or_else(|| MeshError::UnknownShape(name.to_string()))
    }

    /// The mesh of this shape with `segments` subdivisions around (and half
    /// as many along, for the sphere and torus); ignored by plane and cube.
    pub fn mesh(self, segments: u32) -> Mesh {
        let seg = segments.clamp(3, 1024);
        let (p, n, uv, tri) = match self {
            Shape::Plane => plane(),
            Shape::Cube => cube(),
            Shape::Cylinder => cylinder(seg),
            Shape::Sphere => sphere(seg, (seg / 2).max(2)),
            Shape::Torus => torus(seg, (seg / 2).max(3)),
        };
        let p = p
            .into_iter()
            .map(|v| [v[0] + CENTRE[0], v[1] + CENTRE[1], v[2] + CENTRE[2]]);
        Mesh::new(self.name(), p.collect(), Some(n), uv, None, tri)
            .expect("built-in shapes are valid meshes")
    }
}

type Parts = (Vec<[f64; 3]>, Vec<[f64; 3]>, Vec<[f64; 2]>, Vec<[u32; 3]>);

fn plane() -> Parts {
    // s along +x, t along −y: the quad's mapping (camera module docs).
    let p = vec![
        [-0.5, 0.5, 0.0],
        [0.5, 0.5, 0.0],
        [0.5, -0.5, 0.0],
        [-0.5, -0.5, 0.0],
    ];
    let n = vec![[0.0, 0.0, 1.0]; 4];
    let uv = vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
    // Counter-clockwise seen from +z.
    (p, n, uv, vec![[0, 2, 1], [0, 3, 2]])
}

fn cube() -> Parts {
    let (mut p, mut n, mut uv, mut tri) = (vec![], vec![], vec![], vec![]);
    // Each face: outward normal f, in-face axes a (u) and b (v) with a × b = ... chosen so that
    // (a, −b, f) is right-handed, i.e. u runs along a and v along −(… ) as on the plane.
    let faces: [([f64; 3], [f64; 3], [f64; 3]); 6] = [
        ([0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]),
        ([0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
        ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]),
        ([-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]),
        ([0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]),
        ([0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]),
    ];
    for (f, a, b) in faces {
        let base = p.len() as u32;
        for (du, dv) in [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)] {
            let v: [f64; 3] =
                std::array::from_fn(|k| 0.5 * f[k] + (du - 0.5) * a[k] + (dv - 0.5) * b[k]);
            p.push(v);
            // The corner's normal: the average of the three faces meeting there.
            n.push(normalized(v));
            uv.push([du, dv]);
        }
        // u along a, v along b; the outward normal is b × a for (a, b, f) oriented as faces[0].
        let ccw = super::dot(super::cross(a, b), f) > 0.0;
        if ccw {
            tri.push([base, base + 1, base + 2]);
            tri.push([base, base + 2, base + 3]);
        } else {
            tri.push([base, base + 2, base + 1]);
            tri.push([base, base + 3, base + 2]);
        }
    }
    (p, n, uv, tri)
}

fn cylinder(seg: u32) -> Parts {
    let (mut p, mut n, mut uv, mut tri) = (vec![], vec![], vec![], vec![]);
    let r = 0.5;
    let rim = |z: f64, c: f64, s: f64| normalized([c, s, z.signum()]);
    // Side: rings at z = +0.5 (v = 0) and z = −0.5 (v = 1), seam duplicated at u = 1.
    for (ring, z) in [0.5f64, -0.5].into_iter().enumerate() {
        for i in 0..=seg {
            let u = i as f64 / seg as f64;
            let a = u * std::f64::consts::TAU;
            // The seam copy (u = 1) repeats u = 0 bit for bit.
            let (s, c) = if i == seg { (0.0, 1.0) } else { a.sin_cos() };
            p.push([r * c, r * s, z]);
            n.push(rim(z, c, s));
            uv.push([u, ring as f64]);
        }
    }
    let row = seg + 1;
    for i in 0..seg {
        let (a, b, c, d) = (i, i + 1, row + i + 1, row + i);
        // Outward: counter-clockwise seen from outside.
        tri.push([a, d, c]);
        tri.push([a, c, b]);
    }
    // Caps: a centre vertex and a rim ring (rim normals shared with the side).
    for z in [0.5f64, -0.5] {
        let centre = p.len() as u32;
        p.push([0.0, 0.0, z]);
        n.push([0.0, 0.0, z.signum()]);
        uv.push([0.5, 0.5]);
        let first = p.len() as u32;
        for i in 0..seg {
            let a = i as f64 / seg as f64 * std::f64::consts::TAU;
            let (s, c) = a.sin_cos();
            p.push([r * c, r * s, z]);
            n.push(rim(z, c, s));
            uv.push([0.5 + 0.5 * c, 0.5 - 0.5 * s * z.signum()]);
        }
        for i in 0..seg {
            let (a, b) = (first + i, first + (i + 1) % seg);
            if z > 0.0 {
                tri.push([centre, a, b]);
            } else {
                tri.push([centre, b, a]);
            }
        }
    }
    (p, n, uv, tri)
}

fn sphere(seg: u32, rings: u32) -> Parts {
    let (mut p, mut n, mut uv, mut tri) = (vec![], vec![], vec![], vec![]);
    for j in 0..=rings {
        let v = j as f64 / rings as f64;
        let th = v * std::f64::consts::PI; // 0 at the north pole
        for i in 0..=seg {
            let u = i as f64 / seg as f64;
            let ph = u * std::f64::consts::TAU;
            // The seam copy (u = 1) repeats u = 0 bit for bit.
            let (sp, cp) = if i == seg { (0.0, 1.0) } else { ph.sin_cos() };
            let d = [th.sin() * cp, th.sin() * sp, th.cos()];
            // Exact poles: one position and normal for every copy.
            let d = if j == 0 {
                [0.0, 0.0, 1.0]
            } else if j == rings {
                [0.0, 0.0, -1.0]
            } else {
                d
            };
            p.push([0.5 * d[0], 0.5 * d[1], 0.5 * d[2]]);
            n.push(d);
            uv.push([u, v]);
        }
    }
    let row = seg + 1;
    for j in 0..rings {
        for i in 0..seg {
            let (a, b, c, d) = (
                j * row + i,
                j * row + i + 1,
                (j + 1) * row + i + 1,
                (j + 1) * row + i,
            );
            // The pole rows: each quad degenerates to one triangle.
            if j + 1 < rings {
                tri.push([a, d, c]);
            }
            if j > 0 {
                tri.push([a, c, b]);
            }
        }
    }
    (p, n, uv, tri)
}

fn torus(seg: u32, tube: u32) -> Parts {
    let (big, small) = (0.35f64, 0.15f64);
    let (mut p, mut n, mut uv, mut tri) = (vec![], vec![], vec![], vec![]);
    for j in 0..=tube {
        let v = j as f64 / tube as f64;
        let b = v * std::f64::consts::TAU;
        let (sb, cb) = b.sin_cos();
        for i in 0..=seg {
            let u = i as f64 / seg as f64;
            let a = u * std::f64::consts::TAU;
            let (sa, ca) = a.sin_cos();
            // Seams: the last copies repeat the first exactly.
            let (sa, ca) = if i == seg { (0.0, 1.0) } else { (sa, ca) };
            let (sb, cb) = if j == tube { (0.0, 1.0) } else { (sb, cb) };
            let d = [cb * ca, cb * sa, sb];
            p.push([(big + small * cb) * ca, (big + small * cb) * sa, small * sb]);
            n.push(d);
            uv.push([u, v]);
        }
    }
    let row = seg + 1;
    for j in 0..tube {
        for i in 0..seg {
            let (a, b, c, d) = (
                j * row + i,
                j * row + i + 1,
                (j + 1) * row + i + 1,
                (j + 1) * row + i,
            );
            tri.push([a, b, c]);
            tri.push([a, c, d]);
        }
    }
    (p, n, uv, tri)
}
