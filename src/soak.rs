//! Soak runs: a tracker, or the look-back engine under the virtual clock, over a long synthetic input with
//! resident memory sampled (`kestrel bench soak`). A tracker that runs unattended for days must not grow:
//! after the warm-up (the first 1 % of frames, when buffers reach the sizes the input asks for) its
//! memory should stay flat while identities keep growing.
//!
//! The inputs:
//! - trackers: a seeded [`Crowd`] of objects that walk, appear and disappear (a new identity each time),
//!   detected with noise, misses, low scores and false positives; made frame by frame, so the input
//!   itself holds no memory that grows;
//! - look-back modes: a rendered [`Scene`] (objects crossing, panning camera) drawn frame by frame into a
//!   ring of pyramids, the simulated detector on its ground truth, and the engine driven in the virtual
//!   clock's order ([`crate::lookback::run_virtual`]'s: motion, answers that are due, the offer, the
//!   output), each frame's output dropped once counted (`run_virtual` keeps every frame's output, which a
//!   soak must not).
//!
//! ```
//! use kestrel::soak::{SoakConfig, Subject, run_soak};
//! let cfg = SoakConfig::new("bytetrack".parse::<Subject>().unwrap(), 300);
//! let r = run_soak(&cfg, &mut |_| {}).unwrap();
//! assert_eq!(r.frames, 300);
//! assert!(r.objects > cfg.population as u64, "the crowd renews itself");
//! ```

use crate::error::{Error, Result};
use crate::flow::Pyramid;
use crate::geometry::BBox;
use crate::lookback::{
    DetectorSim, Engine, FrameProvider, KeyFrames, LookbackParams, Mode, PyramidHistory,
    PyramidRing, SimulatedDetector, SimulatedParams, VirtualSchedule,
};
use crate::scene::SplitMix64;
use crate::scene::{Scene, SceneConfig};
use crate::trackers::{TrackerConfig, TrackerKind};
use crate::types::{Detection, Track};
use serde::Serialize;
use std::str::FromStr;
use std::time::Instant;

/// What a soak runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Subject {
    /// A tracker by detection on the [`Crowd`].
    Tracker(TrackerKind),
    /// A look-back mode on a rendered scene, virtual clock.
    Lookback(Mode),
}

impl Subject {
    /// The name `kestrel bench soak --tracker` takes.
    pub fn name(&self) -> &'static str {
        match self {
            Subject::Tracker(k) => k.name(),
            Subject::Lookback(m) => m.name(),
        }
    }
}

impl FromStr for Subject {
    type Err = Error;
    fn from_str(s: &str) -> Result<Subject> {
        for k in [
            TrackerKind::Sort,
            TrackerKind::ByteTrack,
            TrackerKind::OcSort,
            TrackerKind::CenterTrack,
        ] {
            if k.name() == s {
                return Ok(Subject::Tracker(k));
            }
        }
        match s.parse::<Mode>() {
            Ok(m) => Ok(Subject::Lookback(m)),
            Err(_) => Err(Error::config(format!(
                "unknown tracker {s:?}, expected sort, bytetrack, ocsort, centertrack or a look-back \
                 mode (lookback, lookback-plus, motion-off, roi-every-frame, full-frame-flow, every-frame, \
                 interp-delayed)"
            ))),
        }
    }
}

/// A soak run's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct SoakConfig {
    /// What runs.
    pub subject: Subject,
    /// Frames.
    pub frames: usize,
    /// Seed of the crowd or the scene.
    pub seed: u64,
    /// Trackers: objects walking at once at most (the crowd's places).
    pub population: usize,
    /// Look-back: the skip (the detector is offered every `skip + 1`-th frame).
    pub skip: u32,
    /// Look-back: scene width and height in pixels.
    pub scene_size: (u32, u32),
    /// Look-back: the scene repeats every this many frames (the detector sees the same boxes each
    /// time); `None` renders one scene as long as the run. With a repeating input every buffer reaches
    /// the capacity it needs in the first repeats, so live memory that still grows after them is a
    /// leak and not a denser stretch of the scene.
    pub scene_period: Option<usize>,
}

