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
    let needs_image = detector.needs_image();
    let mut call_image =
        |k: usize, img: Option<&image::RgbImage>, out: &mut RunOutput| -> Option<Vec<Detection>> {
            match detector.detect(k, img.unwrap_or(&empty)) {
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
            if let Some(dets) = call_image(k, frames.image(k), &mut out) {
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
        let mut jobs: Vec<(usize, Job)> = Vec::new();
        let (mut fin, mut started) = (Vec::new(), Vec::new());
        for k in 0..n {
            let t = sched.read_time(k);
            read_time[k] = t;
            frames.load(k)?;
            engine.begin_frame(k, frames);
            // Decided on the motion alone, before any answer lands, as in the real-time loop.
            let offer = keys.offer(k, |j| engine.drift_since(j));
            fin.clear();
            started.clear();
            sim.poll(t, &mut fin, &mut started);
            run_started(&mut jobs, &started, &mut call_image, &mut out);
            for &(j, _) in &fin {
                deliver(&mut engine, &mut jobs, j, frames, &mut out);
            }
            if offer {
                let free = !sim.busy();
                if let Some(old) = sim.offer(k, t) {
                    engine.offer_withdrawn(old);
                    jobs.retain(|(f, _)| *f != old);
                }
                // The detector looks at a frame when it takes it, as the real one does: at once when it is
                // free, else when the job before finishes (the frame's image is kept till then). Offers
                // replaced while they wait are never run, so a slow detector costs one inference per
                // answer, not one per offer.
                let job = if free {
                    Job::Done(call_image(k, frames.image(k), &mut out))
                } else {
                    Job::Waiting(frames.image(k).filter(|_| needs_image).cloned())
                };
                jobs.push((k, job));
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
            started.clear();
            sim.drain(&mut fin, &mut started);
            run_started(&mut jobs, &started, &mut call_image, &mut out);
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

/// A frame the virtual detector was offered: waiting for the detector (with the frame's image when the
/// detector reads pixels), or run (its answer; `None` when the detector failed on it).
enum Job {
    Waiting(Option<image::RgbImage>),
    Done(Option<Vec<Detection>>),
}

/// Runs the detector on the waiting frames it has just taken (`started`).
fn run_started(
    jobs: &mut [(usize, Job)],
    started: &[usize],
    call: &mut impl FnMut(usize, Option<&image::RgbImage>, &mut RunOutput) -> Option<Vec<Detection>>,
    out: &mut RunOutput,
) {
    for &p in started {
        if let Some((_, job)) = jobs.iter_mut().find(|(f, _)| *f == p)
            && let Job::Waiting(img) = job
        {
            let res = call(p, img.as_ref(), out);
            *job = Job::Done(res);
        }
    }
}

/// Hands the answer for frame `j` (if the detector produced one) to the engine.
fn deliver(
    engine: &mut Engine,
    jobs: &mut Vec<(usize, Job)>,
    j: usize,
    hist: &dyn PyramidHistory,
    out: &mut RunOutput,
) {
    jobs.retain(|(f, _)| *f >= j);
    if let Some(pos) = jobs.iter().position(|(f, _)| *f == j) {
        let (_, job) = jobs.remove(pos);
        out.detector_frames.push(j);
        if let Job::Done(Some(dets)) = job {
            engine.apply_detections(j, &dets, hist);
        }
    }
}
