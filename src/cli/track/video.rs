//! `kestrel track --video FILE | --frames DIR --model FILE --arch ARCH`: decode -> detect -> track.
//!
//! Every stage is a library call: frames come from [`kestrel::detect::source::FrameSource`] (an image
//! folder, or a video through the `ffmpeg` command, decoded in a background thread a few frames ahead), boxes
//! from [`OnnxDetector`], tracks from a [`kestrel::trackers::Tracker`] (sort, bytetrack, ocsort: the
//! detector runs on every frame, in the frame loop) or from the look-back pipeline
//! [`kestrel::lookback::run_real_from`] (the detector runs in its own thread on the newest frame it can
//! take, optical flow answers every frame meanwhile). Both write their outputs per frame as soon as the
//! frame's tracks are ready: annotated frames through [`TrackVideo`], `--jsonl` records through
//! [`JsonlWriter`]; the tracks file is written, atomically, at the end.
//!
//! Latency of a frame is measured from the moment the frame loop takes the decoded frame from the source
//! (its "capture") to the moment its tracks are ready (its "emit"), in wall-clock milliseconds since the
//! loop started; drawing, encoding and writing are outside it.

use super::stepper::Stepper;
use super::{Args, TrackerChoice};
use crate::cli::detect::ModelArgs;
use crate::cli::lookback::ClockArg;
use crate::cli::{frame_files, progress};
use anyhow::{Context, bail};
use indicatif::ProgressBar;
use kestrel::detect::source::FrameSource;
use kestrel::io::atomic::AtomicFile;
use kestrel::io::jsonl::{FrameRecord, JsonlWriter};
use kestrel::io::mot::WriteOptions;
use kestrel::lookback::{
    Clock, DetectorSource, FileDetector, FrameEvent, FrameFolder, FrameProvider, LookbackParams,
    RunConfig, latency_stats, run_real_from, run_virtual_with,
};
use kestrel::trackers::{OutputFilter, ResultRows};
use kestrel::types::Track;
use kestrel::viz::video::{TrackVideo, VideoOptions, VideoOutput, probe_frame_rate};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Frames decoded ahead of the frame loop.
const QUEUE: usize = 4;
/// Trail length drawn behind each track, in frames.
const TRAIL: usize = 12;

