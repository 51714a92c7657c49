//! `kestrel track`: run a tracker over MOTChallenge detections (one file or a whole split), or end to end
//! over a video / image folder with an ONNX detector (decode -> detect -> track, see [`video`]).
//!
//! The flags become a [`TrackerSetup`] (tracker kind + parameters), the library reads the
//! [`Sequence`]s and [`run_sequence_with_motion`] tracks each; this file writes the rows and prints the figures.
//! Another tracker is another [`TrackerKind`] variant: `--tracker` lists every kind, plus the look-back
//! modes.

use super::progress;
use anyhow::{Context, bail};
use kestrel::io::atomic::write_atomic;
use kestrel::io::mot::{DetOptions, WriteOptions};
use kestrel::lookback::{LookbackParams, Mode};
use kestrel::trackers::cmc::{CameraMotion, CmcMethod};
use kestrel::trackers::params::split_assignment;
use kestrel::trackers::{
    OutputFilter, Sequence, TrackerConfig, TrackerKind, TrackerSetup, read_split_sequences,
    run_sequence_with_motion,
};
use std::path::Path;
use std::path::PathBuf;
use std::time::Duration;

pub mod stepper;
pub mod ttc;
pub mod video;

/// Flags of `kestrel track`.
#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("split_input").args(["mot_dir", "kitti_dets"])))]
#[command(after_help = "Examples:\n  \
    kestrel track --tracker sort --dets MOT15/train/TUD-Campus/det/det.txt --out TUD-Campus.txt\n  \
    kestrel track --tracker bytetrack --mot-dir MOT17/val_half --out-dir results/ \\\n      \
    --set track_thresh=0.6 --set match_thresh=0.9 --set min_box_area=100\n  \
    kestrel track --tracker bytetrack --list-params\n  \
    kestrel track --video vtest.mp4 --model yolox_nano.onnx --arch yolox --classes person \\\n      \
    --tracker lookback --out tracks.txt --render out.mp4 --jsonl -")]
pub struct Args {
    /// The tracker to run. `lookback` / `lookback-plus` need --video or --frames: the look-back tracker
    /// answers every frame from optical flow while the detector works on an earlier one (under the virtual
    /// clock on a file, the real one with --realtime; see --clock).
    #[arg(long)]
    tracker: TrackerChoice,

    /// A MOTChallenge detection file (frame,-1,left,top,width,height,score,...) to track, or DeepSORT's
    /// `.npy` (the 10 detection columns, then each detection's appearance feature) for deepsort /
    /// strongsort. With --frames and a look-back tracker, it stands in for the detector: the run replays
    /// it under the virtual clock (frame j's detections are seen at frame j + skip + 1), which is
    /// deterministic. With --frames / --video and --reid-model, its boxes are embedded from the frames.
    #[arg(
        long,
        value_name = "FILE",
        conflicts_with_all = ["mot_dir"],
        requires = "out"
    )]
    dets: Option<PathBuf>,

    /// Result file to write for --dets, --video or --frames (MOTChallenge rows, 1-based pixels, written
    /// atomically); with --video / --frames it may be left out when --jsonl or --render is given.
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,

    /// The sequence's seqinfo.ini for --dets: its frameRate sets the tracker's frame rate and its
    /// seqLength the last frame run.
    #[arg(long, value_name = "FILE", requires = "dets")]
    seqinfo: Option<PathBuf>,

    /// A MOTChallenge split folder: tracks every <DIR>/<SEQ>/det/<det-name>, reading <SEQ>/seqinfo.ini.
    #[arg(long, value_name = "DIR", requires = "out_dir", conflicts_with_all = ["video", "frames"], value_parser = mot_split_dir)]
    mot_dir: Option<PathBuf>,

    /// Output folder for --mot-dir or --kitti-dets: one <SEQ>.txt per sequence (TrackEval's tracker layout).
    #[arg(long, value_name = "DIR", requires = "split_input")]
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

    /// Decimals of boxes and scores in the result files and the --jsonl lines (2 = the reference trackers'
    /// `%.2f`).
    #[arg(long, value_name = "N", default_value_t = 2, value_parser = clap::value_parser!(u8).range(0..=17))]
    decimals: u8,

    /// Track each class apart (association only within a class, one identity space, the class written to
    /// column 8 of the result rows); for every tracker.
    #[arg(long)]
    per_class: bool,

    /// BoT-SORT's precomputed camera motion: a folder of its GMC files (`GMC-MOT17-02.txt`, ... one line
    /// per update call), found by the sequence name without the detector suffix; sets `cmc=file`.
    #[arg(long, value_name = "DIR")]
    gmc_dir: Option<PathBuf>,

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

    /// Time to collision per track (--ttc, --ttc-window, --ttc-scale, --ttc-warn).
    #[command(flatten)]
    pub(crate) ttc: ttc::TtcArgs,

    // Boxed: these flags would make `Args` far larger than the other subcommands' arguments.
    #[command(flatten)]
    video: Box<video::VideoArgs>,
}

