//! Look-back tracking: a slow detector thread and a fast motion thread, stale detections marched to the present.
//! `kestrel lookback`: the modes x skips experiment of the YOLBO paper (tables 1-4, Fig. 7).

use anyhow::Context;
use clap::ValueEnum;
use kestrel::geometry::BBox;
use kestrel::io::frames::list_images;
use kestrel::io::mot::{MotRow, read_rows};
use kestrel::lookback::{
    Clock, DetectorSource, DetectorStatus, Fault, FaultyDetector, FileDetector, LookbackParams,
    Mode, NcdThreshold, SimulatedDetector, SimulatedParams, SweepConfig, SweepGroundTruth,
    SweepResult, parse_skips, summaries_to_json, sweep,
};
use std::path::{Path, PathBuf};

mod bench;
pub use bench::{BenchArgs, run_bench};

/// Which clock drives the look-back runs (`--clock` of `kestrel lookback` and `kestrel track`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ClockArg {
    /// Deterministic: frame k read at k / fps, each detector answer seen at the first frame after the
    /// detector time (--det-ms) has passed; the same tracks on every run, whatever the machine's load.
    Virtual,
    /// Wall clock: a detector thread beside the frame loop, measured latencies; the tracks depend on the
    /// machine's speed and load.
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
    #[arg(long, required_unless_present = "list_params", value_parser = crate::cli::frames_dir_only)]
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
    /// Clock (as `kestrel track --clock`; here the virtual clock's detector time defaults to
    /// (skip + 1) / fps, so that the sweep's skip s means "answer usable s + 1 frames later").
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
    /// Inject a detector fault (needs --clock real): `error:P` (an inference fails with probability P),
    /// `panic:J` (inference J panics), `hang:J` (inference J never returns), `slow:F:J-K` (inferences J
    /// to K take F times as long), `garbage:P` (boxes with NaN, negative sizes or outside the image, with
    /// probability P); inferences are counted from 1. Exit status 3 when a run lost its detector.
    #[arg(long, value_name = "KIND", value_parser = fault_kind)]
    pub fault: Option<Fault>,
    /// Seed of --fault (which frames error:P and garbage:P hit, and the garbage).
    #[arg(long, default_value_t = 1, requires = "fault")]
    pub fault_seed: u64,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

fn fault_kind(s: &str) -> Result<Fault, String> {
    s.parse().map_err(|e: kestrel::Error| e.to_string())
}

