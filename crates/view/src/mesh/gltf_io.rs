//! glTF 2.0 meshes (`.gltf` with external or `data:` buffers, `.glb`) read
//! with the `gltf` crate: every triangle primitive of the default scene (or
//! of every mesh, if the file has no scene), node transforms applied;
//! POSITION, NORMAL (optional: computed when absent), TEXCOORD_0 (required:
//! displacement needs texture coordinates), TANGENT (optional: MikkTSpace
//! when absent); then [`Mesh::new`] and [`Mesh::fit_unit_box`].
//!
//! Hostile files: only regular files are read, each at most [`MAX_FILE`]
//! bytes (checked before reading); buffer, view and accessor ranges are
//! checked against the data before the reader touches them; any error is
//! one line naming the file.

// `!(a > b)` is deliberate: it is true when either side is NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use std::io::Read;
use std::path::{Path, PathBuf};

use super::{Mesh, MeshError};

/// Largest glTF, GLB or buffer file read.
pub const MAX_FILE: u64 = 1 << 30;

fn err(path: &Path, reason: impl Into<String>) -> MeshError {
    MeshError::Gltf {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

fn read_bounded(path: &Path, what: &Path) -> Result<Vec<u8>, MeshError> {
    let meta =
        std::fs::metadata(path).map_err(|e| err(what, format!("{}: {e}", path.display())))?;
    if !meta.is_file() {
        return Err(err(
            what,
            format!("{} is not a regular file", path.display()),
        ));
    }
    if meta.len() > MAX_FILE {
        return Err(err(
            what,
            format!(
                "{} is {} bytes, more than the limit {MAX_FILE}",
                path.display(),
                meta.len()
            ),
        ));
    }
    let mut out = Vec::with_capacity(meta.len() as usize);
    std::fs::File::open(path)
        .and_then(|f| f.take(MAX_FILE).read_to_end(&mut out))
        .map_err(|e| err(what, format!("{}: {e}", path.display())))?;
    Ok(out)
}

fn decode_base64(s: &str) -> Option<Vec<u8>> {
    let val = |c: u8| -> Option<u32> {
        Some(match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' | b'-' => 62,
            b'/' | b'_' => 63,
            _ => return None,
        } as u32)
    };
    let bytes: Vec<u8> = s
        .bytes()
        .filter(|c| !c.is_ascii_whitespace() && *c != b'=')
        .collect();
    let mut out = Vec::with_capacity(bytes.len() * 3 / 4);
    for chunk in bytes.chunks(4) {
        let mut acc = 0u32;
        for (k, &c) in chunk.iter().enumerate() {
            acc |= val(c)? << (18 - 6 * k);
        }
        let n = match chunk.len() {
            4 => 3,
            3 => 2,
            2 => 1,
            _ => return None,
        };
        for k in 0..n {
            out.push((acc >> (16 - 8 * k)) as u8);
        }
    }
    Some(out)
}

/// Reads the mesh in `path` and fits it to the unit box around `centre`.
pub fn load(path: &Path, centre: [f64; 3]) -> Result<Mesh, MeshError> {
    let bytes = read_bounded(path, path)?;
    let gltf =
        gltf::Gltf::from_slice(&bytes).map_err(|e| err(path, format!("not valid glTF: {e}")))?;
    let dir = path
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."));
    let mut buffers = Vec::new();
    for b in gltf.buffers() {
        let data = match b.source() {
            gltf::buffer::Source::Bin => gltf
                .blob
                .clone()
                .ok_or_else(|| err(path, "buffer refers to a GLB BIN chunk the file lacks"))?,
            gltf::buffer::Source::Uri(uri) => {
                if let Some(rest) = uri.strip_prefix("data:") {
                    let (_, b64) = rest
                        .split_once(";base64,")
                        .ok_or_else(|| err(path, "data URI buffer is not base64"))?;
                    decode_base64(b64).ok_or_else(|| err(path, "data URI buffer: bad base64"))?
                } else {
                    if uri.contains("://") {
                        return Err(err(
                            path,
                            format!("buffer URI {uri:?}: only files next to the glTF are read"),
                        ));
                    }
                    let p = dir.join(uri.replace("%20", " "));
                    read_bounded(&p, path)?
                }
            }
        };
        if (data.len() as u64) < b.length() as u64 {
            return Err(err(
                path,
                format!(
                    "buffer {} has {} bytes, the file declares {}",
                    b.index(),
                    data.len(),
                    b.length()
                ),
            ));
        }
        buffers.push(data);
    }
    // Views and accessors inside their buffers (the reader would panic otherwise).
    for v in gltf.views() {
        let end = v.offset() as u64 + v.length() as u64;
        if end > buffers[v.buffer().index()].len() as u64 {
            return Err(err(
                path,
                format!("buffer view {} runs past its buffer", v.index()),
            ));
        }
    }
    for a in gltf.accessors() {
        if a.sparse().is_some() {
            return Err(err(
                path,
                format!("accessor {}: sparse accessors are not supported", a.index()),
            ));
        }
        let Some(v) = a.view() else {
            return Err(err(
                path,
                format!("accessor {} has no buffer view", a.index()),
            ));
        };
        let size = a.size() as u64;
        let stride = v.stride().map_or(size, |s| s as u64);
        let need = if a.count() == 0 {
            0
        } else {
            a.offset() as u64 + stride * (a.count() as u64 - 1) + size
        };
        if need > v.length() as u64 {
            return Err(err(
                path,
                format!("accessor {} runs past its buffer view", a.index()),
            ));
        }
    }

    let mut positions = Vec::new();
    let mut normals: Vec<[f64; 3]> = Vec::new();
    let mut uvs = Vec::new();
    let mut tangents: Vec<[f64; 4]> = Vec::new();
    let mut all_normals = true;
    let mut all_tangents = true;
    let mut triangles = Vec::new();
    let mut visit = |mesh: gltf::Mesh, m: [[f64; 4]; 4]| -> Result<(), MeshError> {
        for prim in mesh.primitives() {
            if prim.mode() != gltf::mesh::Mode::Triangles {
                continue;
            }
            let r = prim.reader(|b| buffers.get(b.index()).map(|v| &v[..]));
            let Some(pos) = r.read_positions() else {
                continue;
            };
            let pos: Vec<[f32; 3]> = pos.collect();
            let n = pos.len();
            let uv: Vec<[f32; 2]> = match r.read_tex_coords(0) {
                Some(t) => t.into_f32().collect(),
                None => {
                    return Err(err(
                        path,
                        format!(
                            "mesh {:?} has no TEXCOORD_0: displacement needs texture coordinates",
                            mesh.name().unwrap_or("")
                        ),
                    ))
                }
            };
            let nrm: Option<Vec<[f32; 3]>> = r.read_normals().map(|x| x.collect());
            let tan: Option<Vec<[f32; 4]>> = r.read_tangents().map(|x| x.collect());
            if uv.len() != n
                || nrm.as_ref().is_some_and(|v| v.len() != n)
                || tan.as_ref().is_some_and(|v| v.len() != n)
            {
                return Err(err(path, "attribute counts differ within a primitive"));
            }
            let base = positions.len();
            if base + n > u32::MAX as usize {
                return Err(err(path, "too many vertices"));
            }
            let idx: Vec<u32> = match r.read_indices() {
                Some(i) => i.into_u32().collect(),
                None => (0..n as u32).collect(),
            };
            if let Some(&bad) = idx.iter().find(|&&i| i as usize >= n) {
                return Err(err(
                    path,
                    format!("index {bad} out of range ({n} vertices)"),
                ));
            }
            let lin = |v: [f64; 3], w: f64| -> [f64; 3] {
                std::array::from_fn(|r| {
                    m[0][r] * v[0] + m[1][r] * v[1] + m[2][r] * v[2] + m[3][r] * w
                })
            };
            // Normals transform by the inverse transpose; a uniform scale or rotation
            // (the usual case) leaves directions as the linear part gives them.
            let inv_t = crate::camera::invert4(m).map(|inv| {
                let mut t = [[0.0; 4]; 4];
                for c in 0..4 {
                    for r in 0..4 {
                        t[c][r] = inv[r][c];
                    }
                }
                t
            });
            for k in 0..n {
                positions.push(lin(pos[k].map(f64::from), 1.0));
                uvs.push([uv[k][0] as f64, uv[k][1] as f64]);
                match &nrm {
                    Some(v) => {
                        let x = v[k].map(f64::from);
                        let x = match inv_t {
                            Some(t) => std::array::from_fn(|r| {
                                t[0][r] * x[0] + t[1][r] * x[1] + t[2][r] * x[2]
                            }),
                            None => x,
                        };
                        normals.push(super::normalized(x));
                    }
                    None => {
                        all_normals = false;
                        normals.push([0.0; 3]);
                    }
                }
                match &tan {
                    Some(v) => {
                        let t = lin(v[k].map(|x| x as f64)[..3].try_into().unwrap(), 0.0);
                        let t = super::normalized(t);
                        tangents.push([t[0], t[1], t[2], if v[k][3] < 0.0 { -1.0 } else { 1.0 }]);
                    }
                    None => {
                        all_tangents = false;
                        tangents.push([0.0; 4]);
                    }
                }
            }
            for t in idx.chunks_exact(3) {
                triangles.push([t[0] + base as u32, t[1] + base as u32, t[2] + base as u32]);
                if triangles.len() > super::MAX_TRIANGLES {
                    return Err(err(
                        path,
                        format!("more than {} triangles", super::MAX_TRIANGLES),
                    ));
                }
            }
        }
        Ok(())
    };
    let scene = gltf.default_scene().or_else(|| gltf.scenes().next());
    match scene {
        Some(s) => {
            let mut stack: Vec<(gltf::Node, [[f64; 4]; 4])> =
                s.nodes().map(|n| (n, IDENTITY)).collect();
            let mut guard = 0usize;
            while let Some((node, parent)) = stack.pop() {
                guard += 1;
                if guard > 1 << 20 {
                    return Err(err(path, "node hierarchy too large"));
                }
                let local = node.transform().matrix().map(|c| c.map(f64::from));
                let m = crate::camera::mul4(parent, local);
                if let Some(mesh) = node.mesh() {
                    visit(mesh, m)?;
                }
                for c in node.children() {
                    stack.push((c, m));
                }
            }
        }
        None => {
            for mesh in gltf.meshes() {
                visit(mesh, IDENTITY)?;
            }
        }
    }
    if triangles.is_empty() {
        return Err(err(path, "no triangle primitive"));
    }
    let name = path
        .file_name()
        .map_or("mesh".into(), |n| n.to_string_lossy().into_owned());
    let mut mesh = Mesh::new(
        &name,
        positions,
        all_normals.then_some(normals),
        uvs,
        all_tangents.then_some(tangents),
        triangles,
    )
    .map_err(|e| err(path, e.to_string()))?;
    mesh.fit_unit_box(centre);
    Ok(mesh)
}

const IDENTITY: [[f64; 4]; 4] = [
    [1.0, 0.0, 0.0, 0.0],
    [0.0, 1.0, 0.0, 0.0],
    [0.0, 0.0, 1.0, 0.0],
    [0.0, 0.0, 0.0, 1.0],
];
