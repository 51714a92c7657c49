//! `kestrel track --tracker deepsort|strongsort` end to end: DeepSORT's `.npy` through `--dets`, the
//! detector and OSNet on the vtest video against the original DeepSORT's rows, re-identification only of
//! the boxes the tracker looks at (the output is the same as embedding every box), and bad input.

use crate::common;
use crate::deepsort_reference::parse_rows;

use std::path::Path;
use std::process::{Command, Output};

fn kestrel(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_kestrel"))
        .args(args)
        .output()
        .expect("run kestrel")
}

fn ok(out: &Output) {
    assert!(
        out.status.success(),
        "kestrel failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `--dets X.npy` writes the reference rows (the library test checks every row; here the file itself).
#[test]
fn npy_dets_reproduce_the_reference_file() {
    let (Some(npy), Some(want)) = (
        common::data("reference/vtest_features/vtest100_yolox_osnet.npy"),
        common::data("reference/trackers/vtest/deepsort_original/vtest100.txt"),
    ) else {
        return;
    };
    let dir = common::temp_dir("deepsort_cli_npy");
    let out = dir.join("t.txt");
    let timing = dir.join("t.json");
    let o = kestrel(&[
        "track",
        "--tracker",
        "deepsort",
        "--dets",
        s(&npy),
        "--out",
        s(&out),
        "--timing-json",
        s(&timing),
    ]);
    ok(&o);
    // Same text: `%.2f` boxes, conf 1, as deep_sort_app prints them.
    assert_eq!(
        std::fs::read_to_string(&out).unwrap(),
        std::fs::read_to_string(&want).unwrap()
    );
    let t: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&timing).unwrap()).unwrap();
    assert_eq!(t["frames"], 100);
}

/// Detector + OSNet on the first 30 frames of the video: the boxes of the original DeepSORT run on the
/// reference features (made by onnxruntime from the same decoded frames) agree on at least 99 % of rows.
#[test]
fn video_with_detector_and_reid_agrees_with_the_original() {
    let (Some(video), Some(model), Some(reid), Some(want)) = (
        common::data("video/vtest_h264.mp4"),
        common::data("models/yolox_nano.onnx"),
        common::data("models/osnet_x0_25_msmt17.onnx"),
        common::data("reference/trackers/vtest/deepsort_original/vtest795.txt"),
    ) else {
        return;
    };
    let dir = common::temp_dir("deepsort_cli_video");
    let out = dir.join("t.txt");
    let o = kestrel(&[
        "track",
        "--tracker",
        "deepsort",
        "--video",
        s(&video),
        "--model",
        s(&model),
        "--arch",
        "yolox",
        "--classes",
        "person",
        "--reid-model",
        s(&reid),
        "--max-frames",
        "30",
        "--out",
        s(&out),
    ]);
    ok(&o);
    let frames = 30;
    let want: Vec<_> = parse_rows(&std::fs::read_to_string(&want).unwrap())
        .into_iter()
        .filter(|r| r.0 <= frames)
        .collect();
    // kestrel writes the detector's 0-based boxes 1-based; the reference keeps them 0-based.
    let ours: Vec<_> = parse_rows(&std::fs::read_to_string(&out).unwrap())
        .into_iter()
        .map(|(f, id, b)| (f, id, [b[0] - 1.0, b[1] - 1.0, b[2], b[3]]))
        .collect();
    let agree = want
        .iter()
        .filter(|w| {
            ours.iter().any(|o| {
                o.0 == w.0 && o.1 == w.1 && o.2.iter().zip(&w.2).all(|(a, b)| (a - b).abs() <= 0.02)
            })
        })
        .count();
    assert!(
        agree * 100 >= want.len() * 99 && ours.len() * 100 <= want.len() * 101,
        "{agree} of {} reference rows agree; ours {}",
        want.len(),
        ours.len()
    );
}

/// StrongSORT (min_confidence 0.6) from the vtest100 boxes embedded from the JPEG frames: with the crop
/// gating some boxes are not embedded, and the rows are exactly those of embedding every box.
#[test]
fn reid_only_where_it_can_matter_changes_nothing() {
    let (Some(npy), Some(frames), Some(reid)) = (
        common::data("reference/vtest_features/vtest100_yolox_osnet.npy"),
        common::data("video/vtest_frames"),
        common::data("models/osnet_x0_25_msmt17.onnx"),
    ) else {
        return;
    };
    let dir = common::temp_dir("deepsort_cli_gating");
    let mut outs = Vec::new();
    for (name, extra) in [("gated", None), ("all", Some("--embed-all-crops"))] {
        let out = dir.join(format!("{name}.txt"));
        let timing = dir.join(format!("{name}.json"));
        let mut args = vec![
            "track",
            "--tracker",
            "strongsort",
            "--dets",
            s(&npy),
            "--frames",
            s(&frames),
            "--reid-model",
            s(&reid),
            "--max-frames",
            "40",
            "--out",
            s(&out),
            "--timing-json",
            s(&timing),
        ];
        args.extend(extra);
        ok(&kestrel(&args));
        let t: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&timing).unwrap()).unwrap();
        outs.push((
            std::fs::read_to_string(&out).unwrap(),
            t["crops_embedded"].as_u64().unwrap(),
            t["crops_skipped"].as_u64().unwrap(),
        ));
    }
    let (gated, all) = (&outs[0], &outs[1]);
    assert!(!gated.0.is_empty());
    assert_eq!(gated.0, all.0, "gating changed the output");
    // Every box of the 40 frames is counted once either way; the gated run skips the low-scoring ones.
    assert_eq!(gated.1 + gated.2, all.1);
    assert_eq!(all.2, 0);
    assert!(gated.2 > 0, "no crop skipped");
}

#[test]
fn bad_input_fails_cleanly_and_writes_nothing() {
    let dir = common::temp_dir("deepsort_cli_bad");
    let out = dir.join("t.txt");
    let fixture = common::repo_dir().join("tests/fixtures/malformed/npy_nan_feature.npy");
    let o = kestrel(&[
        "track",
        "--tracker",
        "deepsort",
        "--dets",
        s(&fixture),
        "--out",
        s(&out),
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains(
            "npy_nan_feature.npy: row 1 (0-based, frame 1): feature value 2 (column 12) is NaN"
        ),
        "{err}"
    );
    assert!(!out.exists());
    // Text detections have no features.
    let txt = dir.join("det.txt");
    std::fs::write(&txt, "1,-1,10,10,20,40,0.9\n").unwrap();
    let o = kestrel(&[
        "track",
        "--tracker",
        "strongsort",
        "--dets",
        s(&txt),
        "--out",
        s(&out),
    ]);
    assert!(!o.status.success());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("strongsort compares appearance"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(!out.exists());
}
