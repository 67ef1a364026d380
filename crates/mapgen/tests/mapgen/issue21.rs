//! Issue 21 (round 3 of the hardening, docs/hardening.md): what a bundle may
//! cost to read, and load-time checks that are the maps' definitions.

use std::fs;
use std::path::{Path, PathBuf};

use mapgen::{
    read_bundle, read_bundle_with, read_bytes_needed, read_manifest, write_bundle, BuildOptions,
    Format, Heightfield, MapKind, ReadLimits,
};
use sha2::{Digest, Sha256};

pub fn sha(b: &[u8]) -> String {
    Sha256::digest(b)
        .iter()
        .map(|x| format!("{x:02x}"))
        .collect()
}

/// A Zstandard frame of `n` zero bytes made of 128 KiB RLE blocks (4 bytes
/// each: a 2 GiB level is a 64 KiB frame), declaring `fcs` when given.
pub fn zstd_zeros(n: u64, fcs: Option<u64>) -> Vec<u8> {
    let mut v = vec![0x28, 0xB5, 0x2F, 0xFD];
    match fcs {
        None => v.extend([0x00, 0x38]), // no content size, 128 KiB window
        Some(f) => {
            v.extend([0xC0, 0x38]);
            v.extend(f.to_le_bytes());
        }
    }
    let mut left = n;
    loop {
        let size = left.min(128 << 10);
        left -= size;
        let hdr = ((size as u32) << 3) | (1 << 1) | u32::from(left == 0);
        v.extend(&hdr.to_le_bytes()[..3]);
        v.push(0);
        if left == 0 {
            break v;
        }
    }
}

/// Rewrites `b/manifest.json` through `f` (sizes and hashes are the caller's).
pub fn edit_manifest(b: &Path, f: impl FnOnce(&mut serde_json::Value)) {
    let p = b.join("manifest.json");
    let mut v: serde_json::Value = serde_json::from_slice(&fs::read(&p).unwrap()).unwrap();
    f(&mut v);
    fs::write(&p, serde_json::to_vec_pretty(&v).unwrap()).unwrap();
}

/// Puts `data` as map `i`'s file and its level 0 (KTX2: `level0` is the
/// level's stored bytes) into the manifest with their sizes and hashes.
pub fn rehash_map(b: &Path, i: usize, data: &[u8], level0: Option<&[u8]>) {
    edit_manifest(b, |m| {
        let e = &mut m["maps"][i];
        let file = e["file"].as_str().unwrap().to_string();
        fs::write(b.join(&file), data).unwrap();
        e["bytes"] = data.len().into();
        e["sha256"] = sha(data).into();
        if let Some(l) = e
            .get_mut("levels")
            .and_then(|l| l.as_array_mut())
            .and_then(|l| l.first_mut())
        {
            let d = level0.unwrap_or(data);
            l["bytes"] = d.len().into();
            l["sha256"] = sha(d).into();
        }
    });
}

/// A one-map bundle (height-normal, Zstandard KTX2, one level) claiming
/// `w × h` texels whose level is `frame`.
pub fn crafted_ktx2_bundle(dir: &Path, w: u32, h: u32, frame: &[u8]) -> PathBuf {
    let b = dir.join(format!("k{w}x{h}-{}", frame.len()));
    let hf = Heightfield::from_samples(1, 1, vec![0.5]).unwrap();
    let mut o = BuildOptions::default();
    o.maps = vec![MapKind::HeightNormal];
    o.format = Format::Ktx2;
    o.ktx2_zstd = true;
    o.mips = true;
    write_bundle(hf, &b, &o, &|_| {}).unwrap();
    let mut f = fs::read(b.join("height_normal.ktx2")).unwrap();
    let off = u64::from_le_bytes(f[80..88].try_into().unwrap()) as usize;
    f.truncate(off);
    f.extend_from_slice(frame);
    f[20..24].copy_from_slice(&w.to_le_bytes());
    f[24..28].copy_from_slice(&h.to_le_bytes());
    f[88..96].copy_from_slice(&(frame.len() as u64).to_le_bytes());
    f[96..104].copy_from_slice(&(w as u64 * h as u64 * 8).to_le_bytes());
    rehash_map(&b, 0, &f, Some(frame));
    edit_manifest(&b, |m| {
        m["width"] = w.into();
        m["height"] = h.into();
        m["maps"][0]["levels"][0]["width"] = w.into();
        m["maps"][0]["levels"][0]["height"] = h.into();
    });
    b
}