/// The flags of the video / frames input.
#[derive(Debug, clap::Args)]
pub struct VideoArgs {
    /// Video file to track (decoded by the `ffmpeg` command; apt install ffmpeg). Needs --model, --arch.
    #[arg(long, value_name = "FILE", conflicts_with = "frames", value_parser = crate::cli::video_file)]
    video: Option<PathBuf>,
    /// Folder of frames (.jpg/.jpeg/.png/.bmp, in file-name order) to track. Needs --model, --arch.
    #[arg(long, value_name = "DIR", value_parser = crate::cli::frames_dir)]
    frames: Option<PathBuf>,
    /// Process at most this many frames (the first ones).
    #[arg(long, value_name = "N", value_parser = crate::cli::at_least_one)]
    max_frames: Option<usize>,
    /// The detector (--model FILE --arch NAME and the detector flags of `kestrel detect`).
    #[command(flatten)]
    model: ModelArgs,
    /// Write the frames with boxes, ids (a stable colour per id), trails and a latency/FPS overlay to this
    /// video (encoded by ffmpeg; PNG frames in `<name>_frames/` when ffmpeg is not available).
    #[arg(long, value_name = "FILE.mp4")]
    render: Option<PathBuf>,
    /// The ffmpeg program used by --render (a name on PATH or a path).
    #[arg(long, value_name = "PROGRAM", default_value = "ffmpeg")]
    ffmpeg: PathBuf,
    /// Write one JSON object per frame (frame, tracks, capture_ms, emit_ms, latency_ms) to FILE, or to
    /// standard output with `-` (streamed, one flushed line per frame; the summary then goes to stderr).
    #[arg(long, value_name = "FILE|-")]
    jsonl: Option<String>,
    /// Look-back: offer every (N+1)-th frame to the detector (0: whenever it is free, the newest frame).
    #[arg(long, value_name = "N", default_value_t = 0, value_parser = clap::value_parser!(u32).range(0..=kestrel::lookback::MAX_SKIP as i64))]
    skip: u32,
    /// Look-back clock. `virtual`, the default on a file or a frame folder: frame k is taken at
    /// k / frame rate and each detector answer is seen once the detector time has passed (measured on the
    /// first inferences and printed, or --det-ms), so the tracks are the same on every run whatever the
    /// machine's load, and follow the real detector's speed. `real`: frames paced at the frame rate like a
    /// live camera, the detector in its own thread; the tracks then depend on the machine's speed and load.
    /// A live source (a camera or a stream) always runs in real time. The clock that ran is printed.
    #[arg(long, value_enum, value_name = "CLOCK")]
    clock: Option<ClockArg>,
    /// The same as --clock real: read frames at the frame rate, as from a live camera.
    #[arg(long, conflicts_with = "clock")]
    realtime: bool,
    /// Look-back detector time per inference in ms. Virtual clock: the detector time (default: measured
    /// on the first frame, rounded up to whole frame periods; with --dets, skip + 1 frame periods). Real
    /// clock: every inference is padded to at least this.
    #[arg(long, value_name = "MS", value_parser = crate::cli::detector_ms, allow_negative_numbers = true)]
    det_ms: Option<f64>,
    /// A re-identification model (OSNet and other torchreid ONNX exports) for deepsort / strongsort: each
    /// frame's boxes (from --model, or from --dets) are cropped and embedded, on --backend with --threads.
    /// Only boxes the tracker looks at are embedded (those its detection step keeps).
    #[arg(long, value_name = "FILE.onnx")]
    pub(crate) reid_model: Option<PathBuf>,
    /// Embed every box, also those the tracker's detection step drops (the output is the same; for
    /// checking that and for timing).
    #[arg(long, requires = "reid_model")]
    embed_all_crops: bool,
}

/// Timed inferences (after one warm-up) of the virtual clock's detector measurement.
const TIMED: usize = 3;

/// Whether `path` names a live source (a stream URL or a camera device) rather than a file.
fn is_live(path: &Path) -> bool {
    let s = path.to_string_lossy();
    s.contains("://") || s.starts_with("/dev/video")
}

/// The look-back clock of a run, and why (for the output): see `--clock`.
fn choose_clock(v: &VideoArgs) -> anyhow::Result<(ClockArg, &'static str)> {
    let asked = if v.realtime {
        Some(ClockArg::Real)
    } else {
        v.clock
    };
    let live = v.video.as_deref().is_some_and(is_live);
    Ok(match (live, asked) {
        (true, Some(ClockArg::Virtual)) => {
            bail!("--clock virtual needs a file or a frame folder: a live source runs in real time")
        }
        (true, _) => (ClockArg::Real, "a live source runs in real time"),
        (false, Some(ClockArg::Real)) => (
            ClockArg::Real,
            "asked for: frames paced at the frame rate like a live camera; the tracks depend on the \
             machine's speed and load",
        ),
        (false, _) => (
            ClockArg::Virtual,
            "the default on a file or a frame folder: the same tracks on every run whatever the machine's \
             load; --realtime paces the frames like a live camera",
        ),
    })
}

/// The detector's time on `img` in ms: the fastest of [`TIMED`] inferences after a warm-up (the fastest
/// is the least disturbed by other work on the machine).
fn time_detector(det: &mut dyn DetectorSource, img: &image::RgbImage) -> anyhow::Result<f64> {
    det.detect(0, img).context("detecting in frame 1")?;
    let mut best = f64::INFINITY;
    for _ in 0..TIMED {
        let t = Instant::now();
        det.detect(0, img).context("detecting in frame 1")?;
        best = best.min(t.elapsed().as_secs_f64() * 1000.0);
    }
    Ok(best)
}

