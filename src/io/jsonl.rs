//! JSON Lines: one JSON object per processed frame, for streaming tracks to another process.
//!
//! ```text
//! {"frame":1,"tracks":[{"id":1,"bbox":{"x1":10.0,"y1":20.0,"x2":40.0,"y2":80.0},"score":0.9,"class":0,"state":"Tracked","age":1,"hits":1,"time_since_update":0}],"capture_ms":0.0,"emit_ms":3.2,"latency_ms":3.2}
//! ```
//!
//! `frame` is the frame number as the source numbers it (1-based for MOTChallenge), `tracks` the
//! tracks output for that frame (fields of [`Track`]; the box as corners), and the optional timing
//! fields are milliseconds since the start of the stream: when the frame was captured, when its tracks
//! were emitted, and the difference. Absent timing fields are omitted from the line. With
//! [`FrameRecord::ttc`] (`kestrel track --ttc`) every track also has `"ttc_s"` (seconds to collision,
//! `null` while there is no estimate yet or the scale holds) and `"ratio"` (the scale ratio
//! `s_t / s_{t-1}`, `null` without an estimate), see [`TrackTtc`].
//!
//! Numbers are written as the shortest text that reads back to the same `f64`; a box computed as
//! `126.938301 + 0.0` can still be `126.93830100000001` that way, so a writer given
//! [`JsonlWriter::decimals`] rounds box corners, scores and the TTC fields to that many decimals (as `kestrel track
//! --decimals` does for its result rows) and the timing fields to 3 (microseconds), and the line reads
//! `126.94`.
//!
//! [`JsonlWriter::stdout`] writes and flushes line by line, so a consumer reading the pipe sees each
//! frame as soon as it is done; [`JsonlWriter::create`] writes a file atomically (visible once
//! [`finish`](JsonlWriter::finish)ed).
//!
//! ```
//! use kestrel::io::jsonl::{FrameRecord, JsonlWriter, parse_jsonl};
//! use std::path::Path;
//! let mut w = JsonlWriter::new(Vec::new(), "<memory>");
//! w.write(&FrameRecord { frame: 1, tracks: vec![], capture_ms: Some(0.0), emit_ms: Some(2.5), latency_ms: Some(2.5), ttc: None })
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
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(from = "RawRecord")]
pub struct FrameRecord {
    /// Frame number, as the source numbers frames.
    pub frame: u32,
    /// The tracks output for this frame.
    pub tracks: Vec<Track>,
    /// When the frame was captured, ms since the stream started.
    pub capture_ms: Option<f64>,
    /// When this frame's tracks were emitted, ms since the stream started.
    pub emit_ms: Option<f64>,
    /// Emit minus capture time, ms.
    pub latency_ms: Option<f64>,
    /// Time to collision of each track (`kestrel track --ttc`), `ttc[i]` for `tracks[i]`: written as the
    /// track's `ttc_s` and `ratio` fields. `None`: no such fields (also what a line whose frame has no
    /// tracks reads back as).
    pub ttc: Option<Vec<TrackTtc>>,
}

/// A track's time to collision in a JSON line ([`crate::ttc::OnlineTtc`]'s estimate for its frame).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TrackTtc {
    /// Seconds to collision: positive approaching, negative receding; `null` (`None`) while the track
    /// has no estimate yet, and when its scale holds exactly (an infinite TTC, which JSON cannot hold;
    /// `ratio` is then 1).
    pub ttc_s: Option<f64>,
    /// The smoothed scale ratio `n = s_t / s_{t-1}` (> 1 approaching); `null` while there is no estimate.
    pub ratio: Option<f64>,
}

impl TrackTtc {
    /// The fields of an estimate (`None`: no estimate yet).
    pub fn of(estimate: Option<&crate::ttc::TtcEstimate>) -> Self {
        TrackTtc {
            ttc_s: estimate.map(|e| e.ttc).filter(|t| t.is_finite()),
            ratio: estimate.map(|e| e.ratio),
        }
    }
}

/// The layout of a line: the record's fields, each track with its TTC fields when there are any. Borrowed,
/// so the rounding writer's copy and the plain writer share it.
#[derive(Serialize)]
struct RecordRef<'a> {
    frame: u32,
    tracks: TracksRef<'a>,
    #[serde(skip_serializing_if = "Option::is_none")]
    capture_ms: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    emit_ms: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    latency_ms: Option<f64>,
}

