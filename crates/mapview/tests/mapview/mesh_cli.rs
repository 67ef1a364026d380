//! `mapview BUNDLE --mesh NAME|FILE` (docs/meshes.md): every built-in shape and
//! every marcher render on the CPU with hits, the mesh hits EXR has its
//! channels, the GPU renders meshes (with `--hits`, `--frames`, debug views,
//! and agrees with the CPU on hit/miss), bad `--mesh`/`--uv-scale` values and unsupported combinations
//! are one-line usage errors (exit 2), a bad glTF file is a one-line error
//! naming it (exit 1).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn brick_bundle(dir: &Path) -> PathBuf {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../testdata/brick.png");
    let out = dir.join("brick");
    mapgen::build(&src, &out, &mapgen::BuildOptions::default(), &|_| {}).expect("builds");
    out
}

fn mapview(bundle: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mapview"))
        .arg(bundle)
        .args(args)
        .output()
        .unwrap()
}

/// The mesh hit buffer's channels (README, `--hits` with `--mesh`).
const MESH_CHANNELS: [&str; 12] = [
    "alpha", "W.x", "W.y", "W.z", "P.s", "P.t", "P.z", "triangle", "B.0", "B.1", "B.2", "fetches",
];

#[test]
fn shapes_render_with_every_marcher_and_write_mesh_hits() {
    let tmp = tempfile::tempdir().unwrap();
    let b = brick_bundle(tmp.path());
    for (shape, method) in [
        ("sphere", "zones"),
        ("torus", "relief"),
        ("cube", "pom"),
        ("cylinder", "linear"),
        ("plane", "exact"),
    ] {
        let png = tmp.path().join(format!("{shape}.png"));
        let exr = tmp.path().join(format!("{shape}.exr"));
        let out = mapview(
            &b,
            &[
                "--mesh",
                shape,
                "--method",
                method,
                "--backend",
                "auto",
                "--size",
                "40x32",
                "--angle",
                "50",
                "--distance",
                "2.2",
                "-o",
                png.to_str().unwrap(),
                "--hits",
                exr.to_str().unwrap(),
            ],
        );
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{shape}: {err}");
        assert!(!err.contains(": 0 of "), "{shape} hit nothing: {err}");
        let img = exr::prelude::read_all_flat_layers_from_file(&exr).unwrap();
        assert_eq!(
            img.layer_data[0].channel_data.list.len(),
            MESH_CHANNELS.len()
        );
        assert!(std::fs::metadata(&png).unwrap().len() > 100);
    }
}

#[test]
fn bad_mesh_flags_are_one_line_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let b = brick_bundle(tmp.path());
    let o = tmp.path().join("x.png");
    let o = o.to_str().unwrap();
    for (args, code, needle) in [
        (vec!["--mesh", "teapot"], 2, "unknown mesh `teapot`"),
        (vec!["--mesh", "sphere", "--uv-scale", "0"], 2, "--uv-scale"),
        (
            vec!["--mesh", "sphere", "--uv-scale", "nan"],
            2,
            "--uv-scale",
        ),
        (
            vec!["--mesh", "sphere", "--albedo", "a.png"],
            2,
            "--albedo is not supported with --mesh yet",
        ),
        (vec!["--uv-scale", "2"], 2, "--mesh"),
        (vec!["--mesh", "missing.glb"], 1, "missing.glb"),
    ] {
        let mut a = args.clone();
        a.extend(["--size", "16x16", "-o", o]);
        let out = mapview(&b, &a);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(code), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
    }
}

fn require_gpu() -> bool {
    std::env::var("SAFEZONE_REQUIRE_GPU").is_ok_and(|v| v == "1")
}

/// The summary line's "H of N prism pixels hit".
fn hits_of(err: &str) -> (usize, usize) {
    let line = err
        .lines()
        .find(|l| l.contains("prism pixels hit"))
        .unwrap_or_else(|| panic!("no summary: {err}"));
    let w: Vec<&str> = line.split_whitespace().collect();
    let i = w.iter().position(|&x| x == "of").expect("of");
    (w[i - 1].parse().unwrap(), w[i + 1].parse().unwrap())
}

