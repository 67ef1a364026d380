//! Decides, at build time, whether this machine can run the GPU and window
//! tests of `mapview` (the same rule as `crates/view/build.rs`, plus a display).
//!
//! libtest cannot mark a test ignored at run time, so the GPU tests carry
//! `#[cfg_attr(not(safezone_gpu), ignore = "...")]` and this script sets
//! `safezone_gpu` when a GPU adapter is plausible:
//!
//! * `SAFEZONE_REQUIRE_GPU=1` (CI) or `SAFEZONE_GPU_TESTS=1`: always (a missing
//!   adapter then fails the tests); `SAFEZONE_GPU_TESTS=0`: never;
//! * otherwise on Linux when a Vulkan driver manifest (ICD) is installed or named
//!   by `VK_ICD_FILENAMES`/`VK_DRIVER_FILES`; on macOS and Windows always
//!   (Metal/DX12 ship with the OS).
//!
//! The tests check the adapter again at run time; `SAFEZONE_REQUIRE_GPU=1`
//! turns a missing one into a failure. The same logic is in
//! `crates/view/build.rs`; keep in sync. `safezone_display` is set when, in
//! addition, `DISPLAY` or `WAYLAND_DISPLAY` is set (as under `xvfb-run`), or
//! `SAFEZONE_REQUIRE_GPU=1`.

fn main() {
    println!("cargo::rustc-check-cfg=cfg(safezone_gpu)");
    println!("cargo::rustc-check-cfg=cfg(safezone_display)");
    let gpu = gpu_plausible();
    if gpu {
        println!("cargo::rustc-cfg=safezone_gpu");
    }
    println!("cargo::rerun-if-env-changed=DISPLAY");
    println!("cargo::rerun-if-env-changed=WAYLAND_DISPLAY");
    let display = std::env::var_os("DISPLAY").is_some_and(|d| !d.is_empty())
        || std::env::var_os("WAYLAND_DISPLAY").is_some_and(|d| !d.is_empty());
    let required = std::env::var("SAFEZONE_REQUIRE_GPU").is_ok_and(|v| v == "1");
    if gpu && (display || required) {
        println!("cargo::rustc-cfg=safezone_display");
    }
}

include!("../view/build_probe.rs");
