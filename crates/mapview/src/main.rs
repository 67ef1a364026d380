//! `mapview`: renders a safezone bundle (flags: [`cli`]);
//! `mapview report BUNDLE... -o DIR`: the error-against-run-time report
//! (flags: [`report::cli`]). Glue over the `view` library.
//!
//! Exit status: 0 success; 1 a failure, printed once as one line
//! `mapview: error: <the error and its causes joined by ": ">`; 2 a usage
//! error, printed as one line `error: <what is wrong>` (clap's own parse
//! errors keep clap's format and also exit 2). No backtrace is printed,
//! whatever `RUST_BACKTRACE` says. Library messages name options by their
//! fields; they are printed with the viewer's flags ([`flags`]).

mod cli;
mod flags;
mod mesh_run;
mod output;
mod report;
#[cfg(feature = "window")]
mod window;

use std::process::ExitCode;

use clap::Parser;

/// `e` and its sources joined by ": ", skipping a source whose message the
/// text already contains (errors that print their cause in their own message).
fn chain(e: &dyn std::error::Error) -> String {
    let mut out = e.to_string();
    let mut src = e.source();
    while let Some(s) = src {
        let m = s.to_string();
        if !out.contains(&m) {
            out.push_str(": ");
            out.push_str(&m);
        }
        src = s.source();
    }
    out
}

fn failure(e: &dyn std::error::Error) -> ExitCode {
    eprintln!("mapview: error: {}", flags::with_flags(&chain(e)));
    ExitCode::from(1)
}

fn usage(e: &dyn std::error::Error) -> ExitCode {
    eprintln!("error: {}", flags::with_flags(&chain(e)));
    ExitCode::from(2)
}

/// A rendered clap error as one line.
fn clap_one_line(rendered: &str) -> String {
    let parts: Vec<&str> = rendered
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with("Usage:"))
        .collect();
    parts.join(" ")
}

fn main() -> ExitCode {
    // The report's GPU timing child (report::worker): a JSON job on stdin.
    if std::env::args_os()
        .nth(1)
        .is_some_and(|a| a == "report-timing-worker")
    {
        return match report::worker::serve() {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => failure(&e),
        };
    }
    if std::env::args_os().nth(1).is_some_and(|a| a == "report") {
        return match report::cli::run_from_args(std::env::args_os().skip(1).collect()) {
            Ok(_) => ExitCode::SUCCESS,
            Err(e) => failure(&e),
        };
    }
    let args = match cli::Args::try_parse() {
        Ok(a) => a,
        // A usage error of clap's: one line (its lines joined, the usage
        // synopsis left to --help), exit 2, as mapgen's.
        Err(e) if e.use_stderr() => {
            eprintln!("{}", clap_one_line(&e.render().to_string()));
            return ExitCode::from(2);
        }
        Err(e) => {
            // --help, --version
            let _ = e.print();
            return ExitCode::SUCCESS;
        }
    };
    let cfg = match args.validate() {
        Ok(c) => c,
        Err(e) => return usage(&e),
    };
    let s = match cli::run(&cfg) {
        Ok(s) => s,
        Err(e) if e.is_usage() => return usage(&e),
        Err(e) => return failure(&e),
    };
    if cfg.window {
        return ExitCode::SUCCESS;
    }
    if let Some(t) = &s.timing {
        eprintln!("mapview: {t}");
    }
    eprintln!(
        "mapview: {} {:?} {}x{} in {:.3} s: {} of {} prism pixels hit, mean fetches {:.2} height + {:.2} zone{}",
        s.method.name(),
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
    ExitCode::SUCCESS
}
