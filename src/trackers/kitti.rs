//! Any tracker over the sequences of a KITTI seqmap, one run per class.
//!
//! KITTI evaluates each class on its own, and SORT-family trackers have no notion of class, so every class
//! of a sequence gets its own fresh tracker fed only that class's detections, on every frame `0..n`
//! (empty frames included: they age tracks out). The rows of all classes of a sequence go into one KITTI
//! tracking result file. Classes run in type-code order (Pedestrian, Car, Cyclist); when a sequence holds
//! several, each class's identities continue after the previous class's largest, so ids stay unique within
//! the file; with one class per run (one detection folder, as AB3DMOT's `pointrcnn_Car_val/`) they start
//! at 1.
//!
//! A row is the track's 2-D box and [`TrackerConfig::result_conf`] (the score for trackers that report
//! one), with KITTI's unknown values for the 3-D fields ([`KittiRow::from_2d`]); frames are 0-based.
//!
//! ```
//! use kestrel::io::kitti_dets::SequenceDetections;
//! use kestrel::trackers::kitti::{kitti_defaults, track_sequence};
//! use kestrel::trackers::TrackerKind;
//! use kestrel::{BBox, Detection};
//! let car = |x: f64| Detection::with_class(BBox::new(x, 100.0, x + 60.0, 140.0), 9.0, 2);
//! let seq = SequenceDetections {
//!     name: "0001".into(),
//!     n_frames: 3,
//!     frames: vec![vec![car(10.0)], vec![car(14.0)], vec![car(18.0)]],
//! };
//! let (rows, _) = track_sequence(&kitti_defaults(TrackerKind::CenterTrack), &seq);
//! assert_eq!(rows.len(), 3);
//! assert!(rows.iter().all(|r| r.id == 1 && r.class == "Car"));
//! ```

use super::{TrackerConfig, TrackerKind};
use crate::error::{Error, Location, Result};
use crate::io::atomic::create_output_dir;
use crate::io::kitti::{KittiRow, read_kitti_seqmap, write_kitti_with, write_kitti_with_column};
use crate::io::kitti_dets::{SequenceDetections, read_seqmap_detections, type_name};
use crate::io::mot::WriteOptions;
use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// KITTI's frame rate (10 Hz): what the trackers with a frame-rate parameter are set to.
pub const KITTI_FPS: f64 = 10.0;

/// A tracker's defaults for KITTI: the frame rate 10 Hz (ByteTrack's lost-track buffer: 10 frames), and
/// ByteTrack's and BoT-SORT's aspect-ratio output filter off (it drops boxes wider than 1.6 times their height: MOT17's
/// pedestrian rule, which would drop most cars).
pub fn kitti_defaults(kind: TrackerKind) -> TrackerConfig {
    let mut cfg = TrackerConfig::defaults(kind);
    cfg.set_frame_rate(KITTI_FPS);
    if let TrackerConfig::ByteTrack(p) = &mut cfg {
        p.aspect_ratio_thresh = f64::INFINITY;
    }
    if let TrackerConfig::BotSort(p) = &mut cfg {
        p.aspect_ratio_thresh = f64::INFINITY;
    }
    cfg
}

/// What a run did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct KittiRunStats {
    /// Sequences written.
    pub sequences: usize,
    /// Tracker updates (frames x classes).
    pub updates: u64,
    /// Result rows written.
    pub rows: u64,
    /// Distinct identities over all sequences.
    pub tracks: u64,
    /// Time inside the trackers' `update` calls.
    pub assoc: Duration,
}

/// Tracks one sequence, class by class; returns its rows (by class, then frame; a frame's rows in the
/// tracker's order) and what was measured.
pub fn track_sequence(
    cfg: &TrackerConfig,
    seq: &SequenceDetections,
) -> (Vec<KittiRow>, KittiRunStats) {
    let mut rows = Vec::new();
    let mut stats = KittiRunStats::default();
    let mut id_base = 0u64;
    let mut ids = HashSet::new();
    let mut dets = Vec::new();
    for class in seq.classes() {
        let name = type_name(class).expect("checked by the reader");
        let mut tracker = cfg.build();
        let mut max_id = 0;
        for frame in 0..seq.n_frames {
            dets.clear();
            dets.extend(seq.get(frame).iter().filter(|d| d.class == class).cloned());
            let t0 = Instant::now();
            let tracks = tracker.update(&dets);
            stats.assoc += t0.elapsed();
            stats.updates += 1;
            for t in tracks {
                max_id = max_id.max(t.id);
                let id = id_base + t.id;
                ids.insert(id);
                rows.push(KittiRow::from_2d(
                    frame,
                    id as i64,
                    name,
                    t.bbox,
                    cfg.result_conf(t),
                ));
            }
        }
        id_base += max_id;
    }
    stats.rows = rows.len() as u64;
    stats.tracks = ids.len() as u64;
    (rows, stats)
}

