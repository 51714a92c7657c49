//! What a run produces, under either clock: each frame's tracks with when the frame was read and when its
//! tracks were ready ([`FrameOutput`], handed to a run's callback as a [`FrameEvent`]), and the run's
//! totals ([`RunOutput`], [`latency_stats`]).

use super::faults::DetectorHealth;
use crate::io::mot::{MotRow, tracks_to_rows};
use crate::types::Track;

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
    /// Detector errors (`frame N: message`); the tracks coasted on motion through them. In real time
    /// also a panic, a hang, and a hung detector's late answer, each as a message.
    pub detector_errors: Vec<String>,
    /// Frames the run read from its source (every one is answered: `frames.len()` equals it).
    pub frames_read: usize,
    /// What the run saw of its detector: faults by kind, inference times, whether it was lost.
    pub detector: DetectorHealth,
}

/// One frame's output, handed to the `on_frame` callback of [`run_real_from`](super::run_real_from) the
/// moment it is ready (and of [`run_virtual_with`](super::run_virtual_with) as the virtual clock emits it).
///
/// Times are milliseconds since the run started: wall-clock in real time (from just before the first
/// frame was asked for), virtual under the virtual clock.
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
    /// images for them. Under the virtual clock, whatever the [`FrameProvider`](super::FrameProvider) still
    /// holds.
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

impl RunOutput {
    /// The tracks of every frame as MOTChallenge result rows (1-based frames, ready for
    /// `io::mot::write_results`).
    pub fn rows(&self) -> Vec<MotRow> {
        let mut rows = Vec::new();
        for f in &self.frames {
            tracks_to_rows(f.frame as u32 + 1, &f.tracks, &mut rows);
        }
        rows
    }

    /// Track-frames that went more than `stride` frames without a matched detection (coasting on
    /// motion past the detector's stride), and the most such tracks in one frame.
    pub fn coasting(&self, stride: usize) -> (usize, usize) {
        let (mut total, mut most) = (0, 0);
        for f in &self.frames {
            let n = f
                .tracks
                .iter()
                .filter(|t| t.time_since_update as usize > stride)
                .count();
            total += n;
            most = most.max(n);
        }
        (total, most)
    }

    /// Puts the frames in frame order and sets the latencies, the wall time (the last output time) and
    /// the output rate (frames after the first over the time between the first and last outputs; `fps`
    /// when fewer than two frames came out). `out_times` are the output times in seconds, in output order.
    pub(crate) fn finish(&mut self, out_times: &[f64], fps: f64) {
        let out = self;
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
}

/// `(mean, p99, max)` of per-frame latencies; zeros for an empty list. The one latency summary of every
/// look-back figure (sweeps, the demo, `kestrel bench lookback`, `kestrel track --video`).
///
/// The 99th percentile is the nearest rank: the smallest latency that at least 99 % of the frames do not
/// exceed, `sorted[ceil(0.99 n) - 1]`. It is always a latency some frame had (no interpolation between two
/// frames' latencies), so a p99 equal to the maximum says that a frame in a hundred or more took that long;
/// it is the convention of every figure docs/lookback.md and docs/demo.md quote.
///
/// ```
/// let l: Vec<f64> = (1..=200).map(f64::from).collect();
/// assert_eq!(kestrel::lookback::latency_stats(&l), (100.5, 198.0, 200.0));
/// ```
pub fn latency_stats(l: &[f64]) -> (f64, f64, f64) {
    if l.is_empty() {
        return (0.0, 0.0, 0.0);
    }
    let mean = l.iter().sum::<f64>() / l.len() as f64;
    let mut s = l.to_vec();
    s.sort_unstable_by(|a, b| a.total_cmp(b));
    let rank = ((0.99 * s.len() as f64).ceil() as usize).clamp(1, s.len());
    (mean, s[rank - 1], s[s.len() - 1])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn latency_percentiles_by_hand() {
        let l: Vec<f64> = (1..=100).map(|x| x as f64).collect();
        assert_eq!(latency_stats(&l), (50.5, 99.0, 100.0));
        assert_eq!(latency_stats(&[3.0]), (3.0, 3.0, 3.0));
        // 150 frames: rank ceil(148.5) = 149, the second largest.
        let l: Vec<f64> = (1..=150).rev().map(|x| x as f64).collect();
        assert_eq!(latency_stats(&l).1, 149.0);
        assert_eq!(latency_stats(&[]), (0.0, 0.0, 0.0));
    }
}
