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

/// Most distinct vertices (after merging identical ones) that may share one
/// position before MikkTSpace is bypassed: its vertex welding compares the
/// vertices of a position cell pairwise, so thousands at one point are
/// quadratic (issue 21: 16384 copies of 32 triangles took over a minute).
pub const MAX_VERTICES_PER_POSITION: usize = 64;

/// One unit tangent per vertex with the bitangent sign in `w`; vertices no
/// triangle uses, or whose tangent vanishes, get a tangent perpendicular to
/// their normal.
///
/// Linear in the mesh size: vertices with bit-identical position, normal and
/// uv are merged and repeated triangles (the same merged corners) are given
/// to MikkTSpace once — it welds such vertices itself, and a repeated face
/// only scales the sums that are normalized, so the tangents are the same.
/// If some position still carries more than [`MAX_VERTICES_PER_POSITION`]
/// distinct vertices, the per-triangle (Lengyel) tangents are accumulated
/// instead ([`generate_linear`]); [`generated_by_mikktspace`] says which.
pub fn generate(mesh: &Mesh) -> Vec<[f64; 4]> {
    generate_counted(mesh).0
}

/// Whether [`generate`] uses MikkTSpace for this mesh (else the linear fallback).
pub fn generated_by_mikktspace(mesh: &Mesh) -> bool {
    let (unique, of) = merge_vertices(mesh);
    let _ = of;
    max_per_position(mesh, &unique) <= MAX_VERTICES_PER_POSITION
}

fn key(mesh: &Mesh, i: usize) -> [u64; 8] {
    let p = mesh.positions[i];
    let n = mesh.normals[i];
    let t = mesh.uvs[i];
    [
        p[0].to_bits(),
        p[1].to_bits(),
        p[2].to_bits(),
        n[0].to_bits(),
        n[1].to_bits(),
        n[2].to_bits(),
        t[0].to_bits(),
        t[1].to_bits(),
    ]
}

/// The first vertex of each class of bit-identical vertices, and each
/// vertex's class.
fn merge_vertices(mesh: &Mesh) -> (Vec<usize>, Vec<u32>) {
    let n = mesh.positions.len();
    let mut map: std::collections::HashMap<[u64; 8], u32> = std::collections::HashMap::new();
    let mut unique = Vec::new();
    let mut of = Vec::with_capacity(n);
    for i in 0..n {
        let k = *map.entry(key(mesh, i)).or_insert_with(|| {
            unique.push(i);
            (unique.len() - 1) as u32
        });
        of.push(k);
    }
    (unique, of)
}

fn max_per_position(mesh: &Mesh, unique: &[usize]) -> usize {
    let mut per: std::collections::HashMap<[u64; 3], usize> = std::collections::HashMap::new();
    let mut most = 0;
    for &i in unique {
        let c = per.entry(mesh.positions[i].map(f64::to_bits)).or_default();
        *c += 1;
        most = most.max(*c);
    }
    most
}

fn generate_counted(mesh: &Mesh) -> (Vec<[f64; 4]>, bool) {
    let n = mesh.positions.len();
    let (unique, of) = merge_vertices(mesh);
    if max_per_position(mesh, &unique) > MAX_VERTICES_PER_POSITION {
        return (generate_linear(mesh), false);
    }
    // The reduced mesh: merged vertices, each distinct triangle once.
    let mut seen = std::collections::HashSet::new();
    let triangles: Vec<[u32; 3]> = mesh
        .triangles
        .iter()
        .map(|t| t.map(|i| of[i as usize]))
        .filter(|t| seen.insert(*t))
        .collect();
    drop(seen);
    let reduced = Mesh {
        name: String::new(),
        positions: unique.iter().map(|&i| mesh.positions[i]).collect(),
        normals: unique.iter().map(|&i| mesh.normals[i]).collect(),
        shell_normals: Vec::new(),
        uvs: unique.iter().map(|&i| mesh.uvs[i]).collect(),
        tangents: Vec::new(),
        triangles,
        dropped: 0,
        against_winding: 0,
        tangents_regenerated: 0,
    };
    let per_unique = mikktspace(&reduced);
    ((0..n).map(|i| per_unique[of[i] as usize]).collect(), true)
}

fn finish(mesh: &Mesh, sum: &[[f64; 3]], sign: &[f64]) -> Vec<[f64; 4]> {
    (0..mesh.positions.len())
        .map(|i| {
            let nrm = mesh.normals[i];
            // Project onto the tangent plane, then normalize.
            let t = sum[i];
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
            let w = if sign[i] < 0.0 { -1.0 } else { 1.0 };
            [t[0], t[1], t[2], w]
        })
        .collect()
}

fn mikktspace(mesh: &Mesh) -> Vec<[f64; 4]> {
    let n = mesh.positions.len();
    let mut c = Corners {
        mesh,
        sum: vec![[0.0; 3]; n],
        sign: vec![0.0; n],
    };
    // A failure leaves the sums at zero: those vertices get a perpendicular below.
    let _ = bevy_mikktspace::generate_tangents(&mut c);
    finish(mesh, &c.sum, &c.sign)
}

/// Per-triangle tangents from the uv derivatives (Lengyel), summed per
/// vertex with the triangle's area weight, bitangent sign by majority; one
/// pass over the triangles.
pub fn generate_linear(mesh: &Mesh) -> Vec<[f64; 4]> {
    let n = mesh.positions.len();
    let mut sum = vec![[0.0f64; 3]; n];
    let mut bsum = vec![[0.0f64; 3]; n];
    for t in &mesh.triangles {
        let [a, b, c] = t.map(|i| mesh.positions[i as usize]);
        let [ua, ub, uc] = t.map(|i| mesh.uvs[i as usize]);
        let e1 = super::sub(b, a);
        let e2 = super::sub(c, a);
        let (s1, t1) = (ub[0] - ua[0], ub[1] - ua[1]);
        let (s2, t2) = (uc[0] - ua[0], uc[1] - ua[1]);
        let det = s1 * t2 - s2 * t1;
        if det == 0.0 || !det.is_finite() {
            continue;
        }
        let r = 1.0 / det;
        let tan: [f64; 3] = std::array::from_fn(|k| (e1[k] * t2 - e2[k] * t1) * r);
        let bit: [f64; 3] = std::array::from_fn(|k| (e2[k] * s1 - e1[k] * s2) * r);
        for &i in t {
            sum[i as usize] = super::add(sum[i as usize], tan);
            bsum[i as usize] = super::add(bsum[i as usize], bit);
        }
    }
    let sign: Vec<f64> = (0..n)
        .map(|i| dot(cross(mesh.normals[i], sum[i]), bsum[i]))
        .collect();
    finish(mesh, &sum, &sign)
}

fn any_perpendicular(n: [f64; 3]) -> [f64; 3] {
    let a = if n[0].abs() < 0.9 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    normalized(cross(cross(n, a), n))
}