/// The tracks of a line, with their TTC fields when `ttc` is given.
struct TracksRef<'a> {
    tracks: &'a [Track],
    ttc: Option<&'a [TrackTtc]>,
}

/// A track followed by its TTC fields.
#[derive(Serialize)]
struct TrackWithTtc<'a> {
    #[serde(flatten)]
    track: &'a Track,
    ttc_s: Option<f64>,
    ratio: Option<f64>,
}

impl Serialize for TracksRef<'_> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        use serde::ser::SerializeSeq;
        let mut seq = s.serialize_seq(Some(self.tracks.len()))?;
        match self.ttc {
            None => {
                for t in self.tracks {
                    seq.serialize_element(t)?;
                }
            }
            Some(ttc) => {
                for (t, x) in self.tracks.iter().zip(ttc) {
                    seq.serialize_element(&TrackWithTtc {
                        track: t,
                        ttc_s: x.ttc_s,
                        ratio: x.ratio,
                    })?;
                }
            }
        }
        seq.end()
    }
}

impl Serialize for FrameRecord {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        RecordRef {
            frame: self.frame,
            tracks: TracksRef {
                tracks: &self.tracks,
                ttc: self.ttc.as_deref(),
            },
            capture_ms: self.capture_ms,
            emit_ms: self.emit_ms,
            latency_ms: self.latency_ms,
        }
        .serialize(s)
    }
}

/// A line as read: tracks with their optional TTC fields.
#[derive(Deserialize)]
struct RawRecord {
    frame: u32,
    tracks: Vec<RawTrack>,
    #[serde(default)]
    capture_ms: Option<f64>,
    #[serde(default)]
    emit_ms: Option<f64>,
    #[serde(default)]
    latency_ms: Option<f64>,
}

#[derive(Deserialize)]
struct RawTrack {
    #[serde(flatten)]
    track: Track,
    /// `Some(None)`: the field is there, `null`.
    #[serde(default, deserialize_with = "present")]
    ttc_s: Option<Option<f64>>,
    #[serde(default, deserialize_with = "present")]
    ratio: Option<Option<f64>>,
}

/// A field that is present (`null` included), as `Some`.
fn present<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> std::result::Result<Option<Option<f64>>, D::Error> {
    Option::<f64>::deserialize(d).map(Some)
}

impl From<RawRecord> for FrameRecord {
    fn from(r: RawRecord) -> Self {
        let has_ttc = r
            .tracks
            .iter()
            .any(|t| t.ttc_s.is_some() || t.ratio.is_some());
        let ttc = has_ttc.then(|| {
            r.tracks
                .iter()
                .map(|t| TrackTtc {
                    ttc_s: t.ttc_s.flatten(),
                    ratio: t.ratio.flatten(),
                })
                .collect()
        });
        FrameRecord {
            frame: r.frame,
            tracks: r.tracks.into_iter().map(|t| t.track).collect(),
            capture_ms: r.capture_ms,
            emit_ms: r.emit_ms,
            latency_ms: r.latency_ms,
            ttc,
        }
    }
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
            ttc: None,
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
    decimals: Option<u32>,
    rounded: Vec<Track>,
    rounded_ttc: Vec<TrackTtc>,
}

/// The decimals of the timing fields of a rounding writer: microseconds.
const TIME_DECIMALS: u32 = 3;

/// `v` rounded to `d` decimals, as the nearest `f64` to the decimal number (so that its shortest text has
/// at most `d` decimals); `v` itself when `d` is 16 or more (an `f64` holds about 16 significant digits)
/// or the product would overflow. `-0.0` becomes `0.0`.
fn round_decimals(v: f64, d: u32) -> f64 {
    if d >= 16 {
        return v;
    }
    let scale = 10f64.powi(d as i32);
    let r = (v * scale).round() / scale;
    if !r.is_finite() {
        v
    } else if r == 0.0 {
        0.0
    } else {
        r
    }
}

impl<W: Write> JsonlWriter<W> {
    /// Writes to `out`, flushing after every line; `name` names the destination in errors.
    pub fn new(out: W, name: impl Into<PathBuf>) -> Self {
        JsonlWriter {
            out,
            name: name.into(),
            flush_lines: true,
            line: Vec::with_capacity(4096),
            decimals: None,
            rounded: Vec::new(),
            rounded_ttc: Vec::new(),
        }
    }

