// Shared by `crates/view/build.rs` and `crates/mapview/build.rs` (`include!`d):
// whether a GPU adapter is plausible on the build machine (see build.rs docs).

/// Where Linux Vulkan loaders look for driver manifests (ICDs).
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
    println!("cargo::rerun-if-changed={}/../view/build_probe.rs", env!("CARGO_MANIFEST_DIR"));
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
