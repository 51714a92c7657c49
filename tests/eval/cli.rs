//! `kestrel eval` on hand-made inputs: a hand-computed result (through the library and the CLI, table and
//! JSON), and every documented error (file, line and TrackEval's message; non-zero exit).

use crate::common;

use kestrel::eval::{Benchmark, SequenceInput, evaluate_mot_sequence};
use std::path::Path;
use std::process::Command;

/// Two pedestrians over 4 frames; the tracker follows the first with id 10 and the second with id 20,
/// then 30 from frame 3 (one identity switch), plus a false positive (id 40) in frame 1. Boxes are exact.
const GT: &str = "\
1,1,0,0,10,20,1,1,1
2,1,0,0,10,20,1,1,1
3,1,0,0,10,20,1,1,1
4,1,0,0,10,20,1,1,1
1,2,100,0,10,20,1,1,1
2,2,100,0,10,20,1,1,1
3,2,100,0,10,20,1,1,1
4,2,100,0,10,20,1,1,1
";
const RESULTS: &str = "\
1,10,0,0,10,20,1,-1,-1,-1
2,10,0,0,10,20,1,-1,-1,-1
3,10,0,0,10,20,1,-1,-1,-1
4,10,0,0,10,20,1,-1,-1,-1
1,20,100,0,10,20,1,-1,-1,-1
2,20,100,0,10,20,1,-1,-1,-1
3,30,100,0,10,20,1,-1,-1,-1
4,30,100,0,10,20,1,-1,-1,-1
1,40,300,0,10,20,1,-1,-1,-1
";

fn split(name: &str, gt: &str, results: &str) -> (std::path::PathBuf, std::path::PathBuf) {
    let root = common::temp_dir(name);
    let seq = root.join("gt/SEQ-01");
    std::fs::create_dir_all(seq.join("gt")).unwrap();
    std::fs::write(
        seq.join("seqinfo.ini"),
        "[Sequence]\nname=SEQ-01\nimDir=img1\nframeRate=30\nseqLength=4\nimWidth=640\nimHeight=480\nimExt=.jpg\n",
    )
    .unwrap();
    std::fs::write(seq.join("gt/gt.txt"), gt).unwrap();
    let res = root.join("results");
    std::fs::create_dir_all(&res).unwrap();
    std::fs::write(res.join("SEQ-01.txt"), results).unwrap();
    (root.join("gt"), res)
}

fn kestrel(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_kestrel"))
        .args(args)
        .output()
        .unwrap()
}

fn eval(gt: &Path, res: &Path, extra: &[&str]) -> std::process::Output {
    let mut a = vec![
        "eval",
        "--benchmark",
        "MOT17",
        "--gt",
        gt.to_str().unwrap(),
        "--results",
        res.to_str().unwrap(),
    ];
    a.extend_from_slice(extra);
    kestrel(&a)
}

#[test]
fn hand_computed_sequence() {
    let gt = kestrel::io::mot::parse_rows(GT, Path::new("gt.txt")).unwrap();
    let tr = kestrel::io::mot::parse_rows(RESULTS, Path::new("res.txt")).unwrap();
    let m = evaluate_mot_sequence(
        &SequenceInput {
            gt: &gt,
            tracker: &tr,
            seq_length: 4,
        },
        Benchmark::Mot17,
    )
    .unwrap();
    let c = m.clear.as_ref().unwrap();
    assert_eq!(
        (c.clr_tp, c.clr_fn, c.clr_fp, c.idsw, c.mt, c.pt, c.ml),
        (8, 0, 1, 1, 2, 0, 0)
    );
    assert_eq!(c.frag, 0.0);
    assert_eq!(c.mota, 0.75); // (8 - 1 - 1) / 8
    assert_eq!(c.motp, 1.0);
    let i = m.identity.as_ref().unwrap();
    // Best id pairs: 1-10 (4 frames), 2-20 or 2-30 (2 frames): IDTP 6 of 8 gt and 9 tracker boxes.
    assert_eq!((i.idtp, i.idfn, i.idfp), (6, 2, 3));
    assert_eq!(i.idf1, 6.0 / 8.5);
    let h = m.hota.as_ref().unwrap();
    // Every alpha: TP 8, FN 0, FP 1; AssA = (4 * 1 + 2 * 2/4 + 2 * 2/4) / 8 = 0.75.
    for a in 0..19 {
        assert_eq!((h.tp[a], h.fn_[a], h.fp[a]), (8.0, 0.0, 1.0));
        assert_eq!(h.det_a[a], 8.0 / 9.0);
        assert_eq!(h.ass_a[a], 0.75);
        assert_eq!(h.loc_a[a], 1.0);
    }
    assert!((m.hota() - (2.0f64 / 3.0).sqrt()).abs() < 1e-15);
    assert_eq!(
        (m.count.dets, m.count.gt_dets, m.count.ids, m.count.gt_ids),
        (9, 8, 4, 2)
    );
}

