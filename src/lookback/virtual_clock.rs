//! The virtual clock's run: deterministic and single-threaded, the same inputs give the same outputs bit
//! for bit. Frame `k` is read at `k / fps`; the detector ([`DetectorSim`]) takes the newest frame offered
//! to it when it is free and its answer for frame `j`, started at `s`, is usable from the first frame read
//! at or after `s + D` ([`VirtualSchedule`]). Latencies are the modelled waits.

use super::clock::{Clock, DetectorSim, KeyFrames, VirtualSchedule};
use super::detectors::DetectorSource;
use super::engine::Engine;
use super::frames::{FrameProvider, PyramidHistory};
use super::mode::Mode;
use super::output::{FrameEvent, FrameOutput, RunOutput};
use super::params::RunConfig;
use crate::error::{Error, Result};
use crate::types::{Detection, Track};

fn detector_seconds_virtual(cfg: &RunConfig, fps: f64) -> f64 {
    match cfg.clock {
        Clock::Virtual {
            detector_ms: Some(ms),
            ..
        } => ms / 1000.0,
        _ => (cfg.skip as f64 + 1.0) / fps,
    }
}

/// The virtual clock: deterministic, single-threaded; the same inputs give the same outputs bit for bit.
pub fn run_virtual(
    frames: &mut dyn FrameProvider,
    detector: &mut dyn DetectorSource,
    cfg: &RunConfig,
) -> Result<RunOutput> {
    run_virtual_with(frames, detector, cfg, &mut |_| Ok(()))
}

/// [`run_virtual`], handing each frame's output to `on_frame` as soon as the virtual clock emits it (in
/// emit order, which is frame order for every mode), with the frame's image when `frames` still holds it
/// (a [`FrameFolder`](super::FrameFolder) made with `keep_image` holds the frame just read, which is the
/// frame being output in every mode but `interp-delayed`). An error from `on_frame` ends the run with that
/// error.
pub fn run_virtual_with(
    frames: &mut dyn FrameProvider,
    detector: &mut dyn DetectorSource,
    cfg: &RunConfig,
    on_frame: &mut dyn FnMut(&FrameEvent<'_>) -> Result<()>,
) -> Result<RunOutput> {
    cfg.validate()?;
    let fps = match cfg.clock {
        Clock::Virtual { fps, .. } => fps,
        Clock::Real { .. } => return Err(Error::config("run_virtual needs Clock::Virtual")),
    };
    let sched = VirtualSchedule::new(fps, detector_seconds_virtual(cfg, fps));
    let d = sched.detector_seconds();
    let n = frames.len();
    let mut engine = Engine::new(cfg.mode, cfg.params.clone(), cfg.frame_rate);
    let mut out = RunOutput::default();
    let mut emitted = Vec::new();
    let mut read_time = vec![0.0f64; n];
    let mut out_times: Vec<f64> = Vec::with_capacity(n);
    let empty = image::RgbImage::new(0, 0);
    let mut call =
        |frames: &dyn FrameProvider, k: usize, out: &mut RunOutput| -> Option<Vec<Detection>> {
            let img = frames.image(k).unwrap_or(&empty);
            match detector.detect(k, img) {
                Ok(v) => Some(v),
                Err(e) => {
                    out.detector.errors += 1;
                    out.detector_errors.push(format!("frame {k}: {e}"));
                    None
                }
            }
        };
    let mut push = |emitted: &mut Vec<(usize, Vec<Track>)>,
                    at: f64,
                    frames: &dyn FrameProvider,
                    read_time: &[f64],
                    out: &mut RunOutput,
                    out_times: &mut Vec<f64>|
     -> Result<()> {
        for (f, tracks) in emitted.drain(..) {
            let capture_ms = read_time[f] * 1000.0;
            let emit_ms = at * 1000.0;
            let fo = FrameOutput {
                frame: f,
                tracks,
                capture_ms,
                emit_ms,
                latency_ms: ((at - read_time[f]) * 1000.0).max(0.0),
            };
            on_frame(&fo.event(frames.image(f)))?;
            out.frames.push(fo);
            out_times.push(at);
        }
        Ok(())
    };

    if cfg.mode == Mode::EveryFrame {
        // Reads the next frame only when the last one is answered.
        let mut free_at = 0.0f64;
        for k in 0..n {
            let t = sched.read_time(k).max(free_at);
            read_time[k] = t;
            frames.load(k)?;
            engine.begin_frame(k, frames);
            engine.detector_frame(k);
            if let Some(dets) = call(frames, k, &mut out) {
                engine.apply_detections(k, &dets, frames);
            }
            out.detector_frames.push(k);
            free_at = t + d;
            engine.end_frame(k, frames, &mut emitted);
            push(
                &mut emitted,
                free_at,
                frames,
                &read_time,
                &mut out,
                &mut out_times,
            )?;
        }
    } else {
        let mut keys = KeyFrames::new(cfg.skip, &cfg.params.key_frames);
        let mut sim = DetectorSim::new(d);
        let mut jobs: Vec<(usize, Option<Vec<Detection>>)> = Vec::new();
        let (mut fin, mut started) = (Vec::new(), Vec::new());
        for k in 0..n {
            let t = sched.read_time(k);
            read_time[k] = t;
            frames.load(k)?;
            engine.begin_frame(k, frames);
            // Decided on the motion alone, before any answer lands, as in the real-time loop.
            let offer = keys.offer(k, |j| engine.drift_since(j));
            fin.clear();
            sim.poll(t, &mut fin, &mut started);
            for &(j, _) in &fin {
                deliver(&mut engine, &mut jobs, j, frames, &mut out);
            }
            if offer {
                let res = call(frames, k, &mut out);
                if let Some(old) = sim.offer(k, t) {
                    engine.offer_withdrawn(old);
                }
                jobs.push((k, res));
                engine.detector_frame(k);
            }
            engine.end_frame(k, frames, &mut emitted);
            push(
                &mut emitted,
                t,
                frames,
                &read_time,
                &mut out,
                &mut out_times,
            )?;
        }
        // Frames still waiting for an answer (interp-delayed) get it when the detector finishes.
        while engine.waiting() && sim.busy() {
            fin.clear();
            sim.drain(&mut fin, &mut started);
            for &(j, done) in &fin {
                deliver(&mut engine, &mut jobs, j, frames, &mut out);
                if let Some(last) = n.checked_sub(1) {
                    engine.end_frame(last, frames, &mut emitted);
                }
                push(
                    &mut emitted,
                    done,
                    frames,
                    &read_time,
                    &mut out,
                    &mut out_times,
                )?;
            }
        }
        let end = out_times.last().copied().unwrap_or(0.0);
        engine.finish(frames, &mut emitted);
        push(
            &mut emitted,
            end,
            frames,
            &read_time,
            &mut out,
            &mut out_times,
        )?;
    }
    out.frames_read = n;
    out.detector.inferences = out.detector_frames.len();
    out.finish(&out_times, fps);
    Ok(out)
}

/// Hands the answer for frame `j` (if the detector produced one) to the engine; offers the detector never
/// took (replaced by newer ones) are dropped.
fn deliver(
    engine: &mut Engine,
    jobs: &mut Vec<(usize, Option<Vec<Detection>>)>,
    j: usize,
    hist: &dyn PyramidHistory,
    out: &mut RunOutput,
) {
    jobs.retain(|(f, _)| *f >= j);
    if let Some(pos) = jobs.iter().position(|(f, _)| *f == j) {
        let (_, res) = jobs.remove(pos);
        out.detector_frames.push(j);
        if let Some(dets) = res {
            engine.apply_detections(j, &dets, hist);
        }
    }
}
