//! Where the frames come from: the pyramids of past frames every mode reads ([`PyramidHistory`]), and the
//! two providers of the virtual clock, a folder decoded on demand into a ring ([`FrameFolder`], which the
//! real-time loop also fills) and a sequence decoded once for a whole sweep ([`PreparedFrames`]).
//!
//! Each frame is decoded once and its pyramid built once; the engine, the corner detector and every track
//! read that one pyramid (and the cached ones of earlier frames).

use super::detectors::DetectorSource;
use super::params::RunConfig;
use crate::error::{Error, Result};
use crate::flow::{GrayImage, Pyramid, rgb_to_gray};
use crate::io::frames::load_rgb;
use crate::types::Detection;
use rayon::prelude::*;
use std::path::PathBuf;
use std::sync::Arc;

/// Pyramids of past frames, by frame index (`None` once evicted).
pub trait PyramidHistory {
    /// The pyramid of frame `k`, if still held.
    fn get(&self, k: usize) -> Option<&Pyramid>;
}

/// A frame source for the virtual clock.
pub trait FrameProvider: PyramidHistory {
    /// Number of frames.
    fn len(&self) -> usize;
    /// Whether there are no frames.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Makes frame `k` available (decodes it and builds its pyramid, once).
    fn load(&mut self, k: usize) -> Result<()>;
    /// The decoded colour frame `k`, when the provider holds it.
    fn image(&self, k: usize) -> Option<&image::RgbImage>;
}

/// Where a [`FrameFolder`] reads its frames.
enum Frames {
    /// Image files, decoded when asked for (in any order).
    Paths(Vec<PathBuf>),
    /// Decoded frames handed over in order (a video), `len` of them; `next` is the index of the next one.
    Stream {
        images: Box<dyn Iterator<Item = Result<image::RgbImage>> + Send>,
        len: usize,
        next: usize,
    },
}

/// A folder of frames (or a video's frames, in order) decoded on demand into a ring of pyramids (the
/// streaming source of both clocks).
pub struct FrameFolder {
    frames: Frames,
    ring: PyramidRing,
    keep_image: bool,
    image: Option<(usize, image::RgbImage)>,
}

/// The pyramids of the last `len` frames, by frame index: frame `k` lives in slot `k % len` until frame
/// `k + len` replaces it. Its buffers are reused, so once every slot has held a frame of a size, building
/// another allocates nothing. Every frame source of the look-back loop keeps its frames in one.
#[derive(Debug, Clone)]
pub struct PyramidRing {
    levels: usize,
    slots: Vec<(Option<usize>, Pyramid)>,
    gray: GrayImage,
}

impl PyramidRing {
    /// A ring of `len` slots (at least 2: the motion step reads the previous frame) of pyramids with
    /// `levels` levels above the base.
    pub fn new(len: usize, levels: usize) -> Self {
        PyramidRing {
            levels,
            slots: (0..len.max(2)).map(|_| (None, Pyramid::new())).collect(),
            gray: GrayImage::default(),
        }
    }

    /// Number of slots.
    pub fn len(&self) -> usize {
        self.slots.len()
    }

    /// Whether the ring has no slots (never: it has at least 2).
    pub fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }

    /// Builds frame `k`'s pyramid from its grey image, replacing frame `k - len`'s.
    pub fn ingest_gray(&mut self, k: usize, gray: &GrayImage) {
        let n = self.slots.len();
        let slot = &mut self.slots[k % n];
        slot.1.build(gray, self.levels);
        slot.0 = Some(k);
    }

    /// Builds frame `k`'s pyramid from a colour frame (grey as every frame reader makes it).
    pub fn ingest_rgb(&mut self, k: usize, rgb: &image::RgbImage) {
        let mut gray = std::mem::take(&mut self.gray);
        rgb_to_gray(rgb, &mut gray);
        self.ingest_gray(k, &gray);
        self.gray = gray;
    }

    /// Forgets every frame (the buffers stay).
    pub fn clear(&mut self) {
        for s in &mut self.slots {
            s.0 = None;
        }
    }
}

impl PyramidHistory for PyramidRing {
    fn get(&self, k: usize) -> Option<&Pyramid> {
        let (idx, p) = &self.slots[k % self.slots.len()];
        (*idx == Some(k)).then_some(p)
    }
}

impl FrameFolder {
    /// A source over `paths` keeping the pyramids of the last `history` frames.
    pub fn new(paths: Vec<PathBuf>, levels: usize, history: usize, keep_image: bool) -> Self {
        Self::with_frames(Frames::Paths(paths), levels, history, keep_image)
    }

    fn with_frames(frames: Frames, levels: usize, history: usize, keep_image: bool) -> Self {
        FrameFolder {
            frames,
            ring: PyramidRing::new(history, levels),
            keep_image,
            image: None,
        }
    }

    /// A source over `paths` sized for `cfg`: its pyramid levels and the history its mode reads. With
    /// `keep_image`, the frame just read stays available as colour (for a detector that reads pixels, or a
    /// [`run_virtual_with`](super::run_virtual_with) callback that draws).
    pub fn for_config(paths: Vec<PathBuf>, cfg: &RunConfig, keep_image: bool) -> Self {
        FrameFolder::new(
            paths,
            cfg.params.lk.max_level,
            cfg.mode.history_frames(cfg.longest_skip()),
            keep_image,
        )
    }

