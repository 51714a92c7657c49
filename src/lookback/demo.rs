//! The end-to-end demo behind `kestrel demo`: a synthetic drone scene, a simulated slow detector, the
//! look-back pipeline and its baselines at several skips, scored; `viz::demo` draws its plots, preview and
//! report from the result.
//!
//! 1. A [`Scene`] is rendered into `<out>/sequence/` (MOTChallenge layout: `img1/`, `gt/gt.txt`,
//!    `seqinfo.ini`).
//! 2. A [`SimulatedDetector`] turns the ground truth into detections with seeded box noise, misses and
//!    false positives (objects less than `min_visibility` visible are not offered to it: a real detector
//!    misses them too). It takes `detector_ms` per frame.
//! 3. The rendered JPEG frames are decoded and their pyramids built once ([`PreparedFrames`]); then every
//!    (mode, skip) runs the look-back pipeline on those pixels under the virtual clock
//!    ([`run_prepared`], as a sweep does). At skip `s` the frames arrive as fast as the detector allows
//!    when it looks at every `(s + 1)`-th frame (`(s + 1) / D` frames per second, the papers' set-up),
//!    and its answer for frame `j` is usable from frame `j + s + 1`. `every-frame` waits for the detector
//!    on every frame, so it does not depend on the skip and runs once.
//! 4. Each run is scored: latency and FPS from the pipeline; IoU TP and NCD TP over every ground-truth
//!    box at least `min_visibility` visible, the boxes a detector can see (the best-overlapping output box
//!    per box, as the papers do per OTB frame, where frames with the target out of view carry no box; the
//!    NCD threshold calibrated so that the reference run, every-frame, has as many NCD as IoU TPs); HOTA,
//!    IDF1 and MOTA with the TrackEval-exact evaluator (MOT17 rules).
//! 5. The table, `results.json`, plots (PNG and SVG), an annotated side-by-side video and a
//!    self-contained `report.html` are written to `<out>` by `viz::demo::write_outputs`.

use super::clock::Clock;
use super::detectors::{SimulatedDetector, SimulatedParams};
use super::frames::PreparedFrames;
use super::mode::Mode;
use super::output::{RunOutput, latency_stats};
use super::params::{LookbackParams, RunConfig};
use super::sweep::{best_boxes, reference_ncd_threshold, run_prepared};
use crate::error::{Error, Result};
use crate::eval::otb::evaluate_otb;
use crate::eval::{Benchmark, SequenceInput, evaluate_mot_sequence};
use crate::geometry::BBox;
use crate::io::frames::list_images;
use crate::scene::{GtBox, Scene, SceneConfig, SceneSummary, write_scene};
use rayon::prelude::*;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Everything the demo does, with defaults sized to finish in well under a minute on two cores.
#[derive(Debug, Clone)]
pub struct DemoConfig {
    /// Output folder.
    pub out: PathBuf,
    /// The scene.
    pub scene: SceneConfig,
    /// Modes, in table order.
    pub modes: Vec<Mode>,
    /// Skips of the look-back modes (`lookback`, `lookback-plus`, `motion-off`).
    pub skips: Vec<u32>,
    /// Skips of the costlier baselines (`roi-every-frame`, `full-frame-flow`, `interp-delayed`).
    pub baseline_skips: Vec<u32>,
    /// Detector time D in milliseconds.
    pub detector_ms: f64,
    /// Noise, misses and false positives of the simulated detector.
    pub detector: SimulatedParams,
    /// Ground-truth boxes less visible than this are not offered to the simulated detector.
    pub min_visibility: f64,
    /// Tracker parameters shared by every mode.
    pub params: LookbackParams,
    /// The skip shown in the annotated preview (motion-off, look-back and look-back-plus side by side).
    pub preview_skip: u32,
    /// At most this many frames in the report's animated preview (evenly picked).
    pub preview_frames: usize,
    /// Width of one panel of the report's preview frames, in pixels.
    pub preview_width: u32,
    /// Write the annotated video (`preview.mp4`, or PNG frames without ffmpeg).
    pub video: bool,
}

