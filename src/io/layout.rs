//! The MOTChallenge split layout and TrackEval seqmaps.
//!
//! A split is a folder of sequence folders, as in the official downloads and as TrackEval reads them
//! (`GT_FOLDER=<root>`, `SKIP_SPLIT_FOL=True`):
//!
//! ```text
//! <root>/<SEQ>/seqinfo.ini
//! <root>/<SEQ>/gt/gt.txt          ground truth (absent for test splits)
//! <root>/<SEQ>/det/det.txt        public detections (other detection files beside it)
//! <root>/<SEQ>/img1/000001.jpg    frames (imDir / imExt of seqinfo.ini)
//! ```
//!
//! ```no_run
//! use kestrel::io::layout::read_split;
//! for seq in read_split("MOT17/train".as_ref())? {
//!     println!("{}: {} frames at {} fps, gt {}", seq.name, seq.info.seq_length, seq.info.frame_rate,
//!              seq.gt_path().display());
//! }
//! # Ok::<(), kestrel::Error>(())
//! ```

use crate::error::{Error, Location, Result};
use crate::io::seqinfo::SeqInfo;
use crate::io::text::{MAX_FIELDS, numbered_lines, read_text, split_fields};
use std::path::{Path, PathBuf};

/// One sequence folder of a split.
#[derive(Debug, Clone, PartialEq)]
pub struct MotSequence {
    /// The folder's name (which is what TrackEval and result files use; `info.name` may differ).
    pub name: String,
    /// The sequence folder.
    pub dir: PathBuf,
    /// Its `seqinfo.ini`.
    pub info: SeqInfo,
}

impl MotSequence {
    /// Reads the sequence folder `dir` (its `seqinfo.ini`).
    pub fn open(dir: &Path) -> Result<MotSequence> {
        let name = dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .ok_or_else(|| Error::config(format!("{}: not a sequence folder", dir.display())))?;
        let info = SeqInfo::read(&dir.join("seqinfo.ini"))?;
        Ok(MotSequence {
            name,
            dir: dir.to_path_buf(),
            info,
        })
    }

    /// `<dir>/gt/gt.txt`.
    pub fn gt_path(&self) -> PathBuf {
        self.dir.join("gt").join("gt.txt")
    }

    /// `<dir>/det/<det_name>` (`det.txt` for the public detections).
    pub fn det_path(&self, det_name: &str) -> PathBuf {
        self.dir.join("det").join(det_name)
    }

    /// `<dir>/<imDir>`.
    pub fn image_dir(&self) -> PathBuf {
        self.dir.join(&self.info.im_dir)
    }
}

/// Reads every sequence of a split folder, sorted by name. Every sub-folder must be a sequence (hold a
/// `seqinfo.ini`), except hidden ones (`.name`); plain files (READMEs) are ignored. A folder with no
/// sequence at all is an error.
pub fn read_split(root: &Path) -> Result<Vec<MotSequence>> {
    let entries = std::fs::read_dir(root).map_err(|e| Error::io(root, e))?;
    let mut dirs = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| Error::io(root, e))?;
        let path = entry.path();
        if !path.is_dir() || entry.file_name().to_string_lossy().starts_with('.') {
            continue;
        }
        if !path.join("seqinfo.ini").is_file() {
            return Err(Error::invalid(
                Location::file(&path),
                "folder has no seqinfo.ini; every folder of a MOTChallenge split is a sequence \
                 (<root>/<SEQ>/seqinfo.ini)",
            ));
        }
        dirs.push(path);
    }
    if dirs.is_empty() {
        return Err(Error::invalid(
            Location::file(root),
            "no sequence folders (<root>/<SEQ>/seqinfo.ini) found",
        ));
    }
    dirs.sort();
    dirs.iter().map(|d| MotSequence::open(d)).collect()
}

/// Reads a TrackEval seqmap: a header line `name`, then one sequence name per line (further
/// comma-separated columns are ignored, blank lines skipped). TrackEval skips the first line whatever it
/// says, so a missing header would silently lose a sequence: here it is an error.
pub fn read_seqmap(path: &Path) -> Result<Vec<String>> {
    let text = read_text(path)?;
    parse_seqmap(&text, path)
}

/// [`read_seqmap`] on text already read; `path` names the source in errors.
pub fn parse_seqmap(text: &str, path: &Path) -> Result<Vec<String>> {
    let mut names = Vec::new();
    let mut header_seen = false;
    let mut f = [""; MAX_FIELDS];
    for (line_no, line) in numbered_lines(text) {
        let n = split_fields(line, &mut f);
        if n == 0 || f[0].is_empty() {
            continue;
        }
        if !header_seen {
            if f[0] != "name" {
                return Err(Error::parse(
                    path,
                    line_no,
                    "header",
                    "the header line `name` (TrackEval skips the first line)",
                    line,
                ));
            }
            header_seen = true;
            continue;
        }
        names.push(f[0].to_string());
    }
    Ok(names)
}
