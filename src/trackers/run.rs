//! Running a tracker over a sequence of detections: a tracker chosen by name with its parameters
//! ([`TrackerSetup`]), a sequence's detections and metadata ([`Sequence`], [`read_split_sequences`]), the
//! frame loop ([`run_sequence`]) and the output filter the reference drivers apply to its rows
//! ([`OutputFilter`]). `kestrel track --dets / --mot-dir` and the reference tests run this one path.
//!
//! ```
//! use kestrel::io::mot::{DetOptions, parse_detections};
//! use kestrel::trackers::{OutputFilter, Sequence, TrackerKind, TrackerSetup, run_sequence};
//! use std::path::Path;
//! let text = "1,-1,10,10,20,40,0.9\n2,-1,11,10,20,40,0.9\n3,-1,12,10,20,40,0.9\n";
//! let dets = parse_detections(text, Path::new("det.txt"), &DetOptions::default()).unwrap();
//! let mut setup = TrackerSetup::new(TrackerKind::Sort);
//! setup.set.push("min_hits=1".into());
//! let cfg = setup.config(None).unwrap();
//! let run = run_sequence(&cfg, &Sequence::new("S", dets, None), None, &OutputFilter::default(), &mut || {});
//! assert_eq!((run.frames, run.tracks, run.rows.len()), (3, 1, 3));
//! assert_eq!(run.rows[2].frame, 3);
//! ```

use super::cmc::CameraMotion;
use super::params::split_assignment;
use super::{TrackerConfig, TrackerKind};
use crate::error::{Error, Location, Result};
use crate::flow::Transform;
use crate::geometry::BBox;
use crate::io::mot::{DetOptions, FrameDets, MotRow, read_detections};
use crate::io::seqinfo::SeqInfo;
use crate::types::Track;
use std::collections::HashSet;
use std::ops::RangeInclusive;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// A tracker chosen by name and set up as `kestrel track` sets it up: the kind's defaults, then the
/// sequence's frame rate, then a TOML file, then `key=value` settings, then a fixed frame rate (later
/// wins).
#[derive(Debug, Clone, PartialEq)]
pub struct TrackerSetup {
    /// Which tracker.
    pub kind: TrackerKind,
    /// A TOML file of parameters (`key = value`, optionally under a `[<tracker>]` table).
    pub config_file: Option<PathBuf>,
    /// `key=value` settings, applied in order after the file.
    pub set: Vec<String>,
    /// A frame rate that overrides the sequence's and any setting (a video's known rate).
    pub frame_rate: Option<f64>,
}

impl TrackerSetup {
    /// The kind with its defaults.
    pub fn new(kind: TrackerKind) -> Self {
        TrackerSetup {
            kind,
            config_file: None,
            set: Vec::new(),
            frame_rate: None,
        }
    }

    /// The parameters for a sequence whose metadata gives `seq_frame_rate`; an unknown key or a bad value
    /// is an error naming it (and the file).
    pub fn config(&self, seq_frame_rate: Option<f64>) -> Result<TrackerConfig> {
        self.config_from(TrackerConfig::defaults(self.kind), seq_frame_rate)
    }

    /// [`TrackerSetup::config`] starting from other defaults than the kind's own (for example
    /// [`crate::trackers::kitti::kitti_defaults`], the settings for 10 Hz driving sequences).
    pub fn config_from(
        &self,
        mut cfg: TrackerConfig,
        seq_frame_rate: Option<f64>,
    ) -> Result<TrackerConfig> {
        if let Some(fps) = seq_frame_rate {
            cfg.set_frame_rate(fps);
        }
        if let Some(path) = &self.config_file {
            cfg.apply_toml_file(path)?;
        }
        for s in &self.set {
            let (k, v) = split_assignment(s)?;
            cfg.set(k, v)?;
        }
        if let Some(fps) = self.frame_rate {
            if !(fps.is_finite() && fps > 0.0) {
                return Err(Error::config(format!(
                    "the frame rate must be a positive number, found {fps}"
                )));
            }
            cfg.set_frame_rate(fps);
        }
        Ok(cfg)
    }
}

/// The filter the reference drivers apply to a tracker's output rows (OC-SORT's and SORT's MOT17 drivers:
/// area > 100, not w / h > 1.6). A box is kept when both hold; `None` leaves a test out.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct OutputFilter {
    /// Keep `w * h > min_area`.
    pub min_area: Option<f64>,
    /// Keep `!(w / h > max_aspect)`.
    pub max_aspect: Option<f64>,
}

