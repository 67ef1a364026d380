//! The shader variants and their composition, from [`crate::wgsl`] (which
//! needs no wgpu), and the GPU layer's forms of its errors.

pub use crate::wgsl::{
    compose, preprocess, shared_constants, ColorOutput, Include, Module, ParamsBuffer,
    ShaderVariant, ShadingOptions, GPU_VIEWS, KNOWN_DEFINES, MODULES, PRISM_HOST,
};

use super::GpuError;

/// `exact` asked of the GPU (the error the CLI reports).
pub fn exact_on_gpu() -> GpuError {
    crate::wgsl::exact_unsupported().into()
}

/// The `error` view asked of the GPU.
pub fn error_view_on_gpu() -> GpuError {
    crate::wgsl::error_view_unsupported().into()
}
