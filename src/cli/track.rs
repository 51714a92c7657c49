//! `kestrel track`: run a tracker over MOTChallenge detections (one file or a whole split), or end to end
//! over a video / image folder with an ONNX detector (decode -> detect -> track, see [`video`]).
//!
//! The flags become a [`TrackerConfig`] (tracker kind + parameters) and a [`Source`] (where the detections
//! come from); each sequence is then a [`Job`] run by [`run_job`], which times the tracker's `update`
//! calls only (association throughput, file I/O excluded). Another tracker is another [`TrackerKind`]
//! variant; another detection source (a video with a detector) is another [`Source`] variant producing its
//! jobs' detections.

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use kestrel::io::atomic::write_atomic;
use kestrel::io::layout::read_split;
use kestrel::io::mot::{
    DetOptions, FrameDets, MotRow, WriteOptions, read_detections, write_results_with,
};
use kestrel::io::seqinfo::SeqInfo;
use kestrel::lookback::LookbackParams;
use kestrel::trackers::params::split_assignment;
use kestrel::trackers::{TrackerConfig, TrackerKind};
use std::collections::HashSet;
use std::path::PathBuf;
use std::time::{Duration, Instant};

pub mod video;

/// Flags of `kestrel track`.
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
    kestrel track --tracker sort --dets MOT15/train/TUD-Campus/det/det.txt --out TUD-Campus.txt\n  \
    kestrel track --tracker bytetrack --mot-dir MOT17/val_half --out-dir results/ \\\n      \
    --set track_thresh=0.6 --set match_thresh=0.9 --set min_box_area=100\n  \
    kestrel track --tracker bytetrack --list-params\n  \
    kestrel track --video vtest.mp4 --model yolox_nano.onnx --arch yolox --classes person \\\n      \
    --tracker lookback --out tracks.txt --render out.mp4 --jsonl -")]
pub struct Args {
    /// The tracker to run. `lookback` / `lookback-plus` need --video or --frames: the detector runs in its
    /// own thread and the look-back tracker answers every frame from optical flow meanwhile.
    #[arg(long, value_enum)]
    tracker: TrackerChoice,

    /// A MOTChallenge detection file (frame,-1,left,top,width,height,score,...) to track. With --frames and
    /// a look-back tracker, it stands in for the detector: the run replays it under the virtual clock
    /// (frame j's detections are seen at frame j + skip + 1), which is deterministic.
    #[arg(
        long,
        value_name = "FILE",
        conflicts_with_all = ["mot_dir", "video"],
        requires = "out"
    )]
    dets: Option<PathBuf>,

    /// Result file to write for --dets, --video or --frames (MOTChallenge rows, 1-based pixels, written
    /// atomically).
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,

    /// The sequence's seqinfo.ini for --dets: its frameRate sets the tracker's frame rate and its
    /// seqLength the last frame run.
    #[arg(long, value_name = "FILE", requires = "dets")]
    seqinfo: Option<PathBuf>,

    /// A MOTChallenge split folder: tracks every <DIR>/<SEQ>/det/<det-name>, reading <SEQ>/seqinfo.ini.
    #[arg(long, value_name = "DIR", requires = "out_dir", conflicts_with_all = ["video", "frames"])]
    mot_dir: Option<PathBuf>,

    /// Output folder for --mot-dir or --kitti-dets: one <SEQ>.txt per sequence (TrackEval's tracker layout).
    #[arg(long, value_name = "DIR")]
    out_dir: Option<PathBuf>,

    /// KITTI detection folders and seqmap (--kitti-dets DIR --seqmap FILE).
    #[command(flatten)]
    kitti: super::track_kitti::KittiArgs,

    /// Detection file name inside each <SEQ>/det/ for --mot-dir.
    #[arg(long, value_name = "NAME", default_value = "det.txt")]
    det_name: String,

    /// Frame rate of the video (overrides seqinfo.ini and --set frame_rate); ByteTrack scales its
    /// lost-track buffer by frame_rate / 30.
    #[arg(long, value_name = "FPS", value_parser = crate::cli::finite, allow_negative_numbers = true)]
    frame_rate: Option<f64>,

    /// Set a tracker parameter (repeatable); see --list-params. Applied after --config.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,

    /// A TOML file of tracker parameters (`key = value`, optionally under a [<tracker>] table); unknown
    /// keys are errors.
    #[arg(long, value_name = "FILE.toml")]
    config: Option<PathBuf>,

    /// Print every parameter of the tracker with its default (and the value --set/--config give it) and exit.
    #[arg(long)]
    list_params: bool,

    /// Drop detections with NaN/infinite values or a width/height <= 0 (counted and reported) instead of
    /// failing on the first one.
    #[arg(long)]
    skip_invalid: bool,

    /// First frame fed to the tracker (default: the first frame holding a detection, as the reference
    /// evaluations of ByteTrack do; the frame counters of SORT and ByteTrack start at their first update).
    #[arg(long, value_name = "N")]
    start_frame: Option<u32>,

    /// Decimals of boxes and scores in the result files (2 = the reference trackers' `%.2f`).
    #[arg(long, value_name = "N", default_value_t = 2, value_parser = clap::value_parser!(u8).range(0..=17))]
    decimals: u8,

    /// Write {"frames": N, "assoc_seconds": S, "fps": F} (association-only timing) to this file.
    #[arg(long, value_name = "FILE")]
    timing_json: Option<PathBuf>,

    /// Output filter on result rows: drop boxes with w * h <= AREA (OC-SORT's and SORT's MOT17 drivers
    /// use 100; ByteTrack has its own min_box_area parameter).
    #[arg(long, value_name = "AREA", value_parser = crate::cli::finite, allow_negative_numbers = true)]
    min_box_area: Option<f64>,

    /// Output filter on result rows: drop boxes with w / h > RATIO (the MOT17 drivers use 1.6).
    #[arg(long, value_name = "RATIO", value_parser = crate::cli::non_negative, allow_negative_numbers = true)]
    max_aspect_ratio: Option<f64>,

    // Boxed: these flags would make `Args` far larger than the other subcommands' arguments.
    #[command(flatten)]
    video: Box<video::VideoArgs>,
}

