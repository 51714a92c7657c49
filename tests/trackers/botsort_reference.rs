//! BoT-SORT against the original code's outputs (`reference/README.md`, sections botsort_original,
//! botsort_gmcfile_original, vtest/botsort_reid_original): row for row, boxes and scores within 0.01 after
//! `%.2f`, ids equal. The runs go through the library's sequence runner with the defaults of
//! [`BotSortParams`] (the reference's MOT17 settings), the frame rate of each sequence's seqinfo.ini, and
//! for the GMC run the staged GMC files; the vtest runs read the `.npy` features at frame rate 10. kestrel's
//! evaluator then scores the MOT17 outputs exactly as TrackEval scored the references (README: HOTA 66.613
//! and 68.077).

use crate::common;
use crate::eval_support;

use kestrel::eval::mot::{SequenceInput, evaluate_mot_sequence};
use kestrel::eval::{Benchmark, SequenceList, SplitConfig, SplitRules, evaluate_split};
use kestrel::io::layout::read_split;
use kestrel::io::mot::{
    DetOptions, MotRow, WriteOptions, read_detections, read_rows, write_results_with,
};
use kestrel::io::npy::{NpyOptions, read_npy_detections};
use kestrel::trackers::cmc::{CameraMotion, CmcMethod, GmcFile};
use kestrel::trackers::{
    BotSortParams, OutputFilter, Sequence, TrackerConfig, run_sequence_with_motion,
};
use std::collections::BTreeMap;
use std::path::Path;

/// (frame, id) -> [left, top, width, height, score]
type Rows = BTreeMap<(u32, i64), [f64; 5]>;

fn round2(v: f64) -> f64 {
    format!("{v:.2}").parse().unwrap()
}

fn to_rows(rows: &[MotRow], round: bool) -> Rows {
    let mut out = Rows::new();
    for r in rows {
        let [l, t, w, h] = r.bbox.tlwh();
        let v = [l, t, w, h, r.conf];
        let v = if round { v.map(round2) } else { v };
        assert!(
            out.insert((r.frame, r.id), v).is_none(),
            "duplicate id {} in frame {}",
            r.id,
            r.frame
        );
    }
    out
}

/// The rows that differ (beyond 0.01 in a printed value) or exist on one side only.
fn differences(mine: &Rows, reference: &Rows) -> Vec<String> {
    let mut diffs = Vec::new();
    for (key, a) in mine {
        match reference.get(key) {
            None => diffs.push(format!(
                "frame {} id {}: kestrel {a:?} not in the reference",
                key.0, key.1
            )),
            Some(b) if a.iter().zip(b).any(|(x, y)| (x - y).abs() > 0.01 + 1e-9) => {
                diffs.push(format!(
                    "frame {} id {}: kestrel {a:?} vs reference {b:?}",
                    key.0, key.1
                ))
            }
            Some(_) => {}
        }
    }
    for (key, b) in reference {
        if !mine.contains_key(key) {
            diffs.push(format!(
                "frame {} id {}: reference {b:?} missing from kestrel",
                key.0, key.1
            ));
        }
    }
    diffs
}

