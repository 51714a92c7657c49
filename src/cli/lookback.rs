//! Look-back tracking: a slow detector thread and a fast motion thread, stale detections marched to the present.
//! `kestrel lookback`: the modes x skips experiment of the YOLBO paper (tables 1-4, Fig. 7).

use anyhow::Context;
use clap::ValueEnum;
use kestrel::geometry::BBox;
use kestrel::io::frames::list_images;
use kestrel::io::mot::{MotRow, read_rows};
use kestrel::lookback::{
    Clock, DetectorSource, FileDetector, LookbackParams, Mode, NcdThreshold, OnnxSource,
    SimulatedDetector, SimulatedParams, SweepConfig, SweepGroundTruth, SweepResult, parse_skips,
    summaries_to_json, sweep,
};
use std::path::{Path, PathBuf};

/// Which clock drives the runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ClockArg {
    /// Deterministic: frame k read at k/fps, the detector's answer for frame j usable from frame j+skip+1.
    Virtual,
    /// Wall clock: a detector thread beside the frame loop, measured latencies.
    Real,
}

/// Ground-truth formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum GtFormat {
    /// OTB `groundtruth_rect.txt`: one 1-based `x,y,w,h` per frame (single target).
    Otb,
    /// MOTChallenge `gt.txt` rows (multi-object).
    Mot,
}

/// The simulated detector's error model, shared by `kestrel lookback --sim-from-gt` and `kestrel demo`.
#[derive(Debug, Clone, clap::Args)]
pub struct SimArgs {
    /// Simulated detector: box noise as a fraction of the box size.
    #[arg(long, default_value_t = 0.03, value_parser = crate::cli::non_negative, allow_negative_numbers = true)]
    pub sim_noise: f64,
    /// Simulated detector: probability of missing an object in a frame.
    #[arg(long, default_value_t = 0.05, value_parser = crate::cli::fraction, allow_negative_numbers = true)]
    pub sim_miss: f64,
    /// Simulated detector: expected false positives per frame.
    #[arg(long, default_value_t = 0.2, value_parser = crate::cli::non_negative, allow_negative_numbers = true)]
    pub sim_fp: f64,
}

impl SimArgs {
    /// The library's parameters with these rates (other fields at their defaults).
    pub fn params(&self) -> SimulatedParams {
        SimulatedParams {
            noise: self.sim_noise,
            miss_rate: self.sim_miss,
            false_positives: self.sim_fp,
            ..SimulatedParams::default()
        }
    }
}