/// `--tracker`: a tracker by detection, or the look-back pipeline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TrackerChoice {
    /// SORT (max_age, min_hits, iou_threshold).
    Sort,
    /// ByteTrack (track_thresh, match_thresh, track_buffer, ...).
    #[value(name = "bytetrack")]
    ByteTrack,
    /// OC-SORT (det_thresh, iou_threshold, delta_t, inertia, ...).
    #[value(name = "ocsort")]
    OcSort,
    /// CenterTrack's greedy centre association (track_thresh, new_thresh, max_age, kalman, recover_low, ...).
    #[value(name = "centertrack")]
    CenterTrack,
    /// Look-back tracking (YOLBO): concurrent detector, optical flow every frame (--video/--frames only).
    Lookback,
    /// kestrel's improved look-back (--video/--frames only).
    #[value(name = "lookback-plus")]
    LookbackPlus,
}

impl TrackerChoice {
    /// The tracker-by-detection kind, `None` for the look-back modes.
    pub fn kind(self) -> Option<TrackerKind> {
        match self {
            TrackerChoice::Sort => Some(TrackerKind::Sort),
            TrackerChoice::ByteTrack => Some(TrackerKind::ByteTrack),
            TrackerChoice::OcSort => Some(TrackerKind::OcSort),
            TrackerChoice::CenterTrack => Some(TrackerKind::CenterTrack),
            TrackerChoice::Lookback | TrackerChoice::LookbackPlus => None,
        }
    }

    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            TrackerChoice::Lookback => "lookback",
            TrackerChoice::LookbackPlus => "lookback-plus",
            _ => self.kind().map_or("?", TrackerKind::name),
        }
    }
}

/// The output filter of `--min-box-area` / `--max-aspect-ratio` (kept when both hold).
#[derive(Debug, Clone, Copy, Default)]
pub struct OutputFilter {
    /// Keep `w * h > min_area`.
    pub min_area: Option<f64>,
    /// Keep `!(w / h > max_aspect)`.
    pub max_aspect: Option<f64>,
}