impl OutputFilter {
    /// Whether a box passes, with the drivers' comparisons (`>`, and `not w / h > r`).
    ///
    /// ```
    /// use kestrel::{BBox, trackers::OutputFilter};
    /// let f = OutputFilter { min_area: Some(100.0), max_aspect: Some(1.6) };
    /// assert!(f.keep(&BBox::from_tlwh(0.0, 0.0, 10.0, 20.0)));
    /// assert!(!f.keep(&BBox::from_tlwh(0.0, 0.0, 10.0, 10.0))); // area 100 is not > 100
    /// assert!(!f.keep(&BBox::from_tlwh(0.0, 0.0, 40.0, 20.0))); // 2 > 1.6
    /// assert!(f.keep(&BBox::from_tlwh(0.0, 0.0, 32.0, 20.0))); // 1.6 is not > 1.6
    /// ```
    pub fn keep(&self, b: &BBox) -> bool {
        let [_, _, w, h] = b.tlwh();
        // `not w / h > r`, so a NaN ratio is kept as the drivers keep it.
        let too_wide =
            |r: f64| matches!((w / h).partial_cmp(&r), Some(std::cmp::Ordering::Greater));
        self.min_area.is_none_or(|a| w * h > a) && self.max_aspect.is_none_or(|r| !too_wide(r))
    }
}

/// One sequence to track: its detections and what its metadata says.
#[derive(Debug, Clone)]
pub struct Sequence {
    /// Name (for messages and result files).
    pub name: String,
    /// Detections, grouped by frame.
    pub dets: FrameDets,
    /// Frame rate from the sequence's `seqinfo.ini`, if known.
    pub frame_rate: Option<f64>,
    /// Last frame to run: `seqLength` when known, and at least the last detection frame.
    pub last_frame: u32,
}

impl Sequence {
    /// A sequence of `dets`, with the frame rate and length of `info` when given.
    pub fn new(name: impl Into<String>, dets: FrameDets, info: Option<&SeqInfo>) -> Self {
        Sequence {
            name: name.into(),
            last_frame: info.map_or(0, |i| i.seq_length).max(dets.last_frame),
            frame_rate: info.map(|i| i.frame_rate),
            dets,
        }
    }

    /// Reads a detection file, with the sequence's `seqinfo.ini` when given; detections past its
    /// `seqLength` are refused (their tracks would be results the evaluation rejects). A `.npy` file is
    /// read as DeepSORT's detections with appearance features ([`crate::io::npy`]; `opts` do not apply).
    pub fn read(dets: &Path, seqinfo: Option<&Path>, opts: &DetOptions) -> Result<Sequence> {
        let info = seqinfo.map(SeqInfo::read).transpose()?;
        let d = if crate::io::npy::is_npy_path(dets) {
            crate::io::npy::read_npy_detections(dets, &Default::default())?.dets
        } else {
            read_detections(dets, opts)?
        };
        if let (Some(i), Some(p)) = (&info, seqinfo) {
            check_within_sequence(dets, &d, i, p)?;
        }
        Ok(Sequence::new(dets.display().to_string(), d, info.as_ref()))
    }

    /// The frames fed to the tracker: from `start` (default: the first frame holding a detection, as the
    /// reference evaluations of ByteTrack and OC-SORT do) to [`Sequence::last_frame`].
    pub fn frames(&self, start: Option<u32>) -> RangeInclusive<u32> {
        let first = start.unwrap_or(if self.dets.is_empty() {
            1
        } else {
            self.dets.first_frame
        });
        first.max(1)..=self.last_frame
    }
}

/// Every sequence of a MOTChallenge split folder (sorted by name), with the detection file `det_name` of
/// each (`<SEQ>/det/<det_name>`, which every sequence must have) and its `seqinfo.ini`.
pub fn read_split_sequences(
    root: &Path,
    det_name: &str,
    opts: &DetOptions,
) -> Result<Vec<Sequence>> {
    let mut out = Vec::new();
    for seq in crate::io::layout::read_split(root)? {
        let path = seq.det_path(det_name);
        if !path.is_file() {
            return Err(Error::invalid(
                Location::file(&path),
                format!("no detection file `{det_name}`; every sequence of the split needs one"),
            ));
        }
        let d = read_detections(&path, opts)?;
        check_within_sequence(&path, &d, &seq.info, &seq.dir.join("seqinfo.ini"))?;
        out.push(Sequence::new(seq.name.clone(), d, Some(&seq.info)));
    }
    Ok(out)
}

/// Refuses detections past the sequence's `seqLength`, naming both files.
fn check_within_sequence(
    dets_path: &Path,
    dets: &FrameDets,
    info: &SeqInfo,
    info_path: &Path,
) -> Result<()> {
    if !dets.is_empty() && dets.last_frame > info.seq_length {
        return Err(Error::invalid(
            Location::file(dets_path),
            format!(
                "detections up to frame {}, past seqLength={} of {} (frames are 1..=seqLength)",
                dets.last_frame,
                info.seq_length,
                info_path.display()
            ),
        ));
    }
    Ok(())
}

