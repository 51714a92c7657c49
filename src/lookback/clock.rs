//! The two clocks: a deterministic virtual clock for accuracy sweeps and tests, and real time.
//!
//! Virtual clock: frame `k` is read at `k * P` (`P = 1 / fps`). Every `(skip + 1)`-th frame is offered to
//! the detector; the detector takes an offered frame when it is free (the newest one, if several were
//! offered while it was busy) and its answer for frame `j`, started at time `s`, is usable from the first
//! frame read at or after `s + D`. With the default `D = (skip + 1) * P` the detector takes frames
//! `0, s+1, 2(s+1), ...` and frame `j`'s answer arrives at frame `j + s + 1`.
//!
//! ```
//! use kestrel::lookback::VirtualSchedule;
//! let s = VirtualSchedule::from_skip(30.0, 4);
//! assert_eq!(s.detector_seconds(), 5.0 / 30.0);
//! // The answer for frame 10 is usable from frame 15.
//! assert_eq!(s.arrival_frame(s.read_time(10) + s.detector_seconds()), 15);
//! ```

/// Which clock drives a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Clock {
    /// Deterministic: frame `k` read at `k / fps`; the detector takes `detector_ms` per frame
    /// (`None`: `(skip + 1) / fps`, so that skip `s` means "answer for frame j usable at frame j + s + 1").
    /// Latencies are the modelled waits for detector answers (compute time is not counted), so two runs
    /// give identical figures.
    Virtual {
        /// Frame rate of the source (frames per second).
        fps: f64,
        /// Detector time per frame in milliseconds; `None` derives it from the skip.
        detector_ms: Option<f64>,
    },
    /// Wall-clock: a detector thread and the frame loop; latency is measured from frame read to output.
    Real {
        /// Pace frames at this rate (`None`: read them as fast as they come).
        fps: Option<f64>,
        /// Pad every inference to at least this many milliseconds (the worker sleeps the rest), to
        /// simulate a slow detector with a detection file.
        detector_ms: Option<f64>,
    },
}

impl Clock {
    /// `"virtual"` or `"real"`, as the JSON writes it.
    pub fn name(&self) -> &'static str {
        match self {
            Clock::Virtual { .. } => "virtual",
            Clock::Real { .. } => "real",
        }
    }
}

/// Frame times of the virtual clock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VirtualSchedule {
    period: f64,
    detector: f64,
}

/// Comparisons of virtual times allow this much relative rounding (k * P vs j * P + D).
const EPS: f64 = 1e-9;

impl VirtualSchedule {
    /// A schedule with an explicit detector time (seconds).
    pub fn new(fps: f64, detector_seconds: f64) -> Self {
        VirtualSchedule {
            period: 1.0 / fps,
            detector: detector_seconds.max(0.0),
        }
    }

    /// The sweep's schedule: `D = (skip + 1) / fps`.
    pub fn from_skip(fps: f64, skip: u32) -> Self {
        Self::new(fps, (skip as f64 + 1.0) / fps)
    }

    /// Frame period `P` in seconds.
    pub fn period(&self) -> f64 {
        self.period
    }

    /// Detector time `D` in seconds.
    pub fn detector_seconds(&self) -> f64 {
        self.detector
    }

    /// Time frame `k` is read.
    pub fn read_time(&self, k: usize) -> f64 {
        k as f64 * self.period
    }

    /// Whether time `a` is at or before time `b` (with rounding slack).
    pub fn at_or_before(a: f64, b: f64) -> bool {
        a <= b + EPS * b.abs().max(1.0)
    }

    /// The first frame read at or after time `t`.
    pub fn arrival_frame(&self, t: f64) -> usize {
        let k = (t / self.period - EPS).ceil().max(0.0) as usize;
        // Guard against the rounding of the division in both directions.
        if k > 0 && Self::at_or_before(t, self.read_time(k - 1)) {
            k - 1
        } else {
            k
        }
    }
}

