//! Real time: the frame loop and a detector thread ([`super::worker`]), each frame's output ready as soon
//! as the engine's step for it is done; latencies are measured from frame read to output.
//!
//! The frame loop never waits for the detector (except in `every-frame`, which is the point of that
//! baseline): the detector's mailbox holds one frame (a newer offer replaces an older one) and its answers
//! come back through a bounded channel polled every frame. Each frame is decoded once and its pyramid built
//! once; the detector thread gets the same decoded image behind an `Arc`.

use super::clock::{Clock, KeyFrames};
use super::detectors::DetectorSource;
use super::engine::Engine;
use super::frames::FrameFolder;
use super::mode::Mode;
use super::output::{FrameEvent, FrameOutput, RunOutput};
use super::params::RunConfig;
use super::worker::{Answer, DetectorWorker};
use crate::error::{Error, Result};
use crate::io::frames::load_rgb;
use crate::types::Track;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::mpsc::{RecvTimeoutError, TryRecvError};
use std::time::{Duration, Instant};

/// Real time over a folder of frames: [`run_real_from`] on the files, decoded one by one in the frame loop
/// (a frame is read once its file is decoded), without a per-frame callback.
pub fn run_real(
    frames: &[PathBuf],
    detector: Box<dyn DetectorSource>,
    cfg: &RunConfig,
) -> Result<RunOutput> {
    let files = frames
        .iter()
        .enumerate()
        .map(|(k, p)| load_rgb(p).map(|img| (k, img)));
    run_real_from(files, Some(frames.len()), detector, cfg, |_| Ok(()))
}

/// Timing of the frames between their read and their output.
struct Emitter {
    start: Instant,
    /// Read instant of every frame read so far, by index.
    read_at: Vec<Instant>,
    /// Output instant (seconds since `start`) of every frame output so far, in output order.
    out_times: Vec<f64>,
}