/// Flags of `kestrel lookback`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Folder of frames (.jpg/.png/.bmp), read in file-name order.
    #[arg(long, required_unless_present = "list_params")]
    pub frames: Option<PathBuf>,
    /// MOTChallenge detection file with the detector's boxes for every frame (frame 1 = first image).
    #[arg(long, conflicts_with = "sim_from_gt")]
    pub dets: Option<PathBuf>,
    /// An ONNX detector run on the frames (with --arch, and the other detector flags of `kestrel detect`).
    /// Virtual clock: it runs once on every frame before the sweep and the clock decides when each answer
    /// is seen (D from --det-ms, or (skip + 1) / fps); real clock: it runs in the detector thread, and
    /// latencies include its real inference time.
    #[command(flatten)]
    pub model: super::detect::ModelArgs,
    /// Simulated detector time in ms. Real clock: every inference is padded to this. Virtual clock: the
    /// detector time D (default: (skip + 1) / fps, so that skip s means "answer usable s + 1 frames later").
    #[arg(long, value_parser = crate::cli::detector_ms, allow_negative_numbers = true)]
    pub det_ms: Option<f64>,
    /// Use the ground truth with seeded noise, misses and false positives as the detector.
    #[arg(long, requires = "gt")]
    pub sim_from_gt: bool,
    /// Simulated-detector noise, misses and false positives.
    #[command(flatten)]
    pub sim: SimArgs,
    /// Simulated detector: seed.
    #[arg(long, default_value_t = 7)]
    pub sim_seed: u64,
    /// Skips to sweep: `0-9`, `0,2,4`, `0-3,8`.
    #[arg(long, default_value = "0-9")]
    pub skips: String,
    /// Modes: lookback, lookback-plus, motion-off, roi-every-frame, full-frame-flow, every-frame,
    /// interp-delayed (comma-separated).
    #[arg(
        long,
        default_value = "lookback,lookback-plus,motion-off,roi-every-frame,every-frame"
    )]
    pub modes: String,
    /// Ground truth: OTB single-target (IoU / NCD TP) or MOTChallenge (HOTA / MOTA / IDF1). Without it,
    /// HOTA / IDF1 are computed against the every-frame mode's tracks at skip 0.
    #[arg(long)]
    pub gt: Option<PathBuf>,
    /// Format of --gt.
    #[arg(long, value_enum, default_value_t = GtFormat::Otb)]
    pub gt_format: GtFormat,
    /// Clock.
    #[arg(long, value_enum, default_value_t = ClockArg::Virtual)]
    pub clock: ClockArg,
    /// Frame rate: the virtual clock's, or the pace of the real clock (real: unpaced when omitted).
    #[arg(long, value_parser = crate::cli::finite, allow_negative_numbers = true)]
    pub fps: Option<f64>,
    /// Use only the first N frames.
    #[arg(long, value_parser = crate::cli::at_least_one)]
    pub max_frames: Option<usize>,
    /// Frames a track survives without a matched detection.
    #[arg(long, default_value_t = 10)]
    pub keep_alive: u32,
    /// Set a look-back parameter (repeatable), e.g. `--set plus.points=50`; see --list-params.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Print every look-back parameter with its default and exit.
    #[arg(long)]
    pub list_params: bool,
    /// Fixed NCD TP threshold (default: calibrated as in the papers, same TP count as IoU at skip 0).
    #[arg(long, value_parser = crate::cli::non_negative, allow_negative_numbers = true)]
    pub ncd_threshold: Option<f64>,
    /// Write the table here as JSON ({"runs": [...]}).
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Write the detector's answer for every frame, the detections the sweep used, as a MOTChallenge
    /// detection file (the rows `kestrel detect --out` writes). Virtual clock only: under the real clock
    /// the detector sees only the frames it takes.
    #[arg(long, value_name = "FILE")]
    pub dets_out: Option<PathBuf>,
    /// Write latency and IoU TP (or HOTA) against skip, one line per mode, as a PNG (YOLBO Fig. 7).
    #[arg(long, value_parser = crate::cli::png_path)]
    pub plot: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// The look-back parameters: the defaults, `keep_alive`, then every `--set key=value` in order.
pub fn lookback_params(keep_alive: u32, sets: &[String]) -> anyhow::Result<LookbackParams> {
    let mut p = LookbackParams {
        keep_alive,
        ..LookbackParams::default()
    };
    for s in sets {
        let (k, v) = kestrel::trackers::params::split_assignment(s)?;
        p.set(k, v)?;
    }
    Ok(p)
}

/// Prints a notice when `det` (read from `path`) holds detections past the last of `frames` frames, which
/// the run will not use.
pub fn note_unused_dets(path: &Path, det: &FileDetector, frames: usize) {
    if let (n, Some((first, last))) = det.unused_past(frames) {
        eprintln!(
            "note: {}: {n} detection(s) in frames {first}..={last} lie past the last of the {frames} \
             frames and are not used",
            path.display()
        );
    }
}

/// Reads an OTB ground truth for `n` frames: 1-based boxes shifted to 0-based; rows past the last frame
/// are ignored (with a notice), too few rows are an error.
pub fn read_otb_gt(path: &Path, n: usize) -> anyhow::Result<Vec<BBox>> {
    let boxes = kestrel::io::otb::read_otb(path)?;
    if boxes.len() < n {
        anyhow::bail!(
            "{}: {} ground-truth rows for {n} frames (expected one row per frame)",
            path.display(),
            boxes.len()
        );
    }
    if boxes.len() > n {
        eprintln!(
            "note: {} has {} rows; using the first {n} (one per frame of the folder)",
            path.display(),
            boxes.len()
        );
    }
    Ok(boxes[..n]
        .iter()
        .map(|b| b.translated(-1.0, -1.0))
        .collect())
}

