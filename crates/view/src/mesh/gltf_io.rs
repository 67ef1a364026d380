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

/// The glTF or GLB file itself (named on the command line: a symbolic link
/// is followed; a FIFO or device is refused without blocking).
fn read_bounded(path: &Path, max_bytes: u64) -> Result<Vec<u8>, MeshError> {
    let f = mapgen::open_regular_file(path, true).map_err(|e| {
        let e = e.to_string();
        let reason = e
            .rsplit_once(": ")
            .map_or(e.as_str(), |(_, r)| r)
            .to_string();
        err(path, reason)
    })?;
    let len = f.metadata().map(|m| m.len()).unwrap_or(0);
    let max = MAX_FILE.min(max_bytes);
    if len > max {
        return Err(err(
            path,
            format!("{len} bytes, more than the limit of {max} bytes (raise `max_bytes`)"),
        ));
    }
    let mut out = Vec::new();
    out.try_reserve_exact(len as usize)
        .map_err(|_| err(path, format!("cannot allocate {len} bytes")))?;
    f.take(max + 1)
        .read_to_end(&mut out)
        .map_err(|e| err(path, e.to_string()))?;
    if out.len() as u64 > max {
        return Err(err(path, format!("grew past {max} bytes while being read")));
    }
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

/// Limits of a glTF read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LoadLimits {
    /// Memory budget of the whole mesh, bytes.
    pub max_bytes: u64,
}

impl Default for LoadLimits {
    fn default() -> Self {
        LoadLimits {
            max_bytes: mapgen::DEFAULT_MAX_BYTES,
        }
    }
}

/// [`load_with`] under the default limits.
pub fn load(path: &Path, centre: [f64; 3]) -> Result<Mesh, MeshError> {
    load_with(path, centre, &LoadLimits::default())
}

/// Reads the mesh in `path` and fits it to the unit box around `centre`,
/// within `limits` (the whole mesh is budgeted before any buffer is read:
/// [`mesh_bytes_needed`]).
///
/// Every accessor, buffer view, stride and component type is checked against
/// the glTF 2.0 specification before the `gltf` crate's reader sees it (the
/// crate panics on some violations); a panic that still happens inside the
/// crate is caught here and becomes an error (last resort, "internal error").
pub fn load_with(path: &Path, centre: [f64; 3], limits: &LoadLimits) -> Result<Mesh, MeshError> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        load_checked(path, centre, limits)
    })) {
        Ok(r) => r,
        Err(p) => {
            let what = p
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| p.downcast_ref::<String>().cloned())
                .unwrap_or_default();
            Err(err(
                path,
                format!(
                    "internal error: the glTF reader failed on this file ({})",
                    one_line(&what)
                ),
            ))
        }
    }
}

fn one_line(s: &str) -> String {
    s.chars()
        .map(|c| if c.is_control() { ' ' } else { c })
        .collect()
}

/// Bytes a mesh read keeps per vertex instance: the f64 positions, normals,
/// shell normals, uvs and tangents of [`Mesh`] (120), the repair and weld
/// passes of [`Mesh::new`] (face sums, the new normals, the weld map: about
/// 130) and the f32 copies read per primitive (48).
pub const MESH_BYTES_PER_VERTEX: u64 = 300;
/// Bytes per triangle instance: indices read (12) and kept (12), MikkTSpace's
/// per-corner working arrays (about 500), the prisms, BVH and shared-face
/// tables of the scene built from the mesh (about 700).
pub const MESH_BYTES_PER_TRIANGLE: u64 = 1200;
/// The parsed JSON document per byte of JSON text (serde's values are several
/// times their text).
pub const JSON_BYTES_PER_BYTE: u64 = 8;

