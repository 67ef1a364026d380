//! Decides, at build time, whether this machine can run the GPU tests (the
//! same probe as `crates/view/build.rs`: `safezone_gpu` when a Vulkan driver
//! is installed, `SAFEZONE_GPU_TESTS=0|1` overrides, `SAFEZONE_REQUIRE_GPU=1`
//! forces them on so a missing adapter fails).

fn main() {
    println!("cargo::rustc-check-cfg=cfg(safezone_gpu)");
    if gpu_plausible() {
        println!("cargo::rustc-cfg=safezone_gpu");
    }
}

include!("../view/build_probe.rs");
