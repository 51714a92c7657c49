//! Detector faults in the real-time pipeline (issue 18, item 3): a simulated detector with a fault
//! injected ([`FaultyDetector`]) on short sequences of small frames, real clock. Nothing here depends on
//! how fast the machine is: every frame read is answered, the faults the pipeline counts equal the ones
//! injected (or the ones a replay of the seeded draws gives), tracks coast and expire, and the detector's
//! status is what the fault says. Latency is measured, never asserted.

use crate::common;

use kestrel::BBox;
use kestrel::lookback::{
    Clock, DetectorStatus, Fault, FaultLog, FaultyDetector, Mode, RunConfig, RunOutput,
    SimulatedDetector, SimulatedParams, fault_draw, run_real_from,
};
use std::path::Path;
use std::process::Command;
use std::sync::Arc;
use std::time::{Duration, Instant};

const W: u32 = 160;
const H: u32 = 120;
const SEED: u64 = 5;

/// Two textured boxes moving in opposite directions, well inside the frame.
fn objects(k: usize) -> Vec<BBox> {
    let x = 20.0 + (k % 60) as f64;
    vec![
        BBox::from_tlwh(x, 20.0, 26.0, 22.0),
        BBox::from_tlwh(110.0 - (k % 60) as f64 * 0.8, 70.0, 24.0, 26.0),
    ]
}

fn frame_image(k: usize) -> image::RgbImage {
    let boxes = objects(k);
    image::RgbImage::from_fn(W, H, |x, y| {
        let (xf, yf) = (x as f64, y as f64);
        for (i, b) in boxes.iter().enumerate() {
            if xf >= b.x1 && xf < b.x2 && yf >= b.y1 && yf < b.y2 {
                let (u, v) = ((xf - b.x1) as u32 / 3, (yf - b.y1) as u32 / 3);
                let h = (u.wrapping_mul(2_654_435_761) ^ v.wrapping_mul(40_503) ^ i as u32) >> 7;
                let g = 60 + (h % 170) as u8;
                return image::Rgb([g, g, g]);
            }
        }
        image::Rgb([25, 25, 25])
    })
}

/// The ground truth as a detector: no noise, misses or false positives, so that no box of its own is
/// dropped or clipped and every one the pipeline drops or clips is the injector's.
fn exact_detector(n: usize) -> SimulatedDetector {
    let params = SimulatedParams {
        noise: 0.0,
        miss_rate: 0.0,
        false_positives: 0.0,
        ..SimulatedParams::default()
    };
    SimulatedDetector::new((0..n).map(objects).collect(), W as f64, H as f64, params).unwrap()
}

const DET_MS: f64 = 10.0;

/// A run of `n` frames paced at 100 fps, the detector padded to 10 ms and offered every third frame.
fn run(mode: Mode, n: usize, fault: Fault) -> (RunOutput, Arc<FaultLog>, f64) {
    let det = FaultyDetector::new(Box::new(exact_detector(n)), fault, SEED)
        .with_nominal_ms(Some(DET_MS))
        .with_frame_size(W as f64, H as f64);
    let log = det.log();
    let clock = Clock::Real {
        fps: Some(100.0),
        detector_ms: Some(DET_MS),
    };
    let cfg = RunConfig::new(mode, 2, clock);
    let frames = (0..n).map(|k| Ok((k, frame_image(k))));
    let t0 = Instant::now();
    let out = run_real_from(frames, Some(n), Box::new(det), &cfg, |_| Ok(())).unwrap();
    let (_, p99, _) = kestrel::lookback::latency_stats(&out.latency_ms);
    eprintln!(
        "{fault} {mode}: {} of {} frames answered, {}, p99 {p99:.3} ms, {} track-frames coasting, \
         status {}, {:.2} s",
        out.frames.len(),
        out.frames_read,
        out.detector.describe(),
        out.coasting(3).0,
        out.detector.status().name(),
        t0.elapsed().as_secs_f64()
    );
    (out, log, t0.elapsed().as_secs_f64())
}

