//! Adapter and device creation.
//!
//! The device asks for the adapter's own limits (large maps need more than the
//! WebGPU defaults) and for the optional features the renderer can use:
//! `TEXTURE_FORMAT_16BIT_NORM` (exact `unorm16` textures), `TIMESTAMP_QUERY`
//! (GPU frame times) and `TIMESTAMP_QUERY_INSIDE_PASSES` (times between draws,
//! [`super::timing::DrawTimer`]). Everything else degrades: without 16-bit norm formats a
//! `unorm16` map is uploaded as `Rgba32Float` (exact), without timestamps frame
//! times come from the wall clock.

use super::GpuError;

/// A device with the facts about its adapter the renderer needs (the hosts in
/// this crate own one; an embedding application owns its own device instead).
#[derive(Clone)]
pub struct GpuContext {
    /// The instance (kept for surface creation in the window).
    pub instance: wgpu::Instance,
    /// The adapter the device came from.
    pub adapter: wgpu::Adapter,
    /// The logical device.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// Features enabled on the device (a subset of the adapter's).
    pub features: wgpu::Features,
    /// Limits of the device (the adapter's).
    pub limits: wgpu::Limits,
    /// Adapter name and backend, for reports.
    pub adapter_name: String,
    /// Whether fragment shaders may write storage buffers (needed for the hit buffer).
    pub fragment_storage: bool,
}

/// Features the renderer uses when the adapter offers them
/// (`SHADER_EARLY_DEPTH_TEST`: conservative depth for the hit's frag_depth).
pub fn wanted_features() -> wgpu::Features {
    wgpu::Features::TEXTURE_FORMAT_16BIT_NORM
        | wgpu::Features::TIMESTAMP_QUERY
        | wgpu::Features::SHADER_EARLY_DEPTH_TEST
        | wgpu::Features::TIMESTAMP_QUERY_INSIDE_PASSES
}

impl GpuContext {
    /// Creates a device on the default adapter (high performance preference).
    /// `compatible_surface` restricts the choice to adapters that can present
    /// to a window surface.
    pub fn new(
        instance: wgpu::Instance,
        compatible_surface: Option<&wgpu::Surface<'_>>,
    ) -> Result<Self, GpuError> {
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            force_fallback_adapter: false,
            compatible_surface,
            apply_limit_buckets: false,
        }))
        .map_err(|e| GpuError::NoAdapter(e.to_string()))?;
        Self::from_adapter(instance, adapter)
    }

    /// Creates a headless device (no surface).
    pub fn headless() -> Result<Self, GpuError> {
        // Vulkan/Metal/DX12 by default (the GL backend's EGL probing only adds
        // noise on headless Linux); WGPU_BACKEND overrides.
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
        desc.backends = wgpu::Backends::PRIMARY;
        let instance = wgpu::Instance::new(desc.with_env());
        Self::new(instance, None)
    }

    /// Creates the device on a chosen adapter.
    pub fn from_adapter(
        instance: wgpu::Instance,
        adapter: wgpu::Adapter,
    ) -> Result<Self, GpuError> {
        let info = adapter.get_info();
        // Storage writes from the fragment stage (the hit buffer) are checked
        // when a hit buffer is asked for, so adapters without them still preview.
        let fragment_storage = adapter
            .get_downlevel_capabilities()
            .flags
            .contains(wgpu::DownlevelFlags::FRAGMENT_WRITABLE_STORAGE);
        let features = adapter.features() & wanted_features();
        let limits = adapter.limits();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("safezone"),
            required_features: features,
            required_limits: limits.clone(),
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|e| GpuError::device("creating the device", e))?;
        let adapter_name = format!("{} ({:?}, {})", info.name, info.backend, info.driver_info)
            .replace(" ()", "")
            .replace(", )", ")");
        Ok(GpuContext {
            instance,
            adapter,
            device,
            queue,
            features,
            limits,
            adapter_name,
            fragment_storage,
        })
    }

    /// Whether timestamp queries are available.
    pub fn has_timestamps(&self) -> bool {
        self.features.contains(wgpu::Features::TIMESTAMP_QUERY)
    }

    /// Whether `Rgba16Unorm` textures are available.
    pub fn has_16bit_norm(&self) -> bool {
        self.features
            .contains(wgpu::Features::TEXTURE_FORMAT_16BIT_NORM)
    }

    /// Waits until all submitted work is done.
    pub fn wait_idle(&self) -> Result<(), GpuError> {
        super::readback::wait_idle(&self.device)
    }
}
