//! Output files written aside and renamed into place: a reader (or a user
//! whose disk fills up) sees the old file or the complete new one, never a
//! truncated one.
//!
//! The data goes to a temporary sibling `.NAME.view-tmp-PID-N` in the target's
//! directory (same file system, so the rename is atomic), is flushed and
//! synced, and is renamed over the target. On any error the temporary file is
//! removed and the target is left as it was. Temporaries of this naming whose
//! process is gone (a killed run) are removed the next time a file is written
//! into the same directory.

use std::fs::{File, OpenOptions};
use std::io::{self, BufWriter};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

const TAG: &str = ".view-tmp-";

/// Writes a file atomically: `write` fills a buffered writer on a temporary
/// sibling of `path`, which replaces `path` only when `write` and the sync
/// succeeded.
pub fn write_atomically(
    path: &Path,
    write: impl FnOnce(&mut BufWriter<File>) -> io::Result<()>,
) -> io::Result<()> {
    let name = path
        .file_name()
        .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "no file name"))?
        .to_string_lossy()
        .into_owned();
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    remove_stale(&dir, &name);
    static SERIAL: AtomicU64 = AtomicU64::new(0);
    let tmp = dir.join(format!(
        ".{name}{TAG}{}-{}",
        std::process::id(),
        SERIAL.fetch_add(1, Ordering::Relaxed)
    ));
    let result = (|| {
        let file = OpenOptions::new().write(true).create_new(true).open(&tmp)?;
        let mut w = BufWriter::new(file);
        write(&mut w)?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        drop(file);
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Removes `.NAME.view-tmp-PID-N` files in `dir` whose process no longer
/// exists (Linux: no `/proc/PID`; elsewhere nothing is removed).
fn remove_stale(dir: &Path, name: &str) {
    let prefix = format!(".{name}{TAG}");
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let file_name = e.file_name();
        let Some(rest) = file_name.to_str().and_then(|n| n.strip_prefix(&prefix)) else {
            continue;
        };
        let Some(pid) = rest.split('-').next().and_then(|p| p.parse::<u32>().ok()) else {
            continue;
        };
        if pid != std::process::id()
            && cfg!(target_os = "linux")
            && !Path::new(&format!("/proc/{pid}")).exists()
            && e.file_type().is_ok_and(|t| t.is_file())
        {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    #[test]
    fn a_failed_write_leaves_the_old_file_and_no_temporary() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("view.png");
        std::fs::write(&p, b"old and valid").unwrap();
        let err = write_atomically(&p, |w| {
            w.write_all(b"half of the new")?;
            Err(io::Error::other("disk full"))
        })
        .unwrap_err();
        assert_eq!(err.to_string(), "disk full");
        assert_eq!(std::fs::read(&p).unwrap(), b"old and valid");
        let names: Vec<_> = std::fs::read_dir(d.path()).unwrap().flatten().collect();
        assert_eq!(names.len(), 1, "a temporary file was left behind");
    }

    #[test]
    fn a_complete_write_replaces_the_file() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("out.exr");
        std::fs::write(&p, b"old").unwrap();
        write_atomically(&p, |w| w.write_all(b"new")).unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"new");
    }

    #[test]
    fn stale_temporaries_of_dead_processes_are_removed() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("out.png");
        // PID 0x7fffffff does not exist on Linux (pid_max ≤ 2^22).
        let stale = d.path().join(".out.png.view-tmp-2147483647-0");
        let other = d.path().join(".other.png.view-tmp-2147483647-0");
        std::fs::write(&stale, b"x").unwrap();
        std::fs::write(&other, b"x").unwrap();
        write_atomically(&p, |w| w.write_all(b"new")).unwrap();
        assert_eq!(stale.exists(), !cfg!(target_os = "linux"));
        assert!(
            other.exists(),
            "only temporaries of the same target are touched"
        );
    }
}
