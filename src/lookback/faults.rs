//! Detector faults: injecting them ([`Fault`], [`FaultyDetector`], for tests and demos), keeping bad boxes
//! out of the tracks ([`sanitize_detections`]), and what a real-time run saw of its detector
//! ([`DetectorHealth`]).
//!
//! A fault injector wraps any [`DetectorSource`]: the pipeline cannot tell it from a detector that really
//! fails, so what a run reports about it is what it would report about a real one. The kinds:
//!
//! | kind | grammar | what the detector does |
//! |---|---|---|
//! | error | `error:P` | an inference returns an error with probability `P` (seeded, per frame) |
//! | panic | `panic:J` | inference `J` panics (inferences are counted from 1) |
//! | hang | `hang:J` | inference `J` never returns |
//! | slow | `slow:F:J-K` | inferences `J..=K` take `F` times as long |
//! | garbage | `garbage:P` | an answer holds boxes with NaN, negative sizes or outside the image, probability `P` |
//!
//! ```
//! use kestrel::lookback::Fault;
//! let f: Fault = "slow:10:5-8".parse().unwrap();
//! assert_eq!(f, Fault::Slow { factor: 10.0, first: 5, last: 8 });
//! assert_eq!(f.to_string(), "slow:10:5-8");
//! assert!(!f.loses_detector() && Fault::Hang { inference: 3 }.loses_detector());
//! let e = "panic:0".parse::<Fault>().unwrap_err().to_string();
//! assert!(e.contains("inferences are counted from 1"), "{e}");
//! ```

use super::detectors::DetectorSource;
use crate::error::{Error, Result};
use crate::geometry::BBox;
use crate::scene::SplitMix64;
use crate::types::Detection;
use serde::Serialize;
use std::fmt;
use std::str::FromStr;
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

/// A fault to inject into a detector (grammar in the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fault {
    /// An inference fails with this probability (decided per frame from the seed).
    Error {
        /// Probability in `[0, 1]`.
        probability: f64,
    },
    /// This inference (1-based) panics.
    Panic {
        /// The inference, counted from 1.
        inference: u64,
    },
    /// This inference (1-based) never returns.
    Hang {
        /// The inference, counted from 1.
        inference: u64,
    },
    /// Inferences `first..=last` (1-based) take `factor` times as long.
    Slow {
        /// How many times as long (at least 1).
        factor: f64,
        /// First slowed inference, counted from 1.
        first: u64,
        /// Last slowed inference.
        last: u64,
    },
    /// An answer is corrupted with this probability (decided per frame from the seed).
    Garbage {
        /// Probability in `[0, 1]`.
        probability: f64,
    },
}

impl Fault {
    /// Whether the pipeline loses the detector to this fault (it panics or hangs) rather than sees it
    /// recover.
    pub fn loses_detector(&self) -> bool {
        matches!(self, Fault::Panic { .. } | Fault::Hang { .. })
    }
}

impl fmt::Display for Fault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Fault::Error { probability } => write!(f, "error:{probability}"),
            Fault::Panic { inference } => write!(f, "panic:{inference}"),
            Fault::Hang { inference } => write!(f, "hang:{inference}"),
            Fault::Slow {
                factor,
                first,
                last,
            } => write!(f, "slow:{factor}:{first}-{last}"),
            Fault::Garbage { probability } => write!(f, "garbage:{probability}"),
        }
    }
}

const GRAMMAR: &str = "error:P, panic:J, hang:J, slow:F:J-K or garbage:P";

fn probability(kind: &str, v: &str) -> Result<f64> {
    match v.trim().parse::<f64>() {
        Ok(p) if (0.0..=1.0).contains(&p) => Ok(p),
        _ => Err(Error::config(format!(
            "fault {kind}:{v}: expected a probability in [0, 1], found {v:?}"
        ))),
    }
}

