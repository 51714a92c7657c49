//! Real time (a measurement, so `#[ignore]`d; run with `cargo test --release --test lookback realtime --
//! --ignored --nocapture`): BlurCar2 with the detection file and a simulated detector time of 150 ms,
//! frames paced at 30 fps. `every-frame` reads the next frame only when the last one is answered;
//! `lookback` at skip 4 hands every 5th frame to the detector thread and answers every frame at once.

use crate::common;

use kestrel::lookback::{Clock, FileDetector, Mode, RunConfig, latency_stats, run};

#[test]
#[ignore = "wall-clock measurement (about 40 s); run explicitly, in release"]
fn lookback_latency_is_a_quarter_of_every_frame_at_150_ms() {
    let Some(seq) = common::data("OTB/BlurCar2/img") else {
        return;
    };
    let Some(dets) = common::data("reference/yolox_blurcar2/dets.txt") else {
        return;
    };
    let frames = kestrel::io::frames::list_images(&seq).unwrap();
    let det = FileDetector::from_file(&dets).unwrap();
    let clock = Clock::Real {
        fps: Some(30.0),
        detector_ms: Some(150.0),
    };
    let every = run(
        &frames,
        Box::new(det.clone()),
        &RunConfig::new(Mode::EveryFrame, 4, clock),
    )
    .unwrap();
    let lb = run(
        &frames,
        Box::new(det),
        &RunConfig::new(Mode::Lookback, 4, clock),
    )
    .unwrap();
    let (em, ep, ex) = latency_stats(&every.latency_ms);
    let (lm, lp, lx) = latency_stats(&lb.latency_ms);
    eprintln!(
        "every-frame: mean {em:.3} ms p99 {ep:.3} max {ex:.3} fps {:.2}",
        every.fps
    );
    eprintln!(
        "lookback s4: mean {lm:.3} ms p99 {lp:.3} max {lx:.3} fps {:.2}",
        lb.fps
    );
    assert_eq!(lb.frames.len(), 200);
    assert!(lb.detector_errors.is_empty() && every.detector_errors.is_empty());
    assert!(
        lm <= em / 4.0,
        "lookback mean {lm} ms vs every-frame {em} ms"
    );
    assert!(lp < 2.0 * lm, "lookback p99 {lp} ms vs its mean {lm} ms");
}
