//! The pipeline under both clocks on small synthetic frame folders: skip semantics, the detector's
//! mailbox, error reporting, the delayed baseline's latencies, and bit-identical virtual-clock JSON.

mod common;

use kestrel::BBox;
use kestrel::lookback::{
    Clock, DetectorSource, Mode, NcdThreshold, PreparedFrames, RunConfig, SimulatedDetector,
    SimulatedParams, SweepConfig, SweepGroundTruth, run, summaries_to_json, sweep_prepared,
};
use kestrel::types::Detection;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

const W: u32 = 160;
const H: u32 = 120;

fn obj(k: usize) -> BBox {
    BBox::from_tlwh(20.0 + 2.0 * k as f64, 40.0, 30.0, 24.0)
}

/// Writes `n` PNG frames: a textured box moving right by 2 px per frame on a flat background.
fn write_frames(name: &str, n: usize) -> Vec<PathBuf> {
    let dir = common::temp_dir(name);
    (0..n)
        .map(|k| {
            let b = obj(k);
            let img = image::RgbImage::from_fn(W, H, |x, y| {
                let (xf, yf) = (x as f64, y as f64);
                if xf >= b.x1 && xf < b.x2 && yf >= b.y1 && yf < b.y2 {
                    let u = (xf - b.x1) as u32 / 3;
                    let v = (yf - b.y1) as u32 / 3;
                    let h = (u.wrapping_mul(2_654_435_761) ^ v.wrapping_mul(40_503)) >> 7;
                    let g = 50 + (h % 180) as u8;
                    image::Rgb([g, g, g])
                } else {
                    image::Rgb([25, 25, 25])
                }
            });
            let p = dir.join(format!("{:06}.png", k + 1));
            img.save(&p).unwrap();
            p
        })
        .collect()
}

/// A detector that records the frames it was given; the score of its one box encodes the frame.
struct Recording {
    log: Arc<Mutex<Vec<usize>>>,
    fail_from: Option<usize>,
}

impl DetectorSource for Recording {
    fn detect(&mut self, k: usize, _img: &image::RgbImage) -> kestrel::Result<Vec<Detection>> {
        self.log.lock().unwrap().push(k);
        if self.fail_from.is_some_and(|f| k >= f) {
            return Err(kestrel::Error::Other(format!(
                "simulated failure on frame {k}"
            )));
        }
        Ok(vec![Detection::new(obj(k), k as f64 / 1000.0)])
    }
    fn needs_image(&self) -> bool {
        false
    }
}

fn recording(fail_from: Option<usize>) -> (Box<dyn DetectorSource>, Arc<Mutex<Vec<usize>>>) {
    let log = Arc::new(Mutex::new(Vec::new()));
    (
        Box::new(Recording {
            log: log.clone(),
            fail_from,
        }),
        log,
    )
}

#[test]
fn virtual_skip_s_answer_for_j_usable_at_j_plus_s_plus_1() {
    let frames = write_frames("lb_virtual_skip", 24);
    for skip in 0..5u32 {
        let (det, log) = recording(None);
        let clock = Clock::Virtual {
            fps: 30.0,
            detector_ms: None,
        };
        let out = run(&frames, det, &RunConfig::new(Mode::MotionOff, skip, clock)).unwrap();
        let n = skip as usize + 1;
        let taken: Vec<usize> = log.lock().unwrap().clone();
        assert_eq!(
            taken,
            (0..24).step_by(n).collect::<Vec<_>>(),
            "skip {skip}: frames taken"
        );
        assert_eq!(out.frames.len(), 24);
        for f in &out.frames {
            let k = f.frame;
            if k < n {
                assert!(
                    f.tracks.is_empty(),
                    "skip {skip} frame {k}: nothing usable yet"
                );
                continue;
            }
            // The newest answer usable at k is for the last detector frame j with j + s + 1 <= k.
            let j = ((k - n) / n) * n;
            assert_eq!(f.tracks.len(), 1);
            assert_eq!(
                f.tracks[0].score,
                j as f64 / 1000.0,
                "skip {skip} frame {k}"
            );
            assert_eq!(f.tracks[0].bbox, obj(j), "motion-off shows the stale box");
            assert_eq!(f.latency_ms, 0.0);
        }
    }
}

#[test]
fn virtual_explicit_detector_time_takes_newest_frame() {
    let frames = write_frames("lb_virtual_dms", 12);
    let (det, log) = recording(None);
    // D = 2.5 frame periods, every frame offered: takes 0, then 2 (the newest waiting at 2.5), then 4.
    let clock = Clock::Virtual {
        fps: 10.0,
        detector_ms: Some(250.0),
    };
    let out = run(&frames, det, &RunConfig::new(Mode::MotionOff, 0, clock)).unwrap();
    let taken = log.lock().unwrap().clone();
    // Offers are answered when started; replaced offers were detected but never delivered.
    assert_eq!(&out.detector_frames[..3], &[0, 2, 4]);
    assert!(taken.starts_with(&[0, 1, 2]));
    assert_eq!(out.frames[3].tracks[0].score, 0.0);
    assert_eq!(out.frames[5].tracks[0].score, 0.002);
}

