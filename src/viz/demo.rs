//! The end-to-end demo behind `kestrel demo`: a synthetic drone scene, a simulated slow detector, the
//! look-back pipeline and its baselines at several skips, scored and reported.
//!
//! 1. A [`Scene`] is rendered into `<out>/sequence/` (MOTChallenge layout: `img1/`, `gt/gt.txt`,
//!    `seqinfo.ini`).
//! 2. A [`SimulatedDetector`] turns the ground truth into detections with seeded box noise, misses and
//!    false positives (objects less than `min_visibility` visible are not offered to it: a real detector
//!    misses them too). It takes `detector_ms` per frame.
//! 3. The rendered JPEG frames are decoded and their pyramids built once ([`PreparedFrames`]); then every
//!    (mode, skip) runs the look-back pipeline on those pixels under the virtual clock. At skip `s` the
//!    frames arrive as fast as the detector allows when it looks at every `(s + 1)`-th frame
//!    (`(s + 1) / D` frames per second, the papers' set-up), and its answer for frame `j` is usable from
//!    frame `j + s + 1`. `every-frame` waits for the detector on every frame, so it does not depend on the
//!    skip and runs once.
//! 4. Each run is scored: latency and FPS from the pipeline; IoU TP and NCD TP over every ground-truth
//!    box at least `min_visibility` visible, the boxes a detector can see (the best-overlapping output box
//!    per box, as the papers do per OTB frame, where frames with the target out of view carry no box; the NCD
//!    threshold calibrated so that the reference run, every-frame, has as many NCD as IoU TPs); HOTA,
//!    IDF1 and MOTA with the TrackEval-exact evaluator (MOT17 rules).
//! 5. The table, `results.json`, plots (PNG and SVG), an annotated side-by-side video and a
//!    self-contained `report.html` are written to `<out>`.

use crate::error::{Error, Result};
use crate::eval::otb::{best_iou_box, evaluate_otb, ncd};
use crate::eval::{Benchmark, SequenceInput, evaluate_mot_sequence};
use crate::geometry::BBox;
use crate::io::atomic::write_atomic_bytes;
use crate::io::frames::{list_images, load_rgb};
use crate::io::mot::{MotRow, tracks_to_rows};
use crate::lookback::{
    Clock, FrameProvider, LookbackParams, Mode, PreparedFrames, PyramidHistory, RunConfig,
    RunOutput, SimulatedDetector, SimulatedParams, run_virtual,
};
use crate::scene::{GtBox, Scene, SceneConfig, SceneSummary, write_scene};
use crate::viz::draw::{Annotator, draw_dashed_box};
use crate::viz::plot::{LinePlot, Plot, Series};
use crate::viz::report::{Animation, Block, Report, Table};
use crate::viz::video::{VideoOptions, VideoOutput, VideoWriter};
use image::{Rgb, RgbImage};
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
    /// Output paths.
    pub outputs: DemoOutputs,
    /// Stage timings.
    pub timings: DemoTimings,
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

/// A shared, read-only view of prepared frames so that runs can go in parallel.
struct View<'a>(&'a PreparedFrames);

impl PyramidHistory for View<'_> {
    fn get(&self, k: usize) -> Option<&crate::flow::Pyramid> {
        self.0.get(k)
    }
}

impl FrameProvider for View<'_> {
    fn len(&self) -> usize {
        FrameProvider::len(self.0)
    }
    fn load(&mut self, _k: usize) -> Result<()> {
        Ok(())
    }
    fn image(&self, _k: usize) -> Option<&RgbImage> {
        None
    }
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

/// The clock of a run at `skip`: frames as fast as a detector of `detector_ms` allows when it looks at
/// every `(skip + 1)`-th frame.
pub fn clock_for(skip: u32, detector_ms: f64) -> Clock {
    Clock::Virtual {
        fps: (skip as f64 + 1.0) * 1000.0 / detector_ms,
        detector_ms: Some(detector_ms),
    }
}

fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        0.0
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

