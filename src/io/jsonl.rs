//! JSON Lines: one JSON object per processed frame, for streaming tracks to another process.
//!
//! ```text
//! {"frame":1,"tracks":[{"id":1,"bbox":{"x1":10.0,"y1":20.0,"x2":40.0,"y2":80.0},"score":0.9,"class":0,"state":"Tracked","age":1,"hits":1,"time_since_update":0}],"capture_ms":0.0,"emit_ms":3.2,"latency_ms":3.2}
//! ```
//!
//! `frame` is the frame number as the source numbers it (1-based for MOTChallenge), `tracks` the
//! tracks output for that frame (fields of [`Track`]; the box as corners), and the optional timing
//! fields are milliseconds since the start of the stream: when the frame was captured, when its tracks
//! were emitted, and the difference. Absent timing fields are omitted from the line.
//!
//! [`JsonlWriter::stdout`] writes and flushes line by line, so a consumer reading the pipe sees each
//! frame as soon as it is done; [`JsonlWriter::create`] writes a file atomically (visible once
//! [`finish`](JsonlWriter::finish)ed).
//!
//! ```
//! use kestrel::io::jsonl::{FrameRecord, JsonlWriter, parse_jsonl};
//! use std::path::Path;
//! let mut w = JsonlWriter::new(Vec::new(), "<memory>");
//! w.write(&FrameRecord { frame: 1, tracks: vec![], capture_ms: Some(0.0), emit_ms: Some(2.5), latency_ms: Some(2.5) })
//!     .unwrap();
//! w.write(&FrameRecord::new(2, vec![])).unwrap();
//! let text = String::from_utf8(w.into_inner()).unwrap();
//! assert_eq!(text, "{\"frame\":1,\"tracks\":[],\"capture_ms\":0.0,\"emit_ms\":2.5,\"latency_ms\":2.5}\n{\"frame\":2,\"tracks\":[]}\n");
//! let back = parse_jsonl(&text, Path::new("<memory>")).unwrap();
//! assert_eq!(back[1], FrameRecord::new(2, vec![]));
//! ```

use crate::error::{Error, Location, Result};
use crate::io::atomic::AtomicFile;
use crate::io::text::{is_blank, numbered_lines, read_text};
use crate::types::Track;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

/// One frame's output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameRecord {
    /// Frame number, as the source numbers frames.
    pub frame: u32,
    /// The tracks output for this frame.
    pub tracks: Vec<Track>,
    /// When the frame was captured, ms since the stream started.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub capture_ms: Option<f64>,
    /// When this frame's tracks were emitted, ms since the stream started.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub emit_ms: Option<f64>,
    /// Emit minus capture time, ms.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub latency_ms: Option<f64>,
}

impl FrameRecord {
    /// A record without timing.
    pub fn new(frame: u32, tracks: Vec<Track>) -> Self {
        FrameRecord {
            frame,
            tracks,
            capture_ms: None,
            emit_ms: None,
            latency_ms: None,
        }
    }
}

/// Writes [`FrameRecord`]s one per line.
#[derive(Debug)]
pub struct JsonlWriter<W: Write> {
    out: W,
    name: PathBuf,
    flush_lines: bool,
    line: Vec<u8>,
}

impl<W: Write> JsonlWriter<W> {
    /// Writes to `out`, flushing after every line; `name` names the destination in errors.
    pub fn new(out: W, name: impl Into<PathBuf>) -> Self {
        JsonlWriter {
            out,
            name: name.into(),
            flush_lines: true,
            line: Vec::with_capacity(4096),
        }
    }

    /// Whether every line is flushed at once (the default; turn off for files nobody reads live).
    pub fn flush_each_line(mut self, yes: bool) -> Self {
        self.flush_lines = yes;
        self
    }

    /// Writes one record as one line. Non-finite numbers (which JSON cannot hold) are an error.
    pub fn write(&mut self, rec: &FrameRecord) -> Result<()> {
        check_finite(rec).map_err(|m| Error::invalid(Location::file(&self.name), m))?;
        self.line.clear();
        serde_json::to_writer(&mut self.line, rec)
            .map_err(|e| Error::caused(self.name.display().to_string(), e))?;
        self.line.push(b'\n');
        // One write per line, so concurrent readers of a pipe never see half a record.
        self.out
            .write_all(&self.line)
            .map_err(|e| Error::io(&self.name, e))?;
        if self.flush_lines {
            self.out.flush().map_err(|e| Error::io(&self.name, e))?;
        }
        Ok(())
    }