#[test]
#[cfg_attr(
    not(safezone_gpu),
    ignore = "no Vulkan driver found at build time (see crates/mapview/build.rs)"
)]
fn meshes_render_on_the_gpu_with_hits_frames_and_debug_views() {
    let tmp = tempfile::tempdir().unwrap();
    let b = brick_bundle(tmp.path());
    let png = tmp.path().join("g.png");
    let exr = tmp.path().join("g.exr");
    let common = [
        "--size",
        "48x40",
        "--angle",
        "50",
        "--distance",
        "2.2",
        "--method",
        "relief",
    ];
    let run = |extra: &[&str]| {
        let mut a: Vec<&str> = vec!["--mesh", "sphere"];
        a.extend_from_slice(&common);
        a.extend_from_slice(extra);
        a.extend(["-o", png.to_str().unwrap()]);
        mapview(&b, &a)
    };
    let out = run(&[
        "--backend",
        "gpu",
        "--hits",
        exr.to_str().unwrap(),
        "--frames",
        "3",
    ]);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    if !out.status.success() && err.contains("no GPU adapter") && !require_gpu() {
        eprintln!("skipped: {err}");
        return;
    }
    assert!(out.status.success(), "{err}");
    assert!(err.contains("Gpu") && err.contains("median"), "{err}");
    let img = exr::prelude::read_all_flat_layers_from_file(&exr).unwrap();
    assert_eq!(
        img.layer_data[0].channel_data.list.len(),
        MESH_CHANNELS.len()
    );
    let (gpu_hits, gpu_shell) = hits_of(&err);
    assert!(gpu_hits > 500, "{err}");
    // The CPU reference on the same view: hit counts within 0.5% of the pixels.
    let out = run(&["--backend", "cpu"]);
    let cerr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{cerr}");
    let (cpu_hits, _) = hits_of(&cerr);
    assert!(
        gpu_hits.abs_diff(cpu_hits) * 200 <= 48 * 40,
        "GPU {gpu_hits} vs CPU {cpu_hits} hits ({gpu_shell} in the shell)"
    );
    // auto picks the GPU; every GPU debug view renders; error/exact stay on the CPU.
    let out = run(&["--backend", "auto"]);
    let aerr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success() && aerr.contains("Gpu"), "{aerr}");
    for view in ["steps", "depth", "normal", "hits"] {
        let out = run(&["--backend", "gpu", "--debug", view]);
        assert!(
            out.status.success(),
            "{view}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let out = run(&["--backend", "auto", "--debug", "error"]);
    let eerr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success() && eerr.contains("Cpu"), "{eerr}");
    let out = run(&["--backend", "gpu", "--debug", "error"]);
    let gerr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && gerr.contains("CPU only"), "{gerr}");
    // One line of ours (Mesa's lavapipe may add its own XDG_RUNTIME_DIR notice).
    let ours = gerr
        .lines()
        .filter(|l| !l.contains("XDG_RUNTIME_DIR"))
        .count();
    assert_eq!(ours, 1, "{gerr}");
}

/// `--mesh sphere --window --screenshot`: the window draws the mesh layer;
/// the screenshot shows the sphere (several colours, a dark background).
#[cfg(feature = "window")]
#[test]
#[cfg_attr(
    not(safezone_display),
    ignore = "no Vulkan driver or no display at build time (see crates/mapview/build.rs)"
)]
fn the_window_draws_a_mesh() {
    let has_display =
        std::env::var_os("DISPLAY").is_some() || std::env::var_os("WAYLAND_DISPLAY").is_some();
    if !has_display {
        assert!(
            !require_gpu(),
            "SAFEZONE_REQUIRE_GPU=1 but no DISPLAY is set"
        );
        eprintln!("skipped: no display");
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let b = brick_bundle(tmp.path());
    let shot = tmp.path().join("w.png");
    let out = mapview(
        &b,
        &[
            "--mesh",
            "sphere",
            "--window",
            "--screenshot",
            shot.to_str().unwrap(),
            "--frames",
            "2",
            "--size",
            "96x96",
            "--angle",
            "40",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&shot).unwrap()));
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0u8; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgba);
    let px = |x: usize, y: usize| {
        let i = (y * info.width as usize + x) * 4;
        [buf[i], buf[i + 1], buf[i + 2]]
    };
    let (corner, centre) = (px(0, 0), px(48, 48));
    assert!(corner.iter().all(|&c| c < 16), "background {corner:?}");
    assert!(centre.iter().any(|&c| c > 64), "sphere {centre:?}");
}

