//! Video output through the `ffmpeg` command line: raw `rgb24` frames are piped to its stdin, so kestrel
//! links no codec library. When ffmpeg is not installed the frames are written as numbered PNG files into a
//! folder next to the requested video instead, and [`VideoWriter::notice`] says so.
//!
//! The video is written to a temporary file beside the destination and renamed when ffmpeg has finished
//! successfully, like every other output of kestrel.
//!
//! ```no_run
//! use kestrel::viz::video::{VideoOptions, VideoWriter};
//! let mut w = VideoWriter::create("out.mp4".as_ref(), 64, 48, &VideoOptions::default()).unwrap();
//! if let Some(n) = w.notice() { eprintln!("{n}"); }
//! for _ in 0..10 { w.write_frame(&image::RgbImage::new(64, 48)).unwrap(); }
//! println!("{:?}", w.finish().unwrap());
//! ```

use crate::error::{Error, Result};
use crate::io::atomic::write_atomic_bytes;
use image::RgbImage;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};

/// Encoder settings.
#[derive(Debug, Clone, PartialEq)]
pub struct VideoOptions {
    /// Frame rate of the video.
    pub fps: f64,
    /// The ffmpeg program (a name looked up on `PATH`, or a path).
    pub ffmpeg: PathBuf,
    /// x264 constant rate factor (lower is better quality; 23 is x264's default).
    pub crf: u32,
}

impl Default for VideoOptions {
    fn default() -> Self {
        VideoOptions {
            fps: 30.0,
            ffmpeg: PathBuf::from("ffmpeg"),
            crf: 23,
        }
    }
}

/// What a finished [`VideoWriter`] produced.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum VideoOutput {
    /// A video file encoded by ffmpeg.
    Video {
        /// The video file.
        path: PathBuf,
        /// Frames written.
        frames: u64,
    },
    /// PNG frames `000001.png, ...` in a folder (ffmpeg was not available).
    Frames {
        /// The folder.
        dir: PathBuf,
        /// Frames written.
        frames: u64,
    },
}

enum Sink {
    Ffmpeg {
        child: Child,
        stdin: Option<ChildStdin>,
        stderr: Option<std::thread::JoinHandle<String>>,
        temp: PathBuf,
    },
    Frames {
        dir: PathBuf,
    },
}

/// Writes frames of one size to a video (or a PNG folder).
pub struct VideoWriter {
    sink: Sink,
    dest: PathBuf,
    width: u32,
    height: u32,
    frames: u64,
    notice: Option<String>,
    finished: bool,
}

impl std::fmt::Debug for VideoWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VideoWriter")
            .field("dest", &self.dest)
            .field("size", &(self.width, self.height))
            .field("frames", &self.frames)
            .field("ffmpeg", &matches!(self.sink, Sink::Ffmpeg { .. }))
            .finish()
    }
}