fn inference(kind: &str, v: &str) -> Result<u64> {
    match v.trim().parse::<u64>() {
        Ok(j) if j >= 1 => Ok(j),
        _ => Err(Error::config(format!(
            "fault {kind}: expected an inference number 1, 2, ... (inferences are counted from 1), \
             found {v:?}"
        ))),
    }
}

impl FromStr for Fault {
    type Err = Error;

    fn from_str(s: &str) -> Result<Fault> {
        let (kind, rest) = s
            .split_once(':')
            .ok_or_else(|| Error::config(format!("fault {s:?}: expected one of {GRAMMAR}")))?;
        match kind {
            "error" => Ok(Fault::Error {
                probability: probability(kind, rest)?,
            }),
            "garbage" => Ok(Fault::Garbage {
                probability: probability(kind, rest)?,
            }),
            "panic" => Ok(Fault::Panic {
                inference: inference(s, rest)?,
            }),
            "hang" => Ok(Fault::Hang {
                inference: inference(s, rest)?,
            }),
            "slow" => {
                let bad = || {
                    Error::config(format!(
                        "fault {s:?}: expected slow:F:J-K (F >= 1 times as long, inferences J to K, \
                         counted from 1)"
                    ))
                };
                let (f, range) = rest.split_once(':').ok_or_else(bad)?;
                let (a, b) = range.split_once('-').ok_or_else(bad)?;
                let factor = f.trim().parse::<f64>().map_err(|_| bad())?;
                if !(factor.is_finite() && factor >= 1.0) {
                    return Err(bad());
                }
                let (first, last) = (inference(s, a)?, inference(s, b)?);
                if last < first {
                    return Err(Error::config(format!(
                        "fault {s:?}: the range {first}-{last} is empty (K must be at least J)"
                    )));
                }
                Ok(Fault::Slow {
                    factor,
                    first,
                    last,
                })
            }
            _ => Err(Error::config(format!(
                "fault {s:?}: unknown kind {kind:?}, expected one of {GRAMMAR}"
            ))),
        }
    }
}

/// The uniform draw in `[0, 1)` that decides whether an `error:P` or `garbage:P` fault hits `frame`
/// (it hits when the draw is below `P`): a function of the seed and the frame alone, so the frames hit
/// can be replayed from the frames the detector took.
pub fn fault_draw(seed: u64, frame: usize) -> f64 {
    SplitMix64::new(seed)
        .fork((frame as u64).wrapping_add(0x5EED))
        .next_f64()
}

/// What an injector has done so far (see [`FaultLog::injected`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Injected {
    /// Inferences asked of the injector.
    pub inferences: u64,
    /// Inferences turned into errors.
    pub errors: u64,
    /// Inferences that panicked.
    pub panics: u64,
    /// Inferences that hung (they return only once [`FaultLog::release_hangs`] is called).
    pub hangs: u64,
    /// Inferences slowed down.
    pub slowed: u64,
    /// Answers corrupted with garbage.
    pub garbage_answers: u64,
    /// Garbage boxes that no image can hold (NaN or infinite coordinates or score, a size of zero or
    /// less, entirely outside the image): the pipeline must drop every one.
    pub garbage_boxes: u64,
    /// Garbage boxes partly outside the image: the pipeline clips them.
    pub partly_outside: u64,
}

/// The log an injector shares with whoever made it: it outlives the detector (which a panicking or hung
/// detector thread takes with it), and it is where a hung inference waits.
#[derive(Debug, Default)]
pub struct FaultLog {
    injected: Mutex<Injected>,
    /// Set once the injector has been dropped (its thread ended).
    dropped: Mutex<bool>,
    released: Mutex<bool>,
    wake: Condvar,
}

