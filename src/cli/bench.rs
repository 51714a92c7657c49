//! `kestrel bench ...`: benchmarks that print figures and write JSON.

use clap::Subcommand;
use std::path::PathBuf;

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
    /// Association frames/s of a tracker on preloaded detections (optionally with synthetic features).
    Track(TrackBenchArgs),
}

/// Flags of `kestrel bench track`.
#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("input").args(["dets", "mot_dir"]).required(true)))]
pub struct TrackBenchArgs {
    /// The tracker to time.
    #[arg(long)]
    tracker: kestrel::trackers::TrackerKind,
    /// One detection file (MOTChallenge text, or DeepSORT's `.npy` with features).
    #[arg(long, value_name = "FILE")]
    dets: Option<PathBuf>,
    /// Its seqinfo.ini (frame rate, last frame).
    #[arg(long, value_name = "FILE", requires = "dets")]
    seqinfo: Option<PathBuf>,
    /// A MOTChallenge split folder: every <SEQ>/det/<det-name>.
    #[arg(long, value_name = "DIR")]
    mot_dir: Option<PathBuf>,
    /// Detection file name inside each <SEQ>/det/ for --mot-dir.
    #[arg(long, value_name = "NAME", default_value = "det.txt")]
    det_name: String,
    /// Attach a deterministic random unit vector to every detection, from one SplitMix64 generator
    /// seeded with SEED (replacing any features of the input).
    #[arg(long, value_name = "SEED")]
    synthetic_embeddings: Option<u64>,
    /// Width of the synthetic vectors; with features from the input, the width they must have.
    #[arg(long, value_name = "D", value_parser = crate::cli::at_least_one)]
    embeddings_dim: Option<usize>,
    /// Set a tracker parameter (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Timed passes (fresh trackers each); the fastest and the median are reported.
    #[arg(long, value_name = "N", default_value_t = 5, value_parser = crate::cli::at_least_one)]
    repeat: usize,
}

/// Runs `kestrel bench track`.
fn run_track(a: TrackBenchArgs) -> anyhow::Result<()> {
    use anyhow::bail;
    use kestrel::io::mot::DetOptions;
    use kestrel::trackers::bench::{bench_track, with_synthetic_embeddings};
    use kestrel::trackers::{Sequence, TrackerSetup, read_split_sequences};
    let setup = TrackerSetup {
        set: a.set.clone(),
        ..TrackerSetup::new(a.tracker)
    };
    setup.config(None)?;
    let opts = DetOptions::default();
    let mut seqs = match (&a.dets, &a.mot_dir) {
        (Some(d), _) => vec![Sequence::read(d, a.seqinfo.as_deref(), &opts)?],
        (None, Some(root)) => read_split_sequences(root, &a.det_name, &opts)?,
        (None, None) => bail!("give --dets FILE or --mot-dir DIR"),
    };
    let dim = a.embeddings_dim;
    for s in &mut seqs {
        if let Some(seed) = a.synthetic_embeddings {
            s.dets = with_synthetic_embeddings(&s.dets, dim.unwrap_or(512), seed)?;
        } else if let Some(want) = dim {
            let found = s
                .dets
                .iter()
                .flat_map(|(_, d)| d)
                .find_map(|d| d.embedding.as_ref());
            match found {
                Some(e) if e.len() == want => {}
                Some(e) => bail!(
                    "{}: features of width {}, --embeddings-dim {want}",
                    s.name,
                    e.len()
                ),
                None => bail!(
                    "{}: no features to check --embeddings-dim against (add --synthetic-embeddings SEED)",
                    s.name
                ),
            }
        }
        if a.tracker.needs_embeddings()
            && s.dets
                .iter()
                .flat_map(|(_, d)| d)
                .any(|d| d.embedding.is_none())
        {
            bail!(
                "{} compares appearance and {} has detections without features: give a .npy with \
                 features or --synthetic-embeddings SEED",
                a.tracker.name(),
                s.name
            );
        }
    }
    let b = bench_track(&seqs, a.repeat, &|s: &Sequence| setup.config(s.frame_rate))?;
    let feats = match (a.synthetic_embeddings, dim) {
        (Some(seed), d) => format!("synthetic {}-d features, seed {seed}", d.unwrap_or(512)),
        (None, _) => "the input's features, if any".to_string(),
    };
    println!(
        "{}: {} sequence(s), {} frames per pass, {feats}; association {:.0} frames/s (best of {}), {:.0} \
         frames/s (median)",
        a.tracker.name(),
        seqs.len(),
        b.frames,
        b.best_fps(),
        b.seconds.len(),
        b.median_fps()
    );
    Ok(())
}

/// Runs the chosen benchmark.
pub fn run(args: Args) -> anyhow::Result<()> {
    match args.what {
        What::Flow(a) => super::flow::run_bench(a),
        What::Eval(a) => super::eval::run_bench(a),
        What::Detect(a) => super::detect::run_bench(a),
        What::Lookback(a) => super::lookback::run_bench(a),
        What::Track(a) => run_track(a),
    }
}