impl DemoConfig {
    /// The full demo: 640x360, 150 frames, 8 objects, every mode; skips 0..=9 for the look-back modes and
    /// 0, 3, 6, 9 for the costlier baselines (so that it finishes in well under a minute on two cores).
    pub fn full(out: &Path) -> Self {
        DemoConfig {
            out: out.to_path_buf(),
            scene: SceneConfig {
                name: "kestrel-demo".into(),
                ..SceneConfig::default()
            },
            modes: Mode::ALL.to_vec(),
            skips: (0..=9).collect(),
            baseline_skips: vec![0, 3, 6, 9],
            detector_ms: 30.0,
            detector: SimulatedParams::default(),
            min_visibility: 0.3,
            params: LookbackParams::default(),
            preview_skip: 4,
            preview_frames: 75,
            preview_width: 480,
            video: true,
        }
    }

    /// A quick demo for tests: 256x144, 30 frames, 4 objects, three modes, skips 0, 2.
    pub fn small(out: &Path) -> Self {
        let mut c = DemoConfig::full(out);
        c.scene.width = 256;
        c.scene.height = 144;
        c.scene.frames = 30;
        c.scene.objects = 4;
        c.modes = vec![Mode::Lookback, Mode::MotionOff, Mode::EveryFrame];
        c.skips = vec![0, 2];
        c.baseline_skips = vec![0, 2];
        c.preview_skip = 2;
        c.preview_frames = 30;
        c.preview_width = 256;
        c
    }

    fn validate(&self) -> Result<()> {
        self.scene.validate()?;
        if self.modes.is_empty() || self.skips.is_empty() || self.baseline_skips.is_empty() {
            return Err(Error::config(
                "demo: at least one mode and one skip are needed",
            ));
        }
        if !(self.detector_ms.is_finite() && self.detector_ms > 0.0) {
            return Err(Error::config(format!(
                "demo: the detector time must be a positive number of ms, found {}",
                self.detector_ms
            )));
        }
        if !(0.0..=1.0).contains(&self.min_visibility) {
            return Err(Error::config("demo: min_visibility must be in [0, 1]"));
        }
        Ok(())
    }

    /// The skips a mode runs at: `every-frame` once (it ignores the skip), the costlier baselines at
    /// `baseline_skips`, the rest at `skips`.
    pub fn skips_of(&self, mode: Mode) -> Vec<u32> {
        match mode {
            Mode::EveryFrame => vec![0],
            Mode::RoiEveryFrame | Mode::FullFrameFlow | Mode::InterpDelayed => {
                self.baseline_skips.clone()
            }
            _ => self.skips.clone(),
        }
    }

    /// The runs of the sweep, modes outer.
    pub fn runs(&self) -> Vec<(Mode, u32)> {
        self.modes
            .iter()
            .flat_map(|&m| self.skips_of(m).into_iter().map(move |s| (m, s)))
            .collect()
    }
}

/// One row of the demo's table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DemoRun {
    /// Mode name.
    pub mode: String,
    /// Skip.
    pub skip: u32,
    /// Mean frame-read-to-output latency (ms): the wait for detector answers as the pipeline's virtual
    /// clock models it, plus the tracker's own measured compute per frame.
    pub latency_ms_mean: f64,
    /// 99th percentile of the same (nearest rank), ms.
    pub latency_ms_p99: f64,
    /// The modelled wait alone (mean, ms).
    pub wait_ms_mean: f64,
    /// Output frames per second.
    pub fps: f64,
    /// Fraction of visible ground-truth boxes whose best output box has IoU > 0.5.
    pub iou_tp: f64,
    /// Fraction of visible ground-truth boxes whose best output box has NCD under the threshold.
    pub ncd_tp: f64,
    /// Mean IoU of the best output box per ground-truth box.
    pub mean_iou: f64,
    /// HOTA (TrackEval-exact, MOT17 rules).
    pub hota: f64,
    /// IDF1.
    pub idf1: f64,
    /// MOTA.
    pub mota: f64,
    /// Detector answers the run used.
    pub detector_answers: usize,
    /// Measured tracker CPU time per frame on this machine (ms; motion and association; decoding and
    /// pyramids, shared by all runs, excluded).
    pub compute_ms_per_frame: f64,
}