fn gt_per_frame_otb(gt: &[BBox]) -> Vec<Vec<BBox>> {
    gt.iter().map(|b| vec![*b]).collect()
}

fn gt_per_frame_mot(rows: &[MotRow], n: usize) -> Vec<Vec<BBox>> {
    let mut v = vec![Vec::new(); n];
    for r in rows {
        let f = r.frame as usize;
        // MOTChallenge: only rows marked to be considered (conf != 0) are objects.
        if f >= 1 && f <= n && r.conf != 0.0 {
            v[f - 1].push(r.bbox);
        }
    }
    v
}

/// Runs `kestrel lookback`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if args.list_params {
        print!("{}", LookbackParams::default().describe());
        return Ok(());
    }
    super::check_outputs(&[
        args.json.as_deref(),
        args.plot.as_deref(),
        args.dets_out.as_deref(),
    ])?;
    if args.dets_out.is_some() && args.clock == ClockArg::Real {
        anyhow::bail!(
            "--dets-out needs the virtual clock: under the real clock the detector sees only the frames it takes"
        );
    }
    let params = lookback_params(args.keep_alive, &args.set)?;
    let dir = args.frames.clone().context("--frames DIR is required")?;
    let mut frames = list_images(&dir)?;
    if let Some(m) = args.max_frames {
        frames.truncate(m);
    }
    if frames.is_empty() {
        anyhow::bail!("{}: no frames (.jpg/.png/.bmp) found", dir.display());
    }
    let n = frames.len();
    let modes = Mode::parse_list(&args.modes)?;
    let skips = parse_skips(&args.skips).context("--skips")?;
    let gt = match (&args.gt, args.gt_format) {
        (None, _) => SweepGroundTruth::None,
        (Some(p), GtFormat::Otb) => SweepGroundTruth::Otb(read_otb_gt(p, n)?),
        (Some(p), GtFormat::Mot) => SweepGroundTruth::Mot(read_rows(p)?),
    };
    let fps = args.fps.unwrap_or(30.0);
    let clock = match args.clock {
        ClockArg::Virtual => Clock::Virtual {
            fps,
            detector_ms: args.det_ms,
        },
        ClockArg::Real => Clock::Real {
            fps: args.fps,
            detector_ms: args.det_ms,
        },
    };
    let first = kestrel::io::frames::load_rgb(&frames[0])?;
    let (w, h) = (first.width() as f64, first.height() as f64);
    let sim_frames = match &gt {
        SweepGroundTruth::Otb(g) => Some(gt_per_frame_otb(g)),
        SweepGroundTruth::Mot(r) => Some(gt_per_frame_mot(r, n)),
        SweepGroundTruth::None => None,
    };
    let dets_path = args.dets.clone();
    let sim = SimulatedParams {
        seed: args.sim_seed,
        ..args.sim.params()
    };
    let sources = [
        args.dets.is_some(),
        args.model.model.is_some(),
        args.sim_from_gt,
    ];
    match sources.iter().filter(|s| **s).count() {
        1 => {}
        0 => anyhow::bail!(
            "give a detector: --dets FILE (detections of every frame), --model FILE.onnx --arch NAME, \
             or --sim-from-gt with --gt"
        ),
        _ => anyhow::bail!("give only one of --dets, --model and --sim-from-gt"),
    }
    let file_dets = match &dets_path {
        Some(p) => {
            let fd = FileDetector::from_file(p)?;
            note_unused_dets(p, &fd, n);
            Some(fd)
        }
        None => None,
    };
    let model_check = args
        .model
        .model
        .is_some()
        .then(|| args.model.load())
        .transpose()?;
    let model_slot = std::sync::Mutex::new(model_check);
    let make = || -> kestrel::Result<Box<dyn DetectorSource>> {
        if let Some(fd) = &file_dets {
            return Ok(Box::new(fd.clone()));
        }
        if args.model.model.is_some() {
            // The first run takes the detector loaded above; later runs (real clock: one per mode and
            // skip) load their own, so that no run inherits another's state.
            let loaded = model_slot.lock().unwrap_or_else(|e| e.into_inner()).take();
            let det = match loaded {
                Some(d) => d,
                None => args
                    .model
                    .load()
                    .map_err(|e| kestrel::Error::Other(format!("{e:#}")))?,
            };
            return Ok(Box::new(OnnxSource(det)));
        }
        let frames = sim_frames.clone().unwrap_or_default();
        Ok(Box::new(SimulatedDetector::new(frames, w, h, sim)?))
    };
    // With --dets-out, the one detector of a virtual-clock sweep (run once on every frame) keeps a copy of
    // each answer.
    let answers: Answers = Default::default();
    let make_recorded = || -> kestrel::Result<Box<dyn DetectorSource>> {
        let inner = make()?;
        Ok(match &args.dets_out {
            Some(_) => Box::new(Recording {
                inner,
                answers: answers.clone(),
            }),
            None => inner,
        })
    };
    let cfg = SweepConfig {
        modes,
        skips,
        clock,
        params,
        frame_rate: fps,
        gt,
        ncd: args
            .ncd_threshold
            .map_or(NcdThreshold::Calibrated, NcdThreshold::Fixed),
    };
    let total = (cfg.modes.len() * cfg.skips.len()) as u64;
    let bar = if args.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        let b = indicatif::ProgressBar::new(total);
        b.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} runs {elapsed_precise}")
                .expect("valid template"),
        );
        b
    };
    let result =
        sweep(&frames, &make_recorded, &cfg, &|| bar.inc(1)).with_context(|| match &args.gt {
            // The multi-object scores read the ground truth in memory, so its errors name row numbers of
            // a `<ground truth>`: say which file that is.
            Some(p) => format!("look-back sweep (ground truth: {})", p.display()),
            None => "look-back sweep".to_string(),
        })?;
    bar.finish_and_clear();
    print_table(&result);
    for r in &result.runs {
        if r.detector_errors > 0 {
            eprintln!(
                "warning: {} skip {}: {} detector errors (tracks coasted on motion)",
                r.mode, r.skip, r.detector_errors
            );
        }
    }
    if let Some(p) = &args.json {
        super::write_json(p, &summaries_to_json(&result))?;
        eprintln!("wrote {}", p.display());
    }
    if let Some(p) = &args.plot {
        write_plot(p, &result)?;
        eprintln!("wrote {}", p.display());
    }
    if let Some(p) = &args.dets_out {
        write_answers(p, &answers, n)?;
        eprintln!("wrote {}", p.display());
    }
    Ok(())
}

