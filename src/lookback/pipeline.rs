//! The pipeline: frames from a source, a detector on the newest frame it can take, the engine answering
//! every frame, under the virtual or the real clock.
//!
//! Each frame is decoded once and its pyramid built once; the engine, the corner detector and every
//! track read that one pyramid (and the cached ones of earlier frames), and the detector thread gets the
//! same decoded image behind an `Arc`. The frame loop never waits for the detector (except in
//! `every-frame`, which is the point of that baseline): the detector's mailbox holds one frame (a newer
//! offer replaces an older one) and its answers come back through a bounded channel polled every frame.

use super::Mode;
use super::clock::{Clock, DetectorSim, KeyFrames, VirtualSchedule};
use super::detectors::DetectorSource;
use super::params::LookbackParams;
use super::tracker::Engine;
use crate::error::{Error, Result};
use crate::flow::{GrayImage, Pyramid, rgb_to_gray};
use crate::io::frames::load_rgb;
use crate::types::{Detection, Track};
use rayon::prelude::*;
use std::path::PathBuf;
use std::sync::mpsc::{RecvTimeoutError, TryRecvError, sync_channel};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

/// Pyramids of past frames, by frame index (`None` once evicted).
pub trait PyramidHistory {
    /// The pyramid of frame `k`, if still held.
    fn get(&self, k: usize) -> Option<&Pyramid>;
}

/// A frame source for the virtual clock.
pub trait FrameProvider: PyramidHistory {
    /// Number of frames.
    fn len(&self) -> usize;
    /// Whether there are no frames.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Makes frame `k` available (decodes it and builds its pyramid, once).
    fn load(&mut self, k: usize) -> Result<()>;
    /// The decoded colour frame `k`, when the provider holds it.
    fn image(&self, k: usize) -> Option<&image::RgbImage>;
}

/// One frame's output.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameOutput {
    /// 0-based frame index.
    pub frame: usize,
    /// Tracks reported for the frame.
    pub tracks: Vec<Track>,
    /// When the frame was read, milliseconds since the run started (under the virtual clock `k / fps`, or
    /// for every-frame, which reads a frame only once the last one is answered, the later of that and
    /// the answer).
    pub capture_ms: f64,
    /// When the frame's tracks were ready, milliseconds since the run started.
    pub emit_ms: f64,
    /// Frame read to output, `emit_ms - capture_ms` (modelled waits under the virtual clock).
    pub latency_ms: f64,
}

impl FrameOutput {
    /// This output as the event a run's callback sees, with the frame's image when there is one.
    pub fn event<'a>(&'a self, image: Option<&'a image::RgbImage>) -> FrameEvent<'a> {
        FrameEvent {
            frame: self.frame,
            tracks: &self.tracks,
            capture_ms: self.capture_ms,
            emit_ms: self.emit_ms,
            latency_ms: self.latency_ms,
            image,
        }
    }
}

/// Everything a run produced.
#[derive(Debug, Clone, Default)]
pub struct RunOutput {
    /// One output per frame, in frame order.
    pub frames: Vec<FrameOutput>,
    /// Latency per frame (same order), milliseconds.
    pub latency_ms: Vec<f64>,
    /// Wall time of the run (virtual time under the virtual clock), seconds.
    pub wall_seconds: f64,
    /// Output rate, frames per second.
    pub fps: f64,
    /// Frames the detector answered, in order.
    pub detector_frames: Vec<usize>,
    /// Detector errors (`frame N: message`); the tracks coasted on motion through them.
    pub detector_errors: Vec<String>,
}

/// Configuration of one run.
#[derive(Debug, Clone)]
pub struct RunConfig {
    /// Which tracker.
    pub mode: Mode,
    /// Every `(skip + 1)`-th frame is offered to the detector (with adaptive key frames,
    /// [`LookbackParams::key_frames`], the shortest gap between two offers).
    pub skip: u32,
    /// Virtual or real time.
    pub clock: Clock,
    /// Tracker parameters (keep-alive, ROI growth, ...).
    pub params: LookbackParams,
    /// The source's frame rate (frames per second), for speeds.
    pub frame_rate: f64,
}

