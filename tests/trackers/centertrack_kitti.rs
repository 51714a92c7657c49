//! KITTI tracking end to end: `kestrel track --kitti-dets` reproduces CenterTrack's own tracker files,
//! `kestrel eval --benchmark KITTI` reads what it writes, and the thesis's low-score recovery (chapter 6)
//! lowers the false negatives without lowering MOTA, for Car and Pedestrian, on the PointRCNN val boxes.
use crate::common;

use kestrel::eval::kitti::{KittiClass, KittiSequenceInput, evaluate_kitti_sequence};
use kestrel::eval::{MetricSet, MotMetrics, combine};
use kestrel::io::kitti::{KittiRow, read_kitti, read_kitti_seqmap, write_kitti_with};
use kestrel::io::kitti_dets::read_seqmap_detections;
use kestrel::io::mot::WriteOptions;
use kestrel::trackers::kitti::{kitti_defaults, track_sequence};
use kestrel::trackers::{TrackerConfig, TrackerKind};
use std::path::{Path, PathBuf};
use std::process::Command;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// frame, id, type, x1, y1, x2, y2, score as written.
fn written(path: &Path) -> Vec<[String; 8]> {
    std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .lines()
        .map(|l| {
            let f: Vec<&str> = l.split(' ').collect();
            assert_eq!(f.len(), 18, "{}: {l}", path.display());
            [f[0], f[1], f[2], f[6], f[7], f[8], f[9], f[17]].map(String::from)
        })
        .collect()
}

#[test]
fn cli_reproduces_centertrack_files_and_eval_reads_them() {
    let Some(data) = common::data_dir() else {
        return;
    };
    let kitti = data.join("KITTI/tracking");
    let seqmap = kitti.join("evaluate_tracking.seqmap.val");
    let reference = data.join("reference/trackers/KITTI-val/centertrack_tracker_original");
    let tmp = common::temp_dir("trackers_centertrack_kitti_cli");
    let dets = |c: &str| kitti.join(format!("detections/pointrcnn_{c}_val"));
    for class in ["Car", "Pedestrian"] {
        let out = tmp.join(class);
        let o = Command::new(env!("CARGO_BIN_EXE_kestrel"))
            .args([
                "track",
                "--tracker",
                "centertrack",
                "--kitti-dets",
                s(&dets(class)),
            ])
            .args(["--seqmap", s(&seqmap), "--out-dir", s(&out)])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        for e in read_kitti_seqmap(&seqmap).unwrap() {
            let f = format!("{}.txt", e.name);
            assert_eq!(
                written(&out.join(&f)),
                written(&reference.join(class).join(&f)),
                "{class} {f}"
            );
        }
    }
    // Both classes into one folder (Car ids continue after the pedestrians'), scored by `kestrel eval`.
    let joint = tmp.join("joint");
    let o = Command::new(env!("CARGO_BIN_EXE_kestrel"))
        .args(["track", "--tracker", "centertrack"])
        .args([
            "--kitti-dets",
            s(&dets("Car")),
            "--kitti-dets",
            s(&dets("Pedestrian")),
        ])
        .args(["--seqmap", s(&seqmap), "--out-dir", s(&joint)])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let json = tmp.join("eval.json");
    let o = Command::new(env!("CARGO_BIN_EXE_kestrel"))
        .args([
            "eval",
            "--benchmark",
            "KITTI",
            "--gt",
            s(&kitti.join("training")),
        ])
        .args([
            "--results",
            s(&joint),
            "--seqmap",
            s(&seqmap),
            "--quiet",
            "--json",
            s(&json),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    for (class, kc) in [
        ("Car", KittiClass::Car),
        ("Pedestrian", KittiClass::Pedestrian),
    ] {
        let theirs = evaluate(&kitti, &seqmap, kc, |seq| {
            read_kitti(&reference.join(class).join(format!("{seq}.txt"))).unwrap()
        });
        let ours = &j["classes"][kc.name()]["COMBINED"];
        assert_json_close(ours, &theirs.to_json(), class);
    }
}

/// Equal structure and values; floats to 1e-12 (the Car ids of the joint file are other numbers than the
/// reference's, which reorders a few floating-point sums of the association scores).
fn assert_json_close(a: &serde_json::Value, b: &serde_json::Value, at: &str) {
    use serde_json::Value;
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            assert_eq!(x.len(), y.len(), "{at}");
            for (k, v) in x {
                assert_json_close(v, &y[k], &format!("{at}.{k}"));
            }
        }
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len(), "{at}");
            for (i, (p, q)) in x.iter().zip(y).enumerate() {
                assert_json_close(p, q, &format!("{at}[{i}]"));
            }
        }
        (Value::Number(p), Value::Number(q)) => {
            let (p, q) = (p.as_f64().unwrap(), q.as_f64().unwrap());
            assert!(
                (p - q).abs() <= 1e-12 * p.abs().max(1.0),
                "{at}: {p} vs {q}"
            );
        }
        _ => assert_eq!(a, b, "{at}"),
    }
}