/// `value_parser` for `--mot-dir`: a split folder, not a sequence or a benchmark folder one level off.
fn mot_split_dir(s: &str) -> Result<PathBuf, String> {
    let p = PathBuf::from(s);
    let one = format!(
        ", or track this sequence alone with --dets {s}/det/det.txt --seqinfo {s}/seqinfo.ini --out FILE"
    );
    super::split_folder_problem(&p, &one).map_or(Ok(p), Err)
}

/// `--tracker`: a tracker by detection (every [`TrackerKind`]), or a look-back mode (the detector in its own
/// thread, optical flow every frame).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrackerChoice {
    /// A tracker by detection.
    ByDetection(TrackerKind),
    /// `lookback` or `lookback-plus` (--video/--frames only).
    Lookback(Mode),
}

/// The look-back modes `--tracker` offers, with their help.
const LOOKBACK_CHOICES: [(Mode, &str); 2] = [
    (
        Mode::Lookback,
        "Look-back tracking (YOLBO): concurrent detector, optical flow every frame (--video/--frames only)",
    ),
    (
        Mode::LookbackPlus,
        "kestrel's improved look-back (--video/--frames only)",
    ),
];

impl clap::ValueEnum for TrackerChoice {
    fn value_variants<'a>() -> &'a [Self] {
        static ALL: std::sync::OnceLock<Vec<TrackerChoice>> = std::sync::OnceLock::new();
        ALL.get_or_init(|| {
            let kinds = TrackerKind::value_variants().iter().copied();
            kinds
                .map(TrackerChoice::ByDetection)
                .chain(
                    LOOKBACK_CHOICES
                        .iter()
                        .map(|(m, _)| TrackerChoice::Lookback(*m)),
                )
                .collect()
        })
    }

    fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
        match self {
            TrackerChoice::ByDetection(k) => k.to_possible_value(),
            TrackerChoice::Lookback(m) => LOOKBACK_CHOICES
                .iter()
                .find(|(c, _)| c == m)
                .map(|(_, help)| clap::builder::PossibleValue::new(m.name()).help(*help)),
        }
    }
}

impl TrackerChoice {
    /// The tracker-by-detection kind, `None` for the look-back modes.
    pub fn kind(self) -> Option<TrackerKind> {
        match self {
            TrackerChoice::ByDetection(k) => Some(k),
            TrackerChoice::Lookback(_) => None,
        }
    }

    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            TrackerChoice::ByDetection(k) => k.name(),
            TrackerChoice::Lookback(m) => m.name(),
        }
    }
}

impl Args {
    /// The output filter of `--min-box-area` / `--max-aspect-ratio`.
    fn filter(&self) -> OutputFilter {
        OutputFilter {
            min_area: self.min_box_area,
            max_aspect: self.max_aspect_ratio,
        }
    }

    /// The tracker set-up of `--tracker`, `--config`, `--set` and `--frame-rate`; `None` for the look-back
    /// modes.
    pub(crate) fn setup(&self) -> Option<TrackerSetup> {
        Some(TrackerSetup {
            kind: self.tracker.kind()?,
            config_file: self.config.clone(),
            set: self.set.clone(),
            frame_rate: self.frame_rate,
        })
    }

    /// The configuration for a sequence of frame rate `fps`: [`Args::setup`]'s, per class with
    /// `--per-class`, camera motion from files with `--gmc-dir`.
    fn config(&self, setup: &TrackerSetup, fps: Option<f64>) -> anyhow::Result<TrackerConfig> {
        let mut cfg = setup.config(fps)?;
        if self.gmc_dir.is_some() {
            cfg.set_cmc(CmcMethod::File)?;
        }
        Ok(if self.per_class { cfg.per_class() } else { cfg })
    }

    /// The camera motion of one sequence's run as `cfg` asks for it: BoT-SORT's GMC file from `--gmc-dir`,
    /// or flow on the images of `images` (the sequence's `img1` folder).
    fn motion(
        &self,
        cfg: &TrackerConfig,
        seq: &Sequence,
        images: Option<&Path>,
    ) -> anyhow::Result<CameraMotion> {
        Ok(match cfg.cmc() {
            CmcMethod::None => CameraMotion::None,
            CmcMethod::File => {
                let dir = self
                    .gmc_dir
                    .as_deref()
                    .context("cmc=file reads BoT-SORT's GMC files: give --gmc-dir DIR")?;
                CameraMotion::from_gmc_dir(dir, &seq.name, seq.frames(self.start_frame).count())?
            }
            CmcMethod::Flow => {
                let dir = images.context(
                    "cmc=flow estimates camera motion on the sequence's images: give --mot-dir, or \
                     --seqinfo SEQ/seqinfo.ini with the images in SEQ/img1",
                )?;
                let list = kestrel::io::frames::list_images(dir)?;
                CameraMotion::from_frames(list, seq.last_frame, dir)?
            }
        })
    }