/// The answers a [`Recording`] detector gave: (0-based frame, detections).
type Answers = std::sync::Arc<std::sync::Mutex<Vec<(usize, Vec<kestrel::Detection>)>>>;

/// A detector source that keeps a copy of every answer of the one it wraps (`--dets-out`).
struct Recording {
    inner: Box<dyn DetectorSource>,
    answers: Answers,
}

impl DetectorSource for Recording {
    fn detect(
        &mut self,
        frame_index: usize,
        image: &image::RgbImage,
    ) -> kestrel::Result<Vec<kestrel::Detection>> {
        let dets = self.inner.detect(frame_index, image)?;
        self.answers
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push((frame_index, dets.clone()));
        Ok(dets)
    }
    fn needs_image(&self) -> bool {
        self.inner.needs_image()
    }
}

/// Writes the recorded answers, one per frame of the `n`, as MOTChallenge detection rows.
fn write_answers(path: &Path, answers: &Answers, n: usize) -> anyhow::Result<()> {
    let mut answers = std::mem::take(&mut *answers.lock().unwrap_or_else(|e| e.into_inner()));
    answers.sort_by_key(|(k, _)| *k);
    let frames: Vec<usize> = answers.iter().map(|(k, _)| *k).collect();
    if frames != (0..n).collect::<Vec<_>>() {
        anyhow::bail!(
            "--dets-out: the detector answered {} times for {n} frames (expected once per frame)",
            frames.len()
        );
    }
    let mut text = Vec::new();
    for (k, dets) in &answers {
        kestrel::detect::write_det_rows(&mut text, *k as u32 + 1, dets)?;
    }
    kestrel::io::atomic::write_atomic_bytes(path, &text)?;
    Ok(())
}