/// Where the demo's outputs are.
#[derive(Debug, Clone, Serialize)]
pub struct DemoOutputs {
    /// The HTML report.
    pub report: PathBuf,
    /// The raw results.
    pub json: PathBuf,
    /// The sequence folder.
    pub sequence: PathBuf,
    /// Plot files.
    pub plots: Vec<PathBuf>,
    /// The annotated video (or its PNG frames folder), if written.
    pub video: Option<PathBuf>,
    /// Why the video is PNG frames (ffmpeg missing).
    pub video_notice: Option<String>,
}

/// Seconds spent in each stage.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct DemoTimings {
    /// Rendering and writing the scene.
    pub scene_s: f64,
    /// Decoding frames, building pyramids, running the detector.
    pub prepare_s: f64,
    /// All pipeline runs.
    pub runs_s: f64,
    /// Scoring.
    pub score_s: f64,
    /// Video, plots, report.
    pub outputs_s: f64,
    /// Everything.
    pub total_s: f64,
}

/// One panel of the annotated preview: a run at the preview skip.
#[derive(Debug, Clone)]
pub struct Preview {
    /// Its mode.
    pub mode: Mode,
    /// Its skip.
    pub skip: u32,
    /// What it output.
    pub output: RunOutput,
    /// Its measured tracker CPU time per frame (ms), added to the modelled latency shown on the panel.
    pub compute_ms_per_frame: f64,
}

/// What [`run_demo`] produced.
#[derive(Debug, Clone)]
pub struct DemoResult {
    /// The table, in run order.
    pub runs: Vec<DemoRun>,
    /// The calibrated NCD threshold.
    pub ncd_threshold: f64,
    /// The reference run the threshold was calibrated on.
    pub reference: String,
    /// The rendered scene.
    pub scene: SceneSummary,
    /// Its frame files, in order.
    pub frames: Vec<PathBuf>,
    /// Its ground truth, per frame.
    pub gt: Vec<Vec<GtBox>>,
    /// The preview's panels, left to right: what the stale answers alone give (motion-off, else
    /// every-frame), the published tracker and the improved one, each when its mode was run.
    pub previews: Vec<Preview>,
    /// Stage timings (`outputs_s` and `total_s` once the outputs are written).
    pub timings: DemoTimings,
    /// When the demo began.
    pub started: Instant,
}

/// Progress reporting from [`run_demo`] (the CLI shows bars; tests pass [`NoProgress`]).
pub trait DemoProgress: Sync {
    /// A stage with `total` steps begins.
    fn stage(&self, name: &str, total: u64);
    /// One step of the current stage is done.
    fn tick(&self);
}

/// Progress that shows nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoProgress;

impl DemoProgress for NoProgress {
    fn stage(&self, _name: &str, _total: u64) {}
    fn tick(&self) {}
}

/// The clock of a run at `skip`: frames as fast as a detector of `detector_ms` allows when it looks at
/// every `(skip + 1)`-th frame.
pub fn clock_for(skip: u32, detector_ms: f64) -> Clock {
    Clock::Virtual {
        fps: (skip as f64 + 1.0) * 1000.0 / detector_ms,
        detector_ms: Some(detector_ms),
    }
}

