//! The experiment runner: modes x skips, each run scored for latency and accuracy (YOLBO tables 1-4 and
//! Fig. 7), written as `{"runs": [{"mode", "skip", "clock", "latency_ms_mean", "latency_ms_p99",
//! "latency_ms_max", "iou_tp", "ncd_tp", "fps", "hota", "idf1", "mota", "detector_errors", "inferences",
//! "frames_read", "frames_answered", "detector_faults", "detector_status", "coasting_track_frames",
//! "detector": {...}}]}` (fractions; `null` where a figure does not apply; [`RunSummary`]).
//!
//! Accuracy against a single-target OTB ground truth: per frame, the output box with the best IoU
//! against the target ([`crate::eval::otb::best_iou_box`]); IoU TP = frames with IoU > 0.5; NCD TP = frames
//! whose normalised centroid drift is under a threshold that, as in the papers, gives the reference run
//! (every-frame at skip 0 when swept, else the first run) as many NCD TPs as IoU TPs. Multi-object scores
//! (HOTA / MOTA / IDF1, TrackEval-exact) against a MOTChallenge ground truth, or — without one — against
//! the every-frame mode's tracks at skip 0, the papers' reference.

use super::clock::Clock;
use super::detectors::DetectorSource;
use super::faults::DetectorHealth;
use super::frames::PreparedFrames;
use super::mode::Mode;
use super::output::{RunOutput, latency_stats};
use super::params::{LookbackParams, RunConfig};
use super::real_time::run_real;
use super::virtual_clock::run_virtual;
use crate::error::{Error, Result};
use crate::eval::otb::{best_iou_box, evaluate_otb, ncd};
use crate::eval::{Benchmark, SequenceInput, evaluate_mot_sequence};
use crate::geometry::BBox;
use crate::io::mot::MotRow;
use rayon::prelude::*;
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;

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
    /// Frames the run read.
    pub frames_read: usize,
    /// Frames the run answered (output tracks for): all it read, whatever the detector did.
    pub frames_answered: usize,
    /// Detector faults counted ([`DetectorHealth::faults`]: errors, panics, hangs, garbage answers, slow
    /// inferences).
    pub detector_faults: usize,
    /// `ok`, `recovered` or `lost` ([`DetectorHealth::status`]).
    pub detector_status: String,
    /// Track-frames output more than one detector stride (the longest gap between offered frames) past
    /// their last matched detection: coasting on motion.
    pub coasting_track_frames: usize,
    /// The faults by kind and the inference times.
    pub detector: DetectorHealth,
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

/// For every target of every frame (`targets[k]`: the target boxes of frame `k`), the output box of its
/// frame that overlaps it best ([`best_iou_box`]; `None` for a frame without output): the papers'
/// per-frame OTB reduction, applied to each target. Returns the targets and the boxes, flattened in the
/// same order.
pub(crate) fn best_boxes(out: &RunOutput, targets: &[Vec<BBox>]) -> (Vec<BBox>, Vec<Option<BBox>>) {
    let mut by_frame: Vec<&[crate::types::Track]> = vec![&[]; targets.len()];
    for f in &out.frames {
        if f.frame < targets.len() {
            by_frame[f.frame] = &f.tracks;
        }
    }
    let (mut gt, mut pred) = (Vec::new(), Vec::new());
    let mut cands = Vec::new();
    for (boxes, tracks) in targets.iter().zip(by_frame) {
        cands.clear();
        cands.extend(tracks.iter().map(|t| t.bbox));
        for b in boxes {
            gt.push(*b);
            pred.push(best_iou_box(b, &cands));
        }
    }
    (gt, pred)
}

/// The NCD threshold of a reference run, as the papers set it: the one that gives it as many NCD TPs as
/// it has IoU TPs.
pub(crate) fn reference_ncd_threshold(gt: &[BBox], pred: &[Option<BBox>]) -> f64 {
    let m = evaluate_otb(gt, pred, 0.0);
    calibrate_ncd(gt, pred, (m.iou_tp * m.frames as f64).round() as usize)
}

/// The NCD threshold that gives `iou_tp_count` NCD true positives (NCD strictly below it): the midpoint
/// between the `iou_tp_count`-th smallest NCD and the next; just above the `iou_tp_count`-th when no finite
/// NCD follows (every box with an output is counted); half the smallest NCD for a count of 0.
pub(crate) fn calibrate_ncd(gt: &[BBox], pred: &[Option<BBox>], iou_tp_count: usize) -> f64 {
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
        _ => lo + 1e-9,
    }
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
    let list = pairs(cfg);
    let configs: Vec<RunConfig> = list.iter().map(|&(m, s)| run_config(cfg, m, s)).collect();
    let outs: Vec<((Mode, u32), RunOutput)> = list
        .into_iter()
        .zip(run_prepared(prepared, &configs, progress)?)
        .map(|(k, r)| (k, r.output))
        .collect();
    let reference = if needs_reference(cfg) {
        Some(reference_run(cfg, &outs, || {
            let rc = run_config(cfg, Mode::EveryFrame, 0);
            let mut runs = run_prepared(prepared, &[rc], progress)?;
            Ok(runs.remove(0).output)
        })?)
    } else {
        None
    };
    score(cfg, &outs, reference.as_ref())
}

/// One run over prepared frames and the tracker's CPU time for it.
#[derive(Debug, Clone)]
pub struct TimedRun {
    /// What the run produced.
    pub output: RunOutput,
    /// CPU time of the run's thread in seconds (motion, association, bookkeeping: the frames were decoded
    /// and their pyramids built before), or its wall time where the CPU time cannot be read
    /// ([`thread_cpu_seconds`]).
    pub cpu_seconds: f64,
}