/// The memory a mesh read needs: the file and its parsed JSON, every distinct
/// buffer once (`buffer_bytes`), and `vertices`/`triangles` counted over
/// every instance (a mesh referenced by several nodes is read once per node).
pub fn mesh_bytes_needed(
    file: u64,
    json: u64,
    buffer_bytes: u64,
    vertices: u64,
    triangles: u64,
) -> u64 {
    file.saturating_add(json.saturating_mul(JSON_BYTES_PER_BYTE))
        .saturating_add(buffer_bytes)
        .saturating_add(vertices.saturating_mul(MESH_BYTES_PER_VERTEX))
        .saturating_add(triangles.saturating_mul(MESH_BYTES_PER_TRIANGLE))
}

fn mib(b: u64) -> u64 {
    b.div_ceil(1 << 20)
}

/// The JSON chunk's length of a GLB (the whole file for `.gltf`).
fn json_len(bytes: &[u8]) -> u64 {
    if bytes.starts_with(b"glTF") && bytes.len() >= 20 {
        u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as u64
    } else {
        bytes.len() as u64
    }
}

/// Where a buffer's bytes come from.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
enum Source {
    /// The GLB's BIN chunk.
    Bin,
    /// A `data:` URI (buffer index).
    Data(usize),
    /// A file beside the glTF (canonical path).
    File(PathBuf),
}

/// Percent-decodes a URI reference (RFC 3986); `None` for a malformed escape
/// or a result that is not UTF-8.
fn percent_decode(s: &str) -> Option<String> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let h = std::str::from_utf8(b.get(i + 1..i + 3)?).ok()?;
            out.push(u8::from_str_radix(h, 16).ok()?);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok()
}

/// The file a buffer URI names: relative to `dir` (the glTF's directory),
/// never absolute, never through `..`, never a symbolic link leading out of
/// `dir`, a regular file. The reason never includes anything read from a
/// refused file (neither its bytes nor its size).
fn buffer_file(dir: &Path, uri: &str) -> Result<PathBuf, String> {
    let shown = format!("{:?}", uri);
    let only = "only files in the glTF's directory are read";
    // A scheme (`file:`, `http:`, …): RFC 3986 `ALPHA *( ALPHA / DIGIT / "+" / "-" / "." ) ":"`.
    if let Some((scheme, _)) = uri.split_once(':') {
        if !scheme.contains('/')
            && scheme.starts_with(|c: char| c.is_ascii_alphabetic())
            && scheme
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "+-.".contains(c))
        {
            return Err(format!("URI {shown} has a scheme ({scheme}:); {only}"));
        }
    }
    let rel =
        percent_decode(uri).ok_or_else(|| format!("URI {shown} is not a valid URI reference"))?;
    if rel.is_empty() || rel.chars().any(|c| c.is_control()) {
        return Err(format!("URI {shown} is empty or holds control characters"));
    }
    if rel.starts_with('/')
        || rel.starts_with('\\')
        || rel.contains('\\')
        || Path::new(&rel).is_absolute()
    {
        return Err(format!("URI {shown} is an absolute path; {only}"));
    }
    if Path::new(&rel).components().any(|c| {
        !matches!(
            c,
            std::path::Component::Normal(_) | std::path::Component::CurDir
        )
    }) {
        return Err(format!(
            "URI {shown} leads outside the glTF's directory (`..`); {only}"
        ));
    }
    let cdir = dir
        .canonicalize()
        .map_err(|e| format!("the glTF's directory: {e}"))?;
    let joined = dir.join(&rel);
    let target = joined
        .canonicalize()
        .map_err(|e| format!("URI {shown}: {}", e.kind_message()))?;
    if !target.starts_with(&cdir) {
        return Err(format!(
            "URI {shown} is a symbolic link leading outside the glTF's directory; {only}"
        ));
    }
    Ok(target)
}

trait KindMessage {
    fn kind_message(&self) -> String;
}
impl KindMessage for std::io::Error {
    fn kind_message(&self) -> String {
        match self.kind() {
            std::io::ErrorKind::NotFound => "no such file".into(),
            std::io::ErrorKind::PermissionDenied => "permission denied".into(),
            _ => "cannot be opened".into(),
        }
    }
}

