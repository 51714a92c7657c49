//! `kestrel detect`, `kestrel embed` and `kestrel bench detect`: flags to [`kestrel::detect`] options.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, bail};
use indicatif::ProgressBar;
use kestrel::detect::classes::ClassNames;
use kestrel::detect::reid::{EmbedderOptions, EmbeddingRow, OnnxEmbedder};
use kestrel::detect::source::FrameSource;
use kestrel::detect::{
    Arch, Backend, Detector, DetectorOptions, FirstFramesCheck, OnnxDetector, StageTimes,
};
use kestrel::io::atomic::write_atomic;

/// Model flags shared by the commands that run a detector (`detect`, `bench detect`, `lookback`). `--model`
/// and `--arch` are checked by [`ModelArgs::load`], so that commands with other detector sources (a
/// detection file) can take the same flags.
#[derive(Debug, clap::Args)]
pub struct ModelArgs {
    /// ONNX detector file (e.g. yolox_nano.onnx), decoded as --arch says.
    #[arg(long, value_name = "FILE")]
    pub model: Option<PathBuf>,
    /// Detector family, which fixes preprocessing and output decoding: yolox, yolov5 (also v7), yolov8 (also
    /// v11), fastestdet. Needed with --model.
    #[arg(long, value_parser = parse_arch)]
    arch: Option<Arch>,
    /// ONNX runtime: auto (onnxruntime when this build has the `ort` feature and its library is found at
    /// ORT_DYLIB_PATH or in the Python environment of KESTREL_PYTHON, VIRTUAL_ENV or python3; tract
    /// otherwise; stderr says which ran), tract (pure Rust, built in) or ort.
    #[arg(long, default_value = "auto", value_parser = parse_backend)]
    pub(crate) backend: Backend,
    /// Network input size, `N` (square) or `WxH`; default: the size fixed in the model.
    #[arg(long, value_name = "N|WxH", value_parser = parse_size)]
    input_size: Option<(u32, u32)>,
    /// Keep boxes whose score (objectness x class) is above this.
    #[arg(long, default_value_t = 0.3, value_parser = crate::cli::fraction_f32, allow_negative_numbers = true)]
    conf: f32,
    /// NMS IoU threshold: a box overlapping a higher-scoring box of its class by more than this is dropped.
    #[arg(long, default_value_t = 0.45, value_parser = crate::cli::fraction, allow_negative_numbers = true)]
    nms: f64,
    /// Classes to keep, comma-separated names (from --names) or 0-based indices, e.g. `person,car`;
    /// default: all.
    #[arg(long, value_name = "LIST")]
    classes: Option<String>,
    /// Class names file, one per line, in model order; default: the built-in COCO-80 list.
    #[arg(long, value_name = "FILE")]
    names: Option<PathBuf>,
    /// Let boxes of different classes suppress each other in NMS.
    #[arg(long)]
    class_agnostic: bool,
    /// Keep at most this many boxes per frame (highest scores first).
    #[arg(long, value_name = "N", value_parser = crate::cli::at_least_one)]
    max_det: Option<usize>,
    /// Inference threads (tract runs on 1; ort uses this many intra-op threads).
    #[arg(long, default_value_t = 1, value_parser = crate::cli::threads)]
    pub(crate) threads: usize,
}

/// Parses `--arch` (shared by every command that loads a detector).
pub(crate) fn parse_arch(s: &str) -> Result<Arch, String> {
    Arch::parse(s).map_err(|e| e.to_string())
}

/// Parses `--backend`.
pub(crate) fn parse_backend(s: &str) -> Result<Backend, String> {
    Backend::parse(s).map_err(|e| e.to_string())
}

/// Parses `--input-size` as `N` or `WxH`.
pub(crate) fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let parse = |v: &str| {
        v.trim()
            .parse::<u32>()
            .ok()
            .filter(|&n| n > 0)
            .ok_or_else(|| format!("`{s}` is not a size: expected N or WxH with positive integers"))
    };
    match s.split_once(['x', 'X']) {
        Some((w, h)) => Ok((parse(w)?, parse(h)?)),
        None => {
            let n = parse(s)?;
            Ok((n, n))
        }
    }
}

