//! End-to-end `report::run` on small generated bundles: every output is
//! written, the numbers are sane, and with timing off two runs give
//! byte-identical files (the report is deterministic apart from timing).

use std::path::Path;

use super::{run, ReportConfig, TimingMode};
use mapgen::{write_map, Format, MapImage, Samples};

fn bundle(dir: &Path, name: &str, n: usize, f: impl Fn(usize, usize) -> f32) -> std::path::PathBuf {
    let src = dir.join(format!("{name}.exr"));
    let vals = (0..n * n).map(|k| f(k % n, k / n)).collect();
    write_map(
        &src,
        Format::Exr32,
        &MapImage {
            width: n,
            height: n,
            channels: 1,
            samples: Samples::F32(vals),
        },
    )
    .unwrap();
    let out = dir.join(name);
    let mut opts = mapgen::BuildOptions::default();
    opts.depth = 0.1;
    // The spikes bundle has the maximum pyramid (maxmip rows), waves not
    // (its maxmip rows are skipped with a notice).
    if name == "spikes" {
        opts.maps.push(mapgen::MapKind::MaxMip);
    }
    opts.validate().unwrap();
    mapgen::build(&src, &out, &opts, &|_| {}).unwrap();
    out
}

fn config(bundles: Vec<std::path::PathBuf>, out: &Path) -> ReportConfig {
    let mut c = ReportConfig::new(bundles, out.to_path_buf());
    c.quick = true;
    c.size = Some((40, 32));
    c.timing = TimingMode::Off;
    c.progress = false;
    c.mapgen_section = false;
    c.command = "mapview report … --timing off".into();
    c
}

#[test]
fn report_writes_everything_and_is_deterministic() {
    let d = tempfile::tempdir().unwrap();
    let spikes = bundle(d.path(), "spikes", 32, |i, j| {
        if i % 8 == 3 && j % 8 == 5 {
            1.0
        } else {
            0.2
        }
    });
    let waves = bundle(d.path(), "waves", 24, |i, j| {
        ((i as f32 * 0.7).sin() * (j as f32 * 0.4).cos() + 1.0) * 0.5
    });
    let a = d.path().join("a");
    let b = d.path().join("b");
    let ra = run(&config(vec![spikes.clone(), waves.clone()], &a)).unwrap();
    let mut cb = config(vec![spikes, waves], &b);
    cb.stiff_section = false;
    run(&cb).unwrap();

    // 2 bundles × 5 views × 36 settings, plus the maxmip row for spikes.
    assert_eq!(ra.records.len(), 2 * 5 * 36 + 5);
    assert!(
        ra.notices
            .iter()
            .any(|n| n.starts_with("waves: no maxmip rows")),
        "{:?}",
        ra.notices
    );
    for f in [
        "results.csv",
        "results.json",
        "summary.md",
        "spikes_flip_vs_fetches.png",
        "spikes_flip_vs_fetches.svg",
        "all_flip_vs_fetches.png",
    ] {
        assert!(a.join(f).exists(), "{f} missing");
    }
    // No timing: no time plots, empty time column.
    assert!(!a.join("spikes_flip_vs_time.png").exists());
    assert!(ra.records.iter().all(|r| r.time_ms.is_none()));
    // Deterministic apart from timing (and the stiff section, left out of b).
    assert_eq!(
        std::fs::read(a.join("results.csv")).unwrap(),
        std::fs::read(b.join("results.csv")).unwrap()
    );
    assert_eq!(
        std::fs::read(a.join("spikes_flip_vs_fetches.png")).unwrap(),
        std::fs::read(b.join("spikes_flip_vs_fetches.png")).unwrap()
    );
    let svg = std::fs::read_to_string(a.join("all_flip_vs_fetches.svg")).unwrap();
    assert_eq!(
        svg,
        std::fs::read_to_string(b.join("all_flip_vs_fetches.svg")).unwrap()
    );
    // The pooled plot names every method in its legend and its cost axis.
    for needle in [
        ">\nlinear\n<",
        ">\npom\n<",
        ">\nrelief\n<",
        ">\nzones\n<",
        "fetches per prism pixel",
        "all: mean FLIP vs fetches",
    ] {
        assert!(
            svg.contains(needle),
            "all_flip_vs_fetches.svg lacks {needle:?}"
        );
    }

    for r in &ra.records {
        assert!(r.prism_pixels > 0, "{}", r.setting());
        for v in [
            r.wrong_pct,
            r.texel_err_mean,
            r.texel_err_p99,
            r.height_err_mean,
            r.rmse,
            r.flip,
            r.fetches_mean,
        ] {
            assert!(v.is_finite() && v >= 0.0, "{}: {v}", r.setting());
        }
        assert!(r.flip <= 1.0);
        if r.method == "zones" {
            assert_eq!(
                r.skip_losses,
                Some(0),
                "{} {}: a skip lost a hit",
                r.view,
                r.setting()
            );
        }
        assert_eq!(r.capped_pixels, 0, "{}", r.setting());
    }
    // More samples never make the mean error of linear search worse by much, and s75 beats s10 clearly.
    for bundle in ["spikes", "waves"] {
        let f = |s: u32| {
            ra.records
                .iter()
                .filter(|r| r.bundle == bundle && r.method == "linear" && r.samples == s)
                .map(|r| r.texel_err_mean)
                .sum::<f64>()
        };
        assert!(
            f(75) < f(10),
            "{bundle}: linear s75 {} vs s10 {}",
            f(75),
            f(10)
        );
    }
    let md = std::fs::read_to_string(a.join("summary.md")).unwrap();
    for needle in [
        "**Table 1**",
        "**Table 2**",
        "**Table 3**",
        "Zones against relief",
        "Stiff and extreme cases",
        "LDR-FLIP",
    ] {
        assert!(md.contains(needle), "summary lacks {needle}");
    }
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(a.join("results.json")).unwrap()).unwrap();
    assert_eq!(json["records"].as_array().unwrap().len(), ra.records.len());
    assert_eq!(json["meta"]["timing"], "not measured");
}
