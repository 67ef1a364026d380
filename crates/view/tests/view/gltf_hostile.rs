//! Issue 21 §2, §3, §10: hostile glTF and GLB files.
//!
//! * The spec cases of §2 (a `byteStride` smaller than its element, an
//!   attribute naming an accessor that does not exist, index and texture
//!   coordinate accessors of component types the spec forbids, a second
//!   primitive with a bad one), each a one-line error naming the file and the
//!   accessor.
//! * A fuzz-style test ([`gltf_and_glb_mutations_never_panic`]): a small valid
//!   file (positions, normals, texture coordinates, u16 indices, two
//!   primitives, two nodes) whose JSON fields (byte strides, offsets, lengths,
//!   counts, component types, types, `normalized`, accessor, view, buffer,
//!   mesh and node indices, modes, buffer URIs) are drawn from a palette of
//!   valid and extreme values by a seeded xorshift generator, written as
//!   `.gltf` (external or `data:` buffer) or `.glb`; GLBs also get raw byte
//!   mutations (bit flips, truncation, chunk lengths). Property: `Ok` with a
//!   valid mesh, or `Err` with one line naming the file; never a panic (each
//!   case under `catch_unwind`; the loader's own last-resort catch says
//!   "internal error", which fails the test too). Runs in a re-executed child
//!   of the test binary under `ulimit -v` 2 GiB with a 64 MiB mesh budget, so
//!   an allocation bomb fails the test. `SAFEZONE_FUZZ_CASES=N` for more than
//!   the default 600 cases.
//! * Buffer URIs (§10) and the whole-mesh memory budget (§3).

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::process::Command;

use view::mesh::gltf_io::{self, LoadLimits};

const CHILD_ENV: &str = "SAFEZONE_FUZZ_CHILD";
const CASES_ENV: &str = "SAFEZONE_FUZZ_CASES";
/// Address-space limit of the fuzz child, KiB (2 GiB).
const AS_LIMIT_KIB: u64 = 2 << 20;

/// In the child: runs `body`. Otherwise re-executes this test under the limit.
fn in_child(name: &str, body: fn()) {
    if std::env::var_os(CHILD_ENV).is_some() {
        body();
        return;
    }
    let exe = std::env::current_exe().unwrap();
    let out = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "ulimit -v {AS_LIMIT_KIB} && exec \"$0\" --exact {name} --nocapture --test-threads 1"
        ))
        .arg(&exe)
        .env(CHILD_ENV, "1")
        .env("MALLOC_ARENA_MAX", "1")
        .env("RAYON_NUM_THREADS", "2")
        .output()
        .unwrap();
    let so = String::from_utf8_lossy(&out.stdout);
    let se = String::from_utf8_lossy(&out.stderr);
    let tail = |s: &str| s[s.len().saturating_sub(6000)..].to_string();
    assert!(
        out.status.success() && so.contains("1 passed"),
        "child `{name}` under ulimit -v {AS_LIMIT_KIB} failed ({:?})\nstdout:\n{}\nstderr:\n{}",
        out.status,
        tail(&so),
        tail(&se)
    );
    print!("{so}");
}

/// xorshift64*: deterministic, no dependency.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    fn pick<T: Clone>(&mut self, v: &[T]) -> T {
        v[self.below(v.len())].clone()
    }
    fn chance(&mut self, num: u64, den: u64) -> bool {
        self.next() % den < num
    }
}

#[derive(Clone, Debug)]
pub(crate) struct Acc {
    pub view: Option<i64>,
    pub offset: Option<i64>,
    pub ctype: i64,
    pub count: i64,
    pub ty: String,
    pub normalized: bool,
    pub minmax: bool,
}

#[derive(Clone, Debug)]
pub(crate) struct View {
    pub buffer: i64,
    pub offset: i64,
    pub length: i64,
    pub stride: Option<i64>,
}

#[derive(Clone, Debug)]
pub(crate) struct Prim {
    pub attrs: Vec<(String, i64)>,
    pub indices: Option<i64>,
    pub mode: Option<i64>,
}

#[derive(Clone, Debug)]
pub(crate) struct Buf {
    pub length: i64,
    /// `None`: the GLB's BIN chunk, or `b.bin` beside a `.gltf`.
    pub uri: Option<String>,
}

/// A glTF document as fields (the fuzz test mutates them).
#[derive(Clone, Debug)]
pub(crate) struct Doc {
    pub accessors: Vec<Acc>,
    pub views: Vec<View>,
    pub buffers: Vec<Buf>,
    pub meshes: Vec<Vec<Prim>>,
    /// (mesh, children) per node.
    pub nodes: Vec<(Option<i64>, Vec<i64>)>,
    pub scene_nodes: Vec<i64>,
    pub bin: Vec<u8>,
}