/// The virtual detector: one job in flight, at most one pending offer (the newest wins), answers usable at
/// `start + D`. The same policy the real-time worker follows with its one-slot mailbox.
#[derive(Debug, Clone)]
pub struct DetectorSim {
    detector: f64,
    in_flight: Option<(usize, f64)>,
    pending: Option<usize>,
}

impl DetectorSim {
    /// A free detector taking `detector_seconds` per frame.
    pub fn new(detector_seconds: f64) -> Self {
        DetectorSim {
            detector: detector_seconds,
            in_flight: None,
            pending: None,
        }
    }

    /// Advances to time `t`: every job finished at or before `t` is appended to `finished` (frame, finish
    /// time); a pending offer is started when the job before it finishes and appended to `started`.
    pub fn poll(&mut self, t: f64, finished: &mut Vec<(usize, f64)>, started: &mut Vec<usize>) {
        while let Some((frame, start)) = self.in_flight {
            let done = start + self.detector;
            if !VirtualSchedule::at_or_before(done, t) {
                break;
            }
            finished.push((frame, done));
            self.in_flight = self.pending.take().map(|p| {
                started.push(p);
                (p, done)
            });
        }
    }

    /// Offers frame `k`, read at `t` (after [`DetectorSim::poll`] for `t`). The detector takes it at once
    /// when free; otherwise it waits, replacing any older waiting offer, which is returned (the detector
    /// will never take that frame).
    pub fn offer(&mut self, k: usize, t: f64) -> Option<usize> {
        if self.in_flight.is_none() {
            self.in_flight = Some((k, t));
            None
        } else {
            self.pending.replace(k)
        }
    }

    /// Whether a job is running or waiting.
    pub fn busy(&self) -> bool {
        self.in_flight.is_some() || self.pending.is_some()
    }

    /// Finishes every remaining job (end of the sequence), appending them to `finished`/`started`.
    pub fn drain(&mut self, finished: &mut Vec<(usize, f64)>, started: &mut Vec<usize>) {
        self.poll(f64::INFINITY, finished, started);
    }
}

/// Adaptive key frames: which frames the detector is offered when its time per frame leaves room to
/// choose. With `max_skip` above the run's skip, a frame is offered once `max_skip + 1` frames have
/// passed since the last offer, or earlier (never before `skip + 1` frames) as soon as some track has
/// moved more than `drift` times its box's shorter side since the last offered frame: the detector is
/// spent where the flow has the most to carry, and saved while the scene is still. Measured against fixed
/// strides with as many inferences, it is no better outside single-target clips (`docs/lookback.md`), so
/// it is off by default.
///
/// ```
/// use kestrel::lookback::{KeyFrameParams, KeyFrames};
/// let p = KeyFrameParams { max_skip: 5, drift: 0.25 };
/// let mut keys = KeyFrames::new(1, &p);
/// // A still scene: every 6th frame.
/// let still: Vec<usize> = (0..13).filter(|&k| keys.offer(k, |_| 0.0)).collect();
/// assert_eq!(still, [0, 6, 12]);
/// // Fast motion: every 2nd frame (the skip is the shortest gap).
/// let mut keys = KeyFrames::new(1, &p);
/// let fast: Vec<usize> = (0..7).filter(|&k| keys.offer(k, |_| 1.0)).collect();
/// assert_eq!(fast, [0, 2, 4, 6]);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KeyFrameParams {
    /// The longest skip between two offers; at most the run's skip (the default, 0): a fixed stride of
    /// `skip + 1` frames.
    pub max_skip: u32,
    /// Offer early once a track has moved this fraction of its box's shorter side since the last offer.
    pub drift: f64,
}

impl Default for KeyFrameParams {
    fn default() -> Self {
        KeyFrameParams {
            max_skip: 0,
            drift: 0.25,
        }
    }
}

/// The frame loop's choice of the frames offered to the detector (both clocks): a fixed stride, or
/// adaptive key frames ([`KeyFrameParams`]).
#[derive(Debug, Clone)]
pub struct KeyFrames {
    min_gap: usize,
    max_gap: usize,
    drift: f64,
    last: Option<usize>,
}

