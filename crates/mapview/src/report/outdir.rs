//! The report's output directory (issue 21 §11), under a bundle's rules
//! (docs/hardening.md, "Atomic, nothing lost"): `-o DIR` must be new, an
//! empty directory, or an earlier report of ours — a directory holding
//! [`MARKER`] and only the files that marker lists. Anything else (a
//! `results.csv` a user keeps there, a mapgen bundle) is refused before any
//! work, naming the files. The report is written into a temporary sibling
//! `.DIR.mapview-report-tmp-PID-N`, then put in place: renamed onto a missing
//! or empty target; over an earlier report, the old one is renamed aside
//! (`.DIR.mapview-report-old-PID-N`), the new one renamed in, and the old
//! one's listed files deleted (a file that appeared there in between is
//! kept in that aside directory, never deleted). The target is checked
//! again right before the swap. A failed report leaves the target as it was
//! and removes its temporary.
//!
//! A report written before the marker existed is refused, not guessed at:
//! its file set depends on the bundles and sections it was run with, so no
//! fixed list tells it from a directory a user filled. The refusal says so
//! and how to proceed (delete it or give a new DIR).
//!
//! Temporaries of killed runs: `.DIR.mapview-report-tmp-PID-N` whose PID is
//! not alive (Linux `kill(pid, 0)` = ESRCH) are removed by the next report
//! written to DIR, as the bundle writer does with its own. A dead run's
//! `.DIR.mapview-report-old-PID-N` loses only the files its marker lists
//! (and the marker) and is removed if that empties it: a file a user added
//! in the instant of a swap, kept there, is never deleted.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use super::ReportError;

/// The file listing a report's files, one name a line.
pub const MARKER: &str = ".mapview-report";

fn io(path: &Path, e: std::io::Error) -> ReportError {
    ReportError::Io {
        path: path.to_path_buf(),
        source: e,
    }
}

fn refuse(out: &Path, why: String) -> ReportError {
    ReportError::Params(format!(
        "-o {}: {why}; give a new or empty directory, or one an earlier `mapview report` wrote",
        out.display()
    ))
}

fn names_of(v: &[String]) -> String {
    let mut v = v.to_vec();
    v.sort();
    let more = v.len().saturating_sub(8);
    v.truncate(8);
    let mut s = v.join(", ");
    if more > 0 {
        s += &format!(" and {more} more");
    }
    s
}

/// What is at `out`: `None` when nothing or an empty directory, the earlier
/// report's listed files when it is one of ours; anything else refused.
pub fn check_target(out: &Path) -> Result<Option<Vec<String>>, ReportError> {
    let meta = match std::fs::symlink_metadata(out) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(io(out, e)),
        Ok(m) => m,
    };
    if !meta.is_dir() {
        return Err(refuse(out, "exists and is not a directory".into()));
    }
    let mut entries = Vec::new();
    for e in std::fs::read_dir(out).map_err(|e| io(out, e))? {
        let e = e.map_err(|e| io(out, e))?;
        entries.push(e.file_name().to_string_lossy().into_owned());
    }
    if entries.is_empty() {
        return Ok(None);
    }
    let marker = out.join(MARKER);
    let listed: Vec<String> = match std::fs::symlink_metadata(&marker) {
        Ok(m) if m.is_file() && m.len() < (1 << 20) => std::fs::read_to_string(&marker)
            .map_err(|e| io(&marker, e))?
            .lines()
            .filter(|l| !l.is_empty())
            .map(str::to_string)
            .collect(),
        _ => {
            let what = if entries.iter().any(|n| n == "manifest.json") {
                "is a mapgen bundle or holds its manifest.json"
            } else if ["results.csv", "results.json", "summary.md"]
                .iter()
                .all(|f| entries.iter().any(|n| n == f))
            {
                return Err(ReportError::Params(format!(
                    "-o {}: looks like a report written before mapview marked its reports \
                     (no {MARKER}; it holds {}), so it is not replaced: delete it \
                     (rm -r {}) or give a new directory",
                    out.display(),
                    names_of(&entries),
                    out.display()
                )));
            } else {
                "is not an earlier report"
            };
            return Err(refuse(
                out,
                format!("{what} (it holds {})", names_of(&entries)),
            ));
        }
    };
    let extra: Vec<String> = entries
        .iter()
        .filter(|n| *n != MARKER && !listed.contains(n))
        .cloned()
        .collect();
    if !extra.is_empty() {
        return Err(refuse(
            out,
            format!(
                "an earlier report that also holds files mapview did not write ({})",
                names_of(&extra)
            ),
        ));
    }
    // Plain names only (a tampered marker must not name `../x`).
    if listed
        .iter()
        .any(|n| n.contains('/') || n == ".." || n == "." || n.is_empty())
    {
        return Err(refuse(
            out,
            format!("its {MARKER} lists names that are not plain file names"),
        ));
    }
    Ok(Some(listed))
}

/// The temporary directory a report is written into.
pub struct Staging {
    tmp: PathBuf,
    out: PathBuf,
    done: bool,
}

