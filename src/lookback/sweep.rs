//! The experiment runner: modes x skips, each run scored for latency and accuracy (YOLBO tables 1-4 and
//! Fig. 7), written as `{"runs": [{"mode", "skip", "clock", "latency_ms_mean", "latency_ms_p99",
//! "latency_ms_max", "iou_tp", "ncd_tp", "fps", "hota", "idf1"}]}` (fractions; `null` where a figure
//! does not apply).
//!
//! Accuracy against a single-target OTB ground truth: per frame, the output box with the best IoU
//! against the target ([`crate::eval::otb::best_iou_box`]); IoU TP = frames with IoU > 0.5; NCD TP = frames
//! whose normalised centroid drift is under a threshold that, as in the papers, gives the reference run
//! (every-frame at skip 0 when swept, else the first run) as many NCD TPs as IoU TPs. Multi-object scores
//! (HOTA / MOTA / IDF1, TrackEval-exact) against a MOTChallenge ground truth, or — without one — against
//! the every-frame mode's tracks at skip 0, the papers' reference.

use super::Mode;
use super::clock::Clock;
use super::detectors::DetectorSource;
use super::params::LookbackParams;
use super::pipeline::{PreparedFrames, RunConfig, RunOutput, run_real, run_virtual};
use crate::error::{Error, Result};
use crate::eval::otb::{best_iou_box, evaluate_otb, ncd};
use crate::eval::{Benchmark, SequenceInput, evaluate_mot_sequence};
use crate::geometry::BBox;
use crate::io::mot::{MotRow, tracks_to_rows};
use rayon::prelude::*;
use serde::Serialize;
use std::path::PathBuf;

/// Ground truth a sweep scores against.
#[derive(Debug, Clone, Default)]
pub enum SweepGroundTruth {
    /// None: HOTA / IDF1 against every-frame at skip 0; no IoU / NCD TP.
    #[default]
    None,
    /// One target box per frame (OTB), already cut to the frames of the folder and 0-based.
    Otb(Vec<BBox>),
    /// MOTChallenge ground-truth rows (1-based frames).
    Mot(Vec<MotRow>),
}

/// How the NCD true-positive threshold is chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NcdThreshold {
    /// As in the papers: the threshold giving the reference run as many NCD TPs as IoU TPs.
    Calibrated,
    /// A fixed threshold.
    Fixed(f64),
}

/// What to sweep.
#[derive(Debug, Clone)]
pub struct SweepConfig {
    /// Modes, in table order.
    pub modes: Vec<Mode>,
    /// Skips.
    pub skips: Vec<u32>,
    /// Clock of every run (`Virtual { detector_ms: None, .. }`: D = (skip + 1) / fps).
    pub clock: Clock,
    /// Tracker parameters.
    pub params: LookbackParams,
    /// Source frame rate.
    pub frame_rate: f64,
    /// Ground truth.
    pub gt: SweepGroundTruth,
    /// NCD threshold.
    pub ncd: NcdThreshold,
}

/// One row of the results table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunSummary {
    /// Mode name.
    pub mode: String,
    /// Skip.
    pub skip: u32,
    /// `virtual` or `real`.
    pub clock: String,
    /// Mean frame-read-to-output latency, ms.
    pub latency_ms_mean: f64,
    /// 99th percentile latency (nearest rank), ms.
    pub latency_ms_p99: f64,
    /// Maximum latency, ms.
    pub latency_ms_max: f64,
    /// Fraction of frames whose best output box has IoU > 0.5 with the target (OTB ground truth).
    pub iou_tp: Option<f64>,
    /// Fraction of frames with NCD under the threshold (OTB ground truth).
    pub ncd_tp: Option<f64>,
    /// Output frames per second.
    pub fps: f64,
    /// HOTA (multi-object ground truth or every-frame reference).
    pub hota: Option<f64>,
    /// IDF1.
    pub idf1: Option<f64>,
    /// MOTA.
    pub mota: Option<f64>,
    /// Detector errors during the run.
    pub detector_errors: usize,
    /// Frames the detector answered (its inferences: the energy a skip, or adaptive key frames, save).
    pub inferences: usize,
}

/// A sweep's table and the threshold used for NCD.
#[derive(Debug, Clone)]
pub struct SweepResult {
    /// One row per (mode, skip), modes outer.
    pub runs: Vec<RunSummary>,
    /// The NCD threshold used (None without OTB ground truth).
    pub ncd_threshold: Option<f64>,
}

/// The JSON document of a sweep.
pub fn summaries_to_json(result: &SweepResult) -> serde_json::Value {
    serde_json::json!({
        "runs": result.runs,
        "ncd_threshold": result.ncd_threshold,
    })
}

/// `(mean, p99, max)` of per-frame latencies (p99 by nearest rank); zeros for an empty list.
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

/// Per-frame best box against a single target (frames past the output count as misses).
fn otb_predictions(out: &RunOutput, gt: &[BBox]) -> Vec<Option<BBox>> {
    let mut pred = vec![None; gt.len()];
    let mut cands = Vec::new();
    for f in &out.frames {
        if f.frame < gt.len() {
            cands.clear();
            cands.extend(f.tracks.iter().map(|t| t.bbox));
            pred[f.frame] = best_iou_box(&gt[f.frame], &cands);
        }
    }
    pred
}

