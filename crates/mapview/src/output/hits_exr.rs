//! Per-pixel results as a float EXR: channels `E.s E.t E.z` (entry), `D.s D.t
//! D.z` (unit direction, prism coordinates), `alpha` (NaN for a miss), `P.s
//! P.t P.z` (hit point, NaN for a miss), `fetches` (height + zone fetches).
//! Pixels whose ray misses the prism have NaN entry and direction. All
//! channels are f32, scanline order top row first (EXR stores channels sorted
//! by name; readers find them by name).

use std::path::Path;

use view::mesh::trace::MeshHit;
use view::{Frame, HitRecord, PixelHit};

/// Channel names in the order documented above.
pub const CHANNELS: [&str; 11] = [
    "E.s", "E.t", "E.z", "D.s", "D.t", "D.z", "alpha", "P.s", "P.t", "P.z", "fetches",
];

/// Error writing the hits file.
#[derive(Debug, thiserror::Error)]
#[error("cannot write hits file {path}: {source}")]
pub struct HitsError {
    /// Output path.
    pub path: std::path::PathBuf,
    /// Underlying EXR error.
    #[source]
    pub source: exr::error::Error,
}

/// A per-pixel record written as EXR channels: the quad's [`HitRecord`]
/// ([`CHANNELS`]), a mesh's [`MeshHit`] ([`MESH_CHANNELS`]).
pub trait HitChannels: PixelHit {
    /// The channel names, in the order of [`HitChannels::values`].
    const NAMES: &'static [&'static str];
    /// This pixel's value of every channel.
    fn values(&self) -> Vec<f32>;
}

impl HitChannels for HitRecord {
    const NAMES: &'static [&'static str] = &CHANNELS;
    fn values(&self) -> Vec<f32> {
        let h = self;
        vec![
            h.entry[0],
            h.entry[1],
            h.entry[2],
            h.dir[0],
            h.dir[1],
            h.dir[2],
            h.alpha,
            h.point[0],
            h.point[1],
            h.point[2],
            h.fetches() as f32,
        ]
    }
}

impl HitChannels for MeshHit {
    const NAMES: &'static [&'static str] = &MESH_CHANNELS;
    fn values(&self) -> Vec<f32> {
        let h = self;
        let tri = if h.hit { h.triangle as f32 } else { f32::NAN };
        vec![
            h.alpha as f32,
            h.point[0] as f32,
            h.point[1] as f32,
            h.point[2] as f32,
            h.stu[0],
            h.stu[1],
            h.stu[2],
            tri,
            h.bary[0] as f32,
            h.bary[1] as f32,
            h.bary[2] as f32,
            (h.height_fetches + h.zone_fetches) as f32,
        ]
    }
}

/// The channel planes of `frame`, in [`HitChannels::NAMES`] order.
pub fn planes<H: HitChannels>(frame: &Frame<H>) -> Vec<Vec<f32>> {
    let mut out = vec![Vec::with_capacity(frame.hits.len()); H::NAMES.len()];
    for h in &frame.hits {
        for (plane, x) in out.iter_mut().zip(h.values()) {
            plane.push(x);
        }
    }
    out
}

/// Writes the per-pixel results of `frame` to `path` (atomically: an earlier
/// file there survives a failed write).
pub fn write_hits_exr<H: HitChannels>(frame: &Frame<H>, path: &Path) -> Result<(), HitsError> {
    write_channels_exr((frame.width, frame.height), H::NAMES, planes(frame), path)
}

/// Per-pixel results of a mesh frame: channels `alpha` (world ray parameter,
/// NaN for a miss), `W.x W.y W.z` (world hit point), `P.s P.t P.z` (texture-
/// space hit), `triangle` (index in the mesh, NaN for a miss; exact up to
/// 2^24), `B.0 B.1 B.2` (barycentrics in it), `fetches`.
pub const MESH_CHANNELS: [&str; 12] = [
    "alpha", "W.x", "W.y", "W.z", "P.s", "P.t", "P.z", "triangle", "B.0", "B.1", "B.2", "fetches",
];

fn write_channels_exr(
    (width, height): (u32, u32),
    names: &[&str],
    planes: Vec<Vec<f32>>,
    path: &Path,
) -> Result<(), HitsError> {
    use exr::prelude::*;
    let size = (width as usize, height as usize);
    let channels: SmallVec<[AnyChannel<FlatSamples>; 4]> = names
        .iter()
        .zip(planes)
        .map(|(name, plane)| AnyChannel::new(*name, FlatSamples::F32(plane)))
        .collect();
    let layer = Layer::new(
        size,
        LayerAttributes::named("hits"),
        Encoding::FAST_LOSSLESS,
        AnyChannels::sort(channels),
    );
    let image = Image::from_layer(layer);
    // Written aside and renamed into place (super::atomic): a failed write
    // leaves an earlier file at `path` as it was.
    super::atomic::write_atomically(path, |w| {
        image.write().to_buffered(w).map_err(|e| match e {
            exr::error::Error::Io(io) => io,
            other => std::io::Error::other(other),
        })
    })
    .map_err(|e| HitsError {
        path: path.to_path_buf(),
        source: e.into(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_named_channels_with_nan_misses() {
        let hit = HitRecord {
            in_prism: true,
            hit: true,
            entry: [0.1, 0.2, 1.0],
            dir: [0.0, 0.6, -0.8],
            alpha: 0.5,
            point: [0.1, 0.5, 0.6],
            height_fetches: 7,
            zone_fetches: 2,
            iterations: 9,
            capped: false,
            depth: 0.5,
            level: 0,
        };
        let mut miss = hit;
        miss.hit = false;
        miss.alpha = f32::NAN;
        miss.point = [f32::NAN; 3];
        let frame = Frame {
            width: 2,
            height: 1,
            hits: vec![hit, miss],
            rgba: vec![0; 8],
        };
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("hits.exr");
        write_hits_exr(&frame, &path).unwrap();
        let img = exr::prelude::read_all_flat_layers_from_file(&path).unwrap();
        let layer = &img.layer_data[0];
        let get = |name: &str| {
            let c = layer
                .channel_data
                .list
                .iter()
                .find(|c| c.name.to_string() == name)
                .unwrap();
            c.sample_data.values_as_f32().collect::<Vec<f32>>()
        };
        assert_eq!(get("alpha")[0], 0.5);
        assert!(get("alpha")[1].is_nan());
        assert_eq!(get("fetches"), vec![9.0, 9.0]);
        assert_eq!(get("D.t")[0], 0.6);
        assert_eq!(get("P.z")[0], 0.6);
        assert!(get("P.s")[1].is_nan());
        assert_eq!(layer.channel_data.list.len(), 11);
    }
}