/// The measured detector time as whole frame periods (at least one): the virtual clock sees an answer
/// only at a frame, so whole periods lose nothing, and rounding makes the run immune to the small
/// differences between measurements.
fn detector_periods(ms: f64, fps: f64) -> u32 {
    ((ms * fps / 1000.0 - 1e-9).ceil().max(1.0)) as u32
}

impl VideoArgs {
    /// Whether the frames input was asked for.
    pub fn is_set(&self) -> bool {
        self.video.is_some() || self.frames.is_some()
    }

    /// Whether the run writes something besides `--out` (so that `--out` may be left out).
    pub fn has_other_output(&self) -> bool {
        self.jsonl.is_some() || self.render.is_some()
    }

    /// The flags of this group given without --video or --frames, which only a frame source uses (a
    /// detection file or a split has its own frame range: --start-frame, seqinfo.ini).
    pub fn frame_flags_given(&self) -> Option<&'static str> {
        if self.max_frames.is_some() {
            Some("--max-frames")
        } else if self.render.is_some() {
            Some("--render")
        } else if self.jsonl.is_some() {
            Some("--jsonl")
        } else {
            None
        }
    }
}

/// Where `--jsonl` goes.
enum Jsonl {
    /// Standard output, and whether the reader has gone (`--jsonl - | head`).
    Stdout(JsonlWriter<std::io::Stdout>, bool),
    File(JsonlWriter<AtomicFile>),
}

impl Jsonl {
    /// The writer of `spec`, rounding boxes and scores to `decimals` (`--decimals`, as the tracks file).
    fn open(spec: &str, decimals: u8) -> anyhow::Result<Jsonl> {
        let d = Some(u32::from(decimals));
        Ok(if spec == "-" {
            Jsonl::Stdout(JsonlWriter::stdout().decimals(d), false)
        } else {
            Jsonl::File(JsonlWriter::create(Path::new(spec))?.decimals(d))
        })
    }
    fn write(&mut self, rec: &FrameRecord) -> kestrel::Result<()> {
        match self {
            Jsonl::Stdout(_, true) => Ok(()),
            Jsonl::Stdout(w, gone) => match w.write(rec) {
                // The reader closed the pipe: the run and its other outputs go on, the lines stop.
                Err(kestrel::Error::Io { source, .. })
                    if source.kind() == std::io::ErrorKind::BrokenPipe =>
                {
                    *gone = true;
                    Ok(())
                }
                other => other,
            },
            Jsonl::File(w) => w.write(rec),
        }
    }
    fn finish(self) -> kestrel::Result<()> {
        match self {
            Jsonl::Stdout(_, gone) => {
                if gone {
                    eprintln!("note: standard output was closed; the JSON lines stopped there");
                }
                Ok(())
            }
            Jsonl::File(w) => w.finish(),
        }
    }
}

/// Everything one frame produced, for the outputs.
struct Emitted {
    /// 0-based frame index.
    index: usize,
    tracks: Vec<Track>,
    capture_ms: Option<f64>,
    emit_ms: Option<f64>,
    latency_ms: f64,
}

impl Emitted {
    /// A look-back frame event (either clock) as an output.
    fn from_event(ev: &FrameEvent<'_>) -> Self {
        Emitted {
            index: ev.frame,
            tracks: ev.tracks.to_vec(),
            capture_ms: Some(ev.capture_ms),
            emit_ms: Some(ev.emit_ms),
            latency_ms: ev.latency_ms,
        }
    }
}

/// An output error inside a look-back callback: the pipeline only carries a message, so the error itself
/// (with its context) is kept in `slot` to be returned in place of the pipeline's.
fn keep_output_error(slot: &mut Option<anyhow::Error>, err: anyhow::Error) -> kestrel::Error {
    let msg = format!("{err:#}");
    *slot = Some(err);
    kestrel::Error::Other(msg)
}

