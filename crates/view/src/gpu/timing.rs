//! Frame times: GPU timestamps between consecutive draws inside one render
//! pass where the adapter has `TIMESTAMP_QUERY_INSIDE_PASSES` ([`DrawTimer`]),
//! else timestamps around the render pass where it has `TIMESTAMP_QUERY`
//! ([`PassTimer`]), otherwise the wall clock around submit-and-wait (which
//! includes submission and synchronization overhead, hence the label).
//!
//! Why between draws: Mesa 22.x lavapipe recompiles the fragment shader with
//! its uniforms inlined every time a pipeline is bound, at the first draw
//! after the bind, and never frees the previous compilation (README "Known
//! defect"). A pass timed from its beginning includes that compilation
//! (≈ 7 ms for the relief shader on this project's machine, whatever the
//! image size) and each timed pass leaks its ≈ 1.4 MB. One pass with a
//! warm-up draw and timestamps between the following draws measures the
//! draws alone, and binds the pipeline once per timing.

use super::GpuError;

/// Where a frame time came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimingSource {
    /// GPU timestamp queries at the start and end of the render pass.
    Timestamp,
    /// GPU timestamp queries between consecutive draws of one render pass
    /// (after a warm-up draw).
    TimestampBetweenDraws,
    /// Wall clock from submit to the GPU going idle.
    WallClock,
}

impl TimingSource {
    /// How reports name it.
    pub fn label(self) -> &'static str {
        match self {
            TimingSource::Timestamp => "GPU timestamps",
            TimingSource::TimestampBetweenDraws => "GPU timestamps between draws",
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

/// Most draws one [`DrawTimer`] times: a query set holds at most
/// `wgpu::QUERY_SET_MAX_QUERIES` (4096) queries and `draws` draws need
/// `draws + 1`. Longer timings run in passes of at most this many draws
/// (issue 21 §4: `--frames` 4096 to 10000 panicked in wgpu).
pub const MAX_DRAWS_PER_TIMER: u32 = wgpu::QUERY_SET_MAX_QUERIES - 1;

/// The chunks of `frames` timed draws: passes of at most
/// [`MAX_DRAWS_PER_TIMER`] draws each (at least one draw in all).
pub fn draw_chunks(frames: usize) -> Vec<u32> {
    let mut left = frames.max(1);
    let mut out = Vec::new();
    while left > 0 {
        let n = left.min(MAX_DRAWS_PER_TIMER as usize);
        out.push(n as u32);
        left -= n;
    }
    out
}

/// Timestamps written inside one render pass, one before each timed draw and
/// one after the last ([`DrawTimer::times_ms`] gives the differences).
pub struct DrawTimer {
    /// The query set (`draws + 1` queries).
    pub query_set: wgpu::QuerySet,
    resolve: wgpu::Buffer,
    readback: wgpu::Buffer,
    draws: u32,
    period_ns: f64,
}

impl DrawTimer {
    /// A timer of up to `draws` draws (at most [`MAX_DRAWS_PER_TIMER`]:
    /// more are clamped to it), or `None` when the device has no timestamp
    /// queries inside passes.
    pub fn new(device: &wgpu::Device, queue: &wgpu::Queue, draws: u32) -> Option<DrawTimer> {
        let need = wgpu::Features::TIMESTAMP_QUERY | wgpu::Features::TIMESTAMP_QUERY_INSIDE_PASSES;
        if !device.features().contains(need) || draws == 0 {
            return None;
        }
        let draws = draws.min(MAX_DRAWS_PER_TIMER);
        let count = draws + 1;
        let query_set = device.create_query_set(&wgpu::QuerySetDescriptor {
            label: Some("draw timestamps"),
            ty: wgpu::QueryType::Timestamp,
            count,
        });
        let size = count as u64 * std::mem::size_of::<u64>() as u64;
        let resolve = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("draw timestamp resolve"),
            size,
            usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        let readback = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("draw timestamp readback"),
            size,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        Some(DrawTimer {
            query_set,
            resolve,
            readback,
            draws,
            period_ns: queue.get_timestamp_period() as f64,
        })
    }

    /// How many draws it can time.
    pub fn draws(&self) -> u32 {
        self.draws
    }

    /// Records the resolve and copy of the first `draws + 1` queries after the pass.
    pub fn resolve(&self, encoder: &mut wgpu::CommandEncoder, draws: u32) {
        let n = draws.min(self.draws) + 1;
        encoder.resolve_query_set(&self.query_set, 0..n, &self.resolve, 0);
        encoder.copy_buffer_to_buffer(
            &self.resolve,
            0,
            &self.readback,
            0,
            n as u64 * std::mem::size_of::<u64>() as u64,
        );
    }

    /// The `draws` draw times in ms (after the submission completed).
    pub fn times_ms(&self, device: &wgpu::Device, draws: u32) -> Result<Vec<f64>, GpuError> {
        let bytes = super::readback::read_buffer(device, &self.readback)?;
        let n = draws.min(self.draws) as usize + 1;
        let t: Vec<u64> = bytes
            .chunks_exact(8)
            .take(n)
            .map(|c| u64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect();
        Ok(t.windows(2)
            .map(|w| w[1].saturating_sub(w[0]) as f64 * self.period_ns / 1.0e6)
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::median;

    #[test]
    fn long_timings_are_cut_into_query_sets_of_at_most_4096() {
        use super::{draw_chunks, MAX_DRAWS_PER_TIMER};
        assert_eq!(MAX_DRAWS_PER_TIMER + 1, wgpu::QUERY_SET_MAX_QUERIES);
        assert_eq!(draw_chunks(0), vec![1]);
        assert_eq!(draw_chunks(5), vec![5]);
        assert_eq!(draw_chunks(4095), vec![4095]);
        assert_eq!(draw_chunks(4096), vec![4095, 1]);
        assert_eq!(draw_chunks(10000), vec![4095, 4095, 1810]);
        for f in [1, 4095, 4096, 8190, 8191, 10000] {
            let c = draw_chunks(f);
            assert_eq!(c.iter().map(|&n| n as usize).sum::<usize>(), f);
            assert!(c.iter().all(|&n| (1..=MAX_DRAWS_PER_TIMER).contains(&n)));
        }
    }

    #[test]
    fn median_of_odd_and_even_counts() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), Some(2.5));
        assert_eq!(median(&[]), None);
    }
}
