//! The report's mapgen section: what the bundle builder's choices cost and how
//! exact they are — filter time against δ, quantization error of 8-bit,
//! 16-bit, half and float bundles against bundle size and build time, and the
//! normal-map error of 8-bit against 16-bit heights.
//!
//! The source is a synthetic float height map (smooth relief plus fine noise,
//! written as a 32-bit EXR), so that every encoding has something to lose; it
//! goes through `mapgen::build` exactly as the CLI does, and is read back with
//! `mapgen::read_bundle` as the viewer does.

use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

use mapgen::{
    gradient, normal_from_gradient, write_map, Border, BuildOptions, DecodeOptions, Format,
    Heightfield, MapImage, NormalMethod, Samples,
};
use serde::{Deserialize, Serialize};

use super::metrics::Distribution;
use super::ReportError;

/// Filter time for one δ.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FilterRow {
    /// Box half-width δ (fraction of the map size).
    pub delta: f64,
    /// Window radius `R = ceil(δ·N + 0.5)`.
    pub radius: usize,
    /// Median wall time of the separable max+min filter, ms.
    pub ms: f64,
}

/// One output format's bundle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FormatRow {
    /// `png8`, `png16`, `exr16`, `exr32`.
    pub format: String,
    /// Bytes of all files in the bundle.
    pub bytes: u64,
    /// Wall time of `mapgen::build` (decode, normals, 2 zone maps × 3 δ, write), ms.
    pub build_ms: f64,
    /// |stored − source| height, in units of the full height range.
    pub height_err: Distribution,
    /// Angle between the bundle's normal map and the normals of the float
    /// source, degrees (height and normal quantization together).
    pub normal_err_deg: Distribution,
    /// The same for normals computed in f64 from the stored heights, i.e.
    /// the error due to height quantization alone.
    pub normal_from_heights_err_deg: Distribution,
}

/// Everything the section shows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MapgenFigures {
    /// Source size (square).
    pub size: usize,
    /// Depth used for the normals.
    pub depth: f64,
    /// Filter timings.
    pub filters: Vec<FilterRow>,
    /// Bundles per format.
    pub formats: Vec<FormatRow>,
}