impl OutputFilter {
    /// Whether a box passes, with the drivers' comparisons (`>`, and `not w / h > r`).
    pub fn keep(&self, b: &kestrel::BBox) -> bool {
        let [_, _, w, h] = b.tlwh();
        // `not w / h > r`, so a NaN ratio is kept as the drivers keep it.
        let too_wide =
            |r: f64| matches!((w / h).partial_cmp(&r), Some(std::cmp::Ordering::Greater));
        self.min_area.is_none_or(|a| w * h > a) && self.max_aspect.is_none_or(|r| !too_wide(r))
    }
}

/// Where the detections come from.
#[derive(Debug, Clone)]
pub enum Source {
    /// One MOTChallenge detection file, optionally with its seqinfo.ini.
    DetFile {
        /// The detection file.
        dets: PathBuf,
        /// The result file.
        out: PathBuf,
        /// The seqinfo.ini (frame rate, length).
        seqinfo: Option<PathBuf>,
    },
    /// Every sequence of a MOTChallenge split.
    MotDir {
        /// The split folder.
        root: PathBuf,
        /// The results folder.
        out_dir: PathBuf,
        /// Detection file name in `<SEQ>/det/`.
        det_name: String,
    },
}

/// One sequence to track.
#[derive(Debug)]
pub struct Job {
    /// Sequence name (for messages).
    pub name: String,
    /// Detections, grouped by frame.
    pub dets: FrameDets,
    /// Frame rate from the sequence's metadata, if known.
    pub frame_rate: Option<f64>,
    /// Last frame to run (seqLength when known; at least the last detection frame).
    pub last_frame: u32,
    /// Result file.
    pub out: PathBuf,
}

/// What a run measured.
#[derive(Debug, Default, Clone, Copy)]
pub struct Stats {
    /// Frames fed to the tracker.
    pub frames: u64,
    /// Result rows written.
    pub rows: u64,
    /// Distinct track ids output.
    pub tracks: u64,
    /// Time inside the tracker's `update` calls.
    pub assoc: Duration,
}

/// The look-back parameters from `--set` (the look-back trackers' names, `kestrel lookback --list-params`);
/// the defaults for the other trackers, whose `--set` goes to [`tracker_config`].
fn lookback_params(args: &Args) -> anyhow::Result<LookbackParams> {
    let mut p = LookbackParams::default();
    if args.tracker.kind().is_some() {
        return Ok(p);
    }
    if args.config.is_some() {
        bail!(
            "--config applies to sort, bytetrack and ocsort; set look-back parameters with --set"
        );
    }
    for a in &args.set {
        let (k, v) = split_assignment(a)?;
        p.set(k, v)?;
    }
    Ok(p)
}

