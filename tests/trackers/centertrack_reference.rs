//! kestrel's CenterTrack (offset (a), defaults) against CenterTrack's own tracker module
//! (`reference/trackers/KITTI-val/centertrack_tracker_original/{Car,Pedestrian}/`), row for row, on the
//! PointRCNN boxes of the 11 KITTI val sequences, fed as the reference was: one fresh tracker per sequence
//! and class, every frame 0..n-1 of the seqmap (empty ones too), the file's rows of the frame (the tracker
//! keeps scores above 0.4, best first, ties in file order; boxes and centres in float32).
//!
//! The rows are compared as written, `%.2f`: frame, id, type, box, score, in the reference's order (matched
//! detections in score order, then new tracks).
use crate::common;

use kestrel::io::kitti::{read_kitti_detections, read_kitti_seqmap};
use kestrel::trackers::{CenterTrack, CenterTrackParams, Tracker};
use std::path::Path;

/// One written row: frame, id, type, x1, y1, x2, y2, score as `%.2f` text.
type Row = (u32, u64, String, [String; 5]);

fn reference_rows(path: &Path) -> Vec<Row> {
    let text = std::fs::read_to_string(path).unwrap();
    text.lines()
        .map(|l| {
            let f: Vec<&str> = l.split(' ').collect();
            assert_eq!(f.len(), 18, "{}: {l}", path.display());
            (
                f[0].parse().unwrap(),
                f[1].parse().unwrap(),
                f[2].to_string(),
                [f[6], f[7], f[8], f[9], f[17]].map(String::from),
            )
        })
        .collect()
}

fn kestrel_rows(det_path: &Path, n_frames: u32, class: &str) -> Vec<Row> {
    let dets = read_kitti_detections(det_path).unwrap();
    let mut tracker = CenterTrack::new(CenterTrackParams::default());
    let mut rows = Vec::new();
    let mut frame_dets = Vec::new();
    for frame in 0..n_frames {
        frame_dets.clear();
        frame_dets.extend(
            dets.iter()
                .filter(|d| d.frame == frame)
                .map(|d| d.to_detection()),
        );
        for t in tracker.update(&frame_dets) {
            let b = t.bbox;
            rows.push((
                frame,
                t.id,
                class.to_string(),
                [b.x1, b.y1, b.x2, b.y2, t.score].map(|v| format!("{v:.2}")),
            ));
        }
    }
    rows
}

#[test]
fn centertrack_matches_original_on_kitti_val() {
    let Some(data) = common::data_dir() else {
        return;
    };
    let kitti = data.join("KITTI/tracking");
    let seqmap = read_kitti_seqmap(&kitti.join("evaluate_tracking.seqmap.val")).unwrap();
    assert_eq!(seqmap.len(), 11);
    let reference = data.join("reference/trackers/KITTI-val/centertrack_tracker_original");
    let mut counts = Vec::new();
    for class in ["Car", "Pedestrian"] {
        let mut total = 0;
        for e in &seqmap {
            let mine = kestrel_rows(
                &kitti.join(format!("detections/pointrcnn_{class}_val/{}.txt", e.name)),
                e.last_frame,
                class,
            );
            let theirs = reference_rows(&reference.join(format!("{class}/{}.txt", e.name)));
            let first_diff = mine.iter().zip(&theirs).position(|(a, b)| a != b);
            assert!(
                first_diff.is_none() && mine.len() == theirs.len(),
                "{class} {}: {} rows vs {} in the reference; first difference at row {:?}: {:?} vs {:?}",
                e.name,
                mine.len(),
                theirs.len(),
                first_diff,
                first_diff.map(|i| &mine[i]),
                first_diff.map(|i| &theirs[i]),
            );
            total += mine.len();
        }
        counts.push(total);
    }
    // The reference README's row counts.
    assert_eq!(counts, vec![15_003, 12_106]);
}
