//! Atomic output files: a reader of the destination sees either the old file or the complete new one,
//! never a partial one, and a failed write leaves nothing behind.
//!
//! The data goes to a temporary file in the destination's own directory (so the final `rename` stays on
//! one file system and is atomic), which is renamed over the destination only once everything was
//! written and flushed. On any error — or a panic — the temporary file is removed.
//!
//! ```
//! use std::io::Write;
//! let dir = std::env::temp_dir().join(format!("kestrel-atomic-doc-{}", std::process::id()));
//! std::fs::create_dir_all(&dir).unwrap();
//! let path = dir.join("out.txt");
//! kestrel::io::write_atomic(&path, |w| {
//!     writeln!(w, "1,1,10,20,30,40,1,-1,-1,-1").map_err(|e| kestrel::Error::io(&path, e))
//! })
//! .unwrap();
//! assert_eq!(std::fs::read_to_string(&path).unwrap(), "1,1,10,20,30,40,1,-1,-1,-1\n");
//!
//! // A failing writer leaves neither the destination nor a temporary file.
//! let bad = dir.join("bad.txt");
//! let r = kestrel::io::write_atomic(&bad, |_| Err(kestrel::Error::config("stop")));
//! assert!(r.is_err() && !bad.exists());
//! assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
//! # std::fs::remove_dir_all(&dir).unwrap();
//! ```

use crate::error::{Error, Result};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Writes `path` atomically: `f` writes the whole content into a buffered temporary file beside `path`,
/// which then replaces `path`. If `f` (or the flush, or the rename) fails, the temporary file is removed
/// and `path` is left as it was.
pub fn write_atomic(path: &Path, f: impl FnOnce(&mut dyn Write) -> Result<()>) -> Result<()> {
    let mut file = AtomicFile::create(path)?;
    f(&mut file)?;
    file.commit()
}

/// Writes `bytes` to `path` atomically (see [`write_atomic`]).
pub fn write_atomic_bytes(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic(path, |w| w.write_all(bytes).map_err(|e| Error::io(path, e)))
}

/// Creates the output folder `dir` (and its parents) when it does not exist. A file in the way is an
/// error that says so, rather than the system's "File exists". (The commands check first that the
/// parent of a folder the user names exists, as for an output file: `check_destination`.)
///
/// ```
/// let base = std::env::temp_dir().join(format!("kestrel-outdir-doc-{}", std::process::id()));
/// kestrel::io::atomic::create_output_dir(&base.join("a/b")).unwrap();
/// std::fs::write(base.join("f"), "x").unwrap();
/// let e = kestrel::io::atomic::create_output_dir(&base.join("f")).unwrap_err().to_string();
/// assert!(e.contains("exists and is not a folder"), "{e}");
/// # std::fs::remove_dir_all(&base).unwrap();
/// ```
pub fn create_output_dir(dir: &Path) -> Result<()> {
    if dir.exists() && !dir.is_dir() {
        return Err(Error::io(
            dir,
            std::io::Error::new(
                std::io::ErrorKind::AlreadyExists,
                "exists and is not a folder (expected an output folder)",
            ),
        ));
    }
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))
}

/// Checks that `dest` can be written by [`write_atomic`]: it names a file, its directory exists, and it is
/// not itself a directory. Commands call this for every output before their work starts, so that a typo
/// in the last output's path does not surface only after a long run (or after the first outputs were
/// written). Returns the folder `dest` will be written into.
///
/// ```
/// use std::path::Path;
/// let dir = std::env::temp_dir();
/// assert!(kestrel::io::atomic::check_destination(&dir.join("out.json")).is_ok());
/// let e = kestrel::io::atomic::check_destination(Path::new("no/such/dir/out.json")).unwrap_err();
/// assert!(e.to_string().contains("the output directory no/such/dir does not exist"), "{e}");
/// assert!(kestrel::io::atomic::check_destination(&dir).is_err()); // a directory
/// ```
pub fn check_destination(dest: &Path) -> Result<PathBuf> {
    if dest.file_name().is_none() {
        return Err(Error::config(format!(
            "{}: not a file path",
            dest.display()
        )));
    }
    let dir = match dest.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !dir.is_dir() {
        return Err(Error::io(
            dest,
            std::io::Error::new(
                std::io::ErrorKind::NotFound,
                format!("the output directory {} does not exist", dir.display()),
            ),
        ));
    }
    if dest.is_dir() {
        return Err(Error::io(
            dest,
            std::io::Error::new(
                std::io::ErrorKind::IsADirectory,
                "is a directory, expected a file path",
            ),
        ));
    }
    Ok(dir)
}