/// Every frame read was answered, in order, and no track holds a number that is not finite.
fn assert_every_frame_answered(out: &RunOutput, n: usize) {
    assert_eq!(out.frames_read, n);
    assert_eq!(out.frames.len(), n);
    assert!(out.frames.iter().enumerate().all(|(k, f)| f.frame == k));
    for f in &out.frames {
        for t in &f.tracks {
            assert!(
                t.bbox.is_valid() && t.score.is_finite(),
                "frame {}: {t:?}",
                f.frame
            );
        }
    }
}

/// The frames whose tracks all matched within the last `gap` frames (the detector is keeping up).
fn matched_frames(out: &RunOutput, gap: u32) -> Vec<usize> {
    out.frames
        .iter()
        .filter(|f| !f.tracks.is_empty() && f.tracks.iter().all(|t| t.time_since_update <= gap))
        .map(|f| f.frame)
        .collect()
}

#[test]
fn errors_are_counted_exactly_and_the_detector_recovers() {
    let n = 90;
    let (out, log, _) = run(Mode::Lookback, n, Fault::Error { probability: 0.5 });
    assert_every_frame_answered(&out, n);
    let h = &out.detector;
    let inj = log.injected();
    // Every inference answered (the last one while the run closed), each error counted once.
    assert_eq!(h.inferences as u64, inj.inferences);
    assert_eq!(h.errors as u64, inj.errors);
    // ... and they are exactly the frames the seeded draw picks among those the detector took.
    let replay = out
        .detector_frames
        .iter()
        .filter(|&&f| fault_draw(SEED, f) < 0.5)
        .count();
    assert_eq!(h.errors, replay);
    assert!(h.errors > 0 && h.errors < h.inferences, "{h:?}");
    assert_eq!((h.panics, h.hangs, h.garbage_answers), (0, 0, 0));
    assert_eq!(h.status(), DetectorStatus::Recovered);
    // It recovers by itself: a frame answered by a fresh detection after the last error.
    let last_error = out
        .detector_frames
        .iter()
        .rev()
        .find(|&&f| fault_draw(SEED, f) < 0.5)
        .copied()
        .unwrap();
    let ok_after = out
        .detector_frames
        .iter()
        .any(|&f| f > last_error && fault_draw(SEED, f) >= 0.5);
    if ok_after {
        assert!(matched_frames(&out, 6).iter().any(|&k| k > last_error));
    }
}

#[test]
fn garbage_boxes_are_dropped_or_clipped_and_counted() {
    let n = 90;
    let (out, log, _) = run(Mode::LookbackPlus, n, Fault::Garbage { probability: 0.5 });
    assert_every_frame_answered(&out, n);
    let h = &out.detector;
    let inj = log.injected();
    assert_eq!(h.inferences as u64, inj.inferences);
    assert!(inj.garbage_answers > 0);
    assert_eq!(h.garbage_answers as u64, inj.garbage_answers);
    assert_eq!(h.boxes_dropped as u64, inj.garbage_boxes);
    assert_eq!(h.boxes_clipped as u64, inj.partly_outside);
    assert_eq!(h.status(), DetectorStatus::Recovered);
    // Every box output lies in the image.
    for f in &out.frames {
        for t in &f.tracks {
            let b = t.bbox;
            assert!(
                b.x1 >= -1e-9 && b.y1 >= -1e-9 && b.x2 <= W as f64 + 30.0,
                "frame {}: {b:?}",
                f.frame
            );
        }
    }
}