fn sibling(out: &Path, tag: &str) -> PathBuf {
    static SERIAL: AtomicU64 = AtomicU64::new(0);
    let name = out
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "report".into());
    let parent = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    parent.join(format!(
        ".{name}.mapview-report-{tag}-{}-{}",
        std::process::id(),
        SERIAL.fetch_add(1, Ordering::Relaxed)
    ))
}

/// The PID and kind (`tmp` or `old`) of `.NAME.mapview-report-{tmp,old}-PID-N`
/// when `file` is such a name for `name`.
fn stale_pid(file: &str, name: &str) -> Option<(u32, &'static str)> {
    let rest = file.strip_prefix('.')?.strip_prefix(name)?;
    let (rest, kind) = if let Some(r) = rest.strip_prefix(".mapview-report-tmp-") {
        (r, "tmp")
    } else {
        (rest.strip_prefix(".mapview-report-old-")?, "old")
    };
    let (pid, n) = rest.split_once('-')?;
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    (digits(pid) && digits(n)).then_some(())?;
    Some((pid.parse().ok()?, kind))
}

/// Removes the temporaries of dead runs beside `out` (module docs). Best
/// effort; returns the paths removed.
pub fn remove_stale_siblings(out: &Path) -> Vec<PathBuf> {
    let mut removed = Vec::new();
    let Some(name) = out.file_name().map(|n| n.to_string_lossy().into_owned()) else {
        return removed;
    };
    let parent = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let Ok(rd) = std::fs::read_dir(&parent) else {
        return removed;
    };
    for e in rd.flatten() {
        let file = e.file_name().to_string_lossy().into_owned();
        let Some((pid, kind)) = stale_pid(&file, &name) else {
            continue;
        };
        let is_dir = e.file_type().map(|t| t.is_dir()).unwrap_or(false);
        if !is_dir || pid == std::process::id() || mapgen::pid_alive(pid) {
            continue;
        }
        let dir = e.path();
        if kind == "tmp" {
            if std::fs::remove_dir_all(&dir).is_ok() {
                removed.push(dir);
            }
            continue;
        }
        // An earlier report set aside: only the files it lists.
        let marker = dir.join(MARKER);
        let listed: Vec<String> = match std::fs::symlink_metadata(&marker) {
            Ok(m) if m.is_file() && m.len() < (1 << 20) => std::fs::read_to_string(&marker)
                .unwrap_or_default()
                .lines()
                .filter(|l| !l.is_empty() && !l.contains('/') && *l != "." && *l != "..")
                .map(str::to_string)
                .collect(),
            _ => Vec::new(),
        };
        for n in listed.iter().map(String::as_str).chain([MARKER]) {
            let _ = std::fs::remove_file(dir.join(n));
        }
        if std::fs::remove_dir(&dir).is_ok() {
            removed.push(dir);
        }
    }
    removed
}

