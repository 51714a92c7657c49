//! kestrel's SORT against the original SORT code's output (reference/trackers/MOT15-train/sort_original):
//! same frames, boxes within 0.01 px (the reference prints `%.2f`), ids equal up to a consistent
//! relabelling (the original's class-level id counter keeps counting across sequences), on all 11 MOT15
//! train sequences with SORT's own Faster R-CNN detections.
use crate::common;

use kestrel::io::mot::{DetOptions, read_detections, read_rows};
use kestrel::trackers::{OutputFilter, Sequence, SortParams, TrackerConfig, run_sequence};
use std::collections::{BTreeMap, HashMap};
use std::path::Path;

const SEQUENCES: [&str; 11] = [
    "ADL-Rundle-6",
    "ADL-Rundle-8",
    "ETH-Bahnhof",
    "ETH-Pedcross2",
    "ETH-Sunnyday",
    "KITTI-13",
    "KITTI-17",
    "PETS09-S2L1",
    "TUD-Campus",
    "TUD-Stadtmitte",
    "Venice-2",
];

/// A result row rounded as `%.2f` prints it.
#[derive(Debug, Clone, Copy)]
struct Row {
    id: i64,
    b: [f64; 4],
}

fn round2(v: f64) -> f64 {
    format!("{v:.2}").parse().unwrap()
}

fn close(a: &[f64; 4], b: &[f64; 4]) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 0.01 + 1e-9)
}

/// Runs SORT like sort.py's `__main__`: frames 1 ..= the last frame of the detection file, through the
/// library's sequence runner (what `kestrel track` runs).
fn run_sort(det_path: &Path) -> BTreeMap<u32, Vec<Row>> {
    let dets = read_detections(det_path, &DetOptions::default()).unwrap();
    let seq = Sequence::new(det_path.display().to_string(), dets, None);
    let cfg = TrackerConfig::Sort(SortParams::default());
    let run = run_sequence(&cfg, &seq, Some(1), &OutputFilter::default(), &mut || {});
    let mut out: BTreeMap<u32, Vec<Row>> = BTreeMap::new();
    for r in &run.rows {
        out.entry(r.frame).or_default().push(Row {
            id: r.id,
            b: r.bbox.tlwh().map(round2),
        });
    }
    out
}

/// Compares one sequence; returns a list of human-readable differences (empty when equal).
fn compare(mine: &BTreeMap<u32, Vec<Row>>, reference: &BTreeMap<u32, Vec<Row>>) -> Vec<String> {
    let mut diffs = Vec::new();
    let mut mine_to_ref: HashMap<i64, i64> = HashMap::new();
    let mut ref_to_mine: HashMap<i64, i64> = HashMap::new();
    let frames: std::collections::BTreeSet<u32> =
        mine.keys().chain(reference.keys()).copied().collect();
    for f in frames {
        let empty = Vec::new();
        let a = mine.get(&f).unwrap_or(&empty);
        let b = reference.get(&f).unwrap_or(&empty);
        let mut used = vec![false; b.len()];
        for r in a {
            // Prefer the reference row whose id the mapping already names, else any row with this box.
            let want = mine_to_ref.get(&r.id).copied();
            let pick = b
                .iter()
                .enumerate()
                .filter(|(k, q)| !used[*k] && close(&q.b, &r.b))
                .min_by_key(|(_, q)| if Some(q.id) == want { 0 } else { 1 })
                .map(|(k, _)| k);
            match pick {
                None => diffs.push(format!(
                    "frame {f}: kestrel row id {} {:?} not in the reference",
                    r.id, r.b
                )),
                Some(k) => {
                    used[k] = true;
                    let rid = b[k].id;
                    let m1 = *mine_to_ref.entry(r.id).or_insert(rid);
                    let m2 = *ref_to_mine.entry(rid).or_insert(r.id);
                    if m1 != rid || m2 != r.id {
                        diffs.push(format!(
                            "frame {f}: id relabelling inconsistent: kestrel {} -> reference {rid} (earlier {m1} / {m2})",
                            r.id
                        ));
                    }
                }
            }
        }
        for (k, q) in b.iter().enumerate() {
            if !used[k] {
                diffs.push(format!(
                    "frame {f}: reference row id {} {:?} missing from kestrel",
                    q.id, q.b
                ));
            }
        }
    }
    diffs
}

#[test]
fn sort_matches_original_on_mot15_train() {
    let Some(data) = common::data_dir() else {
        return;
    };
    let mut total_rows = 0;
    let mut failures = Vec::new();
    for seq in SEQUENCES {
        let det = data.join(format!("MOT15/train/{seq}/det/sort_frcnn_det.txt"));
        let ref_path = data.join(format!(
            "reference/trackers/MOT15-train/sort_original/{seq}.txt"
        ));
        let mine = run_sort(&det);
        let mut reference: BTreeMap<u32, Vec<Row>> = BTreeMap::new();
        for r in read_rows(&ref_path).unwrap() {
            reference.entry(r.frame).or_default().push(Row {
                id: r.id,
                b: r.bbox.tlwh(),
            });
        }
        let n_ref: usize = reference.values().map(Vec::len).sum();
        let n_mine: usize = mine.values().map(Vec::len).sum();
        total_rows += n_ref;
        let diffs = compare(&mine, &reference);
        eprintln!(
            "{seq}: {n_mine} kestrel rows, {n_ref} reference rows, {} differences",
            diffs.len()
        );
        if !diffs.is_empty() {
            failures.push(format!(
                "{seq}: {} differences, first: {:?}",
                diffs.len(),
                &diffs[..diffs.len().min(5)]
            ));
        }
    }
    assert_eq!(total_rows, 28_203, "the reference folder holds 28,203 rows");
    assert!(failures.is_empty(), "{failures:#?}");
}