/// The threshold that gives as many NCD TPs as `iou_tp_count` (midpoint between neighbouring values).
fn calibrate_ncd(gt: &[BBox], pred: &[Option<BBox>], iou_tp_count: usize) -> f64 {
    let mut v: Vec<f64> = gt
        .iter()
        .zip(pred)
        .map(|(g, p)| p.as_ref().map_or(f64::INFINITY, |p| ncd(p, g)))
        .collect();
    v.sort_unstable_by(|a, b| a.total_cmp(b));
    let c = iou_tp_count.min(v.len());
    if c == 0 {
        return v.first().copied().filter(|x| x.is_finite()).unwrap_or(0.0) * 0.5;
    }
    let lo = v[c - 1];
    match v.get(c) {
        Some(&hi) if hi.is_finite() => (lo + hi) / 2.0,
        _ => lo * 1.000_001 + 1e-12,
    }
}

fn rows_of(out: &RunOutput) -> Vec<MotRow> {
    let mut rows = Vec::new();
    for f in &out.frames {
        tracks_to_rows(f.frame as u32 + 1, &f.tracks, &mut rows);
    }
    rows
}

/// Runs a sweep over a folder of frames with one detector. Under the virtual clock every frame is decoded
/// once, its pyramid built once and the detector run once for the whole sweep, and the runs go in
/// parallel; under the real clock runs go one after another, each with its own detector thread, created
/// by `make_detector`.
pub fn sweep(
    frames: &[PathBuf],
    make_detector: &dyn Fn() -> Result<Box<dyn DetectorSource>>,
    cfg: &SweepConfig,
    progress: &(dyn Fn() + Sync),
) -> Result<SweepResult> {
    match cfg.clock {
        Clock::Virtual { .. } => {
            let mut det = make_detector()?;
            let prepared = PreparedFrames::new(frames, cfg.params.lk.max_level, det.as_mut())?;
            sweep_prepared(&prepared, cfg, progress)
        }
        Clock::Real { .. } => {
            let mut outs = Vec::new();
            for (mode, skip) in pairs(cfg) {
                let rc = run_config(cfg, mode, skip);
                outs.push(((mode, skip), run_real(frames, make_detector()?, &rc)?));
                progress();
            }
            let reference = if needs_reference(cfg) {
                Some(reference_run(cfg, &outs, || {
                    let rc = run_config(cfg, Mode::EveryFrame, 0);
                    run_real(frames, make_detector()?, &rc)
                })?)
            } else {
                None
            };
            score(cfg, &outs, reference.as_ref())
        }
    }
}

/// A virtual-clock sweep over prepared frames (what [`sweep`] does after decoding).
pub fn sweep_prepared(
    prepared: &PreparedFrames,
    cfg: &SweepConfig,
    progress: &(dyn Fn() + Sync),
) -> Result<SweepResult> {
    if !matches!(cfg.clock, Clock::Virtual { .. }) {
        return Err(Error::config("sweep_prepared runs the virtual clock only"));
    }
    let one = |mode: Mode, skip: u32| -> Result<RunOutput> {
        let rc = run_config(cfg, mode, skip);
        let mut frames = PreparedView(prepared);
        let mut det = prepared.detector();
        let r = run_virtual(&mut frames, det.as_mut(), &rc);
        progress();
        r
    };
    let list = pairs(cfg);
    let outs: Vec<((Mode, u32), RunOutput)> = list
        .par_iter()
        .map(|&(m, s)| one(m, s).map(|o| ((m, s), o)))
        .collect::<Result<_>>()?;
    let reference = if needs_reference(cfg) {
        Some(reference_run(cfg, &outs, || one(Mode::EveryFrame, 0))?)
    } else {
        None
    };
    score(cfg, &outs, reference.as_ref())
}

/// Borrowed view so parallel runs share one set of pyramids.
struct PreparedView<'a>(&'a PreparedFrames);

impl super::pipeline::PyramidHistory for PreparedView<'_> {
    fn get(&self, k: usize) -> Option<&crate::flow::Pyramid> {
        self.0.get(k)
    }
}

impl super::pipeline::FrameProvider for PreparedView<'_> {
    fn len(&self) -> usize {
        super::pipeline::FrameProvider::len(self.0)
    }
    fn load(&mut self, _k: usize) -> Result<()> {
        Ok(())
    }
    fn image(&self, _k: usize) -> Option<&image::RgbImage> {
        None
    }
}

fn pairs(cfg: &SweepConfig) -> Vec<(Mode, u32)> {
    cfg.modes
        .iter()
        .flat_map(|&m| cfg.skips.iter().map(move |&s| (m, s)))
        .collect()
}

fn run_config(cfg: &SweepConfig, mode: Mode, skip: u32) -> RunConfig {
    RunConfig {
        mode,
        skip,
        clock: cfg.clock,
        params: cfg.params.clone(),
        frame_rate: cfg.frame_rate,
    }
}