/// Runs BoT-SORT on the 7 val-half sequences (camera motion from `gmc_dir` when given) and checks every
/// row against `reference/trackers/MOT17-val_half/<name>`; then scores the outputs with kestrel's evaluator
/// against TrackEval's `reference/trackeval/<name>.json`.
fn check_mot17(name: &str, gmc_dir: Option<&str>, want_rows: usize, want_hota: f64) {
    let Some(data) = common::data_dir() else {
        return;
    };
    let out_dir = common::temp_dir(&format!("botsort_reference_{name}"));
    let (mut total, mut failures) = (0, Vec::new());
    for seq in read_split(&data.join("MOT17/val_half")).unwrap() {
        let dets = read_detections(&seq.det_path("det.txt"), &DetOptions::default()).unwrap();
        let sequence = Sequence::new(seq.name.as_str(), dets, Some(&seq.info));
        let mut cfg = TrackerConfig::BotSort(BotSortParams::default());
        cfg.set_frame_rate(seq.info.frame_rate);
        let mut motion = match gmc_dir {
            None => CameraMotion::None,
            Some(dir) => {
                cfg.set_cmc(CmcMethod::File).unwrap();
                CameraMotion::from_gmc_dir(
                    &data.join(dir),
                    &seq.name,
                    sequence.frames(None).count(),
                )
                .unwrap()
            }
        };
        let run = run_sequence_with_motion(
            &cfg,
            &sequence,
            None,
            &OutputFilter::default(),
            &mut motion,
            &mut || {},
        )
        .unwrap();
        let opts = WriteOptions {
            decimals: Some(2),
            conf_decimals: Some(2),
        };
        write_results_with(&out_dir.join(format!("{}.txt", seq.name)), &run.rows, &opts).unwrap();
        let reference = to_rows(
            &read_rows(&data.join(format!(
                "reference/trackers/MOT17-val_half/{name}/{}.txt",
                seq.name
            )))
            .unwrap(),
            false,
        );
        total += reference.len();
        let diffs = differences(&to_rows(&run.rows, true), &reference);
        eprintln!(
            "{name} {}: {} kestrel rows, {} reference rows, {} differences",
            seq.name,
            run.rows.len(),
            reference.len(),
            diffs.len()
        );
        if !diffs.is_empty() {
            failures.push(format!(
                "{}: {} differences, first: {:#?}",
                seq.name,
                diffs.len(),
                &diffs[..diffs.len().min(5)]
            ));
        }
    }
    assert_eq!(total, want_rows, "rows in the reference folder");
    assert!(failures.is_empty(), "{failures:#?}");

    // kestrel's TrackEval-exact evaluation of kestrel's own output files.
    let reference: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(data.join(format!("reference/trackeval/{name}.json"))).unwrap(),
    )
    .unwrap();
    let mut split = SplitConfig::new(
        SplitRules::Mot(Benchmark::Mot17),
        data.join("MOT17/val_half"),
        &out_dir,
    );
    split.sequences = SequenceList::Names(eval_support::sequences(&reference));
    let ours = evaluate_split(&split).unwrap().to_json();
    let n = eval_support::compare(name, &ours["COMBINED"], &reference["COMBINED"], 1e-9);
    let hota: Vec<f64> = ours["COMBINED"]["HOTA"]["HOTA"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let hota = 100.0 * hota.iter().sum::<f64>() / hota.len() as f64;
    eprintln!("{name}: HOTA {hota:.3}, {n} COMBINED values equal to TrackEval's");
    assert!(
        (hota - want_hota).abs() < 5e-4,
        "HOTA {hota} vs the README's {want_hota}"
    );
}

#[test]
fn botsort_matches_original_on_mot17_val_half() {
    check_mot17("botsort_original", None, 46_171, 66.613);
}

#[test]
fn botsort_with_gmc_files_matches_original_on_mot17_val_half() {
    check_mot17(
        "botsort_gmcfile_original",
        Some("reference/botsort_gmc/MOT17_ablation"),
        46_276,
        68.077,
    );
}

/// BoT-SORT with appearance (the `.npy` OSNet features) on vtest100 and vtest795 at 10 fps, no camera
/// motion: the reference's rows, ids included.
#[test]
fn botsort_reid_matches_original_on_vtest() {
    let Some(data) = common::data_dir() else {
        return;
    };
    for (name, want_rows) in [("vtest100", 454), ("vtest795", 4_412)] {
        let npy = data.join(format!("reference/vtest_features/{name}_yolox_osnet.npy"));
        let dets = read_npy_detections(&npy, &NpyOptions::default())
            .unwrap()
            .dets;
        let sequence = Sequence::new(name, dets, None);
        let mut cfg = TrackerConfig::BotSort(BotSortParams::default());
        cfg.set_frame_rate(10.0);
        let run = run_sequence_with_motion(
            &cfg,
            &sequence,
            None,
            &OutputFilter::default(),
            &mut CameraMotion::None,
            &mut || {},
        )
        .unwrap();
        let reference = to_rows(
            &read_rows(&data.join(format!(
                "reference/trackers/vtest/botsort_reid_original/{name}.txt"
            )))
            .unwrap(),
            false,
        );
        assert_eq!(reference.len(), want_rows);
        let diffs = differences(&to_rows(&run.rows, true), &reference);
        eprintln!(
            "{name}: {} kestrel rows, {} differences",
            run.rows.len(),
            diffs.len()
        );
        assert!(
            diffs.is_empty(),
            "{name}: {} differences, first: {:#?}",
            diffs.len(),
            &diffs[..diffs.len().min(8)]
        );
        // Without appearance the same detections give other rows: the features are used.
        let TrackerConfig::BotSort(p) = &mut cfg else {
            unreachable!()
        };
        p.with_reid = false;
        let motion_only = run_sequence_with_motion(
            &cfg,
            &sequence,
            None,
            &OutputFilter::default(),
            &mut CameraMotion::None,
            &mut || {},
        )
        .unwrap();
        let without = differences(&to_rows(&motion_only.rows, true), &reference).len();
        eprintln!("{name} without appearance: {without} differences");
        // On the first 100 frames motion alone happens to give the same rows; over the whole video the
        // features decide some matches.
        if name == "vtest795" {
            assert!(without > 0);
        }
    }
}

/// The GMC file for a sequence is found by its name without the detector suffix.
#[test]
fn gmc_file_names() {
    let Some(data) = common::data_dir() else {
        return;
    };
    let dir = data.join("reference/botsort_gmc/MOT17_ablation");
    let f = GmcFile::read(&GmcFile::path_for(&dir, "MOT17-05-FRCNN")).unwrap();
    assert_eq!(f.len(), 418);
    assert_eq!(f.path(), Path::new(&dir.join("GMC-MOT17-05.txt")));
}