fn open_source(v: &VideoArgs) -> anyhow::Result<FrameSource> {
    Ok(match (&v.video, &v.frames) {
        (Some(p), _) => FrameSource::video(p, QUEUE)?,
        (None, Some(d)) => {
            let files = frame_files(d, v.max_frames, 1)?;
            FrameSource::image_files(files, QUEUE, d.display().to_string())?
        }
        (None, None) => bail!("give --video FILE or --frames DIR"),
    })
}

/// The frame loop's bar (hidden while the JSON lines go to standard output).
fn progress(len: Option<usize>, quiet: bool) -> ProgressBar {
    progress::bar("tracking", len.map(|n| n as u64), "frames", !quiet)
}

/// Runs decode -> detect -> track and writes the outputs. With `--dets` (look-back trackers and `--frames`
/// only) the detection file stands in for the detector and the run replays it under the virtual clock.
pub fn run(
    args: &Args,
    out: Option<&Path>,
    filter: OutputFilter,
    params: &LookbackParams,
) -> anyhow::Result<()> {
    let v = &args.video;
    let fps = args
        .frame_rate
        .or_else(|| v.video.as_deref().and_then(probe_frame_rate))
        .unwrap_or(30.0);
    if !(fps.is_finite() && fps > 0.0) {
        bail!("--frame-rate must be a positive number, found {fps}");
    }
    crate::cli::check_outputs(&[v.render.as_deref()])?;
    let quiet = v.jsonl.as_deref() == Some("-");
    let mut jsonl = v
        .jsonl
        .as_deref()
        .map(|spec| Jsonl::open(spec, args.decimals))
        .transpose()?;
    let mut render = v.render.clone().map(|p| {
        let opts = VideoOptions {
            fps,
            ffmpeg: v.ffmpeg.clone(),
            ..VideoOptions::default()
        };
        TrackVideo::new(p, opts, TRAIL)
    });
    let mut noted = false;
    let rendering = render.is_some();
    // --ttc: the estimates of each frame's tracks, for the JSON lines and the labels.
    let mut ttc = super::ttc::FrameTtc::new(&args.ttc, fps)?;
    let replay = args.dets.clone();
    let detector = match &replay {
        Some(_) => None,
        None => Some(v.model.load()?),
    };
    let start = Instant::now();
    let mut emitted = Vec::new();
    let mut frames_seen = 0usize;
    let mut overlay = Vec::with_capacity(3);
    let mut crops: Option<(u64, u64)> = None;
    let mut clock_name: Option<&str> = None;
    let mut on_frame =
        |e: Emitted, img: Option<&image::RgbImage>, fps_now: f64| -> anyhow::Result<()> {
            if let Some(t) = ttc.as_mut() {
                t.observe(e.index as u32 + 1, &e.tracks);
            }
            if let Some(j) = jsonl.as_mut() {
                j.write(&FrameRecord {
                    frame: e.index as u32 + 1,
                    tracks: e.tracks.clone(),
                    capture_ms: e.capture_ms,
                    emit_ms: e.emit_ms,
                    latency_ms: Some(e.latency_ms),
                    ttc: ttc.as_ref().map(|t| t.fields.clone()),
                })?;
            }
            if let (Some(r), Some(img)) = (render.as_mut(), img) {
                overlay.clear();
                overlay.push(format!("{}  frame {}", args.tracker.name(), e.index + 1));
                overlay.push(format!("latency {:.1} ms", e.latency_ms));
                overlay.push(format!("{fps_now:.1} FPS"));
                let notes = ttc.as_ref().map_or(&[][..], |t| &t.notes[..]);
                r.frame_with_notes(img, &e.tracks, notes, &overlay)?;
                if let Some(n) = r.notice().filter(|_| !noted) {
                    eprintln!("note: {n}");
                    noted = true;
                }
            }
            emitted.push(e);
            Ok(())
        };

    let (wall, detector_frames) = match args.tracker {
        TrackerChoice::Lookback(mode) => {
            let (clock, why) = choose_clock(v)?;
            // The detector: a detection file's answers (--dets), or the model on the frames.
            let (mut det, det_ms): (Box<dyn DetectorSource>, Option<f64>) = match &replay {
                Some(dets) => {
                    if v.frames.is_none() {
                        bail!("--dets with a look-back tracker needs --frames DIR");
                    }
                    let fd = FileDetector::from_file(dets)?;
                    if let Some(dir) = &v.frames {
                        let n = frame_files(dir, v.max_frames, 1)?.len();
                        crate::cli::lookback::note_unused_dets(dets, &fd, n);
                    }
                    (Box::new(fd), v.det_ms)
                }
                None => {
                    let d = detector.context("a detector is needed: give --model FILE.onnx")?;
                    (v.model.source(d), v.det_ms)
                }
            };
            let limit = v.max_frames.unwrap_or(usize::MAX);
            let mut src = open_source(v)?;
            let len = src.len_hint().map(|n| n.min(limit));
            if clock == ClockArg::Virtual {
                let len = len.with_context(|| {
                    format!(
                        "{}: the container does not say how many frames it holds, which the virtual clock \
                         needs; give --max-frames N or --realtime",
                        src.description()
                    )
                })?;
                // The first frame, for timing the detector; it goes back in front of the stream.
                let first = match src.next() {
                    Some(item) => item?.1,
                    None => bail!("{}: no frames", src.description()),
                };
                let (det_ms, how) = match (det_ms, &replay) {
                    (Some(ms), _) => (Some(ms), format!("--det-ms {ms}")),
                    (None, Some(_)) => (
                        None,
                        format!(
                            "a replay: frame j's detections are seen at frame j + {} (--det-ms sets \
                             the detector time)",
                            v.skip + 1
                        ),
                    ),
                    (None, None) => {
                        let measured = time_detector(det.as_mut(), &first)?;
                        let periods = detector_periods(measured, fps);
                        let ms = periods as f64 * 1000.0 / fps;
                        (
                            Some(ms),
                            format!(
                                "the detector took {measured:.1} ms per frame (the fastest of {TIMED} \
                                 inferences after a warm-up): its answers arrive {periods} frame(s) \
                                 later at {fps} fps, as with --det-ms {ms}"
                            ),
                        )
                    }
                };
                let cfg = RunConfig {
                    mode,
                    skip: v.skip,
                    clock: Clock::Virtual {
                        fps,
                        detector_ms: det_ms,
                    },
                    params: params.clone(),
                    frame_rate: fps,
                };
                eprintln!("clock: virtual ({why}); {how}");
                let keep_image = rendering || replay.is_none();
                let mut frames = match &v.frames {
                    Some(dir) => {
                        drop(src);
                        FrameFolder::for_config(
                            frame_files(dir, v.max_frames, 1)?,
                            &cfg,
                            keep_image,
                        )
                    }
                    None => {
                        let rest = src.map(|item| item.map(|(_, img)| img));
                        FrameFolder::from_stream(
                            std::iter::once(Ok(first)).chain(rest),
                            len,
                            &cfg,
                            keep_image,
                        )
                    }
                };
                let bar = progress(Some(frames.len()), quiet);
                let mut output_error = None;
                let t0 = Instant::now();
                let res = run_virtual_with(&mut frames, det.as_mut(), &cfg, &mut |ev| {
                    on_frame(Emitted::from_event(ev), ev.image, fps)
                        .map_err(|err| keep_output_error(&mut output_error, err))?;
                    bar.inc(1);
                    Ok(())
                });
                let res = match res {
                    Ok(r) => r,
                    Err(e) => return Err(output_error.unwrap_or_else(|| e.into())),
                };
                bar.finish_and_clear();
                for e in &res.detector_errors {
                    eprintln!("warning: detector: {e}");
                }
                frames_seen = res.frames.len();
                clock_name = Some("virtual");
                (t0.elapsed().as_secs_f64(), res.detector_frames.len())
            } else {
                eprintln!("clock: real ({why})");
                if !quiet {
                    eprintln!(
                        "look-back over {} (the detector runs in its own thread)...",
                        src.description()
                    );
                }
                let mut cfg = RunConfig::new(
                    mode,
                    v.skip,
                    Clock::Real {
                        fps: Some(fps),
                        detector_ms: det_ms,
                    },
                );
                cfg.frame_rate = fps;
                cfg.params = params.clone();
                let bar = progress(len, quiet);
                // The outputs are written as each frame's tracks are ready, inside the pipeline's frame loop;
                // an output error stops the run.
                let mut output_error = None;
                let mut outputs = 0usize;
                let res = run_real_from(src.take(limit), len, det, &cfg, |ev| {
                    outputs += 1;
                    let fps_now = outputs as f64 / (ev.emit_ms / 1000.0).max(1e-9);
                    on_frame(Emitted::from_event(ev), ev.image, fps_now)
                        .map_err(|err| keep_output_error(&mut output_error, err))?;
                    bar.inc(1);
                    Ok(())
                });
                bar.finish_and_clear();
                let res = match res {
                    Ok(r) => r,
                    Err(e) => return Err(output_error.unwrap_or_else(|| e.into())),
                };
                for e in &res.detector_errors {
                    eprintln!("warning: detector: {e}");
                }
                frames_seen = res.frames.len();
                clock_name = Some("real");
                (res.wall_seconds, res.detector_frames.len())
            }
        }
        TrackerChoice::ByDetection(kind) => {
            let cfg = args
                .setup()
                .context("a tracker by detection")?
                .config(Some(fps))?;
            let mut tracker = Stepper::new(&cfg);
            if kind.needs_embeddings() && v.reid_model.is_none() {
                bail!(
                    "{} compares appearance: give --reid-model FILE.onnx to embed the boxes",
                    kind.name()
                );
            }
            // The boxes: the detector's, or a detection file's frame by frame.
            let mut boxes = match &replay {
                Some(path) => Boxes::File(path.clone(), read_boxes(path)?),
                None => Boxes::Detector(Box::new(
                    detector.context("a detector is needed: give --model FILE.onnx")?,
                )),
            };
            let mut reid = match &v.reid_model {
                Some(m) => Some(Reid::open(m, v, cfg.appearance_filter())?),
                None => None,
            };
            let src = open_source(v)?;
            let bar = progress(
                src.len_hint()
                    .map(|n| n.min(v.max_frames.unwrap_or(usize::MAX))),
                quiet,
            );
            let mut dets = Vec::new();
            let mut check = kestrel::detect::FirstFramesCheck::default();
            let t_loop = Instant::now();
            for item in src.take(v.max_frames.unwrap_or(usize::MAX)) {
                let (index, img) = item?;
                let capture = start.elapsed();
                dets.clear();
                match &mut boxes {
                    Boxes::Detector(d) => {
                        d.detect_into(&img, &mut dets)
                            .with_context(|| format!("detecting in frame {}", index + 1))?;
                        if check.observe(dets.len()) {
                            let w = v
                                .model
                                .no_box_warning(kestrel::detect::FirstFramesCheck::FRAMES);
                            bar.suspend(|| eprintln!("{w}"));
                        }
                    }
                    Boxes::File(_, file) => dets.extend_from_slice(file.dets.get(index as u32 + 1)),
                }
                if let Some(r) = reid.as_mut() {
                    r.embed(&img, &mut dets)
                        .with_context(|| format!("embedding the boxes of frame {}", index + 1))?;
                    if let (Boxes::File(path, file), Some(dim)) = (&boxes, r.dim)
                        && let Some(file_dim) = file.feature_dim
                    {
                        let shape = format!("({}, {})", file.dets.len(), 10 + file_dim);
                        kestrel::io::npy::check_feature_dim(path, file_dim, &shape, dim)?;
                    }
                }
                let tracks = tracker.update(&img, &dets).to_vec();
                let emit = start.elapsed();
                let latency_ms = (emit - capture).as_secs_f64() * 1000.0;
                frames_seen += 1;
                let fps_now = frames_seen as f64 / t_loop.elapsed().as_secs_f64().max(1e-9);
                on_frame(
                    Emitted {
                        index,
                        tracks,
                        capture_ms: Some(capture.as_secs_f64() * 1000.0),
                        emit_ms: Some(emit.as_secs_f64() * 1000.0),
                        latency_ms,
                    },
                    rendering.then_some(&img),
                    fps_now,
                )?;
                bar.inc(1);
            }
            bar.finish_and_clear();
            if let Some(r) = &reid {
                crops = Some((r.embedded, r.skipped));
            }
            let detector_runs = match boxes {
                Boxes::Detector(_) => frames_seen,
                Boxes::File(..) => 0,
            };
            (t_loop.elapsed().as_secs_f64(), detector_runs)
        }
    };

    // The tracks file: MOTChallenge rows, 1-based frames and pixels. The detector's boxes are 0-based; a
    // replayed detection file's are written in its own convention, as `kestrel track --dets` does.
    let shift = if replay.is_some() { 0.0 } else { 1.0 };
    let tracker_cfg = args.setup().map(|s| s.config(Some(fps))).transpose()?;
    let mut rows = ResultRows::new(filter, shift);
    for e in &emitted {
        rows.push(e.index as u32 + 1, &e.tracks, tracker_cfg.as_ref());
    }
    let lat: Vec<f64> = emitted.iter().map(|e| e.latency_ms).collect();
    let wopts = WriteOptions {
        decimals: Some(args.decimals as usize),
        conf_decimals: Some(args.decimals as usize),
    };
    if let Some(out) = out {
        super::ttc::write_mot(out, rows.rows(), &wopts, args.ttc.online(Some(fps))?)
            .with_context(|| format!("writing {}", out.display()))?;
    }
    if let Some(j) = jsonl {
        j.finish()?;
    }
    let video_out = match render {
        Some(r) => r.finish()?,
        None => None,
    };
    let (mean, p99, _) = latency_stats(&lat);
    let fps_out = if wall > 0.0 {
        emitted.len() as f64 / wall
    } else {
        0.0
    };
    if let Some((embedded, skipped)) = crops {
        let line = format!(
            "re-identification: {embedded} crops embedded, {skipped} skipped (boxes the tracker drops)"
        );
        if quiet {
            eprintln!("{line}")
        } else {
            println!("{line}")
        }
    }
    if let Some(path) = &args.timing_json {
        let (embedded, skipped) = crops.unwrap_or((0, 0));
        let json = serde_json::json!({
            "frames": frames_seen,
            "wall_seconds": wall,
            "fps": (wall > 0.0).then_some(fps_out),
            "crops_embedded": embedded,
            "crops_skipped": skipped,
            "clock": clock_name,
        });
        kestrel::io::atomic::write_atomic(path, |w| {
            writeln!(w, "{json}").map_err(|e| kestrel::Error::io(path, e))
        })?;
    }
    let clock_note = clock_name.map_or(String::new(), |c| format!("; {c} clock"));
    let summary = format!(
        "{}: {} frames, {} detector runs, {} tracks, {} rows -> {}; {:.2} s = {:.1} FPS; latency per frame \
         mean {:.1} ms, p99 {:.1} ms{}",
        args.tracker.name(),
        frames_seen,
        detector_frames,
        rows.tracks(),
        rows.rows().len(),
        out.map_or_else(|| "no --out file".to_string(), |p| p.display().to_string()),
        wall,
        fps_out,
        mean,
        p99,
        clock_note
    );
    let where_ = match video_out {
        Some(VideoOutput::Video { path, frames }) => {
            Some(format!("rendered {frames} frames to {}", path.display()))
        }
        Some(VideoOutput::Frames { dir, frames }) => {
            Some(format!("rendered {frames} PNG frames to {}", dir.display()))
        }
        None => None,
    };
    if quiet {
        eprintln!("{summary}");
        if let Some(w) = where_ {
            eprintln!("{w}");
        }
    } else {
        println!("{summary}");
        if let Some(w) = where_ {
            println!("{w}");
        }
    }
    Ok(())
}

