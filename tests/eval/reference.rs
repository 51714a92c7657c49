//! kestrel's MOTChallenge evaluation equals TrackEval 1.3.0's full results in
//! `shared/data/reference/trackeval/*.json`: every field of HOTA (19 thresholds), CLEAR, Identity and
//! Count, per sequence and COMBINED, counts exact and fractions within 1e-9.

use crate::common;
use crate::eval_support;

use kestrel::eval::{Benchmark, SequenceList, SplitConfig, SplitRules, evaluate_split};
use serde_json::Value;

fn check(name: &str, benchmark: Benchmark, split: &str, trackers: &str) {
    let Some(data) = common::data_dir() else {
        return;
    };
    let reference: Value = serde_json::from_str(
        &std::fs::read_to_string(data.join(format!("reference/trackeval/{name}.json"))).unwrap(),
    )
    .unwrap();
    let seqs = eval_support::sequences(&reference);
    let mut cfg = SplitConfig::new(
        SplitRules::Mot(benchmark),
        data.join(split),
        data.join(trackers),
    );
    cfg.sequences = SequenceList::Names(seqs.clone());
    let ours = evaluate_split(&cfg).unwrap().to_json();
    let mut n = 0;
    for s in &seqs {
        n += eval_support::compare(
            &format!("{name}/{s}"),
            &ours["sequences"][s],
            &reference["sequences"][s],
            1e-9,
        );
    }
    n += eval_support::compare(
        &format!("{name}/COMBINED"),
        &ours["COMBINED"],
        &reference["COMBINED"],
        1e-9,
    );
    eprintln!(
        "{name}: {} sequences, {n} values equal to TrackEval",
        seqs.len()
    );
}

#[test]
fn lif_t_mot17_train_21_sequences() {
    check(
        "Lif_T",
        Benchmark::Mot17,
        "MOT17/train",
        "reference/trackers/MOT17-train/Lif_T",
    );
}

#[test]
fn linker_mot17_train() {
    check(
        "linker",
        Benchmark::Mot17,
        "MOT17/train",
        "reference/trackers/MOT17-train/linker",
    );
}

#[test]
fn sort_original_mot15_train() {
    check(
        "sort_original",
        Benchmark::Mot15,
        "MOT15/train",
        "reference/trackers/MOT15-train/sort_original",
    );
}

#[test]
fn motmetrics_test_mot15() {
    check(
        "motmetrics_test",
        Benchmark::Mot15,
        "MOT15/train",
        "reference/trackers/MOT15-train/motmetrics_test",
    );
}

#[test]
fn bytetrack_original_mot17_val_half() {
    check(
        "bytetrack_original",
        Benchmark::Mot17,
        "MOT17/val_half",
        "reference/trackers/MOT17-val_half/bytetrack_original",
    );
}

#[test]
fn ocsort_original_mot17_val_half() {
    check(
        "ocsort_original",
        Benchmark::Mot17,
        "MOT17/val_half",
        "reference/trackers/MOT17-val_half/ocsort_original",
    );
}

/// The CLI on the 21 Lif_T files (`--from-results`: the -DPM/-SDP names use the -FRCNN gt, read once),
/// its `--json` against TrackEval's.
#[test]
fn cli_lif_t_json() {
    let Some(data) = common::data_dir() else {
        return;
    };
    let out_dir = common::temp_dir("eval_reference_cli");
    let json = out_dir.join("lif_t.json");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_kestrel"))
        .args([
            "eval",
            "--benchmark",
            "MOT17",
            "--from-results",
            "--threads",
            "2",
            "--trackeval-table",
            "--json",
        ])
        .arg(&json)
        .arg("--gt")
        .arg(data.join("MOT17/train"))
        .arg("--results")
        .arg(data.join("reference/trackers/MOT17-train/Lif_T"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let ours: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let reference: Value = serde_json::from_str(
        &std::fs::read_to_string(data.join("reference/trackeval/Lif_T.json")).unwrap(),
    )
    .unwrap();
    let n = eval_support::compare(
        "cli/Lif_T",
        &ours["sequences"],
        &reference["sequences"],
        1e-9,
    ) + eval_support::compare(
        "cli/Lif_T/COMBINED",
        &ours["COMBINED"],
        &reference["COMBINED"],
        1e-9,
    );
    assert!(n > 5000);
    // The printed COMBINED CLEAR row carries the official devkit's numbers (MOTA 66.978, IDSW 791, ...).
    let text = String::from_utf8_lossy(&out.stdout);
    let row = text
        .lines()
        .skip_while(|l| !l.starts_with("CLEAR"))
        .find(|l| l.starts_with("COMBINED"))
        .unwrap();
    let f: Vec<&str> = row.split_whitespace().collect();
    assert_eq!(f[1], "66.978");
    assert_eq!(
        &f[10..18],
        &[
            "229088", "107803", "2655", "791", "679", "595", "364", "1153"
        ],
        "{row}"
    );
}