impl RunConfig {
    /// Defaults for `mode` at `skip` under `clock`, 30 fps.
    pub fn new(mode: Mode, skip: u32, clock: Clock) -> Self {
        let frame_rate = match clock {
            Clock::Virtual { fps, .. } => fps,
            Clock::Real { fps, .. } => fps.unwrap_or(30.0),
        };
        RunConfig {
            mode,
            skip,
            clock,
            params: LookbackParams::default(),
            frame_rate,
        }
    }

    /// The longest skip the cached history must span: the skip, adaptive key frames' `max_skip`, or the
    /// frames an explicit detector time lags behind (the virtual clock's `D`, the real clock's padding;
    /// at most the motion log's `history`, beyond which an answer cannot be marched exactly anyway, and at most
    /// [`MAX_SKIP`](super::MAX_SKIP)).
    ///
    /// ```
    /// use kestrel::lookback::{Clock, Mode, RunConfig};
    /// let clock = Clock::Virtual { fps: 30.0, detector_ms: Some(1000.0) };
    /// // One second at 30 fps: the answer for frame j is usable at j + 30, a skip of 29.
    /// assert_eq!(RunConfig::new(Mode::LookbackPlus, 4, clock).longest_skip(), 29);
    /// let clock = Clock::Virtual { fps: 30.0, detector_ms: None };
    /// assert_eq!(RunConfig::new(Mode::LookbackPlus, 4, clock).longest_skip(), 4);
    /// ```
    pub fn longest_skip(&self) -> u32 {
        let (ms, fps) = match self.clock {
            Clock::Virtual { fps, detector_ms } => (detector_ms, fps),
            Clock::Real { fps, detector_ms } => (detector_ms, fps.unwrap_or(self.frame_rate)),
        };
        let lag = match ms {
            Some(ms) if (ms * fps).is_finite() => {
                let frames = (ms / 1000.0 * fps)
                    .ceil()
                    .clamp(0.0, self.params.history as f64);
                (frames as u32).saturating_sub(1)
            }
            _ => 0,
        };
        self.skip
            .max(self.params.key_frames.max_skip)
            .max(lag)
            .min(super::MAX_SKIP)
    }

    fn validate(&self) -> Result<()> {
        if self.skip > super::MAX_SKIP {
            return Err(Error::config(format!(
                "skip {} is above the largest one a run takes, {}",
                self.skip,
                super::MAX_SKIP
            )));
        }
        let fps_ok = |f: f64| f.is_finite() && f > 0.0;
        // Beyond an hour a detector time only hangs the run (and overflows a `Duration`).
        let detector_ms_ok = |d: f64| (0.0..=3_600_000.0).contains(&d);
        match self.clock {
            Clock::Virtual { fps, detector_ms } => {
                if !fps_ok(fps) {
                    return Err(Error::config(format!(
                        "virtual clock: fps must be positive, got {fps}"
                    )));
                }
                if detector_ms.is_some_and(|d| !detector_ms_ok(d)) {
                    return Err(Error::config(
                        "virtual clock: detector time must be 0 to 3600000 ms (an hour)",
                    ));
                }
            }
            Clock::Real { fps, detector_ms } => {
                if fps.is_some_and(|f| !fps_ok(f)) {
                    return Err(Error::config("real clock: --fps must be positive"));
                }
                if detector_ms.is_some_and(|d| !detector_ms_ok(d)) {
                    return Err(Error::config(
                        "real clock: detector time must be 0 to 3600000 ms (an hour)",
                    ));
                }
            }
        }
        if !fps_ok(self.frame_rate) {
            return Err(Error::config("frame rate must be positive"));
        }
        Ok(())
    }
}

fn pyramid_levels(p: &LookbackParams) -> usize {
    p.lk.max_level
}

/// A folder of frames decoded on demand into a ring of pyramids (the streaming source of both clocks).
pub struct FrameFolder {
    paths: Vec<PathBuf>,
    levels: usize,
    ring: Vec<(Option<usize>, Pyramid)>,
    gray: GrayImage,
    keep_image: bool,
    image: Option<(usize, image::RgbImage)>,
}

