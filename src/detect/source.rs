//! Frame sources: an image folder (sorted by file name) or a video file decoded by the `ffmpeg` command.
//!
//! Image files are decoded by [`crate::io::frames::load_rgb`], the frame loader of every path. Decoding runs
//! ahead of the consumer in its own thread and hands frames over a bounded channel, so JPEG
//! or video decoding overlaps inference without unbounded memory. A source is an iterator of
//! `Result<(index, RgbImage)>`; `index` is 0-based (MOTChallenge frame numbers are `index + 1`).
//!
//! Video goes through `ffmpeg -i FILE -f rawvideo -pix_fmt rgb24 -` (Debian/Ubuntu package `ffmpeg`); the
//! frame size comes from `ffprobe` of the same package. Both are looked for when the source opens, with a
//! message saying how to install them.
//!
//! ```no_run
//! use kestrel::detect::source::FrameSource;
//! for frame in FrameSource::open("vtest.avi".as_ref(), 4)? {
//!     let (index, image) = frame?;
//!     println!("frame {} is {}x{}", index + 1, image.width(), image.height());
//! }
//! # Ok::<(), kestrel::Error>(())
//! ```

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;

use image::RgbImage;

use crate::{Error, Result};

/// Video file extensions [`FrameSource::open`] sends to ffmpeg.
pub const VIDEO_EXTENSIONS: [&str; 9] = [
    "mp4", "avi", "mkv", "mov", "webm", "m4v", "mpg", "mpeg", "ts",
];

type Item = Result<(usize, RgbImage)>;

/// Frames decoded ahead in a background thread.
#[derive(Debug)]
pub struct FrameSource {
    rx: Option<Receiver<Item>>,
    thread: Option<JoinHandle<()>>,
    len: Option<usize>,
    size: Option<(u32, u32)>,
    description: String,
}

/// The frame size and (when known) frame count of a video, from ffprobe.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct VideoInfo {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Number of frames, when the container says.
    pub frames: Option<usize>,
}

fn tool_missing(tool: &str) -> Error {
    Error::Other(format!(
        "video input needs the `{tool}` command, which was not found on PATH; install FFmpeg \
         (Debian/Ubuntu: `apt install ffmpeg`) or extract the frames to a folder and use --frames DIR"
    ))
}

