//! `mapview`: renders a safezone bundle (flags: [`cli`]);
//! `mapview report BUNDLE... -o DIR`: the error-against-run-time report
//! (flags: [`report::cli`]). Glue over the `view` library.

mod cli;
mod report;
#[cfg(feature = "window")]
mod window;

use clap::Parser;

fn main() -> anyhow::Result<()> {
    if std::env::args_os().nth(1).is_some_and(|a| a == "report") {
        report::cli::run_from_args(std::env::args_os().skip(1).collect())?;
        return Ok(());
    }
    let args = cli::Args::parse();
    let cfg = args.validate()?;
    let s = cli::run(&cfg)?;
    if cfg.window {
        return Ok(());
    }
    if let Some(t) = &s.timing {
        eprintln!("mapview: {t}");
    }
    eprintln!(
        "mapview: {} {:?} {}x{} in {:.3} s: {} of {} prism pixels hit, mean fetches {:.2} height + {:.2} zone{}",
        cfg.method.name(),
        s.backend,
        cfg.size.0,
        cfg.size.1,
        s.seconds,
        s.hits,
        s.in_prism,
        s.mean_fetches.0,
        s.mean_fetches.1,
        if s.capped > 0 { format!(", {} capped", s.capped) } else { String::new() }
    );
    Ok(())
}
