//! The look-back loop fed one camera frame at a time, for a program that owns its camera and its detector:
//! [`LiveTracker`] holds the [`Engine`] and the pyramids of the last frames ([`PyramidRing`]), and each
//! [`LiveTracker::step`] makes the engine's four calls for one frame in the virtual clock's order (motion,
//! the answers that arrived, the hand-over to the detector, output).
//!
//! When to hand a frame to the detector and when its answer arrives is the caller's: the detector runs
//! wherever the caller runs it (another thread, another device), and its answer for frame `j` is handed to
//! the step of whichever frame is being read when it arrives.
//!
//! ```
//! use kestrel::BBox;
//! use kestrel::flow::GrayImage;
//! use kestrel::lookback::{LiveTracker, LookbackParams, Mode};
//! use kestrel::types::Detection;
//! let mut live = LiveTracker::new(Mode::Lookback, LookbackParams::default(), 30.0, 4).unwrap();
//! let frame = GrayImage::filled(64, 48, 9);
//! let person = [Detection::new(BBox::from_tlwh(5.0, 5.0, 10.0, 10.0), 0.9)];
//! // Frame 0 goes to the detector; its answer comes back while frame 2 is read.
//! let none: [(usize, &[Detection]); 0] = [];
//! assert!(live.step(&frame, true, none).unwrap().is_empty());
//! assert!(live.step(&frame, false, none).unwrap().is_empty());
//! let tracks = live.step(&frame, false, [(0, &person[..])]).unwrap();
//! assert_eq!(tracks[0].bbox, person[0].bbox);
//! assert_eq!(live.frames_read(), 3);
//! ```

use super::engine::Engine;
use super::frames::PyramidRing;
use super::mode::{MAX_SKIP, Mode};
use super::params::LookbackParams;
use crate::error::{Error, Result};
use crate::flow::GrayImage;
use crate::types::{Detection, Track};

/// A look-back tracker stepped frame by frame (see the [module docs](self)).
pub struct LiveTracker {
    engine: Engine,
    ring: PyramidRing,
    max_lag: usize,
    frames: usize,
    /// The frame's (width, height), fixed by the first.
    size: Option<(usize, usize)>,
    out: Vec<(usize, Vec<Track>)>,
}

impl std::fmt::Debug for LiveTracker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveTracker")
            .field("mode", &self.engine.mode())
            .field("max_lag", &self.max_lag)
            .field("frames", &self.frames)
            .finish()
    }
}

impl LiveTracker {
    /// A tracker of `mode` at `frame_rate` whose detector answers at most `max_lag` frames after the frame
    /// it looked at (the pyramids of that many frames are kept, so an answer is marched through every
    /// frame since its own). `interp-delayed` is refused: it outputs a frame only once the next answer is
    /// in, not at once.
    pub fn new(
        mode: Mode,
        params: LookbackParams,
        frame_rate: f64,
        max_lag: usize,
    ) -> Result<LiveTracker> {
        if mode == Mode::InterpDelayed {
            return Err(Error::config(
                "interp-delayed outputs frames late (it waits for the next answer); a live loop needs a \
                 mode that answers every frame at once",
            ));
        }
        if !(frame_rate.is_finite() && frame_rate > 0.0) {
            return Err(Error::config(format!(
                "frame rate: expected a positive number, found {frame_rate}"
            )));
        }
        params.validate()?;
        let most = params.history.min(MAX_SKIP as usize);
        if max_lag > most {
            return Err(Error::config(format!(
                "max lag: expected at most the motion log's history ({most}) frames, found {max_lag}"
            )));
        }
        // An answer `max_lag` frames late is the virtual clock's skip of `max_lag - 1`, whose ring this is.
        let skip = max_lag.saturating_sub(1) as u32;
        let ring = PyramidRing::new(mode.history_frames(skip), params.lk.max_level);
        Ok(LiveTracker {
            engine: Engine::new(mode, params, frame_rate),
            ring,
            max_lag,
            frames: 0,
            size: None,
            out: Vec::new(),
        })
    }

    /// The mode.
    pub fn mode(&self) -> Mode {
        self.engine.mode()
    }

    /// The oldest lag, in frames, an answer can have.
    pub fn max_lag(&self) -> usize {
        self.max_lag
    }

    /// Frames read so far: the index the next [`LiveTracker::step`] gives its frame.
    pub fn frames_read(&self) -> usize {
        self.frames
    }

    /// Whether an answer for frame `j`, handed to the next step, is marched exactly: a frame already read,
    /// at most [`LiveTracker::max_lag`] frames before it (an older one is marched through the frames still
    /// held only).
    pub fn marches_exactly(&self, j: usize) -> bool {
        j < self.frames && self.frames - j <= self.max_lag
    }

    /// Frame `j`, handed to the detector, was replaced by a newer frame before the detector took it (a
    /// one-frame mailbox), so no answer for it will come.
    pub fn withdraw(&mut self, j: usize) {
        self.engine.offer_withdrawn(j);
    }

    /// Reads the next frame (index [`LiveTracker::frames_read`]) and returns its tracks: the motion from the
    /// previous frame, then every `(j, detections)` answer in `answers` (in the order given; each for a
    /// frame already read), then, when `offered`, this frame marked as handed to the detector.
    ///
    /// A frame whose size differs from the first frame's, or an answer for a frame not read yet, is refused
    /// and changes nothing. Once warm, a step allocates only the tracks it returns (the engine's
    /// allocation claim, `tests/lookback_alloc.rs`).
    pub fn step<'a>(
        &mut self,
        frame: &GrayImage,
        offered: bool,
        answers: impl IntoIterator<Item = (usize, &'a [Detection])> + Clone,
    ) -> Result<&[Track]> {
        let size = (frame.width, frame.height);
        if let Some(first) = self.size
            && first != size
        {
            return Err(Error::config(format!(
                "frame {}: expected the first frame's size {}x{}, found {}x{}",
                self.frames, first.0, first.1, size.0, size.1
            )));
        }
        let k = self.frames;
        if let Some((j, _)) = answers.clone().into_iter().find(|(j, _)| *j >= k) {
            return Err(Error::config(format!(
                "an answer for frame {j} while frame {k} is read: expected a frame read before"
            )));
        }
        self.size = Some(size);
        self.ring.ingest_gray(k, frame);
        self.engine.begin_frame(k, &self.ring);
        for (j, dets) in answers {
            self.engine.apply_detections(j, dets, &self.ring);
        }
        if offered {
            self.engine.detector_frame(k);
        }
        self.out.clear();
        self.engine.end_frame(k, &self.ring, &mut self.out);
        self.frames = k + 1;
        Ok(self
            .out
            .iter()
            .find(|(f, _)| *f == k)
            .map_or(&[][..], |(_, t)| t.as_slice()))
    }

    /// Starts over from frame 0 with no tracks (the buffers stay).
    pub fn reset(&mut self) {
        self.engine.reset();
        self.ring.clear();
        self.frames = 0;
        self.size = None;
        self.out.clear();
    }
}