fn one_line_naming(e: &mapgen::MapgenError, file: &str, want: &str) {
    let s = e.to_string();
    assert!(!s.contains('\n'), "{s}");
    assert!(s.contains(file), "expected {file} in: {s}");
    assert!(s.contains(want), "expected `{want}` in: {s}");
}

/// 16384² RGBA16 of zeros in a 64 KiB Zstandard frame: 2 GiB of samples, 4
/// GiB as f32, refused from the manifest before the file is opened.
#[test]
fn a_zstd_bomb_ktx2_is_refused_by_the_read_budget() {
    let d = tempfile::tempdir().unwrap();
    let n = 16384u32;
    let frame = zstd_zeros(n as u64 * n as u64 * 8, None);
    assert!(frame.len() < 70_000);
    let b = crafted_ktx2_bundle(d.path(), n, n, &frame);
    let e = read_bundle(&b).unwrap_err();
    assert_eq!(e.category(), "limits", "{e}");
    one_line_naming(&e, "manifest.json", "raise `max_bytes`");
    // The same file at 64²: read (zeros are valid samples), so it is the size.
    let small = crafted_ktx2_bundle(d.path(), 64, 64, &zstd_zeros(64 * 64 * 8, None));
    read_bundle(&small).unwrap();
}

/// The budget is exactly what the estimate says: one byte less is refused.
#[test]
fn the_read_budget_is_the_estimate_of_the_manifest() {
    let d = tempfile::tempdir().unwrap();
    let (w, h) = (48, 40);
    let hs: Vec<f32> = (0..w * h)
        .map(|k| ((k * 7919) % 1000) as f32 / 999.0)
        .collect();
    for format in [Format::Png16, Format::Ktx2, Format::Exr32] {
        let b = d.path().join(format.name());
        let mut o = BuildOptions::default();
        o.maps = vec![
            MapKind::HeightNormal,
            MapKind::Dilation,
            MapKind::Erosion,
            MapKind::MaxMip,
            MapKind::Cone,
        ];
        o.format = format;
        o.mips = true;
        let hf = Heightfield::from_samples(w, h, hs.clone()).unwrap();
        write_bundle(hf, &b, &o, &|_| {}).unwrap();
        let need = read_bytes_needed(&read_manifest(&b).unwrap());
        assert!(need > (w * h * 16 * 3) as u64, "{need}");
        let mut l = ReadLimits::default();
        l.max_bytes = need;
        read_bundle_with(&b, &l).unwrap();
        l.max_bytes = need - 1;
        let e = read_bundle_with(&b, &l).unwrap_err();
        one_line_naming(&e, "manifest.json", "raise `max_bytes`");
    }
}

/// A level whose Zstandard frame declares another size than the level's.
#[test]
fn a_zstd_frame_declaring_another_size_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let good = crafted_ktx2_bundle(d.path(), 4, 4, &zstd_zeros(128, Some(128)));
    read_bundle(&good).unwrap();
    for fcs in [127, 129, 1 << 40] {
        let b = crafted_ktx2_bundle(d.path(), 4, 4, &zstd_zeros(128, Some(fcs)));
        let e = read_bundle(&b).unwrap_err();
        one_line_naming(&e, "height_normal.ktx2", &format!("declares {fcs} bytes"));
    }
}