/// What `botsort_reid_flow_cmc_near_original_on_vtest100` measured (the asserts allow 2 points below):
/// 92 of the 442 reference rows within 0.01 px (the warps differ slightly, so most boxes differ in the
/// second decimal), HOTA 90.06 % each way.
const MEASURED_SHARE: f64 = 0.2081;
const MEASURED_HOTA: f64 = 90.06;
const MEASURED_HOTA_BACK: f64 = 90.06;

/// HOTA of `tracker` against `gt` (both result rows; MOT15 rules: no class or distractor filtering).
fn hota_against(gt: &[MotRow], tracker: &[MotRow], seq_length: u32) -> f64 {
    // Result rows carry class -1 and visibility -1: as ground truth every row is a considered pedestrian.
    let gt: Vec<MotRow> = gt
        .iter()
        .map(|r| MotRow {
            conf: 1.0,
            class: 1,
            visibility: 1.0,
            ..*r
        })
        .collect();
    let m = evaluate_mot_sequence(
        &SequenceInput {
            gt: &gt,
            tracker,
            seq_length,
        },
        Benchmark::Mot15,
    )
    .unwrap();
    100.0 * m.hota()
}

/// `botsort_reid_cmc_original` used OpenCV's corners, LK and RANSAC (`sparseOptFlow`); kestrel's
/// `cmc=flow` is its counterpart on kestrel's own flow, so the warps differ slightly and rows are compared
/// with a tolerance: the share of reference rows kestrel reproduces (same frame and id, box within 0.01)
/// and the HOTA of each output scored against the other. vtest100 (the 100 frames in video/vtest_frames).
#[test]
fn botsort_reid_flow_cmc_near_original_on_vtest100() {
    let Some(data) = common::data_dir() else {
        return;
    };
    let npy = data.join("reference/vtest_features/vtest100_yolox_osnet.npy");
    let dets = read_npy_detections(&npy, &NpyOptions::default())
        .unwrap()
        .dets;
    let sequence = Sequence::new("vtest100", dets, None);
    let mut cfg = TrackerConfig::BotSort(BotSortParams::default());
    cfg.set_frame_rate(10.0);
    cfg.set_cmc(CmcMethod::Flow).unwrap();
    let frames_dir = data.join("video/vtest_frames");
    let images = kestrel::io::frames::list_images(&frames_dir).unwrap();
    let mut motion = CameraMotion::from_frames(images, sequence.last_frame, &frames_dir).unwrap();
    let run = run_sequence_with_motion(
        &cfg,
        &sequence,
        None,
        &OutputFilter::default(),
        &mut motion,
        &mut || {},
    )
    .unwrap();
    let reference_rows =
        read_rows(&data.join("reference/trackers/vtest/botsort_reid_cmc_original/vtest100.txt"))
            .unwrap();
    let reference = to_rows(&reference_rows, false);
    assert_eq!(reference.len(), 442);
    let mine = to_rows(&run.rows, true);
    let diffs = differences(&mine, &reference);
    let only_mine = diffs
        .iter()
        .filter(|d| d.contains("not in the reference"))
        .count();
    let differing = diffs
        .iter()
        .filter(|d| d.contains(" vs reference "))
        .count();
    let identical = reference.len() - (diffs.len() - only_mine);
    let share = identical as f64 / reference.len() as f64;
    // The printed rows (%.2f) as both sides see them.
    let rounded: Vec<MotRow> = run
        .rows
        .iter()
        .map(|r| {
            let [l, t, w, h] = r.bbox.tlwh();
            let mut r = *r;
            r.bbox = kestrel::BBox::from_tlwh(round2(l), round2(t), round2(w), round2(h));
            r.conf = round2(r.conf);
            r
        })
        .collect();
    let hota_vs_ref = hota_against(&reference_rows, &rounded, 100);
    let hota_ref_vs_mine = hota_against(&rounded, &reference_rows, 100);
    eprintln!(
        "vtest100 cmc=flow: {} kestrel rows, {} reference rows, {identical} identical ({:.2} %), {differing} \
         with other boxes, {only_mine} only in kestrel; HOTA kestrel vs reference {hota_vs_ref:.3}, reference \
         vs kestrel {hota_ref_vs_mine:.3}",
        run.rows.len(),
        reference.len(),
        100.0 * share
    );
    assert!(share >= MEASURED_SHARE - 0.02, "share {share}");
    assert!(hota_vs_ref >= MEASURED_HOTA - 2.0, "HOTA {hota_vs_ref}");
    assert!(
        hota_ref_vs_mine >= MEASURED_HOTA_BACK - 2.0,
        "HOTA {hota_ref_vs_mine}"
    );
}
