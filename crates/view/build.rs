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

const ICD_DIRS: [&str; 4] = [
    "/usr/share/vulkan/icd.d",
    "/usr/local/share/vulkan/icd.d",
    "/etc/vulkan/icd.d",
    "/usr/lib/x86_64-linux-gnu/vulkan/icd.d",
];

fn gpu_plausible() -> bool {
    for v in [
        "SAFEZONE_REQUIRE_GPU",
        "SAFEZONE_GPU_TESTS",
        "VK_ICD_FILENAMES",
        "VK_DRIVER_FILES",
    ] {
        println!("cargo::rerun-if-env-changed={v}");
    }
    println!("cargo::rerun-if-changed=build.rs");
    let flag = |v: &str| std::env::var(v).ok();
    if flag("SAFEZONE_REQUIRE_GPU").as_deref() == Some("1") {
        return true;
    }
    match flag("SAFEZONE_GPU_TESTS").as_deref() {
        Some("1") => return true,
        Some("0") => return false,
        _ => {}
    }
    let os = std::env::var("CARGO_CFG_TARGET_OS").unwrap_or_default();
    if os != "linux" {
        return true;
    }
    for v in ["VK_ICD_FILENAMES", "VK_DRIVER_FILES"] {
        if let Some(list) = flag(v) {
            if std::env::split_paths(&list).any(|p| p.is_file()) {
                return true;
            }
        }
    }
    let mut found = false;
    for d in ICD_DIRS {
        let p = std::path::Path::new(d);
        if p.is_dir() {
            println!("cargo::rerun-if-changed={d}");
            found |= std::fs::read_dir(p).is_ok_and(|mut it| {
                it.any(|e| e.is_ok_and(|e| e.path().extension().is_some_and(|x| x == "json")))
            });
        }
    }
    found
}