fn needs_reference(cfg: &SweepConfig) -> bool {
    matches!(cfg.gt, SweepGroundTruth::None)
}

/// The every-frame run at skip 0, reused from the sweep when it is there.
fn reference_run(
    _cfg: &SweepConfig,
    outs: &[((Mode, u32), RunOutput)],
    run: impl FnOnce() -> Result<RunOutput>,
) -> Result<RunOutput> {
    if let Some((_, o)) = outs.iter().find(|(k, _)| *k == (Mode::EveryFrame, 0)) {
        return Ok(o.clone());
    }
    run()
}

fn score(
    cfg: &SweepConfig,
    outs: &[((Mode, u32), RunOutput)],
    reference: Option<&RunOutput>,
) -> Result<SweepResult> {
    // NCD threshold from the reference run (every-frame at skip 0 if swept, else the first run).
    let mut ncd_threshold = None;
    if let SweepGroundTruth::Otb(gt) = &cfg.gt {
        ncd_threshold = Some(match cfg.ncd {
            NcdThreshold::Fixed(t) => t,
            NcdThreshold::Calibrated => {
                let base = outs
                    .iter()
                    .find(|(k, _)| *k == (Mode::EveryFrame, 0))
                    .or_else(|| outs.first());
                match base {
                    Some((_, o)) => {
                        let pred = otb_predictions(o, gt);
                        let m = evaluate_otb(gt, &pred, 0.0);
                        let count = (m.iou_tp * gt.len() as f64).round() as usize;
                        calibrate_ncd(gt, &pred, count)
                    }
                    None => 0.2,
                }
            }
        });
    }
    // As ground truth, every reference box counts: flag (conf column) 1, class pedestrian (TrackEval
    // truncates the flag to an integer, so a detector score would mark the row "ignore").
    let ref_rows = reference.map(|r| {
        let mut rows = rows_of(r);
        for row in &mut rows {
            row.conf = 1.0;
            row.class = 1;
            row.visibility = 1.0;
        }
        rows
    });
    let seq_length = outs.iter().map(|(_, o)| o.frames.len()).max().unwrap_or(0) as u32;
    let mut runs = Vec::with_capacity(outs.len());
    for ((mode, skip), o) in outs {
        let (mean, p99, max) = latency_stats(&o.latency_ms);
        let mut row = RunSummary {
            mode: mode.name().to_string(),
            skip: *skip,
            clock: cfg.clock.name().to_string(),
            latency_ms_mean: mean,
            latency_ms_p99: p99,
            latency_ms_max: max,
            iou_tp: None,
            ncd_tp: None,
            fps: o.fps,
            hota: None,
            idf1: None,
            mota: None,
            detector_errors: o.detector_errors.len(),
            inferences: o.detector_frames.len(),
        };
        let mot_gt: Option<(&[MotRow], Benchmark)> = match &cfg.gt {
            SweepGroundTruth::Otb(gt) => {
                let pred = otb_predictions(o, gt);
                let m = evaluate_otb(gt, &pred, ncd_threshold.unwrap_or(0.2));
                row.iou_tp = Some(m.iou_tp);
                row.ncd_tp = Some(m.ncd_tp);
                None
            }
            SweepGroundTruth::Mot(rows) => Some((rows.as_slice(), Benchmark::Mot17)),
            SweepGroundTruth::None => ref_rows.as_deref().map(|r| (r, Benchmark::Mot15)),
        };
        if let Some((gt_rows, bench)) = mot_gt {
            let trk = rows_of(o);
            let seq_len = gt_rows
                .iter()
                .map(|r| r.frame)
                .max()
                .unwrap_or(0)
                .max(seq_length);
            let m = evaluate_mot_sequence(
                &SequenceInput {
                    gt: gt_rows,
                    tracker: &trk,
                    seq_length: seq_len,
                },
                bench,
            )?;
            row.hota = Some(m.hota());
            row.idf1 = Some(m.idf1());
            row.mota = Some(m.mota());
        }
        runs.push(row);
    }
    Ok(SweepResult {
        runs,
        ncd_threshold,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn latency_percentiles_by_hand() {
        let l: Vec<f64> = (1..=100).map(|x| x as f64).collect();
        assert_eq!(latency_stats(&l), (50.5, 99.0, 100.0));
        assert_eq!(latency_stats(&[3.0]), (3.0, 3.0, 3.0));
    }

    #[test]
    fn ncd_calibration_matches_counts() {
        let gt = vec![BBox::from_tlwh(0.0, 0.0, 10.0, 10.0); 4];
        // Centre offsets 0, 1, 2, 3 px -> NCD 0, 0.1, 0.2, 0.3 (x-axis only, w = 10).
        let pred: Vec<Option<BBox>> = (0..4)
            .map(|i| Some(BBox::from_tlwh(i as f64, 0.0, 10.0, 10.0)))
            .collect();
        let t = calibrate_ncd(&gt, &pred, 2);
        assert!((t - 0.15).abs() < 1e-12, "{t}");
        let t = calibrate_ncd(&gt, &pred, 4);
        assert!(t > 0.3 && t < 0.31);
    }
}
