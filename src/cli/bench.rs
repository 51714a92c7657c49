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
}

/// Runs the chosen benchmark.
pub fn run(args: Args) -> anyhow::Result<()> {
    match args.what {
        What::Flow(a) => super::flow::run_bench(a),
        What::Eval(a) => super::eval::run_bench(a),
        What::Detect(a) => super::detect::run_bench(a),
        What::Lookback(a) => super::lookback::run_bench(a),
    }
}