fn pct(v: Option<f64>) -> String {
    v.map_or("-".into(), |x| format!("{:.2}", x * 100.0))
}

/// Prints the table: one row per mode and skip.
pub fn print_table(result: &SweepResult) {
    if let Some(t) = result.ncd_threshold {
        println!("NCD TP threshold: {:.2}%", t * 100.0);
    }
    println!(
        "{:<16} {:>4} {:>6} {:>10} {:>10} {:>10} {:>8} {:>8} {:>8} {:>7} {:>7} {:>7}",
        "mode",
        "skip",
        "infer",
        "lat_mean",
        "lat_p99",
        "lat_max",
        "IoU_TP",
        "NCD_TP",
        "FPS",
        "HOTA",
        "MOTA",
        "IDF1"
    );
    for r in &result.runs {
        println!(
            "{:<16} {:>4} {:>6} {:>10.3} {:>10.3} {:>10.3} {:>8} {:>8} {:>8.2} {:>7} {:>7} {:>7}",
            r.mode,
            r.skip,
            r.inferences,
            r.latency_ms_mean,
            r.latency_ms_p99,
            r.latency_ms_max,
            pct(r.iou_tp),
            pct(r.ncd_tp),
            r.fps,
            pct(r.hota),
            pct(r.mota),
            pct(r.idf1)
        );
    }
}

/// YOLBO Fig. 7: mean latency and accuracy (IoU TP, or HOTA without OTB ground truth) against skip, one
/// line per mode, side by side in one PNG.
fn write_plot(path: &Path, result: &SweepResult) -> anyhow::Result<()> {
    use kestrel::viz::plot::{LinePlot, Plot, Series};
    let mut modes: Vec<&str> = Vec::new();
    for r in &result.runs {
        if !modes.contains(&r.mode.as_str()) {
            modes.push(&r.mode);
        }
    }
    let series = |f: &dyn Fn(&kestrel::lookback::RunSummary) -> Option<f64>| -> Vec<Series> {
        modes
            .iter()
            .map(|m| Series {
                name: m.to_string(),
                points: result
                    .runs
                    .iter()
                    .filter(|r| r.mode == *m)
                    .filter_map(|r| f(r).map(|v| (r.skip as f64, v)))
                    .collect(),
            })
            .collect()
    };
    let has_iou = result.runs.iter().any(|r| r.iou_tp.is_some());
    let latency = Plot::Line(LinePlot {
        title: "Frame read to output latency".into(),
        x_label: "skip".into(),
        y_label: "mean latency (ms)".into(),
        series: series(&|r| Some(r.latency_ms_mean)),
        y_range: None,
    });
    let accuracy = Plot::Line(LinePlot {
        title: if has_iou {
            "IoU TP (IoU > 0.5)".into()
        } else {
            "HOTA vs every-frame at skip 0".into()
        },
        x_label: "skip".into(),
        y_label: if has_iou {
            "IoU TP (%)".into()
        } else {
            "HOTA (%)".into()
        },
        series: series(&|r| if has_iou { r.iou_tp } else { r.hota }.map(|v| v * 100.0)),
        y_range: Some((0.0, 100.0)),
    });
    let (w, h) = (640u32, 440u32);
    let a = latency.to_image(w, h)?;
    let b = accuracy.to_image(w, h)?;
    let mut canvas = image::RgbImage::from_pixel(2 * w, h, image::Rgb([255, 255, 255]));
    image::imageops::replace(&mut canvas, &a, 0, 0);
    image::imageops::replace(&mut canvas, &b, w as i64, 0);
    let mut png = Vec::new();
    canvas
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .with_context(|| format!("encoding {}", path.display()))?;
    kestrel::io::atomic::write_atomic_bytes(path, &png)?;
    Ok(())
}