impl ModelArgs {
    fn options(&self) -> anyhow::Result<DetectorOptions> {
        // Read even without --classes, so that a wrong path is an error rather than ignored.
        let names = match &self.names {
            Some(p) => ClassNames::read(p)?,
            None => ClassNames::coco80(),
        };
        let classes = match &self.classes {
            None => None,
            Some(spec) => Some(names.parse_filter(spec)?),
        };
        Ok(DetectorOptions {
            backend: self.backend,
            input_size: self.input_size,
            conf: self.conf,
            nms: self.nms,
            classes,
            class_agnostic_nms: self.class_agnostic,
            max_detections: self.max_det.unwrap_or(usize::MAX),
            threads: self.threads,
            preprocess: None,
        })
    }

    /// The model file and family; an error naming the missing flag when either is not given.
    pub fn model_and_arch(&self) -> anyhow::Result<(&Path, Arch)> {
        let model = self
            .model
            .as_deref()
            .context("a detector is needed: give --model FILE.onnx")?;
        let arch = self
            .arch
            .context("--model needs --arch: yolox, yolov5, yolov8 or fastestdet")?;
        Ok((model, arch))
    }

    /// Loads the detector. The first load of a run says on stderr what was loaded and how long it took;
    /// later ones (a real-clock sweep loads one detector per run) say nothing, so the line is printed once.
    pub fn load(&self) -> anyhow::Result<OnnxDetector> {
        static TOLD: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);
        let (model, arch) = self.model_and_arch()?;
        refuse_reid_model(model)?;
        let opts = self.options()?;
        let t = Instant::now();
        let det = OnnxDetector::new(model, arch, &opts)
            .with_context(|| format!("loading {}", model.display()))?;
        let (w, h) = det.input_size();
        if !TOLD.swap(true, std::sync::atomic::Ordering::Relaxed) {
            eprintln!(
                "{}: {} on {}, input {w}x{h}, prepared in {:.2} s",
                model.display(),
                arch.name(),
                det.backend_choice().describe(),
                t.elapsed().as_secs_f64()
            );
        }
        Ok(det)
    }

    /// The warning for a detector that found no box in its first `frames` frames.
    pub fn no_box_warning(&self, frames: usize) -> String {
        let model = self
            .model
            .as_deref()
            .map_or_else(String::new, |m| format!("{}: ", m.display()));
        let arch = self.arch.map_or("?", Arch::name);
        let classes = self.classes.as_deref().map_or_else(String::new, |c| {
            format!(" of the classes --classes {c} keeps")
        });
        format!(
            "warning: {model}no box above --conf {} in the first {frames} frames{classes}. If the frames show \
             objects, check that --arch {arch} is the model's family (yolox, yolov5, yolov8, fastestdet: \
             another family's output decodes to nothing), then try a lower --conf",
            self.conf
        )
    }

    /// `det` as the look-back pipeline's detector, telling on stderr (once) when its first frames give no
    /// box at all.
    pub fn source(&self, det: OnnxDetector) -> Box<dyn kestrel::lookback::DetectorSource> {
        Box::new(CheckedSource {
            det,
            check: FirstFramesCheck::default(),
            warning: self.no_box_warning(FirstFramesCheck::FRAMES),
        })
    }
}

/// An ONNX detector for the look-back pipeline (which may run it in its own thread), watched over its
/// first frames.
struct CheckedSource {
    det: OnnxDetector,
    check: FirstFramesCheck,
    warning: String,
}

impl kestrel::lookback::DetectorSource for CheckedSource {
    fn detect(
        &mut self,
        _frame_index: usize,
        image: &image::RgbImage,
    ) -> kestrel::Result<Vec<kestrel::Detection>> {
        let mut out = Vec::new();
        self.det.detect_into(image, &mut out)?;
        // Once per process: a real-clock sweep runs one detector per mode and skip.
        static TOLD: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);
        if self.check.observe(out.len()) && !TOLD.swap(true, std::sync::atomic::Ordering::Relaxed) {
            eprintln!("{}", self.warning);
        }
        Ok(out)
    }
}

