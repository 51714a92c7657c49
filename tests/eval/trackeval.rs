//! kestrel's evaluation against TrackEval 1.3.0 run in the test (`$KESTREL_PYTHON` with `trackeval`, numpy,
//! scipy; skipped politely when unset, a failure with KESTREL_REQUIRE_DATA=1), on tracker output that no
//! reference file covers:
//! - kestrel's own SORT on the 11 MOT15 train sequences (SORT's Faster R-CNN detections), MOT15 rules;
//! - kestrel's own ByteTrack on the MOT17 val-half (YOLOX detections), MOT17 rules;
//! - deterministic perturbations of the ground truth (boxes of every class, so the distractor removal
//!   acts; dropped rows, id switches, false positives, an empty result) on MOT16, MOT17 and MOT20 (its extra
//!   distractor class 6);
//! - KITTI 2D box, Car and Pedestrian: perturbed labels plus PointRCNN detections as false positives.
//!
//! Every value of every sequence and of COMBINED must agree (counts exact, fractions within 1e-9).

use crate::common;
use crate::eval_support;

use kestrel::BBox;
use kestrel::eval::kitti::KittiClass;
use kestrel::eval::{Benchmark, SequenceList, SplitConfig, SplitRules, evaluate_split};
use kestrel::io::kitti::{
    KittiRow, read_kitti, read_kitti_detections, read_kitti_seqmap, write_kitti,
};
use kestrel::io::mot::{DetOptions, MotRow, read_detections, read_rows, write_results};
use kestrel::trackers::{
    ByteTrackParams, OutputFilter, Sequence, SortParams, TrackerConfig, run_sequence,
};
use serde_json::Value;
use std::path::Path;
use std::process::Command;

/// Runs scripts/trackeval_run.py and returns its JSON.
fn trackeval(python: &Path, args: &[&str], out: &Path) -> Value {
    let script = common::repo_dir().join("scripts/trackeval_run.py");
    let status = Command::new(python)
        .arg(&script)
        .args(args)
        .arg("--json")
        .arg(out)
        .output()
        .expect("running TrackEval");
    assert!(
        status.status.success(),
        "TrackEval failed:\n{}",
        String::from_utf8_lossy(&status.stderr)
    );
    serde_json::from_str(&std::fs::read_to_string(out).unwrap()).unwrap()
}

fn compare_all(label: &str, ours: &Value, theirs: &Value) {
    let n = eval_support::compare(label, &ours["sequences"], &theirs["sequences"], 1e-9)
        + eval_support::compare(label, &ours["COMBINED"], &theirs["COMBINED"], 1e-9);
    eprintln!("{label}: {n} values equal to TrackEval");
}

/// A deterministic uniform number in `[0, 1)` for the perturbations: the first draw of the library's
/// SplitMix64 seeded with `seed`.
fn unit(seed: u64) -> f64 {
    kestrel::rng::SplitMix64::new(seed).next_f64()
}

fn mot_eval(
    benchmark: Benchmark,
    split: &Path,
    results: &Path,
    seqs: &[String],
    python: &Path,
    tmp: &Path,
    label: &str,
) {
    let mut cfg = SplitConfig::new(SplitRules::Mot(benchmark), split, results);
    cfg.sequences = SequenceList::Names(seqs.to_vec());
    let ours = evaluate_split(&cfg).unwrap().to_json();
    let theirs = trackeval(
        python,
        &[
            "mot",
            "--benchmark",
            benchmark.name(),
            "--gt",
            split.to_str().unwrap(),
            "--results",
            results.to_str().unwrap(),
            "--seqs",
            &seqs.join(","),
        ],
        &tmp.join("trackeval.json"),
    );
    compare_all(label, &ours, &theirs);
}

#[test]
fn kestrel_sort_on_mot15_train() {
    let (Some(data), Some(python)) = (common::data_dir(), common::python()) else {
        return;
    };
    let tmp = common::temp_dir("eval_trackeval_sort");
    let split = data.join("MOT15/train");
    let seqs: Vec<String> = kestrel::io::layout::read_split(&split)
        .unwrap()
        .into_iter()
        .map(|s| s.name)
        .collect();
    assert_eq!(seqs.len(), 11);
    let cfg = TrackerConfig::Sort(SortParams::default());
    for s in &seqs {
        let dets = read_detections(
            &split.join(s).join("det/sort_frcnn_det.txt"),
            &DetOptions::default(),
        )
        .unwrap();
        // sort.py's `__main__`: frames 1 ..= the last frame of the detection file.
        let seq = Sequence::new(s.as_str(), dets, None);
        let run = run_sequence(&cfg, &seq, Some(1), &OutputFilter::default(), &mut || {});
        write_results(&tmp.join(format!("{s}.txt")), &run.rows).unwrap();
    }
    mot_eval(
        Benchmark::Mot15,
        &split,
        &tmp,
        &seqs,
        &python,
        &tmp,
        "SORT/MOT15",
    );
}

