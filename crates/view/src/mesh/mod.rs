//! Base meshes for displacement over triangles (the paper's Section 2;
//! `docs/meshes.md`): a triangle mesh with per-vertex positions, unit normals,
//! texture coordinates and tangents, built in ([`shapes`]) or read from glTF
//! ([`gltf_io`]), validated once ([`Mesh::new`]); the prism extruded from every
//! triangle ([`prism`]); a bounding-volume hierarchy over the prisms
//! ([`bvh`]); the CPU reference tracer that runs the marchers per prism segment
//! ([`trace`]); and the exact oracle that judges it ([`oracle`]).
//!
//! World space is the quad's (`crate::camera`): built-in shapes are centred on
//! the quad's orbit centre and sized to fit a unit box, glTF meshes are scaled
//! into the same box, so the camera flags mean the same thing for a mesh as
//! for the quad, and the displacement depth (quad widths) is world units.

// `!(a > b)` is deliberate: it is true when either side is NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod bvh;
#[cfg(feature = "gltf")]
pub mod gltf_io;
pub mod oracle;
pub mod prism;
pub mod shapes;
pub mod tangents;
pub mod trace;
pub mod walk;

pub use prism::Prism;
pub use shapes::Shape;
pub use trace::{render_mesh_cpu, MeshHit, MeshScene};

/// Most triangles a mesh may have (memory is bounded before allocating prisms).
pub const MAX_TRIANGLES: usize = 1 << 22;

/// Why a mesh cannot be used (the input's fault; messages name the file where there is one).
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    /// A glTF file that does not parse or lacks what the renderer needs.
    #[error("{path}: {reason}")]
    Gltf {
        /// The file.
        path: std::path::PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// Array lengths that do not match, indices out of range, too many triangles.
    #[error("mesh {name}: {reason}")]
    Invalid {
        /// The mesh's name (file or built-in shape).
        name: String,
        /// What is wrong.
        reason: String,
    },
    /// An unknown built-in shape name.
    #[error(
        "unknown mesh `{0}` (expected plane, cube, cylinder, sphere, torus, or a .gltf/.glb file)"
    )]
    UnknownShape(String),
}

/// A triangle mesh as the renderer uses it. Build it with [`Mesh::new`], which
/// validates and repairs what can be repaired (documented there).
#[derive(Debug, Clone, PartialEq)]
pub struct Mesh {
    /// Name for messages (file name or shape name).
    pub name: String,
    /// Vertex positions (world).
    pub positions: Vec<[f64; 3]>,
    /// Unit vertex normals, for shading (the tangent frame of the normal map).
    pub normals: Vec<[f64; 3]>,
    /// Unit extrusion directions of the shell: the prism's lid is
    /// `V + depth·m`. The [`Mesh::normals`] welded over vertices at the same
    /// position (`docs/meshes.md` §1, "Hard edges"): where a file splits a
    /// vertex into several normals (a flat-shaded cube's edges), every copy
    /// gets the normalized sum of the distinct normals, so neighbouring
    /// prisms share their side face and the shell has no crack; elsewhere
    /// it is the normal itself, bit for bit.
    pub shell_normals: Vec<[f64; 3]>,
    /// Texture coordinates (u, v) = (s, t) of the height map, unscaled.
    pub uvs: Vec<[f64; 2]>,
    /// Unit tangents (∂P/∂s direction) with the bitangent sign in `w`
    /// (`B = w·(N × T)`, glTF/MikkTSpace convention).
    pub tangents: Vec<[f64; 4]>,
    /// Triangles, counter-clockwise seen from outside (the normals' side).
    pub triangles: Vec<[u32; 3]>,
    /// Triangles dropped by [`Mesh::new`] because they have no area in
    /// space or in (u, v): they cannot carry a prism.
    pub dropped: usize,
    /// Triangles kept whose vertex normals do not all lie on the side of
    /// their winding (`n_i · ((V_1 − V_0) × (V_2 − V_0)) ≤ 0` for some `i`):
    /// inward-facing files, or normals that disagree across a triangle.
    /// Kept as they are (`docs/meshes.md` §1, "Inconsistent normals"); counted
    /// so that the CLI can say so.
    pub against_winding: usize,
    /// Vertices whose given tangent was unusable (zero, shorter than 1e-6, or
    /// not finite: an all-zero TANGENT would flatten the normal map's shading)
    /// and was replaced by a generated one ([`tangents`]); counted so that the
    /// CLI can say so. 0 when the file gives none (all are generated then).
    pub tangents_regenerated: usize,
}

