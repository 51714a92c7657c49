//! The pipeline under both clocks on small synthetic frame folders: skip semantics, the detector's
//! mailbox, error reporting, the delayed baseline's latencies, and bit-identical virtual-clock JSON.

use crate::common;

use kestrel::BBox;
use kestrel::lookback::{
    Clock, DetectorSource, FrameFolder, Mode, NcdThreshold, PreparedFrames, RunConfig,
    SimulatedDetector, SimulatedParams, SweepConfig, SweepGroundTruth, run, run_real,
    run_real_from, run_virtual, run_virtual_with, summaries_to_json, sweep_prepared,
};
use kestrel::types::Detection;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

const W: u32 = 160;
const H: u32 = 120;

fn obj(k: usize) -> BBox {
    BBox::from_tlwh(20.0 + 2.0 * k as f64, 40.0, 30.0, 24.0)
}

/// Frame `k`: a textured box moving right by 2 px per frame on a flat background.
fn frame_image(k: usize) -> image::RgbImage {
    let b = obj(k);
    image::RgbImage::from_fn(W, H, |x, y| {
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
    })
}

/// Writes `n` PNG frames of [`frame_image`].
fn write_frames(name: &str, n: usize) -> Vec<PathBuf> {
    let dir = common::temp_dir(name);
    (0..n)
        .map(|k| {
            let p = dir.join(format!("{:06}.png", k + 1));
            frame_image(k).save(&p).unwrap();
            p
        })
        .collect()
}

