//! End-to-end stiff and invalid inputs (issue 5): float EXR sources with
//! ±1e30, subnormals, negatives, NaN and ±Inf, exactly 0 and 1, flat maps,
//! δ larger than the map, through the `mapgen` CLI as a user runs it and back
//! through the viewer's loader and marchers. Expectations: invalid input is a
//! one-line error naming the file and the reason (exit 1, no panic), a valid
//! one gives finite heights in [0, 1] mapped exactly as the manifest says,
//! and the marchers and the oracle stay finite on the result.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use mapgen::{write_map, Format, MapImage, Samples};

/// The `mapgen` binary of this package, built by cargo for its tests.
fn mapgen_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_mapgen"))
}

fn exr(dir: &Path, name: &str, w: usize, h: usize, vals: Vec<f32>) -> PathBuf {
    let p = dir.join(name);
    write_map(
        &p,
        Format::Exr32,
        &MapImage {
            width: w,
            height: h,
            channels: 1,
            samples: Samples::F32(vals),
        },
    )
    .expect("write test EXR");
    p
}

fn mapgen(args: &[&str]) -> Output {
    Command::new(mapgen_bin())
        .args(args)
        .output()
        .expect("run mapgen")
}

fn build(input: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut a = vec![
        "build",
        input.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--quiet",
    ];
    a.extend_from_slice(extra);
    mapgen(&a)
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Asserts a clean failure: exit 1, one error line naming `file` and containing `why`, no panic.
fn assert_rejected(o: &Output, file: &str, why: &str) {
    let e = stderr(o);
    assert_eq!(
        o.status.code(),
        Some(1),
        "expected exit 1, got {:?}; stderr: {e}",
        o.status
    );
    assert!(!e.contains("panicked"), "mapgen panicked: {e}");
    let line = e
        .lines()
        .find(|l| l.contains(why))
        .unwrap_or_else(|| panic!("no error line containing `{why}`: {e}"));
    assert!(
        line.contains(file),
        "error line does not name {file}: {line}"
    );
}

/// Builds `vals` as a float EXR, reads the bundle back and checks the heights
/// against the manifest's value mapping: `h = (v − lo)/(hi − lo)` in f64,
/// then quantized to 16 bits (the default png16), for every texel.
fn build_and_check(
    dir: &Path,
    name: &str,
    w: usize,
    h: usize,
    vals: Vec<f32>,
    extra: &[&str],
) -> mapgen::Bundle {
    let src = exr(dir, &format!("{name}.exr"), w, h, vals.clone());
    let out = dir.join(format!("{name}_bundle"));
    let o = build(&src, &out, extra);
    assert!(o.status.success(), "{name}: mapgen failed: {}", stderr(&o));
    let b = mapgen::read_bundle(&out).expect("bundle reads back");
    let hs = b.maps.heights.clone().expect("height map");
    assert_eq!(hs.len(), w * h);
    let vm = &b.manifest.source.as_ref().unwrap().value_mapping;
    let (lo, hi) = (vm.lo, vm.hi);
    for (k, (&got, &v)) in hs.iter().zip(&vals).enumerate() {
        assert!(
            got.is_finite() && (0.0..=1.0).contains(&got),
            "{name}: texel {k} height {got}"
        );
        if v.is_finite() {
            let want = if hi > lo {
                (v as f64 - lo) / (hi - lo)
            } else {
                0.0
            };
            assert!(
                (got as f64 - want).abs() <= 0.5 / 65535.0 + 1e-7,
                "{name}: texel {k}: {got} vs {want} (v = {v})"
            );
        }
    }
    for z in [&b.maps.dilation, &b.maps.erosion].into_iter().flatten() {
        assert!(
            z.texels.iter().all(|t| t.iter().all(|c| c.is_finite())),
            "{name}: non-finite zone texel"
        );
    }
    if let Some(n) = &b.maps.normals {
        assert!(
            n.iter().all(|v| v.iter().all(|c| c.is_finite())),
            "{name}: non-finite normal"
        );
    }
    march_everything(&out, name);
    b
}

/// Loads the bundle as the viewer does and marches a fan of rays with every
/// method and the oracle: nothing may be NaN or Inf.
fn march_everything(bundle: &Path, name: &str) {
    use view::cpu::march;
    use view::{MarchParams, Method, Skips};
    let s = view::load_surface(bundle, None).expect("viewer loads the bundle");
    let tracer = view::cpu::ExactTracer::new(&s);
    for (angle, az) in [(0.0, 0.0), (45.0, 30.0), (89.9, 90.0)] {
        for t in [[0.5, 0.5], [0.0, 0.0], [0.99, 0.01]] {
            let Some(ray) = view::PrismRay::aimed(s.width, s.height, s.depth, t, angle, az) else {
                continue;
            };
            let e = tracer.trace(&ray);
            assert!(
                e.alpha.is_finite() && e.point.iter().all(|v| v.is_finite()),
                "{name}: oracle {e:?}"
            );
            for m in [Method::Linear, Method::Pom, Method::Relief, Method::Zones] {
                for k in [Skips::Count(0), Skips::Count(2), Skips::UntilNoProgress] {
                    let r = march(&s, &ray, m, &MarchParams::new(30.0, 3, k).unwrap());
                    assert!(
                        r.alpha.is_finite() && r.point.iter().all(|v| v.is_finite()),
                        "{name}: {m:?} {r:?}"
                    );
                }
            }
        }
    }
}

#[test]
fn huge_magnitudes_map_exactly() {
    let d = tempfile::tempdir().unwrap();
    let vals = vec![
        -1e30, 0.0, 1e30, 5e29, -3.4e38, 3.4e38, 1.0, -1.0, 0.0, 2e37, -2e37, 7.0,
    ];
    let b = build_and_check(d.path(), "huge", 4, 3, vals, &[]);
    let vm = &b.manifest.source.as_ref().unwrap().value_mapping;
    // Relative, not exact: serde_json's default float parser is not always
    // correctly rounded (its `float_roundtrip` feature is), so the manifest's
    // lo/hi can come back one ulp off.
    let close = |a: f64, b: f64| ((a - b) / b).abs() < 1e-15;
    assert!(
        close(vm.lo, -3.4e38f32 as f64) && close(vm.hi, 3.4e38f32 as f64),
        "{vm:?}"
    );
}

#[test]
fn subnormals_and_negatives() {
    let d = tempfile::tempdir().unwrap();
    // Only subnormal f32 values: the span is ~1e-39, still mapped onto [0, 1].
    let tiny = f32::from_bits(1);
    let vals = vec![0.0, tiny, 2.0 * tiny, 1e-39, 1.1e-38, 3.0 * tiny];
    let b = build_and_check(d.path(), "subnormal", 3, 2, vals, &[]);
    let hs = b.maps.heights.unwrap();
    assert_eq!(hs[0], 0.0);
    assert_eq!(hs.iter().cloned().fold(0.0, f32::max), 1.0);
    // All negative.
    build_and_check(
        d.path(),
        "negative",
        3,
        2,
        vec![-5.0, -1.0, -3.0, -4.5, -2.0, -1.5],
        &[],
    );
}

#[test]
fn exact_zero_and_one_survive() {
    let d = tempfile::tempdir().unwrap();
    let vals = vec![0.0, 1.0, 0.0, 1.0, 0.5, 0.25, 1.0, 0.0, 0.75];
    let b = build_and_check(
        d.path(),
        "zero_one",
        3,
        3,
        vals.clone(),
        &["--range", "0:1"],
    );
    let hs = b.maps.heights.unwrap();
    for (h, v) in hs.iter().zip(&vals) {
        if *v == 0.0 || *v == 1.0 {
            assert_eq!(h, v, "0 and 1 are exact in every encoding");
        }
    }
}

#[test]
fn flat_map_is_finite() {
    let d = tempfile::tempdir().unwrap();
    let b = build_and_check(d.path(), "flat", 5, 4, vec![42.0; 20], &[]);
    assert!(
        b.maps.heights.unwrap().iter().all(|h| *h == 0.0),
        "a flat map maps to 0 (decode's rule)"
    );
}

#[test]
fn nan_and_inf_are_rejected_or_filled() {
    let d = tempfile::tempdir().unwrap();
    for (name, bad) in [
        ("nan", f32::NAN),
        ("posinf", f32::INFINITY),
        ("neginf", f32::NEG_INFINITY),
    ] {
        let vals = vec![0.0, 0.5, bad, 1.0, 0.25, 0.75];
        let src = exr(d.path(), &format!("{name}.exr"), 3, 2, vals.clone());
        let out = d.path().join(format!("{name}_rejected"));
        let o = build(&src, &out, &[]);
        assert_rejected(&o, &format!("{name}.exr"), "non-finite");
        assert!(
            !out.exists(),
            "{name}: a failed build must not leave a bundle"
        );
        for (fill, want) in [("min", 0.0f32), ("max", 1.0), ("0.5", 0.5)] {
            let b = build_and_check(
                d.path(),
                &format!("{name}_{fill}"),
                3,
                2,
                vals.clone(),
                &["--fill-nonfinite", fill],
            );
            // png16 quantization: within half a 16-bit step of the filled value.
            let got = b.maps.heights.unwrap()[2];
            assert!(
                (got - want).abs() <= 0.5 / 65535.0,
                "{name} filled with {fill}: {got}"
            );
            let rec = b
                .manifest
                .source
                .as_ref()
                .unwrap()
                .nonfinite_fill
                .as_ref()
                .expect("the fill is recorded in the manifest");
            assert_eq!(rec.count, 1);
        }
    }
    // Nothing finite to take the fill from.
    let src = exr(d.path(), "allnan.exr", 2, 1, vec![f32::NAN, f32::INFINITY]);
    let o = build(
        &src,
        &d.path().join("allnan_bundle"),
        &["--fill-nonfinite", "min"],
    );
    assert_rejected(&o, "allnan.exr", "no finite samples");
}

#[test]
fn out_of_range_is_rejected_not_clamped() {
    let d = tempfile::tempdir().unwrap();
    let src = exr(d.path(), "range.exr", 2, 2, vec![0.0, 0.5, 1.5, 1.0]);
    let o = build(&src, &d.path().join("range_bundle"), &["--range", "0:1"]);
    assert_rejected(&o, "range.exr", "outside --range");
}

#[test]
fn delta_larger_than_the_map() {
    let d = tempfile::tempdir().unwrap();
    // 3×5 map, δ = 1: R = ceil(1·3 + 0.5) = 4 > width, ceil(5.5) = 6 > height:
    // every window covers the whole map, so the zones are the global max/min.
    let vals: Vec<f32> = (0..15).map(|k| ((k * 7) % 15) as f32).collect();
    let b = build_and_check(d.path(), "bigdelta", 3, 5, vals, &["--deltas", "1"]);
    let hs = b.maps.heights.unwrap();
    let (mx, mn) = (
        hs.iter().cloned().fold(0.0, f32::max),
        hs.iter().cloned().fold(1.0, f32::min),
    );
    let dil = b.maps.dilation.unwrap();
    assert_eq!(dil.radii, vec![[4, 6]]);
    assert!(dil.texels.iter().all(|t| t[0] == mx));
    assert!(b.maps.erosion.unwrap().texels.iter().all(|t| t[0] == mn));
    // δ beyond the whole texture size is a parameter error, named.
    let src = exr(d.path(), "toobig.exr", 3, 5, vec![0.0; 15]);
    let o = build(&src, &d.path().join("toobig_bundle"), &["--deltas", "1.5"]);
    assert_ne!(o.status.code(), Some(0), "δ = 1.5 must be refused");
    assert!(stderr(&o).contains("1.5"), "{}", stderr(&o));
}

#[test]
fn degenerate_sizes_build_and_march() {
    let d = tempfile::tempdir().unwrap();
    build_and_check(d.path(), "one", 1, 1, vec![3.0], &[]);
    build_and_check(
        d.path(),
        "row",
        9,
        1,
        (0..9).map(|k| k as f32).collect(),
        &["--border", "clamp"],
    );
    build_and_check(
        d.path(),
        "col",
        1,
        9,
        (0..9).map(|k| (k * k) as f32).collect(),
        &[],
    );
}