impl SoakConfig {
    /// Defaults: seed 1, a crowd of 40 places, skip 4, a 192 x 108 scene.
    pub fn new(subject: Subject, frames: usize) -> Self {
        SoakConfig {
            subject,
            frames,
            seed: 1,
            population: 40,
            skip: 4,
            scene_size: (192, 108),
            scene_period: None,
        }
    }

    /// The warm-up: the first 1 % of the frames (at least one).
    pub fn warmup_frames(&self) -> usize {
        (self.frames / 100).max(1).min(self.frames)
    }
}

/// What a soak measured. RSS from `/proc/self/status` (`VmRSS`, and `VmHWM` for the peak; 0 where it
/// cannot be read).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SoakReport {
    /// The subject's name.
    pub subject: String,
    /// Frames run.
    pub frames: usize,
    /// Wall time of the frames (setup excluded), seconds.
    pub seconds: f64,
    /// Resident memory before the first frame, KiB.
    pub rss_start_kb: u64,
    /// ... after the warm-up frames.
    pub rss_after_warmup_kb: u64,
    /// ... after the last frame.
    pub rss_end_kb: u64,
    /// Peak resident memory of the process, KiB.
    pub rss_peak_kb: u64,
    /// Resident memory at the end of the warm-up and then at ten evenly spaced frames up to the last, as
    /// `(frames run, KiB)`: flat when nothing grows. Sampled inside the frame loop, so the input's own
    /// set-up and tear-down (a look-back scene is rendered from precomputed paths) are not counted.
    pub rss_samples_kb: Vec<(usize, u64)>,
    /// Frames of warm-up.
    pub warmup_frames: usize,
    /// Objects that appeared in the input.
    pub objects: u64,
    /// The largest track identity output.
    pub largest_id: u64,
    /// The most tracks output in one frame.
    pub most_tracks: usize,
}

impl SoakReport {
    /// Resident memory growth after the warm-up, bytes per frame (negative when it shrank).
    pub fn growth_bytes_per_frame(&self) -> f64 {
        let frames = self.frames.saturating_sub(self.warmup_frames).max(1) as f64;
        (self.rss_end_kb as f64 - self.rss_after_warmup_kb as f64) * 1024.0 / frames
    }
}

/// Resident memory now and its peak, KiB, from `/proc/self/status` (Linux); `None` elsewhere.
pub fn rss_kb() -> Option<(u64, u64)> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let field = |name: &str| -> Option<u64> {
        let line = s.lines().find(|l| l.starts_with(name))?;
        line[name.len()..]
            .trim()
            .trim_end_matches("kB")
            .trim()
            .parse()
            .ok()
    };
    Some((field("VmRSS:")?, field("VmHWM:")?))
}

/// Samples resident memory at the end of the warm-up and at ten evenly spaced frames after it.
struct RssLog {
    warmup: usize,
    frames: usize,
    samples: Vec<(usize, u64)>,
}

impl RssLog {
    fn new(warmup: usize, frames: usize) -> Self {
        RssLog {
            warmup,
            frames,
            samples: Vec::with_capacity(11),
        }
    }

    /// The next frame count at which to sample: the warm-up's end, then tenths of the rest.
    fn next_due(&self) -> usize {
        match self.samples.len() {
            0 => self.warmup,
            n => self.warmup + (self.frames - self.warmup) * n.min(10) / 10,
        }
    }

    /// Called after `done` frames.
    fn after(&mut self, done: usize) {
        let last = self.samples.last().map(|s| s.0);
        if (done >= self.next_due() || done == self.frames) && last != Some(done) {
            self.samples.push((done, rss_kb().map_or(0, |r| r.0)));
        }
    }

    fn after_warmup_kb(&self) -> u64 {
        self.samples.first().map_or(0, |s| s.1)
    }

    fn end_kb(&self) -> u64 {
        self.samples.last().map_or(0, |s| s.1)
    }
}