/// Deterministic synthetic relief in `[0, 1]`-ish (mapgen normalizes it).
fn synthetic(n: usize) -> Vec<f32> {
    let mut v = Vec::with_capacity(n * n);
    for j in 0..n {
        for i in 0..n {
            let (x, y) = (i as f64 / n as f64, j as f64 / n as f64);
            let tau = std::f64::consts::TAU;
            let smooth = 0.3 * (tau * 3.0 * x).sin() * (tau * 2.0 * y).cos()
                + 0.2 * (tau * (5.0 * x + 7.0 * y)).sin();
            // Small high-frequency term (hash), so 8-bit steps are visible in the normals.
            let mut hsh = (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
                ^ (j as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
            hsh ^= hsh >> 31;
            hsh = hsh.wrapping_mul(0xBF58_476D_1CE4_E5B9);
            hsh ^= hsh >> 29;
            let fine = ((hsh >> 40) as f64 / (1u64 << 24) as f64 - 0.5) * 0.004;
            v.push((0.5 + smooth + fine) as f32);
        }
    }
    v
}

fn dir_bytes(dir: &Path) -> Result<u64, ReportError> {
    let mut total = 0;
    for e in std::fs::read_dir(dir).map_err(|e| ReportError::io(dir, e))? {
        let e = e.map_err(|e| ReportError::io(dir, e))?;
        total += e
            .metadata()
            .map_err(|err| ReportError::io(&e.path(), err))?
            .len();
    }
    Ok(total)
}

fn angle_deg(a: [f32; 3], b: [f32; 3]) -> f64 {
    let la = (a.iter().map(|v| (*v as f64).powi(2)).sum::<f64>()).sqrt();
    let lb = (b.iter().map(|v| (*v as f64).powi(2)).sum::<f64>()).sqrt();
    let dot: f64 = a
        .iter()
        .zip(&b)
        .map(|(x, y)| *x as f64 * *y as f64)
        .sum::<f64>()
        / (la * lb);
    dot.clamp(-1.0, 1.0).acos().to_degrees()
}

fn normals_f64(h: &[f32], n: usize, depth: f64) -> Vec<[f32; 3]> {
    (0..n * n)
        .map(|k| {
            let (gx, gy) = gradient(
                h,
                n,
                n,
                Border::Wrap,
                depth,
                NormalMethod::Central,
                k % n,
                k / n,
            );
            normal_from_gradient(gx, gy)
        })
        .collect()
}

/// Runs the section on an `n × n` synthetic source, working in `work_dir`.
pub fn run(n: usize, work_dir: &Path) -> Result<MapgenFigures, ReportError> {
    std::fs::create_dir_all(work_dir).map_err(|e| ReportError::io(work_dir, e))?;
    let src = work_dir.join("synthetic_f32.exr");
    let heights = synthetic(n);
    write_map(
        &src,
        Format::Exr32,
        &MapImage {
            width: n,
            height: n,
            channels: 1,
            samples: Samples::F32(heights),
        },
    )?;
    // The float reference: the source as mapgen normalizes it, before quantization.
    let reference = Heightfield::from_file(&src, &DecodeOptions::default())?.into_heights();
    let depth = 0.05;
    let ref_normals = normals_f64(&reference, n, depth);

    let mut filters = Vec::new();
    for delta in [1.0 / 512.0, 1.0 / 128.0, 1.0 / 32.0, 1.0 / 8.0, 0.5] {
        let r = mapgen::radius(delta, n);
        let mut times = Vec::new();
        for _ in 0..3 {
            let t = Instant::now();
            let out = mapgen::max_min_2d(&reference, n, n, r, r, Border::Wrap);
            times.push(t.elapsed().as_secs_f64() * 1e3);
            drop(out);
        }
        filters.push(FilterRow {
            delta,
            radius: r,
            ms: super::metrics::median(&times).unwrap_or(0.0),
        });
    }

    let mut formats = Vec::new();
    for format in [Format::Png8, Format::Png16, Format::Exr16, Format::Exr32] {
        let out = work_dir.join(format!("bundle_{}", format.name()));
        if out.exists() {
            std::fs::remove_dir_all(&out).map_err(|e| ReportError::io(&out, e))?;
        }
        let mut opts = BuildOptions::default();
        opts.format = format;
        opts.depth = depth;
        opts.validate()?;
        let t = Instant::now();
        mapgen::build(&src, &out, &opts, &|_| {})?;
        let build_ms = t.elapsed().as_secs_f64() * 1e3;
        let bytes = dir_bytes(&out)?;
        let b = mapgen::read_bundle(&out)?;
        let stored = b
            .maps
            .heights
            .ok_or_else(|| ReportError::Bundle(format!("{}: no height map", out.display())))?;
        let normals = b
            .maps
            .normals
            .ok_or_else(|| ReportError::Bundle(format!("{}: no normal map", out.display())))?;
        let herr: Vec<f64> = stored
            .iter()
            .zip(&reference)
            .map(|(a, b)| (*a as f64 - *b as f64).abs())
            .collect();
        let nerr: Vec<f64> = normals
            .iter()
            .zip(&ref_normals)
            .map(|(a, b)| angle_deg(*a, *b))
            .collect();
        let from_h = normals_f64(&stored, n, depth);
        let nherr: Vec<f64> = from_h
            .iter()
            .zip(&ref_normals)
            .map(|(a, b)| angle_deg(*a, *b))
            .collect();
        formats.push(FormatRow {
            format: format.name().to_string(),
            bytes,
            build_ms,
            height_err: Distribution::of(&herr),
            normal_err_deg: Distribution::of(&nerr),
            normal_from_heights_err_deg: Distribution::of(&nherr),
        });
        std::fs::remove_dir_all(&out).map_err(|e| ReportError::io(&out, e))?;
    }
    let _ = std::fs::remove_file(&src);
    Ok(MapgenFigures {
        size: n,
        depth,
        filters,
        formats,
    })
}

/// The section as markdown.
pub fn markdown(m: &MapgenFigures) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Source: a synthetic {n}×{n} float height map (smooth relief plus a ±0.002 high-frequency term), 32-bit EXR, \
built with `mapgen::build` (height-normal, dilation and erosion maps, 3 default δ, depth {d}) and read back with \
`mapgen::read_bundle`. Errors are against the float source as mapgen normalizes it; normal errors are angles to the \
f64 central-difference normals of that source. Times are wall-clock on this machine and vary from run to run.\n",
        n = m.size,
        d = m.depth
    );
    let _ = writeln!(s, "| δ | R (texels) | max+min filter ms |");
    let _ = writeln!(s, "| ---: | ---: | ---: |");
    for f in &m.filters {
        let _ = writeln!(s, "| {:.5} | {} | {:.2} |", f.delta, f.radius, f.ms);
    }
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "| format | bundle bytes | build ms | height err max | height err mean | normal map err mean ° | p99 ° | from stored heights mean ° | p99 ° |"
    );
    let _ = writeln!(
        s,
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"
    );
    for f in &m.formats {
        let _ = writeln!(
            s,
            "| {} | {} | {:.0} | {:.2e} | {:.2e} | {:.4} | {:.4} | {:.4} | {:.4} |",
            f.format,
            f.bytes,
            f.build_ms,
            f.height_err.max,
            f.height_err.mean,
            f.normal_err_deg.mean,
            f.normal_err_deg.p99,
            f.normal_from_heights_err_deg.mean,
            f.normal_from_heights_err_deg.p99
        );
    }
    let p8 = m.formats.iter().find(|f| f.format == "png8");
    let p16 = m.formats.iter().find(|f| f.format == "png16");
    if let (Some(a), Some(b)) = (p8, p16) {
        let _ = writeln!(
            s,
            "\nNormal-map error of 8-bit against 16-bit heights: {:.3}° vs {:.3}° mean ({:.3}° vs {:.3}° at the 99th percentile) \
for the stored normal maps; from the stored heights alone {:.3}° vs {:.3}°.",
            a.normal_err_deg.mean,
            b.normal_err_deg.mean,
            a.normal_err_deg.p99,
            b.normal_err_deg.p99,
            a.normal_from_heights_err_deg.mean,
            b.normal_from_heights_err_deg.mean
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_section_orders_the_encodings_by_precision() {
        let dir = tempfile::tempdir().unwrap();
        let m = run(64, dir.path()).unwrap();
        assert_eq!(m.formats.len(), 4);
        let by = |n: &str| m.formats.iter().find(|f| f.format == n).unwrap().clone();
        let (p8, p16, h, f) = (by("png8"), by("png16"), by("exr16"), by("exr32"));
        // Round to nearest: at most half a step of each encoding.
        assert!(
            p8.height_err.max <= 0.5 / 255.0 + 1e-7,
            "{:?}",
            p8.height_err
        );
        assert!(
            p16.height_err.max <= 0.5 / 65535.0 + 1e-7,
            "{:?}",
            p16.height_err
        );
        assert!(h.height_err.max <= 1.0 / 2048.0, "{:?}", h.height_err);
        assert_eq!(f.height_err.max, 0.0);
        assert!(p8.normal_from_heights_err_deg.mean > p16.normal_from_heights_err_deg.mean);
        assert!(p8.bytes < f.bytes);
        assert!(markdown(&m).contains("| png8 |"));
    }
}