#[test]
fn a_panic_is_caught_tracks_coast_then_expire() {
    let n = 90;
    let (out, log, _) = run(Mode::Lookback, n, Fault::Panic { inference: 3 });
    assert_every_frame_answered(&out, n);
    let h = &out.detector;
    assert_eq!((h.panics, log.injected().panics), (1, 1));
    assert_eq!(h.inferences, 3, "two answers and the panic");
    assert_eq!(h.status(), DetectorStatus::Lost);
    let lost = h.lost_at_frame.unwrap();
    assert!(
        out.detector_errors
            .iter()
            .any(|e| e.contains("panicked: injected fault: inference 3")),
        "{:?}",
        out.detector_errors
    );
    // The tracks of the two answers coast on motion, then expire by keep-alive (10 frames after their
    // last match, which was at most a detector stride and its lag after frame `lost`).
    let last_with_tracks = out.frames.iter().rev().find(|f| !f.tracks.is_empty());
    let last = last_with_tracks.map_or(0, |f| f.frame);
    assert!(last > lost, "tracks coasted past the panic at {lost}");
    assert!(out.frames[n - 1].tracks.is_empty());
    assert!(
        out.frames[last]
            .tracks
            .iter()
            .all(|t| t.time_since_update == 10)
    );
    // The thread ended and dropped the detector.
    assert!(log.wait_dropped(Duration::from_secs(5)));
}

#[test]
fn a_hang_does_not_hold_the_frame_loop_or_the_exit() {
    // Every-frame waits for each answer: a hung detector must not make it wait for ever. 300 frames
    // (3 s at 100 fps) outlast the 2 s after which an inference is declared hung.
    let n = 300;
    let (out, log, secs) = run(Mode::EveryFrame, n, Fault::Hang { inference: 3 });
    assert_every_frame_answered(&out, n);
    let h = &out.detector;
    assert_eq!((h.hangs, log.injected().hangs), (1, 1));
    assert_eq!(h.inferences, 2);
    assert_eq!(h.status(), DetectorStatus::Lost);
    assert_eq!(h.lost_at_frame, Some(2));
    // The run waited about the hang limit once, not for ever.
    assert!(secs < 30.0, "{secs} s");
    assert!(out.frames[n - 1].tracks.is_empty());
    // The hung thread was left behind holding the detector; once the inference returns, the thread ends
    // (its answer has nowhere to go) and drops it.
    assert!(!log.detector_dropped());
    log.release_hangs();
    assert!(log.wait_dropped(Duration::from_secs(10)));
}

#[test]
fn a_hang_at_the_end_is_left_behind() {
    // 90 frames end before the hang is declared: closing the run waits for the inference up to the
    // limit, then leaves the thread behind.
    let n = 90;
    let (out, log, secs) = run(Mode::Lookback, n, Fault::Hang { inference: 3 });
    assert_every_frame_answered(&out, n);
    assert_eq!(out.detector.hangs, 1);
    assert_eq!(out.detector.status(), DetectorStatus::Lost);
    assert!(secs < 30.0, "{secs} s");
    log.release_hangs();
    assert!(log.wait_dropped(Duration::from_secs(10)));
}

#[test]
fn a_slow_detector_recovers_by_itself() {
    let n = 120;
    let fault = Fault::Slow {
        factor: 10.0,
        first: 3,
        last: 5,
    };
    let (out, log, _) = run(Mode::Lookback, n, fault);
    assert_every_frame_answered(&out, n);
    let h = &out.detector;
    assert_eq!(log.injected().slowed, 3);
    assert_eq!(h.inferences as u64, log.injected().inferences);
    // A slowed inference takes 10 x 10 ms at least (a sleep never ends early); how many others a busy
    // machine stretches past 4 x the median is not asserted.
    assert!(h.inference_ms_max >= 100.0, "{h:?}");
    assert!(h.slow_inferences >= 3, "{h:?}");
    assert_eq!((h.errors, h.panics, h.hangs), (0, 0, 0));
    assert_eq!(h.status(), DetectorStatus::Recovered);
    // After the slow inferences the detector answers on every stride again and the tracks re-lock.
    let sixth = out.detector_frames[5];
    assert!(out.detector_frames.len() > 8);
    assert!(matched_frames(&out, 6).iter().any(|&k| k > sixth + 10));
}

// ---- `kestrel lookback --clock real --fault KIND` ----