/// Whether `program -version` runs.
pub fn ffmpeg_available(program: &Path) -> bool {
    Command::new(program)
        .arg("-version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

fn has_encoder(program: &Path, name: &str) -> bool {
    Command::new(program)
        .args(["-hide_banner", "-encoders"])
        .stderr(Stdio::null())
        .output()
        .is_ok_and(|o| {
            String::from_utf8_lossy(&o.stdout)
                .split_whitespace()
                .any(|w| w == name)
        })
}

/// The folder PNG frames go to instead of `video`: `out.mp4` -> `out_frames/`.
pub fn frames_dir_for(video: &Path) -> PathBuf {
    let stem = video
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "video".into());
    video.with_file_name(format!("{stem}_frames"))
}

impl VideoWriter {
    /// Starts writing `path` with frames of `width` x `height`. Uses ffmpeg when `opts.ffmpeg` runs,
    /// otherwise PNG frames in [`frames_dir_for`]`(path)`.
    pub fn create(
        path: &Path,
        width: u32,
        height: u32,
        opts: &VideoOptions,
    ) -> Result<VideoWriter> {
        if width == 0 || height == 0 {
            return Err(Error::config(format!(
                "video size must be positive, found {width}x{height}"
            )));
        }
        if !(opts.fps.is_finite() && opts.fps > 0.0) {
            return Err(Error::config(format!(
                "video fps must be positive, found {}",
                opts.fps
            )));
        }
        crate::io::atomic::check_destination(path)?;
        let dir = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let mut w = VideoWriter {
            sink: Sink::Frames {
                dir: PathBuf::new(),
            },
            dest: path.to_path_buf(),
            width,
            height,
            frames: 0,
            notice: None,
            finished: false,
        };
        if ffmpeg_available(&opts.ffmpeg) {
            w.sink = spawn_ffmpeg(path, &dir, width, height, opts)?;
        } else {
            let frames = frames_dir_for(path);
            std::fs::create_dir_all(&frames).map_err(|e| Error::io(&frames, e))?;
            w.notice = Some(format!(
                "`{}` was not found: writing PNG frames to {} instead of {} (install ffmpeg for a video)",
                opts.ffmpeg.display(),
                frames.display(),
                path.display()
            ));
            w.sink = Sink::Frames { dir: frames };
        }
        Ok(w)
    }

    /// Why the output is not a video (ffmpeg missing), to show the user; `None` when encoding with ffmpeg.
    pub fn notice(&self) -> Option<&str> {
        self.notice.as_deref()
    }

    /// Frames written so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Appends a frame (must have the writer's size).
    pub fn write_frame(&mut self, img: &RgbImage) -> Result<()> {
        if img.dimensions() != (self.width, self.height) {
            return Err(Error::config(format!(
                "{}: frame {} is {}x{}, the video is {}x{}",
                self.dest.display(),
                self.frames + 1,
                img.width(),
                img.height(),
                self.width,
                self.height
            )));
        }
        match &mut self.sink {
            Sink::Ffmpeg { stdin, .. } => {
                let pipe = stdin
                    .as_mut()
                    .ok_or_else(|| Error::Other("ffmpeg stdin closed".into()))?;
                if let Err(e) = pipe.write_all(img.as_raw()) {
                    // ffmpeg quit early: its own message says why.
                    let msg = self.abort();
                    let said = match msg.trim() {
                        "" => String::new(),
                        m => format!(", saying: {m}"),
                    };
                    return Err(Error::caused(
                        format!(
                            "{}: ffmpeg stopped{said}; writing to it gave",
                            self.dest.display()
                        ),
                        e,
                    ));
                }
            }
            Sink::Frames { dir } => {
                let path = dir.join(format!("{:06}.png", self.frames + 1));
                let mut bytes = Vec::new();
                img.write_with_encoder(image::codecs::png::PngEncoder::new(&mut bytes))
                    .map_err(|e| Error::caused(format!("{}: encoding PNG", path.display()), e))?;
                write_atomic_bytes(&path, &bytes)?;
            }
        }
        self.frames += 1;
        Ok(())
    }

    /// Kills ffmpeg, removes the temporary file and returns what ffmpeg printed.
    fn abort(&mut self) -> String {
        self.finished = true;
        if let Sink::Ffmpeg {
            child,
            stdin,
            stderr,
            temp,
        } = &mut self.sink
        {
            stdin.take();
            let _ = child.kill();
            let _ = child.wait();
            let _ = std::fs::remove_file(&*temp);
            return stderr
                .take()
                .and_then(|h| h.join().ok())
                .unwrap_or_default()
                .trim()
                .to_string();
        }
        String::new()
    }

    /// Closes the video: waits for ffmpeg and moves the file into place.
    pub fn finish(mut self) -> Result<VideoOutput> {
        self.finished = true;
        let frames = self.frames;
        match &mut self.sink {
            Sink::Ffmpeg {
                child,
                stdin,
                stderr,
                temp,
            } => {
                drop(stdin.take());
                let status = child.wait().map_err(|e| Error::io(&self.dest, e))?;
                let msg = stderr
                    .take()
                    .and_then(|h| h.join().ok())
                    .unwrap_or_default();
                if !status.success() {
                    let _ = std::fs::remove_file(&*temp);
                    return Err(Error::Other(format!(
                        "{}: ffmpeg failed ({status}): {}",
                        self.dest.display(),
                        msg.trim()
                    )));
                }
                std::fs::rename(&*temp, &self.dest).map_err(|e| Error::io(&self.dest, e))?;
                Ok(VideoOutput::Video {
                    path: self.dest.clone(),
                    frames,
                })
            }
            Sink::Frames { dir } => Ok(VideoOutput::Frames {
                dir: dir.clone(),
                frames,
            }),
        }
    }
}

impl Drop for VideoWriter {
    fn drop(&mut self) {
        if !self.finished {
            self.abort();
        }
    }
}

fn spawn_ffmpeg(
    path: &Path,
    dir: &Path,
    width: u32,
    height: u32,
    opts: &VideoOptions,
) -> Result<Sink> {
    let name = path
        .file_name()
        .ok_or_else(|| Error::config(format!("{}: not a file path", path.display())))?
        .to_string_lossy()
        .into_owned();
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_lowercase())
        .unwrap_or_default();
    // The temporary name keeps the extension: ffmpeg picks the container from it.
    let temp = dir.join(format!(".{name}.kestrel-{}.{ext}", std::process::id()));
    let mut cmd = Command::new(&opts.ffmpeg);
    cmd.args([
        "-hide_banner",
        "-loglevel",
        "error",
        "-y",
        "-f",
        "rawvideo",
        "-pix_fmt",
        "rgb24",
    ])
    .args([
        "-s",
        &format!("{width}x{height}"),
        "-r",
        &format!("{}", opts.fps),
        "-i",
        "-",
    ])
    // yuv420p (what players expect) needs even sizes.
    .args(["-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2"]);
    if matches!(ext.as_str(), "mp4" | "mkv" | "mov" | "avi" | "m4v") {
        if has_encoder(&opts.ffmpeg, "libx264") {
            cmd.args([
                "-c:v",
                "libx264",
                "-preset",
                "veryfast",
                "-crf",
                &opts.crf.to_string(),
            ]);
        } else {
            cmd.args(["-c:v", "mpeg4", "-q:v", "4"]);
        }
        cmd.args(["-pix_fmt", "yuv420p"]);
    }
    if ext == "mp4" || ext == "mov" || ext == "m4v" {
        cmd.args(["-movflags", "+faststart"]);
    }
    cmd.arg(&temp)
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    let mut child = cmd
        .spawn()
        .map_err(|e| Error::caused(format!("starting {}", opts.ffmpeg.display()), e))?;
    let stdin = child.stdin.take();
    let mut err_pipe = child.stderr.take();
    let stderr = std::thread::spawn(move || {
        let mut s = String::new();
        if let Some(p) = err_pipe.as_mut() {
            let _ = p.read_to_string(&mut s);
        }
        s
    });
    Ok(Sink::Ffmpeg {
        child,
        stdin,
        stderr: Some(stderr),
        temp,
    })
}

