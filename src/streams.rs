//! Many independent streams on a thread pool: [`StreamPool`] holds one tracker per camera and advances all
//! of them by one frame per [`StreamPool::step`], the streams spread over a fixed number of threads
//! (rayon's work stealing), each stream's output and finishing time kept for the caller. Streams never
//! share state, so every stream's tracks are those of its tracker run alone (tested).
//!
//! [`run_paced`] is `kestrel bench streams`: frames arrive at a fixed rate (30 fps: camera `i`'s frame
//! `k` at `k / fps`, all cameras' frame `k` together), and a frame's latency is from its arrival to its
//! tracker's answer, so a pool that falls behind shows it as a growing latency.
//!
//! ```
//! use kestrel::bench::{CrowdParams, synthetic_crowd};
//! use kestrel::streams::StreamPool;
//! use kestrel::trackers::{TrackerConfig, TrackerKind};
//! let crowd = synthetic_crowd(&CrowdParams { density: 10, frames: 5, ..CrowdParams::default() });
//! let mut pool = StreamPool::new(&TrackerConfig::defaults(TrackerKind::ByteTrack), 3, 2).unwrap();
//! for f in crowd.frames() {
//!     pool.step(|_stream| crowd.get(f));
//! }
//! // Three streams fed the same frames report the same tracks.
//! assert_eq!(pool.output(0), pool.output(2));
//! assert!(!pool.output(1).is_empty());
//! ```

use crate::error::{Error, Result};
use crate::trackers::{Tracker, TrackerConfig};
use crate::types::{Detection, Track};
use rayon::prelude::*;
use std::time::{Duration, Instant};

/// One camera's tracker and its latest answer.
struct Stream {
    tracker: Box<dyn Tracker + Send>,
    out: Vec<Track>,
    done: Instant,
}

/// `N` independent trackers advanced together on a pool of threads.
pub struct StreamPool {
    streams: Vec<Stream>,
    pool: rayon::ThreadPool,
}

impl std::fmt::Debug for StreamPool {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StreamPool")
            .field("streams", &self.streams.len())
            .field("threads", &self.pool.current_num_threads())
            .finish()
    }
}

impl StreamPool {
    /// `streams` fresh trackers of `cfg` on `threads` threads (both at least 1).
    pub fn new(cfg: &TrackerConfig, streams: usize, threads: usize) -> Result<StreamPool> {
        if streams == 0 || threads == 0 {
            return Err(Error::config(format!(
                "a stream pool needs at least one stream and one thread, found {streams} streams and \
                 {threads} threads"
            )));
        }
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("kestrel-stream-{i}"))
            .build()
            .map_err(|e| Error::config(format!("cannot start {threads} stream threads: {e}")))?;
        let now = Instant::now();
        let streams = (0..streams)
            .map(|_| Stream {
                tracker: cfg.build(),
                out: Vec::new(),
                done: now,
            })
            .collect();
        Ok(StreamPool { streams, pool })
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

    /// Advances every stream by one frame, stream `i` with `frame(i)`'s detections, and returns when all
    /// are done.
    pub fn step<'a, F>(&mut self, frame: F)
    where
        F: Fn(usize) -> &'a [Detection] + Sync,
    {
        let streams = &mut self.streams;
        self.pool.install(|| {
            streams.par_iter_mut().enumerate().for_each(|(i, s)| {
                let tracks = s.tracker.update(frame(i));
                s.out.clear();
                s.out.extend_from_slice(tracks);
                s.done = Instant::now();
            })
        });
    }

    /// Stream `i`'s tracks for the last frame.
    pub fn output(&self, i: usize) -> &[Track] {
        &self.streams[i].out
    }

    /// When stream `i` finished the last frame.
    pub fn finished_at(&self, i: usize) -> Instant {
        self.streams[i].done
    }

    /// Restarts every tracker.
    pub fn reset(&mut self) {
        for s in &mut self.streams {
            s.tracker.reset();
            s.out.clear();
        }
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
/// a step that starts late starts as soon as the previous one ends), stream `i`'s frame `k` from
/// `frame(i, k)`, and records each stream's latency from arrival to answer.
pub fn run_paced<'a, F>(pool: &mut StreamPool, frames: usize, fps: f64, frame: F) -> PacedRun
where
    F: Fn(usize, usize) -> &'a [Detection] + Sync,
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
        pool.step(|i| frame(i, k));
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
            let mut pool = StreamPool::new(&cfg, inputs.len(), 3).unwrap();
            let mut alone: Vec<_> = inputs.iter().map(|_| cfg.build()).collect();
            let mut reported = 0;
            for f in 1..=60 {
                pool.step(|i| inputs[i].get(f));
                for (i, t) in alone.iter_mut().enumerate() {
                    let expected = t.update(inputs[i].get(f));
                    assert_eq!(pool.output(i), expected, "{kind:?} stream {i} frame {f}");
                    reported += expected.len();
                }
            }
            // The streams differ (different crowds), and the comparison saw real tracks.
            assert!(reported > 5 * 60 * 10, "{kind:?}: {reported}");
            assert_ne!(pool.output(0).len(), pool.output(4).len());
        }
    }

    #[test]
    fn paced_latencies_cover_every_frame_and_stream() {
        let inputs = crowds(2);
        let cfg = TrackerConfig::defaults(TrackerKind::ByteTrack);
        let mut pool = StreamPool::new(&cfg, 4, 2).unwrap();
        let run = run_paced(&mut pool, 10, 200.0, |i, k| inputs[i % 2].get(k as u32 + 1));
        assert_eq!(run.latencies.len(), 40);
        assert!(run.latencies.windows(2).all(|w| w[0] <= w[1]));
        assert_eq!(run.quantile(1.0), run.latencies[39]);
        assert_eq!(run.quantile(0.5), run.latencies[19]);
        assert!(StreamPool::new(&cfg, 0, 1).is_err());
    }
}