fn le_f32s(out: &mut Vec<u8>, v: &[f32]) {
    for x in v {
        out.extend_from_slice(&x.to_le_bytes());
    }
}

impl Doc {
    /// A unit quad: 4 vertices (POSITION, NORMAL, TEXCOORD_0), 6 u16 indices;
    /// mesh 0 has two primitives sharing the accessors; node 0 has mesh 0 and
    /// child node 1 (mesh 0 again).
    pub(crate) fn quad() -> Doc {
        let mut bin = Vec::new();
        le_f32s(&mut bin, &[0., 0., 0., 1., 0., 0., 1., 1., 0., 0., 1., 0.]); // 0..48
        le_f32s(&mut bin, &[0., 0., 1., 0., 0., 1., 0., 0., 1., 0., 0., 1.]); // 48..96
        le_f32s(&mut bin, &[0., 1., 1., 1., 1., 0., 0., 0.]); // 96..128
        for i in [0u16, 1, 2, 0, 2, 3] {
            bin.extend_from_slice(&i.to_le_bytes()); // 128..140
        }
        let acc = |view, ctype, count, ty: &str, minmax| Acc {
            view: Some(view),
            offset: None,
            ctype,
            count,
            ty: ty.into(),
            normalized: false,
            minmax,
        };
        let view = |offset, length| View {
            buffer: 0,
            offset,
            length,
            stride: None,
        };
        let prim = Prim {
            attrs: vec![
                ("POSITION".into(), 0),
                ("NORMAL".into(), 1),
                ("TEXCOORD_0".into(), 2),
            ],
            indices: Some(3),
            mode: None,
        };
        Doc {
            accessors: vec![
                acc(0, 5126, 4, "VEC3", true),
                acc(1, 5126, 4, "VEC3", false),
                acc(2, 5126, 4, "VEC2", false),
                acc(3, 5123, 6, "SCALAR", false),
            ],
            views: vec![view(0, 48), view(48, 48), view(96, 32), view(128, 12)],
            buffers: vec![Buf {
                length: 140,
                uri: None,
            }],
            meshes: vec![vec![prim.clone(), prim]],
            nodes: vec![(Some(0), vec![1]), (Some(0), vec![])],
            scene_nodes: vec![0],
            bin,
        }
    }

