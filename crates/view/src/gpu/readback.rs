//! Reading GPU results back: texture rows padded to
//! `COPY_BYTES_PER_ROW_ALIGNMENT` (256 bytes) and unpadded, buffers mapped
//! after the submitted work. Used by the offscreen host, the timer and the
//! window's screenshot.

use super::GpuError;

/// `bytes` rounded up to `COPY_BYTES_PER_ROW_ALIGNMENT` (256).
pub fn padded_bytes_per_row(bytes: u32) -> u32 {
    let a = wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
    bytes.div_ceil(a) * a
}

/// Drops the padding at the end of every row.
pub fn unpad_rows(padded: &[u8], padded_row: usize, row: usize, rows: usize) -> Vec<u8> {
    let mut out = Vec::with_capacity(row * rows);
    for r in 0..rows {
        out.extend_from_slice(&padded[r * padded_row..r * padded_row + row]);
    }
    out
}

/// Waits until all work submitted to `device` is done.
pub fn wait_idle(device: &wgpu::Device) -> Result<(), GpuError> {
    device
        .poll(wgpu::PollType::wait_indefinitely())
        .map(|_| ())
        .map_err(|e| GpuError::device("waiting for the GPU", e))
}

/// Maps `buffer` for reading after the submitted work, copies it out, unmaps.
pub fn read_buffer(device: &wgpu::Device, buffer: &wgpu::Buffer) -> Result<Vec<u8>, GpuError> {
    let (tx, rx) = std::sync::mpsc::channel();
    buffer.map_async(wgpu::MapMode::Read, .., move |r| {
        let _ = tx.send(r);
    });
    wait_idle(device)?;
    match rx.recv() {
        Ok(Ok(())) => {}
        Ok(Err(e)) => return Err(GpuError::device("mapping a readback buffer", e)),
        Err(_) => return Err(GpuError::device_msg("readback buffer was never mapped")),
    }
    let data = buffer
        .get_mapped_range(..)
        .map_err(|e| GpuError::device("reading a mapped buffer", e))?
        .to_vec();
    buffer.unmap();
    Ok(data)
}

/// A buffer a 4-bytes-per-pixel texture of `width × height` is copied into
/// (rows padded), and the copy.
pub struct TextureReadback {
    /// The mappable buffer.
    pub buffer: wgpu::Buffer,
    /// Bytes per padded row.
    pub padded_row: u32,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
}

impl TextureReadback {
    /// A readback buffer for a `width × height` texture of 4-byte texels.
    pub fn new(device: &wgpu::Device, width: u32, height: u32) -> TextureReadback {
        let padded_row = padded_bytes_per_row(width * 4);
        let buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("texture readback"),
            size: padded_row as u64 * height as u64,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        TextureReadback {
            buffer,
            padded_row,
            width,
            height,
        }
    }

    /// Records the copy of `texture` (mip 0, whole) into the buffer.
    pub fn copy(&self, encoder: &mut wgpu::CommandEncoder, texture: &wgpu::Texture) {
        encoder.copy_texture_to_buffer(
            texture.as_image_copy(),
            wgpu::TexelCopyBufferInfo {
                buffer: &self.buffer,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(self.padded_row),
                    rows_per_image: Some(self.height),
                },
            },
            wgpu::Extent3d {
                width: self.width,
                height: self.height,
                depth_or_array_layers: 1,
            },
        );
    }

    /// The texels, tightly packed (after the copy was submitted).
    pub fn read(&self, device: &wgpu::Device) -> Result<Vec<u8>, GpuError> {
        let padded = read_buffer(device, &self.buffer)?;
        Ok(unpad_rows(
            &padded,
            self.padded_row as usize,
            self.width as usize * 4,
            self.height as usize,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_pad_to_256_and_unpad() {
        assert_eq!(padded_bytes_per_row(4), 256);
        assert_eq!(padded_bytes_per_row(256), 256);
        assert_eq!(padded_bytes_per_row(257), 512);
        let padded: Vec<u8> = (0..2 * 256).map(|i| (i % 256) as u8).collect();
        let rows = unpad_rows(&padded, 256, 3, 2);
        assert_eq!(rows, [0, 1, 2, 0, 1, 2]);
    }
}
