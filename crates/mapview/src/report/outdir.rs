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

impl Staging {
    /// Checks `out` ([`check_target`]) and creates the temporary beside it.
    pub fn new(out: &Path) -> Result<Staging, ReportError> {
        check_target(out)?;
        if let Some(p) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(p).map_err(|e| io(p, e))?;
        }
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