    pub(crate) fn json(&self, glb: bool) -> String {
        let accs: Vec<String> = self
            .accessors
            .iter()
            .map(|a| {
                let mut f = vec![
                    format!(r#""componentType": {}"#, a.ctype),
                    format!(r#""count": {}"#, a.count),
                    format!(r#""type": "{}""#, a.ty),
                ];
                if let Some(v) = a.view {
                    f.push(format!(r#""bufferView": {v}"#));
                }
                if let Some(o) = a.offset {
                    f.push(format!(r#""byteOffset": {o}"#));
                }
                if a.normalized {
                    f.push(r#""normalized": true"#.into());
                }
                if a.minmax {
                    f.push(r#""min": [0, 0, 0], "max": [1, 1, 0]"#.into());
                }
                format!("{{{}}}", f.join(", "))
            })
            .collect();
        let views: Vec<String> = self
            .views
            .iter()
            .map(|v| {
                let s = v
                    .stride
                    .map(|s| format!(r#", "byteStride": {s}"#))
                    .unwrap_or_default();
                format!(
                    r#"{{"buffer": {}, "byteOffset": {}, "byteLength": {}{s}}}"#,
                    v.buffer, v.offset, v.length
                )
            })
            .collect();
        let bufs: Vec<String> = self
            .buffers
            .iter()
            .map(|b| {
                let uri = match (&b.uri, glb) {
                    (Some(u), _) => format!(r#", "uri": "{u}""#),
                    (None, true) => String::new(),
                    (None, false) => r#", "uri": "b.bin""#.into(),
                };
                format!(r#"{{"byteLength": {}{uri}}}"#, b.length)
            })
            .collect();
        let meshes: Vec<String> = self
            .meshes
            .iter()
            .map(|prims| {
                let ps: Vec<String> = prims
                    .iter()
                    .map(|p| {
                        let at: Vec<String> = p
                            .attrs
                            .iter()
                            .map(|(k, v)| format!(r#""{k}": {v}"#))
                            .collect();
                        let mut f = vec![format!(r#""attributes": {{{}}}"#, at.join(", "))];
                        if let Some(i) = p.indices {
                            f.push(format!(r#""indices": {i}"#));
                        }
                        if let Some(m) = p.mode {
                            f.push(format!(r#""mode": {m}"#));
                        }
                        format!("{{{}}}", f.join(", "))
                    })
                    .collect();
                format!(r#"{{"primitives": [{}]}}"#, ps.join(", "))
            })
            .collect();
        let nodes: Vec<String> = self
            .nodes
            .iter()
            .map(|(m, c)| {
                let mut f = Vec::new();
                if let Some(m) = m {
                    f.push(format!(r#""mesh": {m}"#));
                }
                if !c.is_empty() {
                    let c: Vec<String> = c.iter().map(|x| x.to_string()).collect();
                    f.push(format!(r#""children": [{}]"#, c.join(", ")));
                }
                format!("{{{}}}", f.join(", "))
            })
            .collect();
        let sn: Vec<String> = self.scene_nodes.iter().map(|x| x.to_string()).collect();
        format!(
            r#"{{"asset": {{"version": "2.0"}}, "scene": 0, "scenes": [{{"nodes": [{}]}}], "nodes": [{}], "meshes": [{}], "buffers": [{}], "bufferViews": [{}], "accessors": [{}]}}"#,
            sn.join(", "),
            nodes.join(", "),
            meshes.join(", "),
            bufs.join(", "),
            views.join(", "),
            accs.join(", ")
        )
    }

    pub(crate) fn glb_bytes(&self) -> Vec<u8> {
        let mut j = self.json(true).into_bytes();
        while !j.len().is_multiple_of(4) {
            j.push(b' ');
        }
        let mut b = self.bin.clone();
        while !b.len().is_multiple_of(4) {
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
        out
    }

    /// Writes `NAME.gltf` + `b.bin` (or `NAME.glb`) into `dir`.
    pub(crate) fn write(&self, dir: &Path, name: &str, glb: bool) -> PathBuf {
        if glb {
            let p = dir.join(format!("{name}.glb"));
            std::fs::write(&p, self.glb_bytes()).unwrap();
            p
        } else {
            std::fs::write(dir.join("b.bin"), &self.bin).unwrap();
            let p = dir.join(format!("{name}.gltf"));
            std::fs::write(&p, self.json(false)).unwrap();
            p
        }
    }
}

fn load(p: &Path) -> Result<view::mesh::Mesh, String> {
    gltf_io::load(p, [0.5, -0.5, 0.0]).map_err(|e| e.to_string())
}

/// One line, naming the file, not the loader's last-resort catch.
#[track_caller]
fn assert_clean_error(e: &str, file: &str) {
    assert!(
        !e.contains('\n') && e.contains(file) && !e.contains("internal error"),
        "{e}"
    );
}

#[test]
fn the_quad_seed_loads_as_gltf_and_glb() {
    let tmp = tempfile::tempdir().unwrap();
    for glb in [false, true] {
        let p = Doc::quad().write(tmp.path(), "q", glb);
        let m = load(&p).unwrap();
        // Two primitives, two instances of the mesh: 4 × 2 triangles.
        assert_eq!(m.triangles.len(), 8, "glb={glb}");
    }
}

/// The eight inputs of issue 21 §2 that panicked inside the `gltf` crate.
#[test]
fn spec_violations_are_one_line_errors_naming_the_accessor() {
    let tmp = tempfile::tempdir().unwrap();
    type Edit = fn(&mut Doc);
    let cases: Vec<(&str, Edit, &str)> = vec![
        (
            "position stride 4",
            |d| d.views[0].stride = Some(4),
            "accessor 0",
        ),
        ("uv stride 4", |d| d.views[2].stride = Some(4), "accessor 2"),
        (
            "POSITION index out of range",
            |d| d.meshes[0][0].attrs[0].1 = 9,
            "accessor 9",
        ),
        (
            "float indices",
            |d| {
                d.accessors[3].ctype = 5126;
                d.accessors[3].count = 3;
            },
            "accessor 3",
        ),
        ("i16 indices", |d| d.accessors[3].ctype = 5122, "accessor 3"),
        (
            "u32 uvs",
            |d| {
                d.accessors[2].ctype = 5125;
            },
            "accessor 2",
        ),
        ("i8 uvs", |d| d.accessors[2].ctype = 5120, "accessor 2"),
        (
            "second primitive with a bad component type",
            |d| {
                d.accessors.push(Acc {
                    view: Some(3),
                    offset: None,
                    ctype: 5121,
                    count: 4,
                    ty: "VEC3".into(),
                    normalized: false,
                    minmax: true,
                });
                d.meshes[0][1].attrs[0].1 = 4;
            },
            "accessor 4",
        ),
    ];
    for (what, edit, acc) in cases {
        for glb in [false, true] {
            let mut d = Doc::quad();
            edit(&mut d);
            let p = d.write(tmp.path(), "bad", glb);
            let r = catch_unwind(AssertUnwindSafe(|| load(&p)));
            let e = match r {
                Err(_) => panic!("{what} (glb={glb}): panicked"),
                Ok(Ok(_)) => panic!("{what} (glb={glb}): loaded"),
                Ok(Err(e)) => e,
            };
            assert_clean_error(&e, if glb { "bad.glb" } else { "bad.gltf" });
            assert!(e.contains(acc), "{what}: {e}");
        }
    }
}

fn mutate(rng: &mut Rng, d: &mut Doc) {
    let big = [
        -1i64,
        0,
        1,
        2,
        3,
        4,
        7,
        8,
        12,
        13,
        252,
        256,
        (1 << 31) - 1,
        1 << 32,
        (1 << 53) - 1,
    ];
    let ctypes = [5120i64, 5121, 5122, 5123, 5125, 5126, 5124, 0];
    let types = ["SCALAR", "VEC2", "VEC3", "VEC4", "MAT2", "MAT4", "VEC9"];
    let n = 1 + rng.below(3);
    for _ in 0..n {
        match rng.below(16) {
            0 => {
                let v = rng.below(d.views.len());
                d.views[v].stride = if rng.chance(1, 4) {
                    None
                } else {
                    Some(rng.pick(&[4i64, 8, 12, 16, 2, 0, 6, 252, 256]))
                };
            }
            1 => {
                let v = rng.below(d.views.len());
                d.views[v].offset = rng.pick(&big);
            }
            2 => {
                let v = rng.below(d.views.len());
                d.views[v].length = rng.pick(&big);
            }
            3 => {
                let a = rng.below(d.accessors.len());
                d.accessors[a].ctype = rng.pick(&ctypes);
            }
            4 => {
                let a = rng.below(d.accessors.len());
                d.accessors[a].ty = rng.pick(&types).to_string();
            }
            5 => {
                let a = rng.below(d.accessors.len());
                d.accessors[a].count = rng.pick(&big);
            }
            6 => {
                let a = rng.below(d.accessors.len());
                d.accessors[a].offset = Some(rng.pick(&big));
            }
            7 => {
                let a = rng.below(d.accessors.len());
                d.accessors[a].view = if rng.chance(1, 5) {
                    None
                } else {
                    Some(rng.pick(&[0i64, 1, 2, 3, 4, 9, -1]))
                };
            }
            8 => {
                let a = rng.below(d.accessors.len());
                d.accessors[a].normalized ^= true;
            }
            9 => {
                let m = rng.below(d.meshes.len());
                let p = rng.below(d.meshes[m].len());
                let prim = &mut d.meshes[m][p];
                let k = rng.below(prim.attrs.len());
                prim.attrs[k].1 = rng.pick(&[0i64, 1, 2, 3, 4, 9, 1 << 32]);
            }
            10 => {
                let m = rng.below(d.meshes.len());
                let p = rng.below(d.meshes[m].len());
                d.meshes[m][p].indices = if rng.chance(1, 4) {
                    None
                } else {
                    Some(rng.pick(&[0i64, 1, 2, 3, 7]))
                };
            }
            11 => {
                let m = rng.below(d.meshes.len());
                let p = rng.below(d.meshes[m].len());
                d.meshes[m][p].mode = Some(rng.pick(&[0i64, 4, 5, 6, 7, 99]));
            }
            12 => {
                let b = rng.below(d.buffers.len());
                d.buffers[b].length = rng.pick(&big);
            }
            13 => {
                // Another accessor, attribute or semantic.
                let extra = rng.pick(&[
                    "TANGENT",
                    "TEXCOORD_1",
                    "COLOR_0",
                    "JOINTS_0",
                    "WEIGHTS_0",
                    "NORMAL",
                ]);
                let view = rng.below(d.views.len()) as i64;
                d.accessors.push(Acc {
                    view: Some(view),
                    offset: None,
                    ctype: rng.pick(&ctypes),
                    count: rng.pick(&[1i64, 2, 4, 6]),
                    ty: rng.pick(&types).to_string(),
                    normalized: rng.chance(1, 2),
                    minmax: false,
                });
                let idx = d.accessors.len() as i64 - 1;
                let m = rng.below(d.meshes.len());
                let p = rng.below(d.meshes[m].len());
                let prim = &mut d.meshes[m][p];
                prim.attrs.retain(|(k, _)| k != extra);
                prim.attrs.push((extra.to_string(), idx));
            }
            14 => {
                // Node graph: cycles, missing meshes, out-of-range children.
                let n = rng.below(d.nodes.len());
                match rng.below(4) {
                    0 => d.nodes[n].1.push(rng.pick(&[0i64, 1, 2])),
                    1 => d.nodes[n].0 = Some(rng.pick(&[0i64, 1, -1])),
                    2 => d.scene_nodes.push(rng.pick(&[0i64, 1, 5])),
                    _ => {
                        let cp = d.nodes[n].clone();
                        d.nodes.push(cp)
                    }
                }
            }
            _ => {
                // Buffer URIs and more buffers.
                let uri = rng.pick(&[
                    "b.bin",
                    "./b.bin",
                    "../b.bin",
                    "/etc/passwd",
                    "missing.bin",
                    "b%2ebin",
                    "b%zz",
                    "data:application/octet-stream;base64,AAAAAAAAAAAAAAAA",
                    "data:application/octet-stream;base64,!!",
                    "file:///etc/passwd",
                    "",
                ]);
                if rng.chance(1, 2) {
                    let b = rng.below(d.buffers.len());
                    d.buffers[b].uri = Some(uri.to_string());
                } else {
                    d.buffers.push(Buf {
                        length: rng.pick(&[1i64, 12, 140, 1 << 30]),
                        uri: Some(uri.to_string()),
                    });
                    let v = rng.below(d.views.len());
                    d.views[v].buffer = rng.pick(&[0i64, 1, 2]);
                }
            }
        }
    }
}

fn raw_mutate(rng: &mut Rng, bytes: &mut Vec<u8>) {
    match rng.below(4) {
        0 => {
            for _ in 0..1 + rng.below(8) {
                let i = rng.below(bytes.len());
                bytes[i] ^= 1 << rng.below(8);
            }
        }
        1 => {
            let n = rng.below(bytes.len());
            bytes.truncate(n);
        }
        2 => {
            // The header's or a chunk's length field.
            let at = rng.pick(&[8usize, 12, 20 + bytes.len().saturating_sub(28).min(4096)]);
            let at = at.min(bytes.len().saturating_sub(4));
            let v = rng.pick(&[0u32, 1, 3, 0x7fff_ffff, u32::MAX, 1 << 20]);
            bytes[at..at + 4].copy_from_slice(&v.to_le_bytes());
        }
        _ => {
            let i = rng.below(bytes.len());
            let v = rng.pick(&[0u8, 0xff, b'"', b'{', b'9']);
            bytes[i] = v;
        }
    }
}

fn fuzz_body() {
    let cases: usize = std::env::var(CASES_ENV)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(600);
    let tmp = tempfile::tempdir().unwrap();
    let limits = LoadLimits {
        max_bytes: 64 << 20,
    };
    let (mut ok, mut refused) = (0usize, 0usize);
    let mut rng = Rng(0x5afe_2021_0000_0002);
    for case in 0..cases {
        let mut d = Doc::quad();
        mutate(&mut rng, &mut d);
        let kind = rng.below(3); // 0 gltf, 1 glb, 2 glb + raw mutation
        let p = if kind == 0 {
            d.write(tmp.path(), "f", false)
        } else {
            let mut b = d.glb_bytes();
            if kind == 2 {
                raw_mutate(&mut rng, &mut b);
            }
            std::fs::write(tmp.path().join("b.bin"), &d.bin).unwrap();
            let p = tmp.path().join("f.glb");
            std::fs::write(&p, b).unwrap();
            p
        };
        let r = catch_unwind(AssertUnwindSafe(|| {
            gltf_io::load_with(&p, [0.5, -0.5, 0.0], &limits)
        }));
        match r {
            Err(_) => panic!(
                "case {case}: panicked on\n{}",
                std::fs::read_to_string(&p).unwrap_or_else(|_| format!("{d:?}"))
            ),
            Ok(Ok(m)) => {
                assert!(!m.triangles.is_empty());
                let n = m.positions.len();
                assert!(m.triangles.iter().flatten().all(|&i| (i as usize) < n));
                assert!(m.positions.iter().flatten().all(|x| x.is_finite()));
                ok += 1;
            }
            Ok(Err(e)) => {
                let e = e.to_string();
                let name = if kind == 0 { "f.gltf" } else { "f.glb" };
                assert!(
                    !e.contains('\n') && e.contains(name) && !e.contains("internal error"),
                    "case {case}: {e}\n{}",
                    std::fs::read_to_string(&p).unwrap_or_else(|_| format!("{d:?}"))
                );
                // Never the content or size of a file outside the directory.
                assert!(!e.contains("root:"), "case {case}: {e}");
                refused += 1;
            }
        }
    }
    println!("gltf fuzz: {cases} cases, {ok} loaded, {refused} refused");
    assert!(ok > 0 && refused > 0, "{ok} loaded, {refused} refused");
}

#[test]
fn gltf_and_glb_mutations_never_panic() {
    in_child(
        "gltf_hostile::gltf_and_glb_mutations_never_panic",
        fuzz_body,
    );
}

/// Issue 21 §10: buffer URIs resolve inside the glTF's directory only.
#[test]
fn buffer_uris_outside_the_gltf_directory_are_refused_without_leaking() {
    let tmp = tempfile::tempdir().unwrap();
    let sub = tmp.path().join("sub");
    std::fs::create_dir(&sub).unwrap();
    let d = Doc::quad();
    // A readable file outside `sub` that would load (so a read is visible).
    std::fs::write(tmp.path().join("secret.bin"), &d.bin).unwrap();
    let outside = tmp.path().join("secret.bin").display().to_string();
    std::fs::write(sub.join("b.bin"), &d.bin).unwrap();
    std::os::unix::fs::symlink("../secret.bin", sub.join("out.bin")).unwrap();
    std::os::unix::fs::symlink(&outside, sub.join("abs.bin")).unwrap();
    std::os::unix::fs::symlink("b.bin", sub.join("alias.bin")).unwrap();
    std::fs::create_dir(sub.join("dir.bin")).unwrap();
    let fifo = sub.join("fifo.bin");
    let st = Command::new("mkfifo").arg(&fifo).status().unwrap();
    assert!(st.success());
    let with_uri = |uri: &str| {
        let mut d = Doc::quad();
        d.buffers[0].uri = Some(uri.to_string());
        let p = sub.join("m.gltf");
        std::fs::write(&p, d.json(false)).unwrap();
        p
    };
    let refused = [
        ("../secret.bin", "outside"),
        ("sub/../../secret.bin", "outside"),
        (outside.as_str(), "absolute"),
        ("/proc/self/environ", "absolute"),
        ("%2Fetc%2Fpasswd", "absolute"),
        ("..%2Fsecret.bin", "outside"),
        ("file:///etc/passwd", "scheme"),
        ("out.bin", "symbolic link"),
        ("abs.bin", "symbolic link"),
        ("dir.bin", "regular file"),
        ("fifo.bin", "FIFO"),
    ];
    for (uri, why) in refused {
        let p = with_uri(uri);
        let (tx, rx) = std::sync::mpsc::channel();
        let p2 = p.clone();
        std::thread::spawn(move || {
            let _ = tx.send(catch_unwind(AssertUnwindSafe(|| load(&p2))));
        });
        let r = rx
            .recv_timeout(std::time::Duration::from_secs(20))
            .unwrap_or_else(|_| panic!("{uri}: hangs"));
        let e = match r {
            Ok(Err(e)) => e,
            Ok(Ok(_)) => panic!("{uri}: read"),
            Err(_) => panic!("{uri}: panicked"),
        };
        assert_clean_error(&e, "m.gltf");
        assert!(e.contains(why), "{uri}: {e}");
        // Neither its size nor its bytes.
        assert!(
            !e.contains("140") && !e.contains("out of range"),
            "{uri}: {e}"
        );
    }
    // Inside the directory: plain, `./`, percent-encoded, a symlink to a sibling.
    std::fs::write(sub.join("a b.bin"), &d.bin).unwrap();
    for uri in ["b.bin", "./b.bin", "a%20b.bin", "alias.bin"] {
        let p = with_uri(uri);
        load(&p).unwrap_or_else(|e| panic!("{uri}: {e}"));
    }
}

fn quad_with_vertices(n: usize) -> Doc {
    // POSITION/NORMAL/TEXCOORD_0 of n vertices (the first four the quad's, the
    // rest zero), the quad's six indices.
    let mut d = Doc::quad();
    let q = d.bin.clone();
    let mut bin = vec![0u8; n * (12 + 12 + 8) + 12];
    bin[..48].copy_from_slice(&q[..48]);
    bin[n * 12..n * 12 + 48].copy_from_slice(&q[48..96]);
    bin[n * 24..n * 24 + 32].copy_from_slice(&q[96..128]);
    bin[n * 32..].copy_from_slice(&q[128..140]);
    let n64 = n as i64;
    d.views[0] = View {
        buffer: 0,
        offset: 0,
        length: 12 * n64,
        stride: None,
    };
    d.views[1] = View {
        buffer: 0,
        offset: 12 * n64,
        length: 12 * n64,
        stride: None,
    };
    d.views[2] = View {
        buffer: 0,
        offset: 24 * n64,
        length: 8 * n64,
        stride: None,
    };
    d.views[3] = View {
        buffer: 0,
        offset: 32 * n64,
        length: 12,
        stride: None,
    };
    for a in 0..3 {
        d.accessors[a].count = n64;
    }
    d.buffers[0].length = bin.len() as i64;
    d.bin = bin;
    d
}

fn budget_body() {
    let tmp = tempfile::tempdir().unwrap();
    let lim = |mb: u64| LoadLimits {
        max_bytes: mb << 20,
    };
    let centre = [0.5, -0.5, 0.0];

    // Ten buffers naming one 400 MiB (sparse) file: counted and read once.
    let mut d = Doc::quad();
    let big = tmp.path().join("big.bin");
    std::fs::write(&big, &d.bin).unwrap();
    std::fs::OpenOptions::new()
        .write(true)
        .open(&big)
        .unwrap()
        .set_len(400 << 20)
        .unwrap();
    d.buffers = (0..10)
        .map(|_| Buf {
            length: 400 << 20,
            uri: Some("big.bin".into()),
        })
        .collect();
    for (k, v) in d.views.iter_mut().enumerate() {
        v.buffer = k as i64 % 10;
    }
    let p = tmp.path().join("ten.gltf");
    std::fs::write(&p, d.json(false)).unwrap();
    let m = gltf_io::load_with(&p, centre, &lim(1024)).unwrap();
    assert_eq!(m.triangles.len(), 8);
    let e = gltf_io::load_with(&p, centre, &lim(300))
        .unwrap_err()
        .to_string();
    assert!(e.contains("ten.gltf") && e.contains("budget"), "{e}");

    // Forty buffers sharing one GLB's 96 MiB BIN chunk: not cloned per buffer.
    let mut d = Doc::quad();
    d.bin.resize(96 << 20, 0);
    d.buffers = (0..40)
        .map(|_| Buf {
            length: 96 << 20,
            uri: None,
        })
        .collect();
    for (k, v) in d.views.iter_mut().enumerate() {
        v.buffer = k as i64 * 13 % 40;
    }
    let p = d.write(tmp.path(), "forty", true);
    let m = gltf_io::load_with(&p, centre, &lim(1024)).unwrap();
    assert_eq!(m.triangles.len(), 8);
    drop(m);

    // A 1M-vertex accessor instanced by 100 nodes: refused before reading.
    let mut d = quad_with_vertices(1 << 20);
    d.nodes = vec![(None, (1..=100).collect())];
    d.nodes.extend((0..100).map(|_| (Some(0), vec![])));
    d.meshes[0].truncate(1);
    let p = d.write(tmp.path(), "hundred", false);
    let e = gltf_io::load_with(&p, centre, &lim(1024))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("hundred.gltf") && e.contains("budget") && e.contains("100 instances"),
        "{e}"
    );
    // One instance of it fits.
    d.nodes = vec![(Some(0), vec![])];
    let p = d.write(tmp.path(), "one", false);
    gltf_io::load_with(&p, centre, &lim(1024)).unwrap();

    // A node DAG that multiplies instances (each node lists the next twice).
    let mut d = Doc::quad();
    d.meshes[0].truncate(1);
    d.nodes = (0..40).map(|k| (Some(0), vec![k + 1, k + 1])).collect();
    d.nodes.push((Some(0), vec![]));
    let p = d.write(tmp.path(), "dag", true);
    let e = gltf_io::load_with(&p, centre, &lim(1024))
        .unwrap_err()
        .to_string();
    assert!(e.contains("dag.glb") && !e.contains('\n'), "{e}");
    println!("budget: ok");
}

/// Issue 21 §3: one budget for the whole mesh, checked before reading.
#[test]
fn the_whole_mesh_is_budgeted_before_reading() {
    in_child(
        "gltf_hostile::the_whole_mesh_is_budgeted_before_reading",
        budget_body,
    );
}

fn in_thread<T: Send + 'static>(
    what: &str,
    secs: u64,
    f: impl FnOnce() -> T + Send + 'static,
) -> T {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(std::time::Duration::from_secs(secs))
        .unwrap_or_else(|_| panic!("{what}: not done in {secs} s"))
}

/// A 4×4 grid of quads (32 triangles, 25 vertices), repeated `copies` times
/// with separate but bit-identical vertices.
type Grid = (Vec<[f64; 3]>, Vec<[f64; 2]>, Vec<[u32; 3]>);

fn repeated_grid(copies: usize) -> Grid {
    let (mut p, mut uv, mut t) = (Vec::new(), Vec::new(), Vec::new());
    for c in 0..copies {
        let base = (c * 25) as u32;
        for j in 0..5 {
            for i in 0..5 {
                let (x, y) = (i as f64 / 4.0, j as f64 / 4.0);
                p.push([x, y, 0.1 * (x * 3.0).sin()]);
                uv.push([x, 1.0 - y]);
            }
        }
        for j in 0..4u32 {
            for i in 0..4u32 {
                let v = base + j * 5 + i;
                t.push([v, v + 1, v + 6]);
                t.push([v, v + 6, v + 5]);
            }
        }
    }
    (p, uv, t)
}

/// Issue 21: tangent generation was super-linear on repeated triangles
/// (16384 copies of 32 triangles: over a minute); now linear, the same
/// tangents as one copy. Also many distinct vertices at one position.
#[test]
fn tangent_generation_is_linear_on_repeated_triangles() {
    use view::mesh::Mesh;
    let (p, uv, t) = repeated_grid(1);
    let one = Mesh::new("one", p, None, uv, None, t).unwrap();
    let many = in_thread("16384 copies", 60, || {
        let (p, uv, t) = repeated_grid(16384);
        let start = std::time::Instant::now();
        let m = Mesh::new("many", p, None, uv, None, t).unwrap();
        (m, start.elapsed())
    });
    println!("16384 copies of 32 triangles: Mesh::new in {:?}", many.1);
    assert!(many.1.as_secs_f64() < 20.0, "{:?}", many.1);
    for (k, tan) in many.0.tangents.iter().enumerate() {
        let want = one.tangents[k % 25];
        for c in 0..4 {
            assert!(
                (tan[c] - want[c]).abs() < 1e-9,
                "vertex {k}: {tan:?} vs {want:?}"
            );
        }
    }
    // 20000 triangles fanned around one position, each corner its own uv.
    let secs = in_thread("fan", 60, || {
        let n = 20000usize;
        let mut p = Vec::new();
        let mut uv = Vec::new();
        let mut tri = Vec::new();
        for k in 0..n {
            let a = k as f64 / n as f64 * std::f64::consts::TAU;
            let b = (k + 1) as f64 / n as f64 * std::f64::consts::TAU;
            let v = p.len() as u32;
            p.push([0.0, 0.0, 0.0]);
            p.push([a.cos(), a.sin(), 0.0]);
            p.push([b.cos(), b.sin(), 0.0]);
            uv.push([0.5 + 1e-6 * k as f64, 0.5]);
            uv.push([0.5 + 0.5 * a.cos(), 0.5 + 0.5 * a.sin()]);
            uv.push([0.5 + 0.5 * b.cos(), 0.5 + 0.5 * b.sin()]);
            tri.push([v, v + 1, v + 2]);
        }
        let start = std::time::Instant::now();
        let m = Mesh::new("fan", p, None, uv, None, tri).unwrap();
        assert!(m.tangents.iter().all(|t| t.iter().all(|x| x.is_finite())));
        start.elapsed().as_secs_f64()
    });
    println!("20000-triangle fan: Mesh::new in {secs:.2} s");
    assert!(secs < 20.0);
}

/// Issue 21: an all-zero TANGENT silently flattened the shading; now those
/// tangents are regenerated and counted (the CLI says so).
#[test]
fn an_all_zero_tangent_is_regenerated_and_counted() {
    let tmp = tempfile::tempdir().unwrap();
    let mut d = Doc::quad();
    let off = d.bin.len() as i64;
    d.bin.extend(std::iter::repeat_n(0u8, 64));
    d.buffers[0].length = d.bin.len() as i64;
    d.views.push(View {
        buffer: 0,
        offset: off,
        length: 64,
        stride: None,
    });
    d.accessors.push(Acc {
        view: Some(4),
        offset: None,
        ctype: 5126,
        count: 4,
        ty: "VEC4".into(),
        normalized: false,
        minmax: false,
    });
    for p in &mut d.meshes[0] {
        p.attrs.push(("TANGENT".into(), 4));
    }
    for glb in [false, true] {
        let p = d.write(tmp.path(), "zt", glb);
        let m = load(&p).unwrap();
        assert_eq!(m.tangents_regenerated, 16, "glb={glb}");
        for t in &m.tangents {
            let l = (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt();
            assert!((l - 1.0).abs() < 1e-9, "{t:?}");
        }
    }
}
