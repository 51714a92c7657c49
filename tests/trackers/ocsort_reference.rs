//! OC-SORT against the original code's output on the MOT17 val-half detections
//! (`reference/trackers/MOT17-val_half/ocsort_original`, driver in `reference/README.md`): per sequence a
//! fresh tracker with the MOT17 ablation settings (det_thresh 0.6, iou 0.3, delta_t 3, inertia 0.2,
//! max_age 30, min_hits 3), every frame from the detection file's first to its last, output filtered to
//! w*h > 100 and not w/h > 1.6, rows printed `%.2f`. The rows must be the same, ids included. The run goes
//! through the library's sequence runner, as `kestrel track` does.

use crate::common;

use kestrel::io::layout::read_split;
use kestrel::io::mot::{DetOptions, read_detections};
use kestrel::trackers::ocsort::OcSortParams;
use kestrel::trackers::{OutputFilter, Sequence, TrackerConfig, run_sequence};

fn reference_rows(text: &str) -> Vec<String> {
    let mut v: Vec<(u32, u64, String)> = text
        .lines()
        .filter(|l| !l.is_empty())
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (
                f[0].parse().unwrap(),
                f[1].parse().unwrap(),
                f[..6].join(","),
            )
        })
        .collect();
    v.sort();
    v.into_iter().map(|x| x.2).collect()
}

#[test]
fn ocsort_reproduces_the_original_row_for_row() {
    let Some(data) = common::data_dir() else {
        return;
    };
    let ref_dir = data.join("reference/trackers/MOT17-val_half/ocsort_original");
    if !ref_dir.is_dir() {
        common::skip(&format!("{} is missing", ref_dir.display()));
        return;
    }
    let mut total = 0;
    let mut differing = 0;
    let mut report = String::new();
    for seq in read_split(&data.join("MOT17/val_half")).unwrap() {
        let dets = read_detections(&seq.det_path("det.txt"), &DetOptions::default()).unwrap();
        let sequence = Sequence::new(seq.name.as_str(), dets, None);
        // The driver's filter: area > min_box_area and not `w / h > 1.6`.
        let filter = OutputFilter {
            min_area: Some(100.0),
            max_aspect: Some(1.6),
        };
        let cfg = TrackerConfig::OcSort(OcSortParams::default());
        let run = run_sequence(&cfg, &sequence, None, &filter, &mut || {});
        let mut ours: Vec<(u32, i64, String)> = run
            .rows
            .iter()
            .map(|r| {
                let [x, y, w, h] = r.bbox.tlwh();
                let (frame, id) = (r.frame, r.id);
                (
                    frame,
                    id,
                    format!("{frame},{id},{x:.2},{y:.2},{w:.2},{h:.2}"),
                )
            })
            .collect();
        ours.sort();
        let ours: Vec<String> = ours.into_iter().map(|x| x.2).collect();
        let want = reference_rows(
            &std::fs::read_to_string(ref_dir.join(format!("{}.txt", seq.name))).unwrap(),
        );
        total += want.len();
        let ours_set: std::collections::HashSet<&String> = ours.iter().collect();
        let want_set: std::collections::HashSet<&String> = want.iter().collect();
        let missing = want.iter().filter(|r| !ours_set.contains(r)).count();
        let extra = ours.iter().filter(|r| !want_set.contains(r)).count();
        differing += missing + extra;
        report += &format!(
            "{}: reference {} rows, ours {}, missing {missing}, extra {extra}\n",
            seq.name,
            want.len(),
            ours.len()
        );
        if missing + extra > 0 {
            let first = want
                .iter()
                .zip(&ours)
                .position(|(a, b)| a != b)
                .unwrap_or(want.len().min(ours.len()));
            report += &format!(
                "  first difference at sorted row {first}: want {:?}, got {:?}\n",
                want.get(first),
                ours.get(first)
            );
        }
    }
    eprintln!("{report}");
    assert_eq!(total, 43_547);
    assert_eq!(differing, 0, "{report}");
}