/// Where the frame loop of a tracker by detection gets its boxes.
enum Boxes {
    /// The ONNX detector on each frame (boxed: it is far larger than the other variant).
    Detector(Box<kestrel::detect::OnnxDetector>),
    /// A detection file (its path, for errors), frame `k` of the file for the `k`-th frame.
    File(PathBuf, FileBoxes),
}

/// A detection file's boxes, and the feature width when it is a `.npy` with features.
struct FileBoxes {
    dets: kestrel::io::mot::FrameDets,
    feature_dim: Option<usize>,
}

fn read_boxes(path: &Path) -> anyhow::Result<FileBoxes> {
    Ok(if kestrel::io::npy::is_npy_path(path) {
        let f = kestrel::io::npy::read_npy_detections(path, &Default::default())?;
        FileBoxes {
            dets: f.dets,
            feature_dim: Some(f.feature_dim),
        }
    } else {
        FileBoxes {
            dets: kestrel::io::mot::read_detections(path, &Default::default())?,
            feature_dim: None,
        }
    })
}

/// The re-identification step of the frame loop: embeds the boxes the tracker will look at (its
/// detection step's survivors, [`kestrel::trackers::deepsort::DetectionFilter`]) and counts the crops
/// embedded and skipped.
struct Reid {
    embedder: kestrel::detect::reid::OnnxEmbedder,
    filter: Option<kestrel::trackers::deepsort::DetectionFilter>,
    kept: Vec<usize>,
    boxes: Vec<kestrel::BBox>,
    dim: Option<usize>,
    embedded: u64,
    skipped: u64,
}

