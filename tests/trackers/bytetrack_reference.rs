//! kestrel's ByteTrack against the original ByteTrack tracker's output
//! (reference/trackers/MOT17-val_half/bytetrack_original), row for row: same frames, same ids, boxes and
//! scores equal after `%.2f` rounding (within 0.01), on the 7 MOT17 val-half sequences with ByteTrack's MOT17
//! ablation settings (track_thresh 0.6, match_thresh 0.9, track_buffer 30 — 14 for MOT17-05, 25 for
//! MOT17-13 —, min_box_area 100, frame_rate 30), driven from the first to the last frame of each det file.
use crate::common;

use kestrel::io::mot::{DetOptions, read_detections, read_rows};
use kestrel::trackers::{
    ByteTrack, ByteTrackParams, OutputFilter, Sequence, TrackerConfig, run_sequence,
};
use std::collections::BTreeMap;
use std::path::Path;

const SEQUENCES: [(&str, u32); 7] = [
    ("MOT17-02-FRCNN", 30),
    ("MOT17-04-FRCNN", 30),
    ("MOT17-05-FRCNN", 14),
    ("MOT17-09-FRCNN", 30),
    ("MOT17-10-FRCNN", 30),
    ("MOT17-11-FRCNN", 30),
    ("MOT17-13-FRCNN", 25),
];

fn round2(v: f64) -> f64 {
    format!("{v:.2}").parse().unwrap()
}

/// (frame, id) -> [left, top, width, height, score]
type Rows = BTreeMap<(u32, i64), [f64; 5]>;

fn ablation_params(track_buffer: u32) -> ByteTrackParams {
    ByteTrackParams {
        track_thresh: 0.6,
        match_thresh: 0.9,
        track_buffer,
        frame_rate: 30.0,
        min_box_area: 100.0,
        aspect_ratio_thresh: 1.6,
        mot20: false,
    }
}

/// Runs ByteTrack from the first to the last frame of the detection file, through the library's sequence
/// runner (what `kestrel track` runs); rows carry the track's score.
fn run_bytetrack(det_path: &Path, track_buffer: u32) -> Rows {
    let dets = read_detections(det_path, &DetOptions::default()).unwrap();
    let seq = Sequence::new(det_path.display().to_string(), dets, None);
    let cfg = TrackerConfig::ByteTrack(ablation_params(track_buffer));
    let run = run_sequence(&cfg, &seq, None, &OutputFilter::default(), &mut || {});
    let mut out = Rows::new();
    for r in &run.rows {
        let [l, tp, w, h] = r.bbox.tlwh();
        let prev = out.insert((r.frame, r.id), [l, tp, w, h, r.conf].map(round2));
        assert!(prev.is_none(), "duplicate id {} in frame {}", r.id, r.frame);
    }
    out
}

#[test]
fn bytetrack_matches_original_on_mot17_val_half() {
    let Some(data) = common::data_dir() else {
        return;
    };
    let mut total = 0;
    let mut failures = Vec::new();
    for (seq, buffer) in SEQUENCES {
        let mine = run_bytetrack(
            &data.join(format!("MOT17/val_half/{seq}/det/det.txt")),
            buffer,
        );
        let mut reference = Rows::new();
        for r in read_rows(&data.join(format!(
            "reference/trackers/MOT17-val_half/bytetrack_original/{seq}.txt"
        )))
        .unwrap()
        {
            let [l, t, w, h] = r.bbox.tlwh();
            reference.insert((r.frame, r.id), [l, t, w, h, r.conf]);
        }
        total += reference.len();
        let mut diffs = Vec::new();
        for (key, a) in &mine {
            match reference.get(key) {
                None => diffs.push(format!(
                    "frame {} id {}: kestrel row {a:?} not in the reference",
                    key.0, key.1
                )),
                Some(b) => {
                    if a.iter().zip(b).any(|(x, y)| (x - y).abs() > 0.01 + 1e-9) {
                        diffs.push(format!(
                            "frame {} id {}: kestrel {a:?} vs reference {b:?}",
                            key.0, key.1
                        ));
                    }
                }
            }
        }
        for (key, b) in &reference {
            if !mine.contains_key(key) {
                diffs.push(format!(
                    "frame {} id {}: reference row {b:?} missing from kestrel",
                    key.0, key.1
                ));
            }
        }
        eprintln!(
            "{seq}: {} kestrel rows, {} reference rows, {} differences",
            mine.len(),
            reference.len(),
            diffs.len()
        );
        if !diffs.is_empty() {
            failures.push(format!(
                "{seq}: {} differences, first: {:#?}",
                diffs.len(),
                &diffs[..diffs.len().min(5)]
            ));
        }
    }
    assert_eq!(total, 45_830, "the reference folder holds 45,830 rows");
    assert!(failures.is_empty(), "{failures:#?}");
}

/// The CLI's way of getting the per-sequence buffers: the seqinfo frame rate with track_buffer 30 gives
/// ByteTrack's MOT17-05 / MOT17-13 overrides (int(14 / 30 * 30) = 14, int(25 / 30 * 30) = 25).
#[test]
fn frame_rate_scaling_reproduces_the_overrides() {
    for (fps, want) in [(14.0, 14), (25.0, 25), (30.0, 30), (7.5, 7), (29.97, 29)] {
        let bt = ByteTrack::new(ByteTrackParams {
            frame_rate: fps,
            ..ablation_params(30)
        });
        assert_eq!(bt.max_time_lost(), want, "fps {fps}");
    }
}