/// Reads `len` bytes of the regular file `p` (canonical, inside the glTF's
/// directory; opened without following a link and without blocking).
fn read_buffer_file(p: &Path, shown: &str, len: u64) -> Result<Vec<u8>, String> {
    let f = mapgen::open_regular_file(p, false).map_err(|e| {
        let e = e.to_string();
        // mapgen's message is `PATH: REASON`; keep the reason.
        let reason = e
            .rsplit_once(": ")
            .map_or(e.as_str(), |(_, r)| r)
            .to_string();
        format!("URI {shown}: {reason}")
    })?;
    let mut out = Vec::new();
    out.try_reserve_exact(len as usize)
        .map_err(|_| format!("URI {shown}: cannot allocate {} MiB", mib(len)))?;
    f.take(len)
        .read_to_end(&mut out)
        .map_err(|e| format!("URI {shown}: {}", e.kind_message()))?;
    Ok(out)
}

fn comp_name(c: gltf::accessor::DataType) -> &'static str {
    use gltf::accessor::DataType::*;
    match c {
        I8 => "BYTE (5120)",
        U8 => "UNSIGNED_BYTE (5121)",
        I16 => "SHORT (5122)",
        U16 => "UNSIGNED_SHORT (5123)",
        U32 => "UNSIGNED_INT (5125)",
        F32 => "FLOAT (5126)",
    }
}

fn dim_name(d: gltf::accessor::Dimensions) -> &'static str {
    use gltf::accessor::Dimensions::*;
    match d {
        Scalar => "SCALAR",
        Vec2 => "VEC2",
        Vec3 => "VEC3",
        Vec4 => "VEC4",
        Mat2 => "MAT2",
        Mat3 => "MAT3",
        Mat4 => "MAT4",
    }
}

/// The spec's rules for an attribute or index accessor (glTF 2.0 §3.7.2.1,
/// §3.7.2.2; no KHR_mesh_quantization): allowed `(type, component, normalized)`.
/// An allowed `(type, component type, normalized)` of an accessor.
type Allowed = (
    gltf::accessor::Dimensions,
    gltf::accessor::DataType,
    Option<bool>,
);

fn semantic_rule(sem: &gltf::Semantic) -> (&'static str, &'static [Allowed]) {
    use gltf::accessor::DataType::*;
    use gltf::accessor::Dimensions::*;
    const F: Option<bool> = Some(false);
    const N: Option<bool> = Some(true);
    #[allow(unreachable_patterns)]
    match sem {
        gltf::Semantic::Positions => ("POSITION", &[(Vec3, F32, F)]),
        gltf::Semantic::Normals => ("NORMAL", &[(Vec3, F32, F)]),
        gltf::Semantic::Tangents => ("TANGENT", &[(Vec4, F32, F)]),
        gltf::Semantic::TexCoords(_) => (
            "TEXCOORD_n",
            &[(Vec2, F32, F), (Vec2, U8, N), (Vec2, U16, N)],
        ),
        gltf::Semantic::Colors(_) => (
            "COLOR_n",
            &[
                (Vec3, F32, F),
                (Vec3, U8, N),
                (Vec3, U16, N),
                (Vec4, F32, F),
                (Vec4, U8, N),
                (Vec4, U16, N),
            ],
        ),
        gltf::Semantic::Joints(_) => ("JOINTS_n", &[(Vec4, U8, F), (Vec4, U16, F)]),
        gltf::Semantic::Weights(_) => (
            "WEIGHTS_n",
            &[(Vec4, F32, F), (Vec4, U8, N), (Vec4, U16, N)],
        ),
        _ => ("an application-specific attribute", &[]),
    }
}

