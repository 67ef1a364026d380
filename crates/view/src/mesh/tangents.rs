//! Tangents by MikkTSpace (the `bevy_mikktspace` crate, a safe Rust port without dependencies; the algorithm glTF and
//! Blender use), for meshes whose file gives none. MikkTSpace writes one
//! tangent per triangle corner; the mesh keeps one per vertex, so the
//! corners of a vertex are averaged (they agree on smooth, unmirrored
//! regions; a vertex whose corners disagree in handedness takes the sign of
//! the majority — split such vertices in the file for exact results).

use super::{cross, dot, normalized, Mesh};

struct Corners<'a> {
    mesh: &'a Mesh,
    sum: Vec<[f64; 3]>,
    sign: Vec<f64>,
}

impl bevy_mikktspace::Geometry for Corners<'_> {
    fn num_faces(&self) -> usize {
        self.mesh.triangles.len()
    }
    fn num_vertices_of_face(&self, _face: usize) -> usize {
        3
    }
    fn position(&self, face: usize, vert: usize) -> [f32; 3] {
        self.mesh.positions[self.mesh.triangles[face][vert] as usize].map(|x| x as f32)
    }
    fn normal(&self, face: usize, vert: usize) -> [f32; 3] {
        self.mesh.normals[self.mesh.triangles[face][vert] as usize].map(|x| x as f32)
    }
    fn tex_coord(&self, face: usize, vert: usize) -> [f32; 2] {
        self.mesh.uvs[self.mesh.triangles[face][vert] as usize].map(|x| x as f32)
    }
    fn set_tangent(&mut self, ts: Option<bevy_mikktspace::TangentSpace>, face: usize, vert: usize) {
        let Some(ts) = ts else { return };
        let t = ts.tangent_encoded();
        let i = self.mesh.triangles[face][vert] as usize;
        for (acc, &x) in self.sum[i].iter_mut().zip(&t[..3]) {
            *acc += x as f64;
        }
        self.sign[i] += t[3] as f64;
    }
}

/// One unit tangent per vertex with the bitangent sign in `w`; vertices no
/// triangle uses, or whose tangent vanishes, get a tangent perpendicular to
/// their normal.
pub fn generate(mesh: &Mesh) -> Vec<[f64; 4]> {
    let n = mesh.positions.len();
    let mut c = Corners {
        mesh,
        sum: vec![[0.0; 3]; n],
        sign: vec![0.0; n],
    };
    // A failure leaves the sums at zero: those vertices get a perpendicular below.
    let _ = bevy_mikktspace::generate_tangents(&mut c);
    (0..n)
        .map(|i| {
            let nrm = mesh.normals[i];
            // Project onto the tangent plane, then normalize.
            let t = c.sum[i];
            let t = [
                t[0] - nrm[0] * dot(t, nrm),
                t[1] - nrm[1] * dot(t, nrm),
                t[2] - nrm[2] * dot(t, nrm),
            ];
            let t = if dot(t, t) > 1e-24 {
                normalized(t)
            } else {
                any_perpendicular(nrm)
            };
            let w = if c.sign[i] < 0.0 { -1.0 } else { 1.0 };
            [t[0], t[1], t[2], w]
        })
        .collect()
}

fn any_perpendicular(n: [f64; 3]) -> [f64; 3] {
    let a = if n[0].abs() < 0.9 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    normalized(cross(cross(n, a), n))
}
