//! Bounded reads of regular files (issue 9 §3).
//!
//! A bundle's files must be regular files inside the bundle: a symlink (to
//! `/dev/zero`, to a file elsewhere whose size would leak into an error), a FIFO
//! (which would block forever) or a device is refused before it is opened. On
//! Linux the file is opened with `O_NOFOLLOW | O_NONBLOCK` and checked again
//! with `fstat`, so a swap between the check and the open is caught too. At
//! most the declared size plus one byte is read.

use std::fs::{self, File, OpenOptions};
use std::io::Read;
use std::path::Path;

use crate::error::{MapgenError, Result};

fn kind_of(t: fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return "a FIFO";
        }
        if t.is_block_device() || t.is_char_device() {
            return "a device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    if t.is_symlink() {
        "a symbolic link"
    } else if t.is_dir() {
        "a directory"
    } else {
        "not a regular file"
    }
}

/// Opens `path` if it is a regular file itself (`follow = false`: a symlink is
/// refused) or the regular file a symlink points to (`follow = true`, for
/// inputs named on the command line). Never blocks on a FIFO.
pub(crate) fn open_regular(path: &Path, follow: bool, what: &'static str) -> Result<File> {
    let meta = if follow {
        fs::metadata(path)
    } else {
        fs::symlink_metadata(path)
    }
    .map_err(|e| MapgenError::io(path, what, e))?;
    if !meta.file_type().is_file() {
        return Err(MapgenError::bad_data(
            path,
            format!("is {}, not a regular file", kind_of(meta.file_type())),
        ));
    }
    let mut oo = OpenOptions::new();
    oo.read(true);
    #[cfg(target_os = "linux")]
    {
        use std::os::unix::fs::OpenOptionsExt;
        let nofollow = if follow { 0 } else { libc::O_NOFOLLOW };
        oo.custom_flags(nofollow | libc::O_NONBLOCK);
    }
    let f = oo.open(path).map_err(|e| MapgenError::io(path, what, e))?;
    let meta = f.metadata().map_err(|e| MapgenError::io(path, what, e))?;
    if !meta.file_type().is_file() {
        return Err(MapgenError::bad_data(
            path,
            format!("is {}, not a regular file", kind_of(meta.file_type())),
        ));
    }
    Ok(f)
}

/// The whole content of an opened regular file, refusing more than `max` bytes
/// (`limit` says which option or manifest field sets `max`; `too_big` makes the
/// error: a limit for inputs, bad data for a bundle's files).
pub(crate) fn read_at_most(
    path: &Path,
    f: File,
    max: u64,
    limit: &str,
    too_big: fn(&Path, String) -> MapgenError,
) -> Result<Vec<u8>> {
    let len = f.metadata().map(|m| m.len()).unwrap_or(0);
    if len > max {
        return Err(too_big(
            path,
            format!("{len} bytes is more than {limit} allows ({max} bytes)"),
        ));
    }
    let mut data = Vec::with_capacity(len as usize);
    f.take(max.saturating_add(1))
        .read_to_end(&mut data)
        .map_err(|e| MapgenError::io(path, "cannot read file", e))?;
    if data.len() as u64 > max {
        return Err(too_big(
            path,
            format!("grew past {limit} ({max} bytes) while being read"),
        ));
    }
    Ok(data)
}