/// Counts the decoded frames of a video with `ffprobe` (next to `ffmpeg` on `PATH`).
pub fn probe_frame_count(path: &Path) -> Result<u64> {
    let out = Command::new("ffprobe")
        .args(["-v", "error", "-count_frames", "-select_streams", "v:0"])
        .args(["-show_entries", "stream=nb_read_frames", "-of", "csv=p=0"])
        .arg(path)
        .output()
        .map_err(|e| Error::caused(format!("running ffprobe on {}", path.display()), e))?;
    if !out.status.success() {
        return Err(Error::Other(format!(
            "ffprobe {}: {}",
            path.display(),
            String::from_utf8_lossy(&out.stderr).trim()
        )));
    }
    let text = String::from_utf8_lossy(&out.stdout);
    text.trim().trim_end_matches(',').parse().map_err(|e| {
        Error::caused(
            format!(
                "ffprobe {}: expected a frame count, found {:?}",
                path.display(),
                text.trim()
            ),
            e,
        )
    })
}

/// The frame rate of a video's first stream from `ffprobe` (`r_frame_rate`, e.g. `10/1`); `None` when
/// ffprobe is missing or says nothing usable (a positive, finite rate).
pub fn probe_frame_rate(path: &Path) -> Option<f64> {
    let out = Command::new("ffprobe")
        .args(["-v", "error", "-select_streams", "v:0", "-show_entries"])
        .args(["stream=r_frame_rate", "-of", "default=nw=1:nk=1"])
        .arg(path)
        .output()
        .ok()?;
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().next()?.trim();
    let fps = match line.split_once('/') {
        Some((a, b)) => a.parse::<f64>().ok()? / b.parse::<f64>().ok()?,
        None => line.parse().ok()?,
    };
    (fps.is_finite() && fps > 0.0).then_some(fps)
}

