//! The wgpu layer: rasterizes the bounding prism and ray-marches every
//! fragment with the WGSL twins (`shaders/`) of the CPU reference marchers.
//!
//! * [`renderer`]: [`Renderer`], the embeddable layer — made from the host's
//!   device, queue and target formats; `prepare` writes one draw's parameters
//!   into a uniform slot, `draw` records it into the host's render pass.
//! * [`offscreen`]: [`Offscreen`], a host owning a device, targets and the hit
//!   buffer: offscreen frames of a quad or a mesh renderer, read back, and
//!   frame timing.
//! * [`mesh`]: mesh draws of the [`Renderer`] (shell and box draws, the
//!   mesh's storage buffers).
//! * [`readback`]: padded texture rows and buffer mapping.
//! * [`timing`]: median frame times (timestamp queries or wall clock).
//! * [`device`]: adapter and device for the hosts here (the adapter's limits,
//!   optional features).
//! * [`textures`]: texture formats from the bundle's encodings and the features.
//! * [`shader`]: the variants and WGSL composition of [`crate::wgsl`] (the
//!   library as naga_oil modules), re-exported, and their GPU errors.
//! * [`bindings`]: the layout entries of the binding table of group 0
//!   ([`crate::wgsl::bindings`]: numbers, WGSL declarations).
//! * [`pipeline`]: bind group layouts and pipelines per variant.
//! * [`uniforms`]: `#[repr(C)]` twins of the WGSL structs and their
//!   construction from a [`crate::render::RenderConfig`].
//!
//! Module graph (no cycles): `offscreen → renderer, readback, timing`;
//! `timing → readback`; `renderer → pipeline → shader`, `renderer → textures,
//! uniforms`.

pub mod bindings;
pub mod device;
pub mod mesh;
pub mod offscreen;
pub mod pipeline;
pub mod readback;
pub mod renderer;
pub mod shader;
pub mod textures;
pub mod timing;
pub mod uniforms;

pub use device::GpuContext;
pub use offscreen::{FromHitBuffer, GpuFrame, HitBuffer, Offscreen};
pub use renderer::{GpuMaps, Renderer, Targets};
pub use shader::{ColorOutput, ParamsBuffer, ShaderVariant, ShadingOptions};
pub use textures::{Encoding, MapEncodings};
pub use timing::{Timing, TimingSource};

/// A wgpu error carried as the [`std::error::Error::source`] of a
/// [`GpuError`].
pub type WgpuSource = std::sync::Arc<dyn std::error::Error + Send + Sync + 'static>;

/// Why the GPU renderer cannot do what was asked, split by who is at fault.
/// wgpu's own errors are the source (`std::error::Error::source`), not part
/// of the message.
#[derive(Debug, Clone, thiserror::Error)]
#[non_exhaustive]
pub enum GpuError {
    /// Environment: no adapter (no Vulkan/Metal/DX12/GL driver, or none usable).
    #[error("no GPU adapter: {0}")]
    NoAdapter(String),
    /// Environment: the adapter lacks a capability the renderer needs.
    #[error("GPU adapter {adapter} does not support {what}")]
    Unsupported {
        /// Adapter name.
        adapter: String,
        /// The missing capability.
        what: String,
    },
    /// Environment: device creation, submission, readback, an allocation
    /// or a lost device.
    #[error("GPU device error: {what}")]
    Device {
        /// What failed.
        what: String,
        /// wgpu's error, where it gave one.
        #[source]
        source: Option<WgpuSource>,
    },
    /// Bad data or parameters: the method or view needs a map the bundle lacks.
    #[error("{needed_by} needs the {map} map, which the bundle does not have")]
    MissingMap {
        /// The map (`dilation`, `erosion`, `height-normal`).
        map: &'static str,
        /// What needs it (method or view).
        needed_by: String,
    },
    /// Limits: a texture or the image exceeds the adapter's limits.
    #[error("{what} is {width}×{height}, larger than this adapter's maximum of {max} ({adapter})")]
    TooLarge {
        /// The map or target.
        what: String,
        /// Width in texels or pixels.
        width: u64,
        /// Height in texels or pixels.
        height: u64,
        /// The adapter's limit.
        max: u64,
        /// Adapter name.
        adapter: String,
    },
    /// Limits: a buffer (the hit buffer) exceeds the adapter's largest
    /// storage buffer binding.
    #[error("{what} needs {bytes} bytes, more than this adapter's largest storage buffer of {max} bytes ({adapter})")]
    BufferTooLarge {
        /// The buffer and what it is for.
        what: String,
        /// Its size in bytes.
        bytes: u64,
        /// The adapter's limit in bytes.
        max: u64,
        /// Adapter name.
        adapter: String,
    },
    /// Bad data: map values not representable in the declared encoding.
    #[error("{map} map: {reason}")]
    Encoding {
        /// The map.
        map: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// Bad parameters (image size, sample rate, …).
    #[error("bad render parameters: {0}")]
    Params(String),
    /// Internal: a shader failed to compose or compile (a bug).
    #[error("shader error: {0}")]
    Shader(String),
}

impl From<crate::wgsl::WgslError> for GpuError {
    fn from(e: crate::wgsl::WgslError) -> GpuError {
        match e {
            crate::wgsl::WgslError::Unsupported(m) => GpuError::Params(m),
            e => GpuError::Shader(e.to_string()),
        }
    }
}

impl GpuError {
    /// A device error: `what` failed with wgpu's error `source`.
    pub fn device(
        what: impl Into<String>,
        source: impl std::error::Error + Send + Sync + 'static,
    ) -> GpuError {
        GpuError::Device {
            what: what.into(),
            source: Some(std::sync::Arc::new(source)),
        }
    }

    /// A device error without an error from wgpu.
    pub fn device_msg(what: impl Into<String>) -> GpuError {
        GpuError::Device {
            what: what.into(),
            source: None,
        }
    }

    /// Whether the error is the environment's or a limit of the adapter (no
    /// adapter, a missing capability, a device failure, a size over the
    /// adapter's limits): the CPU renderer could still draw the frame, so an
    /// `auto` backend falls back to it. Bad data, bad parameters and shader
    /// bugs are not.
    pub fn is_environment_or_limit(&self) -> bool {
        matches!(
            self,
            GpuError::NoAdapter(_)
                | GpuError::Unsupported { .. }
                | GpuError::Device { .. }
                | GpuError::TooLarge { .. }
                | GpuError::BufferTooLarge { .. }
        )
    }
}
