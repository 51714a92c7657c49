//! The one error type of the library.
//!
//! Every error a user can cause names where it happened: the file, the 1-based line, the field, what was
//! expected and what was found. The CLI prints these as they are and exits non-zero.

use std::fmt;
use std::path::{Path, PathBuf};

/// Result alias used across kestrel.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Where in an input file a problem was found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Location {
    /// The file that was being read.
    pub path: PathBuf,
    /// 1-based line number, when the problem is on one line.
    pub line: Option<usize>,
}

impl Location {
    /// A location for a whole file.
    pub fn file(path: impl AsRef<Path>) -> Self {
        Location {
            path: path.as_ref().to_path_buf(),
            line: None,
        }
    }

    /// A location for one line (1-based) of a file.
    pub fn line(path: impl AsRef<Path>, line: usize) -> Self {
        Location {
            path: path.as_ref().to_path_buf(),
            line: Some(line),
        }
    }
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(line) => write!(f, "{}:{}", self.path.display(), line),
            None => write!(f, "{}", self.path.display()),
        }
    }
}

/// Everything that can go wrong in kestrel.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// An operating-system error while reading or writing a file.
    #[error("{path}: {source}")]
    Io {
        /// The file involved.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },

    /// A field of an input file did not hold what was expected.
    #[error("{location}: field `{field}`: expected {expected}, found {found:?}")]
    Parse {
        /// File and line.
        location: Location,
        /// Name of the column or key (for example `bb_width`).
        field: String,
        /// What the format requires (for example `a positive number`).
        expected: String,
        /// The text that was there.
        found: String,
    },

    /// The input is well-formed but breaks a rule of its format or of the evaluation (duplicate ids in a
    /// frame, a frame outside the sequence, an unknown parameter, ...).
    #[error("{location}: {message}")]
    Invalid {
        /// File (and line, when known).
        location: Location,
        /// What is wrong and, where possible, what to do about it.
        message: String,
    },

    /// A bad parameter or configuration that is not tied to a file.
    #[error("{0}")]
    Config(String),

    /// An error from an ONNX backend, an external tool (ffmpeg) or another component.
    #[error("{0}")]
    Other(String),
}

impl Error {
    /// Wraps an I/O error with the path it concerns.
    pub fn io(path: impl AsRef<Path>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.as_ref().to_path_buf(),
            source,
        }
    }

    /// A parse error at `path:line` in `field`.
    pub fn parse(
        path: impl AsRef<Path>,
        line: usize,
        field: impl Into<String>,
        expected: impl Into<String>,
        found: impl Into<String>,
    ) -> Self {
        Error::Parse {
            location: Location::line(path, line),
            field: field.into(),
            expected: expected.into(),
            found: found.into(),
        }
    }

    /// A rule violation at a location.
    pub fn invalid(location: Location, message: impl Into<String>) -> Self {
        Error::Invalid {
            location,
            message: message.into(),
        }
    }

    /// A configuration error.
    pub fn config(message: impl Into<String>) -> Self {
        Error::Config(message.into())
    }
}
