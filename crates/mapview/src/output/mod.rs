//! The command's outputs: files written aside and renamed into place
//! ([`atomic`]), the hit buffers as EXR ([`hits_exr`]), the preview PNG.
//! CLI concerns, not the library's (an engine writes its own files).

pub mod atomic;
pub mod hits_exr;

/// Writes `frame.rgba` as an 8-bit sRGB RGBA PNG, atomically (written aside
/// and renamed into place: an earlier file at `path` survives a failed write).
pub fn write_png<H>(frame: &view::Frame<H>, path: &std::path::Path) -> std::io::Result<()> {
    atomic::write_atomically(path, |file| {
        let mut enc = png::Encoder::new(file, frame.width, frame.height);
        enc.set_color(png::ColorType::Rgba);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc.write_header().map_err(std::io::Error::other)?;
        w.write_image_data(&frame.rgba)
            .map_err(std::io::Error::other)?;
        w.finish().map_err(std::io::Error::other)
    })
}