/// A tracking video: each frame is drawn with its tracks (boxes, ids, trails and overlay lines, by
/// [`Annotator`](crate::viz::draw::Annotator)) on a copy of the frame — the caller's image stays untouched —
/// and written by a [`VideoWriter`] that opens at the first frame, with its size.
///
/// ```
/// use kestrel::viz::draw::id_colour;
/// use kestrel::viz::video::{TrackVideo, VideoOptions, VideoOutput};
/// use kestrel::{BBox, Track, TrackState};
/// let dir = std::env::temp_dir().join(format!("kestrel_track_video_doc_{}", std::process::id()));
/// std::fs::create_dir_all(&dir).unwrap();
/// // No such ffmpeg: the frames are written as PNG files.
/// let opts = VideoOptions { ffmpeg: "no-such-ffmpeg".into(), ..VideoOptions::default() };
/// let mut video = TrackVideo::new(dir.join("out.mp4"), opts, 12);
/// let track = Track { id: 3, bbox: BBox::new(10.0, 10.0, 50.0, 60.0), score: 0.9, class: 0,
///                     state: TrackState::Tracked, age: 1, hits: 1, time_since_update: 0, det_index: None };
/// let frame = image::RgbImage::new(120, 80);
/// video.frame(&frame, &[track], &["frame 1".to_string()]).unwrap();
/// assert!(video.notice().unwrap().contains("writing PNG frames"));
/// let Some(VideoOutput::Frames { dir: frames, frames: 1 }) = video.finish().unwrap() else { panic!() };
/// let drawn = image::open(frames.join("000001.png")).unwrap().to_rgb8();
/// assert_eq!(*drawn.get_pixel(10, 30), id_colour(3)); // the box's left edge
/// assert_eq!(*frame.get_pixel(10, 30), image::Rgb([0, 0, 0])); // the caller's frame is unchanged
/// # std::fs::remove_dir_all(&dir).unwrap();
/// ```
#[derive(Debug)]
pub struct TrackVideo {
    path: PathBuf,
    opts: VideoOptions,
    trail: usize,
    writer: Option<(VideoWriter, crate::viz::draw::Annotator)>,
    /// The frame being drawn on, reused from frame to frame.
    canvas: RgbImage,
}

impl TrackVideo {
    /// A video to `path` with trails of `trail` frames; nothing is written before the first frame.
    pub fn new(path: impl Into<PathBuf>, opts: VideoOptions, trail: usize) -> TrackVideo {
        TrackVideo {
            path: path.into(),
            opts,
            trail,
            writer: None,
            canvas: RgbImage::new(0, 0),
        }
    }

    /// Draws `tracks` and the `overlay` lines on a copy of `img` and appends it.
    pub fn frame(
        &mut self,
        img: &RgbImage,
        tracks: &[crate::types::Track],
        overlay: &[String],
    ) -> Result<()> {
        self.frame_with_notes(img, tracks, &[], overlay)
    }

    /// [`frame`](Self::frame), with `notes[i]` (when given) as a warning label under `tracks[i]`'s box
    /// ([`Annotator::annotate_with_notes`](crate::viz::draw::Annotator::annotate_with_notes)).
    pub fn frame_with_notes(
        &mut self,
        img: &RgbImage,
        tracks: &[crate::types::Track],
        notes: &[Option<String>],
        overlay: &[String],
    ) -> Result<()> {
        if self.writer.is_none() {
            let w = VideoWriter::create(&self.path, img.width(), img.height(), &self.opts)?;
            let a = crate::viz::draw::Annotator::for_width(self.trail, img.width());
            self.writer = Some((w, a));
        }
        let Some((w, a)) = self.writer.as_mut() else {
            unreachable!("opened above");
        };
        if self.canvas.dimensions() == img.dimensions() {
            self.canvas.copy_from_slice(img);
        } else {
            self.canvas = img.clone();
        }
        a.annotate_with_notes(&mut self.canvas, tracks, notes, overlay);
        w.write_frame(&self.canvas)
    }

    /// Why the output is not a video ([`VideoWriter::notice`]), once the first frame opened it.
    pub fn notice(&self) -> Option<&str> {
        self.writer.as_ref().and_then(|(w, _)| w.notice())
    }

    /// Finishes the video; `None` when no frame was given.
    pub fn finish(self) -> Result<Option<VideoOutput>> {
        self.writer.map(|(w, _)| w.finish()).transpose()
    }
}