fn semantic_label(sem: &gltf::Semantic) -> String {
    #[allow(unreachable_patterns)]
    match sem {
        gltf::Semantic::Positions => "POSITION".into(),
        gltf::Semantic::Normals => "NORMAL".into(),
        gltf::Semantic::Tangents => "TANGENT".into(),
        gltf::Semantic::TexCoords(n) => format!("TEXCOORD_{n}"),
        gltf::Semantic::Colors(n) => format!("COLOR_{n}"),
        gltf::Semantic::Joints(n) => format!("JOINTS_{n}"),
        gltf::Semantic::Weights(n) => format!("WEIGHTS_{n}"),
        _ => "an attribute".into(),
    }
}

/// Indices into the document's arrays that the `gltf` crate's own
/// validation follows without a bounds check (it indexes `accessors` by a
/// primitive's POSITION): checked first, for every primitive.
fn check_json_indices(root: &gltf::json::Root) -> Result<(), String> {
    let na = root.accessors.len();
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, prim) in mesh.primitives.iter().enumerate() {
            let at = |what: &str, k: usize| -> Result<(), String> {
                if k >= na {
                    Err(format!(
                        "mesh {m} primitive {p}: {what} names accessor {k}, but the file has {na} accessors"
                    ))
                } else {
                    Ok(())
                }
            };
            for (sem, idx) in &prim.attributes {
                let name = match sem {
                    gltf::json::validation::Checked::Valid(s) => semantic_label(s),
                    _ => "an attribute".into(),
                };
                at(&name, idx.value())?;
            }
            if let Some(i) = prim.indices {
                at("indices", i.value())?;
            }
            for t in prim.targets.iter().flatten() {
                for i in [t.positions, t.normals, t.tangents].into_iter().flatten() {
                    at("a morph target", i.value())?;
                }
            }
        }
    }
    Ok(())
}

/// The `gltf` crate's validation (index ranges, enum values, strides in
/// [4, 252], POSITION min/max), its first error as one line.
fn validate_json(root: &gltf::json::Root) -> Result<(), String> {
    use gltf::json::validation::Validate;
    let mut first: Option<String> = None;
    root.validate(root, gltf::json::Path::new, &mut |path, e| {
        if first.is_none() {
            first = Some(format!("{}: {e}", path()));
        }
    });
    match first {
        Some(e) => Err(format!("invalid glTF: {e}")),
        None => Ok(()),
    }
}

/// Every buffer view and accessor against the spec and the buffers'
/// declared lengths (u64 arithmetic, no overflow): views inside their
/// buffers, strides a multiple of 4 and not smaller than the element, every
/// accessor with a view, count ≥ 1, offsets aligned to the component size,
/// its last element inside its view, `normalized` only on 8- and 16-bit
/// components.
fn check_views_and_accessors(doc: &gltf::Document) -> Result<(), String> {
    for v in doc.views() {
        let b = v.buffer();
        let end = v.offset() as u64 + v.length() as u64;
        if v.length() == 0 || end > b.length() as u64 {
            return Err(format!(
                "buffer view {} (bytes {}..{end}) is empty or runs past buffer {} ({} bytes)",
                v.index(),
                v.offset(),
                b.index(),
                b.length()
            ));
        }
        if let Some(s) = v.stride() {
            if s % 4 != 0 {
                return Err(format!(
                    "buffer view {}: byteStride {s} is not a multiple of 4",
                    v.index()
                ));
            }
        }
    }
    for a in doc.accessors() {
        let k = a.index();
        if a.sparse().is_some() {
            return Err(format!("accessor {k}: sparse accessors are not supported"));
        }
        let Some(v) = a.view() else {
            return Err(format!("accessor {k} has no buffer view (not supported)"));
        };
        let comp = a.data_type();
        let csize = comp.size() as u64;
        let size = a.size() as u64;
        let count = a.count() as u64;
        if count == 0 {
            return Err(format!(
                "accessor {k}: count is 0 (the spec requires at least 1)"
            ));
        }
        if a.normalized()
            && matches!(
                comp,
                gltf::accessor::DataType::F32 | gltf::accessor::DataType::U32
            )
        {
            return Err(format!(
                "accessor {k}: normalized {} (only 8- and 16-bit components may be normalized)",
                comp_name(comp)
            ));
        }
        let off = a.offset() as u64;
        if !off.is_multiple_of(csize) || !(v.offset() as u64 + off).is_multiple_of(csize) {
            return Err(format!(
                "accessor {k}: byte offset {off} in buffer view {} (at {}) is not a multiple of its component size {csize}",
                v.index(),
                v.offset()
            ));
        }
        let stride = match v.stride() {
            Some(s) => {
                if (s as u64) < size {
                    return Err(format!(
                        "accessor {k}: buffer view {} has byteStride {s}, smaller than the accessor's element ({size} bytes: {} of {})",
                        v.index(),
                        dim_name(a.dimensions()),
                        comp_name(comp)
                    ));
                }
                s as u64
            }
            None => size,
        };
        let need = (count - 1)
            .checked_mul(stride)
            .and_then(|x| x.checked_add(off))
            .and_then(|x| x.checked_add(size));
        if need.is_none_or(|n| n > v.length() as u64) {
            return Err(format!(
                "accessor {k}: {count} elements of {size} bytes (stride {stride}) from byte {off} run past buffer view {} ({} bytes)",
                v.index(),
                v.length()
            ));
        }
    }
    Ok(())
}

