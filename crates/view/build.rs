//! Decides, at build time, whether this machine can run the GPU tests.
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
//! `crates/mapview/build.rs` (which adds `safezone_display`); keep in sync.

fn main() {
    println!("cargo::rustc-check-cfg=cfg(safezone_gpu)");
    if gpu_plausible() {
        println!("cargo::rustc-cfg=safezone_gpu");
    }
}

include!("build_probe.rs");
