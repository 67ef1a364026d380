//! `mapview report` as a user runs it: a plot font that is missing or not a
//! font fails at once, naming the file (and the fix), before the sweep and
//! before anything is written.

use std::path::Path;
use std::process::{Command, Output};

fn report_with_font(font: &Path, out: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mapview"))
        // A bundle that does not exist either: the font is checked first.
        .args(["report", "no-such-bundle", "-o"])
        .arg(out)
        .args(["--quick", "--timing", "off", "-q"])
        .env("MAPVIEW_PLOT_FONT", font)
        .output()
        .expect("mapview runs")
}

#[test]
fn missing_plot_font_fails_before_the_sweep() {
    let d = tempfile::tempdir().unwrap();
    let font = d.path().join("NoSuchFont.ttf");
    let out = d.path().join("out");
    let o = report_with_font(&font, &out);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{err}");
    assert!(err.contains(&*font.to_string_lossy()), "{err}");
    assert!(
        err.contains("fonts-dejavu-core") && err.contains("MAPVIEW_PLOT_FONT"),
        "{err}"
    );
    assert!(!err.contains("no-such-bundle"), "{err}");
    assert!(!out.exists(), "wrote {} before failing", out.display());
}

#[test]
fn a_plot_font_that_is_no_font_is_an_error() {
    let d = tempfile::tempdir().unwrap();
    let font = d.path().join("not-a-font.ttf");
    std::fs::write(&font, b"plain text").unwrap();
    let out = d.path().join("out");
    let o = report_with_font(&font, &out);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{err}");
    assert!(
        err.contains(&*font.to_string_lossy()) && err.contains("not a TrueType/OpenType font"),
        "{err}"
    );
    assert!(!out.exists());
}

/// GPU timing in child processes: every record timed, by the workers the
/// chunk size implies, and the report process itself stays small (the
/// lavapipe per-bind leak lands in the workers, which exit). A memory bound,
/// not a speed assertion: 400 MB is far above the ≈ 50 MB it takes.
#[test]
#[cfg_attr(
    not(safezone_gpu),
    ignore = "no Vulkan driver found at build time (see crates/mapview/build.rs)"
)]
fn report_times_in_bounded_workers() {
    let dir = tempfile::tempdir().unwrap();
    let src = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../testdata/plateau.png"
    ));
    let b = dir.path().join("plateau");
    let mut opts = mapgen::BuildOptions::default();
    opts.validate().unwrap();
    mapgen::build(src, &b, &opts, &|_| {}).unwrap();
    let out = dir.path().join("r");
    let o = Command::new(env!("CARGO_BIN_EXE_mapview"))
        .arg("report")
        .arg(&b)
        .arg("-o")
        .arg(&out)
        .args([
            "--quick",
            "--timing",
            "gpu",
            "--depths",
            "0.05,0.2",
            "--size",
            "16x16",
            "--frames",
            "2",
            "--worker-cells",
            "80",
            "--no-stiff",
            "--no-mapgen",
            "-q",
        ])
        .output()
        .expect("mapview runs");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("results.json")).unwrap()).unwrap();
    let recs = json["records"].as_array().unwrap();
    // 2 depths × 5 views × 38 settings, all timed.
    assert_eq!(recs.len(), 2 * 5 * 38);
    assert!(
        recs.iter().all(|r| r["time_ms"].as_f64().is_some()),
        "untimed record"
    );
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    // 190 cells per data set in chunks of 80: 3 workers each, 6 in all.
    assert!(md.contains("largest of its 6 GPU timing workers"), "{md}");
    let mb: f64 = md
        .split("peak resident memory ")
        .nth(1)
        .and_then(|t| t.split(" MB").next())
        .and_then(|v| v.parse().ok())
        .expect("the summary states the report's peak memory");
    assert!(mb > 0.0 && mb < 400.0, "report process peak {mb} MB");
}
