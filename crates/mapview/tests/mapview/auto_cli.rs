//! `--method auto` (the default): the method is picked from the bundle's
//! maps when it is loaded (`view::MethodSpec::auto`) — combined where the
//! pyramid is, else zones, maxmip, cone, relief — and renders exactly what
//! naming that method renders. The summary line names the pick.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use mapgen::MapKind;

fn bundle(dir: &Path, name: &str, maps: &[MapKind]) -> PathBuf {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../testdata/brick.png");
    let out = dir.join(name);
    let mut opts = mapgen::BuildOptions::default();
    opts.maps = maps.to_vec();
    mapgen::build(&src, &out, &opts, &|_| {}).unwrap();
    out
}

fn mapview(b: &Path, png: &Path, extra: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mapview"))
        .arg(b)
        .args(["--backend", "cpu", "--size", "40x32", "--angle", "50", "-o"])
        .arg(png)
        .args(extra)
        .output()
        .unwrap()
}

/// The method the summary line names (`mapview: NAME Cpu 40x32 …`).
fn picked(out: &Output) -> String {
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let line = err
        .lines()
        .find(|l| l.contains(" prism pixels hit"))
        .unwrap_or_else(|| panic!("{err}"));
    line.split_whitespace().nth(1).unwrap().to_string()
}

#[test]
fn auto_picks_from_the_bundles_maps_and_renders_what_the_named_method_renders() {
    use MapKind::*;
    let tmp = tempfile::tempdir().unwrap();
    let cases: &[(&str, &[MapKind], &str)] = &[
        ("default", &[HeightNormal, Dilation, Erosion], "zones"),
        (
            "pyramid",
            &[HeightNormal, Dilation, Erosion, MaxMip],
            "combined",
        ),
        ("pyramid_only", &[HeightNormal, MaxMip], "combined"),
        ("cone", &[HeightNormal, Cone], "cone"),
        ("heights", &[HeightNormal], "relief"),
    ];
    for (name, maps, want) in cases {
        let b = bundle(tmp.path(), name, maps);
        let auto_png = tmp.path().join(format!("{name}-auto.png"));
        let named_png = tmp.path().join(format!("{name}-named.png"));
        // Default and explicit `auto` alike.
        assert_eq!(&picked(&mapview(&b, &auto_png, &[])), want, "{name}");
        assert_eq!(
            &picked(&mapview(&b, &auto_png, &["--method", "auto"])),
            want,
            "{name}"
        );
        assert_eq!(
            &picked(&mapview(&b, &named_png, &["--method", want])),
            want,
            "{name}"
        );
        assert_eq!(
            std::fs::read(&auto_png).unwrap(),
            std::fs::read(&named_png).unwrap(),
            "{name}: auto renders what --method {want} renders"
        );
    }
    // A mesh on the CPU takes combined too.
    let b = bundle(tmp.path(), "mesh", &[HeightNormal, Dilation, MaxMip]);
    let png = tmp.path().join("mesh.png");
    assert_eq!(
        picked(&mapview(&b, &png, &["--mesh", "sphere"])),
        "combined"
    );
}

#[test]
fn an_unknown_method_names_auto_among_the_choices() {
    let tmp = tempfile::tempdir().unwrap();
    let out = mapview(tmp.path(), &tmp.path().join("x.png"), &["--method", "nope"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("expected auto, linear"), "{err}");
}