/// Runs `kestrel track`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let filter = OutputFilter {
        min_area: args.min_box_area,
        max_aspect: args.max_aspect_ratio,
    };
    if args.list_params {
        if args.tracker.kind().is_none() {
            print!("{}", lookback_params(&args)?.describe());
            return Ok(());
        }
        let cfg = tracker_config(&args, None)?;
        print!("{}", cfg.describe());
        return Ok(());
    }
    if args.kitti.is_set() {
        let cfg = tracker_config(&args, None)?;
        return super::track_kitti::run(&args.kitti, &cfg, args.out_dir.as_deref(), args.decimals);
    }
    super::check_outputs(&[args.out.as_deref(), args.timing_json.as_deref()])?;
    if args.video.is_set() {
        // Check the parameters once up front, so a typo fails before the model loads.
        let params = lookback_params(&args)?;
        if args.tracker.kind().is_some() {
            tracker_config(&args, None)?;
            if args.dets.is_some() {
                bail!(
                    "--dets with --frames replays a detection file through the look-back trackers; \
                     for {} give --dets FILE alone",
                    args.tracker.name()
                );
            }
        }
        let out = args
            .out
            .clone()
            .context("--video/--frames need --out FILE (the tracks)")?;
        return video::run(&args, &out, filter, &params);
    }
    let Some(kind) = args.tracker.kind() else {
        bail!(
            "--tracker {} runs on frames: give --video FILE or --frames DIR with --model and --arch",
            args.tracker.name()
        );
    };
    let source = match (&args.dets, &args.mot_dir) {
        (Some(dets), None) => Source::DetFile {
            dets: dets.clone(),
            out: args.out.clone().context("--dets needs --out FILE")?,
            seqinfo: args.seqinfo.clone(),
        },
        (None, Some(root)) => Source::MotDir {
            root: root.clone(),
            out_dir: args
                .out_dir
                .clone()
                .context("--mot-dir needs --out-dir DIR")?,
            det_name: args.det_name.clone(),
        },
        _ => bail!(
            "give --dets FILE --out FILE, --mot-dir DIR --out-dir DIR, or --video FILE / --frames DIR \
             --model FILE --arch ARCH --out FILE (or --list-params)"
        ),
    };
    // Check the parameters once up front, so a typo fails before any work.
    tracker_config(&args, None)?;
    let opts = DetOptions {
        skip_invalid: args.skip_invalid,
        ..Default::default()
    };
    let jobs = load_jobs(&source, &opts)?;
    for job in &jobs {
        if job.dets.skipped() > 0 {
            eprintln!(
                "warning: {}: skipped {} invalid detection(s) (--skip-invalid)",
                job.name,
                job.dets.skipped()
            );
        }
    }

    if let Some(start) = args.start_frame {
        if let Some(j) = jobs.iter().find(|j| start > j.last_frame) {
            bail!(
                "--start-frame {start} is past the last frame of {} ({}): nothing would be tracked",
                j.name,
                j.last_frame
            );
        }
    }
    let total_frames: u64 = jobs
        .iter()
        .map(|j| frame_range(j, args.start_frame).count() as u64)
        .sum();
    let bar = if jobs.len() > 1 {
        ProgressBar::new(total_frames).with_style(
            ProgressStyle::with_template("{msg:>16} [{bar:40}] {pos}/{len} frames ({eta})")
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> "),
        )
    } else {
        ProgressBar::hidden()
    };
    let mut total = Stats::default();
    for job in &jobs {
        bar.set_message(job.name.clone());
        let cfg = tracker_config(&args, job.frame_rate)?;
        let (mut rows, stats) = run_job(&cfg, job, args.start_frame, &bar);
        rows.retain(|r| filter.keep(&r.bbox));
        let stats = Stats {
            rows: rows.len() as u64,
            ..stats
        };
        let opts = WriteOptions {
            decimals: Some(args.decimals as usize),
            conf_decimals: cfg.reports_scores().then_some(args.decimals as usize),
        };
        write_results_with(&job.out, &rows, &opts)
            .with_context(|| format!("writing the results of {}", job.name))?;
        total.frames += stats.frames;
        total.rows += stats.rows;
        total.tracks += stats.tracks;
        total.assoc += stats.assoc;
    }
    bar.finish_and_clear();

    let secs = total.assoc.as_secs_f64();
    // An empty input has no rate to report (not "inf frames/s").
    let fps = (secs > 0.0).then(|| total.frames as f64 / secs);
    let rate = fps.map_or_else(String::new, |f| format!(" = {f:.0} frames/s"));
    println!(
        "{}: {} sequence(s), {} frames, {} tracks, {} rows; association {:.4} s{rate}",
        kind.name(),
        jobs.len(),
        total.frames,
        total.tracks,
        total.rows,
        secs,
    );
    if let Some(path) = &args.timing_json {
        let json = serde_json::json!({
            "frames": total.frames,
            "assoc_seconds": secs,
            "fps": fps,
        });
        write_atomic(path, |w| {
            writeln!(w, "{json}").map_err(|e| kestrel::Error::io(path, e))
        })?;
    }
    Ok(())
}

/// Defaults, then the sequence's frame rate, then --config, then --set, then --frame-rate: later wins.
pub(crate) fn tracker_config(
    args: &Args,
    seq_frame_rate: Option<f64>,
) -> anyhow::Result<TrackerConfig> {
    let kind = args
        .tracker
        .kind()
        .context("the look-back tracker has no --set/--config parameters")?;
    let mut cfg = if args.kitti.is_set() {
        kestrel::trackers::kitti::kitti_defaults(kind)
    } else {
        TrackerConfig::defaults(kind)
    };
    if let Some(fps) = seq_frame_rate {
        cfg.set_frame_rate(fps);
    }
    if let Some(path) = &args.config {
        cfg.apply_toml_file(path)?;
    }
    for s in &args.set {
        let (k, v) = split_assignment(s)?;
        cfg.set(k, v)?;
    }
    if let Some(fps) = args.frame_rate {
        if !(fps.is_finite() && fps > 0.0) {
            bail!("--frame-rate must be a positive number, found {fps}");
        }
        cfg.set_frame_rate(fps);
    }
    Ok(cfg)
}

