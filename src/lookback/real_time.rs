//! Real time: the frame loop and a detector thread ([`super::worker`]), each frame's output ready as soon
//! as the engine's step for it is done; latencies are measured from frame read to output.
//!
//! The frame loop never waits for the detector (except in `every-frame`, which is the point of that
//! baseline): the detector's mailbox holds one frame (a newer offer replaces an older one) and its answers
//! come back through a bounded channel polled every frame. Each frame is decoded once and its pyramid built
//! once; the detector thread gets the same decoded image behind an `Arc`. A detector that fails, panics,
//! hangs or answers garbage does not stop the loop: see [`run_real_from`].

use super::clock::{Clock, KeyFrames};
use super::detectors::DetectorSource;
use super::engine::Engine;
use super::faults::DetectorHealth;
use super::frames::FrameFolder;
use super::mode::Mode;
use super::output::{FrameEvent, FrameOutput, RunOutput};
use super::params::RunConfig;
use super::worker::{Answer, Closed, DetectorWorker, Outcome};
use crate::error::{Error, Result};
use crate::io::frames::load_rgb;
use crate::types::{Detection, Track};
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
/// Whatever the detector does, every frame read is answered (from motion alone while no answer comes),
/// and [`RunOutput::detector`] says what happened ([`DetectorHealth`]):
/// - an error is counted and the run goes on; the detector is offered the next frames as before;
/// - an answer's boxes with NaN or infinite numbers, sizes of zero or less or outside the frame are
///   dropped and counted, boxes partly outside are clipped
///   ([`sanitize_detections`](crate::lookback::sanitize_detections), in the detector
///   thread);
/// - a panic is caught in the detector thread (the detector is then lost: the thread ends and drops it);
/// - an inference running longer than `max(2 s, 20 x the median inference)` (before the first answer,
///   `max(10 s, 20 x detector_ms)`) is declared hung: `every-frame` stops waiting for answers, the
///   tracks coast and expire by keep-alive. Should it answer later, it is back. At the end of the run a
///   hung detector's thread is not waited for but left behind, detached: it holds the detector and its
///   frame until the inference returns, if ever, then ends (its answer goes nowhere) and drops them; a
///   process that exits first ends it with the rest.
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
    let mut watch = Watch::new(pad_ms);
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
        out.frames_read = k + 1;
        src.ingest(k, &rgb);
        // Shared with the detector thread when it is offered, and with the callback.
        let rgb = Arc::new(rgb);
        engine.begin_frame(k, &src);
        let offer = cfg.mode == Mode::EveryFrame || keys.offer(k, |j| engine.drift_since(j));
        // A hung detector is still offered frames: should it come back, it takes the newest.
        if offer && !watch.gone {
            let image = needs_image.then(|| rgb.clone());
            if let Some(old) = worker.offer(k, rgb.dimensions(), image) {
                engine.offer_withdrawn(old);
            }
            engine.detector_frame(k);
        }
        if cfg.mode == Mode::EveryFrame && !watch.gone && watch.hung.is_none() {
            // The detect-every-frame pipeline waits for this frame's answer (not for a hung detector).
            watch.wait_for(&worker, Some(k), &mut engine, &src, &mut out);
        } else {
            watch.poll(&worker, &mut engine, &src, &mut out);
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
    while engine.waiting() && !watch.gone && watch.hung.is_none() && result.is_ok() {
        if !watch.wait_for(&worker, None, &mut engine, &src, &mut out) {
            break;
        }
        if let Some(l) = last {
            engine.end_frame(l, &src, &mut emitted);
        }
        if let Err(e) = em.emit(&mut emitted, None, &mut out, &mut on_frame) {
            result = Err(e);
        }
    }
    watch.close(worker, &mut out);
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

/// An inference is declared hung once it has run this long, at the least.
const HANG_FLOOR: Duration = Duration::from_secs(2);
/// ... or this many times the run's median inference.
const HANG_FACTOR: f64 = 20.0;
/// Before any inference has finished (a first inference may load or compile a model), the floor is this.
const FIRST_HANG_FLOOR: Duration = Duration::from_secs(10);

/// What the frame loop knows of its detector thread: gone (panicked or died), hung, the time of every
/// finished inference, and the counts of [`DetectorHealth`].
struct Watch {
    pad: Duration,
    /// The thread ended: it panicked, or died.
    gone: bool,
    /// The frame of the inference declared hung, while it is.
    hung: Option<usize>,
    inference_ms: Vec<f64>,
    health: DetectorHealth,
}

impl Watch {
    fn new(pad_ms: Option<f64>) -> Self {
        Watch {
            pad: Duration::from_secs_f64(pad_ms.unwrap_or(0.0).max(0.0) / 1000.0),
            gone: false,
            hung: None,
            inference_ms: Vec::new(),
            health: DetectorHealth::default(),
        }
    }

    /// How long an inference may run before it is declared hung: `max(2 s, 20 x the median inference)`,
    /// or before any has finished, `max(10 s, 20 x the padding)`.
    fn limit(&self) -> Duration {
        if self.inference_ms.is_empty() {
            return FIRST_HANG_FLOOR.max(self.pad.mul_f64(HANG_FACTOR));
        }
        let mut s = self.inference_ms.clone();
        s.sort_unstable_by(f64::total_cmp);
        let median = Duration::from_secs_f64(s[s.len() / 2] / 1000.0);
        HANG_FLOOR.max(median.mul_f64(HANG_FACTOR))
    }

    /// Hands an answer to the engine and counts what it says of the detector.
    fn handle(&mut self, a: Answer, engine: &mut Engine, src: &FrameFolder, out: &mut RunOutput) {
        let j = a.frame;
        if let Some(dets) = self.record(a, out) {
            engine.apply_detections(j, &dets, src);
        }
    }

    /// Counts what an answer says of the detector; its boxes, if it has some.
    fn record(&mut self, a: Answer, out: &mut RunOutput) -> Option<Vec<Detection>> {
        let j = a.frame;
        if self.hung.take().is_some() {
            out.detector_errors.push(format!(
                "frame {j}: the hung detector answered after {:.0} ms",
                a.ms
            ));
        }
        out.detector_frames.push(j);
        self.health.inferences += 1;
        self.inference_ms.push(a.ms);
        self.health.boxes_dropped += a.dropped;
        self.health.boxes_clipped += a.clipped;
        if a.dropped > 0 {
            self.health.garbage_answers += 1;
        }
        match a.outcome {
            Outcome::Boxes(dets) => return Some(dets),
            Outcome::Failed(e) => {
                self.health.errors += 1;
                out.detector_errors.push(format!("frame {j}: {e}"));
            }
            Outcome::Panicked(msg) => {
                self.health.panics += 1;
                self.lose(j);
                out.detector_errors
                    .push(format!("frame {j}: the detector panicked: {msg}"));
            }
        }
        None
    }

    fn lose(&mut self, frame: usize) {
        self.gone = true;
        self.health.lost = true;
        self.health.lost_at_frame.get_or_insert(frame);
    }

    /// The thread ended without a word (a panic the thread could not catch).
    fn died(&mut self, out: &mut RunOutput) {
        if !self.gone {
            self.gone = true;
            self.health.lost = true;
            out.detector_errors.push("detector thread stopped".into());
        }
    }

    /// Declares the inference in progress hung once it has run past the limit; whether it is hung.
    fn check_hang(&mut self, worker: &DetectorWorker, out: &mut RunOutput) -> bool {
        if self.hung.is_some() {
            return true;
        }
        if let Some((f, ran)) = worker.in_progress()
            && ran > HANG_FLOOR.min(FIRST_HANG_FLOOR)
            && ran > self.limit()
        {
            self.hung = Some(f);
            self.health.hangs += 1;
            self.health.lost_at_frame = Some(f);
            out.detector_errors.push(format!(
                "frame {f}: the detector hung (no answer after {:.1} s); tracks coast on motion",
                ran.as_secs_f64()
            ));
            return true;
        }
        false
    }

    /// Every answer that is in, without waiting.
    fn poll(
        &mut self,
        worker: &DetectorWorker,
        engine: &mut Engine,
        src: &FrameFolder,
        out: &mut RunOutput,
    ) {
        while !self.gone {
            match worker.try_recv() {
                Ok(a) => self.handle(a, engine, src, out),
                Err(TryRecvError::Empty) => {
                    self.check_hang(worker, out);
                    break;
                }
                Err(TryRecvError::Disconnected) => self.died(out),
            }
        }
    }

    /// Waits for the answer for frame `k` (`None`: for the next answer), or until the detector is gone
    /// or hung; whether an answer came.
    fn wait_for(
        &mut self,
        worker: &DetectorWorker,
        k: Option<usize>,
        engine: &mut Engine,
        src: &FrameFolder,
        out: &mut RunOutput,
    ) -> bool {
        while !self.gone {
            match worker.recv_timeout(Duration::from_millis(50)) {
                Ok(a) => {
                    let j = a.frame;
                    self.handle(a, engine, src, out);
                    if k.is_none_or(|k| j >= k) {
                        return true;
                    }
                }
                Err(RecvTimeoutError::Timeout) => {
                    if self.check_hang(worker, out) {
                        return false;
                    }
                }
                Err(RecvTimeoutError::Disconnected) => self.died(out),
            }
        }
        false
    }

    /// Stops the thread: a hung one at once, otherwise after its inference in hand (at most until that
    /// one would be declared hung), and sets the run's [`DetectorHealth`].
    fn close(mut self, worker: DetectorWorker, out: &mut RunOutput) {
        let wait = match (self.hung, worker.in_progress()) {
            (Some(_), _) => Duration::ZERO,
            (None, Some((_, ran))) => self.limit().saturating_sub(ran),
            (None, None) => self.limit(),
        };
        let in_hand = worker.in_progress().map(|(f, _)| f);
        let (closed, late) = worker.close(wait);
        // Answers after the last frame: too late for any output, but what they say of the detector counts.
        for a in late {
            self.record(a, out);
        }
        match closed {
            Closed::Joined => {}
            Closed::Died => self.died(out),
            Closed::Detached => {
                if self.hung.is_none() {
                    // It ran past the limit while the run waited for it to finish.
                    self.health.hangs += 1;
                    out.detector_errors
                        .push("the detector hung at the end of the run".into());
                }
                let f = self.hung.or(in_hand);
                self.health.lost = true;
                if let Some(f) = f {
                    self.health.lost_at_frame = Some(f);
                }
            }
        }
        if self.hung.is_some() {
            self.health.lost = true;
        }
        if !self.health.lost {
            self.health.lost_at_frame = None;
        }
        self.health.set_timings(&self.inference_ms);
        out.detector = self.health;
    }
}
