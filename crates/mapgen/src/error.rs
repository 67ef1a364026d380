//! Errors of the mapgen library, split by who is at fault.
//!
//! * [`MapgenError::BadData`]: the input file is broken or holds something we do not
//!   accept (truncated, corrupt, unsupported sample type, NaN without a fill rule, ...).
//! * [`MapgenError::BadParams`]: the caller asked for something invalid (a δ of 0, a
//!   channel the image lacks, `range` on integer samples, ...).
//! * [`MapgenError::Limits`]: the input is valid but larger than the configured limit.
//! * [`MapgenError::Io`]: the environment failed (unreadable input, unwritable output).
//!
//! Every message is one line and names the file it concerns. Options are
//! named by their field names in backticks ([`crate::OPTION_FIELDS`]).

use std::path::{Path, PathBuf};

/// Result alias of the crate.
pub type Result<T> = std::result::Result<T, MapgenError>;

/// Every error mapgen reports.
#[derive(Debug, thiserror::Error)]
pub enum MapgenError {
    /// The data in a file is unusable.
    #[error("{}: {reason}", shown(path))]
    BadData {
        /// The offending file.
        path: PathBuf,
        /// Why it is unusable (one line).
        reason: String,
    },
    /// The options are invalid (for this input, when `path` is set).
    #[error("{}{reason}", path.as_ref().map(|p| format!("{}: ", shown(p))).unwrap_or_default())]
    BadParams {
        /// The input the options were applied to, if any.
        path: Option<PathBuf>,
        /// What is wrong (one line).
        reason: String,
    },
    /// The input exceeds a configured limit.
    #[error("{}: {reason}", shown(path))]
    Limits {
        /// The offending file.
        path: PathBuf,
        /// Which limit, and by how much (one line).
        reason: String,
    },
    /// Reading or writing a file failed.
    #[error("{}: {what}: {source}", shown(path))]
    Io {
        /// The file or directory concerned.
        path: PathBuf,
        /// What we were doing.
        what: &'static str,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
}

impl MapgenError {
    /// A [`MapgenError::BadData`] for `path`.
    pub fn bad_data(path: &Path, reason: impl Into<String>) -> Self {
        MapgenError::BadData {
            path: path.to_path_buf(),
            reason: one_line(reason.into()),
        }
    }

    /// A [`MapgenError::BadParams`] not tied to a file.
    pub fn bad_params(reason: impl Into<String>) -> Self {
        MapgenError::BadParams {
            path: None,
            reason: one_line(reason.into()),
        }
    }

    /// A [`MapgenError::BadParams`] for options applied to `path`.
    pub fn bad_params_for(path: &Path, reason: impl Into<String>) -> Self {
        MapgenError::BadParams {
            path: Some(path.to_path_buf()),
            reason: one_line(reason.into()),
        }
    }

    /// A [`MapgenError::Limits`] for `path`.
    pub fn limits(path: &Path, reason: impl Into<String>) -> Self {
        MapgenError::Limits {
            path: path.to_path_buf(),
            reason: one_line(reason.into()),
        }
    }

    /// A [`MapgenError::Io`] for `path`.
    pub fn io(path: &Path, what: &'static str, source: std::io::Error) -> Self {
        MapgenError::Io {
            path: path.to_path_buf(),
            what,
            source,
        }
    }

    /// The error category as a word (`bad-data`, `bad-params`, `limits`, `io`).
    pub fn category(&self) -> &'static str {
        match self {
            MapgenError::BadData { .. } => "bad-data",
            MapgenError::BadParams { .. } => "bad-params",
            MapgenError::Limits { .. } => "limits",
            MapgenError::Io { .. } => "io",
        }
    }
}

/// A path as error messages show it: lossy UTF-8 with control characters
/// escaped (`\0`, `\n`, `\u{1b}`, …), so a NUL byte or an escape sequence in a
/// file name reaches the terminal as text, not raw.
pub(crate) fn shown(p: &Path) -> String {
    escape_controls(&p.to_string_lossy())
}

fn escape_controls(s: &str) -> String {
    if !s.chars().any(char::is_control) {
        return s.to_string();
    }
    s.chars()
        .map(|c| {
            if c.is_control() {
                c.escape_debug().to_string()
            } else {
                c.to_string()
            }
        })
        .collect()
}

/// Decoder messages sometimes span lines; an error report must stay on one
/// (and a file name quoted in it shows its control characters escaped).
fn one_line(s: String) -> String {
    let s = if s.contains('\n') {
        s.split_whitespace().collect::<Vec<_>>().join(" ")
    } else {
        s
    };
    escape_controls(&s)
}
