//! Many independent streams on a thread pool: [`StreamPool`] holds one state per camera (a tracker, or a
//! look-back loop) and advances all of them by one frame per [`StreamPool::step`], the streams spread over
//! a fixed number of threads (rayon's work stealing), each stream's finishing time kept for the caller.
//! Streams never share state, so every stream's tracks are those of its tracker run alone (tested).
//!
//! Two kinds of stream: [`TrackerStream`] (a tracking-by-detection tracker fed detections) and
//! [`LookbackStream`] (the look-back frame loop fed grey frames, with a detector that looks at every
//! `skip + 1`-th frame and answers `skip + 1` frames later, as the virtual clock's detector does).
//!
//! [`run_paced`] is `kestrel bench streams`: frames arrive at a fixed rate (30 fps: camera `i`'s frame
//! `k` at `k / fps`, all cameras' frame `k` together), and a frame's latency is from its arrival to its
//! stream's answer, so a pool that falls behind shows it as a growing latency.
//!
//! ```
//! use kestrel::bench::{CrowdParams, synthetic_crowd};
//! use kestrel::streams::StreamPool;
//! use kestrel::trackers::{TrackerConfig, TrackerKind};
//! let crowd = synthetic_crowd(&CrowdParams { density: 10, frames: 5, ..CrowdParams::default() });
//! let mut pool = StreamPool::trackers(&TrackerConfig::defaults(TrackerKind::ByteTrack), 3, 2).unwrap();
//! for f in crowd.frames() {
//!     pool.step(|_stream, s| s.update(crowd.get(f)));
//! }
//! // Three streams fed the same frames report the same tracks.
//! assert_eq!(pool.stream(0).output(), pool.stream(2).output());
//! assert!(!pool.stream(1).output().is_empty());
//! ```

use crate::error::{Error, Result};
use crate::flow::GrayImage;
use crate::lookback::{LiveTracker, LookbackParams, Mode};
use crate::trackers::{Tracker, TrackerConfig};
use crate::types::{Detection, Track};
use rayon::prelude::*;
use std::time::{Duration, Instant};

/// `N` independent streams of state `S` advanced together on a pool of threads.
pub struct StreamPool<S> {
    streams: Vec<S>,
    done: Vec<Instant>,
    pool: rayon::ThreadPool,
}

impl<S> std::fmt::Debug for StreamPool<S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StreamPool")
            .field("streams", &self.streams.len())
            .field("threads", &self.pool.current_num_threads())
            .finish()
    }
}

impl<S: Send> StreamPool<S> {
    /// A pool over `streams` (at least one) on `threads` threads (at least 1).
    pub fn new(streams: Vec<S>, threads: usize) -> Result<StreamPool<S>> {
        if streams.is_empty() || threads == 0 {
            return Err(Error::config(format!(
                "a stream pool needs at least one stream and one thread, found {} streams and \
                 {threads} threads",
                streams.len()
            )));
        }
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("kestrel-stream-{i}"))
            .build()
            .map_err(|e| Error::config(format!("cannot start {threads} stream threads: {e}")))?;
        let now = Instant::now();
        Ok(StreamPool {
            done: vec![now; streams.len()],
            streams,
            pool,
        })
    }

    /// Number of streams.
    pub fn len(&self) -> usize {
        self.streams.len()
    }

    /// Whether there are no streams (never: [`StreamPool::new`] needs one).
    pub fn is_empty(&self) -> bool {
        self.streams.is_empty()
    }

    /// Threads in the pool.
    pub fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }

    /// Advances every stream by one frame, `step(i, stream i)`, and returns when all are done.
    pub fn step<F>(&mut self, step: F)
    where
        F: Fn(usize, &mut S) + Sync,
    {
        let (streams, done) = (&mut self.streams, &mut self.done);
        self.pool.install(|| {
            streams
                .par_iter_mut()
                .zip(done.par_iter_mut())
                .enumerate()
                .for_each(|(i, (s, d))| {
                    step(i, s);
                    *d = Instant::now();
                })
        });
    }

    /// Stream `i`.
    pub fn stream(&self, i: usize) -> &S {
        &self.streams[i]
    }

    /// When stream `i` finished the last frame.
    pub fn finished_at(&self, i: usize) -> Instant {
        self.done[i]
    }
}

impl StreamPool<TrackerStream> {
    /// `streams` fresh trackers of `cfg` on `threads` threads (both at least 1).
    pub fn trackers(
        cfg: &TrackerConfig,
        streams: usize,
        threads: usize,
    ) -> Result<StreamPool<TrackerStream>> {
        StreamPool::new(
            (0..streams).map(|_| TrackerStream::new(cfg)).collect(),
            threads,
        )
    }
}

/// One camera's tracker and its latest answer.
pub struct TrackerStream {
    tracker: Box<dyn Tracker + Send>,
    out: Vec<Track>,
}