#[test]
fn cli_table_and_json() {
    let (gt, res) = split("eval_cli_ok", GT, RESULTS);
    let json = res.parent().unwrap().join("out.json");
    let out = eval(
        &gt,
        &res,
        &[
            "--json",
            json.to_str().unwrap(),
            "--threads",
            "1",
            "--trackeval-table",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    // The default summary: within 120 columns, the same COMBINED figures, a one-line summary and the legend.
    let summary = eval(&gt, &res, &["--threads", "1"]);
    let stext = String::from_utf8_lossy(&summary.stdout);
    assert!(stext.lines().all(|l| l.len() <= 120), "{stext}");
    let head: Vec<&str> = stext.lines().next().unwrap().split_whitespace().collect();
    assert_eq!(
        &head[1..],
        &[
            "HOTA", "DetA", "AssA", "MOTA", "IDF1", "IDSW", "FP", "FN", "IDs", "GT", "IDs"
        ],
        "{stext}"
    );
    let combined: Vec<&str> = stext
        .lines()
        .find(|l| l.starts_with("COMBINED"))
        .unwrap()
        .split_whitespace()
        .collect();
    assert_eq!(
        combined[4], "75.00",
        "MOTA, as the TrackEval table's 75.000: {stext}"
    );
    assert_eq!(combined[6], "1", "IDSW: {stext}");
    assert!(
        stext.contains("results pedestrian, 1 sequence(s): HOTA "),
        "{stext}"
    );
    assert!(
        stext.contains("  MOTA    higher is better: 1 - (misses + false positives + id switches)"),
        "{stext}"
    );
    assert!(
        stext.contains("  IDSW    lower is better: identity switches"),
        "{stext}"
    );
    // TrackEval-like rows: percentages with 3 decimals, counts as integers.
    let clear_row = text
        .lines()
        .skip_while(|l| !l.starts_with("CLEAR"))
        .find(|l| l.starts_with("COMBINED"))
        .unwrap();
    let fields: Vec<&str> = clear_row.split_whitespace().collect();
    assert_eq!(&fields[1..3], &["75.000", "100.000"], "{clear_row}");
    assert!(text.contains("HOTA: results-pedestrian"), "{text}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["sequences"]["SEQ-01"]["CLEAR"]["IDSW"], 1);
    assert_eq!(v["COMBINED"]["Identity"]["IDTP"], 6);
    assert_eq!(v["COMBINED"]["HOTA"]["HOTA"].as_array().unwrap().len(), 19);
    // --plot draws the per-sequence bar chart.
    let png = res.parent().unwrap().join("plot.png");
    let out = eval(&gt, &res, &["--plot", png.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(&std::fs::read(&png).unwrap()[1..4], b"PNG");
    // --metrics restricts the families (Count always stays).
    let out = eval(
        &gt,
        &res,
        &["--metrics", "clear", "--json", json.to_str().unwrap()],
    );
    assert!(out.status.success());
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let keys: Vec<&String> = v["COMBINED"].as_object().unwrap().keys().collect();
    assert_eq!(keys, ["CLEAR", "Count"]);
}

fn expect_error(name: &str, gt: &str, results: &str, bench: &str, needle: &str) {
    let (g, r) = split(name, gt, results);
    let out = kestrel(&[
        "eval",
        "--benchmark",
        bench,
        "--gt",
        g.to_str().unwrap(),
        "--results",
        r.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{name}: should fail");
    assert!(
        err.contains(needle),
        "{name}: expected `{needle}` in:\n{err}"
    );
}

#[test]
fn documented_errors() {
    // Frame beyond seqLength (line 2 of the results).
    expect_error(
        "eval_err_frame",
        GT,
        "1,10,0,0,10,20,1,-1,-1,-1\n\n5,10,0,0,10,20,1,-1,-1,-1\n",
        "MOT17",
        "SEQ-01.txt:3: Tracking data contains the following invalid timesteps in seq SEQ-01: 5",
    );
    expect_error(
        "eval_err_gt_frame",
        "1,1,0,0,10,20,1,1,1\n9,1,0,0,10,20,1,1,1\n",
        RESULTS,
        "MOT17",
        "gt.txt:2: Ground-truth data contains the following invalid timesteps in seq SEQ-01: 9",
    );
    // The same id twice in a frame.
    expect_error(
        "eval_err_dup",
        GT,
        "1,10,0,0,10,20,1,-1,-1,-1\n1,10,50,0,10,20,1,-1,-1,-1\n",
        "MOT17",
        "SEQ-01.txt:2: Tracker predicts the same ID more than once in a single timestep (seq: SEQ-01, frame: 1, ids: 10)",
    );
    expect_error(
        "eval_err_gt_dup",
        "1,1,0,0,10,20,1,1,1\n2,1,0,0,10,20,1,1,1\n2,1,5,0,10,20,1,1,1\n",
        RESULTS,
        "MOT17",
        "gt.txt:3: Ground-truth has the same ID more than once in a single timestep (seq: SEQ-01, frame: 2, ids: 1)",
    );
    // A class other than pedestrian in the results.
    expect_error(
        "eval_err_class",
        GT,
        "1,10,0,0,10,20,1,-1,-1,-1\n2,10,0,0,10,20,1,3,-1,-1\n",
        "MOT17",
        "SEQ-01.txt:2: Evaluation is only valid for pedestrian class. Non pedestrian class (3)",
    );
    // Ground-truth class outside 1..13 (only checked when preprocessing, i.e. not for MOT15).
    let bad_gt = "1,1,0,0,10,20,1,14,1\n";
    expect_error(
        "eval_err_gt_class",
        bad_gt,
        RESULTS,
        "MOT17",
        "gt.txt:1: Attempting to evaluate using invalid gt classes",
    );
    let (g, r) = split("eval_ok_mot15", bad_gt, RESULTS);
    let out = kestrel(&[
        "eval",
        "--benchmark",
        "MOT15",
        "--gt",
        g.to_str().unwrap(),
        "--results",
        r.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // Malformed rows are the reader's errors (file, line, field).
    expect_error(
        "eval_err_nan",
        GT,
        "1,10,0,0,nan,20,1,-1,-1,-1\n",
        "MOT17",
        "SEQ-01.txt:1",
    );
    expect_error("eval_err_cols", GT, "1,10,0,0\n", "MOT17", "SEQ-01.txt:1");
    // Missing results file, bad benchmark, bad metric.
    let (g, r) = split("eval_err_missing", GT, RESULTS);
    std::fs::remove_file(r.join("SEQ-01.txt")).unwrap();
    let out = kestrel(&[
        "eval",
        "--benchmark",
        "MOT17",
        "--gt",
        g.to_str().unwrap(),
        "--results",
        r.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("Tracker file not found for sequence SEQ-01")
    );
    let out = kestrel(&[
        "eval",
        "--benchmark",
        "MOT99",
        "--gt",
        g.to_str().unwrap(),
        "--results",
        r.to_str().unwrap(),
    ]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown --benchmark `MOT99`"));
    let (g, r) = split("eval_err_metric", GT, RESULTS);
    let out = eval(&g, &r, &["--metrics", "hota,mota"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown metric `mota`"));
}

#[test]
fn repeated_sequences_and_unusable_outputs_are_refused_before_evaluating() {
    let (gt, res) = split("eval_cli_guards", GT, RESULTS);
    // Listed twice, the sequence would count twice in COMBINED.
    let out = eval(&gt, &res, &["--seqs", "SEQ-01,SEQ-01"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("sequence SEQ-01 is listed twice"), "{err}");
    // The plot's folder is missing: nothing is evaluated or written, the JSON included.
    let json = res.join("../out.json");
    let plot = res.join("../missing/plot.png");
    let out = eval(
        &gt,
        &res,
        &[
            "--json",
            json.to_str().unwrap(),
            "--plot",
            plot.to_str().unwrap(),
        ],
    );
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("missing does not exist"), "{err}");
    assert!(!json.exists());
    // ... also when a seqmap lists it twice; an empty name (a stray comma) is named as such.
    let seqmap = res.join("../seqmap.txt");
    std::fs::write(&seqmap, "name\nSEQ-01\nSEQ-01\n").unwrap();
    let out = eval(&gt, &res, &["--seqmap", seqmap.to_str().unwrap()]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("sequence SEQ-01 is listed twice"));
    let out = eval(&gt, &res, &["--seqs", "SEQ-01,"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("an empty sequence name"));
    // The plot's format comes from its extension: another one is refused rather than written as PNG.
    let out = eval(&gt, &res, &["--plot", "chart.xyz"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("ending in .png or .svg"));
    // A pool of 100,000 threads is refused instead of being started.
    let out = eval(&gt, &res, &["--threads", "100000"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("expected a thread count 0..=1024"));
}

/// `kestrel eval otb --gt GT --result RESULT` plus `extra`.
fn otb(gt: &Path, result: &Path, extra: &[&str]) -> std::process::Output {
    let mut a = vec![
        "eval",
        "otb",
        "--gt",
        gt.to_str().unwrap(),
        "--result",
        result.to_str().unwrap(),
    ];
    a.extend_from_slice(extra);
    kestrel(&a)
}

#[test]
fn otb_and_det_subcommands() {
    let dir = common::temp_dir("eval_cli_otb");
    let gt = dir.join("groundtruth_rect.txt");
    std::fs::write(
        &gt,
        "100,100,40,20\n100,100,40,20\n100,100,40,20\n100,100,40,20\n",
    )
    .unwrap();
    // MOTChallenge rows with two candidates in frame 1 (the best-IoU one is used) and none in frame 4.
    let res = dir.join("result.txt");
    std::fs::write(
        &res,
        "1,1,100,100,40,20,1,-1,-1,-1\n1,2,300,300,40,20,1,-1,-1,-1\n2,1,110,100,40,20,1,-1,-1,-1\n3,1,130,105,40,20,1,-1,-1,-1\n",
    )
    .unwrap();
    let json = dir.join("otb.json");
    let out = otb(&gt, &res, &["--json", json.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["frames"], 4);
    assert_eq!(v["iou_tp"], 0.5);
    assert_eq!(v["precision_20"], 0.5);

    // Rows past the ground truth's frames are named, not dropped unsaid; the scores are the same.
    let long = dir.join("long.txt");
    let mut rows = std::fs::read_to_string(&res).unwrap();
    rows.push_str("7,1,100,100,40,20,1,-1,-1,-1\n");
    std::fs::write(&long, rows).unwrap();
    let out = otb(&gt, &long, &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("1 row(s) lie past the 4 frames") && err.contains("are not scored"),
        "{err}"
    );
    let otb_rows = dir.join("otb_rows.txt");
    std::fs::write(&otb_rows, "100,100,40,20\n100,100,40,20\n").unwrap();
    let out = otb(&gt, &otb_rows, &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("has 2 rows for the 4 frames")
            && err.contains("frames without a row are scored as misses"),
        "{err}"
    );
    // A threshold that is not a number is refused by name.
    let out = otb(&gt, &res, &["--ncd-threshold", "nan"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--ncd-threshold"));

    let dgt = dir.join("gt.txt");
    std::fs::write(
        &dgt,
        "1,1,0,0,10,10,1,1,1\n1,2,100,0,10,10,1,1,1\n2,1,0,0,10,10,1,1,1\n2,3,50,0,10,10,0,1,1\n",
    )
    .unwrap();
    let dets = dir.join("det.txt");
    std::fs::write(
        &dets,
        "1,-1,0,0,10,10,0.9\n1,-1,1,0,10,10,0.8\n2,-1,2,0,10,10,0.7\n1,-1,100,0,10,10,0.1\n",
    )
    .unwrap();
    let json = dir.join("det.json");
    let out = kestrel(&[
        "eval",
        "det",
        "--gt",
        dgt.to_str().unwrap(),
        "--dets",
        dets.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    // Same case as the library's hand-computed test (the flag-0 gt row is dropped).
    assert_eq!(
        (v["tp"].as_u64(), v["fp"].as_u64(), v["fn"].as_u64()),
        (Some(2), Some(1), Some(1))
    );
    assert!((v["map50"].as_f64().unwrap() - 5.0 / 6.0).abs() < 1e-15);

    // A class filter that keeps no ground truth at all (MOT15's rows are class -1) is said, not silent.
    let gt15 = dir.join("gt15.txt");
    std::fs::write(&gt15, "1,1,0,0,10,10,1,-1,-1,-1\n").unwrap();
    let out = kestrel(&[
        "eval",
        "det",
        "--gt",
        gt15.to_str().unwrap(),
        "--dets",
        dets.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("--gt-class 1")
            && err.contains("kept none of the 1 ground-truth rows, whose classes are -1"),
        "{err}"
    );
}