/// Reads the detections of every sequence of `seqmap` from `det_dirs` (see
/// [`read_seqmap_detections`]), tracks them with [`track_sequence`] and writes `<out_dir>/<seq>.txt` for each
/// (KITTI tracking results, boxes and scores with `decimals` decimals, atomically). Every input is read
/// and checked before the first file is written.
pub fn track_kitti(
    cfg: &TrackerConfig,
    det_dirs: &[PathBuf],
    seqmap: &Path,
    out_dir: &Path,
    decimals: usize,
) -> Result<KittiRunStats> {
    track_kitti_with(cfg, det_dirs, seqmap, out_dir, decimals, None)
}

/// A sequence's rows to the values of one more column, one per row.
pub type ExtraColumn<'a> = dyn FnMut(&[KittiRow]) -> Vec<f64> + 'a;

/// [`track_kitti`], with `column(rows)` giving each sequence's rows one more column (after the score;
/// `kestrel track --ttc`'s `ttc_s`, [`write_kitti_with_column`]).
pub fn track_kitti_with(
    cfg: &TrackerConfig,
    det_dirs: &[PathBuf],
    seqmap: &Path,
    out_dir: &Path,
    decimals: usize,
    mut column: Option<&mut ExtraColumn<'_>>,
) -> Result<KittiRunStats> {
    if det_dirs.is_empty() {
        return Err(Error::config("no KITTI detection folder given"));
    }
    let entries = read_kitti_seqmap(seqmap)?;
    let mut seen = HashSet::new();
    if let Some(e) = entries.iter().find(|e| !seen.insert(e.name.as_str())) {
        return Err(Error::invalid(
            Location::file(seqmap),
            format!("sequence {} is listed twice", e.name),
        ));
    }
    let seqs = read_seqmap_detections(det_dirs, &entries, seqmap)?;
    create_output_dir(out_dir)?;
    let opts = WriteOptions {
        decimals: Some(decimals),
        conf_decimals: Some(decimals),
    };
    let mut total = KittiRunStats::default();
    for seq in &seqs {
        let (rows, s) = track_sequence(cfg, seq);
        let path = out_dir.join(format!("{}.txt", seq.name));
        match column.as_mut() {
            Some(c) => write_kitti_with_column(&path, &rows, &c(&rows), &opts)?,
            None => write_kitti_with(&path, &rows, &opts)?,
        }
        total.sequences += 1;
        total.updates += s.updates;
        total.rows += s.rows;
        total.tracks += s.tracks;
        total.assoc += s.assoc;
    }
    Ok(total)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{BBox, Detection};

    #[test]
    fn classes_run_apart_with_ids_continuing() {
        let d = |x: f64, class: i32| {
            Detection::with_class(BBox::new(x, 0.0, x + 30.0, 30.0), 9.0, class)
        };
        // A pedestrian and a car on the same spot: the SORT-family trackers would merge them.
        let seq = SequenceDetections {
            name: "0000".into(),
            n_frames: 4,
            frames: vec![
                vec![d(0.0, 2), d(0.0, 1)],
                vec![d(1.0, 2), d(1.0, 1), d(100.0, 1)],
            ],
        };
        for kind in [
            TrackerKind::Sort,
            TrackerKind::ByteTrack,
            TrackerKind::CenterTrack,
        ] {
            let (rows, stats) = track_sequence(&kitti_defaults(kind), &seq);
            let ped: Vec<(u32, i64)> = rows
                .iter()
                .filter(|r| r.class == "Pedestrian")
                .map(|r| (r.frame, r.id))
                .collect();
            let car: Vec<(u32, i64)> = rows
                .iter()
                .filter(|r| r.class == "Car")
                .map(|r| (r.frame, r.id))
                .collect();
            let max_ped = ped.iter().map(|r| r.1).max().unwrap();
            assert!(car.iter().all(|r| r.1 > max_ped), "{kind:?}: {rows:?}");
            // Every class is fed all 4 frames.
            assert_eq!(stats.updates, 8, "{kind:?}");
        }
    }

    #[test]
    fn kitti_defaults_keep_wide_boxes() {
        let TrackerConfig::ByteTrack(p) = kitti_defaults(TrackerKind::ByteTrack) else {
            panic!()
        };
        assert_eq!(p.frame_rate, 10.0);
        assert!(p.aspect_ratio_thresh > 1e300);
    }
}