#[test]
fn kestrel_bytetrack_on_mot17_val_half() {
    let (Some(data), Some(python)) = (common::data_dir(), common::python()) else {
        return;
    };
    let tmp = common::temp_dir("eval_trackeval_bytetrack");
    let split = data.join("MOT17/val_half");
    let seqs: Vec<String> = kestrel::io::layout::read_split(&split)
        .unwrap()
        .into_iter()
        .map(|s| s.name)
        .collect();
    assert_eq!(seqs.len(), 7);
    for s in &seqs {
        // ByteTrack's MOT17 ablation settings, with its per-sequence buffers.
        let track_buffer = match s.as_str() {
            "MOT17-05-FRCNN" => 14,
            "MOT17-13-FRCNN" => 25,
            _ => 30,
        };
        let params = ByteTrackParams {
            track_thresh: 0.6,
            match_thresh: 0.9,
            track_buffer,
            frame_rate: 30.0,
            min_box_area: 100.0,
            aspect_ratio_thresh: 1.6,
            mot20: false,
        };
        let dets =
            read_detections(&split.join(s).join("det/det.txt"), &DetOptions::default()).unwrap();
        let seq = Sequence::new(s.as_str(), dets, None);
        let cfg = TrackerConfig::ByteTrack(params);
        let run = run_sequence(&cfg, &seq, None, &OutputFilter::default(), &mut || {});
        write_results(&tmp.join(format!("{s}.txt")), &run.rows).unwrap();
    }
    mot_eval(
        Benchmark::Mot17,
        &split,
        &tmp,
        &seqs,
        &python,
        &tmp,
        "ByteTrack/MOT17-val_half",
    );
}

/// A tracker output made from the ground truth: every class (so boxes land on distractors), rows dropped,
/// boxes jittered, ids switched halfway for some objects, false positives; `empty` gives an empty file.
fn perturbed_mot(gt: &[MotRow], seed: u64, empty: bool) -> Vec<MotRow> {
    if empty {
        return Vec::new();
    }
    let mut out = Vec::new();
    for (k, r) in gt.iter().enumerate() {
        let h = seed ^ ((r.frame as u64) << 32) ^ (r.id as u64).wrapping_mul(7919);
        if unit(h) < 0.12 {
            continue; // missed
        }
        let [l, t, w, hh] = r.bbox.tlwh();
        let j = |s: u64, scale: f64| (unit(h ^ s) - 0.5) * scale;
        let bbox = BBox::from_tlwh(
            l + j(1, 0.3 * w),
            t + j(2, 0.3 * hh),
            w * (1.0 + j(3, 0.4)),
            hh * (1.0 + j(4, 0.4)),
        );
        // Some objects change id in the second half of their life.
        let switch = unit(seed ^ (r.id as u64) ^ 0xABCD) < 0.2 && r.frame % 97 > 48;
        let id = if switch { r.id + 100_000 } else { r.id };
        out.push(MotRow::result(r.frame, id, bbox, 0.5 + 0.5 * unit(h ^ 5)));
        // Occasional false positive beside it.
        if unit(h ^ 6) < 0.05 {
            let fp = BBox::from_tlwh(l + 2.0 * w, t, w, hh);
            out.push(MotRow::result(r.frame, 500_000 + k as i64, fp, 0.3));
        }
    }
    out
}

fn perturbed_case(benchmark: Benchmark, split_rel: &str, name: &str) {
    let (Some(data), Some(python)) = (common::data_dir(), common::python()) else {
        return;
    };
    let tmp = common::temp_dir(&format!("eval_trackeval_{name}"));
    let split = data.join(split_rel);
    let seqs: Vec<String> = kestrel::io::layout::read_split(&split)
        .unwrap()
        .into_iter()
        .map(|s| s.name)
        .collect();
    for (i, s) in seqs.iter().enumerate() {
        let gt = read_rows(&split.join(s).join("gt/gt.txt")).unwrap();
        // The last sequence of a multi-sequence split gets an empty result (TrackEval's quick returns).
        let empty = seqs.len() > 1 && i == seqs.len() - 1;
        write_results(
            &tmp.join(format!("{s}.txt")),
            &perturbed_mot(&gt, 1000 + i as u64, empty),
        )
        .unwrap();
    }
    mot_eval(benchmark, &split, &tmp, &seqs, &python, &tmp, name);
}

