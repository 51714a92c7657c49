//! `--tracker best` on the two benchmarks its settings were chosen on (docs/best.md): the MOT17 val-half
//! detections with BoT-SORT's GMC files, where it must beat BoT-SORT's 68.077 HOTA (the best original
//! there) and reach 69.0 (70.0 after `kestrel refine`'s interpolation), and MOT15 train with SORT's
//! detections, where the same settings must not score below ByteTrack.
//! Runs through the library's sequence runner as `kestrel track --mot-dir` does, scored by kestrel's
//! TrackEval-exact evaluator; the figures asserted are those `scripts/sweep_best.sh` prints for the same
//! runs through the CLI.

use crate::common;

use kestrel::eval::{Benchmark, SplitConfig, SplitRules, evaluate_split};
use kestrel::io::layout::read_split;
use kestrel::io::mot::{
    DetOptions, WriteOptions, read_detections, read_results, write_results_with,
};
use kestrel::refine::{Interpolation, RefineParams, refine_mot};
use kestrel::trackers::cmc::{CameraMotion, CmcMethod};
use kestrel::trackers::{
    OutputFilter, Sequence, TrackerConfig, TrackerKind, run_sequence_with_motion,
};
use std::path::{Path, PathBuf};

/// BoT-SORT with its GMC files on the val half (reference/README.md, botsort_gmcfile_original).
const BOTSORT_GMC_HOTA: f64 = 68.077;
/// The goals on the val half: online, and after offline refinement.
const GOAL_HOTA: f64 = 69.0;
const GOAL_REFINED_HOTA: f64 = 70.0;
/// What `best` reaches there with its defaults (scripts/sweep_best.sh, "best (defaults)"); docs/best.md
/// says what each part gave.
const BEST_VAL_HALF_HOTA: f64 = 69.032;
/// The same rows after `kestrel refine --interpolate 20` (ByteTrack's linear interpolation, n_dti 20).
const BEST_REFINED_HOTA: f64 = 70.621;
/// MOT15 train with SORT's detections: best's defaults and ByteTrack's defaults.
const BEST_MOT15_HOTA: f64 = 37.593;
const BYTETRACK_MOT15_HOTA: f64 = 37.386;

/// Tracks every sequence of `split` with `kind`'s defaults at the sequence's frame rate (camera motion
/// from the GMC files in `gmc` when given), writes the rows as `kestrel track --out-dir` does (two
/// decimals) and returns the folder.
fn track_split(
    data: &Path,
    split: &str,
    det_name: &str,
    kind: TrackerKind,
    gmc: Option<&str>,
) -> PathBuf {
    let out = common::temp_dir(&format!(
        "best_benchmarks_{}_{}",
        kind.name(),
        split.replace('/', "_")
    ));
    for seq in read_split(&data.join(split)).unwrap() {
        let dets = read_detections(&seq.det_path(det_name), &DetOptions::default()).unwrap();
        let sequence = Sequence::new(seq.name.as_str(), dets, Some(&seq.info));
        let mut cfg = TrackerConfig::defaults(kind);
        cfg.set_frame_rate(seq.info.frame_rate);
        let mut motion = match gmc {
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
        write_results_with(&out.join(format!("{}.txt", seq.name)), &run.rows, &opts).unwrap();
    }
    out
}

/// The COMBINED HOTA (percent) of the result folder `results` on `split`.
fn hota(data: &Path, split: &str, results: &Path, benchmark: Benchmark) -> f64 {
    let cfg = SplitConfig::new(SplitRules::Mot(benchmark), data.join(split), results);
    let json = evaluate_split(&cfg).unwrap().to_json();
    let hota: Vec<f64> = json["COMBINED"]["HOTA"]["HOTA"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    100.0 * hota.iter().sum::<f64>() / hota.len() as f64
}

/// Tracks `split` (see [`track_split`]) and scores it.
fn hota_of(
    data: &Path,
    split: &str,
    det_name: &str,
    kind: TrackerKind,
    gmc: Option<&str>,
    benchmark: Benchmark,
) -> f64 {
    let out = track_split(data, split, det_name, kind, gmc);
    hota(data, split, &out, benchmark)
}

/// Online, then refined as `kestrel refine --in OUT --out REFINED --interpolate 20` does: the written
/// rows read back, ByteTrack's linear interpolation, written with two decimals again.
#[test]
fn best_reaches_69_on_mot17_val_half_and_70_refined() {
    let Some(data) = common::data_dir() else {
        return;
    };
    let split = "MOT17/val_half";
    let out = track_split(
        &data,
        split,
        "det.txt",
        TrackerKind::Best,
        Some("reference/botsort_gmc/MOT17_ablation"),
    );
    let online = hota(&data, split, &out, Benchmark::Mot17);
    eprintln!("best on MOT17 val-half with the GMC files: HOTA {online:.3}");
    assert!(
        online > BOTSORT_GMC_HOTA,
        "HOTA {online} <= {BOTSORT_GMC_HOTA}"
    );
    assert!(online >= GOAL_HOTA, "HOTA {online} < {GOAL_HOTA}");
    assert!(
        (online - BEST_VAL_HALF_HOTA).abs() < 5e-4,
        "HOTA {online} vs the sweep's {BEST_VAL_HALF_HOTA}"
    );

    let refined_dir = common::temp_dir("best_benchmarks_refined");
    let params = RefineParams {
        min_len: 0,
        interpolation: Interpolation::Linear {
            max_gap: 20,
            min_rows: 5,
        },
    };
    let opts = WriteOptions {
        decimals: Some(2),
        conf_decimals: Some(2),
    };
    let mut files = 0;
    for entry in std::fs::read_dir(&out).unwrap() {
        let path = entry.unwrap().path();
        let rows = read_results(&path).unwrap();
        let refined = refine_mot(&rows, &params);
        assert!(
            refined.len() > rows.len(),
            "{}: nothing interpolated",
            path.display()
        );
        write_results_with(
            &refined_dir.join(path.file_name().unwrap()),
            &refined,
            &opts,
        )
        .unwrap();
        files += 1;
    }
    assert_eq!(files, 7);
    let refined = hota(&data, split, &refined_dir, Benchmark::Mot17);
    eprintln!("... after linear interpolation (20): HOTA {refined:.3}");
    assert!(
        refined >= GOAL_REFINED_HOTA,
        "refined HOTA {refined} < {GOAL_REFINED_HOTA}"
    );
    assert!(
        (refined - BEST_REFINED_HOTA).abs() < 5e-4,
        "refined HOTA {refined} vs kestrel refine's {BEST_REFINED_HOTA}"
    );
}

#[test]
fn best_not_below_bytetrack_on_mot15_train() {
    let Some(data) = common::data_dir() else {
        return;
    };
    let split = "MOT15/train";
    let det = "sort_frcnn_det.txt";
    let best = hota_of(&data, split, det, TrackerKind::Best, None, Benchmark::Mot15);
    let byte = hota_of(
        &data,
        split,
        det,
        TrackerKind::ByteTrack,
        None,
        Benchmark::Mot15,
    );
    eprintln!("MOT15 train, SORT's detections: best HOTA {best:.3}, bytetrack {byte:.3}");
    assert!(best >= byte, "best {best} below bytetrack {byte}");
    assert!((best - BEST_MOT15_HOTA).abs() < 5e-4, "best {best}");
    assert!(
        (byte - BYTETRACK_MOT15_HOTA).abs() < 5e-4,
        "bytetrack {byte}"
    );
}