/// Corrupt Zstandard data: one line, no Rust debug structures.
#[test]
fn zstd_errors_are_one_plain_line() {
    let d = tempfile::tempdir().unwrap();
    let (w, h) = (64, 64);
    let hs: Vec<f32> = (0..w * h)
        .map(|k| ((k * 7919) % 1000) as f32 / 999.0)
        .collect();
    let b = d.path().join("z");
    let mut o = BuildOptions::default();
    o.maps = vec![MapKind::HeightNormal];
    o.format = Format::Ktx2;
    o.ktx2_zstd = true;
    write_bundle(
        Heightfield::from_samples(w, h, hs).unwrap(),
        &b,
        &o,
        &|_| {},
    )
    .unwrap();
    let f0 = fs::read(b.join("height_normal.ktx2")).unwrap();
    let off = u64::from_le_bytes(f0[80..88].try_into().unwrap()) as usize;
    let len = u64::from_le_bytes(f0[88..96].try_into().unwrap()) as usize;
    let mut seen = 0;
    for at in (off + 6..off + len).step_by((len / 40).max(1)) {
        for x in [0xFFu8, 0x00, 0x55] {
            let mut f = f0.clone();
            f[at] = x;
            let lv = f[off..off + len].to_vec();
            rehash_map(&b, 0, &f, Some(&lv));
            let Err(e) = read_bundle(&b) else { continue };
            let s = e.to_string();
            assert!(!s.contains('\n'), "{s}");
            let tail = s.split("height_normal.ktx2:").nth(1).unwrap_or(&s);
            for bad in ["{", "}", "Error", "\""] {
                assert!(!tail.contains(bad), "debug structure in: {s}");
            }
            seen += 1;
        }
    }
    assert!(seen > 10, "{seen}");
}

use mapgen::{Border, Encoding, Samples};

pub const ALL_FORMATS: [Format; 11] = [
    Format::Png8,
    Format::Png16,
    Format::Tiff8,
    Format::Tiff16,
    Format::Tiff32,
    Format::Exr16,
    Format::Exr32,
    Format::Ktx2,
    Format::Ktx2Unorm8,
    Format::Ktx2F16,
    Format::Ktx2F32,
];

/// Decoded (hence representable) values as samples of `enc`.
fn samples(enc: Encoding, v: &[f32]) -> Samples {
    match enc {
        Encoding::Unorm8 => Samples::U8(v.iter().map(|x| (x * 255.0).round() as u8).collect()),
        Encoding::Unorm16 => Samples::U16(v.iter().map(|x| (x * 65535.0).round() as u16).collect()),
        Encoding::F16 => Samples::F16(v.iter().map(|&x| half::f16::from_f32(x)).collect()),
        Encoding::F32 => Samples::F32(v.to_vec()),
    }
}

/// One level of a map: `(width, height, channels, interleaved decoded values)`.
type Level = (usize, usize, usize, Vec<f32>);

/// Rewrites map `kind` of bundle `b` from decoded values, every level, in the
/// map's own format, and puts the new sizes and hashes in the manifest.
fn rewrite_map(b: &Path, kind: MapKind, levels: &[Level]) {
    let m = read_manifest(b).unwrap();
    let i = m.maps.iter().position(|e| e.kind == kind).unwrap();
    let e = &m.maps[i];
    let ss: Vec<Samples> = levels.iter().map(|l| samples(e.encoding, &l.3)).collect();
    if e.format.is_ktx2() {
        let refs: Vec<mapgen::ktx2::LevelRef<'_>> = levels
            .iter()
            .zip(&ss)
            .map(|(l, s)| mapgen::ktx2::LevelRef {
                width: l.0,
                height: l.1,
                channels: l.2,
                samples: s,
            })
            .collect();
        let zstd = fs::read(b.join(&e.file)).unwrap()[44..48] == [2, 0, 0, 0];
        let (bytes, spans) = mapgen::ktx2::encode_ktx2(&refs, zstd);
        fs::write(b.join(&e.file), &bytes).unwrap();
        edit_manifest(b, |v| {
            let me = &mut v["maps"][i];
            me["bytes"] = bytes.len().into();
            me["sha256"] = sha(&bytes).into();
            for (k, s) in spans.iter().enumerate() {
                let d = &bytes[s.offset as usize..(s.offset + s.length) as usize];
                me["levels"][k]["bytes"] = d.len().into();
                me["levels"][k]["sha256"] = sha(d).into();
            }
        });
    } else {
        for (k, (l, s)) in levels.iter().zip(ss).enumerate() {
            let file = e.levels.get(k).map_or(e.file.clone(), |l| l.file.clone());
            let p = b.join(&file);
            let img = mapgen::MapImage {
                width: l.0,
                height: l.1,
                channels: l.2,
                samples: s,
            };
            fs::remove_file(&p).unwrap();
            mapgen::write_map(&p, e.format, &img).unwrap();
            let d = fs::read(&p).unwrap();
            edit_manifest(b, |v| {
                let me = &mut v["maps"][i];
                if k == 0 {
                    me["bytes"] = d.len().into();
                    me["sha256"] = sha(&d).into();
                }
                if let Some(l) = me
                    .get_mut("levels")
                    .and_then(|l| l.as_array_mut())
                    .and_then(|l| l.get_mut(k))
                {
                    l["bytes"] = d.len().into();
                    l["sha256"] = sha(&d).into();
                }
            });
        }
    }
}