#[test]
fn every_frame_latency_is_d_and_interp_delayed_waits_for_its_answer() {
    let frames = write_frames("lb_latency_model", 20);
    let clock = Clock::Virtual {
        fps: 10.0,
        detector_ms: None,
    };
    let (det, _) = recording(None);
    let out = run(&frames, det, &RunConfig::new(Mode::EveryFrame, 3, clock)).unwrap();
    assert!(out.latency_ms.iter().all(|&l| (l - 400.0).abs() < 1e-9));
    assert!(
        (out.fps - 2.5).abs() < 1e-9,
        "reads a frame only when the last is answered"
    );
    for f in &out.frames {
        assert_eq!(f.tracks[0].bbox, obj(f.frame), "the frame's own detection");
    }
    let (det, _) = recording(None);
    let out = run(&frames, det, &RunConfig::new(Mode::InterpDelayed, 3, clock)).unwrap();
    assert_eq!(out.frames.len(), 20);
    for f in &out.frames {
        // Frame k waits for the answer of detector frame 4*floor(k/4), usable at 4*floor(k/4) + 4.
        let j = f.frame / 4 * 4;
        let expect = ((j + 4) as f64 - f.frame as f64) * 100.0;
        assert!(
            (f.latency_ms - expect).abs() < 1e-6,
            "frame {}: {} vs {expect}",
            f.frame,
            f.latency_ms
        );
        assert!(f.tracks[0].bbox.iou(&obj(f.frame), Default::default()) > 0.8);
    }
}

#[test]
fn real_clock_detector_takes_every_s_plus_1_th_frame() {
    let frames = write_frames("lb_real_skip", 30);
    for skip in [1u32, 3] {
        let (det, log) = recording(None);
        let clock = Clock::Real {
            fps: Some(100.0),
            detector_ms: None,
        };
        let out = run(&frames, det, &RunConfig::new(Mode::Lookback, skip, clock)).unwrap();
        assert_eq!(out.frames.len(), 30, "every frame answered");
        let taken = log.lock().unwrap().clone();
        let n = skip as usize + 1;
        assert!(taken.iter().all(|k| k % n == 0), "skip {skip}: {taken:?}");
        assert!(taken.windows(2).all(|w| w[0] < w[1]));
        assert!(
            taken.len() >= 30 / n / 2,
            "skip {skip}: the detector kept up: {taken:?}"
        );
        assert!(out.detector_errors.is_empty());
    }
}

#[test]
fn slow_detector_does_not_hold_the_frame_loop() {
    // A detector padded to 300 ms, frames unpaced: the loop answers every frame, the detector sees few.
    let frames = write_frames("lb_real_slow", 20);
    let (det, log) = recording(None);
    let clock = Clock::Real {
        fps: None,
        detector_ms: Some(300.0),
    };
    let out = run(&frames, det, &RunConfig::new(Mode::Lookback, 0, clock)).unwrap();
    assert_eq!(out.frames.len(), 20);
    assert!(log.lock().unwrap().len() < 20);
}

#[test]
fn detector_errors_are_reported_and_tracks_expire() {
    let frames = write_frames("lb_errors", 30);
    for clock in [
        Clock::Virtual {
            fps: 30.0,
            detector_ms: None,
        },
        Clock::Real {
            fps: Some(200.0),
            detector_ms: None,
        },
    ] {
        let (det, _) = recording(Some(5));
        let out = run(&frames, det, &RunConfig::new(Mode::MotionOff, 0, clock)).unwrap();
        assert_eq!(out.frames.len(), 30);
        assert!(!out.detector_errors.is_empty(), "{clock:?}");
        assert!(
            out.detector_errors[0].contains("simulated failure"),
            "{:?}",
            out.detector_errors
        );
        // The last good answer (frame 4) is applied at frame 5 at the latest; 10 frames later it ends.
        assert!(
            out.frames[29].tracks.is_empty(),
            "{clock:?}: expired by keep-alive"
        );
        assert!(
            !out.frames[6].tracks.is_empty(),
            "{clock:?}: kept alive meanwhile"
        );
    }
}

#[test]
fn two_virtual_sweeps_give_bit_identical_json() {
    let frames = write_frames("lb_identical", 30);
    let gt: Vec<Vec<BBox>> = (0..30).map(|k| vec![obj(k)]).collect();
    let mut det =
        SimulatedDetector::new(gt.clone(), W as f64, H as f64, SimulatedParams::default()).unwrap();
    let cfg = SweepConfig {
        modes: vec![
            Mode::Lookback,
            Mode::LookbackPlus,
            Mode::MotionOff,
            Mode::InterpDelayed,
        ],
        skips: vec![0, 2, 4],
        clock: Clock::Virtual {
            fps: 30.0,
            detector_ms: None,
        },
        params: Default::default(),
        frame_rate: 30.0,
        gt: SweepGroundTruth::Otb(gt.iter().map(|v| v[0]).collect()),
        ncd: NcdThreshold::Calibrated,
    };
    let mut json = || {
        let prepared = PreparedFrames::new(&frames, 3, &mut det).unwrap();
        let r = sweep_prepared(&prepared, &cfg, &|| {}).unwrap();
        serde_json::to_string(&summaries_to_json(&r)).unwrap()
    };
    let a = json();
    let b = json();
    assert_eq!(a, b);
    assert!(a.contains("\"mode\":\"lookback-plus\""));
}

#[test]
fn track_rows_writes_one_based_results() {
    let frames = write_frames("lb_track_rows", 12);
    let dir = common::temp_dir("lb_track_rows_det");
    let det = dir.join("det.txt");
    let text: String = (0..12)
        .map(|k| {
            let [x, y, w, h] = obj(k).tlwh();
            format!("{},-1,{x},{y},{w},{h},0.9,-1,-1,-1\n", k + 1)
        })
        .collect();
    std::fs::write(&det, text).unwrap();
    let rows = kestrel::lookback::track_rows(&frames, &det, Mode::Lookback, 1, 30.0).unwrap();
    // The first answer (frame 1) is usable at frame 3 (skip 1): rows for frames 3..=12, one track.
    assert_eq!(rows.first().map(|r| r.frame), Some(3));
    assert_eq!(rows.len(), 10);
    assert!(rows.iter().all(|r| r.id == 1));
    kestrel::io::mot::write_results(&dir.join("out.txt"), &rows).unwrap();
}