/// Every configuration (each under the virtual clock) over the same prepared frames and detections, in
/// parallel, each run on one thread; the results in the order of `configs`. `progress` is called after
/// each run.
pub fn run_prepared(
    prepared: &PreparedFrames,
    configs: &[RunConfig],
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<TimedRun>> {
    configs
        .par_iter()
        .map(|rc| {
            let mut frames = prepared;
            let mut det = prepared.detector();
            let (wall0, cpu0) = (Instant::now(), thread_cpu_seconds());
            let r = run_virtual(&mut frames, det.as_mut(), rc);
            // The run stays on this thread, so its CPU time is the tracker's own work.
            let cpu_seconds = match (cpu0, thread_cpu_seconds()) {
                (Some(a), Some(b)) => b - a,
                _ => wall0.elapsed().as_secs_f64(),
            };
            progress();
            r.map(|output| TimedRun {
                output,
                cpu_seconds,
            })
        })
        .collect()
}

/// CPU time (user + system) of the calling thread in seconds, from `/proc/thread-self/stat` (Linux; the
/// kernel reports it in USER_HZ = 100 ticks per second on every mainstream architecture). `None`
/// elsewhere. Unlike wall time it does not grow when other processes compete for the cores.
pub fn thread_cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/thread-self/stat").ok()?;
    // The command name (field 2) may contain spaces; the fields after its closing parenthesis are plain.
    let rest = &stat[stat.rfind(')')? + 1..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    // After the name: state is field 3, so utime (14) and stime (15) are at 11 and 12 here.
    let utime: f64 = f.get(11)?.parse().ok()?;
    let stime: f64 = f.get(12)?.parse().ok()?;
    Some((utime + stime) / 100.0)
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
    // One target per frame.
    let targets: Vec<Vec<BBox>> = match &cfg.gt {
        SweepGroundTruth::Otb(gt) => gt.iter().map(|b| vec![*b]).collect(),
        _ => Vec::new(),
    };
    if let SweepGroundTruth::Otb(_) = &cfg.gt {
        ncd_threshold = Some(match cfg.ncd {
            NcdThreshold::Fixed(t) => t,
            NcdThreshold::Calibrated => {
                let base = outs
                    .iter()
                    .find(|(k, _)| *k == (Mode::EveryFrame, 0))
                    .or_else(|| outs.first());
                match base {
                    Some((_, o)) => {
                        let (gt, pred) = best_boxes(o, &targets);
                        reference_ncd_threshold(&gt, &pred)
                    }
                    None => 0.2,
                }
            }
        });
    }
    // As ground truth, every reference box counts: flag (conf column) 1, class pedestrian (TrackEval
    // truncates the flag to an integer, so a detector score would mark the row "ignore").
    let ref_rows = reference.map(|r| {
        let mut rows = r.rows();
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
            frames_read: o.frames_read,
            frames_answered: o.frames.len(),
            detector_faults: o.detector.faults(),
            detector_status: o.detector.status().name().to_string(),
            coasting_track_frames: o
                .coasting(cfg.params.key_frames.max_skip.max(*skip) as usize + 1)
                .0,
            detector: o.detector.clone(),
        };
        let mot_gt: Option<(&[MotRow], Benchmark)> = match &cfg.gt {
            SweepGroundTruth::Otb(_) => {
                let (gt, pred) = best_boxes(o, &targets);
                let m = evaluate_otb(&gt, &pred, ncd_threshold.unwrap_or(0.2));
                row.iou_tp = Some(m.iou_tp);
                row.ncd_tp = Some(m.ncd_tp);
                None
            }
            SweepGroundTruth::Mot(rows) => Some((rows.as_slice(), Benchmark::Mot17)),
            SweepGroundTruth::None => ref_rows.as_deref().map(|r| (r, Benchmark::Mot15)),
        };
        if let Some((gt_rows, bench)) = mot_gt {
            let trk = o.rows();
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
    fn ncd_calibration_matches_counts() {
        let gt = vec![BBox::from_tlwh(0.0, 0.0, 10.0, 10.0); 4];
        // Centre offsets 0, 1, 2, 3 px -> NCD 0, 0.1, 0.2, 0.3 (x-axis only, w = 10).
        let pred: Vec<Option<BBox>> = (0..4)
            .map(|i| Some(BBox::from_tlwh(i as f64, 0.0, 10.0, 10.0)))
            .collect();
        let t = calibrate_ncd(&gt, &pred, 2);
        assert!((t - 0.15).abs() < 1e-12, "{t}");
        // All four: just above the largest.
        let t = calibrate_ncd(&gt, &pred, 4);
        assert!((t - (0.3 + 1e-9)).abs() < 1e-12, "{t}");
        // None: below the smallest (0 here).
        assert_eq!(calibrate_ncd(&gt, &pred, 0), 0.0);
        let m = evaluate_otb(&gt, &pred, calibrate_ncd(&gt, &pred, 3));
        assert_eq!(m.ncd_tp, 0.75);
    }

    #[test]
    fn thread_cpu_time_counts_work_not_sleep() {
        let Some(a) = thread_cpu_seconds() else {
            return;
        };
        std::thread::sleep(std::time::Duration::from_millis(100));
        let b = thread_cpu_seconds().unwrap();
        assert!(b - a < 0.05, "sleeping used {} s of CPU", b - a);
        let t = Instant::now();
        let mut x = 0u64;
        while t.elapsed().as_secs_f64() < 0.3 {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
        }
        std::hint::black_box(x);
        let c = thread_cpu_seconds().unwrap();
        // Spinning 0.3 s of wall time: at most 0.3 s of CPU, and most of it unless the machine is overloaded.
        assert!(c - b <= 0.32 && c - b > 0.0, "{}", c - b);
    }
}