/// Writes the frames and their MOTChallenge ground truth.
fn write_sequence(dir: &Path, n: usize) {
    let img = dir.join("img1");
    std::fs::create_dir_all(&img).unwrap();
    let mut gt = String::new();
    for k in 0..n {
        frame_image(k)
            .save(img.join(format!("{:06}.png", k + 1)))
            .unwrap();
        for (i, b) in objects(k).iter().enumerate() {
            let [x, y, w, h] = b.tlwh();
            gt += &format!("{},{},{x},{y},{w},{h},1,1,1\n", k + 1, i + 1);
        }
    }
    std::fs::write(dir.join("gt.txt"), gt).unwrap();
}

fn cli(dir: &Path, json: &Path, fault: &str, clock: &str) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_kestrel"))
        .args(["lookback", "--quiet", "--frames"])
        .arg(dir.join("img1"))
        .args(["--sim-from-gt", "--gt"])
        .arg(dir.join("gt.txt"))
        .args([
            "--gt-format",
            "mot",
            "--sim-noise",
            "0",
            "--sim-miss",
            "0",
            "--sim-fp",
            "0",
            "--clock",
            clock,
            "--fps",
            "100",
            "--det-ms",
            "10",
            "--modes",
            "lookback",
            "--skips",
            "2",
            "--fault",
            fault,
            "--json",
        ])
        .arg(json)
        .output()
        .expect("running kestrel")
}

fn row(json: &Path) -> serde_json::Value {
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(json).unwrap()).unwrap();
    v["runs"][0].clone()
}

#[test]
fn cli_reports_faults_in_json_and_stderr_with_exit_status() {
    let n = 60;
    let dir = common::temp_dir("lb-faults-cli");
    write_sequence(&dir, n);
    let json = dir.join("out.json");
    // (fault, exit status, detector status, the count of its kind: 1, or one per inference)
    let cases: [(&str, i32, &str, &str, Option<u64>); 4] = [
        ("panic:3", 3, "lost", "panics", Some(1)),
        ("hang:2", 3, "lost", "hangs", Some(1)),
        ("error:1", 0, "recovered", "errors", None),
        ("garbage:1", 0, "recovered", "garbage_answers", None),
    ];
    for (fault, code, status, kind, count) in cases {
        let _ = std::fs::remove_file(&json);
        let out = cli(&dir, &json, fault, "real");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(code), "{fault}: {stderr}");
        let r = row(&json);
        assert_eq!(r["frames_read"], n as u64, "{fault}");
        assert_eq!(r["frames_answered"], n as u64, "{fault}");
        assert_eq!(r["detector_status"], status, "{fault}");
        let d = &r["detector"];
        let expected = count.unwrap_or_else(|| r["inferences"].as_u64().unwrap());
        assert!(expected > 0);
        assert_eq!(d[kind], expected, "{fault}: {r}");
        // The total is the sum of the kinds (a busy machine may add slow inferences to it).
        let total: u64 = [
            "errors",
            "panics",
            "hangs",
            "garbage_answers",
            "slow_inferences",
        ]
        .iter()
        .map(|k| d[*k].as_u64().unwrap())
        .sum();
        assert_eq!(r["detector_faults"], total, "{fault}: {r}");
        assert_eq!(total - d["slow_inferences"].as_u64().unwrap(), expected);
        assert!(
            stderr.contains("detector fault(s)")
                && stderr.contains(&format!("{n} of {n} frames answered")),
            "{fault}: {stderr}"
        );
        if code == 3 {
            assert!(
                stderr.contains(
                    "detector lost in 1 of 1 run(s); every frame was answered (exit status 3)"
                ),
                "{stderr}"
            );
        }
        if fault.starts_with("garbage") {
            assert!(d["boxes_dropped"].as_u64().unwrap() >= expected);
        }
    }
    // The flag's own errors.
    let out = cli(&dir, &json, "panic:3", "virtual");
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--fault needs --clock real"));
    let out = cli(&dir, &json, "slow:10:5", "real");
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("expected slow:F:J-K"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