/// Result rows gathered frame by frame from a tracker's output: MOTChallenge rows of the tracks whose box
/// passes the filter, their distinct ids counted. The one place tracks become result rows, for
/// [`run_sequence`] and for the video / frames pipelines of `kestrel track`.
#[derive(Debug, Clone, Default)]
pub struct ResultRows {
    filter: OutputFilter,
    shift: f64,
    rows: Vec<MotRow>,
    ids: HashSet<u64>,
}

impl ResultRows {
    /// Rows of the boxes `filter` keeps, moved by `shift` pixels in x and y (1 turns a detector's 0-based
    /// boxes into MOTChallenge's 1-based pixels; 0 keeps a detection file's own convention).
    pub fn new(filter: OutputFilter, shift: f64) -> Self {
        ResultRows {
            filter,
            shift,
            ..Default::default()
        }
    }

    /// Adds frame `frame`'s (1-based) tracks; the confidence column is what `cfg` reports
    /// ([`TrackerConfig::result_conf`]), or the track's score without a config (the look-back trackers).
    pub fn push(&mut self, frame: u32, tracks: &[Track], cfg: Option<&TrackerConfig>) {
        for t in tracks {
            // Unshifted boxes are kept bit for bit (a tlwh round trip may move the last bit).
            let b = if self.shift == 0.0 {
                t.bbox
            } else {
                let [x, y, w, h] = t.bbox.tlwh();
                BBox::from_tlwh(x + self.shift, y + self.shift, w, h)
            };
            if !self.filter.keep(&b) {
                continue;
            }
            self.ids.insert(t.id);
            let conf = cfg.map_or(t.score, |c| c.result_conf(t));
            let mut row = MotRow::result(frame, t.id as i64, b, conf);
            if cfg.is_some_and(TrackerConfig::is_per_class) {
                row.class = t.class;
            }
            self.rows.push(row);
        }
    }

    /// The rows so far.
    pub fn rows(&self) -> &[MotRow] {
        &self.rows
    }

    /// Distinct track ids among the rows.
    pub fn tracks(&self) -> u64 {
        self.ids.len() as u64
    }

    /// The rows, in the order added.
    pub fn into_rows(self) -> Vec<MotRow> {
        self.rows
    }
}

/// What [`run_sequence`] produced and measured.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SequenceRun {
    /// The result rows that pass the filter, frame by frame in the tracker's output order (1-based
    /// frames, the boxes as the tracker gives them; the confidence column as
    /// [`TrackerConfig::result_conf`] gives it).
    pub rows: Vec<MotRow>,
    /// Frames fed to the tracker.
    pub frames: u64,
    /// Distinct track ids among the rows.
    pub tracks: u64,
    /// Time inside the tracker's `update` calls only (association throughput; no file I/O).
    pub assoc: Duration,
}

/// Tracks one sequence with a fresh tracker of `cfg`: frames [`Sequence::frames`]`(start)`, each
/// frame's tracks as result rows ([`ResultRows`]), kept when `filter` passes their box; `on_frame` is
/// called after every frame (a progress bar).
pub fn run_sequence(
    cfg: &TrackerConfig,
    seq: &Sequence,
    start: Option<u32>,
    filter: &OutputFilter,
    on_frame: &mut dyn FnMut(),
) -> SequenceRun {
    let Ok(run) = run_frames(cfg, seq, start, filter, on_frame, |_| {
        Ok::<_, std::convert::Infallible>(None)
    });
    run
}

/// [`run_sequence`] with the camera motion of every update from `motion` (BoT-SORT's GMC files, or flow on
/// the frames; see [`super::cmc`]), given to trackers that compensate it. The time to estimate the motion
/// is not association time. Fails when the motion source does (a frame that cannot be read).
pub fn run_sequence_with_motion(
    cfg: &TrackerConfig,
    seq: &Sequence,
    start: Option<u32>,
    filter: &OutputFilter,
    motion: &mut CameraMotion,
    on_frame: &mut dyn FnMut(),
) -> Result<SequenceRun> {
    if motion.is_none() {
        return Ok(run_sequence(cfg, seq, start, filter, on_frame));
    }
    run_frames(cfg, seq, start, filter, on_frame, |frame| {
        motion.next_warp(frame).map(Some)
    })
}

