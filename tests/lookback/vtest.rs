//! vtest (people, 10 fps, 100 frames) with YOLOX-Nano's person detections of every frame
//! (`reference/yolox_vtest/`), virtual clock, skips 0-9; no human ground truth: HOTA against the
//! every-frame mode's tracks at skip 0, as the issue specifies. One sweep per test binary.
//!
//! That reference starts a track from every detection (scores from 0.3) and keeps every one-off false
//! positive; lookback-plus's identity filters (ByteTrack's two stages, birth score, confirmation, lost-track
//! buffer; `docs/lookback-identity.md`) leave those out on purpose, which this reference scores as misses
//! (HOTA 50.5 at skip 4 with them, 64.7 without). The sweep runs lookback-plus without them, so that the
//! boxes its motion gives are compared like for like; the other modes read none of these parameters.

use crate::common;

use kestrel::io::mot::{WriteOptions, write_gt, write_results};
use kestrel::io::seqinfo::SeqInfo;
use kestrel::lookback::{
    Clock, FileDetector, LookbackParams, Mode, NcdThreshold, PreparedFrames, RunConfig,
    SweepConfig, SweepGroundTruth, SweepResult, run_prepared, sweep_prepared,
};
use std::process::Command;
use std::sync::OnceLock;

/// The prepared frames and the sweep's configuration.
fn setup() -> Option<(PreparedFrames, SweepConfig)> {
    let dir = common::data("video/vtest_frames")?;
    let dets = common::data("reference/yolox_vtest/vtest_dets.txt")?;
    let frames = kestrel::io::frames::list_images(&dir).unwrap();
    assert_eq!(frames.len(), 100);
    let mut det = FileDetector::from_file(&dets).unwrap();
    let prepared = PreparedFrames::new(&frames, 3, &mut det).unwrap();
    let cfg = SweepConfig {
        modes: vec![
            Mode::Lookback,
            Mode::LookbackPlus,
            Mode::MotionOff,
            Mode::EveryFrame,
        ],
        skips: (0..10).collect(),
        clock: Clock::Virtual {
            fps: 10.0,
            detector_ms: None,
        },
        params: without_identity_filters(),
        frame_rate: 10.0,
        gt: SweepGroundTruth::None,
        ncd: NcdThreshold::Calibrated,
    };
    Some((prepared, cfg))
}

/// The default parameters with lookback-plus's identity filters off (see the module documentation).
fn without_identity_filters() -> LookbackParams {
    let mut p = LookbackParams::default();
    for (k, v) in [
        ("plus.high_score", "0"),
        ("plus.birth_score", "0"),
        ("plus.confirm", "false"),
        ("plus.lost_answers", "0"),
        ("plus.centre_association", "false"),
    ] {
        p.set(k, v).unwrap();
    }
    p
}

fn sweep() -> Option<&'static SweepResult> {
    static R: OnceLock<Option<SweepResult>> = OnceLock::new();
    R.get_or_init(|| {
        let (prepared, cfg) = setup()?;
        let r = sweep_prepared(&prepared, &cfg, &|| {}).unwrap();
        for row in &r.runs {
            eprintln!(
                "{:<14} skip {} HOTA {:6.2}% IDF1 {:6.2}%",
                row.mode,
                row.skip,
                row.hota.unwrap() * 100.0,
                row.idf1.unwrap() * 100.0
            );
        }
        Some(r)
    })
    .as_ref()
}

fn hota(r: &SweepResult, mode: Mode, skip: u32) -> f64 {
    r.runs
        .iter()
        .find(|x| x.mode == mode.name() && x.skip == skip)
        .and_then(|x| x.hota)
        .unwrap()
}