fn field(w: usize, h: usize, seed: usize) -> Vec<f32> {
    (0..w * h)
        .map(|k| {
            let (i, j) = ((k % w) as f32, (k / w) as f32);
            let v = 0.5
                + 0.3 * (i * 0.31 + seed as f32).sin() * (j * 0.23).cos()
                + 0.1 * (((k * 7919 + seed * 31) % 101) as f32 / 100.0);
            v.clamp(0.0, 1.0)
        })
        .collect()
}

fn built(
    dir: &Path,
    name: &str,
    format: Format,
    maps: &[MapKind],
    hs: Vec<f32>,
    (w, h): (usize, usize),
    border: Border,
) -> PathBuf {
    let b = dir.join(name);
    let mut o = BuildOptions::default();
    o.maps = maps.to_vec();
    o.format = format;
    o.mips = true;
    o.border = border;
    o.deltas = vec![1.0 / 16.0, 1.0 / 8.0];
    write_bundle(
        Heightfield::from_samples(w, h, hs).unwrap(),
        &b,
        &o,
        &|_| {},
    )
    .unwrap();
    b
}

fn zone_levels(bd: &mapgen::Bundle, kind: MapKind) -> Vec<Level> {
    let z = |m: &mapgen::ZoneMap| -> Level {
        let c = m.channels();
        let v = m.texels.iter().flat_map(|t| t[..c].to_vec()).collect();
        (m.width, m.height, c, v)
    };
    let pick = |d: &Option<mapgen::ZoneMap>, e: &Option<mapgen::ZoneMap>| {
        if kind == MapKind::Dilation {
            d.clone()
        } else {
            e.clone()
        }
        .unwrap()
    };
    std::iter::once(z(&pick(&bd.maps.dilation, &bd.maps.erosion)))
        .chain(
            bd.maps
                .mips
                .iter()
                .map(|m| z(&pick(&m.dilation, &m.erosion))),
        )
        .collect()
}

