//! Subcommands. Each file turns its flags into the library's config structs and calls the library.

pub mod bench;
pub mod demo;
pub mod detect;
pub mod eval;
pub mod flow;
pub mod lookback;
pub mod progress;
pub mod refine;
pub mod scene;
pub mod track;
pub mod track_kitti;
pub mod ttc;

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
    #[command(mut_arg("model", |a| a.help("ONNX detector file (e.g. yolox_nano.onnx), decoded as --arch says; needed with --video or --frames unless --dets gives the boxes")))]
    Track(track::Args),
    /// Evaluate tracker results against ground truth (TrackEval-exact), OTB or detection metrics.
    Eval(eval::Args),
    /// Sparse optical flow: track points or corners through a folder of frames.
    Flow(flow::Args),
    /// Run an ONNX object detector over frames or a video, writing MOTChallenge detection rows.
    #[command(mut_arg("model", |a| a.help("ONNX detector file (e.g. yolox_nano.onnx), decoded as --arch says (required)")))]
    Detect(detect::Args),
    /// Compute re-identification embeddings for detections with an ONNX model.
    Embed(detect::EmbedArgs),
    /// Look-back experiments: modes x skips sweep with latency and accuracy.
    #[command(mut_arg("model", |a| a.help("ONNX detector file (e.g. yolox_nano.onnx), decoded as --arch says; one of --dets, --model and --sim-from-gt gives the detector")))]
    Lookback(lookback::Args),
    /// Render a synthetic scene with ground truth in MOTChallenge layout.
    Scene(scene::Args),
    /// The end-to-end demo on an embedded synthetic scene (no downloads).
    Demo(demo::Args),
    /// Benchmarks that print figures and write JSON.
    Bench(bench::Args),
    /// Refine finished results offline: interpolation (linear, Gaussian-smoothed), short-track removal.
    Refine(refine::Args),
    /// Time to collision per object from its box scale, scored against KITTI's depth labels.
    Ttc(ttc::Args),
}

/// Dispatches a parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Track(a) => match a.out_dir() {
            Some(dir) => without_empty_dir(&dir, || track::run(a)),
            None => track::run(a),
        },
        Command::Eval(a) => eval::run(a),
        Command::Flow(a) => flow::run(a),
        Command::Detect(a) => detect::run(a),
        Command::Embed(a) => detect::run_embed(a),
        Command::Lookback(a) => lookback::run(a),
        Command::Scene(a) => without_empty_dir(&a.out.clone(), || scene::run(a)),
        Command::Demo(a) => without_empty_dir(&a.out.clone(), || demo::run(a)),
        Command::Bench(a) => bench::run(a),
        Command::Refine(a) => without_empty_dir(&a.out.clone(), || refine::run(a)),
        Command::Ttc(a) => ttc::run(a),
    }
}

/// Runs `f`, a command writing into the output folder `dir`; when it fails, removes `dir` again if the
/// run created it and left it empty, so that a failed run leaves no empty output folder behind (a
/// folder holding files, or one that was there before, stays).
fn without_empty_dir(
    dir: &std::path::Path,
    f: impl FnOnce() -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let existed = dir.exists();
    if !existed {
        // A missing parent is refused as for an output file (`--out` and `--out-dir` alike).
        kestrel::io::atomic::check_destination(dir)?;
    }
    let r = f();
    if r.is_err() && !existed && dir.is_dir() {
        // Fails, and so keeps the folder, when it is not empty.
        let _ = std::fs::remove_dir(dir);
    }
    r
}

/// Writes `v` as pretty JSON and a newline to `path`, atomically (no half-written file on error).
pub fn write_json(path: &std::path::Path, v: &serde_json::Value) -> anyhow::Result<()> {
    let text = serde_json::to_string_pretty(v)? + "\n";
    kestrel::io::atomic::write_atomic_bytes(path, text.as_bytes())?;
    Ok(())
}

/// Checks every output path given (a directory that exists, not a directory itself) before a command
/// starts its work; `-` (standard output) is skipped.
pub fn check_outputs(paths: &[Option<&std::path::Path>]) -> anyhow::Result<()> {
    for p in paths.iter().flatten() {
        if p.as_os_str() != "-" {
            kestrel::io::atomic::check_destination(p)?;
        }
    }
    Ok(())
}

/// The frame files of `dir` in frame order ([`kestrel::io::frames::list_images`]), the first `limit` of
/// them; fewer than `min` is an error naming the folder, so no command runs on an empty or too short list.
pub fn frame_files(
    dir: &std::path::Path,
    limit: Option<usize>,
    min: usize,
) -> anyhow::Result<Vec<std::path::PathBuf>> {
    let mut files = kestrel::io::frames::list_images(dir)?;
    if let Some(n) = limit {
        files.truncate(n);
    }
    if files.len() < min.max(1) {
        let kinds: Vec<String> = kestrel::io::frames::IMAGE_EXTENSIONS
            .iter()
            .map(|e| format!(".{e}"))
            .collect();
        if files.is_empty() {
            anyhow::bail!("{}: no frames ({}) found", dir.display(), kinds.join("/"));
        }
        anyhow::bail!(
            "{}: {} frame(s), need at least {min}",
            dir.display(),
            files.len()
        );
    }
    Ok(files)
}

