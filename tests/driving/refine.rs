//! `kestrel refine` against the originals: StrongSORT's GSI (`reference/trackers/vtest/strongsort_gsi_original`,
//! StrongSORT's own `GSInterpolation(interval 20, tau 10)` on `strongsort_original`) box for box, and
//! ByteTrack's interpolation (`tools/interpolation.py` `dti(n_min 5, n_dti 20)`) on ByteTrack's MOT17 val-half
//! output, whose TrackEval figures are recorded below.
use crate::common;

use kestrel::eval::{Benchmark, SequenceInput, combine, evaluate_mot_sequence};
use kestrel::io::layout::read_split;
use kestrel::io::mot::{read_results, read_rows};
use kestrel::refine::{Interpolation, RefineParams, refine_mot};
use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn kestrel(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_kestrel"))
        .args(args)
        .output()
        .expect("run kestrel")
}

#[test]
fn gsi_reproduces_strongsort() {
    let Some(vtest) = common::data("reference/trackers/vtest") else {
        return;
    };
    let out = common::temp_dir("driving_refine_gsi");
    let o = kestrel(&[
        "refine",
        "--in",
        s(&vtest.join("strongsort_original")),
        "--out",
        s(&out),
        "--gsi",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for (seq, rows) in [("vtest100", 483), ("vtest795", 4682)] {
        let theirs =
            read_results(&vtest.join(format!("strongsort_gsi_original/{seq}.txt"))).unwrap();
        // The reference's documented order: grouped by id (ascending), frames ascending within an id.
        let keys: Vec<(i64, u32)> = theirs.iter().map(|r| (r.id, r.frame)).collect();
        assert!(
            keys.windows(2).all(|w| w[0] < w[1]),
            "{seq}: reference order"
        );
        let ours = read_results(&out.join(format!("{seq}.txt"))).unwrap();
        // kestrel writes frame by frame (ids ascending within a frame).
        assert!(
            ours.windows(2)
                .all(|w| (w[0].frame, w[0].id) < (w[1].frame, w[1].id))
        );
        assert_eq!((ours.len(), theirs.len()), (rows, rows), "{seq}");
        let by_key: BTreeMap<(i64, u32), _> = ours.iter().map(|r| ((r.id, r.frame), r)).collect();
        let mut worst = 0.0f64;
        for t in &theirs {
            let o = by_key
                .get(&(t.id, t.frame))
                .unwrap_or_else(|| panic!("{seq}: no row for id {} frame {}", t.id, t.frame));
            for (a, b) in o.bbox.tlwh().iter().zip(t.bbox.tlwh()) {
                worst = worst.max((a - b).abs());
            }
            assert_eq!(o.conf, 1.0);
        }
        // Both are written with 2 decimals: at most one unit of the last one apart.
        assert!(worst <= 0.01 + 1e-9, "{seq}: worst box difference {worst}");
    }
}

/// TrackEval 1.3.0 (COMBINED, MOT17 val-half gt) on ByteTrack's `dti(n_min=5, n_dti=20)` output of
/// `bytetrack_original`; before: `reference/trackeval/bytetrack_original.json`.
const DTI_HOTA: f64 = 0.6788001351134392;
const DTI_MOTA: f64 = 0.7910929671553164;
const DTI_IDF1: f64 = 0.7922410090202663;
const BEFORE_HOTA: f64 = 0.6688217134383262;
const BEFORE_IDF1: f64 = 0.7832611541947829;

#[test]
fn interpolation_raises_bytetrack_hota_and_idf1_on_mot17_val_half() {
    let (Some(split), Some(res)) = (
        common::data("MOT17/val_half"),
        common::data("reference/trackers/MOT17-val_half/bytetrack_original"),
    ) else {
        return;
    };
    let params = RefineParams {
        min_len: 0,
        interpolation: Interpolation::Linear {
            max_gap: 20,
            min_rows: 5,
        },
    };
    let mut before = Vec::new();
    let mut after = Vec::new();
    for seq in read_split(&split).unwrap() {
        let gt = read_rows(&seq.gt_path()).unwrap();
        let rows = read_results(&res.join(format!("{}.txt", seq.name))).unwrap();
        let refined = refine_mot(&rows, &params);
        for (rows, out) in [(&rows, &mut before), (&refined, &mut after)] {
            let input = SequenceInput {
                gt: &gt,
                tracker: rows,
                seq_length: seq.info.seq_length,
            };
            out.push(evaluate_mot_sequence(&input, Benchmark::Mot17).unwrap());
        }
    }
    let (b, a) = (combine(&before), combine(&after));
    assert!((b.hota() - BEFORE_HOTA).abs() < 1e-9 && (b.idf1() - BEFORE_IDF1).abs() < 1e-9);
    assert!(
        (a.hota() - DTI_HOTA).abs() < 1e-9
            && (a.mota() - DTI_MOTA).abs() < 1e-9
            && (a.idf1() - DTI_IDF1).abs() < 1e-9,
        "HOTA {} MOTA {} IDF1 {}",
        a.hota(),
        a.mota(),
        a.idf1()
    );
    assert!(a.hota() > b.hota() && a.idf1() > b.idf1());
}

#[test]
fn cli_prints_the_change_against_ground_truth() {
    let (Some(split), Some(res)) = (
        common::data("MOT17/val_half"),
        common::data("reference/trackers/MOT17-val_half/bytetrack_original"),
    ) else {
        return;
    };
    let out = common::temp_dir("driving_refine_cli");
    let o = kestrel(&[
        "refine",
        "--in",
        s(&res),
        "--out",
        s(&out),
        "--interpolate",
        "20",
        "--gt",
        s(&split),
        "--benchmark",
        "MOT17",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    let change = text
        .lines()
        .find(|l| l.starts_with("pedestrian change"))
        .unwrap_or_else(|| panic!("{text}"));
    let v: Vec<f64> = change
        .split_whitespace()
        .skip(2)
        .map(|x| x.parse().unwrap())
        .collect();
    // HOTA, MOTA, IDF1 change, in points: the files carry 2 decimals, the library test the exact values.
    assert!(
        (v[0] - 100.0 * (DTI_HOTA - BEFORE_HOTA)).abs() < 0.01,
        "{change}"
    );
    assert!(
        (v[2] - 100.0 * (DTI_IDF1 - BEFORE_IDF1)).abs() < 0.01,
        "{change}"
    );
    assert_eq!(std::fs::read_dir(&out).unwrap().count(), 7);
    // Refusals: nothing asked, both interpolations, --in as --out.
    for bad in [
        vec!["refine", "--in", s(&res), "--out", s(&out)],
        vec![
            "refine",
            "--in",
            s(&res),
            "--out",
            s(&out),
            "--gsi",
            "--interpolate",
            "5",
        ],
        vec!["refine", "--in", s(&out), "--out", s(&out), "--gsi"],
    ] {
        let o = kestrel(&bad);
        assert!(!o.status.success(), "{bad:?}");
    }
}
