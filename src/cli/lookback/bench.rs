//! `kestrel bench lookback`: the look-back modes against detecting every frame, in real time, side by side.

use super::{lookback_params, note_unused_dets};
use anyhow::Context;
use kestrel::io::frames::list_images;
use kestrel::lookback::{Clock, DetectorSource, FileDetector, LookbackParams, Mode};
use std::path::PathBuf;

/// Flags of `kestrel bench lookback`.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// Folder of frames (.jpg/.png/.bmp), read in file-name order, paced like a camera.
    #[arg(long, value_parser = crate::cli::frames_dir_only)]
    pub frames: PathBuf,
    /// MOTChallenge detection file of every frame: the detector thread answers from it, padded to --det-ms.
    #[arg(long)]
    pub dets: Option<PathBuf>,
    /// An ONNX detector run in the detector thread (with --arch and the other detector flags).
    #[command(flatten)]
    pub model: Box<crate::cli::detect::ModelArgs>,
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
    crate::cli::check_outputs(&[args.json.as_deref()])?;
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
            None => args.model.source(args.model.load()?),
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
        crate::cli::write_json(p, &doc)?;
        eprintln!("wrote {}", p.display());
    }
    Ok(())
}