impl Reid {
    fn open(
        model: &Path,
        v: &VideoArgs,
        filter: Option<kestrel::trackers::deepsort::DetectionFilter>,
    ) -> anyhow::Result<Reid> {
        use kestrel::detect::reid::{EmbedderOptions, OnnxEmbedder};
        let embedder = OnnxEmbedder::new(
            model,
            &EmbedderOptions {
                backend: v.model.backend,
                threads: v.model.threads,
                ..Default::default()
            },
        )
        .with_context(|| format!("loading {}", model.display()))?;
        eprintln!(
            "{}: re-id on {}",
            model.display(),
            embedder.backend_choice().describe()
        );
        Ok(Reid {
            embedder,
            filter: if v.embed_all_crops { None } else { filter },
            kept: Vec::new(),
            boxes: Vec::new(),
            dim: None,
            embedded: 0,
            skipped: 0,
        })
    }

    /// Sets the embedding of every box the tracker looks at (the others get none).
    fn embed(
        &mut self,
        img: &image::RgbImage,
        dets: &mut [kestrel::Detection],
    ) -> anyhow::Result<()> {
        use kestrel::detect::Embedder;
        match &self.filter {
            Some(f) => f.survivors_into(dets, &mut self.kept),
            None => {
                self.kept.clear();
                self.kept.extend(0..dets.len());
            }
        }
        self.kept.sort_unstable();
        self.boxes.clear();
        self.boxes.extend(self.kept.iter().map(|&i| dets[i].bbox));
        let embeddings = if self.boxes.is_empty() {
            Vec::new()
        } else {
            self.embedder.embed(img, &self.boxes)?
        };
        for d in dets.iter_mut() {
            d.embedding = None;
        }
        for (&i, e) in self.kept.iter().zip(embeddings) {
            self.dim = Some(e.len());
            dets[i].embedding = Some(e);
        }
        self.embedded += self.kept.len() as u64;
        self.skipped += (dets.len() - self.kept.len()) as u64;
        Ok(())
    }
}