impl FrameFolder {
    /// A source over `paths` keeping the pyramids of the last `history` frames.
    pub fn new(paths: Vec<PathBuf>, levels: usize, history: usize, keep_image: bool) -> Self {
        FrameFolder {
            paths,
            levels,
            ring: (0..history.max(2))
                .map(|_| (None, Pyramid::new()))
                .collect(),
            gray: GrayImage::default(),
            keep_image,
            image: None,
        }
    }

    /// A source over `paths` sized for `cfg`: its pyramid levels and the history its mode reads. With
    /// `keep_image`, the frame just read stays available as colour (for a detector that reads pixels, or a
    /// [`run_virtual_with`] callback that draws).
    pub fn for_config(paths: Vec<PathBuf>, cfg: &RunConfig, keep_image: bool) -> Self {
        FrameFolder::new(
            paths,
            pyramid_levels(&cfg.params),
            Engine::history_frames(cfg.mode, cfg.longest_skip()),
            keep_image,
        )
    }

    /// Builds frame `k`'s pyramid from an already decoded image.
    fn ingest(&mut self, k: usize, rgb: &image::RgbImage) {
        rgb_to_gray(rgb, &mut self.gray);
        let n = self.ring.len();
        let slot = &mut self.ring[k % n];
        slot.1.build(&self.gray, self.levels);
        slot.0 = Some(k);
    }
}

impl PyramidHistory for FrameFolder {
    fn get(&self, k: usize) -> Option<&Pyramid> {
        let (idx, p) = &self.ring[k % self.ring.len()];
        (*idx == Some(k)).then_some(p)
    }
}

impl FrameProvider for FrameFolder {
    fn len(&self) -> usize {
        self.paths.len()
    }
    fn load(&mut self, k: usize) -> Result<()> {
        let rgb = load_rgb(&self.paths[k])?;
        self.ingest(k, &rgb);
        if self.keep_image {
            self.image = Some((k, rgb));
        }
        Ok(())
    }
    fn image(&self, k: usize) -> Option<&image::RgbImage> {
        self.image
            .as_ref()
            .filter(|(i, _)| *i == k)
            .map(|(_, im)| im)
    }
}

/// Every frame of a sequence decoded once and its pyramid built once, with the detector's answer for every
/// frame: a sweep runs all its modes and skips from this (the virtual clock only decides when each
/// answer may be seen).
pub struct PreparedFrames {
    pyramids: Vec<Pyramid>,
    detections: Arc<Vec<Vec<Detection>>>,
}

impl PreparedFrames {
    /// Decodes `paths` (in parallel) and runs `detector` on every frame.
    pub fn new(
        paths: &[PathBuf],
        levels: usize,
        detector: &mut dyn DetectorSource,
    ) -> Result<Self> {
        let needs_image = detector.needs_image();
        let decoded: Vec<Result<(Pyramid, Option<image::RgbImage>)>> = paths
            .par_iter()
            .map(|p| {
                let rgb = load_rgb(p)?;
                let mut gray = GrayImage::default();
                rgb_to_gray(&rgb, &mut gray);
                let mut pyr = Pyramid::new();
                pyr.build(&gray, levels);
                Ok((pyr, needs_image.then_some(rgb)))
            })
            .collect();
        let mut pyramids = Vec::with_capacity(paths.len());
        let mut detections = Vec::with_capacity(paths.len());
        let empty = image::RgbImage::new(0, 0);
        for (k, d) in decoded.into_iter().enumerate() {
            let (pyr, rgb) = d?;
            detections.push(detector.detect(k, rgb.as_ref().unwrap_or(&empty))?);
            pyramids.push(pyr);
        }
        Ok(PreparedFrames {
            pyramids,
            detections: Arc::new(detections),
        })
    }

    /// A detector that answers from the prepared detections.
    pub fn detector(&self) -> Box<dyn DetectorSource> {
        Box::new(Cached(self.detections.clone()))
    }

    /// The detector's answer for every frame.
    pub fn detections(&self) -> &[Vec<Detection>] {
        &self.detections
    }
}

impl PyramidHistory for PreparedFrames {
    fn get(&self, k: usize) -> Option<&Pyramid> {
        self.pyramids.get(k)
    }
}

