//! `kestrel bench ...`: benchmarks that print figures and write JSON.

use clap::Subcommand;

/// Benchmarks.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    what: What,
}

#[derive(Debug, Subcommand)]
enum What {
    /// Corners + Lucas-Kanade timing per frame pair.
    Flow(super::flow::BenchArgs),
    /// Evaluation speed (HOTA + CLEAR + Identity) over a results folder.
    Eval(super::eval::BenchArgs),
    /// Detector stage timings (decode, preprocess, inference, postprocess).
    Detect(super::detect::BenchArgs),
    /// Real-time latency of the look-back modes against detecting every frame, side by side.
    Lookback(super::lookback::BenchArgs),
    /// Memory over a long synthetic run: a tracker on a seeded crowd, or a look-back mode on a rendered
    /// scene (virtual clock), resident memory sampled at the start, after the warm-up and at the end.
    Soak(SoakArgs),
}

/// Flags of `kestrel bench soak`.
#[derive(Debug, clap::Args)]
pub struct SoakArgs {
    /// sort, bytetrack, ocsort, centertrack, or a look-back mode (lookback, lookback-plus, ...).
    #[arg(long, value_parser = soak_subject)]
    pub tracker: kestrel::soak::Subject,
    /// Frames to run (a look-back mode renders at most 999999).
    #[arg(long, default_value_t = 100_000, value_parser = crate::cli::at_least_one)]
    pub frames: usize,
    /// Seed of the crowd or the scene.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Trackers: the crowd's places (objects walking at once at most).
    #[arg(long, default_value_t = 40, value_parser = crate::cli::at_least_one)]
    pub population: usize,
    /// Look-back modes: the skip.
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(0..=kestrel::lookback::MAX_SKIP as i64))]
    pub skip: u32,
    /// Write {"frames", "seconds", "rss_start_kb", "rss_after_warmup_kb", "rss_end_kb", "rss_peak_kb", ...}
    /// here.
    #[arg(long, value_name = "FILE")]
    pub json: Option<std::path::PathBuf>,
}

fn soak_subject(s: &str) -> Result<kestrel::soak::Subject, String> {
    s.parse().map_err(|e: kestrel::Error| e.to_string())
}

/// Runs `kestrel bench soak`: prints the figures and the growth after the warm-up in bytes per frame.
fn run_soak(a: SoakArgs) -> anyhow::Result<()> {
    use kestrel::soak::{SoakConfig, run_soak};
    super::check_outputs(&[a.json.as_deref()])?;
    let mut cfg = SoakConfig::new(a.tracker, a.frames);
    cfg.seed = a.seed;
    cfg.population = a.population;
    cfg.skip = a.skip;
    let r = run_soak(&cfg, &mut |_| {})?;
    let growth = r.growth_bytes_per_frame();
    println!(
        "kestrel bench soak: {} over {} frames in {:.1} s ({:.0} frames/s); {} objects appeared, largest \
         id {}, at most {} tracks in a frame",
        r.subject,
        r.frames,
        r.seconds,
        r.frames as f64 / r.seconds.max(1e-9),
        r.objects,
        r.largest_id,
        r.most_tracks
    );
    println!(
        "RSS KiB: start {}, after warm-up ({} frames) {}, end {}, peak {}; growth after warm-up {growth:.3} \
         bytes/frame",
        r.rss_start_kb, r.warmup_frames, r.rss_after_warmup_kb, r.rss_end_kb, r.rss_peak_kb
    );
    if let Some(p) = &a.json {
        let mut doc = serde_json::to_value(&r)?;
        doc["growth_bytes_per_frame"] = serde_json::json!(growth);
        super::write_json(p, &doc)?;
        eprintln!("wrote {}", p.display());
    }
    Ok(())
}

/// Runs the chosen benchmark.
pub fn run(args: Args) -> anyhow::Result<()> {
    match args.what {
        What::Flow(a) => super::flow::run_bench(a),
        What::Eval(a) => super::eval::run_bench(a),
        What::Detect(a) => super::detect::run_bench(a),
        What::Lookback(a) => super::lookback::run_bench(a),
        What::Soak(a) => run_soak(a),
    }
}