fn p99(v: &[f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s[((0.99 * s.len() as f64).ceil() as usize).clamp(1, s.len()) - 1]
}

/// Per ground-truth box at least `min_visibility` visible, the best output box of its frame: the papers'
/// per-frame OTB reduction applied to every object. Returns the flattened ground truth and predictions.
pub fn per_box_predictions(
    gt: &[Vec<GtBox>],
    out: &RunOutput,
    min_visibility: f64,
) -> (Vec<BBox>, Vec<Option<BBox>>) {
    let mut by_frame: Vec<Vec<BBox>> = vec![Vec::new(); gt.len()];
    for f in &out.frames {
        if f.frame < gt.len() {
            by_frame[f.frame].extend(f.tracks.iter().map(|t| t.bbox));
        }
    }
    let (mut g, mut p) = (Vec::new(), Vec::new());
    for (k, boxes) in gt.iter().enumerate() {
        for b in boxes
            .iter()
            .filter(|b| b.visibility > 0.0 && b.visibility >= min_visibility)
        {
            g.push(b.bbox);
            p.push(best_iou_box(&b.bbox, &by_frame[k]));
        }
    }
    (g, p)
}

/// The NCD threshold giving `tp_count` NCD true positives (the midpoint between the `tp_count`-th and the
/// next smallest NCD), as the papers calibrate it on their skip-0 run.
pub fn calibrate_ncd(gt: &[BBox], pred: &[Option<BBox>], tp_count: usize) -> f64 {
    let mut v: Vec<f64> = gt
        .iter()
        .zip(pred)
        .map(|(g, p)| p.map_or(f64::INFINITY, |p| ncd(&p, g)))
        .collect();
    v.sort_by(f64::total_cmp);
    let c = tp_count.min(v.len());
    if c == 0 {
        return 0.0;
    }
    match v.get(c) {
        Some(&next) if next.is_finite() => (v[c - 1] + next) / 2.0,
        _ => v[c - 1] + 1e-9,
    }
}

fn rows_of(out: &RunOutput) -> Vec<MotRow> {
    let mut rows = Vec::new();
    for f in &out.frames {
        tracks_to_rows(f.frame as u32 + 1, &f.tracks, &mut rows);
    }
    rows
}

/// Runs the whole demo (see the module docs) and writes its outputs.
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
    let outs: Vec<(RunOutput, f64)> = pairs
        .par_iter()
        .map(|&(mode, skip)| {
            let rc = RunConfig {
                mode,
                skip,
                clock: clock_for(skip, cfg.detector_ms),
                params: cfg.params.clone(),
                frame_rate: cfg.scene.fps,
            };
            let mut view = View(&prepared);
            let mut det = prepared.detector();
            let (wall0, cpu0) = (Instant::now(), thread_cpu_seconds());
            let out = run_virtual(&mut view, det.as_mut(), &rc)?;
            // The run stays on this thread, so its CPU time is the tracker's own work.
            let secs = match (cpu0, thread_cpu_seconds()) {
                (Some(a), Some(b)) => b - a,
                _ => wall0.elapsed().as_secs_f64(),
            };
            let compute = secs * 1000.0 / out.frames.len().max(1) as f64;
            progress.tick();
            Ok((out, compute))
        })
        .collect::<Result<_>>()?;
    timings.runs_s = t.elapsed().as_secs_f64();

    // 4. Scores.
    let t = Instant::now();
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
        let (g, p) = per_box_predictions(&gt, &outs[ref_index].0, cfg.min_visibility);
        let m = evaluate_otb(&g, &p, 0.0);
        calibrate_ncd(&g, &p, (m.iou_tp * m.frames as f64).round() as usize)
    };
    progress.stage("scoring", pairs.len() as u64);
    let runs: Vec<DemoRun> = pairs
        .par_iter()
        .zip(outs.par_iter())
        .map(|(&(mode, skip), (out, compute))| {
            let (g, p) = per_box_predictions(&gt, out, cfg.min_visibility);
            let otb = evaluate_otb(&g, &p, ncd_threshold);
            let rows = rows_of(out);
            let mot = evaluate_mot_sequence(
                &SequenceInput {
                    gt: &gt_rows,
                    tracker: &rows,
                    seq_length: cfg.scene.frames,
                },
                Benchmark::Mot17,
            )?;
            progress.tick();
            Ok(DemoRun {
                mode: mode.name().to_string(),
                skip,
                latency_ms_mean: mean(&out.latency_ms) + compute,
                latency_ms_p99: p99(&out.latency_ms) + compute,
                wait_ms_mean: mean(&out.latency_ms),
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

    // 5. Outputs.
    let t = Instant::now();
    let plots_dir = cfg.out.join("plots");
    std::fs::create_dir_all(&plots_dir).map_err(|e| Error::io(&plots_dir, e))?;
    let plots = result_plots(cfg, &runs);
    let mut plot_files = Vec::new();
    let mut svgs = Vec::new();
    for (name, plot) in &plots {
        let png = plots_dir.join(format!("{name}.png"));
        let svg = plots_dir.join(format!("{name}.svg"));
        plot.write_png(&png, 800, 480)?;
        let text = plot.to_svg(800, 480)?;
        write_atomic_bytes(&svg, text.as_bytes())?;
        plot_files.push(png);
        plot_files.push(svg);
        svgs.push(text);
    }

    // The preview at the preview skip: what the stale answers alone give, the published tracker, and
    // the improved one, side by side (each panel only when its mode was run).
    let find = |mode: Mode| {
        pairs
            .iter()
            .position(|&(m, s)| m == mode && (s == cfg.preview_skip || m == Mode::EveryFrame))
            .or_else(|| pairs.iter().position(|&(m, _)| m == mode))
    };
    let left = find(Mode::MotionOff).or_else(|| find(Mode::EveryFrame));
    let panels: Vec<usize> = [left, find(Mode::Lookback), find(Mode::LookbackPlus)]
        .into_iter()
        .flatten()
        .collect();
    let panel_names: Vec<&str> = panels.iter().map(|&i| pairs[i].0.name()).collect();
    let mut video_path = None;
    let mut video_notice = None;
    let mut anim_frames = Vec::new();
    if !panels.is_empty() {
        let n = paths.len();
        let every = n.div_ceil(cfg.preview_frames.max(1)).max(1);
        let mut writer = if cfg.video {
            let w = cfg.scene.width * panels.len() as u32;
            let opts = VideoOptions {
                fps: cfg.scene.fps,
                ..VideoOptions::default()
            };
            let vw = VideoWriter::create(&cfg.out.join("preview.mp4"), w, cfg.scene.height, &opts)?;
            video_notice = vw.notice().map(str::to_string);
            Some(vw)
        } else {
            None
        };
        let mut annotators: Vec<Annotator> = panels
            .iter()
            .map(|_| Annotator::for_width(12, cfg.scene.width))
            .collect();
        let by_frame: Vec<Vec<Option<&crate::lookback::FrameOutput>>> = panels
            .iter()
            .map(|&i| {
                let mut v = vec![None; n];
                for f in &outs[i].0.frames {
                    if f.frame < n {
                        v[f.frame] = Some(f);
                    }
                }
                v
            })
            .collect();
        progress.stage("drawing the preview", n as u64);
        for (k, path) in paths.iter().enumerate() {
            let base = load_rgb(path)?;
            let mut canvas = RgbImage::new(cfg.scene.width * panels.len() as u32, cfg.scene.height);
            for (p, &run) in panels.iter().enumerate() {
                let mut img = base.clone();
                for g in &gt[k] {
                    draw_dashed_box(&mut img, &g.bbox, Rgb([255, 255, 255]));
                }
                let (mode, skip) = pairs[run];
                let f = by_frame[p][k];
                let tracks = f.map(|f| f.tracks.as_slice()).unwrap_or(&[]);
                let lines = vec![
                    format!("{} | skip {skip} | frame {}/{n}", mode.name(), k + 1),
                    format!(
                        "latency {:.1} ms | answers {} frames late",
                        f.map_or(0.0, |f| f.latency_ms) + outs[run].1,
                        skip + 1
                    ),
                ];
                annotators[p].annotate(&mut img, tracks, &lines);
                image::imageops::replace(&mut canvas, &img, (p as u32 * cfg.scene.width) as i64, 0);
            }
            if let Some(w) = writer.as_mut() {
                w.write_frame(&canvas)?;
            }
            if k % every == 0 {
                anim_frames.push(canvas);
            }
            progress.tick();
        }
        if let Some(w) = writer {
            video_path = Some(match w.finish()? {
                VideoOutput::Video { path, .. } => path,
                VideoOutput::Frames { dir, .. } => dir,
            });
        }
    }

    let json_path = cfg.out.join("results.json");
    let result = DemoResult {
        runs,
        ncd_threshold,
        reference,
        scene: summary,
        outputs: DemoOutputs {
            report: cfg.out.join("report.html"),
            json: json_path.clone(),
            sequence: seq_dir,
            plots: plot_files,
            video: video_path,
            video_notice,
        },
        timings,
    };
    let anim = if anim_frames.is_empty() {
        None
    } else {
        let fps = cfg.scene.fps / (paths.len().div_ceil(cfg.preview_frames.max(1)).max(1)) as f64;
        let caption = format!(
            "Left to right: {}. Ground truth dashed white; tracker boxes, ids and trails in each id's \
             colour.",
            panel_names.join(", ")
        );
        Some(Animation::from_frames(
            &caption,
            &anim_frames,
            fps,
            cfg.preview_width * panels.len() as u32,
            75,
        )?)
    };
    let mut result = result;
    result.timings.outputs_s = t.elapsed().as_secs_f64();
    result.timings.total_s = t0.elapsed().as_secs_f64();
    write_atomic_bytes(
        &json_path,
        serde_json::to_string_pretty(&results_json(cfg, &result))
            .unwrap_or_default()
            .as_bytes(),
    )?;
    build_report(cfg, &result, &plots, &svgs, anim).write(&result.outputs.report)?;
    Ok(result)
}

/// The plots of a result: latency, FPS, IoU TP, NCD TP and HOTA against the skip, one line per mode.
pub fn result_plots(cfg: &DemoConfig, runs: &[DemoRun]) -> Vec<(&'static str, Plot)> {
    let metric =
        |name: &'static str, title: &str, y: &str, f: &dyn Fn(&DemoRun) -> f64, pct: bool| {
            let mut series = Vec::new();
            for m in &cfg.modes {
                let mine: Vec<&DemoRun> = runs.iter().filter(|r| r.mode == m.name()).collect();
                let points: Vec<(f64, f64)> = if *m == Mode::EveryFrame {
                    // every-frame ignores the skip: drawn flat across the swept skips.
                    let mut all: Vec<u32> = cfg
                        .skips
                        .iter()
                        .chain(&cfg.baseline_skips)
                        .copied()
                        .collect();
                    all.sort_unstable();
                    all.dedup();
                    mine.first()
                        .map(|r| all.iter().map(|&s| (s as f64, f(r))).collect())
                        .unwrap_or_default()
                } else {
                    mine.iter().map(|r| (r.skip as f64, f(r))).collect()
                };
                series.push(Series {
                    name: m.name().to_string(),
                    points,
                });
            }
            (
                name,
                Plot::Line(LinePlot {
                    title: title.to_string(),
                    x_label: "skip (frames between detector looks)".into(),
                    y_label: y.to_string(),
                    series,
                    y_range: if pct { Some((0.0, 100.0)) } else { None },
                }),
            )
        };
    vec![
        metric(
            "latency",
            "Latency vs skip",
            "mean latency (ms)",
            &|r| r.latency_ms_mean,
            false,
        ),
        metric(
            "iou_tp",
            "IoU TP (IoU > 0.5) vs skip",
            "IoU TP (%)",
            &|r| 100.0 * r.iou_tp,
            true,
        ),
        metric(
            "ncd_tp",
            "NCD TP vs skip",
            "NCD TP (%)",
            &|r| 100.0 * r.ncd_tp,
            true,
        ),
        metric(
            "hota",
            "HOTA vs skip",
            "HOTA (%)",
            &|r| 100.0 * r.hota,
            true,
        ),
        metric("fps", "Output rate vs skip", "FPS (Hz)", &|r| r.fps, false),
    ]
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

fn results_json(cfg: &DemoConfig, r: &DemoResult) -> serde_json::Value {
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
        "outputs": r.outputs,
    })
}

fn pct(v: f64) -> String {
    format!("{:.2}", 100.0 * v)
}

/// The report page of a result.
pub fn build_report(
    cfg: &DemoConfig,
    r: &DemoResult,
    plots: &[(&'static str, Plot)],
    svgs: &[String],
    anim: Option<Animation>,
) -> Report {
    let mut rep = Report::new("kestrel demo: look-back tracking on a synthetic drone scene");
    rep.push(Block::Paragraph(format!(
        "A {}x{} scene of {} frames with {} moving objects ({} ground-truth boxes, {} partly hidden), seen by a \
         camera that pans and zooms. A simulated detector (ground truth with {:.0}% box noise, {:.0}% misses, \
         {:.1} false positives per frame) takes D = {} ms per frame. At skip s the detector looks at every \
         (s+1)-th frame and its answer arrives s+1 frames later; look-back marches the stale boxes to the \
         present with optical flow on the rendered pixels.",
        cfg.scene.width,
        cfg.scene.height,
        cfg.scene.frames,
        r.scene.objects,
        r.scene.gt_boxes,
        r.scene.occluded_boxes,
        100.0 * cfg.detector.noise,
        100.0 * cfg.detector.miss_rate,
        cfg.detector.false_positives,
        cfg.detector_ms
    )));
    if let Some(a) = anim {
        rep.push(Block::Heading(format!(
            "Preview at skip {}",
            cfg.preview_skip
        )));
        rep.push(Block::Animation(a));
    }
    rep.push(Block::Heading(
        "Latency and accuracy against the skip".into(),
    ));
    for ((name, _), svg) in plots.iter().zip(svgs) {
        rep.push(Block::Svg {
            caption: format!("plots/{name}.svg"),
            svg: svg.clone(),
        });
    }
    rep.push(Block::Heading("Results".into()));
    let rows = r
        .runs
        .iter()
        .map(|x| {
            vec![
                x.mode.clone(),
                x.skip.to_string(),
                format!("{:.2}", x.latency_ms_mean),
                format!("{:.2}", x.latency_ms_p99),
                pct(x.iou_tp),
                pct(x.ncd_tp),
                format!("{:.1}", x.fps),
                pct(x.hota),
                pct(x.idf1),
                pct(x.mota),
                x.detector_answers.to_string(),
                format!("{:.2}", x.compute_ms_per_frame),
            ]
        })
        .collect();
    rep.push(Block::Table(Table {
        caption: format!(
            "Per mode and skip. NCD TP threshold {:.4} (calibrated on {}: as many NCD as IoU TPs).",
            r.ncd_threshold, r.reference
        ),
        headers: [
            "mode",
            "skip",
            "latency (ms)",
            "p99 (ms)",
            "IoU TP (%)",
            "NCD TP (%)",
            "FPS (Hz)",
            "HOTA (%)",
            "IDF1 (%)",
            "MOTA (%)",
            "detector answers",
            "cpu ms/frame",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect(),
        rows,
        group_column: Some(0),
    }));
    rep.push(Block::Paragraph(
        "Latency: frame read to output under the virtual clock (waits for the detector; the tracker's own \
         compute is in the last column, measured on this machine with all runs sharing its cores). IoU TP / \
         NCD TP: per visible ground-truth box, the best-overlapping output box of its frame. HOTA / IDF1 / \
         MOTA: TrackEval-exact, MOT17 rules. See docs/demo.md."
            .into(),
    ));
    let mut links = vec![(
        "results.json (raw numbers)".to_string(),
        "results.json".to_string(),
    )];
    if let Some(v) = &r.outputs.video {
        let rel = v
            .strip_prefix(&cfg.out)
            .unwrap_or(v)
            .to_string_lossy()
            .into_owned();
        links.push((format!("annotated video ({rel})"), rel));
    }
    links.push((
        "the scene (MOTChallenge layout)".into(),
        "sequence/seqinfo.ini".into(),
    ));
    links.push(("ground truth".into(), "sequence/gt/gt.txt".into()));
    rep.push(Block::Heading("Files".into()));
    rep.push(Block::Links(links));
    rep.push(Block::Code(format!(
        "cargo run --release -- demo --out {}\n# stage times (s): scene {:.1}, decode {:.1}, runs {:.1}, scoring {:.1}, outputs {:.1}",
        cfg.out.display(),
        r.timings.scene_s,
        r.timings.prepare_s,
        r.timings.runs_s,
        r.timings.score_s,
        r.timings.outputs_s
    )));
    rep
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ncd_calibration_by_hand() {
        let gt = vec![BBox::from_tlwh(0.0, 0.0, 10.0, 10.0); 4];
        let pred: Vec<Option<BBox>> = (0..4)
            .map(|i| Some(BBox::from_tlwh(i as f64, 0.0, 10.0, 10.0)))
            .collect();
        // NCDs 0, 0.1, 0.2, 0.3: two TPs need a threshold between 0.1 and 0.2.
        assert!((calibrate_ncd(&gt, &pred, 2) - 0.15).abs() < 1e-12);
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