impl FrameProvider for PreparedFrames {
    fn len(&self) -> usize {
        self.pyramids.len()
    }
    fn load(&mut self, _k: usize) -> Result<()> {
        Ok(())
    }
    fn image(&self, _k: usize) -> Option<&image::RgbImage> {
        None
    }
}

struct Cached(Arc<Vec<Vec<Detection>>>);

impl DetectorSource for Cached {
    fn detect(&mut self, frame_index: usize, _image: &image::RgbImage) -> Result<Vec<Detection>> {
        Ok(self.0.get(frame_index).cloned().unwrap_or_default())
    }
    fn needs_image(&self) -> bool {
        false
    }
}

/// Runs one configuration over a folder of frames, under the clock `cfg.clock` says.
pub fn run(
    frames: &[PathBuf],
    detector: Box<dyn DetectorSource>,
    cfg: &RunConfig,
) -> Result<RunOutput> {
    cfg.validate()?;
    match cfg.clock {
        Clock::Virtual { .. } => {
            let mut src = FrameFolder::for_config(frames.to_vec(), cfg, detector.needs_image());
            let mut detector = detector;
            run_virtual(&mut src, detector.as_mut(), cfg)
        }
        Clock::Real { .. } => run_real(frames, detector, cfg),
    }
}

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
/// (a [`FrameFolder`] made with `keep_image` holds the frame just read, which is the frame being output
/// in every mode but `interp-delayed`). An error from `on_frame` ends the run with that error.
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
    finish_output(&mut out, &out_times, fps);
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

fn finish_output(out: &mut RunOutput, out_times: &[f64], fps: f64) {
    out.frames.sort_by_key(|f| f.frame);
    out.latency_ms = out.frames.iter().map(|f| f.latency_ms).collect();
    let n = out.frames.len();
    let first = out_times.first().copied().unwrap_or(0.0);
    let last = out_times.last().copied().unwrap_or(0.0);
    out.wall_seconds = last;
    out.fps = if n > 1 && last > first {
        (n - 1) as f64 / (last - first)
    } else {
        fps
    };
}

/// A one-frame mailbox: `put` replaces what is waiting and returns it (the detector always takes the
/// newest frame), `take` blocks until a frame or `close`.
struct LatestSlot<T> {
    state: Mutex<(Option<T>, bool)>,
    ready: Condvar,
}

impl<T> LatestSlot<T> {
    fn new() -> Self {
        LatestSlot {
            state: Mutex::new((None, false)),
            ready: Condvar::new(),
        }
    }
    fn put(&self, v: T) -> Option<T> {
        let mut s = self.state.lock().unwrap_or_else(|e| e.into_inner());
        let old = s.0.replace(v);
        self.ready.notify_one();
        old
    }
    fn take(&self) -> Option<T> {
        let mut s = self.state.lock().unwrap_or_else(|e| e.into_inner());
        loop {
            if let Some(v) = s.0.take() {
                return Some(v);
            }
            if s.1 {
                return None;
            }
            s = self.ready.wait(s).unwrap_or_else(|e| e.into_inner());
        }
    }
    fn close(&self) {
        let mut s = self.state.lock().unwrap_or_else(|e| e.into_inner());
        s.1 = true;
        s.0 = None;
        self.ready.notify_all();
    }
}

struct Job {
    frame: usize,
    image: Option<Arc<image::RgbImage>>,
}

type Answer = (usize, Result<Vec<Detection>>);

/// One frame's output, handed to the `on_frame` callback of [`run_real_from`] the moment it is ready.
///
/// Times are wall-clock milliseconds since the run started (just before the first frame was asked for).
#[derive(Debug, Clone, Copy)]
pub struct FrameEvent<'a> {
    /// 0-based frame index.
    pub frame: usize,
    /// Tracks reported for the frame (the same as this frame's [`FrameOutput::tracks`]).
    pub tracks: &'a [Track],
    /// When the frame was read: the moment the frame loop took it from its source.
    pub capture_ms: f64,
    /// When the frame's tracks were ready (before the callback runs).
    pub emit_ms: f64,
    /// `emit_ms - capture_ms` (the frame's [`FrameOutput::latency_ms`]).
    pub latency_ms: f64,
    /// The frame's decoded image. In real time, `None` only for frames whose output comes later than the
    /// frame loop's next read (`interp-delayed`, which waits for a detector answer): the loop keeps no
    /// images for them. Under the virtual clock, whatever the [`FrameProvider`] still holds.
    pub image: Option<&'a image::RgbImage>,
}