/// The same frames as an in-memory source, as a decoder would hand them over.
fn image_source(n: usize) -> impl Iterator<Item = kestrel::Result<(usize, image::RgbImage)>> {
    (0..n).map(|k| Ok((k, frame_image(k))))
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

/// The recording detector's scores are frame tags (`j / 1000`), not confidences: with lookback-plus's
/// score thresholds (its two-stage association and birth score) switched off, its tracks are those of
/// every other mode.
fn scores_as_tags(cfg: &mut RunConfig) {
    cfg.params.set("plus.high_score", "0").unwrap();
    cfg.params.set("plus.birth_score", "0").unwrap();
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
    // The detector looks at a frame when it takes it, as the real one does: offers replaced while they
    // wait (1, 3) are never run.
    assert_eq!(&out.detector_frames[..3], &[0, 2, 4]);
    assert!(taken.starts_with(&[0, 2, 4]), "{taken:?}");
    assert_eq!(out.frames[3].tracks[0].score, 0.0);
    assert_eq!(out.frames[5].tracks[0].score, 0.002);
}

#[test]
fn adaptive_key_frames_follow_the_motion() {
    // The box moves 2 px per frame and is 24 px high. With `drift` 0.3 (7.2 px) a frame is offered once
    // the track has moved 4 frames (8 px) since the last offered frame; 3 frames (6 px) are not enough.
    // D is just under one frame: the answer for frame j is applied at j + 1.
    let frames = write_frames("lb_key_frames", 30);
    let clock = Clock::Virtual {
        fps: 10.0,
        detector_ms: Some(99.0),
    };
    for mode in [Mode::Lookback, Mode::LookbackPlus] {
        let mut cfg = RunConfig::new(mode, 0, clock);
        scores_as_tags(&mut cfg);
        cfg.params.set("key_frames.max_skip", "9").unwrap();
        cfg.params.set("key_frames.drift", "0.3").unwrap();
        let (det, _) = recording(None);
        let out = run(&frames, det, &cfg).unwrap();
        // Frame 0 has no track until its answer at frame 1, which starts the track there: the first
        // motion counts from frame 1, so frame 5 is the first offered after 0.
        assert_eq!(
            out.detector_frames,
            [0, 5, 9, 13, 17, 21, 25],
            "{}: offered when the box had moved 8 px",
            mode.name()
        );
        // A threshold the motion never reaches: the longest skip, every 10th frame.
        cfg.params.set("key_frames.drift", "100").unwrap();
        let (det, _) = recording(None);
        let out = run(&frames, det, &cfg).unwrap();
        assert_eq!(out.detector_frames, [0, 10, 20], "{}", mode.name());
    }
}

#[test]
fn a_slow_virtual_detector_streams_like_the_sweep_and_keeps_its_tracks() {
    // D = 500 ms at 30 fps: the answer for frame j is usable at j + 15, far beyond what skip 0 alone
    // would keep. The frame ring a run streams through must still hold every frame the modes that re-read
    // cached frames need, so it gives what the sweep's all-frames-in-memory source gives.
    let n = 40;
    let files = write_frames("lb_slow_virtual", n);
    let clock = Clock::Virtual {
        fps: 30.0,
        detector_ms: Some(500.0),
    };
    for mode in Mode::ALL {
        let mut cfg = RunConfig::new(mode, 0, clock);
        scores_as_tags(&mut cfg);
        let (det, _) = recording(None);
        let streamed = run(&files, det, &cfg).unwrap();
        let (mut det, _) = recording(None);
        let all = PreparedFrames::new(&files, cfg.params.lk.max_level, det.as_mut()).unwrap();
        let mut cached = all.detector();
        let held = run_virtual(&mut &all, cached.as_mut(), &cfg).unwrap();
        assert_eq!(streamed.frames, held.frames, "{}", mode.name());
        if !matches!(mode, Mode::EveryFrame | Mode::InterpDelayed) {
            // The detector takes 0, then 14 (the newest offer waiting when it is free at frame 15);
            // interp-delayed also waits for the answers still out when the frames end.
            assert_eq!(streamed.detector_frames, [0, 14], "{}", mode.name());
        }
        if mode == Mode::LookbackPlus {
            // Caught up through the ring: frame 0's box carried to frame 15, where the object is.
            let first = &streamed.frames[15].tracks;
            assert_eq!(first.len(), 1);
            assert!(
                (first[0].bbox.x1 - obj(15).x1).abs() < 0.05,
                "{:?}",
                first[0].bbox
            );
            // Answers come 15 frames apart, more than the 10 keep-alive frames: the track is kept for
            // two answers (its first answer's age standing in for the pace), so the second one, for
            // frame 14 at frame 30, continues it instead of starting a new id.
            let ids: Vec<u64> = streamed.frames[15..]
                .iter()
                .flat_map(|f| f.tracks.iter().map(|t| t.id))
                .collect();
            assert_eq!(ids.len(), n - 15);
            assert!(ids.iter().all(|&id| id == 1), "{ids:?}");
        }
    }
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

/// One callback record: frame, tracks, capture, emit, latency, whether an image came with it.
type Seen = (usize, Vec<kestrel::types::Track>, f64, f64, f64, bool);

#[test]
fn real_clock_callback_sees_every_frame_in_order_as_it_is_ready() {
    let n = 24;
    for mode in [Mode::Lookback, Mode::InterpDelayed] {
        let (det, _) = recording(None);
        let clock = Clock::Real {
            fps: Some(200.0),
            detector_ms: Some(40.0),
        };
        let cfg = RunConfig::new(mode, 3, clock);
        let mut seen: Vec<Seen> = Vec::new();
        let out = run_real_from(image_source(n), Some(n), det, &cfg, |ev| {
            if let Some(img) = ev.image {
                // The image handed over is the frame's own.
                assert_eq!(img.get_pixel(0, 0), &image::Rgb([25, 25, 25]));
                assert_eq!(img.dimensions(), (W, H));
            }
            seen.push((
                ev.frame,
                ev.tracks.to_vec(),
                ev.capture_ms,
                ev.emit_ms,
                ev.latency_ms,
                ev.image.is_some(),
            ));
            Ok(())
        })
        .unwrap();
        let order: Vec<usize> = seen.iter().map(|s| s.0).collect();
        assert_eq!(order, (0..n).collect::<Vec<_>>(), "{mode}: once per frame");
        assert_eq!(out.frames.len(), n);
        let mut last_emit = 0.0;
        for ((f, tracks, c, e, l, _), fo) in seen.iter().zip(&out.frames) {
            assert!(0.0 <= *c && c <= e, "{mode} frame {f}: {c} {e}");
            assert!(
                (e - c - l).abs() < 1e-9,
                "{mode} frame {f}: {e} - {c} != {l}"
            );
            assert!(*e >= last_emit, "{mode}: emit times never go back");
            last_emit = *e;
            assert_eq!(fo.frame, *f);
            assert_eq!(
                &fo.tracks, tracks,
                "{mode} frame {f}: the callback's tracks"
            );
            assert_eq!(fo.latency_ms, *l);
        }
        // Paced at 5 ms a frame, frame k is read no earlier than 5k ms after the start.
        for (f, _, c, ..) in &seen {
            assert!(
                *c >= 5.0 * *f as f64 - 1e-6,
                "{mode} frame {f}: read at {c} ms"
            );
        }
        let with_image = seen.iter().filter(|s| s.5).count();
        match mode {
            Mode::Lookback => assert_eq!(with_image, n, "output at once, with the frame's image"),
            // Delayed frames come out after later frames were read: no image is kept for them.
            _ => {
                assert!(
                    with_image < n / 2,
                    "{mode}: {with_image} frames out at once"
                );
                for (f, _, _, e, _, img) in &seen {
                    if !img && *f + 1 < n {
                        assert!(
                            *e >= 5.0 * (*f + 1) as f64 - 1e-6,
                            "{mode} frame {f}: out at {e}"
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn images_from_an_iterator_run_like_the_same_frames_from_files() {
    let n = 20;
    let files = write_frames("lb_iter_vs_folder", n);
    // Every-frame: the loop waits for each answer, so schedule and tracks are the same on any machine.
    let clock = Clock::Real {
        fps: None,
        detector_ms: None,
    };
    let cfg = RunConfig::new(Mode::EveryFrame, 0, clock);
    let (det, log_files) = recording(None);
    let from_files = run_real(&files, det, &cfg).unwrap();
    let (det, log_iter) = recording(None);
    let from_iter = run_real_from(image_source(n), None, det, &cfg, |_| Ok(())).unwrap();
    let all: Vec<usize> = (0..n).collect();
    assert_eq!(*log_files.lock().unwrap(), all);
    assert_eq!(*log_iter.lock().unwrap(), all);
    assert_eq!(from_iter.detector_frames, from_files.detector_frames);
    let tracks = |o: &kestrel::lookback::RunOutput| -> Vec<Vec<kestrel::types::Track>> {
        o.frames.iter().map(|f| f.tracks.clone()).collect()
    };
    assert_eq!(tracks(&from_iter), tracks(&from_files));
    assert_eq!(from_iter.frames[7].tracks[0].bbox, obj(7));
    // Look-back at skip 3, paced at 50 fps, an instant detector: free at every offer, so it takes
    // frames 0, 4, 8, ... from either source.
    let clock = Clock::Real {
        fps: Some(50.0),
        detector_ms: None,
    };
    let cfg = RunConfig::new(Mode::Lookback, 3, clock);
    let (det, log_files) = recording(None);
    let from_files = run_real(&files, det, &cfg).unwrap();
    let (det, log_iter) = recording(None);
    let from_iter = run_real_from(image_source(n), Some(n), det, &cfg, |_| Ok(())).unwrap();
    let every_4th: Vec<usize> = (0..n).step_by(4).collect();
    assert_eq!(*log_files.lock().unwrap(), every_4th);
    assert_eq!(*log_iter.lock().unwrap(), every_4th);
    assert_eq!(from_files.frames.len(), n);
    assert_eq!(from_iter.frames.len(), n);
}

#[test]
fn source_and_callback_errors_end_the_run() {
    let cfg = RunConfig::new(
        Mode::Lookback,
        0,
        Clock::Real {
            fps: None,
            detector_ms: None,
        },
    );
    // A decode error from the source is the run's error.
    let frames = image_source(5).chain(std::iter::once(Err(kestrel::Error::Other(
        "clip.mp4: ffmpeg stopped in the middle of frame 6".into(),
    ))));
    let (det, _) = recording(None);
    let e = run_real_from(frames, None, det, &cfg, |_| Ok(()))
        .unwrap_err()
        .to_string();
    assert!(e.contains("clip.mp4: ffmpeg stopped"), "{e}");
    // Indices must follow each other.
    let frames = image_source(3).chain(std::iter::once(Ok((5, frame_image(5)))));
    let (det, _) = recording(None);
    let e = run_real_from(frames, None, det, &cfg, |_| Ok(()))
        .unwrap_err()
        .to_string();
    assert!(e.contains("frame index 5 where 3 was next"), "{e}");
    // An output that fails stops the loop at that frame.
    let (det, _) = recording(None);
    let mut calls = 0;
    let e = run_real_from(image_source(10), Some(10), det, &cfg, |ev| {
        calls += 1;
        if ev.frame == 2 {
            return Err(kestrel::Error::Other("<stdout>: broken pipe".into()));
        }
        Ok(())
    })
    .unwrap_err()
    .to_string();
    assert!(e.contains("broken pipe"), "{e}");
    assert_eq!(calls, 3);
}

#[test]
fn virtual_clock_callback_sees_the_run_output_frame_by_frame_with_images() {
    let n = 20;
    let files = write_frames("lb_virtual_callback", n);
    let clock = Clock::Virtual {
        fps: 30.0,
        detector_ms: None,
    };
    for mode in Mode::ALL {
        let cfg = RunConfig::new(mode, 3, clock);
        let (mut det, _) = recording(None);
        let mut src = FrameFolder::for_config(files.clone(), &cfg, true);
        let mut seen = Vec::new();
        let out = run_virtual_with(&mut src, det.as_mut(), &cfg, &mut |ev| {
            // The frame just read is held, so every mode but the delayed one draws on its own frame.
            if mode == Mode::InterpDelayed {
                assert!(
                    ev.frame == n - 1 || ev.image.is_none(),
                    "frame {}",
                    ev.frame
                );
            } else {
                assert_eq!(ev.image.map(|im| im.dimensions()), Some((W, H)));
            }
            seen.push(ev.to_output());
            Ok(())
        })
        .unwrap();
        // The callback saw exactly the run's output, in frame order, with the virtual clock's times:
        // frame k read at k / fps (every-frame: once the previous frame is answered), and output at
        // once, or (every-frame, interp-delayed) when the answer it waits for arrives.
        assert_eq!(seen, out.frames, "{mode:?}");
        for f in &out.frames {
            let read = f.frame as f64 * 1000.0 / 30.0;
            if mode == Mode::EveryFrame {
                assert!(f.capture_ms >= read - 1e-9, "{mode:?} {f:?}");
            } else {
                assert!((f.capture_ms - read).abs() < 1e-9, "{mode:?} {f:?}");
            }
            assert!((f.emit_ms - f.capture_ms - f.latency_ms).abs() < 1e-9);
        }
        // Same figures as the plain run over the files.
        let (det, _) = recording(None);
        assert_eq!(run(&files, det, &cfg).unwrap().frames, out.frames);
    }
    // An error from the callback ends the run with it.
    let cfg = RunConfig::new(Mode::Lookback, 1, clock);
    let (mut det, _) = recording(None);
    let mut src = FrameFolder::for_config(files, &cfg, false);
    let e = run_virtual_with(&mut src, det.as_mut(), &cfg, &mut |ev| {
        if ev.frame == 4 {
            return Err(kestrel::Error::Other("<stdout>: broken pipe".into()));
        }
        Ok(())
    })
    .unwrap_err();
    assert!(e.to_string().contains("broken pipe"), "{e}");
}