impl Mesh {
    /// Validates and builds a mesh.
    ///
    /// - Lengths must match and indices be in range (error otherwise).
    /// - Non-finite values are an error.
    /// - Triangles with zero area in space or zero area in (u, v) are
    ///   dropped and counted in [`Mesh::dropped`] (no prism, no texture
    ///   mapping can be defined on them); if none remains it is an error.
    /// - Normals that are zero are replaced by the area-weighted face normal
    ///   of the vertex's triangles; every normal is renormalized.
    /// - Tangents: `None` generates MikkTSpace tangents ([`tangents`]); given
    ///   tangents that are zero or not finite are replaced by generated ones
    ///   and counted in [`Mesh::tangents_regenerated`].
    /// - Shell normals: [`weld_normals`] of the (repaired) normals.
    /// - Normals against the winding are kept and counted
    ///   ([`Mesh::against_winding`]).
    pub fn new(
        name: &str,
        positions: Vec<[f64; 3]>,
        normals: Option<Vec<[f64; 3]>>,
        uvs: Vec<[f64; 2]>,
        tangents: Option<Vec<[f64; 4]>>,
        triangles: Vec<[u32; 3]>,
    ) -> Result<Mesh, MeshError> {
        let bad = |reason: String| MeshError::Invalid {
            name: name.to_string(),
            reason,
        };
        let n = positions.len();
        if uvs.len() != n {
            return Err(bad(format!(
                "{} texture coordinates for {n} vertices",
                uvs.len()
            )));
        }
        if triangles.len() > MAX_TRIANGLES {
            return Err(bad(format!(
                "{} triangles, more than the limit {MAX_TRIANGLES}",
                triangles.len()
            )));
        }
        if let Some(t) = &tangents {
            if t.len() != n {
                return Err(bad(format!("{} tangents for {n} vertices", t.len())));
            }
        }
        if let Some(nm) = &normals {
            if nm.len() != n {
                return Err(bad(format!("{} normals for {n} vertices", nm.len())));
            }
        }
        if positions.iter().flatten().any(|v| !v.is_finite())
            || uvs.iter().flatten().any(|v| !v.is_finite())
        {
            return Err(bad("non-finite position or texture coordinate".into()));
        }
        for (k, t) in triangles.iter().enumerate() {
            if let Some(&i) = t.iter().find(|&&i| i as usize >= n) {
                return Err(bad(format!(
                    "triangle {k} has vertex index {i}, but there are {n} vertices"
                )));
            }
        }
        let kept: Vec<[u32; 3]> = triangles
            .iter()
            .copied()
            .filter(|t| {
                let [a, b, c] = t.map(|i| positions[i as usize]);
                let [ua, ub, uc] = t.map(|i| uvs[i as usize]);
                let area3 = norm(cross(sub(b, a), sub(c, a)));
                let area2 = (ub[0] - ua[0]) * (uc[1] - ua[1]) - (ub[1] - ua[1]) * (uc[0] - ua[0]);
                let scale = norm(sub(b, a)).max(norm(sub(c, a))).max(1e-300);
                area3 > 1e-12 * scale * scale && area2.abs() > 1e-14
            })
            .collect();
        let dropped = triangles.len() - kept.len();
        if kept.is_empty() {
            return Err(bad(format!(
                "no usable triangle ({dropped} without area in space or in texture coordinates)"
            )));
        }
        // Area-weighted face normals for vertices without a usable normal.
        let mut face_sum = vec![[0.0f64; 3]; n];
        for t in &kept {
            let [a, b, c] = t.map(|i| positions[i as usize]);
            let fnrm = cross(sub(b, a), sub(c, a));
            for &i in t {
                face_sum[i as usize] = add(face_sum[i as usize], fnrm);
            }
        }
        let normals: Vec<[f64; 3]> = (0..n)
            .map(|i| {
                let given = normals
                    .as_ref()
                    .map(|v| v[i])
                    .filter(|v| v.iter().all(|x| x.is_finite()) && norm(*v) > 1e-12);
                let v = given.unwrap_or(face_sum[i]);
                let l = norm(v);
                if l > 0.0 {
                    scale(v, 1.0 / l)
                } else {
                    [0.0, 0.0, 1.0]
                }
            })
            .collect();
        let shell_normals = weld_normals(&positions, &normals);
        let against_winding = kept
            .iter()
            .filter(|t| {
                let [a, b, c] = t.map(|i| positions[i as usize]);
                let f = cross(sub(b, a), sub(c, a));
                t.iter().any(|&i| dot(normals[i as usize], f) <= 0.0)
            })
            .count();
        let mut mesh = Mesh {
            name: name.to_string(),
            positions,
            normals,
            shell_normals,
            uvs,
            tangents: Vec::new(),
            triangles: kept,
            dropped,
            against_winding,
            tangents_regenerated: 0,
        };
        let usable =
            |t: &[f64; 4]| t.iter().all(|x| x.is_finite()) && norm([t[0], t[1], t[2]]) > 1e-6;
        mesh.tangents = match tangents {
            Some(t) if t.iter().all(usable) => t,
            Some(mut t) => {
                let generated = tangents::generate(&mesh);
                for (k, g) in t.iter_mut().zip(generated) {
                    if !usable(k) {
                        *k = g;
                        mesh.tangents_regenerated += 1;
                    }
                }
                t
            }
            None => tangents::generate(&mesh),
        };
        Ok(mesh)
    }