/// Reads every sequence's detections and metadata.
fn load_jobs(source: &Source, opts: &DetOptions) -> anyhow::Result<Vec<Job>> {
    match source {
        Source::DetFile { dets, out, seqinfo } => {
            let info = seqinfo.as_deref().map(SeqInfo::read).transpose()?;
            let d = read_detections(dets, opts)?;
            if let (Some(i), Some(p)) = (&info, seqinfo) {
                check_within_sequence(dets, &d, i, p)?;
            }
            let name = dets.display().to_string();
            Ok(vec![job(name, d, info.as_ref(), out.clone())])
        }
        Source::MotDir {
            root,
            out_dir,
            det_name,
        } => {
            let seqs = read_split(root)?;
            kestrel::io::atomic::create_output_dir(out_dir)?;
            let mut jobs = Vec::with_capacity(seqs.len());
            for seq in seqs {
                let path = seq.det_path(det_name);
                if !path.is_file() {
                    bail!(
                        "{}: no detection file (--det-name {det_name}); every sequence of --mot-dir needs one",
                        path.display()
                    );
                }
                let d = read_detections(&path, opts)?;
                check_within_sequence(&path, &d, &seq.info, &seq.dir.join("seqinfo.ini"))?;
                let out = out_dir.join(format!("{}.txt", seq.name));
                jobs.push(job(seq.name.clone(), d, Some(&seq.info), out));
            }
            Ok(jobs)
        }
    }
}

/// Refuses detections past the sequence's `seqLength`: the tracks of those frames would be results that
/// the evaluation rejects as frames outside the sequence, so the mismatch is named here, with both files.
fn check_within_sequence(
    dets_path: &std::path::Path,
    dets: &FrameDets,
    info: &SeqInfo,
    info_path: &std::path::Path,
) -> anyhow::Result<()> {
    if !dets.is_empty() && dets.last_frame > info.seq_length {
        bail!(
            "{}: detections up to frame {}, past seqLength={} of {} (frames are 1..=seqLength)",
            dets_path.display(),
            dets.last_frame,
            info.seq_length,
            info_path.display()
        );
    }
    Ok(())
}

fn job(name: String, dets: FrameDets, info: Option<&SeqInfo>, out: PathBuf) -> Job {
    let last_frame = info.map_or(0, |i| i.seq_length).max(dets.last_frame);
    Job {
        name,
        dets,
        frame_rate: info.map(|i| i.frame_rate),
        last_frame,
        out,
    }
}

/// The frames fed to the tracker: from `start` (default the first detection frame) to the last frame.
fn frame_range(job: &Job, start: Option<u32>) -> std::ops::RangeInclusive<u32> {
    let first = start.unwrap_or(if job.dets.is_empty() {
        1
    } else {
        job.dets.first_frame
    });
    first.max(1)..=job.last_frame
}

/// Tracks one sequence; returns its result rows and what was measured.
pub fn run_job(
    cfg: &TrackerConfig,
    job: &Job,
    start: Option<u32>,
    bar: &ProgressBar,
) -> (Vec<MotRow>, Stats) {
    let mut tracker = cfg.build();
    let mut rows = Vec::new();
    let mut ids = HashSet::new();
    let mut stats = Stats::default();
    for frame in frame_range(job, start) {
        let dets = job.dets.get(frame);
        let t0 = Instant::now();
        let tracks = tracker.update(dets);
        stats.assoc += t0.elapsed();
        stats.frames += 1;
        if stats.frames % 64 == 0 {
            bar.inc(64);
        }
        for t in tracks {
            ids.insert(t.id);
            rows.push(MotRow::result(
                frame,
                t.id as i64,
                t.bbox,
                cfg.result_conf(t),
            ));
        }
    }
    bar.inc(stats.frames % 64);
    stats.rows = rows.len() as u64;
    stats.tracks = ids.len() as u64;
    (rows, stats)
}