/// Every primitive's attributes and indices against their semantics' rules,
/// equal attribute counts within a primitive.
fn check_primitives(doc: &gltf::Document) -> Result<(), String> {
    for mesh in doc.meshes() {
        for prim in mesh.primitives() {
            let here = format!("mesh {} primitive {}", mesh.index(), prim.index());
            let mut count: Option<(usize, String)> = None;
            for (sem, a) in prim.attributes() {
                let (rule_name, allowed) = semantic_rule(&sem);
                let label = semantic_label(&sem);
                let got = (a.dimensions(), a.data_type(), a.normalized());
                if !allowed.is_empty()
                    && !allowed
                        .iter()
                        .any(|&(d, c, n)| d == got.0 && c == got.1 && n.is_none_or(|n| n == got.2))
                {
                    let allowed: Vec<String> = allowed
                        .iter()
                        .map(|&(d, c, n)| {
                            format!(
                                "{} {}{}",
                                dim_name(d),
                                comp_name(c),
                                if n == Some(true) { " normalized" } else { "" }
                            )
                        })
                        .collect();
                    return Err(format!(
                        "accessor {} ({label} of {here}) is {} {}{}; {rule_name} must be {}",
                        a.index(),
                        dim_name(got.0),
                        comp_name(got.1),
                        if got.2 { " normalized" } else { "" },
                        allowed.join(" or ")
                    ));
                }
                match &count {
                    None => count = Some((a.count(), label)),
                    Some((c, first)) if *c != a.count() => {
                        return Err(format!(
                            "accessor {} ({label} of {here}) has {} elements, {first} has {c}; a primitive's attributes must have one count",
                            a.index(),
                            a.count()
                        ))
                    }
                    _ => {}
                }
            }
            if let Some(a) = prim.indices() {
                use gltf::accessor::DataType::*;
                let ok = a.dimensions() == gltf::accessor::Dimensions::Scalar
                    && matches!(a.data_type(), U8 | U16 | U32)
                    && !a.normalized();
                if !ok {
                    return Err(format!(
                        "accessor {} (indices of {here}) is {} {}{}; indices must be SCALAR UNSIGNED_BYTE, UNSIGNED_SHORT or UNSIGNED_INT",
                        a.index(),
                        dim_name(a.dimensions()),
                        comp_name(a.data_type()),
                        if a.normalized() { " normalized" } else { "" }
                    ));
                }
                if let Some(s) = a.view().and_then(|v| v.stride()) {
                    if s != a.size() {
                        return Err(format!(
                            "accessor {} (indices of {here}): its buffer view has byteStride {s}; index data must be tightly packed",
                            a.index()
                        ));
                    }
                }
            }
        }
    }
    Ok(())
}