/// Refuses a re-identification model given as a detector. Such models take portrait crops of one person
/// (OSNet, FastReID: 256x128 or 384x128, height at least twice the width) and output one embedding per
/// crop; no detector family kestrel decodes has such an input.
fn refuse_reid_model(model: &Path) -> anyhow::Result<()> {
    let Ok(shape) = kestrel::detect::declared_input_shape(model) else {
        return Ok(()); // the loader reports an unreadable model with its own error
    };
    if let [_, _, Some(h), Some(w)] = shape[..]
        && h >= 2 * w
    {
        bail!(
            "{}: the model takes {w}x{h} inputs (portrait crops of one person): it looks like a \
             re-identification model, not a detector. Compute its embeddings with `kestrel embed --model {} \
             --dets DETS.txt --frames DIR --out emb.npy`; detect with a detector such as yolox_nano.onnx",
            model.display(),
            model.display()
        );
    }
    Ok(())
}

/// Where frames come from.
#[derive(Debug, clap::Args)]
#[group(required = true, multiple = false)]
pub struct InputArgs {
    /// Folder of images (.jpg, .jpeg, .png, .bmp), processed in file-name order; frame 1 = the first file.
    #[arg(long, value_name = "DIR", value_parser = crate::cli::frames_dir)]
    frames: Option<PathBuf>,
    /// Video file, decoded by the `ffmpeg` command (apt install ffmpeg).
    #[arg(long, value_name = "FILE", value_parser = crate::cli::video_file)]
    video: Option<PathBuf>,
}

impl InputArgs {
    fn open(&self, queue: usize) -> anyhow::Result<FrameSource> {
        Ok(match (&self.frames, &self.video) {
            (Some(d), _) => FrameSource::images(d, queue)?,
            (_, Some(v)) => FrameSource::video(v, queue)?,
            _ => bail!("give --frames DIR or --video FILE"),
        })
    }
}

/// Flags of `kestrel detect`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    model: ModelArgs,
    #[command(flatten)]
    input: InputArgs,
    /// Output MOTChallenge detection file: `frame,-1,x,y,w,h,score,-1,-1,-1`, 1-based pixel coordinates.
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
    /// Frames decoded ahead of the detector.
    #[arg(long, default_value_t = 8, value_name = "N")]
    queue: usize,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

/// The frame loop's bar.
fn progress(len: Option<usize>, quiet: bool) -> ProgressBar {
    super::progress::bar("detecting", len.map(|n| n as u64), "frames", !quiet)
}

/// Per-stage samples in milliseconds.
#[derive(Debug, Default)]
struct Stages {
    decode: Vec<f64>,
    pre: Vec<f64>,
    infer: Vec<f64>,
    post: Vec<f64>,
}

impl Stages {
    fn push(&mut self, decode_ms: f64, t: StageTimes) {
        self.decode.push(decode_ms);
        self.pre.push(t.preprocess_ms);
        self.infer.push(t.inference_ms);
        self.post.push(t.postprocess_ms);
    }

    fn skip(&self, n: usize) -> Stages {
        let s = |v: &Vec<f64>| v.get(n.min(v.len())..).unwrap_or(&[]).to_vec();
        Stages {
            decode: s(&self.decode),
            pre: s(&self.pre),
            infer: s(&self.infer),
            post: s(&self.post),
        }
    }

    fn print(&self, decode_label: &str) {
        eprintln!("stage           median ms   p95 ms   mean ms");
        for (name, v) in [
            (decode_label, &self.decode),
            ("preprocess", &self.pre),
            ("inference", &self.infer),
            ("postprocess", &self.post),
        ] {
            eprintln!(
                "{name:<14} {:>10.3} {:>8.3} {:>9.3}",
                quantile(v, 0.5),
                quantile(v, 0.95),
                mean(v)
            );
        }
    }
}

fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        f64::NAN
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// Quantile with linear interpolation between order statistics (numpy's default).
fn quantile(v: &[f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let pos = q * (s.len() - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = pos.ceil() as usize;
    s[lo] + (s[hi] - s[lo]) * (pos - lo as f64)
}

/// Runs `kestrel detect`.
pub fn run(args: Args) -> anyhow::Result<()> {
    super::check_outputs(&[Some(&args.out)])?;
    let mut det = args.model.load()?;
    let source = args.input.open(args.queue)?;
    let source_name = source.description().to_string();
    let pb = progress(source.len_hint(), args.quiet);
    let mut text = Vec::new();
    let mut stages = Stages::default();
    let mut dets = Vec::new();
    let mut boxes = 0usize;
    let mut check = FirstFramesCheck::default();
    let start = Instant::now();
    let mut wait = Instant::now();
    for item in source {
        let (index, image) = item?;
        let decode_ms = wait.elapsed().as_secs_f64() * 1e3;
        det.detect_into(&image, &mut dets)?;
        if check.observe(dets.len()) {
            pb.suspend(|| eprintln!("{}", args.model.no_box_warning(FirstFramesCheck::FRAMES)));
        }
        let frame = index as u32 + 1;
        kestrel::detect::write_det_rows(&mut text, frame, &dets)?;
        boxes += dets.len();
        stages.push(decode_ms, det.last_times().unwrap_or_default());
        pb.inc(1);
        wait = Instant::now();
    }
    pb.finish_and_clear();
    let n = stages.infer.len();
    if n == 0 {
        bail!("{}: no frames were read", source_name);
    }
    if check.short_run_without_boxes() {
        eprintln!("{}", args.model.no_box_warning(check.frames()));
    }
    write_atomic(&args.out, |w| {
        w.write_all(&text)
            .map_err(|e| kestrel::Error::io(&args.out, e))
    })?;
    let secs = start.elapsed().as_secs_f64();
    eprintln!(
        "{n} frames, {boxes} boxes in {secs:.2} s ({:.1} frames/s) -> {}",
        n as f64 / secs,
        args.out.display()
    );
    stages.print("decode (wait)");
    Ok(())
}

/// Flags of `kestrel bench detect`.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    #[command(flatten)]
    model: ModelArgs,
    /// Folder of images to run on (file-name order).
    #[arg(long, value_name = "DIR", value_parser = crate::cli::frames_dir_only)]
    frames: PathBuf,
    /// Use at most this many frames.
    #[arg(long, value_name = "N", value_parser = crate::cli::at_least_one)]
    limit: Option<usize>,
    /// Frames run before timing starts.
    #[arg(long, default_value_t = 3, value_name = "N")]
    warmup: usize,
    /// Write the medians as JSON: {"frames", "decode_ms", "preprocess_ms", "inference_ms", "postprocess_ms",
    /// "min": {..}, "p95": {..}, ...}.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
}

/// Runs `kestrel bench detect`: every stage timed on each frame in turn (decoding included, no overlap).
pub fn run_bench(args: BenchArgs) -> anyhow::Result<()> {
    super::check_outputs(&[args.json.as_deref()])?;
    let mut det = args.model.load()?;
    let files = super::frame_files(&args.frames, args.limit, 1)?;
    if files.len() <= args.warmup {
        bail!(
            "{}: {} images, need more than the {} warm-up frames",
            args.frames.display(),
            files.len(),
            args.warmup
        );
    }
    let mut stages = Stages::default();
    let mut dets = Vec::new();
    let pb = progress(Some(files.len()), false);
    for f in &files {
        let t = Instant::now();
        let image = kestrel::io::frames::load_rgb(f)?;
        let decode_ms = t.elapsed().as_secs_f64() * 1e3;
        det.detect_into(&image, &mut dets)?;
        stages.push(decode_ms, det.last_times().unwrap_or_default());
        pb.inc(1);
    }
    pb.finish_and_clear();
    let s = stages.skip(args.warmup);
    let n = s.infer.len();
    let (model, arch) = args.model.model_and_arch()?;
    eprintln!(
        "{} ({}, {}, {} thread(s)): {n} frames after {} warm-up",
        model.display(),
        arch.name(),
        det.backend_name(),
        args.model.threads,
        args.warmup
    );
    s.print("decode");
    if let Some(path) = &args.json {
        let j = serde_json::json!({
            "frames": n,
            "decode_ms": quantile(&s.decode, 0.5),
            "preprocess_ms": quantile(&s.pre, 0.5),
            "inference_ms": quantile(&s.infer, 0.5),
            "postprocess_ms": quantile(&s.post, 0.5),
            "min": {
                "decode_ms": quantile(&s.decode, 0.0),
                "preprocess_ms": quantile(&s.pre, 0.0),
                "inference_ms": quantile(&s.infer, 0.0),
                "postprocess_ms": quantile(&s.post, 0.0),
            },
            "p95": {
                "decode_ms": quantile(&s.decode, 0.95),
                "preprocess_ms": quantile(&s.pre, 0.95),
                "inference_ms": quantile(&s.infer, 0.95),
                "postprocess_ms": quantile(&s.post, 0.95),
            },
            "backend": det.backend_name(),
            "backend_requested": det.backend_choice().requested.name(),
            "backend_reason": det.backend_choice().reason,
            "arch": arch.name(),
            "model": model.display().to_string(),
            "threads": args.model.threads,
            "input_size": [det.input_size().0, det.input_size().1],
        });
        super::write_json(path, &j)?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}

/// Flags of `kestrel embed`.
#[derive(Debug, clap::Args)]
pub struct EmbedArgs {
    /// ONNX re-identification model (e.g. osnet_x0_25_msmt17.onnx): [N, 3, H, W] in, [N, D] out.
    #[arg(long, value_name = "FILE")]
    model: PathBuf,
    #[command(flatten)]
    input: InputArgs,
    /// MOTChallenge detection file whose boxes are embedded (frame n = the n-th image or video frame).
    #[arg(long, value_name = "FILE")]
    dets: PathBuf,
    /// Output: .npy (float32 [N, D], rows in detection-file order) or .csv (frame,det_index,e0..).
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
    /// Boxes in --dets use 0-based pixel coordinates (kestrel's and MOTChallenge's files are 1-based).
    #[arg(long)]
    zero_based: bool,
    /// Write the raw model output instead of L2-normalised embeddings.
    #[arg(long)]
    raw: bool,
    /// Crop size fed to the model, WxH.
    #[arg(long, default_value = "128x256", value_parser = parse_size, value_name = "WxH")]
    input_size: (u32, u32),
    /// Most crops per model run.
    #[arg(long, default_value_t = 32, value_name = "N", value_parser = crate::cli::at_least_one)]
    batch: usize,
    /// ONNX runtime: auto (onnxruntime when its library is found, tract otherwise; stderr says which ran),
    /// tract or ort.
    #[arg(long, default_value = "auto", value_parser = parse_backend)]
    pub(crate) backend: Backend,
    /// Inference threads (ort only).
    #[arg(long, default_value_t = 1, value_parser = crate::cli::threads)]
    threads: usize,
    /// Frames decoded ahead.
    #[arg(long, default_value_t = 4, value_name = "N")]
    queue: usize,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

/// Runs `kestrel embed`.
pub fn run_embed(args: EmbedArgs) -> anyhow::Result<()> {
    super::check_outputs(&[Some(&args.out)])?;
    let dets = kestrel::io::mot::read_detections(&args.dets, &Default::default())?;
    let mut emb = OnnxEmbedder::new(
        &args.model,
        &EmbedderOptions {
            backend: args.backend,
            input_size: args.input_size,
            max_batch: args.batch,
            threads: args.threads,
            preprocess: None,
        },
    )
    .with_context(|| format!("loading {}", args.model.display()))?;
    eprintln!(
        "{}: re-id on {}",
        args.model.display(),
        emb.backend_choice().describe()
    );
    let source = args.input.open(args.queue)?;
    let last = *dets.frames().end();
    let pb = progress(source.len_hint(), args.quiet);
    let mut rows = Vec::with_capacity(dets.len());
    let mut flat = Vec::new();
    let mut boxes = Vec::new();
    let mut det_index = 0usize;
    let offset = if args.zero_based { 0.0 } else { 1.0 };
    let start = Instant::now();
    for item in source {
        let (index, image) = item?;
        let frame = index as u32 + 1;
        if frame > last {
            break;
        }
        boxes.clear();
        boxes.extend(
            dets.get(frame)
                .iter()
                .map(|d| d.bbox.translated(-offset, -offset)),
        );
        let dim = emb.embed_raw(&image, &boxes, &mut flat)?;
        for v in flat.chunks_exact(dim.max(1)) {
            let mut values = v.to_vec();
            if !args.raw {
                kestrel::detect::reid::l2_normalize(&mut values);
            }
            rows.push(EmbeddingRow {
                frame,
                det_index,
                values,
            });
            det_index += 1;
        }
        pb.inc(1);
    }
    pb.finish_and_clear();
    if det_index < dets.len() {
        bail!(
            "{}: detections go up to frame {last}, but the input has fewer frames ({} of {} boxes embedded)",
            args.dets.display(),
            det_index,
            dets.len()
        );
    }
    kestrel::detect::reid::write_embeddings(&args.out, &rows)?;
    eprintln!(
        "{} embeddings in {:.2} s -> {}",
        rows.len(),
        start.elapsed().as_secs_f64(),
        args.out.display()
    );
    Ok(())
}
