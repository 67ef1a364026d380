//! The interactive viewer under whatever X/Wayland display is set (Xvfb in
//! CI): `mapview BUNDLE --window --screenshot FILE --frames N` opens a window,
//! renders N frames, saves the last one and exits; the screenshot must show
//! the surface (not a blank or single-colour image).
//!
//! Skipped without `DISPLAY`/`WAYLAND_DISPLAY` unless `SAFEZONE_REQUIRE_GPU=1`.
#![cfg(feature = "window")]

use std::process::Command;

fn require_gpu() -> bool {
    std::env::var("SAFEZONE_REQUIRE_GPU").is_ok_and(|v| v == "1")
}

#[test]
#[cfg_attr(not(safezone_display), ignore = "no Vulkan driver or no display at build time (see crates/mapview/build.rs)")]
fn window_renders_frames_and_saves_a_screenshot() {
    let has_display =
        std::env::var_os("DISPLAY").is_some() || std::env::var_os("WAYLAND_DISPLAY").is_some();
    if !has_display {
        assert!(
            !require_gpu(),
            "SAFEZONE_REQUIRE_GPU=1 but no DISPLAY is set (run under xvfb-run)"
        );
        eprintln!("skipped: no display");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let bundle = dir.path().join("brick.bundle");
    let input = std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../testdata/brick.png"
    ));
    let mut opts = mapgen::BuildOptions::default();
    opts.validate().unwrap();
    mapgen::build(input, &bundle, &opts, &|_| {}).unwrap();
    let shot = dir.path().join("shot.png");
    let out = Command::new(env!("CARGO_BIN_EXE_mapview"))
        .arg(&bundle)
        .args([
            "--window",
            "--frames",
            "3",
            "--size",
            "160x120",
            "--angle",
            "35",
            "--samples",
            "40",
        ])
        .args(["--method", "zones", "--skips", "2", "--refine", "3"])
        .arg("--screenshot")
        .arg(&shot)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    if !out.status.success() && stderr.contains("no GPU adapter") && !require_gpu() {
        eprintln!("skipped: no adapter ({stderr})");
        return;
    }
    assert!(out.status.success(), "mapview --window failed: {stderr}");
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&shot).unwrap()));
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0u8; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgba);
    let px = &buf[..info.buffer_size()];
    let distinct: std::collections::BTreeSet<[u8; 3]> =
        px.chunks_exact(4).map(|p| [p[0], p[1], p[2]]).collect();
    let lit = px
        .chunks_exact(4)
        .filter(|p| p[0] as u32 + p[1] as u32 + p[2] as u32 > 60)
        .count();
    let n = (info.width * info.height) as usize;
    assert!(
        distinct.len() > 32,
        "screenshot looks blank: {} distinct colours",
        distinct.len()
    );
    assert!(
        lit * 10 > n,
        "screenshot mostly dark: {lit} of {n} pixels lit"
    );
}
