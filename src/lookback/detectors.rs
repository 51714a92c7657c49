//! Detector sources for the pipeline: a detection file of every frame, ground truth with seeded noise, or
//! (through the same trait) an ONNX detector.

use crate::error::{Error, Result};
use crate::geometry::BBox;
use crate::io::mot::{DetOptions, FrameDets, read_detections};
use crate::rng::SplitMix64;
use crate::types::Detection;
use std::path::Path;

/// Something that finds objects in a frame. The pipeline calls it from the detector thread (real clock) or
/// in the frame loop (virtual clock), on the frames the clock lets it take.
pub trait DetectorSource: Send {
    /// Detections of frame `frame_index` (0-based position in the frame folder). `image` is the decoded
    /// frame; sources that read a file of precomputed detections may ignore it.
    fn detect(&mut self, frame_index: usize, image: &image::RgbImage) -> Result<Vec<Detection>>;

    /// Whether [`DetectorSource::detect`] looks at the image (a file source does not, so the virtual
    /// clock can skip decoding colour for it).
    fn needs_image(&self) -> bool {
        true
    }
}

/// An ONNX detector run on the frame itself, as a pipeline detector: what `kestrel lookback --model` and
/// `kestrel track --tracker lookback` hand to the detector thread. (A wrapper rather than a second `detect`
/// on [`crate::detect::OnnxDetector`], whose own [`crate::detect::Detector::detect`] would then be
/// ambiguous.)
pub struct OnnxSource(pub crate::detect::OnnxDetector);

impl DetectorSource for OnnxSource {
    fn detect(&mut self, _frame_index: usize, image: &image::RgbImage) -> Result<Vec<Detection>> {
        let mut out = Vec::new();
        self.0.detect_into(image, &mut out)?;
        Ok(out)
    }
}

/// Detections read from a MOTChallenge detection file covering every frame; the clock decides when the
/// pipeline may see them. Frame `k` of the folder is file frame `k + first_frame` (1 by default).
#[derive(Debug, Clone)]
pub struct FileDetector {
    dets: FrameDets,
    first_frame: u32,
    min_score: f64,
}

impl FileDetector {
    /// A source over already-read detections.
    pub fn new(dets: FrameDets) -> Self {
        FileDetector {
            dets,
            first_frame: 1,
            min_score: f64::NEG_INFINITY,
        }
    }

    /// Reads `path` (invalid rows are errors naming file and line).
    pub fn from_file(path: &Path) -> Result<Self> {
        Ok(Self::new(read_detections(path, &DetOptions::default())?))
    }

    /// Folder frame `k` is file frame `k + first_frame` (default 1, MOTChallenge numbering).
    pub fn with_first_frame(mut self, first_frame: u32) -> Self {
        self.first_frame = first_frame;
        self
    }

    /// Drops detections scoring below `min_score`.
    pub fn with_min_score(mut self, min_score: f64) -> Self {
        self.min_score = min_score;
        self
    }

    /// How many detections no frame of a folder of `frames` frames asks for (those of file frames past
    /// the last folder frame), and the first and last file frames holding one of them (`(0, None)` when
    /// every detection is used). Commands report these rather than leave them out unsaid.
    ///
    /// ```
    /// use kestrel::io::mot::FrameDets;
    /// use kestrel::lookback::FileDetector;
    /// use kestrel::{BBox, Detection};
    /// let d = |f: u32| (f, Detection::new(BBox::from_tlwh(0.0, 0.0, 10.0, 10.0), 0.9));
    /// let det = FileDetector::new(FrameDets::from_detections(vec![d(1), d(2), d(5), d(5)]).unwrap());
    /// // Four folder frames are file frames 1..=4: frame 5's two detections are never asked for.
    /// assert_eq!(det.unused_past(4), (2, Some((5, 5))));
    /// assert_eq!(det.unused_past(2), (2, Some((5, 5))));
    /// assert_eq!(det.unused_past(1), (3, Some((2, 5))));
    /// assert_eq!(det.unused_past(5), (0, None));
    /// ```
    pub fn unused_past(&self, frames: usize) -> (usize, Option<(u32, u32)>) {
        let range = self.dets.frames();
        let first_unused = (frames as u64 + self.first_frame as u64).min(u32::MAX as u64) as u32;
        let (mut n, mut span) = (0, None);
        for f in first_unused.max(*range.start())..=*range.end() {
            let k = self.dets.get(f).len();
            if k > 0 {
                n += k;
                span = Some((span.map_or(f, |(a, _)| a), f));
            }
        }
        (n, span)
    }

    /// The detections of folder frame `frame_index` (no clock involved).
    pub fn frame(&self, frame_index: usize) -> Vec<Detection> {
        let f = frame_index as u32 + self.first_frame;
        self.dets
            .get(f)
            .iter()
            .filter(|d| d.score >= self.min_score)
            .cloned()
            .collect()
    }
}

impl DetectorSource for FileDetector {
    fn detect(&mut self, frame_index: usize, _image: &image::RgbImage) -> Result<Vec<Detection>> {
        Ok(self.frame(frame_index))
    }