/// Dilation lowered to the height (erosion raised to it) at every texel of
/// one level, manifest rehashed: every texel still ≥ (≤) its own height, so
/// the texel-by-texel check passed; the window check refuses it, naming the
/// file and a texel. The honest bundle passes, in every format and border.
#[test]
fn zone_maps_flattened_to_the_height_are_refused_in_every_format() {
    let d = tempfile::tempdir().unwrap();
    let (w, h) = (40, 32);
    let maps = [MapKind::HeightNormal, MapKind::Dilation, MapKind::Erosion];
    for (n, format) in ALL_FORMATS.into_iter().enumerate() {
        let border = if n % 2 == 0 {
            Border::Wrap
        } else {
            Border::Clamp
        };
        for (kind, level) in [
            (MapKind::Dilation, 0),
            (MapKind::Erosion, 0),
            (MapKind::Dilation, 2),
        ] {
            let name = format!("{}-{}-{level}", format.name(), kind.name());
            let b = built(
                d.path(),
                &name,
                format,
                &maps,
                field(w, h, n),
                (w, h),
                border,
            );
            let bd = read_bundle(&b).unwrap_or_else(|e| panic!("{name}: honest bundle: {e}"));
            let mut levels = zone_levels(&bd, kind);
            let hs = if level == 0 {
                bd.maps.heights.clone().unwrap()
            } else {
                bd.maps.mips[level - 1].heights.clone().unwrap()
            };
            let c = levels[level].2;
            levels[level].3 = hs.iter().flat_map(|&x| vec![x; c]).collect();
            rewrite_map(&b, kind, &levels);
            let e = read_bundle(&b).unwrap_err();
            let s = e.to_string();
            assert!(!s.contains('\n'), "{s}");
            let file = if level == 0 || format.is_ktx2() {
                format!("{}.{}", kind.file_stem(), format.extension())
            } else {
                format!("{}.mip{level}.{}", kind.file_stem(), format.extension())
            };
            assert!(s.contains(&file), "{name}: expected {file} in: {s}");
            assert!(s.contains("texel ("), "{name}: {s}");
            assert!(
                s.contains(&format!("not the {}", kind.name())),
                "{name}: {s}"
            );
        }
    }
}

/// Heights 0 on a 128² plateau but a 1.0 spike: the plateau's cones are
/// bounded by the spike far away; locally the slope is 0, so the slope
/// bound (`cone_violates_slope`) cannot see a widened cone there.
fn plateau_and_spike() -> (usize, usize, Vec<f32>) {
    let (w, h) = (128, 128);
    let mut hs = vec![0.0f32; w * h];
    for j in 60..68 {
        for i in 60..68 {
            hs[j * w + i] = 1.0;
        }
    }
    (w, h, hs)
}

fn cone_level(bd: &mapgen::Bundle) -> Vec<Level> {
    let c = bd.maps.cone.as_ref().unwrap();
    vec![(c.width, c.height, 1, c.roots.clone())]
}

/// Cones widened to √c = 1 on the plateau (1024 texels, 6% of the map),
/// rehashed: the deterministic sample of 4096 texels finds them (each
/// sampled texel hits with p = 1/16: a miss has probability
/// (15/16)^4096 ≈ 1e-115); one widened texel is found by the full check
/// (`ReadLimits::full`, `mapgen info --full`). Every format.
#[test]
fn widened_cones_where_the_slope_is_flat_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let (w, h, hs) = plateau_and_spike();
    let maps = [MapKind::HeightNormal, MapKind::Cone];
    for format in ALL_FORMATS {
        let name = format!("cone-{}", format.name());
        let b = built(
            d.path(),
            &name,
            format,
            &maps,
            hs.clone(),
            (w, h),
            Border::Clamp,
        );
        let bd = read_bundle(&b).unwrap();
        let mut full = ReadLimits::default();
        full.full = true;
        read_bundle_with(&b, &full).unwrap();
        let base = cone_level(&bd);
        let mut lv = base.clone();
        for j in 0..32 {
            for i in 0..32 {
                lv[0].3[j * w + i] = 1.0;
            }
        }
        assert!(
            base[0].3[0] < 0.9,
            "{name}: the spike narrows the far cones"
        );
        assert!(mapgen::cone_violates_slope(
            bd.maps.heights.as_ref().unwrap(),
            w,
            h,
            Border::Clamp,
            &mapgen::ConeMap {
                width: w,
                height: h,
                roots: lv[0].3.clone()
            }
        )
        .is_none());
        rewrite_map(&b, MapKind::Cone, &lv);
        let e = read_bundle(&b).unwrap_err().to_string();
        assert!(
            e.contains(&format!("cone.{}", format.extension())) && e.contains("texel ("),
            "{e}"
        );
        assert!(e.contains("not a cone map of these heights"), "{e}");
        // One texel: the full check.
        let mut one = base.clone();
        one[0].3[5 * w + 7] = 1.0;
        rewrite_map(&b, MapKind::Cone, &one);
        let e = read_bundle_with(&b, &full).unwrap_err().to_string();
        assert!(e.contains("texel (7, 5)"), "{e}");
    }
}