impl TrackerStream {
    /// A fresh tracker of `cfg`.
    pub fn new(cfg: &TrackerConfig) -> TrackerStream {
        TrackerStream {
            tracker: cfg.build(),
            out: Vec::new(),
        }
    }

    /// The next frame's detections.
    pub fn update(&mut self, dets: &[Detection]) {
        let tracks = self.tracker.update(dets);
        self.out.clear();
        self.out.extend_from_slice(tracks);
    }

    /// The last frame's tracks.
    pub fn output(&self) -> &[Track] {
        &self.out
    }

    /// Restarts the tracker.
    pub fn reset(&mut self) {
        self.tracker.reset();
        self.out.clear();
    }
}

/// One camera's look-back loop with a detector on a fixed stride: frame `k` is handed to the detector when
/// `k` is a multiple of `skip + 1` (shifted by [`LookbackStream::with_phase`]), and that frame's answer is
/// applied at frame `k + skip + 1` (the virtual
/// clock's steady state at this skip: the detector takes `skip + 1` frame intervals and is handed the
/// newest frame as soon as it is free).
pub struct LookbackStream {
    live: LiveTracker,
    stride: usize,
    phase: usize,
    out: Vec<Track>,
}

impl LookbackStream {
    /// A fresh loop of `mode` at `frame_rate` whose detector skips `skip` frames (at most the motion log's
    /// history minus one).
    pub fn new(
        mode: Mode,
        params: LookbackParams,
        frame_rate: f64,
        skip: usize,
    ) -> Result<LookbackStream> {
        Ok(LookbackStream {
            live: LiveTracker::new(mode, params, frame_rate, skip + 1)?,
            stride: skip + 1,
            phase: 0,
            out: Vec::new(),
        })
    }

    /// The same loop with its key frames shifted by `phase` frames (frame `k` handed to the detector when
    /// `k + phase` is a multiple of `skip + 1`): many cameras sharing one detector are served in turn,
    /// not all at the same frame.
    pub fn with_phase(mut self, phase: usize) -> LookbackStream {
        self.phase = phase % self.stride;
        self
    }

    /// Reads the next frame; `answer(j)` is the detector's boxes for frame `j` (asked only for a frame
    /// the detector looked at, once its answer is due). The frame's size must be the first frame's.
    pub fn step<'a>(
        &mut self,
        frame: &GrayImage,
        answer: impl Fn(usize) -> &'a [Detection],
    ) -> Result<()> {
        let k = self.live.frames_read();
        let key = |f: usize| (f + self.phase) % self.stride == 0;
        let offered = key(k);
        let due = k
            .checked_sub(self.stride)
            .filter(|&j| key(j))
            .map(|j| (j, answer(j)));
        let tracks = self.live.step(frame, offered, due)?;
        self.out.clear();
        self.out.extend_from_slice(tracks);
        Ok(())
    }

    /// The last frame's tracks.
    pub fn output(&self) -> &[Track] {
        &self.out
    }

    /// Frames read so far.
    pub fn frames_read(&self) -> usize {
        self.live.frames_read()
    }
}

/// Per-frame latencies of a paced run.
#[derive(Debug, Clone, PartialEq)]
pub struct PacedRun {
    /// Streams.
    pub streams: usize,
    /// Threads.
    pub threads: usize,
    /// Frames per stream.
    pub frames: usize,
    /// Arrival rate of every stream's frames.
    pub fps: f64,
    /// Latency of every (frame, stream) pair, seconds, sorted.
    pub latencies: Vec<f64>,
}

impl PacedRun {
    /// The `q` quantile (0..=1, nearest rank) of the latencies, seconds.
    pub fn quantile(&self, q: f64) -> f64 {
        if self.latencies.is_empty() {
            return f64::NAN;
        }
        let k = ((q * self.latencies.len() as f64).ceil() as usize).clamp(1, self.latencies.len());
        self.latencies[k - 1]
    }

    /// Whether the p99 latency stays within one frame interval (33.3 ms at 30 fps).
    pub fn keeps_up(&self) -> bool {
        self.quantile(0.99) < 1.0 / self.fps
    }
}

