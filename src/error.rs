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

    /// A failure of an ONNX backend, an external tool (ffmpeg), a thread or an encoder, kept with the
    /// error that caused it ([`std::error::Error::source`] returns it, so a caller can inspect it or walk
    /// the chain down to, for example, the [`std::io::Error`]).
    #[error("{context}: {source}")]
    Caused {
        /// What kestrel was doing, naming the file or tool where known (for example `could not start
        /// ffmpeg`).
        context: String,
        /// The underlying error.
        #[source]
        source: BoxError,
    },

    /// A failure of an ONNX backend, an external tool or another component that has no underlying error
    /// to keep (a model output of the wrong shape, a tool's non-zero exit).
    #[error("{0}")]
    Other(String),
}

/// An underlying error of any type, as [`Error::Caused`] holds it.
pub type BoxError = Box<dyn std::error::Error + Send + Sync + 'static>;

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

    /// A failure while doing `context`, caused by `source` (kept as [`std::error::Error::source`]).
    pub fn caused(context: impl Into<String>, source: impl Into<BoxError>) -> Self {
        Error::Caused {
            context: context.into(),
            source: source.into(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::error::Error as _;

    /// Walks `err`'s source chain to the first `std::io::Error`.
    fn io_cause<'a>(err: &'a (dyn std::error::Error + 'static)) -> Option<&'a std::io::Error> {
        let mut cur = err.source();
        while let Some(e) = cur {
            if let Some(io) = e.downcast_ref::<std::io::Error>() {
                return Some(io);
            }
            cur = e.source();
        }
        None
    }

    #[test]
    fn caused_keeps_the_io_error_as_its_source() {
        let io = std::io::Error::new(std::io::ErrorKind::PermissionDenied, "denied");
        let e = Error::caused("could not start ffmpeg", io);
        assert_eq!(e.to_string(), "could not start ffmpeg: denied");
        let cause = io_cause(&e).expect("the io error is in the chain");
        assert_eq!(cause.kind(), std::io::ErrorKind::PermissionDenied);
    }

    #[test]
    fn caused_chain_reaches_an_io_error_two_levels_down() {
        let path = Path::new("/nonexistent-kestrel-error-test/model.onnx");
        let inner = std::fs::read(path)
            .map_err(|e| Error::io(path, e))
            .unwrap_err();
        let e = Error::caused("loading the detector", inner);
        assert!(e.source().unwrap().is::<Error>());
        assert_eq!(io_cause(&e).unwrap().kind(), std::io::ErrorKind::NotFound);
        assert!(
            e.to_string()
                .starts_with("loading the detector: /nonexistent-kestrel-error-test/model.onnx: "),
            "{e}"
        );
    }

    #[test]
    fn failed_read_reaches_the_io_error() {
        let path = Path::new("/nonexistent-kestrel-error-test/gt.txt");
        let err = std::fs::read(path)
            .map_err(|e| Error::io(path, e))
            .unwrap_err();
        assert!(
            err.to_string()
                .starts_with("/nonexistent-kestrel-error-test/gt.txt: "),
            "{err}"
        );
        assert_eq!(io_cause(&err).unwrap().kind(), std::io::ErrorKind::NotFound);
    }
}