    /// The look-back parameters from `--set` (the look-back trackers' names, `kestrel lookback
    /// --list-params`); the defaults for the other trackers, whose `--set` goes to [`Args::setup`].
    fn lookback_params(&self) -> anyhow::Result<LookbackParams> {
        let mut p = LookbackParams::default();
        if self.tracker.kind().is_some() {
            return Ok(p);
        }
        if self.config.is_some() {
            bail!(
                "--config applies to sort, bytetrack and ocsort; set look-back parameters with --set"
            );
        }
        for a in &self.set {
            let (k, v) = split_assignment(a)?;
            p.set(k, v)?;
        }
        Ok(p)
    }
}

impl Args {
    /// The output folder (--out-dir) of a split or KITTI run.
    pub(crate) fn out_dir(&self) -> Option<PathBuf> {
        self.out_dir.clone()
    }
}

/// Runs `kestrel track`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let filter = args.filter();
    if args.list_params {
        match args.setup() {
            None => print!("{}", args.lookback_params()?.describe()),
            Some(setup) => print!("{}", setup.config(None)?.describe()),
        }
        return Ok(());
    }
    if !args.video.is_set()
        && let Some(flag) = args.video.frame_flags_given()
    {
        bail!(
            "{flag} applies to --video and --frames only; with --dets, --mot-dir or --kitti-dets the frames \
             run are the sequence's (seqinfo.ini's seqLength, the seqmap, --start-frame)"
        );
    }
    if args.kitti.is_set() {
        let setup = args
            .setup()
            .context("--kitti-dets runs a tracker by detection, not a look-back mode")?;
        let mut cfg =
            setup.config_from(kestrel::trackers::kitti::kitti_defaults(setup.kind), None)?;
        if args.per_class {
            cfg = cfg.per_class();
        }
        if stepper::uses_frames(&cfg) {
            bail!(
                "offset=flow computes CenterTrack's offsets on the frames, and --kitti-dets has none: \
                 use offset=none or offset=kalman, or track a sequence's frames with --frames DIR \
                 --dets FILE"
            );
        }
        let ttc = args.ttc.online(Some(
            args.frame_rate
                .unwrap_or(kestrel::trackers::kitti::KITTI_FPS),
        ))?;
        return super::track_kitti::run(
            &args.kitti,
            &cfg,
            args.out_dir.as_deref(),
            args.decimals,
            ttc,
        );
    }
    super::check_outputs(&[args.out.as_deref(), args.timing_json.as_deref()])?;
    if args.video.is_set() {
        if args.per_class || args.gmc_dir.is_some() {
            bail!("--per-class and --gmc-dir apply to --dets, --mot-dir and --kitti-dets runs");
        }
        // Check the parameters once up front, so a typo fails before the model loads.
        let params = args.lookback_params()?;
        if let Some(setup) = args.setup() {
            let cfg = setup.config(None)?;
            // The frames are of use to a tracker by detection on a detection file only for what is
            // drawn or streamed per frame, the embeddings, or the flow offsets.
            if args.dets.is_some()
                && args.video.reid_model.is_none()
                && !args.video.has_other_output()
                && !stepper::uses_frames(&cfg)
            {
                bail!(
                    "--dets with --frames replays a detection file through the look-back trackers; \
                     for {} give --dets FILE alone, or add --reid-model FILE.onnx to embed its boxes \
                     from the frames (or --render / --jsonl to draw or stream its tracks)",
                    args.tracker.name()
                );
            }
        }
        if args.out.is_none() && !args.video.has_other_output() {
            bail!(
                "--video/--frames need an output: --out FILE (the tracks), --jsonl FILE|- or --render FILE"
            );
        }
        return video::run(&args, args.out.as_deref(), filter, &params);
    }
    let Some(setup) = args.setup() else {
        bail!(
            "--tracker {} runs on frames: give --video FILE or --frames DIR with --model and --arch",
            args.tracker.name()
        );
    };
    // Check the parameters once up front, so a typo fails before any work.
    if stepper::uses_frames(&args.config(&setup, None)?) {
        bail!(
            "offset=flow computes CenterTrack's offsets on the frames: give them with --frames DIR (or \
             --video FILE) and the detections with --dets FILE"
        );
    }
    if setup.kind.needs_embeddings()
        && let Some(dets) = &args.dets
        && !kestrel::io::npy::is_npy_path(dets)
    {
        bail!(
            "{} compares appearance and {} has no features: give DeepSORT's detections with features \
             (--dets FILE.npy), or embed the boxes with --reid-model FILE.onnx and --frames / --video",
            setup.kind.name(),
            dets.display()
        );
    }
    if setup.kind.needs_embeddings() && args.mot_dir.is_some() {
        bail!(
            "{} compares appearance: --mot-dir reads text detections without features; track each \
             sequence with --dets SEQ.npy",
            setup.kind.name()
        );
    }
    let opts = DetOptions {
        skip_invalid: args.skip_invalid,
        ..Default::default()
    };
    // Each sequence with its result file and its images folder (for cmc=flow).
    let jobs: Vec<(Sequence, PathBuf, Option<PathBuf>)> = match (
        &args.dets,
        &args.mot_dir,
        &args.out_dir,
    ) {
        (Some(dets), None, _) => {
            let out = args.out.clone().context("--dets needs --out FILE")?;
            let images = args
                .seqinfo
                .as_deref()
                .and_then(Path::parent)
                .map(|d| d.join("img1"));
            vec![(
                Sequence::read(dets, args.seqinfo.as_deref(), &opts)?,
                out,
                images,
            )]
        }
        (None, Some(root), Some(out_dir)) => {
            let seqs = read_split_sequences(root, &args.det_name, &opts)?;
            kestrel::io::atomic::create_output_dir(out_dir)?;
            seqs.into_iter()
                .map(|s| {
                    let out = out_dir.join(format!("{}.txt", s.name));
                    let images = root.join(&s.name).join("img1");
                    (s, out, Some(images))
                })
                .collect()
        }
        _ => bail!(
            "give --dets FILE --out FILE, --mot-dir DIR --out-dir DIR, or --video FILE / --frames DIR \
             --model FILE --arch ARCH --out FILE (or --list-params)"
        ),
    };
    for (seq, _, _) in &jobs {
        if seq.dets.skipped() > 0 {
            eprintln!(
                "warning: {}: skipped {} invalid detection(s) (--skip-invalid)",
                seq.name,
                seq.dets.skipped()
            );
        }
    }
    if let Some(start) = args.start_frame {
        if let Some((s, _, _)) = jobs.iter().find(|(s, _, _)| start > s.last_frame) {
            bail!(
                "--start-frame {start} is past the last frame of {} ({}): nothing would be tracked",
                s.name,
                s.last_frame
            );
        }
    }
    let total_frames: u64 = jobs
        .iter()
        .map(|(s, _, _)| s.frames(args.start_frame).count() as u64)
        .sum();
    let bar = progress::bar("tracking", Some(total_frames), "frames", jobs.len() > 1);
    let (mut frames, mut rows, mut tracks, mut assoc) = (0u64, 0u64, 0u64, Duration::ZERO);
    for (seq, out, images) in &jobs {
        bar.set_message(seq.name.clone());
        let cfg = args.config(&setup, seq.frame_rate)?;
        let mut motion = args.motion(&cfg, seq, images.as_deref())?;
        let run = run_sequence_with_motion(
            &cfg,
            seq,
            args.start_frame,
            &filter,
            &mut motion,
            &mut || bar.inc(1),
        )?;
        let opts = WriteOptions {
            decimals: Some(args.decimals as usize),
            conf_decimals: cfg.reports_scores().then_some(args.decimals as usize),
        };
        let ttc = args.ttc.online(args.frame_rate.or(seq.frame_rate))?;
        ttc::write_mot(out, &run.rows, &opts, ttc)
            .with_context(|| format!("writing the results of {}", seq.name))?;
        frames += run.frames;
        rows += run.rows.len() as u64;
        tracks += run.tracks;
        assoc += run.assoc;
    }
    bar.finish_and_clear();

    let secs = assoc.as_secs_f64();
    // An empty input has no rate to report (not "inf frames/s").
    let fps = (secs > 0.0).then(|| frames as f64 / secs);
    let rate = fps.map_or_else(String::new, |f| format!(" = {f:.0} frames/s"));
    println!(
        "{}: {} sequence(s), {frames} frames, {tracks} tracks, {rows} rows; association {secs:.4} s{rate}",
        setup.kind.name(),
        jobs.len(),
    );
    if let Some(path) = &args.timing_json {
        let json = serde_json::json!({
            "frames": frames,
            "assoc_seconds": secs,
            "fps": fps,
        });
        write_atomic(path, |w| {
            writeln!(w, "{json}").map_err(|e| kestrel::Error::io(path, e))
        })?;
    }
    Ok(())
}
