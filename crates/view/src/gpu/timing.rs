//! Frame times: GPU timestamps around the render pass where the adapter has
//! `TIMESTAMP_QUERY`, otherwise the wall clock around submit-and-wait (which
//! includes submission and synchronization overhead, hence the label).

use super::GpuError;

/// Where a frame time came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimingSource {
    /// GPU timestamp queries at the start and end of the render pass.
    Timestamp,
    /// Wall clock from submit to the GPU going idle.
    WallClock,
}

impl TimingSource {
    /// How reports name it.
    pub fn label(self) -> &'static str {
        match self {
            TimingSource::Timestamp => "GPU timestamps",
            TimingSource::WallClock => "wall clock around submit-and-wait",
        }
    }
}

/// The median of several frame times.
#[derive(Debug, Clone, PartialEq)]
pub struct Timing {
    /// Median frame time in milliseconds.
    pub median_ms: f64,
    /// Every frame time, in the order rendered (ms).
    pub frames_ms: Vec<f64>,
    /// How the times were taken.
    pub source: TimingSource,
    /// The adapter that rendered them.
    pub adapter_name: String,
}

impl std::fmt::Display for Timing {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "median {:.3} ms over {} frames ({}, {})",
            self.median_ms,
            self.frames_ms.len(),
            self.source.label(),
            self.adapter_name
        )
    }
}

/// Median of `v` (mean of the middle two for an even count, NaN-safe total
/// order); `None` when empty. The one median of the workspace (timings here,
/// in the window and in the report).
pub fn median(v: &[f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    let n = s.len();
    Some(if n % 2 == 1 {
        s[n / 2]
    } else {
        (s[n / 2 - 1] + s[n / 2]) / 2.0
    })
}

/// Two timestamp queries (pass begin, pass end) and their readback buffers.
pub struct PassTimer {
    /// The query set (2 queries).
    pub query_set: wgpu::QuerySet,
    resolve: wgpu::Buffer,
    readback: wgpu::Buffer,
    period_ns: f64,
}

impl PassTimer {
    /// A timer, or `None` when the device has no timestamp queries.
    pub fn new(device: &wgpu::Device, queue: &wgpu::Queue) -> Option<PassTimer> {
        if !device.features().contains(wgpu::Features::TIMESTAMP_QUERY) {
            return None;
        }
        let query_set = device.create_query_set(&wgpu::QuerySetDescriptor {
            label: Some("frame timestamps"),
            ty: wgpu::QueryType::Timestamp,
            count: 2,
        });
        let size = 2 * std::mem::size_of::<u64>() as u64;
        let resolve = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("timestamp resolve"),
            size,
            usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        let readback = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("timestamp readback"),
            size,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        Some(PassTimer {
            query_set,
            resolve,
            readback,
            period_ns: queue.get_timestamp_period() as f64,
        })
    }

    /// The pass's timestamp writes (give them to the host's render pass).
    pub fn writes(&self) -> wgpu::RenderPassTimestampWrites<'_> {
        wgpu::RenderPassTimestampWrites {
            query_set: &self.query_set,
            beginning_of_pass_write_index: Some(0),
            end_of_pass_write_index: Some(1),
        }
    }

    /// Records the resolve and copy after the pass.
    pub fn resolve(&self, encoder: &mut wgpu::CommandEncoder) {
        encoder.resolve_query_set(&self.query_set, 0..2, &self.resolve, 0);
        encoder.copy_buffer_to_buffer(&self.resolve, 0, &self.readback, 0, self.resolve.size());
    }

    /// Reads the pass time in ms (after the submission completed).
    pub fn read_ms(&self, device: &wgpu::Device) -> Result<f64, GpuError> {
        let bytes = super::readback::read_buffer(device, &self.readback)?;
        let t0 = u64::from_le_bytes(bytes[0..8].try_into().expect("8 bytes"));
        let t1 = u64::from_le_bytes(bytes[8..16].try_into().expect("8 bytes"));
        Ok(t1.saturating_sub(t0) as f64 * self.period_ns / 1.0e6)
    }
}

#[cfg(test)]
mod tests {
    use super::median;

    #[test]
    fn median_of_odd_and_even_counts() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), Some(2.5));
        assert_eq!(median(&[]), None);
    }
}