/// Checks that `tool` (`ffmpeg` or `ffprobe`) can be run.
pub fn check_tool(tool: &str) -> Result<()> {
    match Command::new(tool)
        .arg("-version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
    {
        Ok(s) if s.success() => Ok(()),
        Ok(s) => Err(Error::Other(format!("`{tool} -version` failed ({s})"))),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Err(tool_missing(tool)),
        Err(e) => Err(Error::Other(format!("could not run `{tool}`: {e}"))),
    }
}

/// Asks ffprobe for the first video stream's size and frame count.
pub fn probe_video(path: &Path) -> Result<VideoInfo> {
    check_tool("ffprobe")?;
    if !path.is_file() {
        return Err(Error::io(
            path,
            std::io::Error::new(std::io::ErrorKind::NotFound, "video file not found"),
        ));
    }
    let out = Command::new("ffprobe")
        .args([
            "-v",
            "error",
            "-select_streams",
            "v:0",
            "-show_entries",
            "stream=width,height,nb_frames",
            "-of",
            "default=noprint_wrappers=1",
        ])
        .arg(path)
        .stdin(Stdio::null())
        .output()
        .map_err(|e| Error::Other(format!("could not run ffprobe: {e}")))?;
    if !out.status.success() {
        return Err(Error::invalid(
            crate::error::Location::file(path),
            format!(
                "ffprobe could not read the video: {}",
                String::from_utf8_lossy(&out.stderr).trim()
            ),
        ));
    }
    parse_probe(&String::from_utf8_lossy(&out.stdout), path)
}

fn parse_probe(text: &str, path: &Path) -> Result<VideoInfo> {
    let (mut w, mut h, mut n) = (None, None, None);
    for line in text.lines() {
        match line.trim().split_once('=') {
            Some(("width", v)) => w = v.parse::<u32>().ok(),
            Some(("height", v)) => h = v.parse::<u32>().ok(),
            Some(("nb_frames", v)) => n = v.parse::<usize>().ok().filter(|&n| n > 0),
            _ => {}
        }
    }
    match (w, h) {
        (Some(width), Some(height)) if width > 0 && height > 0 => Ok(VideoInfo {
            width,
            height,
            frames: n,
        }),
        _ => Err(Error::invalid(
            crate::error::Location::file(path),
            "the file has no video stream with a frame size (ffprobe found none)",
        )),
    }
}

impl FrameSource {
    /// A folder of images (`.jpg`, `.jpeg`, `.png`, `.bmp`, sorted by name) or a video file (by extension, see
    /// [`VIDEO_EXTENSIONS`]), decoded up to `queue` frames ahead.
    pub fn open(path: &Path, queue: usize) -> Result<Self> {
        if path.is_dir() {
            return Self::images(path, queue);
        }
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .unwrap_or_default();
        if VIDEO_EXTENSIONS.contains(&ext.as_str()) {
            Self::video(path, queue)
        } else if path.exists() {
            Err(Error::invalid(
                crate::error::Location::file(path),
                format!(
                    "not a folder of images nor a video file (expected a directory or one of the extensions {})",
                    VIDEO_EXTENSIONS.join(", ")
                ),
            ))
        } else {
            Err(Error::io(
                path,
                std::io::Error::new(std::io::ErrorKind::NotFound, "no such file or folder"),
            ))
        }
    }

    /// Images of a folder in file-name order.
    pub fn images(dir: &Path, queue: usize) -> Result<Self> {
        let files = crate::io::frames::list_images(dir)?;
        Self::image_files(files, queue, format!("{}", dir.display()))
    }

    /// The given image files, in the given order.
    pub fn image_files(files: Vec<PathBuf>, queue: usize, description: String) -> Result<Self> {
        let len = files.len();
        let (tx, rx) = sync_channel::<Item>(queue.max(1));
        let thread = std::thread::Builder::new()
            .name("kestrel-decode".into())
            .spawn(move || {
                for (i, f) in files.iter().enumerate() {
                    let item = crate::io::frames::load_rgb(f).map(|img| (i, img));
                    let stop = item.is_err();
                    if tx.send(item).is_err() || stop {
                        return;
                    }
                }
            })
            .map_err(|e| Error::Other(format!("could not start the decoding thread: {e}")))?;
        Ok(FrameSource {
            rx: Some(rx),
            thread: Some(thread),
            len: Some(len),
            size: None,
            description,
        })
    }

    /// A video file decoded by ffmpeg to RGB frames.
    pub fn video(path: &Path, queue: usize) -> Result<Self> {
        check_tool("ffmpeg")?;
        let info = probe_video(path)?;
        let mut child = Command::new("ffmpeg")
            .args(["-v", "error", "-nostdin", "-i"])
            .arg(path)
            .args(["-map", "0:v:0", "-f", "rawvideo", "-pix_fmt", "rgb24", "-"])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| Error::Other(format!("could not start ffmpeg: {e}")))?;
        let stdout = child.stdout.take().expect("piped stdout");
        let (tx, rx) = sync_channel::<Item>(queue.max(1));
        let p = path.to_path_buf();
        let thread = std::thread::Builder::new()
            .name("kestrel-ffmpeg".into())
            .spawn(move || read_frames(child, stdout, info, p, tx))
            .map_err(|e| Error::Other(format!("could not start the decoding thread: {e}")))?;
        Ok(FrameSource {
            rx: Some(rx),
            thread: Some(thread),
            len: info.frames,
            size: Some((info.width, info.height)),
            description: format!("{}", path.display()),
        })
    }

    /// Number of frames, when known in advance (image folders; videos whose container says).
    pub fn len_hint(&self) -> Option<usize> {
        self.len
    }

    /// Frame size, when known before decoding (videos).
    pub fn frame_size(&self) -> Option<(u32, u32)> {
        self.size
    }

    /// The folder or file name, for messages.
    pub fn description(&self) -> &str {
        &self.description
    }
}