/// The real sample model (`testdata/meshes/BoxTextured.glb`, SOURCES.md)
/// renders from the command line, and its hits cover the box: at a corner
/// view three faces and their two hard edges are in the picture.
#[test]
fn the_sample_glb_renders() {
    let tmp = tempfile::tempdir().unwrap();
    let b = brick_bundle(tmp.path());
    let glb = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../testdata/meshes/BoxTextured.glb");
    // The CPU reference, then `auto` (the GPU walk where there is an adapter).
    for backend in ["cpu", "auto"] {
        let png = tmp.path().join(format!("box-{backend}.png"));
        let exr = tmp.path().join(format!("box-{backend}.exr"));
        let out = mapview(
            &b,
            &[
                "--mesh",
                glb.to_str().unwrap(),
                "--backend",
                backend,
                "--size",
                "48x48",
                "--angle",
                "55",
                "--azimuth",
                "45",
                "--distance",
                "2.4",
                "-o",
                png.to_str().unwrap(),
                "--hits",
                exr.to_str().unwrap(),
            ],
        );
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{err}");
        let img = exr::prelude::read_all_flat_layers_from_file(&exr).unwrap();
        let layer = &img.layer_data[0];
        let tri = layer
            .channel_data
            .list
            .iter()
            .find(|c| c.name.to_string() == "triangle")
            .expect("a triangle channel");
        let mut seen = std::collections::BTreeSet::new();
        for k in 0..48 * 48 {
            let v = tri.sample_data.value_by_flat_index(k).to_f32();
            if v.is_finite() && v >= 0.0 {
                seen.insert(v as u32);
            }
        }
        assert!(
            seen.len() >= 6,
            "{backend}: only triangles {seen:?} visible: three faces expected"
        );
    }
}

/// Pixels of a mesh hits EXR that hit (finite `alpha`).
fn mesh_hit_mask(path: &Path) -> Vec<bool> {
    let img = exr::prelude::read_all_flat_layers_from_file(path).unwrap();
    let layer = &img.layer_data[0];
    let alpha = layer
        .channel_data
        .list
        .iter()
        .find(|c| c.name.to_string() == "alpha")
        .expect("alpha channel");
    alpha
        .sample_data
        .values_as_f32()
        .map(f32::is_finite)
        .collect()
}

/// The reproduction: the cube at grazing views, a thick shell
/// (`--depth 0.08`) against a thin one (`--depth 0.0001`, the base cube): a
/// pixel whose ray meets the thin shell must hit the thick one, on both
/// backends. It failed because the orbit's centre moved with the depth
/// (`0.5·depth` up, the quad's prism centre), so the two runs traced different
/// rays (the silhouette moved ≈ 3 pixels at 128²); meshes now orbit their own
/// centre whatever the depth.
#[test]
fn a_thicker_shell_hides_no_pixel_of_the_base_cube() {
    let tmp = tempfile::tempdir().unwrap();
    let b = brick_bundle(tmp.path());
    let gpu = std::env::var("SAFEZONE_REQUIRE_GPU").is_ok_and(|v| v == "1");
    let mut backends = vec![("cpu", "exact")];
    if gpu {
        backends.push(("gpu", "zones"));
    }
    for (angle, az) in [("70", "35"), ("60", "35"), ("70", "0")] {
        for &(backend, method) in &backends {
            let mut masks = Vec::new();
            for depth in ["0.08", "0.0001"] {
                let hits = tmp
                    .path()
                    .join(format!("{backend}-{angle}-{az}-{depth}.exr"));
                let png = tmp.path().join("x.png");
                let out = mapview(
                    &b,
                    &[
                        "--mesh",
                        "cube",
                        "--backend",
                        backend,
                        "--method",
                        method,
                        "--angle",
                        angle,
                        "--azimuth",
                        az,
                        "--size",
                        "128x128",
                        "--depth",
                        depth,
                        "--hits",
                        hits.to_str().unwrap(),
                        "-o",
                        png.to_str().unwrap(),
                    ],
                );
                assert!(
                    out.status.success(),
                    "{}",
                    String::from_utf8_lossy(&out.stderr)
                );
                masks.push(mesh_hit_mask(&hits));
            }
            let lost = (0..masks[0].len())
                .filter(|&i| masks[1][i] && !masks[0][i])
                .count();
            let thin = masks[1].iter().filter(|&&h| h).count();
            assert!(thin > 1000, "{backend} {angle}/{az}: {thin} thin hits");
            assert_eq!(
                lost, 0,
                "{backend} {angle}/{az}: {lost} of {thin} pixels hit the base cube but not the thick shell"
            );
        }
    }
}
