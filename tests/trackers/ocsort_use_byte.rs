//! OC-SORT with `use_byte` on against the original code's output, row for row, ids included: the settings of
//! `ocsort_reference` (det_thresh 0.6, iou 0.3, delta_t 3, inertia 0.2, max_age 30, min_hits 3; output
//! w*h > 100 and not w/h > 1.6; `%.2f`) with `use_byte=True`. How each reference file was made, and which of
//! its frames run the BYTE round with and without a match above the threshold: the README beside the
//! fixtures (`tests/fixtures/reference/ocsort_use_byte/`, driver `scripts/ocsort_original_run.py`).

use crate::common;

use kestrel::io::mot::{DetOptions, read_detections};
use kestrel::trackers::Tracker;
use kestrel::trackers::ocsort::{OcSort, OcSortParams};
use std::collections::HashSet;
use std::path::{Path, PathBuf};

fn fixtures() -> PathBuf {
    common::repo_dir().join("tests/fixtures/reference/ocsort_use_byte")
}

/// `frame,id,x,y,w,h` of a result file, sorted by frame and id.
fn reference_rows(path: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut v: Vec<(u32, u64, String)> = text
        .lines()
        .filter(|l| !l.is_empty())
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (
                f[0].parse().unwrap(),
                f[1].parse().unwrap(),
                f[..6].join(","),
            )
        })
        .collect();
    v.sort();
    v.into_iter().map(|x| x.2).collect()
}

/// kestrel's rows for a detection file, as the driver writes them, sorted by frame and id.
fn our_rows(det_path: &Path) -> Vec<String> {
    let dets = read_detections(det_path, &DetOptions::default()).unwrap();
    let mut tracker = OcSort::new(OcSortParams {
        use_byte: true,
        ..Default::default()
    });
    let mut rows: Vec<(u32, u64, String)> = Vec::new();
    for (frame, frame_dets) in dets.iter() {
        for t in tracker.update(frame_dets) {
            let [x, y, w, h] = t.bbox.tlwh();
            let vertical = w / h > 1.6;
            if w * h > 100.0 && !vertical {
                rows.push((
                    frame,
                    t.id,
                    format!("{frame},{},{x:.2},{y:.2},{w:.2},{h:.2}", t.id),
                ));
            }
        }
    }
    rows.sort();
    rows.into_iter().map(|x| x.2).collect()
}

/// Compares one sequence; returns (reference rows, rows missing or extra) and adds a line to `report`.
fn compare(name: &str, ours: &[String], want: &[String], report: &mut String) -> (usize, usize) {
    let ours_set: HashSet<&String> = ours.iter().collect();
    let want_set: HashSet<&String> = want.iter().collect();
    let missing = want.iter().filter(|r| !ours_set.contains(r)).count();
    let extra = ours.iter().filter(|r| !want_set.contains(r)).count();
    *report += &format!(
        "{name}: reference {} rows, ours {}, missing {missing}, extra {extra}\n",
        want.len(),
        ours.len()
    );
    if missing + extra > 0 {
        let first = want
            .iter()
            .zip(ours)
            .position(|(a, b)| a != b)
            .unwrap_or(want.len().min(ours.len()));
        *report += &format!(
            "  first difference at sorted row {first}: want {:?}, got {:?}\n",
            want.get(first),
            ours.get(first)
        );
    }
    (want.len(), missing + extra)
}

/// Runs `seqs` of `split` (under the data root) against the reference files found by `reference`.
fn check_split(split: &str, seqs: &[&str], reference: impl Fn(&str) -> PathBuf, rows: usize) {
    let Some(data) = common::data_dir() else {
        return;
    };
    let (mut total, mut differing, mut report) = (0, 0, String::new());
    for seq in seqs {
        let ours = our_rows(&data.join(split).join(seq).join("det/det.txt"));
        let want = reference_rows(&reference(seq));
        let (n, d) = compare(seq, &ours, &want, &mut report);
        total += n;
        differing += d;
    }
    eprintln!("{report}");
    assert_eq!(total, rows, "{report}");
    assert_eq!(differing, 0, "{report}");
}

#[test]
fn use_byte_reproduces_the_original_on_mot17_val_half() {
    // BYTE matches one low-score detection in MOT17-02 (5 more rows than without use_byte) and one in
    // MOT17-09 (same rows); the other five have no detection in (0.1, 0.6). Except MOT17-02, the original's
    // use_byte output is byte-identical to ocsort_original (README), so those are compared with it.
    let Some(data) = common::data_dir() else {
        return;
    };
    let without = data.join("reference/trackers/MOT17-val_half/ocsort_original");
    if !without.is_dir() {
        common::skip(&format!("{} is missing", without.display()));
        return;
    }
    let seqs = [
        "MOT17-02-FRCNN",
        "MOT17-04-FRCNN",
        "MOT17-05-FRCNN",
        "MOT17-09-FRCNN",
        "MOT17-10-FRCNN",
        "MOT17-11-FRCNN",
        "MOT17-13-FRCNN",
    ];
    let fx = fixtures().join("MOT17-val_half");
    let reference = |seq: &str| {
        let own = fx.join(format!("{seq}.txt"));
        if own.is_file() {
            own
        } else {
            without.join(format!("{seq}.txt"))
        }
    };
    check_split("MOT17/val_half", &seqs, reference, 43_552);
}

#[test]
fn use_byte_reproduces_the_original_on_mot17_mini_detections() {
    // Full-length detections with many low scores: BYTE's assignment runs in 141 + 58 frames, and is
    // skipped (no IoU above the threshold) in 53 + 16 (README).
    let fx = fixtures().join("MOT17-mini");
    check_split(
        "MOT17/mini",
        &["MOT17-05-FRCNN", "MOT17-09-FRCNN"],
        |seq| fx.join(format!("{seq}.txt")),
        3_244 + 2_863,
    );
}

#[test]
fn use_byte_leaves_the_unmatched_tracks_unsorted_when_byte_matches_nothing() {
    // The crafted sequence (README): twin tracks 1 and 2 leave the first association of frame 12 in the
    // order [2, 1]; BYTE finds no IoU above the threshold, so the original keeps that order, and OCR's tie
    // between the twins then goes to track 1. Sorting the list there would give the frames 12..16 to track 2.
    let dir = fixtures().join("crafted");
    let ours = our_rows(&dir.join("twins/det/det.txt"));
    let want = reference_rows(&dir.join("twins.txt"));
    let mut report = String::new();
    let (n, d) = compare("twins", &ours, &want, &mut report);
    assert_eq!((n, d), (27, 0), "{report}");
    let ids_from_12: HashSet<&str> = want
        .iter()
        .filter(|r| r.split(',').next().unwrap().parse::<u32>().unwrap() >= 12)
        .map(|r| r.split(',').nth(1).unwrap())
        .collect();
    assert_eq!(ids_from_12, HashSet::from(["1"]));
}