impl KeyFrames {
    /// The policy of a run at `skip`.
    pub fn new(skip: u32, p: &KeyFrameParams) -> Self {
        let min_gap = skip as usize + 1;
        KeyFrames {
            min_gap,
            max_gap: min_gap.max(p.max_skip as usize + 1),
            drift: p.drift,
            last: None,
        }
    }

    /// Whether frame `k` (frames come in order) is offered; `drift_since(j)` is the tracks' largest
    /// motion since frame `j` relative to their size ([`crate::lookback::Engine::drift_since`]), asked
    /// only when the answer matters.
    pub fn offer(&mut self, k: usize, drift_since: impl FnOnce(usize) -> f64) -> bool {
        let offer = match self.last {
            None => true,
            Some(last) => {
                let gap = k.saturating_sub(last);
                gap >= self.max_gap || (gap >= self.min_gap && drift_since(last) > self.drift)
            }
        };
        if offer {
            self.last = Some(k);
        }
        offer
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Replays the virtual detector over `frames` frames with the sweep's D and returns, for each frame
    /// the detector took, the frame its answer arrives at.
    fn replay(fps: f64, skip: u32, frames: usize) -> Vec<(usize, usize)> {
        let sched = VirtualSchedule::from_skip(fps, skip);
        let mut sim = DetectorSim::new(sched.detector_seconds());
        let (mut fin, mut started) = (Vec::new(), Vec::new());
        let mut out = Vec::new();
        for k in 0..frames {
            let t = sched.read_time(k);
            fin.clear();
            sim.poll(t, &mut fin, &mut started);
            for &(j, _) in &fin {
                out.push((j, k));
            }
            if k % (skip as usize + 1) == 0 {
                sim.offer(k, t);
            }
        }
        out
    }

    #[test]
    fn skip_s_means_answer_at_j_plus_s_plus_1() {
        for fps in [30.0, 29.97, 10.0, 7.0] {
            for skip in 0..10u32 {
                let arrivals = replay(fps, skip, 120);
                let n = skip as usize + 1;
                assert!(!arrivals.is_empty());
                for (i, &(j, k)) in arrivals.iter().enumerate() {
                    assert_eq!(j, i * n, "fps {fps} skip {skip}: detector frames");
                    assert_eq!(k, j + n, "fps {fps} skip {skip}: arrival of {j}");
                }
            }
        }
    }

    #[test]
    fn slow_detector_takes_the_newest_offer() {
        // D = 2.5 frames, every frame offered: takes 0 (done 2.5 -> usable at 3), then the newest pending
        // offer at 2.5 is frame 2 (frame 1 was replaced), done at 5.0 -> usable at frame 5; by then frame
        // 4 is the newest offer (frame 5 is offered after the poll), so it starts at 5.0.
        let sched = VirtualSchedule::new(1.0, 2.5);
        let mut sim = DetectorSim::new(2.5);
        let (mut fin, mut started) = (Vec::new(), Vec::new());
        let (mut taken, mut withdrawn) = (vec![], vec![]);
        for k in 0..8 {
            let t = sched.read_time(k);
            let before = fin.len();
            sim.poll(t, &mut fin, &mut started);
            for &(j, _) in &fin[before..] {
                taken.push((j, k));
            }
            withdrawn.extend(sim.offer(k, t));
        }
        assert_eq!(&taken[..2], &[(0, 3), (2, 5)]);
        assert_eq!(started[..2], [2, 4]);
        // The offers replaced while they waited, which the detector never takes: 1 (by 2), 3 (by 4),
        // then 5 and 6 while frame 4 runs from 5.0 to 7.5.
        assert_eq!(withdrawn, [1, 3, 5, 6]);
    }

    #[test]
    fn arrival_frame_rounds_exactly() {
        let s = VirtualSchedule::new(29.97, 0.15);
        for k in 0..1000 {
            assert_eq!(s.arrival_frame(s.read_time(k)), k);
        }
        assert_eq!(s.arrival_frame(0.15), 5); // 0.15 * 29.97 = 4.4955 -> frame 5
    }
}
