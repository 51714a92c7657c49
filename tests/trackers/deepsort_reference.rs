//! DeepSORT against the original code's output on the vtest detections with OSNet features
//! (`reference/trackers/vtest/deepsort_original`, made from `reference/vtest_features/*.npy` by
//! nwojke/deep_sort unmodified; driver and settings in `reference/README.md`). kestrel's deepsort with its
//! defaults (the same settings) over frames 1..last, through the library's sequence runner as `kestrel
//! track --dets X.npy` runs it, must give the same rows in the same order, ids included; boxes are compared
//! at the reference's printed precision (`%.2f`), allowing one unit in the last digit for values that
//! round differently.

use crate::common;

use kestrel::io::npy::{NpyOptions, read_npy_detections};
use kestrel::trackers::{OutputFilter, Sequence, TrackerConfig, run_sequence};

/// `frame, id, x, y, w, h` of a result file.
pub fn parse_rows(text: &str) -> Vec<(u32, i64, [f64; 4])> {
    text.lines()
        .filter(|l| !l.is_empty())
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let n = |i: usize| f[i].parse::<f64>().unwrap();
            (
                f[0].parse().unwrap(),
                f[1].parse().unwrap(),
                [n(2), n(3), n(4), n(5)],
            )
        })
        .collect()
}

/// Runs `cfg` on `vtest_features/<seq>_yolox_osnet.npy` and compares with `<reference>/<seq>.txt` row for
/// row; returns (rows compared, report) or panics with the first differences.
pub fn check_against_reference(cfg: &TrackerConfig, reference: &str, seq: &str) -> Option<usize> {
    let npy = common::data(&format!("reference/vtest_features/{seq}_yolox_osnet.npy"))?;
    let want_path = common::data(&format!("reference/trackers/vtest/{reference}/{seq}.txt"))?;
    let file = read_npy_detections(&npy, &NpyOptions::default()).unwrap();
    assert_eq!(file.feature_dim, 512);
    // The driver runs frames 1..max detection frame (every frame has detections).
    let sequence = Sequence::new(seq, file.dets, None);
    let run = run_sequence(
        cfg,
        &sequence,
        Some(1),
        &OutputFilter::default(),
        &mut || {},
    );
    let ours: Vec<(u32, i64, [f64; 4])> = run
        .rows
        .iter()
        .map(|r| (r.frame, r.id, r.bbox.tlwh()))
        .collect();
    let want = parse_rows(&std::fs::read_to_string(&want_path).unwrap());
    let mut bad = Vec::new();
    for (k, (o, w)) in ours.iter().zip(&want).enumerate() {
        let box_ok =
            o.2.iter()
                .zip(&w.2)
                .all(|(a, b)| (format!("{a:.2}").parse::<f64>().unwrap() - b).abs() <= 0.0100001);
        if o.0 != w.0 || o.1 != w.1 || !box_ok {
            bad.push(format!("row {k}: ours {o:?}, reference {w:?}"));
        }
    }
    assert!(
        bad.is_empty() && ours.len() == want.len(),
        "{reference}/{seq}: {} rows vs {} in the reference, {} differ; first: {:#?}",
        ours.len(),
        want.len(),
        bad.len(),
        &bad[..bad.len().min(8)]
    );
    Some(want.len())
}

#[test]
fn deepsort_reproduces_the_original_on_vtest100() {
    let cfg = TrackerConfig::DeepSort(Default::default());
    if let Some(n) = check_against_reference(&cfg, "deepsort_original", "vtest100") {
        assert_eq!(n, 580);
    }
}

#[test]
fn deepsort_reproduces_the_original_on_vtest795() {
    let cfg = TrackerConfig::DeepSort(Default::default());
    if let Some(n) = check_against_reference(&cfg, "deepsort_original", "vtest795") {
        assert_eq!(n, 5340);
    }
}