/// `value_parser` for `--video`: a file that exists, so that a typo is reported before a model loads (which
/// takes seconds) rather than after; a folder is pointed to `--frames`.
pub fn video_file(s: &str) -> Result<std::path::PathBuf, String> {
    let p = std::path::PathBuf::from(s);
    if p.is_dir() {
        return Err(format!(
            "{s} is a folder; --video takes a video file (a folder of images goes to --frames)"
        ));
    }
    if !p.is_file() {
        return Err(format!("{s}: no such video file"));
    }
    Ok(p)
}

/// The problem with `p` as a folder of frames, if any; `video_flag` says whether the command also takes
/// `--video` (otherwise a video must be decoded into a folder first).
fn frames_problem(p: &std::path::Path, video_flag: bool) -> Option<String> {
    let s = p.display();
    if p.is_file() {
        return Some(if video_flag {
            format!("{s} is a file; --frames takes a folder of images: for a video use --video {s}")
        } else {
            format!(
                "{s} is a file; --frames takes a folder of images: decode a video into one first \
                 (ffmpeg -i {s} DIR/%06d.png)"
            )
        });
    }
    (!p.is_dir()).then(|| format!("{s}: no such folder"))
}

/// `value_parser` for `--frames` of a command that also takes `--video`: an existing folder.
pub fn frames_dir(s: &str) -> Result<std::path::PathBuf, String> {
    let p = std::path::PathBuf::from(s);
    frames_problem(&p, true).map_or(Ok(p), Err)
}

/// `value_parser` for `--frames` of a command without `--video`: an existing folder.
pub fn frames_dir_only(s: &str) -> Result<std::path::PathBuf, String> {
    let p = std::path::PathBuf::from(s);
    frames_problem(&p, false).map_or(Ok(p), Err)
}

/// The sub-folders of `dir` that hold a `seqinfo.ini` (MOTChallenge sequences), by name.
fn sequence_folders(dir: &std::path::Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| e.path().join("seqinfo.ini").is_file())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// Why `dir` is not a MOTChallenge split folder (`<dir>/<SEQ>/seqinfo.ini`) when it is one level off: a
/// sequence folder (it holds `seqinfo.ini` itself; `one_sequence` ends the advice to use its parent) or a benchmark
/// folder (its sub-folders are splits, such as `MOT17/train` and `MOT17/val_half`). `None` otherwise, and
/// for a folder that is neither (the reader's own error then says what it lacks).
pub fn split_folder_problem(dir: &std::path::Path, one_sequence: &str) -> Option<String> {
    let d = dir.display();
    if dir.join("seqinfo.ini").is_file() {
        let parent = dir
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .map_or_else(|| "..".to_string(), |p| p.display().to_string());
        return Some(format!(
            "{d} is a sequence folder (it holds seqinfo.ini), not a split: use its parent ({parent}){one_sequence}"
        ));
    }
    if !sequence_folders(dir).is_empty() {
        return None;
    }
    let mut splits: Vec<String> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| !sequence_folders(&e.path()).is_empty())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    splits.sort();
    let example = splits
        .iter()
        .find(|s| s.as_str() == "val_half")
        .or(splits.first())?;
    Some(format!(
        "{d} is a benchmark folder, not a split: point at a split such as {} (its splits: {})",
        dir.join(example).display(),
        splits.join(", ")
    ))
}

/// `value_parser` for a float option: any finite number (NaN and infinities are refused by name).
pub fn finite(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(format!("expected a finite number, found {s:?}")),
        Err(_) => Err(format!("expected a number, found {s:?}")),
    }
}

/// `value_parser` for an `f32` option: a finite number that fits in `f32`.
pub fn finite_f32(s: &str) -> Result<f32, String> {
    let v = finite(s)?;
    if v.abs() > f32::MAX as f64 {
        return Err(format!(
            "expected a number of magnitude below 3.4e38, found {s:?}"
        ));
    }
    Ok(v as f32)
}

/// `value_parser` for an `f32` fraction or score threshold (`0..=1`).
pub fn fraction_f32(s: &str) -> Result<f32, String> {
    fraction(s).map(|v| v as f32)
}

/// The longest detector time an option takes, in milliseconds (an hour; longer values only hang a run).
pub const MAX_DETECTOR_MS: f64 = 3_600_000.0;