/// COMBINED KITTI metrics over the val sequences for one class, the rows of each sequence from `rows`.
fn evaluate(
    kitti: &Path,
    seqmap: &Path,
    class: KittiClass,
    rows: impl Fn(&str) -> Vec<KittiRow>,
) -> MotMetrics {
    let per_seq: Vec<MotMetrics> = read_kitti_seqmap(seqmap)
        .unwrap()
        .iter()
        .map(|e| {
            let gt = read_kitti(&kitti.join(format!("training/label_02/{}.txt", e.name))).unwrap();
            let tr = rows(&e.name);
            let input = KittiSequenceInput {
                gt: &gt,
                tracker: &tr,
                seq_length: e.last_frame,
            };
            evaluate_kitti_sequence(&input, class, MetricSet::default(), None).unwrap()
        })
        .collect();
    combine(&per_seq)
}

fn centertrack(settings: &[(&str, &str)]) -> TrackerConfig {
    let mut c = kitti_defaults(TrackerKind::CenterTrack);
    for (k, v) in settings {
        c.set(k, v).unwrap();
    }
    c
}

/// CenterTrack's thresholds for PointRCNN's logits (its defaults, 0.4, are for scores in [0, 1]: on the
/// logits they admit the band 0.4 to 2, whose detections match an object 5 to 14 % of the time): tracks
/// from logit 3, low-score recovery from logit 0 (probability 0.5).
const POINTRCNN: [(&str, &str); 3] = [
    ("track_thresh", "3"),
    ("new_thresh", "3"),
    ("low_thresh", "0"),
];

/// The results table of docs/driving.md (printed; every tracker's rows written with 2 decimals, as
/// `kestrel track` writes them, and read back), and the thesis's claim for the recovery: with the
/// Kalman offset (b), `recover_low` lowers FN and does not lower MOTA, for Car and for Pedestrian.
#[test]
fn kitti_val_table_and_low_score_recovery() {
    let Some(data) = common::data_dir() else {
        return;
    };
    let kitti = data.join("KITTI/tracking");
    let seqmap = kitti.join("evaluate_tracking.seqmap.val");
    let entries = read_kitti_seqmap(&seqmap).unwrap();
    let with = |extra: &[(&'static str, &'static str)]| {
        let mut v = POINTRCNN.to_vec();
        v.extend_from_slice(extra);
        centertrack(&v)
    };
    let configs: Vec<(&str, TrackerConfig)> = vec![
        ("sort", kitti_defaults(TrackerKind::Sort)),
        ("bytetrack", kitti_defaults(TrackerKind::ByteTrack)),
        ("ocsort", kitti_defaults(TrackerKind::OcSort)),
        ("centertrack (a), reference settings", centertrack(&[])),
        (
            "centertrack (b), reference settings",
            centertrack(&[("offset", "kalman")]),
        ),
        (
            "centertrack (b) + recovery, reference settings",
            centertrack(&[("offset", "kalman"), ("recover_low", "true")]),
        ),
        ("centertrack (a)", with(&[])),
        ("centertrack (b)", with(&[("offset", "kalman")])),
        (
            "centertrack (b) + recovery",
            with(&[("offset", "kalman"), ("recover_low", "true")]),
        ),
    ];
    let tmp = common::temp_dir("trackers_centertrack_kitti_table");
    let opts = WriteOptions {
        decimals: Some(2),
        conf_decimals: Some(2),
    };
    let mut table = Vec::new();
    for (class, kc) in [
        ("Car", KittiClass::Car),
        ("Pedestrian", KittiClass::Pedestrian),
    ] {
        let dirs: Vec<PathBuf> = vec![kitti.join(format!("detections/pointrcnn_{class}_val"))];
        let seqs = read_seqmap_detections(&dirs, &entries, &seqmap).unwrap();
        for (name, cfg) in &configs {
            let rows: Vec<(String, Vec<KittiRow>)> = seqs
                .iter()
                .map(|s| {
                    let p = tmp.join(format!("{}.txt", s.name));
                    write_kitti_with(&p, &track_sequence(cfg, s).0, &opts).unwrap();
                    (s.name.clone(), read_kitti(&p).unwrap())
                })
                .collect();
            let m = evaluate(&kitti, &seqmap, kc, |seq| {
                rows.iter().find(|r| r.0 == seq).unwrap().1.clone()
            });
            let c = m.clear.clone().unwrap();
            println!(
                "| {class} | {name} | {:.2} | {:.2} | {:.2} | {} | {} |",
                100.0 * m.hota(),
                100.0 * m.mota(),
                100.0 * m.idf1(),
                c.idsw,
                c.clr_fn
            );
            table.push((class, *name, m.mota(), c.clr_fn));
        }
    }
    for class in ["Car", "Pedestrian"] {
        let get = |name: &str| *table.iter().find(|r| r.0 == class && r.1 == name).unwrap();
        let (b, r) = (get("centertrack (b)"), get("centertrack (b) + recovery"));
        assert!(r.3 < b.3, "{class}: FN {} -> {}", b.3, r.3);
        assert!(r.2 >= b.2, "{class}: MOTA {} -> {}", b.2, r.2);
    }
}