/// Most node visits of the scene walk (instances included).
const MAX_NODE_VISITS: usize = 1 << 20;

/// The (mesh, transform) instances of the default scene (or every mesh once
/// if the file has no scene), bounded by [`MAX_NODE_VISITS`].
/// A mesh index with the transform of one node that instances it.
type Instance = (usize, [[f64; 4]; 4]);

fn instances(doc: &gltf::Document) -> Result<Vec<Instance>, String> {
    let mut out = Vec::new();
    let scene = doc.default_scene().or_else(|| doc.scenes().next());
    match scene {
        Some(s) => {
            let mut stack: Vec<(gltf::Node, [[f64; 4]; 4])> =
                s.nodes().map(|n| (n, IDENTITY)).collect();
            let mut guard = 0usize;
            while let Some((node, parent)) = stack.pop() {
                guard += 1;
                if guard > MAX_NODE_VISITS {
                    return Err(format!(
                        "the node hierarchy has more than {MAX_NODE_VISITS} node instances (a cycle or a graph that multiplies them)"
                    ));
                }
                let local = node.transform().matrix().map(|c| c.map(f64::from));
                let m = crate::camera::mul4(parent, local);
                if let Some(mesh) = node.mesh() {
                    out.push((mesh.index(), m));
                }
                for c in node.children() {
                    stack.push((c, m));
                }
            }
        }
        None => out.extend(doc.meshes().map(|m| (m.index(), IDENTITY))),
    }
    Ok(out)
}

/// The GLB container (glTF 2.0 §4.4) split here, not by the crate (whose
/// splitter subtracts the header size from a declared length without a
/// check): a 12-byte header (`glTF`, version 2, the total length, at most
/// the file's), a JSON chunk, an optional BIN chunk, every chunk inside the
/// declared length. A `.gltf` is JSON as it is.
fn parse_container(bytes: &[u8]) -> Result<gltf::Gltf, String> {
    let json_of = |j: &[u8]| -> Result<gltf::json::Root, String> {
        gltf::json::deserialize::from_slice(j)
            .map_err(|e| format!("not valid glTF JSON: {}", one_line(&e.to_string())))
    };
    if !bytes.starts_with(b"glTF") {
        let root = json_of(bytes)?;
        return Ok(gltf::Gltf {
            document: gltf::Document::from_json_without_validation(root),
            blob: None,
        });
    }
    let u32_at = |o: usize| -> Option<u64> {
        bytes
            .get(o..o + 4)
            .map(|b| u32::from_le_bytes(b.try_into().unwrap()) as u64)
    };
    let bad = |why: String| format!("not a valid GLB: {why}");
    let (Some(version), Some(length)) = (u32_at(4), u32_at(8)) else {
        return Err(bad("the file ends inside its 12-byte header".into()));
    };
    if version != 2 {
        return Err(bad(format!("version {version}, only glTF 2 is read")));
    }
    if length < 20 || length > bytes.len() as u64 {
        return Err(bad(format!(
            "the header declares {length} bytes, the file has {}",
            bytes.len()
        )));
    }
    let end = length as usize;
    let chunk = |at: usize| -> Result<Option<(u64, &[u8])>, String> {
        if at >= end {
            return Ok(None);
        }
        let (Some(len), Some(kind)) = (u32_at(at), u32_at(at + 4)) else {
            return Err(bad(format!(
                "a chunk header at byte {at} runs past the end"
            )));
        };
        if at + 8 > end || len > (end - at - 8) as u64 {
            return Err(bad(format!(
                "the chunk at byte {at} declares {len} bytes, past the declared end ({end})"
            )));
        }
        Ok(Some((kind, &bytes[at + 8..at + 8 + len as usize])))
    };
    const JSON: u64 = 0x4E4F_534A;
    const BIN: u64 = 0x004E_4942;
    let Some((kind, json)) = chunk(12)? else {
        return Err(bad("no JSON chunk".into()));
    };
    if kind != JSON {
        return Err(bad("the first chunk is not JSON".into()));
    }
    let next = 12 + 8 + json.len().next_multiple_of(4);
    let blob = match chunk(next.min(end))? {
        Some((BIN, b)) => Some(b.to_vec()),
        _ => None,
    };
    let root = json_of(json)?;
    Ok(gltf::Gltf {
        document: gltf::Document::from_json_without_validation(root),
        blob,
    })
}