/// Flags of `kestrel bench lookback`.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// Folder of frames (.jpg/.png/.bmp), read in file-name order, paced like a camera.
    #[arg(long)]
    pub frames: PathBuf,
    /// MOTChallenge detection file of every frame: the detector thread answers from it, padded to --det-ms.
    #[arg(long)]
    pub dets: Option<PathBuf>,
    /// An ONNX detector run in the detector thread (with --arch and the other detector flags).
    #[command(flatten)]
    pub model: Box<super::detect::ModelArgs>,
    /// Pad every inference to this many ms (default: 150 with --dets, none with --model).
    #[arg(long, value_parser = crate::cli::detector_ms, allow_negative_numbers = true)]
    pub det_ms: Option<f64>,
    /// Frames are read at this rate, like a live camera.
    #[arg(long, default_value_t = 30.0, value_parser = crate::cli::finite, allow_negative_numbers = true)]
    pub fps: f64,
    /// The detector is offered every (skip + 1)-th frame.
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(0..=kestrel::lookback::MAX_SKIP as i64))]
    pub skip: u32,
    /// Modes timed beside every-frame (comma-separated).
    #[arg(long, default_value = "lookback,lookback-plus")]
    pub modes: String,
    /// Rounds; each runs every mode once, in a rotated order, and the medians over rounds are reported.
    #[arg(long, default_value_t = 3, value_parser = crate::cli::at_least_one)]
    pub repeat: usize,
    /// Use only the first N frames.
    #[arg(long, value_parser = crate::cli::at_least_one)]
    pub max_frames: Option<usize>,
    /// Set a look-back parameter (repeatable); see `kestrel lookback --list-params`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Write the figures as JSON here.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
}