/// Feeds `pool` `frames` frames paced at `fps` (all streams' frame `k` arrive at `k / fps` after the start;
/// a step that starts late starts as soon as the previous one ends), stream `i`'s frame `k` handled by
/// `step(i, k, stream i)`, and records each stream's latency from arrival to answer.
pub fn run_paced<S: Send, F>(pool: &mut StreamPool<S>, frames: usize, fps: f64, step: F) -> PacedRun
where
    F: Fn(usize, usize, &mut S) + Sync,
{
    let interval = Duration::from_secs_f64(1.0 / fps);
    let n = pool.len();
    let mut latencies = Vec::with_capacity(frames * n);
    let start = Instant::now();
    for k in 0..frames {
        let arrival = start + interval * k as u32;
        if let Some(wait) = arrival.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
        pool.step(|i, s| step(i, k, s));
        latencies.extend((0..n).map(|i| {
            pool.finished_at(i)
                .saturating_duration_since(arrival)
                .as_secs_f64()
        }));
    }
    latencies.sort_by(f64::total_cmp);
    PacedRun {
        streams: n,
        threads: pool.threads(),
        frames,
        fps,
        latencies,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::{CrowdParams, synthetic_crowd};
    use crate::io::mot::FrameDets;
    use crate::trackers::TrackerKind;

    fn crowds(n: usize) -> Vec<FrameDets> {
        (0..n)
            .map(|i| {
                synthetic_crowd(&CrowdParams {
                    density: 15 + 5 * i,
                    frames: 60,
                    seed: 100 + i as u64,
                    ..CrowdParams::default()
                })
            })
            .collect()
    }

    #[test]
    fn each_stream_equals_its_tracker_run_alone() {
        let inputs = crowds(5);
        for kind in [
            TrackerKind::ByteTrack,
            TrackerKind::Sort,
            TrackerKind::OcSort,
        ] {
            let cfg = TrackerConfig::defaults(kind);
            let mut pool = StreamPool::trackers(&cfg, inputs.len(), 3).unwrap();
            let mut alone: Vec<_> = inputs.iter().map(|_| cfg.build()).collect();
            let mut reported = 0;
            for f in 1..=60 {
                pool.step(|i, s| s.update(inputs[i].get(f)));
                for (i, t) in alone.iter_mut().enumerate() {
                    let expected = t.update(inputs[i].get(f));
                    assert_eq!(
                        pool.stream(i).output(),
                        expected,
                        "{kind:?} stream {i} frame {f}"
                    );
                    reported += expected.len();
                }
            }
            // The streams differ (different crowds), and the comparison saw real tracks.
            assert!(reported > 5 * 60 * 10, "{kind:?}: {reported}");
            assert_ne!(pool.stream(0).output().len(), pool.stream(4).output().len());
        }
    }

    #[test]
    fn paced_latencies_cover_every_frame_and_stream() {
        let inputs = crowds(2);
        let cfg = TrackerConfig::defaults(TrackerKind::ByteTrack);
        let mut pool = StreamPool::trackers(&cfg, 4, 2).unwrap();
        let run = run_paced(&mut pool, 10, 200.0, |i, k, s| {
            s.update(inputs[i % 2].get(k as u32 + 1))
        });
        assert_eq!(run.latencies.len(), 40);
        assert!(run.latencies.windows(2).all(|w| w[0] <= w[1]));
        assert_eq!(run.quantile(1.0), run.latencies[39]);
        assert_eq!(run.quantile(0.5), run.latencies[19]);
        assert!(StreamPool::trackers(&cfg, 0, 1).is_err());
        assert!(StreamPool::trackers(&cfg, 1, 0).is_err());
    }

    #[test]
    fn lookback_streams_follow_the_stride_and_refuse_another_frame_size() {
        use crate::geometry::BBox;
        let frame = GrayImage::filled(64, 48, 9);
        let boxes: Vec<Vec<Detection>> = (0..12)
            .map(|j| {
                vec![Detection::new(
                    BBox::from_tlwh(5.0 + j as f64, 5.0, 10.0, 10.0),
                    0.9,
                )]
            })
            .collect();
        let asked = std::sync::Mutex::new(Vec::new());
        let mut s =
            LookbackStream::new(Mode::MotionOff, LookbackParams::default(), 30.0, 2).unwrap();
        for k in 0..12 {
            s.step(&frame, |j| {
                asked.lock().unwrap().push((j, k));
                &boxes[j]
            })
            .unwrap();
            // motion-off shows the last answer as it arrived: frame j's box from frame j + 3 on.
            let shown = s.output().first().map(|t| t.bbox);
            let expected = (k >= 3).then(|| boxes[(k - 3) / 3 * 3][0].bbox);
            assert_eq!(shown, expected, "frame {k}");
        }
        // Skip 2: frames 0, 3, 6 looked at, each answered three frames later.
        assert_eq!(*asked.lock().unwrap(), [(0, 3), (3, 6), (6, 9)]);
        // Phase 1: frames 2, 5, 8 instead.
        let mut p = LookbackStream::new(Mode::MotionOff, LookbackParams::default(), 30.0, 2)
            .unwrap()
            .with_phase(1);
        let late = std::sync::Mutex::new(Vec::new());
        for k in 0..12 {
            p.step(&frame, |j| {
                late.lock().unwrap().push((j, k));
                &boxes[j]
            })
            .unwrap();
        }
        assert_eq!(*late.lock().unwrap(), [(2, 5), (5, 8), (8, 11)]);
        let e = s
            .step(&GrayImage::filled(32, 48, 9), |j| &boxes[j])
            .unwrap_err();
        assert!(
            e.to_string()
                .contains("expected the first frame's size 64x48, found 32x48"),
            "{e}"
        );
        assert_eq!(s.frames_read(), 12);
    }
}