/// The sweep's reference is every-frame's own output at skip 0 (every box a ground-truth object): scored
/// against it, every-frame gets HOTA 1, and the other runs get what TrackEval, run here on the same rows
/// written as a MOT15 sequence, gives them.
#[test]
fn every_frame_is_its_own_reference() {
    let Some(r) = sweep() else { return };
    let (Some((prepared, cfg)), Some(python)) = (setup(), common::python()) else {
        return;
    };
    assert!((hota(r, Mode::EveryFrame, 0) - 1.0).abs() < 1e-12);
    let runs = [
        (Mode::EveryFrame, 0),
        (Mode::Lookback, 4),
        (Mode::MotionOff, 9),
    ];
    let configs: Vec<RunConfig> = runs
        .iter()
        .map(|&(mode, skip)| RunConfig {
            mode,
            skip,
            clock: cfg.clock,
            params: cfg.params.clone(),
            frame_rate: cfg.frame_rate,
        })
        .collect();
    let outs = run_prepared(&prepared, &configs, &|| {}).unwrap();
    let tmp = common::temp_dir("lookback-vtest-reference");
    let seq = tmp.join("gt/vtest");
    std::fs::create_dir_all(seq.join("gt")).unwrap();
    let mut gt = outs[0].output.rows();
    for row in &mut gt {
        (row.conf, row.class, row.visibility) = (1.0, 1, 1.0);
    }
    write_gt(&seq.join("gt/gt.txt"), &gt, &WriteOptions::default()).unwrap();
    SeqInfo {
        name: "vtest".into(),
        im_dir: "img1".into(),
        frame_rate: 10.0,
        seq_length: 100,
        im_width: 768,
        im_height: 576,
        im_ext: ".jpg".into(),
    }
    .write(&seq.join("seqinfo.ini"))
    .unwrap();
    for ((mode, skip), run) in runs.iter().zip(&outs) {
        let results = tmp.join(format!("{mode}-{skip}"));
        std::fs::create_dir_all(&results).unwrap();
        write_results(&results.join("vtest.txt"), &run.output.rows()).unwrap();
        let json = tmp.join(format!("{mode}-{skip}.json"));
        let status = Command::new(&python)
            .arg(common::repo_dir().join("scripts/trackeval_run.py"))
            .args(["mot", "--benchmark", "MOT15", "--seqs", "vtest", "--gt"])
            .arg(tmp.join("gt"))
            .arg("--results")
            .arg(&results)
            .arg("--json")
            .arg(&json)
            .output()
            .expect("running TrackEval");
        assert!(
            status.status.success(),
            "TrackEval failed:\n{}",
            String::from_utf8_lossy(&status.stderr)
        );
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        let seq = &v["sequences"]["vtest"];
        let alphas: Vec<f64> = seq["HOTA"]["HOTA"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        let theirs = alphas.iter().sum::<f64>() / alphas.len() as f64;
        let row = r
            .runs
            .iter()
            .find(|x| x.mode == mode.name() && x.skip == *skip)
            .unwrap();
        eprintln!("{mode} skip {skip}: HOTA {theirs} (TrackEval)");
        assert!(
            (row.hota.unwrap() - theirs).abs() < 1e-9,
            "{mode} skip {skip} HOTA"
        );
        let idf1 = seq["Identity"]["IDF1"].as_f64().unwrap();
        assert!(
            (row.idf1.unwrap() - idf1).abs() < 1e-9,
            "{mode} skip {skip} IDF1"
        );
        let mota = seq["CLEAR"]["MOTA"].as_f64().unwrap();
        assert!(
            (row.mota.unwrap() - mota).abs() < 1e-9,
            "{mode} skip {skip} MOTA"
        );
    }
    // The other two are not copies of the reference, so their agreement is not a tautology.
    assert!(hota(r, Mode::MotionOff, 9) < hota(r, Mode::Lookback, 4));
    assert!(hota(r, Mode::Lookback, 4) < 0.99);
}

#[test]
fn lookback_hota_above_motion_off_from_skip_1() {
    let Some(r) = sweep() else { return };
    for s in 1..10 {
        let (lb, off) = (hota(r, Mode::Lookback, s), hota(r, Mode::MotionOff, s));
        assert!(lb > off, "skip {s}: lookback HOTA {lb} <= motion-off {off}");
    }
}

#[test]
fn lookback_plus_hota_at_least_lookback_from_skip_1() {
    let Some(r) = sweep() else { return };
    for s in 1..10 {
        let (lb, plus) = (hota(r, Mode::Lookback, s), hota(r, Mode::LookbackPlus, s));
        assert!(
            plus >= lb,
            "skip {s}: lookback-plus HOTA {plus} < lookback {lb}"
        );
    }
}
