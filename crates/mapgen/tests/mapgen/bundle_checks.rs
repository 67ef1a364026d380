//! Issue 9 §2: a bundle is checked on load (read_bundle, verify_bundle) for
//! what the file hashes cannot vouch for — the manifest's own consistency (δ,
//! radius, depth, kinds, sizes) and the zone maps' ordering against the
//! heights. Each case edits a good bundle the way the findings did.

use std::path::{Path, PathBuf};

use mapgen::{read_bundle, verify_bundle, write_bundle, BuildOptions, Heightfield};
use serde_json::Value;

fn field(w: usize, h: usize) -> Vec<f32> {
    let mut s = 0x9e37_79b9u32;
    (0..w * h)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 17;
            s ^= s << 5;
            (s >> 8) as f32 / (1u32 << 24) as f32
        })
        .collect()
}

/// A default png16 bundle (height-normal, dilation, erosion, 4 δ) of a 24×20 field.
fn good(dir: &Path) -> PathBuf {
    let out = dir.join("b");
    let hf = Heightfield::from_samples(24, 20, field(24, 20)).unwrap();
    write_bundle(hf, &out, &BuildOptions::default(), &|_| {}).unwrap();
    read_bundle(&out).expect("the unedited bundle reads");
    out
}

fn edit_manifest(b: &Path, f: impl FnOnce(&mut Value)) {
    let p = b.join("manifest.json");
    let mut v: Value = serde_json::from_slice(&std::fs::read(&p).unwrap()).unwrap();
    f(&mut v);
    std::fs::write(&p, serde_json::to_vec_pretty(&v).unwrap()).unwrap();
}

/// Both readers refuse with a bad-data error whose one line contains `want`.
fn refused(b: &Path, want: &str) -> String {
    let mut msg = String::new();
    for e in [read_bundle(b).unwrap_err(), verify_bundle(b).unwrap_err()] {
        let s = e.to_string();
        assert_eq!(e.category(), "bad-data", "{s}");
        assert!(s.contains(want), "expected `{want}` in: {s}");
        assert!(!s.contains('\n'), "{s}");
        msg = s;
    }
    msg
}

fn zone_index(v: &Value, kind: &str) -> usize {
    v["maps"]
        .as_array()
        .unwrap()
        .iter()
        .position(|m| m["kind"] == kind)
        .unwrap()
}

#[test]
fn doubled_deltas_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let b = good(d.path());
    edit_manifest(&b, |v| {
        for m in v["maps"].as_array_mut().unwrap() {
            for c in m["channels"].as_array_mut().unwrap() {
                if let Some(x) = c["delta"].as_f64() {
                    c["delta"] = (2.0 * x).into();
                }
            }
        }
    });
    let s = refused(&b, "radius");
    assert!(s.contains("manifest.json"), "{s}");
}

#[test]
fn edited_radius_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let b = good(d.path());
    edit_manifest(&b, |v| {
        let k = zone_index(v, "erosion");
        v["maps"][k]["channels"][1]["radius"] = serde_json::json!([1, 1]);
    });
    refused(&b, "radius [1, 1]");
}

#[test]
fn bad_deltas_are_refused() {
    for bad in [0.0, -0.125, 1.5] {
        let d = tempfile::tempdir().unwrap();
        let b = good(d.path());
        edit_manifest(&b, |v| {
            let k = zone_index(v, "dilation");
            v["maps"][k]["channels"][0]["delta"] = bad.into();
        });
        refused(&b, "δ");
    }
}

#[test]
fn swapped_kinds_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let b = good(d.path());
    edit_manifest(&b, |v| {
        let (i, j) = (zone_index(v, "dilation"), zone_index(v, "erosion"));
        v["maps"][i]["kind"] = "erosion".into();
        v["maps"][j]["kind"] = "dilation".into();
    });
    refused(&b, "texel (");
    // One δ: no channel nesting to break, the heights catch it.
    let out = d.path().join("one");
    let hf = Heightfield::from_samples(24, 20, field(24, 20)).unwrap();
    let mut o = BuildOptions::default();
    o.deltas = vec![0.1];
    write_bundle(hf, &out, &o, &|_| {}).unwrap();
    edit_manifest(&out, |v| {
        let (i, j) = (zone_index(v, "dilation"), zone_index(v, "erosion"));
        v["maps"][i]["kind"] = "erosion".into();
        v["maps"][j]["kind"] = "dilation".into();
    });
    let s = refused(&out, "< height");
    // The file the manifest calls the dilation is named.
    assert!(s.contains("erosion.png: texel (0, 0) channel 0 is"), "{s}");
}

#[test]
fn swapped_kinds_without_heights_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("z");
    let hf = Heightfield::from_samples(24, 20, field(24, 20)).unwrap();
    let mut o = BuildOptions::default();
    o.maps = vec![mapgen::MapKind::Dilation, mapgen::MapKind::Erosion];
    o.deltas = vec![0.1];
    write_bundle(hf, &out, &o, &|_| {}).unwrap();
    read_bundle(&out).unwrap();
    edit_manifest(&out, |v| {
        let (i, j) = (zone_index(v, "dilation"), zone_index(v, "erosion"));
        v["maps"][i]["kind"] = "erosion".into();
        v["maps"][j]["kind"] = "dilation".into();
    });
    refused(&out, "< erosion");
}

#[test]
fn permuted_channels_are_refused() {
    // δ and radius of channels 0 and 3 swapped consistently: the radii match
    // their δ, but channel 3's data is now claimed for the smallest box.
    let d = tempfile::tempdir().unwrap();
    let b = good(d.path());
    edit_manifest(&b, |v| {
        let k = zone_index(v, "dilation");
        let ch = v["maps"][k]["channels"].as_array_mut().unwrap();
        let (a, z) = (ch[0].clone(), ch[3].clone());
        for key in ["delta", "radius"] {
            ch[0][key] = z[key].clone();
            ch[3][key] = a[key].clone();
        }
    });
    refused(&b, "channel");
}

#[test]
fn absurd_depths_are_refused() {
    for depth in [0.0, -0.05, 1e-300, 1e300] {
        let d = tempfile::tempdir().unwrap();
        let b = good(d.path());
        edit_manifest(&b, |v| v["depth"] = depth.into());
        refused(&b, "depth");
    }
}

#[test]
fn duplicate_kinds_and_sizes_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let b = good(d.path());
    edit_manifest(&b, |v| {
        let k = zone_index(v, "erosion");
        let m = v["maps"][k].clone();
        v["maps"].as_array_mut().unwrap().push(m);
    });
    refused(&b, "twice");
    let d = tempfile::tempdir().unwrap();
    let b = good(d.path());
    edit_manifest(&b, |v| v["width"] = 23.into());
    refused(&b, "larger than the manifest's 23x20");
    let d = tempfile::tempdir().unwrap();
    let b = good(d.path());
    edit_manifest(&b, |v| v["source"] = serde_json::json!(null));
    read_bundle(&b).expect("no source is allowed");
}