/// An output file being written atomically, for writers that stream (for example [JSON
/// Lines](crate::io::jsonl)): write to it, then [`commit`](AtomicFile::commit). Dropped without a
/// commit (an error, a panic), it removes its temporary file and the destination is untouched.
#[derive(Debug)]
pub struct AtomicFile {
    dest: PathBuf,
    /// `tempfile` removes the file when this is dropped unpersisted, which is the clean-up on error.
    writer: BufWriter<tempfile::NamedTempFile>,
}

impl AtomicFile {
    /// Creates the temporary file for `dest` in `dest`'s directory (which must exist).
    pub fn create(dest: &Path) -> Result<AtomicFile> {
        let dir = check_destination(dest)?;
        let name = dest.file_name().expect("checked by check_destination");
        let mut prefix = std::ffi::OsString::from(".");
        prefix.push(name);
        prefix.push(".");
        let mut builder = tempfile::Builder::new();
        builder.prefix(&prefix).suffix(".tmp");
        // tempfile creates owner-only (0600) files; an output should get the permissions a plain
        // `File::create` gives (0666 less the umask), as it did before the rename.
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            builder.permissions(std::fs::Permissions::from_mode(0o666));
        }
        let temp = builder.tempfile_in(&dir).map_err(|e| Error::io(dest, e))?;
        Ok(AtomicFile {
            dest: dest.to_path_buf(),
            writer: BufWriter::with_capacity(1 << 16, temp),
        })
    }

    /// The destination path.
    pub fn path(&self) -> &Path {
        &self.dest
    }

    /// Flushes and renames the temporary file over the destination.
    pub fn commit(self) -> Result<()> {
        let temp = self
            .writer
            .into_inner()
            .map_err(|e| Error::io(&self.dest, e.into_error()))?;
        temp.persist(&self.dest)
            .map_err(|e| Error::io(&self.dest, e.error))?;
        Ok(())
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.writer.write(buf)
    }

    fn write_all(&mut self, buf: &[u8]) -> std::io::Result<()> {
        self.writer.write_all(buf)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.writer.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        let d =
            std::env::temp_dir().join(format!("kestrel-atomic-{}-{}", name, std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn replaces_existing_file_only_on_success() {
        let d = tmp("replace");
        let p = d.join("a.txt");
        std::fs::write(&p, "old").unwrap();
        let r = write_atomic(&p, |w| {
            w.write_all(b"partial").unwrap();
            Err(Error::config("failed midway"))
        });
        assert!(r.is_err());
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "old");
        write_atomic_bytes(&p, b"new").unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "new");
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn panic_in_writer_leaves_nothing() {
        let d = tmp("panic");
        let p = d.join("b.txt");
        let r = std::panic::catch_unwind(|| {
            let _ = write_atomic(&p, |w| {
                w.write_all(b"x").unwrap();
                panic!("boom")
            });
        });
        assert!(r.is_err());
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 0);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn missing_directory_is_an_error_naming_the_path() {
        let p = Path::new("/nonexistent-kestrel-dir/x.txt");
        let e = write_atomic_bytes(p, b"x").unwrap_err().to_string();
        assert!(e.starts_with("/nonexistent-kestrel-dir/x.txt: "), "{e}");
        assert!(e.contains("does not exist"), "{e}");
    }

    #[test]
    fn streamed_file_dropped_uncommitted_leaves_nothing() {
        let d = tmp("drop");
        let p = d.join("c.jsonl");
        let mut f = AtomicFile::create(&p).unwrap();
        // More than the 64 KiB buffer, so part of it has reached the temporary file.
        f.write_all(&vec![b'x'; 100_000]).unwrap();
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1);
        drop(f);
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 0);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn output_gets_the_permissions_of_a_plain_create() {
        use std::os::unix::fs::PermissionsExt;
        let d = tmp("mode");
        let plain = d.join("plain.txt");
        std::fs::write(&plain, "x").unwrap();
        let atomic = d.join("atomic.txt");
        write_atomic_bytes(&atomic, b"x").unwrap();
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode(&atomic), mode(&plain));
        std::fs::remove_dir_all(&d).unwrap();
    }
}