/// A maximum-pyramid texel raised (a level from another image) passes the
/// "not below" check; the pyramid must be exactly the heights' pyramid.
#[test]
fn a_maxmip_level_from_another_image_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let (w, h) = (40, 32);
    let maps = [MapKind::HeightNormal, MapKind::MaxMip];
    for format in [Format::Png16, Format::Exr32, Format::Ktx2F16] {
        let b = built(
            d.path(),
            &format!("mm-{}", format.name()),
            format,
            &maps,
            field(w, h, 3),
            (w, h),
            Border::Wrap,
        );
        let bd = read_bundle(&b).unwrap();
        let mut atlas = bd.maps.maxmip.as_ref().unwrap().to_atlas();
        // Level 1 starts at row h: raise its first texel to 1.
        atlas[h * w] = 1.0;
        rewrite_map(
            &b,
            MapKind::MaxMip,
            &[(w, mapgen::atlas_rows(w, h), 1, atlas)],
        );
        let e = read_bundle(&b).unwrap_err().to_string();
        assert!(
            e.contains("level 1 texel (0, 0)") && e.contains("not the maximum pyramid"),
            "{e}"
        );
    }
}

/// Mip levels 1… of every map taken from another image (each level
/// self-consistent: its zones are that image's level's zones), rehashed:
/// refused because level 1's heights are not the mean of level 0's.
#[test]
fn mip_levels_from_another_image_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let (w, h) = (40, 32);
    let maps = [MapKind::HeightNormal, MapKind::Dilation, MapKind::Erosion];
    for format in [
        Format::Png16,
        Format::Tiff8,
        Format::Exr16,
        Format::Ktx2,
        Format::Ktx2F32,
    ] {
        let a = built(
            d.path(),
            &format!("a-{}", format.name()),
            format,
            &maps,
            field(w, h, 1),
            (w, h),
            Border::Wrap,
        );
        let b = built(
            d.path(),
            &format!("b-{}", format.name()),
            format,
            &maps,
            field(w, h, 2),
            (w, h),
            Border::Wrap,
        );
        read_bundle(&a).unwrap();
        let ma = read_manifest(&a).unwrap();
        let mb = read_manifest(&b).unwrap();
        for (i, (ea, eb)) in ma.maps.iter().zip(&mb.maps).enumerate() {
            if format.is_ktx2() {
                // Same sizes, uncompressed: the same layout; copy levels ≥ 1.
                let mut fa = fs::read(a.join(&ea.file)).unwrap();
                let fb = fs::read(b.join(&eb.file)).unwrap();
                let n = ea.levels.len();
                let mut lv = Vec::new();
                for k in 0..n {
                    let at = 80 + 24 * k;
                    let off = u64::from_le_bytes(fa[at..at + 8].try_into().unwrap()) as usize;
                    let len = u64::from_le_bytes(fa[at + 8..at + 16].try_into().unwrap()) as usize;
                    if k > 0 {
                        fa[off..off + len].copy_from_slice(&fb[off..off + len]);
                    }
                    lv.push(fa[off..off + len].to_vec());
                }
                fs::write(a.join(&ea.file), &fa).unwrap();
                edit_manifest(&a, |v| {
                    v["maps"][i]["bytes"] = fa.len().into();
                    v["maps"][i]["sha256"] = sha(&fa).into();
                    for (k, l) in lv.iter().enumerate() {
                        v["maps"][i]["levels"][k]["sha256"] = sha(l).into();
                    }
                });
            } else {
                for k in 1..ea.levels.len() {
                    fs::copy(b.join(&eb.levels[k].file), a.join(&ea.levels[k].file)).unwrap();
                }
                let lb = mb.maps[i].levels.clone();
                edit_manifest(&a, |v| {
                    for (k, l) in lb.iter().enumerate().skip(1) {
                        v["maps"][i]["levels"][k]["bytes"] = l.bytes.into();
                        v["maps"][i]["levels"][k]["sha256"] = l.sha256.clone().into();
                    }
                });
            }
        }
        let e = read_bundle(&a).unwrap_err().to_string();
        assert!(
            e.contains("height_normal") && e.contains("not the mip level of the level above"),
            "{}: {e}",
            format.name()
        );
    }
}

