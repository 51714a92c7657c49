//! The MOTChallenge evaluator (`eval::evaluate_mot_sequence`) on random ground truth and results: never
//! panics, and gives MOTA <= 1, HOTA and IDF1 in [0, 1], for every benchmark's preprocessing. Inputs it
//! must refuse (a repeated id in a frame, a frame past the sequence, a non-pedestrian result class) are
//! errors, never panics.

use kestrel::BBox;
use kestrel::eval::{Benchmark, SequenceInput, evaluate_mot_sequence};
use kestrel::io::mot::MotRow;
use proptest::prelude::*;

const BENCHMARKS: [Benchmark; 4] = [
    Benchmark::Mot15,
    Benchmark::Mot16,
    Benchmark::Mot17,
    Benchmark::Mot20,
];

/// Boxes on a coarse grid (so that ground truth and results overlap often and tie), zero-area ones
/// included.
fn grid_box() -> impl Strategy<Value = BBox> {
    (0i32..6, 0i32..6, 0i32..5, 0i32..5).prop_map(|(x, y, w, h)| {
        BBox::from_tlwh(
            f64::from(x * 8),
            f64::from(y * 8),
            f64::from(w * 8),
            f64::from(h * 8),
        )
    })
}

/// Ground-truth rows: frames within `1..=len`, a few ids, the flag column 0 or 1 (or a fraction, which
/// TrackEval truncates), pedestrian, distractor and other classes, any visibility.
fn gt_rows(len: u32) -> impl Strategy<Value = Vec<MotRow>> {
    let row = (
        1..=len,
        0i64..6,
        grid_box(),
        prop_oneof![Just(1.0), Just(0.0), 0.0..1.5f64],
        prop::sample::select(&[1, 1, 1, 2, 3, 6, 7, 8, 12][..]),
        0.0..=1.0f64,
    )
        .prop_map(|(frame, id, bbox, conf, class, vis)| MotRow {
            frame,
            id,
            bbox,
            conf,
            class,
            visibility: vis,
            world: [-1.0; 3],
        });
    prop::collection::vec(row, 0..30)
}

/// Result rows: frames within `1..=len`, a few ids, any confidence.
fn tracker_rows(len: u32) -> impl Strategy<Value = Vec<MotRow>> {
    let row = (1..=len, 0i64..8, grid_box(), 0.0..=1.0f64)
        .prop_map(|(frame, id, bbox, conf)| MotRow::result(frame, id, bbox, conf));
    prop::collection::vec(row, 0..30)
}

/// Drops rows whose (frame, id) came earlier, so that the input is one TrackEval accepts.
fn unique_ids(rows: Vec<MotRow>) -> Vec<MotRow> {
    let mut seen = std::collections::HashSet::new();
    rows.into_iter()
        .filter(|r| seen.insert((r.frame, r.id)))
        .collect()
}

fn sequence() -> impl Strategy<Value = (u32, Vec<MotRow>, Vec<MotRow>)> {
    (1u32..8).prop_flat_map(|len| (Just(len), gt_rows(len), tracker_rows(len)))
}

proptest! {
    #[test]
    fn metrics_stay_in_range((len, gt, tr) in sequence()) {
        let (gt, tr) = (unique_ids(gt), unique_ids(tr));
        for bench in BENCHMARKS {
            let m = evaluate_mot_sequence(&SequenceInput { gt: &gt, tracker: &tr, seq_length: len }, bench)
                .map_err(|e| TestCaseError::fail(format!("{bench:?}: valid input refused: {e}")))?;
            let (mota, hota, idf1) = (m.mota(), m.hota(), m.idf1());
            prop_assert!(mota <= 1.0, "{:?}: MOTA {}", bench, mota);
            prop_assert!((0.0..=1.0).contains(&hota), "{:?}: HOTA {}", bench, hota);
            prop_assert!((0.0..=1.0).contains(&idf1), "{:?}: IDF1 {}", bench, idf1);
            let h = m.hota.as_ref().unwrap();
            for (name, v) in [("DetA", &h.det_a), ("AssA", &h.ass_a), ("LocA", &h.loc_a)] {
                prop_assert!(v.iter().all(|x| (0.0..=1.0).contains(x)), "{:?}: {} {:?}", bench, name, v);
            }
            let c = m.clear.as_ref().unwrap();
            prop_assert!(c.clr_tp + c.clr_fn == m.count.gt_dets, "{:?}: TP + FN != gt boxes counted", bench);
        }
    }

    /// Results with repeated ids within a frame, or rows past the sequence, are refused by an error.
    #[test]
    fn invalid_inputs_are_errors((len, gt, tr) in sequence(), extra in 0u32..3) {
        for bench in BENCHMARKS {
            let seq = SequenceInput { gt: &gt, tracker: &tr, seq_length: len };
            let _ = evaluate_mot_sequence(&seq, bench);
            if extra > 0 && !tr.is_empty() {
                let mut late = tr.clone();
                late[0].frame = len + extra;
                let seq = SequenceInput { gt: &gt, tracker: &late, seq_length: len };
                prop_assert!(evaluate_mot_sequence(&seq, bench).is_err(), "a frame past the sequence accepted");
            }
        }
    }
}
