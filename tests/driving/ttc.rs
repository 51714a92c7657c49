//! Time to collision on KITTI val from the ground-truth 2-D boxes, scored against the labels' depth: the
//! figures equal an independent NumPy computation (`numpy.polyfit` of log box height over the trailing
//! window, `|slope - ln(z_{t-1} / z_t)| x 1e4`, over every labelled object but DontCare in consecutive
//! frames), and the default window meets the goal of issue 17 (below the thesis's learned head, Table
//! 7.1: MiD <= 100 over all objects, <= 107.5 over approaching ones).
use crate::common;

use kestrel::io::kitti::{read_kitti, read_kitti_seqmap};
use kestrel::ttc::{TtcParams, samples_from_labels, score};
use std::process::Command;

/// (window, MiD all, MiD approaching) from NumPy; 23,608 samples, 18,719 approaching.
const NUMPY: [(usize, f64, f64); 3] = [
    (1, 105.84344564942549, 121.39730561911627),
    (3, 87.17757765417295, 97.43467607121084),
    (5, 81.85819717317256, 89.78377930519325),
];

#[test]
fn kitti_val_mid_from_ground_truth_boxes() {
    let Some(kitti) = common::data("KITTI/tracking") else {
        return;
    };
    let seqmap = read_kitti_seqmap(&kitti.join("evaluate_tracking.seqmap.val")).unwrap();
    let labels: Vec<_> = seqmap
        .iter()
        .map(|e| {
            let p = kitti.join(format!("training/label_02/{}.txt", e.name));
            (e.name.clone(), read_kitti(&p).unwrap())
        })
        .collect();
    for (window, all, approaching) in NUMPY {
        let p = TtcParams {
            window,
            ..Default::default()
        };
        let samples: Vec<_> = labels
            .iter()
            .flat_map(|(n, l)| samples_from_labels(n, l, &p))
            .collect();
        let s = score(&samples);
        assert_eq!(
            (s.n_all, s.n_approaching),
            (23_608, 18_719),
            "window {window}"
        );
        assert!(
            (s.mid_all - all).abs() < 1e-6 && (s.mid_approaching - approaching).abs() < 1e-6,
            "window {window}: {s:?}"
        );
        if window == TtcParams::default().window {
            assert!(s.mid_all <= 100.0 && s.mid_approaching <= 107.5, "{s:?}");
        }
    }
}

#[test]
fn cli_writes_csv_and_summary() {
    let Some(kitti) = common::data("KITTI/tracking") else {
        return;
    };
    let out = common::temp_dir("driving_ttc_cli");
    let (csv, json) = (out.join("ttc.csv"), out.join("ttc.json"));
    let o = Command::new(env!("CARGO_BIN_EXE_kestrel"))
        .args(["ttc", "--labels"])
        .arg(kitti.join("training/label_02"))
        .arg("--seqmap")
        .arg(kitti.join("evaluate_tracking.seqmap.val"))
        .args(["--sweep", "6", "--csv"])
        .arg(&csv)
        .arg("--json")
        .arg(&json)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("seq,frame,track_id,type,ttc_s,ratio"));
    let first: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(first.len(), 6);
    assert_eq!(first[0], "0001");
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(j["window"], 5);
    assert!((j["mid_all"].as_f64().unwrap() - NUMPY[2].1).abs() < 1e-6);
    assert!((j["mid_approaching"].as_f64().unwrap() - NUMPY[2].2).abs() < 1e-6);
    assert_eq!(j["sweep"].as_array().unwrap().len(), 6);
    // Of windows 1..=6 the NumPy sweep is best at 5 over all objects (81.86; 6: 82.00).
    assert_eq!(j["best_window"]["all"]["window"], 5);
    let m = j["median_rel_ttc_error"].as_f64().unwrap();
    assert!(m > 0.0 && m < 1.0, "{m}");
}
