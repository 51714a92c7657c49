//! Subcommands. Each file turns its flags into the library's config structs and calls the library.

pub mod bench;
pub mod demo;
pub mod detect;
pub mod eval;
pub mod flow;
pub mod lookback;
pub mod scene;
pub mod track;

use clap::{Parser, Subcommand};

/// Low-latency multi-object tracking: trackers, look-back tracking, optical flow, ONNX detection, evaluation.
#[derive(Debug, Parser)]
#[command(name = "kestrel", version, about, long_about = None, propagate_version = true)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run a tracker over detections (a file, a MOTChallenge split) or a video with a detector.
    Track(track::Args),
    /// Evaluate tracker results against ground truth (TrackEval-exact), OTB or detection metrics.
    Eval(eval::Args),
    /// Sparse optical flow: track points or corners through a folder of frames.
    Flow(flow::Args),
    /// Run an ONNX object detector over frames or a video, writing MOTChallenge detection rows.
    Detect(detect::Args),
    /// Compute re-identification embeddings for detections with an ONNX model.
    Embed(detect::EmbedArgs),
    /// Look-back experiments: modes x skips sweep with latency and accuracy.
    Lookback(lookback::Args),
    /// Render a synthetic scene with ground truth in MOTChallenge layout.
    Scene(scene::Args),
    /// The end-to-end demo on an embedded synthetic scene (no downloads).
    Demo(demo::Args),
    /// Benchmarks that print figures and write JSON.
    Bench(bench::Args),
}

/// Dispatches a parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Track(a) => track::run(a),
        Command::Eval(a) => eval::run(a),
        Command::Flow(a) => flow::run(a),
        Command::Detect(a) => detect::run(a),
        Command::Embed(a) => detect::run_embed(a),
        Command::Lookback(a) => lookback::run(a),
        Command::Scene(a) => scene::run(a),
        Command::Demo(a) => demo::run(a),
        Command::Bench(a) => bench::run(a),
    }
}

/// Writes `v` as pretty JSON and a newline to `path`, atomically (no half-written file on error).
pub fn write_json(path: &std::path::Path, v: &serde_json::Value) -> anyhow::Result<()> {
    let text = serde_json::to_string_pretty(v)? + "\n";
    kestrel::io::atomic::write_atomic_bytes(path, text.as_bytes())?;
    Ok(())
}