/// Runs the demo's scene, detector, runs and scores (see the module docs); writes the scene.
pub fn run_demo(cfg: &DemoConfig, progress: &dyn DemoProgress) -> Result<DemoResult> {
    cfg.validate()?;
    let t0 = Instant::now();
    let mut timings = DemoTimings::default();
    crate::io::atomic::create_output_dir(&cfg.out)?;

    // 1. The scene.
    let seq_dir = cfg.out.join("sequence");
    let scene = Scene::new(&cfg.scene)?;
    progress.stage("rendering the scene", cfg.scene.frames as u64);
    let summary = write_scene(&scene, &seq_dir, &|| progress.tick())?;
    let gt: Vec<Vec<GtBox>> = (0..scene.len()).map(|k| scene.gt(k)).collect();
    let gt_rows = scene.gt_rows();
    timings.scene_s = t0.elapsed().as_secs_f64();

    // 2. The simulated detector and the prepared frames (decoded from the files just written).
    let t = Instant::now();
    let det_input: Vec<Vec<BBox>> = gt
        .iter()
        .map(|f| {
            f.iter()
                .filter(|g| g.visibility >= cfg.min_visibility)
                .map(|g| g.bbox)
                .collect()
        })
        .collect();
    let mut detector = SimulatedDetector::new(
        det_input,
        cfg.scene.width as f64,
        cfg.scene.height as f64,
        cfg.detector,
    )?;
    let paths = list_images(&seq_dir.join("img1"))?;
    progress.stage("decoding frames", 1);
    let prepared = PreparedFrames::new(&paths, cfg.params.lk.max_level, &mut detector)?;
    progress.tick();
    timings.prepare_s = t.elapsed().as_secs_f64();

    // 3. Every run, in parallel over the prepared frames.
    let t = Instant::now();
    let pairs = cfg.runs();
    progress.stage("running modes x skips", pairs.len() as u64);
    let configs: Vec<RunConfig> = pairs
        .iter()
        .map(|&(mode, skip)| RunConfig {
            mode,
            skip,
            clock: clock_for(skip, cfg.detector_ms),
            params: cfg.params.clone(),
            frame_rate: cfg.scene.fps,
        })
        .collect();
    let outs: Vec<(RunOutput, f64)> = run_prepared(&prepared, &configs, &|| progress.tick())?
        .into_iter()
        .map(|r| {
            let compute = r.cpu_seconds * 1000.0 / r.output.frames.len().max(1) as f64;
            (r.output, compute)
        })
        .collect();
    timings.runs_s = t.elapsed().as_secs_f64();

    // 4. Scores, over the ground-truth boxes a detector can see.
    let t = Instant::now();
    let targets: Vec<Vec<BBox>> = gt
        .iter()
        .map(|f| {
            f.iter()
                .filter(|b| b.visibility > 0.0 && b.visibility >= cfg.min_visibility)
                .map(|b| b.bbox)
                .collect()
        })
        .collect();
    let ref_index = pairs
        .iter()
        .position(|&(m, _)| m == Mode::EveryFrame)
        .unwrap_or(0);
    let reference = format!(
        "{} at skip {}",
        pairs[ref_index].0.name(),
        pairs[ref_index].1
    );
    let ncd_threshold = {
        let (g, p) = best_boxes(&outs[ref_index].0, &targets);
        reference_ncd_threshold(&g, &p)
    };
    progress.stage("scoring", pairs.len() as u64);
    let runs: Vec<DemoRun> = pairs
        .par_iter()
        .zip(outs.par_iter())
        .map(|(&(mode, skip), (out, compute))| {
            let (g, p) = best_boxes(out, &targets);
            let otb = evaluate_otb(&g, &p, ncd_threshold);
            let rows = out.rows();
            let mot = evaluate_mot_sequence(
                &SequenceInput {
                    gt: &gt_rows,
                    tracker: &rows,
                    seq_length: cfg.scene.frames,
                },
                Benchmark::Mot17,
            )?;
            let (wait_mean, wait_p99, _) = latency_stats(&out.latency_ms);
            progress.tick();
            Ok(DemoRun {
                mode: mode.name().to_string(),
                skip,
                latency_ms_mean: wait_mean + compute,
                latency_ms_p99: wait_p99 + compute,
                wait_ms_mean: wait_mean,
                fps: out.fps,
                iou_tp: otb.iou_tp,
                ncd_tp: otb.ncd_tp,
                mean_iou: otb.mean_iou,
                hota: mot.hota(),
                idf1: mot.idf1(),
                mota: mot.mota(),
                detector_answers: out.detector_frames.len(),
                compute_ms_per_frame: *compute,
            })
        })
        .collect::<Result<_>>()?;
    timings.score_s = t.elapsed().as_secs_f64();

    // The preview at the preview skip: what the stale answers alone give, the published tracker, and
    // the improved one, side by side (each panel only when its mode was run).
    let find = |mode: Mode| {
        pairs
            .iter()
            .position(|&(m, s)| m == mode && (s == cfg.preview_skip || m == Mode::EveryFrame))
            .or_else(|| pairs.iter().position(|&(m, _)| m == mode))
    };
    let left = find(Mode::MotionOff).or_else(|| find(Mode::EveryFrame));
    let previews = [left, find(Mode::Lookback), find(Mode::LookbackPlus)]
        .into_iter()
        .flatten()
        .map(|i| Preview {
            mode: pairs[i].0,
            skip: pairs[i].1,
            output: outs[i].0.clone(),
            compute_ms_per_frame: outs[i].1,
        })
        .collect();
    Ok(DemoResult {
        runs,
        ncd_threshold,
        reference,
        scene: summary,
        frames: paths,
        gt,
        previews,
        timings,
        started: t0,
    })
}