/// The exit status of `kestrel lookback` when a run lost its detector (it panicked or hung) but answered
/// every frame.
pub const EXIT_DETECTOR_LOST: i32 = 3;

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
    if args.fault.is_some() && args.clock != ClockArg::Real {
        anyhow::bail!(
            "--fault needs --clock real (the virtual clock runs the detector on every frame before the \
             runs, so no fault can reach a frame loop)"
        );
    }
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
    let make_plain = || -> kestrel::Result<Box<dyn DetectorSource>> {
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
                    .map_err(|e| kestrel::Error::caused("loading the detector", e))?,
            };
            return Ok(args.model.source(det));
        }
        let frames = sim_frames.clone().unwrap_or_default();
        Ok(Box::new(SimulatedDetector::new(frames, w, h, sim)?))
    };
    let make = || -> kestrel::Result<Box<dyn DetectorSource>> {
        let det = make_plain()?;
        Ok(match args.fault {
            Some(f) => Box::new(
                FaultyDetector::new(det, f, args.fault_seed)
                    .with_nominal_ms(args.det_ms)
                    .with_frame_size(w, h),
            ),
            None => det,
        })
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
    let bar = super::progress::bar("sweep", Some(total), "runs", !args.quiet);
    let result =
        sweep(&frames, &make_recorded, &cfg, &|| bar.inc(1)).with_context(|| match &args.gt {
            // The multi-object scores read the ground truth in memory, so its errors name row numbers of
            // a `<ground truth>`: say which file that is.
            Some(p) => format!("look-back sweep (ground truth: {})", p.display()),
            None => "look-back sweep".to_string(),
        })?;
    bar.finish_and_clear();
    print_table(&result);
    let lost = report_detectors(&result)?;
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
    if lost > 0 {
        eprintln!(
            "detector lost in {lost} of {} run(s); every frame was answered (exit status {})",
            result.runs.len(),
            EXIT_DETECTOR_LOST
        );
        // Every output is written; a detector thread left behind hung ends with the process.
        std::process::exit(EXIT_DETECTOR_LOST);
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

/// Prints what each run saw of its detector (faults with their counts, frames answered) to stderr;
/// returns how many runs lost it. A run that answered fewer frames than it read is an error.
fn report_detectors(result: &SweepResult) -> anyhow::Result<usize> {
    let mut lost = 0;
    for r in &result.runs {
        let status = r.detector.status();
        if status != DetectorStatus::Ok || r.detector_errors > 0 {
            eprintln!(
                "warning: {} skip {}: {}; {} of {} frames answered, {} track-frames coasting \
                 (detector {})",
                r.mode,
                r.skip,
                r.detector.describe(),
                r.frames_answered,
                r.frames_read,
                r.coasting_track_frames,
                status.name()
            );
        }
        if r.frames_answered != r.frames_read {
            anyhow::bail!(
                "{} skip {}: {} of {} frames answered",
                r.mode,
                r.skip,
                r.frames_answered,
                r.frames_read
            );
        }
        lost += usize::from(status == DetectorStatus::Lost);
    }
    Ok(lost)
}

fn pct(v: Option<f64>) -> String {
    v.map_or("-".into(), |x| format!("{:.2}", x * 100.0))
}

/// The table's columns, named as in `kestrel demo`'s printed table (units in brackets or `%`).
const TABLE_HEADERS: [&str; 12] = [
    "mode",
    "skip",
    "answers",
    "latency(ms)",
    "p99(ms)",
    "max(ms)",
    "IoU TP%",
    "NCD TP%",
    "FPS(Hz)",
    "HOTA%",
    "IDF1%",
    "MOTA%",
];

/// The table's text: one row per mode and skip, columns as wide as their header or values, then what the
/// latency columns mean under the clock that ran.
pub fn table_text(result: &SweepResult) -> String {
    use std::fmt::Write as _;
    let rows: Vec<[String; 12]> = result
        .runs
        .iter()
        .map(|r| {
            [
                r.mode.clone(),
                r.skip.to_string(),
                r.inferences.to_string(),
                format!("{:.1}", r.latency_ms_mean),
                format!("{:.1}", r.latency_ms_p99),
                format!("{:.1}", r.latency_ms_max),
                pct(r.iou_tp),
                pct(r.ncd_tp),
                format!("{:.1}", r.fps),
                pct(r.hota),
                pct(r.idf1),
                pct(r.mota),
            ]
        })
        .collect();
    let widths: Vec<usize> = (0..TABLE_HEADERS.len())
        .map(|k| {
            rows.iter()
                .map(|r| r[k].len())
                .max()
                .unwrap_or(0)
                .max(TABLE_HEADERS[k].len())
        })
        .collect();
    let mut out = String::new();
    if let Some(t) = result.ncd_threshold {
        let _ = writeln!(out, "NCD TP threshold: {:.2}%", t * 100.0);
    }
    let line = |out: &mut String, cells: &[&str]| {
        for (k, c) in cells.iter().enumerate() {
            let w = widths[k];
            let _ = if k == 0 {
                write!(out, "{c:<w$}")
            } else {
                write!(out, "  {c:>w$}")
            };
        }
        out.push('\n');
    };
    line(&mut out, &TABLE_HEADERS);
    for r in &rows {
        let cells: Vec<&str> = r.iter().map(String::as_str).collect();
        line(&mut out, &cells);
    }
    let is_virtual = result.runs.iter().any(|r| r.clock == "virtual");
    if is_virtual {
        out.push_str(
            "latency(ms): the modelled wait for detector answers under the virtual clock (every-frame: the \
             detector time at its skip; interp-delayed: until its key frame's answer; the flow modes answer \
             at once, 0.0); compute time is not counted (--clock real measures it). answers: detector answers used.\n",
        );
    } else {
        out.push_str("latency(ms): measured from frame read to output (real clock).\n");
    }
    out
}

/// Prints [`table_text`].
pub fn print_table(result: &SweepResult) {
    print!("{}", table_text(result));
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

#[cfg(test)]
mod tests {
    use super::*;
    use kestrel::lookback::RunSummary;

    fn run(mode: &str, latency: f64, iou: f64, inferences: usize) -> RunSummary {
        RunSummary {
            mode: mode.into(),
            skip: 4,
            clock: "virtual".into(),
            latency_ms_mean: latency,
            latency_ms_p99: latency,
            latency_ms_max: latency,
            iou_tp: Some(iou),
            ncd_tp: None,
            fps: 30.0,
            hota: None,
            idf1: None,
            mota: None,
            detector_errors: 0,
            inferences,
            frames_read: 100,
            frames_answered: 100,
            detector_faults: 0,
            detector_status: "ok".into(),
            coasting_track_frames: 0,
            detector: Default::default(),
        }
    }

    /// Every-frame at skip 4 and 30 fps waits (4 + 1) / 30 s for each answer under the virtual clock:
    /// 166.7 ms, shown as such (not rounded to three decimals of nothing), with the demo's column names.
    #[test]
    fn virtual_clock_table_shows_the_modelled_latency() {
        let result = SweepResult {
            runs: vec![
                run("every-frame", 5000.0 / 30.0, 0.995, 40),
                run("lookback-plus", 0.0, 0.97, 40),
            ],
            ncd_threshold: None,
        };
        let text = table_text(&result);
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(
            lines[0],
            "mode           skip  answers  latency(ms)  p99(ms)  max(ms)  IoU TP%  NCD TP%  FPS(Hz)  HOTA%  \
             IDF1%  MOTA%"
        );
        assert_eq!(
            lines[1],
            "every-frame       4       40        166.7    166.7    166.7    99.50        -     30.0      -      \
             -      -"
        );
        assert!(
            lines[2].starts_with("lookback-plus     4       40          0.0"),
            "{text}"
        );
        assert!(lines[3].starts_with(
            "latency(ms): the modelled wait for detector answers under the virtual clock"
        ));
    }
}