impl FaultLog {
    /// A copy of the counts.
    pub fn injected(&self) -> Injected {
        *self.injected.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Whether the injector (and the detector it wraps) has been dropped: a detector thread that ended,
    /// also one that was left behind hung and then released, drops it.
    pub fn detector_dropped(&self) -> bool {
        *self.dropped.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Lets every hung inference (and every later one that would hang) return. Nothing in the pipeline
    /// calls this: a hung detector stays hung; tests call it to see what the pipeline does when a
    /// detector it left behind comes back.
    pub fn release_hangs(&self) {
        *self.released.lock().unwrap_or_else(|e| e.into_inner()) = true;
        self.wake.notify_all();
    }

    /// Waits, at most `timeout`, for the injector to be dropped; whether it was.
    pub fn wait_dropped(&self, timeout: Duration) -> bool {
        let end = Instant::now() + timeout;
        loop {
            if self.detector_dropped() {
                return true;
            }
            if Instant::now() >= end {
                return false;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    fn count(&self, f: impl FnOnce(&mut Injected)) {
        f(&mut self.injected.lock().unwrap_or_else(|e| e.into_inner()));
    }

    fn hang(&self) {
        let mut r = self.released.lock().unwrap_or_else(|e| e.into_inner());
        while !*r {
            r = self.wake.wait(r).unwrap_or_else(|e| e.into_inner());
        }
    }
}

/// A detector with a fault injected: it passes every call to the detector it wraps and fails as its
/// [`Fault`] says. Seeded: the frames an `error:P` or `garbage:P` fault hits depend only on the seed and
/// the frame ([`fault_draw`]), and the garbage of a frame only on the seed and the frame.
///
/// ```
/// use kestrel::lookback::{DetectorSource, Fault, FaultyDetector};
/// use kestrel::types::Detection;
/// struct Nothing;
/// impl DetectorSource for Nothing {
///     fn detect(&mut self, _k: usize, _img: &image::RgbImage) -> kestrel::Result<Vec<Detection>> {
///         Ok(Vec::new())
///     }
/// }
/// let mut d = FaultyDetector::new(Box::new(Nothing), Fault::Error { probability: 1.0 }, 7);
/// let log = d.log();
/// let img = image::RgbImage::new(0, 0);
/// assert!(d.detect(0, &img).is_err());
/// assert_eq!((log.injected().inferences, log.injected().errors), (1, 1));
/// ```
pub struct FaultyDetector {
    inner: Box<dyn DetectorSource>,
    fault: Fault,
    seed: u64,
    nominal: Duration,
    frame_size: Option<(f64, f64)>,
    count: u64,
    log: Arc<FaultLog>,
}

impl FaultyDetector {
    /// `inner` with `fault`, seeded by `seed`.
    pub fn new(inner: Box<dyn DetectorSource>, fault: Fault, seed: u64) -> Self {
        FaultyDetector {
            inner,
            fault,
            seed,
            nominal: Duration::ZERO,
            frame_size: None,
            count: 0,
            log: Arc::default(),
        }
    }

    /// The detector's nominal time per inference in ms (what the pipeline pads inferences to,
    /// [`Clock::Real`](super::clock::Clock::Real)'s `detector_ms`): a slowed inference takes `F` times
    /// the longer of this and the wrapped detector's own time.
    pub fn with_nominal_ms(mut self, ms: Option<f64>) -> Self {
        self.nominal = Duration::from_secs_f64(ms.unwrap_or(0.0).max(0.0) / 1000.0);
        self
    }

    /// The frame size, for garbage boxes past the right and bottom edges when the detector is handed no
    /// image (a detection file or a simulated detector); without it they lie past any image.
    pub fn with_frame_size(mut self, width: f64, height: f64) -> Self {
        self.frame_size = Some((width, height));
        self
    }

    /// The shared log of what was injected.
    pub fn log(&self) -> Arc<FaultLog> {
        self.log.clone()
    }

    fn hits(&self, probability: f64, frame: usize) -> bool {
        fault_draw(self.seed, frame) < probability
    }

    /// Corrupts `dets` (the wrapped detector's answer for `frame`): about half its boxes replaced by
    /// garbage, one to three garbage boxes added, and now and then a box partly outside the image.
    fn corrupt(&self, frame: usize, size: (f64, f64), dets: &mut Vec<Detection>) -> (u64, u64) {
        let mut rng = SplitMix64::new(self.seed).fork(frame as u64 ^ 0x6A4B_A6E5);
        let (w, h) = size;
        let garbage = |rng: &mut SplitMix64, d: &mut Detection| {
            let b = d.bbox;
            match rng.below(7) {
                0 => d.bbox.x1 = f64::NAN,
                1 => d.bbox.y2 = f64::INFINITY,
                2 => d.score = f64::NAN,
                // Negative sizes.
                3 => d.bbox = BBox::from_xyxy(b.x2, b.y1, b.x1 - 1.0, b.y2),
                4 => d.bbox = BBox::from_xyxy(b.x1, b.y2 + 1.0, b.x2, b.y1),
                // Entirely outside the image: left of it, below it.
                5 => d.bbox = BBox::from_tlwh(-200.0, b.y1, 50.0, 50.0),
                _ => d.bbox = BBox::from_tlwh(b.x1, h + 100.0, 40.0, 40.0),
            }
        };
        let mut n = 0u64;
        for d in dets.iter_mut() {
            if rng.next_f64() < 0.5 {
                garbage(&mut rng, d);
                n += 1;
            }
        }
        for _ in 0..1 + rng.below(3) {
            let mut d = Detection::new(BBox::from_tlwh(w * 0.25, h * 0.25, 30.0, 30.0), 0.9);
            garbage(&mut rng, &mut d);
            dets.push(d);
            n += 1;
        }
        let mut partly = 0;
        if rng.next_f64() < 0.5 {
            // Over the top-left corner: clipped to (0, 0)-(20, 20).
            dets.push(Detection::new(
                BBox::from_xyxy(-20.0, -20.0, 20.0, 20.0),
                0.8,
            ));
            partly = 1;
        }
        (n, partly)
    }
}

impl Drop for FaultyDetector {
    fn drop(&mut self) {
        *self.log.dropped.lock().unwrap_or_else(|e| e.into_inner()) = true;
    }
}

impl DetectorSource for FaultyDetector {
    fn detect(&mut self, frame: usize, image: &image::RgbImage) -> Result<Vec<Detection>> {
        self.count += 1;
        let i = self.count;
        self.log.count(|c| c.inferences += 1);
        match self.fault {
            Fault::Error { probability } if self.hits(probability, frame) => {
                self.log.count(|c| c.errors += 1);
                Err(Error::Other(format!(
                    "injected fault: inference {i} (frame {frame}) failed"
                )))
            }
            Fault::Panic { inference } if inference == i => {
                self.log.count(|c| c.panics += 1);
                panic!("injected fault: inference {i} (frame {frame}) panicked");
            }
            Fault::Hang { inference } if inference == i => {
                self.log.count(|c| c.hangs += 1);
                self.log.hang();
                self.inner.detect(frame, image)
            }
            Fault::Slow {
                factor,
                first,
                last,
            } if (first..=last).contains(&i) => {
                let t0 = Instant::now();
                let res = self.inner.detect(frame, image);
                let own = t0.elapsed();
                let target = own.max(self.nominal).mul_f64(factor);
                std::thread::sleep(target.saturating_sub(own));
                self.log.count(|c| c.slowed += 1);
                res
            }
            Fault::Garbage { probability } if self.hits(probability, frame) => {
                let mut dets = self.inner.detect(frame, image)?;
                let size = match (image.width(), self.frame_size) {
                    (0, Some(s)) => s,
                    (0, None) => (1e7, 1e7),
                    (w, _) => (w as f64, image.height() as f64),
                };
                let (n, partly) = self.corrupt(frame, size, &mut dets);
                self.log.count(|c| {
                    c.garbage_answers += 1;
                    c.garbage_boxes += n;
                    c.partly_outside += partly;
                });
                Ok(dets)
            }
            _ => self.inner.detect(frame, image),
        }
    }

    fn needs_image(&self) -> bool {
        self.inner.needs_image()
    }
}

/// Keeps an answer's boxes fit for the tracks: drops every detection with a NaN or infinite coordinate
/// or score, a width or height of zero or less, or no overlap with the `width x height` image, and clips
/// the rest to the image (as detectors' own post-processing does; a box partly outside is an object at
/// the edge, not a fault). Returns `(dropped, clipped)`.
///
/// ```
/// use kestrel::lookback::sanitize_detections;
/// use kestrel::{BBox, Detection};
/// let mut d = vec![
///     Detection::new(BBox::from_tlwh(10.0, 10.0, 20.0, 20.0), 0.9),   // kept
///     Detection::new(BBox::from_tlwh(f64::NAN, 10.0, 20.0, 20.0), 0.9), // dropped: NaN
///     Detection::new(BBox::from_xyxy(30.0, 10.0, 20.0, 40.0), 0.9),  // dropped: negative width
///     Detection::new(BBox::from_tlwh(700.0, 10.0, 20.0, 20.0), 0.9),  // dropped: outside a 640 x 480 image
///     Detection::new(BBox::from_xyxy(-5.0, 470.0, 15.0, 500.0), 0.9), // clipped
/// ];
/// assert_eq!(sanitize_detections(&mut d, 640.0, 480.0), (3, 1));
/// assert_eq!(d.len(), 2);
/// assert_eq!(d[1].bbox, BBox::from_xyxy(0.0, 470.0, 15.0, 480.0));
/// ```
pub fn sanitize_detections(dets: &mut Vec<Detection>, width: f64, height: f64) -> (usize, usize) {
    let before = dets.len();
    let mut clipped = 0;
    dets.retain_mut(|d| {
        let b = d.bbox;
        if !b.is_valid() || !d.score.is_finite() {
            return false;
        }
        if b.x2 <= 0.0 || b.y2 <= 0.0 || b.x1 >= width || b.y1 >= height {
            return false;
        }
        if b.x1 < 0.0 || b.y1 < 0.0 || b.x2 > width || b.y2 > height {
            d.bbox = b.clipped(width, height);
            clipped += 1;
        }
        true
    });
    (before - dets.len(), clipped)
}

/// How a run's detector fared.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum DetectorStatus {
    /// No fault.
    Ok,
    /// Faults, but the detector was still answering at the end.
    Recovered,
    /// It panicked, its thread died, or it was hung at the end of the run.
    Lost,
}

impl DetectorStatus {
    /// `ok`, `recovered` or `lost`.
    pub fn name(&self) -> &'static str {
        match self {
            DetectorStatus::Ok => "ok",
            DetectorStatus::Recovered => "recovered",
            DetectorStatus::Lost => "lost",
        }
    }
}

/// What a run saw of its detector: the faults by kind and the time its inferences took. Filled by the
/// real-time run (the detector thread); under the virtual clock only `inferences` and `errors` (a
/// detector there runs in the frame loop, and a panic in it ends the run).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct DetectorHealth {
    /// Answers received (errors included).
    pub inferences: usize,
    /// Answers that were errors.
    pub errors: usize,
    /// Inferences that panicked (the detector is lost: a panicked detector's state is not trusted).
    pub panics: usize,
    /// Inferences declared hung: running longer than the pipeline's limit (see
    /// [`run_real_from`](crate::lookback::run_real_from)). One that answers later is no longer hung.
    pub hangs: usize,
    /// Answers that held at least one box [`sanitize_detections`] dropped.
    pub garbage_answers: usize,
    /// Boxes dropped (NaN, infinite, zero or negative size, outside the image).
    pub boxes_dropped: usize,
    /// Boxes clipped to the image (not a fault).
    pub boxes_clipped: usize,
    /// Inferences that took more than 4 times the run's median inference time and 50 ms more (a busy
    /// machine can stretch a few; the other counts are exact).
    pub slow_inferences: usize,
    /// Median time of an inference, ms (`0` without one).
    pub inference_ms_median: f64,
    /// Longest inference that finished, ms.
    pub inference_ms_max: f64,
    /// The frame the detector was lost at (the inference that panicked or hung), if it was lost.
    pub lost_at_frame: Option<usize>,
    /// Whether the detector is lost.
    pub lost: bool,
}

impl DetectorHealth {
    /// Faults counted: errors, panics, hangs, garbage answers and slow inferences.
    pub fn faults(&self) -> usize {
        self.errors + self.panics + self.hangs + self.garbage_answers + self.slow_inferences
    }

    /// The detector's status at the end of the run.
    pub fn status(&self) -> DetectorStatus {
        if self.lost {
            DetectorStatus::Lost
        } else if self.faults() > 0 {
            DetectorStatus::Recovered
        } else {
            DetectorStatus::Ok
        }
    }

    /// Sets the timing figures from every finished inference's time (ms): median, maximum and the
    /// slow ones.
    pub fn set_timings(&mut self, inference_ms: &[f64]) {
        if inference_ms.is_empty() {
            return;
        }
        let mut s = inference_ms.to_vec();
        s.sort_unstable_by(f64::total_cmp);
        let median = s[s.len() / 2];
        self.inference_ms_median = median;
        self.inference_ms_max = s[s.len() - 1];
        self.slow_inferences = s
            .iter()
            .filter(|&&t| t > 4.0 * median && t > median + 50.0)
            .count();
    }

    /// One line for a person: the faults by kind, or `no detector faults`.
    pub fn describe(&self) -> String {
        let mut parts = Vec::new();
        for (n, what) in [
            (self.errors, "error(s)"),
            (self.panics, "panic(s)"),
            (self.hangs, "hang(s)"),
            (self.garbage_answers, "garbage answer(s)"),
            (self.slow_inferences, "slow inference(s)"),
        ] {
            if n > 0 {
                parts.push(format!("{n} {what}"));
            }
        }
        let mut s = if parts.is_empty() {
            "no detector faults".to_string()
        } else {
            format!("{} detector fault(s): {}", self.faults(), parts.join(", "))
        };
        if self.boxes_dropped + self.boxes_clipped > 0 {
            s += &format!(
                "; boxes dropped {}, clipped {}",
                self.boxes_dropped, self.boxes_clipped
            );
        }
        if let Some(f) = self.lost_at_frame.filter(|_| self.lost) {
            s += &format!("; detector lost at frame {f}");
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_kind_parses_and_prints_back() {
        for s in [
            "error:0.25",
            "panic:3",
            "hang:1",
            "slow:10:5-8",
            "slow:2.5:1-1",
            "garbage:1",
        ] {
            let f: Fault = s.parse().unwrap();
            assert_eq!(f.to_string(), s);
        }
        for (bad, says) in [
            ("error", "expected one of"),
            ("error:1.5", "probability in [0, 1]"),
            ("error:nan", "probability in [0, 1]"),
            ("hang:x", "counted from 1"),
            ("slow:0.5:1-2", "F >= 1"),
            ("slow:10:5", "slow:F:J-K"),
            ("slow:10:8-5", "is empty"),
            ("crash:1", "unknown kind \"crash\""),
        ] {
            let e = bad.parse::<Fault>().unwrap_err().to_string();
            assert!(e.contains(says), "{bad}: {e}");
        }
    }

    #[test]
    fn slow_median_and_count() {
        let mut h = DetectorHealth::default();
        h.set_timings(&[20.0, 21.0, 20.5, 200.0, 19.0, 201.0, 20.0]);
        assert_eq!(h.inference_ms_median, 20.5);
        assert_eq!(h.inference_ms_max, 201.0);
        assert_eq!(h.slow_inferences, 2);
        assert_eq!(h.status(), DetectorStatus::Recovered);
        // Microsecond inferences: jitter of tens of ms is not "slow".
        let mut h = DetectorHealth::default();
        h.set_timings(&[0.01, 0.02, 45.0, 0.01]);
        assert_eq!(h.slow_inferences, 0);
    }
}