/// The table as printed: one line per run.
pub fn table_text(result: &DemoResult) -> String {
    let mut s = format!(
        "{:<16} {:>4} {:>12} {:>9} {:>9} {:>9} {:>7} {:>7} {:>7} {:>10}\n",
        "mode",
        "skip",
        "latency(ms)",
        "IoU TP%",
        "NCD TP%",
        "FPS(Hz)",
        "HOTA%",
        "IDF1%",
        "MOTA%",
        "cpu ms/fr"
    );
    let mut prev = "";
    for r in &result.runs {
        if !prev.is_empty() && prev != r.mode {
            s.push('\n');
        }
        prev = &r.mode;
        s.push_str(&format!(
            "{:<16} {:>4} {:>12.2} {:>9.2} {:>9.2} {:>9.1} {:>7.2} {:>7.2} {:>7.2} {:>10.2}\n",
            r.mode,
            r.skip,
            r.latency_ms_mean,
            100.0 * r.iou_tp,
            100.0 * r.ncd_tp,
            r.fps,
            100.0 * r.hota,
            100.0 * r.idf1,
            100.0 * r.mota,
            r.compute_ms_per_frame
        ));
    }
    s
}

/// The document `results.json` holds: the scene, the detector, the clock, the NCD threshold, the table,
/// the stage times and where the outputs are.
pub fn results_json(cfg: &DemoConfig, r: &DemoResult, outputs: &DemoOutputs) -> serde_json::Value {
    serde_json::json!({
        "scene": {
            "config": cfg.scene,
            "dir": r.scene.dir,
            "objects": r.scene.objects,
            "gt_boxes": r.scene.gt_boxes,
            "occluded_boxes": r.scene.occluded_boxes,
            "hidden_boxes": r.scene.hidden_boxes,
        },
        "detector": {
            "detector_ms": cfg.detector_ms,
            "noise": cfg.detector.noise,
            "miss_rate": cfg.detector.miss_rate,
            "false_positives": cfg.detector.false_positives,
            "seed": cfg.detector.seed,
            "min_visibility": cfg.min_visibility,
        },
        "clock": "virtual: frames at (skip + 1) / D per second, answer for frame j usable at frame j + skip + 1",
        "ncd_threshold": r.ncd_threshold,
        "ncd_reference": r.reference,
        "runs": r.runs,
        "timings": r.timings,
        "outputs": outputs,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clocks_follow_the_detector() {
        match clock_for(4, 40.0) {
            Clock::Virtual { fps, detector_ms } => {
                assert_eq!(fps, 125.0);
                assert_eq!(detector_ms, Some(40.0));
            }
            _ => unreachable!(),
        }
    }

    #[test]
    fn every_frame_runs_once() {
        let c = DemoConfig::full(Path::new("x"));
        let runs = c.runs();
        assert_eq!(runs.len(), 3 * 10 + 3 * 4 + 1);
        assert_eq!(runs.iter().filter(|r| r.0 == Mode::EveryFrame).count(), 1);
        assert_eq!(c.skips_of(Mode::RoiEveryFrame), vec![0, 3, 6, 9]);
    }
}
