//! `kestrel demo`: the end-to-end demo on a generated scene (no downloads, no data from elsewhere).

use super::lookback::SimArgs;
use anyhow::Context;
use indicatif::ProgressBar;
use kestrel::lookback::demo::{DemoConfig, DemoProgress, run_demo, table_text};
use kestrel::lookback::{Mode, parse_skips};
use kestrel::viz::demo::write_outputs;
use std::path::PathBuf;
use std::sync::Mutex;

/// Flags of `kestrel demo`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Output folder (scene, report.html, results.json, plots, preview video).
    #[arg(long, default_value = "kestrel-demo")]
    pub out: PathBuf,
    /// A quick, small run (256x144, 30 frames, 3 modes, skips 0 and 2), as the tests use.
    #[arg(long)]
    pub small: bool,
    /// Scene width in pixels (default 640, 256 with --small).
    #[arg(long)]
    pub width: Option<u32>,
    /// Scene height in pixels (default 360, 144 with --small).
    #[arg(long)]
    pub height: Option<u32>,
    /// Number of frames (default 150, 30 with --small).
    #[arg(long)]
    pub frames: Option<u32>,
    /// Number of moving objects (default 8, 4 with --small).
    #[arg(long)]
    pub objects: Option<u32>,
    /// Scene seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Modes (comma-separated): lookback, lookback-plus, motion-off, roi-every-frame, full-frame-flow,
    /// every-frame, interp-delayed (default: all; three with --small).
    #[arg(long)]
    pub modes: Option<String>,
    /// Skips of lookback, lookback-plus and motion-off: `0-9`, `0,2,4` (default 0-9; 0,2 with --small).
    #[arg(long)]
    pub skips: Option<String>,
    /// Skips of the costlier baselines roi-every-frame, full-frame-flow, interp-delayed (default 0,3,6,9;
    /// 0,2 with --small).
    #[arg(long)]
    pub baseline_skips: Option<String>,
    /// Detector time D in milliseconds.
    #[arg(long, default_value_t = 30.0, value_parser = crate::cli::detector_ms, allow_negative_numbers = true)]
    pub det_ms: f64,
    /// Simulated-detector noise, misses and false positives.
    #[command(flatten)]
    pub sim: SimArgs,
    /// Set a look-back parameter for every mode (repeatable), e.g. `--set plus.points=50`; the names are
    /// those of `kestrel lookback --list-params`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// The skip shown in the annotated preview.
    #[arg(long)]
    pub preview_skip: Option<u32>,
    /// Do not write the annotated video (the report's preview is still made).
    #[arg(long)]
    pub no_video: bool,
    /// No progress bars.
    #[arg(long)]
    pub quiet: bool,
}

struct Bars {
    quiet: bool,
    bar: Mutex<Option<ProgressBar>>,
}

impl DemoProgress for Bars {
    fn stage(&self, name: &str, total: u64) {
        if self.quiet {
            return;
        }
        let mut bar = self.bar.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(b) = bar.take() {
            b.finish_and_clear();
        }
        *bar = Some(super::progress::bar(name, Some(total), "steps", true));
    }
    fn tick(&self) {
        if let Some(b) = self.bar.lock().unwrap_or_else(|e| e.into_inner()).as_ref() {
            b.inc(1);
        }
    }
}

/// Runs `kestrel demo`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let mut cfg = if args.small {
        DemoConfig::small(&args.out)
    } else {
        DemoConfig::full(&args.out)
    };
    if let Some(w) = args.width {
        cfg.scene.width = w;
    }
    if let Some(h) = args.height {
        cfg.scene.height = h;
    }
    if let Some(f) = args.frames {
        cfg.scene.frames = f;
    }
    if let Some(o) = args.objects {
        cfg.scene.objects = o;
    }
    cfg.scene.seed = args.seed;
    if let Some(m) = &args.modes {
        cfg.modes = Mode::parse_list(m)?;
    }
    if let Some(s) = &args.skips {
        cfg.skips = parse_skips(s).context("--skips")?;
    }
    if let Some(s) = &args.baseline_skips {
        cfg.baseline_skips = parse_skips(s).context("--baseline-skips")?;
    }
    for a in &args.set {
        let (k, v) = kestrel::trackers::params::split_assignment(a)?;
        cfg.params.set(k, v)?;
    }
    if let Some(p) = args.preview_skip {
        cfg.preview_skip = p;
    }
    cfg.detector_ms = args.det_ms;
    let sim = args.sim.params();
    cfg.detector.noise = sim.noise;
    cfg.detector.miss_rate = sim.miss_rate;
    cfg.detector.false_positives = sim.false_positives;
    cfg.video = !args.no_video;

    let bars = Bars {
        quiet: args.quiet,
        bar: Mutex::new(None),
    };
    let mut result = run_demo(&cfg, &bars)?;
    let o = write_outputs(&cfg, &mut result, &bars)?;
    if let Some(b) = bars.bar.lock().unwrap_or_else(|e| e.into_inner()).take() {
        b.finish_and_clear();
    }

    println!(
        "kestrel demo: {}x{}, {} frames, {} objects; simulated detector D = {} ms; NCD TP threshold {:.4} \
         (calibrated on {})\n",
        cfg.scene.width,
        cfg.scene.height,
        cfg.scene.frames,
        result.scene.objects,
        cfg.detector_ms,
        result.ncd_threshold,
        result.reference
    );
    print!("{}", table_text(&result));
    if let Some(n) = &o.video_notice {
        eprintln!("\nnote: {n}");
    }
    println!("\noutputs in {}:", cfg.out.display());
    println!("  report      {}", o.report.display());
    println!("  raw results {}", o.json.display());
    println!("  plots       {}", cfg.out.join("plots").display());
    if let Some(v) = &o.video {
        println!("  video       {}", v.display());
    }
    println!(
        "  scene       {} (MOTChallenge layout)",
        o.sequence.display()
    );
    println!("finished in {:.1} s", result.timings.total_s);
    Ok(())
}
