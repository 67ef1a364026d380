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