/// KTX2 level byte ranges must follow the spec's order without overlap: a
/// constant map's levels hold the same bytes, so level 1 pointed into level
/// 0's data decodes to valid samples; refused by its range.
#[test]
fn overlapping_ktx2_level_ranges_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let (w, h) = (32, 32);
    let maps = [MapKind::HeightNormal, MapKind::Dilation];
    let b = built(
        d.path(),
        "ov",
        Format::Ktx2,
        &maps,
        vec![0.5; w * h],
        (w, h),
        Border::Wrap,
    );
    read_bundle(&b).unwrap();
    let m = read_manifest(&b).unwrap();
    for (i, e) in m.maps.iter().enumerate() {
        let mut f = fs::read(b.join(&e.file)).unwrap();
        let off0 = u64::from_le_bytes(f[80..88].try_into().unwrap());
        f[104..112].copy_from_slice(&off0.to_le_bytes()); // level 1 at level 0's offset
        let len1 = u64::from_le_bytes(f[112..120].try_into().unwrap()) as usize;
        let l1 = f[off0 as usize..off0 as usize + len1].to_vec();
        fs::write(b.join(&e.file), &f).unwrap();
        edit_manifest(&b, |v| {
            v["maps"][i]["bytes"] = f.len().into();
            v["maps"][i]["sha256"] = sha(&f).into();
            v["maps"][i]["levels"][1]["sha256"] = sha(&l1).into();
        });
    }
    let e = read_bundle(&b).unwrap_err().to_string();
    assert!(e.contains(".ktx2") && e.contains("overlaps"), "{e}");
}

/// A bundle read from named byte buffers equals the path read (every map,
/// every level, the manifest), in every format; the same checks refuse the
/// same edits, naming `label/FILE`.
#[test]
fn a_bundle_read_from_memory_equals_the_path_read() {
    let d = tempfile::tempdir().unwrap();
    let (w, h) = (40, 32);
    let maps = [
        MapKind::HeightNormal,
        MapKind::Dilation,
        MapKind::Erosion,
        MapKind::MaxMip,
        MapKind::Cone,
    ];
    for format in ALL_FORMATS {
        let b = built(
            d.path(),
            &format!("mem-{}", format.name()),
            format,
            &maps,
            field(w, h, 5),
            (w, h),
            Border::Wrap,
        );
        let mut src = mapgen::MemorySource {
            label: b.clone(),
            ..Default::default()
        };
        for e in fs::read_dir(&b).unwrap() {
            let e = e.unwrap();
            src.files.insert(
                e.file_name().into_string().unwrap(),
                fs::read(e.path()).unwrap(),
            );
        }
        let from_disk = read_bundle(&b).unwrap();
        let from_mem = mapgen::read_bundle_from(&src, &ReadLimits::default()).unwrap();
        assert!(from_mem == from_disk, "{}", format.name());
        // A file changed in memory is refused as on disk.
        let name = read_manifest(&b).unwrap().maps[1].file.clone();
        let f = src.files.get_mut(&name).unwrap();
        let n = f.len();
        f[n / 2] ^= 1;
        let e = mapgen::read_bundle_from(&src, &ReadLimits::default())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(&b.join(&name).display().to_string()) && e.contains("SHA-256"),
            "{e}"
        );
        src.files.remove(&name);
        let e = mapgen::read_bundle_from(&src, &ReadLimits::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains(&name) && !e.contains('\n'), "{e}");
    }
}