/// One place of the crowd: an object walking, or a gap before the next one appears there.
#[derive(Debug, Clone, Copy, Default)]
struct Walker {
    alive: bool,
    b: BBox,
    v: (f64, f64),
    /// Frames left to live (alive) or to wait (not alive).
    left: u32,
}

/// A seeded crowd for soaks and tests: `population` places, each holding an object that walks in a
/// straight line for 30 to 400 frames (or until it leaves the image) and then disappears; after a gap of
/// 0 to 40 frames a new object, with a new identity, appears in its place. Detected with 3 % box noise, a
/// 5 % miss rate, scores from 0.2 to 1 (a third under ByteTrack's 0.6 high-score threshold) and about one
/// false positive every ten frames. Every draw comes from the seed.
#[derive(Debug, Clone)]
pub struct Crowd {
    places: Vec<Walker>,
    rng: SplitMix64,
    size: (f64, f64),
    appeared: u64,
}

impl Crowd {
    /// A crowd of `population` places in a `width x height` image.
    pub fn new(population: usize, width: f64, height: f64, seed: u64) -> Self {
        let mut c = Crowd {
            places: vec![Walker::default(); population],
            rng: SplitMix64::new(seed),
            size: (width, height),
            appeared: 0,
        };
        for i in 0..population {
            // Staggered starts, so that the places do not renew in step.
            c.places[i].left = c.rng.below(60) as u32;
        }
        c
    }

    /// Objects that have appeared so far.
    pub fn appeared(&self) -> u64 {
        self.appeared
    }

    /// Advances one frame and writes its detections into `out` (cleared first).
    pub fn next_frame(&mut self, out: &mut Vec<Detection>) {
        out.clear();
        let (w, h) = self.size;
        let rng = &mut self.rng;
        for p in &mut self.places {
            if !p.alive {
                if p.left > 0 {
                    p.left -= 1;
                    continue;
                }
                let bh = rng.range(0.06, 0.25) * h;
                let bw = bh * rng.range(0.3, 0.8);
                p.b = BBox::from_tlwh(rng.range(0.0, w - bw), rng.range(0.0, h - bh), bw, bh);
                let speed = rng.range(0.5, 6.0);
                let dir = rng.range(0.0, std::f64::consts::TAU);
                p.v = (speed * dir.cos(), speed * dir.sin());
                p.left = 30 + rng.below(371) as u32;
                p.alive = true;
                self.appeared += 1;
            } else {
                p.b = p.b.translated(p.v.0, p.v.1);
                p.left -= 1;
                let (cx, cy) = p.b.center();
                if p.left == 0 || cx < 0.0 || cy < 0.0 || cx > w || cy > h {
                    p.alive = false;
                    p.left = rng.below(41) as u32;
                    continue;
                }
            }
            if rng.next_f64() < 0.05 {
                continue;
            }
            let [cx, cy, bw, bh] = p.b.cxcywh();
            let noise = |rng: &mut SplitMix64| rng.range(-0.03, 0.03);
            let b = BBox::from_cxcywh(
                cx + noise(rng) * bw,
                cy + noise(rng) * bh,
                bw * (1.0 + noise(rng)),
                bh * (1.0 + noise(rng)),
            );
            out.push(Detection::new(b, rng.range(0.2, 1.0)));
        }
        if rng.next_f64() < 0.1 {
            let (bw, bh) = (rng.range(10.0, 80.0), rng.range(20.0, 160.0));
            let b = BBox::from_tlwh(rng.range(0.0, w - bw), rng.range(0.0, h - bh), bw, bh);
            out.push(Detection::new(b, rng.range(0.2, 0.7)));
        }
    }
}

/// A scene drawn frame by frame into a ring of pyramids (the frames a mode reads back); frame `k` shows
/// the scene's frame `k % scene.len()`.
struct SceneFrames<'a> {
    scene: &'a Scene,
    frames: usize,
    ring: PyramidRing,
    rgb: image::RgbImage,
}

