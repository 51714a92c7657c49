//! StrongSORT against the original code's output (`reference/trackers/vtest/strongsort_original`:
//! dyhBUPT/StrongSORT with `--NSA --EMA --MC --woC`, scikit-learn 0.19.2's Hungarian solver; settings in
//! `reference/README.md`). kestrel's strongsort with its defaults must give the same rows, ids included;
//! with SciPy's solver instead (`scipy_assignment=true`) ids 28 and 29 of vtest795 swap from frame 506 on,
//! as the README documents for the original run that way.

use crate::deepsort_reference::check_against_reference;

use kestrel::trackers::TrackerConfig;
use kestrel::trackers::params::StrongSortParams;

#[test]
fn strongsort_reproduces_the_original_on_vtest100() {
    let cfg = TrackerConfig::StrongSort(StrongSortParams::default());
    if let Some(n) = check_against_reference(&cfg, "strongsort_original", "vtest100") {
        assert_eq!(n, 446);
    }
}

#[test]
fn strongsort_reproduces_the_original_on_vtest795() {
    let cfg = TrackerConfig::StrongSort(StrongSortParams::default());
    if let Some(n) = check_against_reference(&cfg, "strongsort_original", "vtest795") {
        assert_eq!(n, 4387);
    }
}

/// The solver decides ids: with SciPy's `linear_sum_assignment` the rows are those of the reference
/// with ids 28 and 29 exchanged from their first row (frame 506) on, 384 rows, boxes unchanged — what the
/// README reports for the original run with `--la scipy`.
#[test]
fn strongsort_with_scipy_ties_swaps_ids_28_and_29_of_vtest795() {
    use crate::common;
    use crate::deepsort_reference::parse_rows;
    use kestrel::io::npy::{NpyOptions, read_npy_detections};
    use kestrel::trackers::{OutputFilter, Sequence, run_sequence};
    let (Some(npy), Some(want)) = (
        common::data("reference/vtest_features/vtest795_yolox_osnet.npy"),
        common::data("reference/trackers/vtest/strongsort_original/vtest795.txt"),
    ) else {
        return;
    };
    let p = StrongSortParams {
        scipy_assignment: true,
        ..Default::default()
    };
    let file = read_npy_detections(&npy, &NpyOptions::default()).unwrap();
    let run = run_sequence(
        &TrackerConfig::StrongSort(p),
        &Sequence::new("vtest795", file.dets, None),
        Some(1),
        &OutputFilter::default(),
        &mut || {},
    );
    let want = parse_rows(&std::fs::read_to_string(want).unwrap());
    assert_eq!(run.rows.len(), want.len());
    let key = |f: u32, id: i64, b: &[f64; 4]| {
        format!("{f},{id},{:.2},{:.2},{:.2},{:.2}", b[0], b[1], b[2], b[3])
    };
    let mut wanted: Vec<String> = want.iter().map(|w| key(w.0, w.1, &w.2)).collect();
    let mut ours_raw: Vec<String> = Vec::new();
    let mut ours_swapped: Vec<String> = Vec::new();
    let mut swapped = 0;
    for r in &run.rows {
        let b = r.bbox.tlwh();
        ours_raw.push(key(r.frame, r.id, &b));
        let id = match r.id {
            28 => 29,
            29 => 28,
            id => id,
        };
        swapped += usize::from(id != r.id);
        ours_swapped.push(key(r.frame, id, &b));
    }
    for v in [&mut wanted, &mut ours_raw, &mut ours_swapped] {
        v.sort();
    }
    assert_ne!(ours_raw, wanted, "SciPy's ties should change ids");
    assert_eq!(ours_swapped, wanted);
    let first = run
        .rows
        .iter()
        .find(|r| r.id == 28 || r.id == 29)
        .map(|r| r.frame);
    assert_eq!((swapped, first), (384, Some(506)));
}