fn read_frames(
    mut child: Child,
    mut stdout: std::process::ChildStdout,
    info: VideoInfo,
    path: PathBuf,
    tx: SyncSender<Item>,
) {
    let frame_bytes = info.width as usize * info.height as usize * 3;
    let mut index = 0;
    loop {
        let mut buf = vec![0u8; frame_bytes];
        match read_full(&mut stdout, &mut buf) {
            Ok(0) => break,
            Ok(n) if n == frame_bytes => {
                let img = RgbImage::from_raw(info.width, info.height, buf).expect("frame size");
                if tx.send(Ok((index, img))).is_err() {
                    // The consumer stopped early: end ffmpeg instead of decoding the rest.
                    let _ = child.kill();
                    let _ = child.wait();
                    return;
                }
                index += 1;
            }
            Ok(n) => {
                let _ = tx.send(Err(Error::invalid(
                    crate::error::Location::file(&path),
                    format!(
                        "ffmpeg stopped in the middle of frame {} ({n} of {frame_bytes} bytes)",
                        index + 1
                    ),
                )));
                let _ = child.kill();
                let _ = child.wait();
                return;
            }
            Err(e) => {
                let _ = tx.send(Err(Error::io(&path, e)));
                let _ = child.kill();
                let _ = child.wait();
                return;
            }
        }
    }
    let mut err = String::new();
    if let Some(mut s) = child.stderr.take() {
        let _ = s.read_to_string(&mut err);
    }
    match child.wait() {
        Ok(s) if s.success() => {
            if index == 0 {
                let _ = tx.send(Err(Error::invalid(
                    crate::error::Location::file(&path),
                    "ffmpeg decoded no frames",
                )));
            } else if let Some(n) = info.frames.filter(|&n| index < n && !err.trim().is_empty()) {
                // ffmpeg exits 0 on a file cut short, decoding what it can and printing errors: the
                // frames missing at the end would otherwise go unnoticed.
                let first: Vec<&str> = err.trim().lines().take(3).collect();
                let _ = tx.send(Err(Error::invalid(
                    crate::error::Location::file(&path),
                    format!(
                        "ffmpeg decoded only {index} of the {n} frames the container lists, with errors \
                         (is the file cut short?): {}; only its first {index} frames can be read",
                        first.join(" / ")
                    ),
                )));
            }
        }
        Ok(s) => {
            let _ = tx.send(Err(Error::invalid(
                crate::error::Location::file(&path),
                format!("ffmpeg failed ({s}): {}", err.trim()),
            )));
        }
        Err(e) => {
            let _ = tx.send(Err(Error::Other(format!("waiting for ffmpeg: {e}"))));
        }
    }
}

/// Reads until `buf` is full or end of file; returns the bytes read.
fn read_full(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

impl Iterator for FrameSource {
    type Item = Result<(usize, RgbImage)>;

    fn next(&mut self) -> Option<Self::Item> {
        self.rx.as_ref()?.recv().ok()
    }
}

impl Drop for FrameSource {
    fn drop(&mut self) {
        // Closing the channel first makes a blocked decoder thread see the hang-up and stop.
        self.rx.take();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn probe_output_parsing() {
        let p = Path::new("v.mp4");
        let i = parse_probe("width=768\nheight=576\nnb_frames=795\n", p).unwrap();
        assert_eq!(
            i,
            VideoInfo {
                width: 768,
                height: 576,
                frames: Some(795)
            }
        );
        let i = parse_probe("width=768\nheight=576\nnb_frames=N/A\n", p).unwrap();
        assert_eq!(i.frames, None);
        assert!(
            parse_probe("", p)
                .unwrap_err()
                .to_string()
                .contains("v.mp4")
        );
    }

    #[test]
    fn missing_tool_message() {
        let e = check_tool("kestrel-no-such-tool-xyz").unwrap_err();
        assert!(e.to_string().contains("apt install ffmpeg"));
    }

    #[test]
    fn read_full_stops_at_eof() {
        let mut r: &[u8] = &[1, 2, 3];
        let mut b = [0u8; 5];
        assert_eq!(read_full(&mut r, &mut b).unwrap(), 3);
    }
}