    /// The underlying writer (flushed).
    pub fn into_inner(mut self) -> W {
        let _ = self.out.flush();
        self.out
    }
}

impl JsonlWriter<std::io::Stdout> {
    /// Streams to standard output, one flushed line per frame.
    pub fn stdout() -> Self {
        JsonlWriter::new(std::io::stdout(), "<stdout>")
    }
}

impl JsonlWriter<AtomicFile> {
    /// Writes the file `path` atomically: it appears, complete, at [`finish`](Self::finish).
    pub fn create(path: &Path) -> Result<Self> {
        Ok(JsonlWriter::new(AtomicFile::create(path)?, path).flush_each_line(false))
    }

    /// Completes the file (renames it into place). Dropping the writer instead leaves no file.
    pub fn finish(self) -> Result<()> {
        self.out.commit()
    }
}

fn check_finite(rec: &FrameRecord) -> std::result::Result<(), String> {
    for t in &rec.tracks {
        if !(t.bbox.xyxy().iter().all(|v| v.is_finite()) && t.score.is_finite()) {
            return Err(format!(
                "frame {}: track {} has a NaN or infinite box or score (JSON cannot hold it)",
                rec.frame, t.id
            ));
        }
    }
    for v in [rec.capture_ms, rec.emit_ms, rec.latency_ms]
        .into_iter()
        .flatten()
    {
        if !v.is_finite() {
            return Err(format!(
                "frame {}: a timing field is NaN or infinite",
                rec.frame
            ));
        }
    }
    Ok(())
}

/// Parses JSON Lines frame records; blank lines are skipped. `path` names the source in errors.
pub fn parse_jsonl(text: &str, path: &Path) -> Result<Vec<FrameRecord>> {
    let mut out = Vec::new();
    for (line_no, line) in numbered_lines(text) {
        if is_blank(line) {
            continue;
        }
        let rec: FrameRecord = serde_json::from_str(line).map_err(|e| {
            Error::invalid(
                Location::line(path, line_no),
                format!("expected a frame record {{\"frame\": N, \"tracks\": [...]}}: {e}"),
            )
        })?;
        out.push(rec);
    }
    Ok(out)
}

/// Reads a JSON Lines file of frame records.
pub fn read_jsonl(path: &Path) -> Result<Vec<FrameRecord>> {
    let text = read_text(path)?;
    parse_jsonl(&text, path)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::BBox;
    use crate::types::TrackState;

    #[test]
    fn round_trip_and_errors() {
        let t = Track {
            id: 3,
            bbox: BBox::new(1.5, 2.0, 10.25, 20.0),
            score: 0.75,
            class: 0,
            state: TrackState::Tracked,
            age: 4,
            hits: 3,
            time_since_update: 0,
            det_index: None,
        };
        let recs = vec![
            FrameRecord {
                frame: 1,
                tracks: vec![t.clone()],
                capture_ms: Some(1.0 / 3.0),
                emit_ms: None,
                latency_ms: None,
            },
            FrameRecord::new(2, vec![]),
        ];
        let mut w = JsonlWriter::new(Vec::new(), "mem");
        for r in &recs {
            w.write(r).unwrap();
        }
        let text = String::from_utf8(w.into_inner()).unwrap();
        assert_eq!(parse_jsonl(&text, Path::new("mem")).unwrap(), recs);
        let e = parse_jsonl(
            "{\"frame\":1,\"tracks\":[]}\n{\"frame\":-1}\n",
            Path::new("x.jsonl"),
        )
        .unwrap_err()
        .to_string();
        assert!(e.starts_with("x.jsonl:2: expected a frame record"), "{e}");
        let mut bad = t;
        bad.score = f64::NAN;
        let mut w = JsonlWriter::new(Vec::new(), "mem");
        let e = w
            .write(&FrameRecord::new(5, vec![bad]))
            .unwrap_err()
            .to_string();
        assert!(e.contains("frame 5: track 3 has a NaN"), "{e}");
    }
}