impl PyramidHistory for SceneFrames<'_> {
    fn get(&self, k: usize) -> Option<&Pyramid> {
        self.ring.get(k)
    }
}

impl FrameProvider for SceneFrames<'_> {
    fn len(&self) -> usize {
        self.frames
    }
    fn load(&mut self, k: usize) -> Result<()> {
        let period = self.scene.len() as usize;
        self.scene.frame_into((k % period) as u32, &mut self.rgb);
        self.ring.ingest_rgb(k, &self.rgb);
        Ok(())
    }
    fn image(&self, _k: usize) -> Option<&image::RgbImage> {
        None
    }
}

/// What the frames output: counted, then dropped.
#[derive(Default)]
struct Tally {
    largest_id: u64,
    most_tracks: usize,
}

impl Tally {
    fn count(&mut self, tracks: &[Track]) {
        self.most_tracks = self.most_tracks.max(tracks.len());
        if let Some(m) = tracks.iter().map(|t| t.id).max() {
            self.largest_id = self.largest_id.max(m);
        }
    }
}

/// Runs a soak; `on_frame(k)` is called after frame `k` (an allocation-counting test samples there).
pub fn run_soak(cfg: &SoakConfig, on_frame: &mut dyn FnMut(usize)) -> Result<SoakReport> {
    if cfg.frames == 0 {
        return Err(Error::config("soak: --frames must be at least 1"));
    }
    let warmup = cfg.warmup_frames();
    let mut tally = Tally::default();
    let mut log = RssLog::new(warmup, cfg.frames);
    let sample = || rss_kb().map_or(0, |r| r.0);
    let (start_kb, seconds, objects) = match cfg.subject {
        Subject::Tracker(kind) => {
            let (w, h) = (1920.0, 1080.0);
            let mut crowd = Crowd::new(cfg.population, w, h, cfg.seed);
            let mut tracker = TrackerConfig::defaults(kind).build();
            let mut dets = Vec::with_capacity(cfg.population + 1);
            let start_kb = sample();
            let t0 = Instant::now();
            for k in 0..cfg.frames {
                crowd.next_frame(&mut dets);
                tally.count(tracker.update(&dets));
                on_frame(k);
                log.after(k + 1);
            }
            (start_kb, t0.elapsed().as_secs_f64(), crowd.appeared())
        }
        Subject::Lookback(mode) => {
            let period = cfg.scene_period.unwrap_or(cfg.frames).clamp(1, cfg.frames);
            let frames = u32::try_from(period)
                .ok()
                .filter(|&n| n <= 999_999)
                .ok_or_else(|| {
                    Error::config(
                        "soak: a look-back scene has at most 999999 frames (repeat a shorter one with --scene-period)",
                    )
                })?;
            let scene_cfg = SceneConfig {
                name: "soak".into(),
                width: cfg.scene_size.0,
                height: cfg.scene_size.1,
                frames,
                // About one object every 40 frames, crossing the view in pairs.
                objects: (frames / 40).clamp(2, 10_000),
                seed: cfg.seed,
                ..SceneConfig::default()
            };
            let scene = Scene::new(&scene_cfg)?;
            let gt: Vec<Vec<BBox>> = (0..frames)
                .map(|k| scene.gt(k).into_iter().map(|g| g.bbox).collect())
                .collect();
            let objects = scene.objects().len() as u64;
            let det = SimulatedDetector::new(
                gt,
                scene_cfg.width as f64,
                scene_cfg.height as f64,
                SimulatedParams {
                    seed: cfg.seed,
                    ..SimulatedParams::default()
                },
            )?;
            let params = LookbackParams::default();
            let history = mode.history_frames(cfg.skip).max(2);
            let mut src = SceneFrames {
                scene: &scene,
                frames: cfg.frames,
                ring: PyramidRing::new(history, params.lk.max_level),
                rgb: image::RgbImage::new(0, 0),
            };
            let fps = scene_cfg.fps;
            let mut engine = Engine::new(mode, params.clone(), fps);
            let sched = VirtualSchedule::from_skip(fps, cfg.skip);
            let mut sim = DetectorSim::new(sched.detector_seconds());
            let mut keys = KeyFrames::new(cfg.skip, &params.key_frames);
            let mut jobs: Vec<(usize, Vec<Detection>)> = Vec::with_capacity(4);
            let (mut fin, mut started) = (Vec::with_capacity(4), Vec::with_capacity(4));
            let mut out: Vec<(usize, Vec<Track>)> = Vec::with_capacity(4);
            let start_kb = sample();
            let t0 = Instant::now();
            for k in 0..cfg.frames {
                let t = sched.read_time(k);
                src.load(k)?;
                engine.begin_frame(k, &src);
                if mode == Mode::EveryFrame {
                    engine.detector_frame(k);
                    engine.apply_detections(k, &det.frame(k % period), &src);
                } else {
                    let offer = keys.offer(k, |j| engine.drift_since(j));
                    fin.clear();
                    started.clear();
                    sim.poll(t, &mut fin, &mut started);
                    for &(j, _) in &fin {
                        // Offers replaced before the detector took them never come back.
                        jobs.retain(|(f, _)| *f >= j);
                        if let Some(pos) = jobs.iter().position(|(f, _)| *f == j) {
                            let (_, dets) = jobs.remove(pos);
                            engine.apply_detections(j, &dets, &src);
                        }
                    }
                    if offer {
                        if let Some(old) = sim.offer(k, t) {
                            engine.offer_withdrawn(old);
                        }
                        jobs.push((k, det.frame(k % period)));
                        engine.detector_frame(k);
                    }
                }
                engine.end_frame(k, &src, &mut out);
                for (_, tracks) in out.drain(..) {
                    tally.count(&tracks);
                }
                on_frame(k);
                log.after(k + 1);
            }
            (start_kb, t0.elapsed().as_secs_f64(), objects)
        }
    };
    Ok(SoakReport {
        subject: cfg.subject.name().to_string(),
        frames: cfg.frames,
        seconds,
        rss_start_kb: start_kb,
        rss_after_warmup_kb: log.after_warmup_kb(),
        rss_end_kb: log.end_kb(),
        rss_peak_kb: rss_kb().map_or(0, |r| r.1),
        warmup_frames: warmup,
        objects,
        largest_id: tally.largest_id,
        most_tracks: tally.most_tracks,
        rss_samples_kb: log.samples,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::MAX_FRAMES;

    /// The samples fall at the warm-up's end and at each tenth of the rest, the last on the last frame,
    /// and a short run samples no frame twice.
    #[test]
    fn rss_is_sampled_at_the_warmup_and_each_tenth() {
        let mut log = RssLog::new(10, 1000);
        for done in 1..=1000 {
            log.after(done);
        }
        let at: Vec<usize> = log.samples.iter().map(|s| s.0).collect();
        assert_eq!(at, [10, 109, 208, 307, 406, 505, 604, 703, 802, 901, 1000]);
        let mut short = RssLog::new(1, 5);
        for done in 1..=5 {
            short.after(done);
        }
        let at: Vec<usize> = short.samples.iter().map(|s| s.0).collect();
        assert_eq!(at, [1, 2, 3, 4, 5]);
        let cfg = SoakConfig::new(Subject::Tracker(TrackerKind::Sort), 200);
        let r = run_soak(&cfg, &mut |_| {}).unwrap();
        assert_eq!(r.rss_samples_kb.len(), 11);
        assert_eq!(r.rss_samples_kb[0].0, 2);
        assert_eq!(r.rss_samples_kb[10].0, 200);
        assert_eq!(r.rss_end_kb, r.rss_samples_kb[10].1);
    }

    #[test]
    fn names_parse() {
        for s in [
            "sort",
            "bytetrack",
            "ocsort",
            "centertrack",
            "lookback",
            "lookback-plus",
        ] {
            assert_eq!(s.parse::<Subject>().unwrap().name(), s);
        }
        let e = "deep".parse::<Subject>().unwrap_err().to_string();
        assert!(e.contains("unknown tracker \"deep\""), "{e}");
    }

    #[test]
    fn the_crowd_renews_itself_and_is_seeded() {
        let mut a = Crowd::new(10, 640.0, 480.0, 3);
        let mut b = Crowd::new(10, 640.0, 480.0, 3);
        let (mut da, mut db) = (Vec::new(), Vec::new());
        let mut most = 0;
        for _ in 0..2000 {
            a.next_frame(&mut da);
            b.next_frame(&mut db);
            assert_eq!(da, db);
            most = most.max(da.len());
            assert!(da.iter().all(|d| d.bbox.is_valid()));
        }
        // Ten places, each renewed every 30..=400 frames plus a gap: 2000 frames see dozens of objects.
        assert!(a.appeared() > 40, "{}", a.appeared());
        // At most every place and one false positive at once.
        assert!(most <= 11, "{most}");
    }

    /// The frame and identity counters at the bound: a look-back engine started at frame
    /// `MAX_FRAMES - 40` runs to past `MAX_FRAMES` with its ages, keep-alive and output rows exact
    /// (frames are `usize`, ids `u64`, and the `u32` fields of a track count frames of one track).
    #[test]
    fn counters_hold_at_max_frames() {
        let start = MAX_FRAMES as usize - 40;
        struct Ring(Vec<Pyramid>);
        impl PyramidHistory for Ring {
            fn get(&self, k: usize) -> Option<&Pyramid> {
                self.0.get(k % 2)
            }
        }
        let mut p = Pyramid::new();
        p.build(&crate::flow::GrayImage::filled(64, 48, 9), 2);
        let ring = Ring(vec![p.clone(), p]);
        let mut e = Engine::new(Mode::MotionOff, LookbackParams::default(), 30.0);
        let mut out = Vec::new();
        let det = [Detection::new(BBox::from_tlwh(5.0, 5.0, 10.0, 10.0), 0.9)];
        for k in start..start + 60 {
            e.begin_frame(k, &ring);
            if k < start + 20 {
                e.detector_frame(k);
                e.apply_detections(k, &det, &ring);
            }
            e.end_frame(k, &ring, &mut out);
        }
        // Matched for 20 frames, then kept alive 10 more (keep-alive 10), then gone.
        let with = |k: usize| &out.iter().find(|(f, _)| *f == k).unwrap().1;
        let t = &with(start + 29)[0];
        assert_eq!((t.id, t.age, t.time_since_update), (1, 29, 10));
        assert!(with(start + 31).is_empty());
        // The MOTChallenge rows of the last frame a file can hold.
        let fo = crate::lookback::FrameOutput {
            frame: MAX_FRAMES as usize - 1,
            tracks: with(start + 29).clone(),
            capture_ms: 0.0,
            emit_ms: 0.0,
            latency_ms: 0.0,
        };
        let run = crate::lookback::RunOutput {
            frames: vec![fo],
            ..Default::default()
        };
        assert_eq!(run.rows()[0].frame, MAX_FRAMES);
        // The virtual clock's times at the bound still round to their frames.
        let s = VirtualSchedule::from_skip(29.97, 4);
        for k in MAX_FRAMES as usize - 1000..MAX_FRAMES as usize {
            assert_eq!(s.arrival_frame(s.read_time(k)), k);
        }
        assert_eq!(
            s.arrival_frame(s.read_time(MAX_FRAMES as usize - 10) + s.detector_seconds()),
            MAX_FRAMES as usize - 5
        );
        // The types: every frame of a file fits a tracker's `u32` frame counter with room for its
        // arithmetic (ByteTrack's `frame_id - start_frame` in i64), and a new id per detection of 2^32
        // detections a frame for every frame still fits the `u64` ids.
        const _: () = assert!((MAX_FRAMES as u64) < u32::MAX as u64 / 2);
        assert!((MAX_FRAMES as u64).checked_mul(u32::MAX as u64).is_some());
    }
}