fn median_of(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

/// Runs `kestrel bench lookback`: real time, frames paced at `--fps`, every-frame (reads the next frame
/// only when the last is answered) against the look-back modes at `--skip`, side by side in each round.
/// Prints each mode's latency (mean, p99, max) and FPS, the median over rounds, the ratio of each mode's
/// mean latency to every-frame's and of its p99 to its mean.
pub fn run_bench(args: BenchArgs) -> anyhow::Result<()> {
    use kestrel::lookback::{RunConfig, run_real};
    super::check_outputs(&[args.json.as_deref()])?;
    let mut frames = list_images(&args.frames)?;
    if let Some(m) = args.max_frames {
        frames.truncate(m);
    }
    if frames.is_empty() {
        anyhow::bail!(
            "{}: no frames (.jpg/.png/.bmp) found",
            args.frames.display()
        );
    }
    if !(args.fps.is_finite() && args.fps > 0.0) {
        anyhow::bail!("--fps must be a positive number, found {}", args.fps);
    }
    let params = lookback_params(LookbackParams::default().keep_alive, &args.set)?;
    let mut modes = vec![Mode::EveryFrame];
    for m in Mode::parse_list(&args.modes)? {
        if !modes.contains(&m) {
            modes.push(m);
        }
    }
    let file_dets = match (&args.dets, &args.model.model) {
        (Some(p), None) => {
            let fd = FileDetector::from_file(p)?;
            note_unused_dets(p, &fd, frames.len());
            Some(fd)
        }
        (None, Some(_)) => None,
        (Some(_), Some(_)) => anyhow::bail!("give one of --dets and --model"),
        (None, None) => anyhow::bail!(
            "give a detector: --dets FILE (detections of every frame) or --model FILE.onnx --arch NAME"
        ),
    };
    let det_ms = args.det_ms.or(file_dets.is_some().then_some(150.0));
    let clock = Clock::Real {
        fps: Some(args.fps),
        detector_ms: det_ms,
    };
    let detector = || -> anyhow::Result<Box<dyn DetectorSource>> {
        Ok(match &file_dets {
            Some(fd) => Box::new(fd.clone()),
            None => Box::new(OnnxSource(args.model.load()?)),
        })
    };
    let repeat = args.repeat;
    println!(
        "kestrel bench lookback: {} frames paced at {} fps, skip {}, detector {}, {repeat} round(s)",
        frames.len(),
        args.fps,
        args.skip,
        match det_ms {
            Some(ms) => format!("padded to {ms} ms per inference"),
            None => "unpadded".into(),
        }
    );
    // stats[mode] = per round (mean, p99, max, fps)
    let mut stats: Vec<Vec<[f64; 4]>> = vec![Vec::new(); modes.len()];
    for round in 0..repeat {
        let mut line = format!("round {}:", round + 1);
        // A rotated order, so that slow drift of the machine does not favour one mode.
        for i in 0..modes.len() {
            let mi = (i + round) % modes.len();
            let mut cfg = RunConfig::new(modes[mi], args.skip, clock);
            cfg.params = params.clone();
            cfg.frame_rate = args.fps;
            let out = run_real(&frames, detector()?, &cfg)
                .with_context(|| format!("{} run", modes[mi].name()))?;
            for e in &out.detector_errors {
                eprintln!("warning: {}: detector: {e}", modes[mi].name());
            }
            let (mean, p99, max) = kestrel::lookback::latency_stats(&out.latency_ms);
            stats[mi].push([mean, p99, max, out.fps]);
            line += &format!(" {} {mean:.2}/{p99:.2} ms", modes[mi].name());
        }
        eprintln!("{line}");
    }
    let med: Vec<[f64; 4]> = stats
        .iter()
        .map(|s| std::array::from_fn(|k| median_of(s.iter().map(|r| r[k]).collect())))
        .collect();
    let every_mean = med[0][0];
    println!(
        "{:<16} {:>10} {:>10} {:>10} {:>8} {:>16} {:>10}",
        "mode", "mean_ms", "p99_ms", "max_ms", "FPS", "mean/every", "p99/mean"
    );
    let mut rows = Vec::new();
    for (m, s) in modes.iter().zip(&med) {
        let ratio = s[0] / every_mean;
        let spread = s[1] / s[0];
        println!(
            "{:<16} {:>10.3} {:>10.3} {:>10.3} {:>8.2} {:>16} {:>10.2}",
            m.name(),
            s[0],
            s[1],
            s[2],
            s[3],
            if ratio > 0.0 && ratio < 1.0 {
                format!("{ratio:.4} (1/{:.0})", 1.0 / ratio)
            } else {
                format!("{ratio:.4}")
            },
            spread
        );
        rows.push(serde_json::json!({
            "mode": m.name(), "latency_ms_mean": s[0], "latency_ms_p99": s[1], "latency_ms_max": s[2],
            "fps": s[3], "mean_vs_every_frame": ratio, "p99_vs_mean": spread,
        }));
    }
    println!(
        "medians over {repeat} round(s); the look-back set-up's targets (skip 4, 150 ms detector, 30 fps): \
         lookback's mean latency at most 1/4 of every-frame's, its p99 under 2x its mean"
    );
    if let Some(p) = &args.json {
        let doc = serde_json::json!({
            "frames": frames.len(), "fps": args.fps, "skip": args.skip, "detector_ms": det_ms,
            "rounds": repeat, "runs": rows,
        });
        super::write_json(p, &doc)?;
        eprintln!("wrote {}", p.display());
    }
    Ok(())
}