    fn needs_image(&self) -> bool {
        false
    }
}

/// Noise model of [`SimulatedDetector`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimulatedParams {
    /// Standard deviation of centre and size noise, as a fraction of the box size.
    pub noise: f64,
    /// Probability that an object is missed in a frame.
    pub miss_rate: f64,
    /// Expected false positives per frame (a Bernoulli trial per slot of `max_false_positives`).
    pub false_positives: f64,
    /// At most this many false positives per frame.
    pub max_false_positives: usize,
    /// Seed; the noise of frame `k` depends only on `(seed, k)`, not on which frames were asked before.
    pub seed: u64,
}

impl Default for SimulatedParams {
    fn default() -> Self {
        SimulatedParams {
            noise: 0.03,
            miss_rate: 0.05,
            false_positives: 0.2,
            max_false_positives: 2,
            seed: 7,
        }
    }
}

/// Ground truth turned into detections with seeded noise, misses and false positives (for tests and for
/// sweeps without a detector).
#[derive(Debug, Clone)]
pub struct SimulatedDetector {
    frames: Vec<Vec<BBox>>,
    width: f64,
    height: f64,
    params: SimulatedParams,
}

impl SimulatedDetector {
    /// `frames[k]` holds the true boxes of folder frame `k`; false positives are drawn inside a
    /// `width x height` image.
    pub fn new(
        frames: Vec<Vec<BBox>>,
        width: f64,
        height: f64,
        params: SimulatedParams,
    ) -> Result<Self> {
        if !(0.0..=1.0).contains(&params.miss_rate)
            || params.noise < 0.0
            || params.false_positives < 0.0
        {
            return Err(Error::config(
                "simulated detector: miss rate must be in [0, 1], noise and false positives >= 0",
            ));
        }
        Ok(SimulatedDetector {
            frames,
            width,
            height,
            params,
        })
    }

    /// The simulated detections of frame `k` (deterministic).
    pub fn frame(&self, k: usize) -> Vec<Detection> {
        let mut rng =
            SplitMix64::new(self.params.seed ^ (k as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let mut out = Vec::new();
        let p = &self.params;
        for b in self.frames.get(k).map(Vec::as_slice).unwrap_or(&[]) {
            if rng.next_f64() < p.miss_rate {
                continue;
            }
            let [cx, cy, w, h] = b.cxcywh();
            let nb = BBox::from_cxcywh(
                cx + rng.normal() * p.noise * w,
                cy + rng.normal() * p.noise * h,
                (w * (1.0 + rng.normal() * p.noise)).max(1.0),
                (h * (1.0 + rng.normal() * p.noise)).max(1.0),
            );
            out.push(Detection::new(nb, 0.5 + 0.5 * rng.next_f64()));
        }
        if p.max_false_positives > 0 {
            let per_slot = (p.false_positives / p.max_false_positives as f64).min(1.0);
            for _ in 0..p.max_false_positives {
                if rng.next_f64() < per_slot {
                    let w = 16.0 + rng.next_f64() * 0.15 * self.width;
                    let h = 16.0 + rng.next_f64() * 0.25 * self.height;
                    let x = rng.next_f64() * (self.width - w).max(0.0);
                    let y = rng.next_f64() * (self.height - h).max(0.0);
                    out.push(Detection::new(
                        BBox::from_tlwh(x, y, w, h),
                        0.3 + 0.3 * rng.next_f64(),
                    ));
                }
            }
        }
        out
    }
}

impl DetectorSource for SimulatedDetector {
    fn detect(&mut self, frame_index: usize, _image: &image::RgbImage) -> Result<Vec<Detection>> {
        Ok(self.frame(frame_index))
    }

    fn needs_image(&self) -> bool {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simulated_is_deterministic_per_frame() {
        let gt: Vec<Vec<BBox>> = (0..20)
            .map(|k| vec![BBox::from_tlwh(10.0 + k as f64, 20.0, 30.0, 40.0)])
            .collect();
        let d =
            SimulatedDetector::new(gt.clone(), 320.0, 240.0, SimulatedParams::default()).unwrap();
        let a: Vec<_> = (0..20).map(|k| d.frame(k)).collect();
        let b: Vec<_> = (0..20).rev().map(|k| d.frame(k)).collect();
        for k in 0..20 {
            assert_eq!(a[k], b[19 - k]);
        }
        // No noise, no misses, no false positives: the ground truth comes back.
        let exact = SimulatedParams {
            noise: 0.0,
            miss_rate: 0.0,
            false_positives: 0.0,
            ..Default::default()
        };
        let d = SimulatedDetector::new(gt.clone(), 320.0, 240.0, exact).unwrap();
        assert_eq!(d.frame(3)[0].bbox, gt[3][0]);
        // Everything missed.
        let all_missed = SimulatedParams {
            miss_rate: 1.0,
            false_positives: 0.0,
            ..Default::default()
        };
        let d = SimulatedDetector::new(gt, 320.0, 240.0, all_missed).unwrap();
        assert!((0..20).all(|k| d.frame(k).is_empty()));
    }
}