impl Staging {
    /// Checks `out` ([`check_target`]), removes the temporaries of dead runs
    /// and creates the temporary beside it.
    pub fn new(out: &Path) -> Result<Staging, ReportError> {
        check_target(out)?;
        if let Some(p) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(p).map_err(|e| io(p, e))?;
        }
        remove_stale_siblings(out);
        let tmp = sibling(out, "tmp");
        std::fs::create_dir(&tmp).map_err(|e| io(&tmp, e))?;
        Ok(Staging {
            tmp,
            out: out.to_path_buf(),
            done: false,
        })
    }

    /// Where the files go until [`Staging::commit`].
    pub fn dir(&self) -> &Path {
        &self.tmp
    }

    /// Writes the marker listing `files` (paths inside [`Staging::dir`]),
    /// checks the target again and puts the report in place; returns the
    /// files' final paths.
    pub fn commit(mut self, files: &[PathBuf]) -> Result<Vec<PathBuf>, ReportError> {
        let names: Vec<String> = files
            .iter()
            .filter_map(|f| f.file_name().map(|n| n.to_string_lossy().into_owned()))
            .collect();
        let marker = self.tmp.join(MARKER);
        std::fs::write(&marker, names.join("\n") + "\n").map_err(|e| io(&marker, e))?;
        for f in files.iter().chain([&marker]) {
            if let Ok(h) = std::fs::File::open(f) {
                let _ = h.sync_all();
            }
        }
        let previous = check_target(&self.out)?;
        if std::fs::symlink_metadata(&self.out).is_ok() {
            // An empty directory or an earlier report: aside, then in.
            let old = sibling(&self.out, "old");
            std::fs::rename(&self.out, &old).map_err(|e| io(&self.out, e))?;
            if let Err(e) = std::fs::rename(&self.tmp, &self.out) {
                let _ = std::fs::rename(&old, &self.out);
                return Err(io(&self.out, e));
            }
            for n in previous
                .iter()
                .flatten()
                .map(String::as_str)
                .chain([MARKER])
            {
                let _ = std::fs::remove_file(old.join(n));
            }
            if std::fs::remove_dir(&old).is_err() {
                eprintln!(
                    "mapview report: files that appeared in {} during the report were kept in {}",
                    self.out.display(),
                    old.display()
                );
            }
        } else {
            std::fs::rename(&self.tmp, &self.out).map_err(|e| io(&self.out, e))?;
        }
        self.done = true;
        Ok(names.iter().map(|n| self.out.join(n)).collect())
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        if !self.done {
            let _ = std::fs::remove_dir_all(&self.tmp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stale_names_are_recognised_exactly() {
        assert_eq!(
            stale_pid(".r.mapview-report-tmp-12-0", "r"),
            Some((12, "tmp"))
        );
        assert_eq!(
            stale_pid(".r.mapview-report-old-7-30", "r"),
            Some((7, "old"))
        );
        for n in [
            ".r.mapview-report-tmp-12",
            ".r.mapview-report-tmp--0",
            ".r.mapview-report-tmp-1x-0",
            ".r.mapview-report-kept-12-0",
            ".rr.mapview-report-tmp-12-0",
            "r.mapview-report-tmp-12-0",
            ".r.mapgen-tmp-12-0",
        ] {
            assert_eq!(stale_pid(n, "r"), None, "{n}");
        }
    }

    /// A PID that is not running: a child that has exited and been reaped.
    fn dead_pid() -> u32 {
        let mut c = std::process::Command::new("true").spawn().unwrap();
        let pid = c.id();
        c.wait().unwrap();
        assert!(!mapgen::pid_alive(pid));
        pid
    }

    /// Issue 21, the report's side of "temporaries cleaned next run": the
    /// temporaries of a dead run are removed (an `-old-` one only with the
    /// files its marker lists); a live PID's, another target's and other
    /// names are left alone.
    #[test]
    fn stale_temporaries_of_dead_runs_are_removed_and_only_those() {
        let d = tempfile::tempdir().unwrap();
        let out = d.path().join("rep");
        let dead = dead_pid();
        let live = std::process::id(); // this process: never removed
        let mk = |name: &str, files: &[&str]| {
            let p = d.path().join(name);
            std::fs::create_dir(&p).unwrap();
            for f in files {
                std::fs::write(p.join(f), b"x").unwrap();
            }
            p
        };
        let tmp = mk(
            &format!(".rep.mapview-report-tmp-{dead}-0"),
            &["results.csv", "half-written.png"],
        );
        let old = mk(&format!(".rep.mapview-report-old-{dead}-1"), &["a.csv"]);
        std::fs::write(old.join(MARKER), "a.csv\n").unwrap();
        let kept = mk(
            &format!(".rep.mapview-report-old-{dead}-2"),
            &["a.csv", "users.txt"],
        );
        std::fs::write(kept.join(MARKER), "a.csv\n").unwrap();
        let mine = mk(&format!(".rep.mapview-report-tmp-{live}-3"), &["x"]);
        let other = mk(&format!(".other.mapview-report-tmp-{dead}-0"), &["x"]);
        let unrelated = mk(&format!(".rep.mapgen-tmp-{dead}-0"), &["x"]);
        let mut removed = remove_stale_siblings(&out);
        removed.sort();
        let mut want = vec![tmp.clone(), old.clone()];
        want.sort();
        assert_eq!(removed, want);
        assert!(!tmp.exists() && !old.exists());
        assert!(kept.join("users.txt").exists() && !kept.join("a.csv").exists());
        assert!(mine.exists() && other.exists() && unrelated.exists());
        // Staging::new does it before writing.
        let tmp2 = mk(&format!(".rep.mapview-report-tmp-{dead}-9"), &["y"]);
        let s = Staging::new(&out).unwrap();
        assert!(!tmp2.exists());
        drop(s);
    }

    /// A report written before the marker existed is refused with a message
    /// that says what it is and how to proceed; a user's directory keeps the
    /// general refusal.
    #[test]
    fn a_report_from_before_the_marker_is_refused_with_what_to_do() {
        let d = tempfile::tempdir().unwrap();
        let out = d.path().join("old-report");
        std::fs::create_dir(&out).unwrap();
        for f in [
            "results.csv",
            "results.json",
            "summary.md",
            "all_flip_vs_fetches.png",
        ] {
            std::fs::write(out.join(f), b"x").unwrap();
        }
        let e = check_target(&out).unwrap_err().to_string();
        assert!(
            e.contains("written before mapview marked its reports")
                && e.contains("no .mapview-report")
                && e.contains("delete it (rm -r ")
                && e.contains("or give a new directory")
                && !e.contains('\n'),
            "{e}"
        );
        assert!(Staging::new(&out).is_err());
        assert!(out.join("results.csv").exists());
        // Without the report's three files it is just not a report.
        std::fs::remove_file(out.join("summary.md")).unwrap();
        let e = check_target(&out).unwrap_err().to_string();
        assert!(e.contains("is not an earlier report"), "{e}");
    }
}