/// The frame loop of [`run_sequence`], with `warp(frame)` the camera motion of each update (`None`: a plain
/// update).
fn run_frames<E>(
    cfg: &TrackerConfig,
    seq: &Sequence,
    start: Option<u32>,
    filter: &OutputFilter,
    on_frame: &mut dyn FnMut(),
    mut warp: impl FnMut(u32) -> std::result::Result<Option<Transform>, E>,
) -> std::result::Result<SequenceRun, E> {
    let mut tracker = cfg.build();
    let mut rows = ResultRows::new(*filter, 0.0);
    let (mut frames, mut assoc) = (0, Duration::ZERO);
    for frame in seq.frames(start) {
        let dets = seq.dets.get(frame);
        let w = warp(frame)?;
        let t0 = Instant::now();
        let tracks = match &w {
            Some(w) => tracker.update_with_motion(dets, w),
            None => tracker.update(dets),
        };
        assoc += t0.elapsed();
        frames += 1;
        rows.push(frame, tracks, Some(cfg));
        on_frame();
    }
    Ok(SequenceRun {
        frames,
        tracks: rows.tracks(),
        rows: rows.into_rows(),
        assoc,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::mot::parse_detections;

    fn dets(text: &str) -> FrameDets {
        parse_detections(text, Path::new("det.txt"), &DetOptions::default()).unwrap()
    }

    #[test]
    fn setup_layers_later_wins() {
        let mut s = TrackerSetup::new(TrackerKind::ByteTrack);
        s.set = vec!["track_thresh=0.6".into(), "track_thresh=0.7".into()];
        let TrackerConfig::ByteTrack(p) = s.config(Some(14.0)).unwrap() else {
            panic!("bytetrack");
        };
        assert_eq!((p.track_thresh, p.frame_rate), (0.7, 14.0));
        s.frame_rate = Some(25.0);
        let TrackerConfig::ByteTrack(p) = s.config(Some(14.0)).unwrap() else {
            panic!("bytetrack");
        };
        assert_eq!(p.frame_rate, 25.0);
        s.frame_rate = Some(0.0);
        assert!(s.config(None).is_err());
        s.frame_rate = None;
        s.set = vec!["track_tresh=1".into()];
        let e = s.config(None).unwrap_err().to_string();
        assert!(e.contains("unknown parameter `track_tresh`"), "{e}");
    }

    /// Frames 2..=5 (the first detection is in frame 2, seqLength 5): 4 frames run; SORT with
    /// min_hits 1 reports the one object from its first frame while it is seen (frames 2 and 3), then
    /// nothing. Its frame-2 box is the detection (area 800); in frame 3 the Kalman update takes the area
    /// almost to the detected 1,200 (the area's velocity is nearly unknown), so `min_area` 1,000 keeps
    /// frame 3 only.
    #[test]
    fn frames_rows_and_filter() {
        let info = SeqInfo {
            name: "S".into(),
            im_dir: "img1".into(),
            frame_rate: 30.0,
            seq_length: 5,
            im_width: 640,
            im_height: 480,
            im_ext: ".jpg".into(),
        };
        let seq = Sequence::new(
            "S",
            dets("2,-1,10,10,20,40,0.9\n3,-1,10,10,30,40,0.9\n"),
            Some(&info),
        );
        assert_eq!(seq.frames(None), 2..=5);
        assert_eq!(seq.frames(Some(0)), 1..=5);
        let mut setup = TrackerSetup::new(TrackerKind::Sort);
        setup.set.push("min_hits=1".into());
        let cfg = setup.config(None).unwrap();
        let mut calls = 0;
        let all = run_sequence(&cfg, &seq, None, &OutputFilter::default(), &mut || {
            calls += 1
        });
        assert_eq!(calls, 4);
        assert_eq!((all.frames, all.tracks), (4, 1));
        let frames: Vec<u32> = all.rows.iter().map(|r| r.frame).collect();
        assert_eq!(frames, [2, 3]);
        assert!(all.rows.iter().all(|r| r.conf == 1.0 && r.id == 1));
        // The area's Kalman gain: predicted variance 10 + 10,000 (its velocity) + 1 (process noise)
        // against the measurement's 10 (SORT's P, Q and R).
        let [_, _, w, h] = all.rows[1].bbox.tlwh();
        let area = 800.0 + 400.0 * 10011.0 / 10021.0;
        assert!(
            (w * h - area).abs() < 1e-6,
            "{w} x {h} = {} vs {area}",
            w * h
        );
        let filter = OutputFilter {
            min_area: Some(1000.0),
            max_aspect: None,
        };
        let kept = run_sequence(&cfg, &seq, None, &filter, &mut || {});
        assert_eq!(kept.rows, all.rows[1..]);
        assert_eq!(kept.tracks, 1);
    }
}