/// `value_parser` for a detector time in milliseconds: `0..=MAX_DETECTOR_MS`.
pub fn detector_ms(s: &str) -> Result<f64, String> {
    match finite(s) {
        Ok(v) if (0.0..=MAX_DETECTOR_MS).contains(&v) => Ok(v),
        _ => Err(format!(
            "expected a detector time of 0 to {MAX_DETECTOR_MS} ms (an hour), found {s:?}"
        )),
    }
}

/// `value_parser` for a number >= 0.
pub fn non_negative(s: &str) -> Result<f64, String> {
    match finite(s)? {
        v if v >= 0.0 => Ok(v),
        _ => Err(format!("expected a number >= 0, found {s:?}")),
    }
}

/// `value_parser` for a fraction, probability or overlap threshold: a number in `0..=1`.
pub fn fraction(s: &str) -> Result<f64, String> {
    match finite(s)? {
        v if (0.0..=1.0).contains(&v) => Ok(v),
        _ => Err(format!("expected a number between 0 and 1, found {s:?}")),
    }
}

/// `value_parser` for a `--plot` file: its extension says the format, `.png` or `.svg` (any case).
pub fn plot_path(s: &str) -> Result<std::path::PathBuf, String> {
    let p = std::path::PathBuf::from(s);
    match p
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
    {
        Some(e) if e == "png" || e == "svg" => Ok(p),
        _ => Err(format!(
            "expected a file name ending in .png or .svg, found {s:?}"
        )),
    }
}

/// `value_parser` for a `--plot` file written as PNG only: its name must end in `.png` (any case).
pub fn png_path(s: &str) -> Result<std::path::PathBuf, String> {
    let p = std::path::PathBuf::from(s);
    match p.extension().and_then(|e| e.to_str()) {
        Some(e) if e.eq_ignore_ascii_case("png") => Ok(p),
        _ => Err(format!("expected a file name ending in .png, found {s:?}")),
    }
}

/// `value_parser` for a count that must be at least 1 (`--max-frames`).
pub fn at_least_one(s: &str) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(v) if v >= 1 => Ok(v),
        _ => Err(format!("expected a whole number >= 1, found {s:?}")),
    }
}

/// The most worker threads a `--threads` option takes (a pool of 100,000 threads only thrashes).
pub const MAX_THREADS: usize = 1024;

/// `value_parser` for `--threads`: `0..=MAX_THREADS`.
pub fn threads(s: &str) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(v) if v <= MAX_THREADS => Ok(v),
        _ => Err(format!(
            "expected a thread count 0..={MAX_THREADS}, found {s:?}"
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_files_lists_in_order_and_refuses_too_few() {
        let dir = std::env::temp_dir().join(format!("kestrel_frame_files_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let e = frame_files(&dir, None, 1).unwrap_err().to_string();
        assert!(e.ends_with("no frames (.jpg/.jpeg/.png/.bmp) found"), "{e}");
        for n in ["000002.jpg", "000001.png", "notes.txt", "000003.JPEG"] {
            std::fs::write(dir.join(n), b"").unwrap();
        }
        let names = |v: Vec<std::path::PathBuf>| -> Vec<String> {
            v.iter()
                .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
                .collect()
        };
        assert_eq!(
            names(frame_files(&dir, None, 3).unwrap()),
            ["000001.png", "000002.jpg", "000003.JPEG"]
        );
        assert_eq!(
            names(frame_files(&dir, Some(2), 2).unwrap()),
            ["000001.png", "000002.jpg"]
        );
        let e = frame_files(&dir, Some(1), 2).unwrap_err().to_string();
        assert!(e.ends_with(": 1 frame(s), need at least 2"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn number_parsers_refuse_what_would_silently_misbehave() {
        assert_eq!(finite("2.5"), Ok(2.5));
        assert!(finite("nan").unwrap_err().contains("finite"));
        assert!(finite("inf").is_err());
        assert!(finite("x").unwrap_err().contains("a number"));
        assert!(finite_f32("1e300").is_err());
        assert_eq!(finite_f32("0.5"), Ok(0.5));
        assert!(non_negative("-1").is_err());
        assert_eq!(non_negative("0"), Ok(0.0));
        assert!(fraction("1.5").is_err());
        assert_eq!(fraction("1"), Ok(1.0));
        assert_eq!(threads("0"), Ok(0));
        assert!(threads("100000").is_err());
        assert!(detector_ms("-3").unwrap_err().contains("detector time"));
        assert!(detector_ms("1e30").is_err());
        assert!(plot_path("out/p.xyz").is_err());
        assert!(plot_path("p.SVG").is_ok() && plot_path("p.png").is_ok());
        assert!(png_path("p.svg").is_err() && png_path("p.PNG").is_ok());
        assert_eq!(detector_ms("150"), Ok(150.0));
    }
}