#[test]
fn perturbed_gt_mot17_train() {
    perturbed_case(Benchmark::Mot17, "MOT17/train", "perturbed_MOT17");
}

#[test]
fn perturbed_gt_mot16_train() {
    perturbed_case(Benchmark::Mot16, "MOT16/train", "perturbed_MOT16");
}

#[test]
fn perturbed_gt_mot20_train() {
    perturbed_case(Benchmark::Mot20, "MOT20/train", "perturbed_MOT20");
}

#[test]
fn perturbed_gt_mot15_train() {
    perturbed_case(Benchmark::Mot15, "MOT15/train", "perturbed_MOT15");
}

/// KITTI tracker output: labels of every class jittered (some dropped, ids switched), plus every third
/// PointRCNN Car / Pedestrian detection as a one-frame track.
fn perturbed_kitti(
    gt: &[KittiRow],
    dets: &[(String, kestrel::io::kitti::KittiDetection)],
    seed: u64,
) -> Vec<KittiRow> {
    let mut out = Vec::new();
    for r in gt {
        if r.is_dont_care() {
            continue;
        }
        let h = seed ^ ((r.frame as u64) << 32) ^ (r.id as u64).wrapping_mul(104729);
        if unit(h) < 0.1 {
            continue;
        }
        let (w, hh) = (r.bbox.width(), r.bbox.height());
        let j = |s: u64, scale: f64| (unit(h ^ s) - 0.5) * scale;
        let x1 = r.bbox.x1 + j(1, 0.3 * w);
        let y1 = r.bbox.y1 + j(2, 0.3 * hh);
        let mut row = r.clone();
        row.bbox = BBox::new(
            x1,
            y1,
            x1 + w * (1.0 + j(3, 0.3)),
            y1 + hh * (1.0 + j(4, 0.3)),
        );
        if unit(seed ^ (r.id as u64) ^ 0x55) < 0.2 && r.frame % 60 > 30 {
            row.id += 10_000;
        }
        row.score = Some(unit(h ^ 9));
        out.push(row);
    }
    for (k, (class, d)) in dets.iter().enumerate() {
        if k % 3 != 0 {
            continue;
        }
        out.push(KittiRow {
            frame: d.frame,
            id: 50_000 + k as i64,
            class: class.clone(),
            truncated: 0.0,
            occluded: 0,
            alpha: d.alpha,
            bbox: d.bbox,
            dims: d.dims,
            location: d.location,
            rotation_y: d.rotation_y,
            score: Some(d.score),
        });
    }
    out.sort_by_key(|r| r.frame);
    out
}

#[test]
fn kitti_car_and_pedestrian() {
    let (Some(data), Some(python)) = (common::data_dir(), common::python()) else {
        return;
    };
    let tmp = common::temp_dir("eval_trackeval_kitti");
    let root = data.join("KITTI/tracking");
    let seqmap = root.join("evaluate_tracking.seqmap.val");
    let entries = read_kitti_seqmap(&seqmap).unwrap();
    let results = tmp.join("results");
    std::fs::create_dir_all(&results).unwrap();
    for (i, e) in entries.iter().enumerate() {
        let gt_path = root
            .join("training/label_02")
            .join(format!("{}.txt", e.name));
        let gt = read_kitti(&gt_path).unwrap();
        let mut dets = Vec::new();
        for class in ["Car", "Pedestrian"] {
            let p = root.join(format!("detections/pointrcnn_{class}_val/{}.txt", e.name));
            dets.extend(
                read_kitti_detections(&p)
                    .unwrap()
                    .into_iter()
                    .map(|d| (class.to_string(), d)),
            );
        }
        let rows = perturbed_kitti(&gt, &dets, 77 + i as u64);
        write_kitti(&results.join(format!("{}.txt", e.name)), &rows).unwrap();
    }
    // What was written is evaluated (the file's precision), as TrackEval evaluates it.
    let classes = vec![KittiClass::Car, KittiClass::Pedestrian];
    let cfg = SplitConfig::new(
        SplitRules::Kitti {
            seqmap: seqmap.clone(),
            classes: classes.clone(),
        },
        root.join("training"),
        &results,
    );
    let ours = evaluate_split(&cfg).unwrap().to_json();
    let theirs = trackeval(
        &python,
        &[
            "kitti",
            "--gt",
            root.join("training").to_str().unwrap(),
            "--results",
            results.to_str().unwrap(),
            "--seqmap",
            seqmap.to_str().unwrap(),
            "--classes",
            "car,pedestrian",
        ],
        &tmp.join("trackeval.json"),
    );
    for c in &classes {
        compare_all(
            &format!("KITTI/{}", c.name()),
            &ours["classes"][c.name()],
            &theirs["classes"][c.name()],
        );
    }
}