    /// A source over `len` frames decoded elsewhere and handed over in order (a video's frames, from
    /// [`crate::detect::source::FrameSource`]), sized for `cfg` as [`FrameFolder::for_config`]. Frames
    /// must be loaded in order; the stream ending before `len` frames is an error.
    pub fn from_stream(
        images: impl Iterator<Item = Result<image::RgbImage>> + Send + 'static,
        len: usize,
        cfg: &RunConfig,
        keep_image: bool,
    ) -> Self {
        Self::with_frames(
            Frames::Stream {
                images: Box::new(images),
                len,
                next: 0,
            },
            cfg.params.lk.max_level,
            cfg.mode.history_frames(cfg.longest_skip()),
            keep_image,
        )
    }

    /// Builds frame `k`'s pyramid from an already decoded image (the real-time loop decodes its frames
    /// itself, and shares each image with the detector thread).
    pub(crate) fn ingest(&mut self, k: usize, rgb: &image::RgbImage) {
        self.ring.ingest_rgb(k, rgb);
    }
}

impl PyramidHistory for FrameFolder {
    fn get(&self, k: usize) -> Option<&Pyramid> {
        self.ring.get(k)
    }
}

impl FrameProvider for FrameFolder {
    fn len(&self) -> usize {
        match &self.frames {
            Frames::Paths(p) => p.len(),
            Frames::Stream { len, .. } => *len,
        }
    }
    fn load(&mut self, k: usize) -> Result<()> {
        let rgb = match &mut self.frames {
            Frames::Paths(p) => load_rgb(&p[k])?,
            Frames::Stream { images, len, next } => {
                if k != *next {
                    return Err(Error::Other(format!(
                        "frame {k} asked of a stream of frames whose next one is {next}"
                    )));
                }
                let rgb = images.next().transpose()?.ok_or_else(|| {
                    Error::Other(format!("the frames ended after {k} of the {len} expected"))
                })?;
                *next += 1;
                rgb
            }
        };
        self.ingest(k, &rgb);
        if self.keep_image {
            self.image = Some((k, rgb));
        }
        Ok(())
    }
    fn image(&self, k: usize) -> Option<&image::RgbImage> {
        self.image
            .as_ref()
            .filter(|(i, _)| *i == k)
            .map(|(_, im)| im)
    }
}

/// Every frame of a sequence decoded once and its pyramid built once, with the detector's answer for every
/// frame: a sweep runs all its modes and skips from this (the virtual clock only decides when each
/// answer may be seen).
pub struct PreparedFrames {
    pyramids: Vec<Pyramid>,
    detections: Arc<Vec<Vec<Detection>>>,
}

impl PreparedFrames {
    /// Decodes `paths` (in parallel) and runs `detector` on every frame.
    pub fn new(
        paths: &[PathBuf],
        levels: usize,
        detector: &mut dyn DetectorSource,
    ) -> Result<Self> {
        let needs_image = detector.needs_image();
        let decoded: Vec<Result<(Pyramid, Option<image::RgbImage>)>> = paths
            .par_iter()
            .map(|p| {
                let rgb = load_rgb(p)?;
                let mut gray = GrayImage::default();
                rgb_to_gray(&rgb, &mut gray);
                let mut pyr = Pyramid::new();
                pyr.build(&gray, levels);
                Ok((pyr, needs_image.then_some(rgb)))
            })
            .collect();
        let mut pyramids = Vec::with_capacity(paths.len());
        let mut detections = Vec::with_capacity(paths.len());
        let empty = image::RgbImage::new(0, 0);
        for (k, d) in decoded.into_iter().enumerate() {
            let (pyr, rgb) = d?;
            detections.push(detector.detect(k, rgb.as_ref().unwrap_or(&empty))?);
            pyramids.push(pyr);
        }
        Ok(PreparedFrames {
            pyramids,
            detections: Arc::new(detections),
        })
    }

    /// A detector that answers from the prepared detections.
    pub fn detector(&self) -> Box<dyn DetectorSource> {
        Box::new(Cached(self.detections.clone()))
    }

    /// The detector's answer for every frame.
    pub fn detections(&self) -> &[Vec<Detection>] {
        &self.detections
    }
}

impl PyramidHistory for PreparedFrames {
    fn get(&self, k: usize) -> Option<&Pyramid> {
        self.pyramids.get(k)
    }
}

/// A shared borrow is the frame provider, so that runs can go in parallel over one set of pyramids
/// (`run_virtual(&mut &prepared, ..)`).
impl PyramidHistory for &PreparedFrames {
    fn get(&self, k: usize) -> Option<&Pyramid> {
        (**self).get(k)
    }
}

impl FrameProvider for &PreparedFrames {
    fn len(&self) -> usize {
        self.pyramids.len()
    }
    fn load(&mut self, _k: usize) -> Result<()> {
        Ok(())
    }
    fn image(&self, _k: usize) -> Option<&image::RgbImage> {
        None
    }
}

struct Cached(Arc<Vec<Vec<Detection>>>);

impl DetectorSource for Cached {
    fn detect(&mut self, frame_index: usize, _image: &image::RgbImage) -> Result<Vec<Detection>> {
        Ok(self.0.get(frame_index).cloned().unwrap_or_default())
    }
    fn needs_image(&self) -> bool {
        false
    }
}