    /// Scales and translates the mesh so that its bounding box fits the unit
    /// box centred on `centre` (largest side 1). Normals and tangents keep
    /// their directions (uniform scale).
    pub fn fit_unit_box(&mut self, centre: [f64; 3]) {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in &self.positions {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let side = (0..3).map(|k| hi[k] - lo[k]).fold(0.0f64, f64::max);
        let s = if side > 0.0 { 1.0 / side } else { 1.0 };
        let mid = [
            0.5 * (lo[0] + hi[0]),
            0.5 * (lo[1] + hi[1]),
            0.5 * (lo[2] + hi[2]),
        ];
        for p in &mut self.positions {
            for k in 0..3 {
                p[k] = centre[k] + (p[k] - mid[k]) * s;
            }
        }
    }
}

/// The shell's extrusion directions ([`Mesh::shell_normals`]): vertices are
/// grouped by bit-identical position; a group whose vertices carry one
/// normal keeps it unchanged; a group with several distinct normals (a hard
/// edge or corner) gives every member the normalized sum of its *distinct*
/// normals (each counted once, so a vertex duplicated only for a uv seam does
/// not weigh twice). If that sum is shorter than `1e-6` (opposite normals: a
/// two-sided sheet) the members keep their own normals. Deterministic: the
/// distinct normals are summed in the order of their first vertex.
pub fn weld_normals(positions: &[[f64; 3]], normals: &[[f64; 3]]) -> Vec<[f64; 3]> {
    let mut groups: std::collections::HashMap<[u64; 3], Vec<usize>> =
        std::collections::HashMap::new();
    for (i, p) in positions.iter().enumerate() {
        groups.entry(p.map(f64::to_bits)).or_default().push(i);
    }
    let mut out = normals.to_vec();
    for members in groups.values() {
        // Distinct normals in the order of their first vertex (a set, so a
        // position shared by thousands of vertices stays linear).
        let mut distinct: Vec<[f64; 3]> = Vec::new();
        let mut seen = std::collections::HashSet::new();
        for &i in members {
            let n = normals[i];
            if seen.insert(n.map(f64::to_bits)) {
                distinct.push(n);
            }
        }
        if distinct.len() < 2 {
            continue;
        }
        let sum = distinct.iter().fold([0.0; 3], |acc, &n| add(acc, n));
        let l = norm(sum);
        if l < 1e-6 {
            continue;
        }
        for &i in members {
            out[i] = scale(sum, 1.0 / l);
        }
    }
    out
}

pub(crate) fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
pub(crate) fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
pub(crate) fn scale(a: [f64; 3], k: f64) -> [f64; 3] {
    [a[0] * k, a[1] * k, a[2] * k]
}
pub(crate) fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
pub(crate) fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
pub(crate) fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}
pub(crate) fn normalized(a: [f64; 3]) -> [f64; 3] {
    let l = norm(a);
    if l > 0.0 {
        scale(a, 1.0 / l)
    } else {
        a
    }
}
