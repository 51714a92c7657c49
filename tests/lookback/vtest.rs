//! vtest (people, 10 fps, 100 frames) with YOLOX-Nano's person detections of every frame
//! (`reference/yolox_vtest/`), virtual clock, skips 0-9; no human ground truth: HOTA against the
//! every-frame mode's tracks at skip 0, as the issue specifies. One sweep per test binary.

use crate::common;

use kestrel::lookback::{
    Clock, FileDetector, Mode, NcdThreshold, PreparedFrames, SweepConfig, SweepGroundTruth,
    SweepResult, sweep_prepared,
};
use std::sync::OnceLock;

fn sweep() -> Option<&'static SweepResult> {
    static R: OnceLock<Option<SweepResult>> = OnceLock::new();
    R.get_or_init(|| {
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
            params: Default::default(),
            frame_rate: 10.0,
            gt: SweepGroundTruth::None,
            ncd: NcdThreshold::Calibrated,
        };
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

#[test]
fn every_frame_is_its_own_reference() {
    let Some(r) = sweep() else { return };
    assert!((hota(r, Mode::EveryFrame, 0) - 1.0).abs() < 1e-12);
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