fn load_checked(path: &Path, centre: [f64; 3], limits: &LoadLimits) -> Result<Mesh, MeshError> {
    let bytes = read_bounded(path, limits.max_bytes)?;
    let file_len = bytes.len() as u64;
    let jlen = json_len(&bytes).min(file_len);
    let before = mesh_bytes_needed(file_len, jlen, 0, 0, 0);
    if before > limits.max_bytes {
        return Err(err(
            path,
            format!(
                "parsing this {} MiB file needs about {} MiB, over the budget of {} MiB (raise `max_bytes`)",
                mib(file_len),
                mib(before),
                mib(limits.max_bytes)
            ),
        ));
    }
    let gltf = parse_container(&bytes).map_err(|e| err(path, e))?;
    drop(bytes);
    check_json_indices(gltf.document.as_json()).map_err(|e| err(path, e))?;
    validate_json(gltf.document.as_json()).map_err(|e| err(path, one_line(&e)))?;
    check_views_and_accessors(&gltf).map_err(|e| err(path, e))?;
    check_primitives(&gltf).map_err(|e| err(path, e))?;
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."));

    // Instances and their sizes, before any buffer is read.
    let inst = instances(&gltf).map_err(|e| err(path, e))?;
    let (mut vertices, mut triangles_total) = (0u64, 0u64);
    for &(m, _) in &inst {
        let mesh = gltf.meshes().nth(m).expect("validated index");
        for prim in mesh.primitives() {
            if prim.mode() != gltf::mesh::Mode::Triangles {
                continue;
            }
            let Some(pos) = prim.get(&gltf::Semantic::Positions) else {
                continue;
            };
            let n = pos.count() as u64;
            vertices += n;
            triangles_total += prim.indices().map_or(n, |i| i.count() as u64) / 3;
        }
    }
    if triangles_total > super::MAX_TRIANGLES as u64 {
        return Err(err(
            path,
            format!(
                "{triangles_total} triangles over {} mesh instances, more than the limit {}",
                inst.len(),
                super::MAX_TRIANGLES
            ),
        ));
    }
    if vertices > u32::MAX as u64 {
        return Err(err(
            path,
            format!(
                "{vertices} vertices over {} mesh instances, more than 2^32 − 1",
                inst.len()
            ),
        ));
    }

    // Buffers: each distinct source once.
    let mut keys: Vec<Source> = Vec::new();
    let mut want: Vec<u64> = Vec::new();
    let mut shown: Vec<String> = Vec::new();
    let mut of_buffer: Vec<usize> = Vec::new();
    for b in gltf.buffers() {
        let (key, label) = match b.source() {
            gltf::buffer::Source::Bin => {
                if gltf.blob.is_none() {
                    return Err(err(
                        path,
                        format!(
                            "buffer {} refers to a GLB BIN chunk the file lacks",
                            b.index()
                        ),
                    ));
                }
                (Source::Bin, "the BIN chunk".to_string())
            }
            gltf::buffer::Source::Uri(uri) if uri.starts_with("data:") => {
                (Source::Data(b.index()), "a data URI".into())
            }
            gltf::buffer::Source::Uri(uri) => {
                let p = buffer_file(&dir, uri)
                    .map_err(|e| err(path, format!("buffer {}: {e}", b.index())))?;
                (Source::File(p), format!("{uri:?}"))
            }
        };
        let k = match keys.iter().position(|x| *x == key) {
            Some(k) => k,
            None => {
                keys.push(key);
                want.push(0);
                shown.push(label);
                keys.len() - 1
            }
        };
        want[k] = want[k].max(b.length() as u64);
        of_buffer.push(k);
    }
    let buffer_bytes: u64 = keys
        .iter()
        .zip(&want)
        .map(|(k, &w)| match k {
            Source::Bin => gltf.blob.as_ref().map_or(0, |b| b.len() as u64),
            _ => w,
        })
        .sum();
    let need = mesh_bytes_needed(file_len, jlen, buffer_bytes, vertices, triangles_total);
    if need > limits.max_bytes {
        return Err(err(
            path,
            format!(
                "this mesh ({} buffers of {} MiB, {vertices} vertices and {triangles_total} triangles over {} instances) needs about {} MiB, over the budget of {} MiB (raise `max_bytes`)",
                keys.len(),
                mib(buffer_bytes),
                inst.len(),
                mib(need),
                mib(limits.max_bytes)
            ),
        ));
    }
    let mut data: Vec<Vec<u8>> = Vec::with_capacity(keys.len());
    for (k, key) in keys.iter().enumerate() {
        let d = match key {
            Source::Bin => Vec::new(),
            Source::Data(bi) => {
                let Some(gltf::buffer::Source::Uri(uri)) =
                    gltf.buffers().nth(*bi).map(|b| b.source())
                else {
                    unreachable!("a data source is a URI")
                };
                let rest = &uri["data:".len()..];
                let (_, b64) = rest
                    .split_once(";base64,")
                    .ok_or_else(|| err(path, format!("buffer {bi}: data URI is not base64")))?;
                decode_base64(b64)
                    .ok_or_else(|| err(path, format!("buffer {bi}: data URI: bad base64")))?
            }
            Source::File(p) => read_buffer_file(p, &shown[k], want[k])
                .map_err(|e| err(path, format!("buffer: {e}")))?,
        };
        data.push(d);
    }
    let bin: &[u8] = gltf.blob.as_deref().unwrap_or(&[]);
    let slice_of = |k: usize| -> &[u8] {
        match keys[k] {
            Source::Bin => bin,
            _ => &data[k],
        }
    };
    for b in gltf.buffers() {
        let have = slice_of(of_buffer[b.index()]).len() as u64;
        if have < b.length() as u64 {
            return Err(err(
                path,
                format!(
                    "buffer {} has {have} bytes, the file declares {} ({})",
                    b.index(),
                    b.length(),
                    shown[of_buffer[b.index()]]
                ),
            ));
        }
    }
    let buffers: Vec<&[u8]> = gltf
        .buffers()
        .map(|b| slice_of(of_buffer[b.index()]))
        .collect();

    let mut positions = Vec::new();
    let mut normals: Vec<[f64; 3]> = Vec::new();
    let mut uvs = Vec::new();
    let mut tangents: Vec<[f64; 4]> = Vec::new();
    let mut all_normals = true;
    let mut all_tangents = true;
    let mut triangles = Vec::new();
    positions.reserve_exact(vertices as usize);
    normals.reserve_exact(vertices as usize);
    uvs.reserve_exact(vertices as usize);
    tangents.reserve_exact(vertices as usize);
    triangles.reserve_exact(triangles_total as usize);
    let mut visit = |mesh: gltf::Mesh, m: [[f64; 4]; 4]| -> Result<(), MeshError> {
        for prim in mesh.primitives() {
            if prim.mode() != gltf::mesh::Mode::Triangles {
                continue;
            }
            let r = prim.reader(|b| buffers.get(b.index()).copied());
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
                    format!(
                        "accessor {} (indices of mesh {} primitive {}): index {bad} out of range ({n} vertices)",
                        prim.indices().map_or(0, |a| a.index()),
                        mesh.index(),
                        prim.index()
                    ),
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
    for &(mi, m) in &inst {
        let mesh = gltf.meshes().nth(mi).expect("validated index");
        visit(mesh, m)?;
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