impl FrameEvent<'_> {
    /// The event's output, owned (what the run also returns for this frame in [`RunOutput::frames`]).
    pub fn to_output(&self) -> FrameOutput {
        FrameOutput {
            frame: self.frame,
            tracks: self.tracks.to_vec(),
            capture_ms: self.capture_ms,
            emit_ms: self.emit_ms,
            latency_ms: self.latency_ms,
        }
    }
}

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
    let need = Engine::history_frames(cfg.mode, cfg.longest_skip());
    let history = if need > 2 { need.max(16) } else { need };
    let mut src = FrameFolder::new(Vec::new(), pyramid_levels(&cfg.params), history, false);
    let mut engine = Engine::new(cfg.mode, cfg.params.clone(), cfg.frame_rate);
    let slot = Arc::new(LatestSlot::<Job>::new());
    let (tx, rx) = sync_channel::<Answer>(4);
    let worker = {
        let slot = slot.clone();
        let mut detector = detector;
        std::thread::Builder::new()
            .name("kestrel-detector".into())
            .spawn(move || {
                let empty = image::RgbImage::new(0, 0);
                while let Some(job) = slot.take() {
                    let t0 = Instant::now();
                    let img = job.image.as_deref().unwrap_or(&empty);
                    let res = detector.detect(job.frame, img);
                    if let Some(ms) = pad_ms {
                        let target = t0 + Duration::from_secs_f64(ms / 1000.0);
                        let now = Instant::now();
                        if target > now {
                            std::thread::sleep(target - now);
                        }
                    }
                    if tx.send((job.frame, res)).is_err() {
                        break;
                    }
                }
            })
            .map_err(|e| Error::Other(format!("cannot start the detector thread: {e}")))?
    };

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
            if let Some(old) = slot.put(Job { frame: k, image }) {
                engine.offer_withdrawn(old.frame);
            }
            engine.detector_frame(k);
        }
        if cfg.mode == Mode::EveryFrame && !worker_gone {
            // The detect-every-frame pipeline waits for this frame's answer.
            loop {
                match rx.recv() {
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
                match rx.try_recv() {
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
        match rx.recv_timeout(Duration::from_secs(30)) {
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
    slot.close();
    drop(rx);
    if worker.join().is_err() {
        out.detector_errors.push("detector thread panicked".into());
    }
    result?;
    engine.finish(&src, &mut emitted);
    em.emit(&mut emitted, None, &mut out, &mut on_frame)?;
    finish_output(&mut out, &em.out_times, pace.unwrap_or(cfg.frame_rate));
    out.wall_seconds = start.elapsed().as_secs_f64();
    out.fps = if out.wall_seconds > 0.0 {
        out.frames.len() as f64 / out.wall_seconds
    } else {
        0.0
    };
    Ok(out)
}

/// One look-back configuration over a frame folder and a detection file of every frame, as MOTChallenge
/// result rows (1-based frames, ready for `io::mot::write_results`) — what `kestrel track --tracker
/// lookback` runs (virtual clock, deterministic).
pub fn track_rows(
    frames: &[PathBuf],
    dets: &std::path::Path,
    mode: Mode,
    skip: u32,
    fps: f64,
) -> Result<Vec<crate::io::mot::MotRow>> {
    let det = super::detectors::FileDetector::from_file(dets)?;
    let cfg = RunConfig::new(
        mode,
        skip,
        Clock::Virtual {
            fps,
            detector_ms: None,
        },
    );
    let out = run(frames, Box::new(det), &cfg)?;
    let mut rows = Vec::new();
    for f in &out.frames {
        crate::io::mot::tracks_to_rows(f.frame as u32 + 1, &f.tracks, &mut rows);
    }
    Ok(rows)
}