    /// Rounds box corners, scores and TTC fields to `decimals` decimals and the timing fields to 3 (`None`, the
    /// default: every number as computed, in its shortest round-trip text).
    ///
    /// ```
    /// use kestrel::io::jsonl::{FrameRecord, JsonlWriter};
    /// use kestrel::types::{Track, TrackState};
    /// let t = Track { id: 1, bbox: kestrel::BBox::new(126.93830100000001, 20.0, 140.125, 80.5), score: 0.912345,
    ///     class: 0, state: TrackState::Tracked, age: 1, hits: 1, time_since_update: 0, det_index: None };
    /// let rec = FrameRecord { frame: 1, tracks: vec![t], capture_ms: Some(0.1 + 0.2), emit_ms: None, latency_ms: None,
    ///     ttc: None };
    /// let mut w = JsonlWriter::new(Vec::new(), "<memory>").decimals(Some(2));
    /// w.write(&rec).unwrap();
    /// let line = String::from_utf8(w.into_inner()).unwrap();
    /// assert!(line.contains(r#""bbox":{"x1":126.94,"y1":20.0,"x2":140.13,"y2":80.5},"score":0.91"#), "{line}");
    /// assert!(line.contains(r#""capture_ms":0.3}"#), "{line}");
    /// ```
    pub fn decimals(mut self, decimals: Option<u32>) -> Self {
        self.decimals = decimals;
        self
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
        let written = match self.decimals {
            None => serde_json::to_writer(&mut self.line, rec),
            Some(d) => {
                // A rounded copy of the tracks in a buffer kept between lines (a `Track` owns no heap
                // memory, so a warm writer does not allocate here).
                self.rounded.clear();
                self.rounded.extend(rec.tracks.iter().map(|t| {
                    let mut r = t.clone();
                    let b = &mut r.bbox;
                    for v in [&mut b.x1, &mut b.y1, &mut b.x2, &mut b.y2, &mut r.score] {
                        *v = round_decimals(*v, d);
                    }
                    r
                }));
                let time = |v: Option<f64>| v.map(|v| round_decimals(v, TIME_DECIMALS));
                let ttc = rec.ttc.as_deref().map(|ttc| {
                    self.rounded_ttc.clear();
                    self.rounded_ttc.extend(ttc.iter().map(|x| TrackTtc {
                        ttc_s: x.ttc_s.map(|v| round_decimals(v, d)),
                        ratio: x.ratio.map(|v| round_decimals(v, d)),
                    }));
                    &self.rounded_ttc[..]
                });
                let rounded = RecordRef {
                    frame: rec.frame,
                    tracks: TracksRef {
                        tracks: &self.rounded,
                        ttc,
                    },
                    capture_ms: time(rec.capture_ms),
                    emit_ms: time(rec.emit_ms),
                    latency_ms: time(rec.latency_ms),
                };
                serde_json::to_writer(&mut self.line, &rounded)
            }
        };
        written.map_err(|e| Error::caused(self.name.display().to_string(), e))?;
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
    if let Some(ttc) = &rec.ttc {
        if ttc.len() != rec.tracks.len() {
            return Err(format!(
                "frame {}: {} TTC entries for {} tracks (one per track)",
                rec.frame,
                ttc.len(),
                rec.tracks.len()
            ));
        }
        if let Some((t, _)) = rec.tracks.iter().zip(ttc).find(|(_, x)| {
            !(x.ttc_s.is_none_or(f64::is_finite) && x.ratio.is_none_or(f64::is_finite))
        }) {
            return Err(format!(
                "frame {}: track {} has a NaN or infinite ttc_s or ratio (JSON cannot hold it; write                  None)",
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
                ttc: None,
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

    /// The issue's noisy coordinate, and values whose rounding needs care: halves, negatives that round to
    /// zero, and a rounded writer's lines reading back as the rounded record of an unrounded writer.
    #[test]
    fn rounding_writer_prints_no_float_noise() {
        assert_eq!(round_decimals(126.93830100000001, 6), 126.938301);
        assert_eq!(round_decimals(126.93830100000001, 2), 126.94);
        assert_eq!(round_decimals(2.675, 2), 2.68); // 2.675 x 100 is 267.5 after rounding, and halves round away from zero
        assert_eq!(round_decimals(-0.001, 2).to_bits(), 0.0f64.to_bits());
        assert_eq!(round_decimals(1e300, 4), 1e300);
        assert_eq!(round_decimals(0.1 + 0.2, 17), 0.1 + 0.2);
        let t = Track {
            id: 7,
            bbox: BBox::new(126.93830100000001, 0.1 + 0.2, 99.999999, -0.0004),
            score: 0.8765432,
            class: 2,
            state: TrackState::Lost,
            age: 9,
            hits: 5,
            time_since_update: 1,
            det_index: None,
        };
        let rec = FrameRecord {
            frame: 12,
            tracks: vec![t.clone(), t],
            capture_ms: Some(10.0 / 3.0),
            emit_ms: Some(0.1 + 0.2),
            latency_ms: None,
            ttc: None,
        };
        let mut w = JsonlWriter::new(Vec::new(), "mem").decimals(Some(3));
        w.write(&rec).unwrap();
        w.write(&rec).unwrap();
        let text = String::from_utf8(w.into_inner()).unwrap();
        let track = r#"{"id":7,"bbox":{"x1":126.938,"y1":0.3,"x2":100.0,"y2":0.0},"score":0.877,"class":2,"state":"Lost","age":9,"hits":5,"time_since_update":1}"#;
        let line = format!(
            r#"{{"frame":12,"tracks":[{track},{track}],"capture_ms":3.333,"emit_ms":0.3}}"#
        );
        assert_eq!(text, format!("{line}\n{line}\n"));
        let back = parse_jsonl(&text, Path::new("mem")).unwrap();
        assert_eq!(back[0].tracks[0].bbox, BBox::new(126.938, 0.3, 100.0, 0.0));
        // Without decimals every number is written as computed.
        let mut w = JsonlWriter::new(Vec::new(), "mem");
        w.write(&rec).unwrap();
        let text = String::from_utf8(w.into_inner()).unwrap();
        assert!(
            text.contains("126.93830100000001") && text.contains("0.30000000000000004"),
            "{text}"
        );
    }

    /// TTC fields: after each track's own fields, `null` without an estimate, rounded like the boxes, read
    /// back into `ttc`; a line without them reads back as `ttc: None`.
    #[test]
    fn ttc_fields_per_track() {
        let t = |id| Track {
            id,
            bbox: BBox::new(0.0, 0.0, 10.0, 20.0),
            score: 0.5,
            class: 0,
            state: TrackState::Tracked,
            age: 1,
            hits: 1,
            time_since_update: 0,
            det_index: None,
        };
        let rec = FrameRecord {
            ttc: Some(vec![
                TrackTtc {
                    ttc_s: Some(1.0000000002),
                    ratio: Some(1.0999999),
                },
                TrackTtc::of(None),
            ]),
            ..FrameRecord::new(3, vec![t(1), t(2)])
        };
        let mut w = JsonlWriter::new(Vec::new(), "mem").decimals(Some(2));
        w.write(&rec).unwrap();
        let text = String::from_utf8(w.into_inner()).unwrap();
        let track = |id: u64, ttc: &str, ratio: &str| {
            format!(
                r#"{{"id":{id},"bbox":{{"x1":0.0,"y1":0.0,"x2":10.0,"y2":20.0}},"score":0.5,"class":0,"state":"Tracked","age":1,"hits":1,"time_since_update":0,"ttc_s":{ttc},"ratio":{ratio}}}"#
            )
        };
        let want = format!(
            "{{\"frame\":3,\"tracks\":[{},{}]}}\n",
            track(1, "1.0", "1.1"),
            track(2, "null", "null")
        );
        assert_eq!(text, want);
        let back = parse_jsonl(&text, Path::new("mem")).unwrap();
        assert_eq!(
            back[0].ttc,
            Some(vec![
                TrackTtc {
                    ttc_s: Some(1.0),
                    ratio: Some(1.1)
                },
                TrackTtc::default()
            ])
        );
        assert_eq!(back[0].tracks, rec.tracks);
        let plain = parse_jsonl("{\"frame\":1,\"tracks\":[]}", Path::new("mem")).unwrap();
        assert_eq!(plain[0].ttc, None);
        // An infinite TTC (constant scale) is written as null, with ratio 1.
        let flat = crate::ttc::TtcEstimate {
            frame: 3,
            ratio: 1.0,
            ttc: f64::INFINITY,
        };
        assert_eq!(
            TrackTtc::of(Some(&flat)),
            TrackTtc {
                ttc_s: None,
                ratio: Some(1.0)
            }
        );
        // One entry per track.
        let mut short = rec.clone();
        short.ttc.as_mut().unwrap().pop();
        let mut w = JsonlWriter::new(Vec::new(), "mem");
        let e = w.write(&short).unwrap_err().to_string();
        assert!(e.contains("frame 3: 1 TTC entries for 2 tracks"), "{e}");
    }
}