impl Emitter {
    /// Reports every frame in `emitted` as ready now: to `on_frame`, then into `out`. `current` is the frame
    /// just read, whose image the callback may see.
    fn emit(
        &mut self,
        emitted: &mut Vec<(usize, Vec<Track>)>,
        current: Option<(usize, &image::RgbImage)>,
        out: &mut RunOutput,
        on_frame: &mut dyn FnMut(&FrameEvent<'_>) -> Result<()>,
    ) -> Result<()> {
        if emitted.is_empty() {
            return Ok(());
        }
        let now = Instant::now();
        let emit_s = now.duration_since(self.start).as_secs_f64();
        for (f, tracks) in emitted.drain(..) {
            let capture_ms = self
                .read_at
                .get(f)
                .map_or(emit_s, |r| r.duration_since(self.start).as_secs_f64())
                * 1000.0;
            let emit_ms = emit_s * 1000.0;
            // Both times come from the same clock readings, so latency is exactly their difference.
            let fo = FrameOutput {
                frame: f,
                tracks,
                capture_ms,
                emit_ms,
                latency_ms: (emit_ms - capture_ms).max(0.0),
            };
            on_frame(&fo.event(current.filter(|(c, _)| *c == f).map(|(_, im)| im)))?;
            out.frames.push(fo);
            self.out_times.push(emit_s);
        }
        Ok(())
    }
}

/// Real time from any frame source: a detector thread and the frame loop, each frame's output handed to
/// `on_frame` as soon as it is ready (and all of them returned in the [`RunOutput`]).
///
/// `frames` yields `(index, image)` with consecutive 0-based indices (a
/// [`FrameSource`](crate::detect::source::FrameSource) over a video or a folder, or anything else); an
/// item that is an error, or an index out of order, ends the run with that error. `len_hint` (the number
/// of frames, when known) only sizes buffers.
///
/// The frame loop asks the source for frame `k` at once, or, when the clock is `Clock::Real { fps: Some(f) }`,
/// not before `k / f` seconds after the start (pacing, like a live camera). A frame is *read* (its
/// `capture_ms`) the moment the loop takes it, decoded, from the source, so decoding is outside the
/// latency whether a background thread did it (`FrameSource::video`) or the source's `next` (the files of
/// [`run_real`]), as it is outside for a camera. Its output is *ready* (`emit_ms`) right after the engine's step for the
/// frame (for `interp-delayed`, once the detector answer it waits for is in); latency is the difference.
/// `on_frame` runs in the frame loop after the output is ready: whatever it does (writing, drawing) is
/// outside that frame's latency but delays the reading of the next frame, and an error from it stops the
/// run and is returned.
///
/// The frame loop never waits for the detector (except in `every-frame`, which reads the next frame only
/// once the current one is answered): the detector thread takes the newest frame offered (every
/// `skip + 1`-th) when it is free; its answers come back through a bounded channel polled every frame.
/// Images are held only for the frame in hand and the one waiting in the detector's mailbox.
///
/// ```
/// use kestrel::lookback::{Clock, DetectorSource, Mode, RunConfig, run_real_from};
/// use kestrel::types::Detection;
/// struct Nothing;
/// impl DetectorSource for Nothing {
///     fn detect(&mut self, _k: usize, _img: &image::RgbImage) -> kestrel::Result<Vec<Detection>> {
///         Ok(Vec::new())
///     }
/// }
/// let frames = (0..5).map(|k| Ok((k, image::RgbImage::new(64, 48))));
/// let cfg = RunConfig::new(Mode::Lookback, 1, Clock::Real { fps: None, detector_ms: None });
/// let mut seen = Vec::new();
/// let out = run_real_from(frames, Some(5), Box::new(Nothing), &cfg, |ev| {
///     assert!(ev.capture_ms <= ev.emit_ms && ev.image.is_some());
///     seen.push(ev.frame);
///     Ok(())
/// })?;
/// assert_eq!(seen, vec![0, 1, 2, 3, 4]);
/// assert_eq!(out.frames.len(), 5);
/// # Ok::<(), kestrel::Error>(())
/// ```
pub fn run_real_from<I, F>(
    frames: I,
    len_hint: Option<usize>,
    detector: Box<dyn DetectorSource>,
    cfg: &RunConfig,
    mut on_frame: F,
) -> Result<RunOutput>
where
    I: IntoIterator<Item = Result<(usize, image::RgbImage)>>,
    F: FnMut(&FrameEvent<'_>) -> Result<()>,
{
    cfg.validate()?;
    let (pace, pad_ms) = match cfg.clock {
        Clock::Real { fps, detector_ms } => (fps, detector_ms),
        Clock::Virtual { .. } => return Err(Error::config("run_real needs Clock::Real")),
    };
    let needs_image = detector.needs_image();
    // The modes that re-read cached frames keep 16 at least: in real time an answer can lag by more
    // frames than the skip says (a detector slower than the frames it is offered). The others keep only
    // the two they read, which also spares the first frames the page faults of new pyramids.
    let need = cfg.mode.history_frames(cfg.longest_skip());
    let history = if need > 2 { need.max(16) } else { need };
    let mut src = FrameFolder::new(Vec::new(), cfg.params.lk.max_level, history, false);
    let mut engine = Engine::new(cfg.mode, cfg.params.clone(), cfg.frame_rate);
    let worker = DetectorWorker::spawn(detector, pad_ms)?;

    let cap = len_hint.unwrap_or(0);
    let mut keys = KeyFrames::new(cfg.skip, &cfg.params.key_frames);
    let mut out = RunOutput::default();
    out.frames.reserve(cap);
    let mut emitted = Vec::new();
    let mut worker_gone = false;
    let handle = |a: Answer, engine: &mut Engine, src: &FrameFolder, out: &mut RunOutput| {
        let (j, res) = a;
        out.detector_frames.push(j);
        match res {
            Ok(dets) => engine.apply_detections(j, &dets, src),
            Err(e) => out.detector_errors.push(format!("frame {j}: {e}")),
        }
    };
    let mut frames = frames.into_iter();
    let start = Instant::now();
    let mut em = Emitter {
        start,
        read_at: Vec::with_capacity(cap),
        out_times: Vec::with_capacity(cap),
    };
    let mut result = Ok(());
    let mut k = 0usize;
    loop {
        if let Some(fps) = pace {
            let target = start + Duration::from_secs_f64(k as f64 / fps);
            let now = Instant::now();
            if target > now {
                std::thread::sleep(target - now);
            }
        }
        let Some(item) = frames.next() else { break };
        let read = Instant::now();
        let rgb = match item {
            Ok((index, rgb)) if index == k => rgb,
            Ok((index, _)) => {
                result = Err(Error::Other(format!(
                    "the frame source gave frame index {index} where {k} was next \
                     (expected consecutive 0-based indices)"
                )));
                break;
            }
            Err(e) => {
                result = Err(e);
                break;
            }
        };
        em.read_at.push(read);
        src.ingest(k, &rgb);
        // Shared with the detector thread when it is offered, and with the callback.
        let rgb = Arc::new(rgb);
        engine.begin_frame(k, &src);
        let offer = cfg.mode == Mode::EveryFrame || keys.offer(k, |j| engine.drift_since(j));
        if offer && !worker_gone {
            let image = needs_image.then(|| rgb.clone());
            if let Some(old) = worker.offer(k, image) {
                engine.offer_withdrawn(old);
            }
            engine.detector_frame(k);
        }
        if cfg.mode == Mode::EveryFrame && !worker_gone {
            // The detect-every-frame pipeline waits for this frame's answer.
            loop {
                match worker.recv() {
                    Ok(a) => {
                        let j = a.0;
                        handle(a, &mut engine, &src, &mut out);
                        if j >= k {
                            break;
                        }
                    }
                    Err(_) => {
                        worker_gone = true;
                        out.detector_errors.push("detector thread stopped".into());
                        break;
                    }
                }
            }
        } else {
            loop {
                match worker.try_recv() {
                    Ok(a) => handle(a, &mut engine, &src, &mut out),
                    Err(TryRecvError::Empty) => break,
                    Err(TryRecvError::Disconnected) => {
                        if !worker_gone {
                            worker_gone = true;
                            out.detector_errors.push("detector thread stopped".into());
                        }
                        break;
                    }
                }
            }
        }
        engine.end_frame(k, &src, &mut emitted);
        if let Err(e) = em.emit(&mut emitted, Some((k, &*rgb)), &mut out, &mut on_frame) {
            result = Err(e);
            break;
        }
        k += 1;
    }
    // The source ends here (a video decoder thread stops) before waiting for the last answers.
    drop(frames);
    // Frames still waiting for an answer (interp-delayed) get the detector's last answers.
    let last = k.checked_sub(1);
    while engine.waiting() && !worker_gone && result.is_ok() {
        match worker.recv_timeout(Duration::from_secs(30)) {
            Ok(a) => {
                handle(a, &mut engine, &src, &mut out);
                if let Some(l) = last {
                    engine.end_frame(l, &src, &mut emitted);
                }
                if let Err(e) = em.emit(&mut emitted, None, &mut out, &mut on_frame) {
                    result = Err(e);
                }
            }
            Err(RecvTimeoutError::Timeout) | Err(RecvTimeoutError::Disconnected) => break,
        }
    }
    if !worker.close() {
        out.detector_errors.push("detector thread panicked".into());
    }
    result?;
    engine.finish(&src, &mut emitted);
    em.emit(&mut emitted, None, &mut out, &mut on_frame)?;
    out.finish(&em.out_times, pace.unwrap_or(cfg.frame_rate));
    out.wall_seconds = start.elapsed().as_secs_f64();
    out.fps = if out.wall_seconds > 0.0 {
        out.frames.len() as f64 / out.wall_seconds
    } else {
        0.0
    };
    Ok(out)
}
