//! The look-back modes' parameters: one definition each, the papers' values as defaults, settable by name
//! (`kestrel lookback --set plus.points=50`); and the configuration of one run (mode, skip, clock, these).
//!
//! ```
//! use kestrel::lookback::LookbackParams;
//! let mut p = LookbackParams::default();
//! p.set("keep_alive", "20").unwrap();
//! p.set("plus.error_filter", "false").unwrap();
//! p.set("plus.fb_threshold", "2.5").unwrap();
//! assert_eq!((p.keep_alive, p.plus.error_filter, p.plus.fb_threshold), (20, false, Some(2.5)));
//! assert!(p.set("keep_alive", "-1").is_err());
//! assert!(p.set("plus.nope", "1").is_err());
//! assert!(p.set("plus.position_fusion", "1.5").is_err());
//! assert_eq!(p.plus.position_fusion, 0.5); // a refused value leaves the old one
//! // Every listed name can be read back and set to its own value.
//! for (k, _, _) in kestrel::lookback::LOOKBACK_KEYS {
//!     let v = p.get(k).unwrap();
//!     p.set(k, &v).unwrap();
//! }
//! ```

use super::clock::{Clock, KeyFrameParams};
use super::mode::{MAX_SKIP, Mode};
use crate::error::{Error, Result};
use crate::flow::{CornerParams, LkParams};
use crate::trackers::params::ParamValue;

/// Parameters shared by every mode (one definition each, with the papers' values as defaults).
#[derive(Debug, Clone, PartialEq)]
pub struct LookbackParams {
    /// Frames a track survives without a matched detection (10 in both papers).
    pub keep_alive: u32,
    /// ROI growth of a stale box in L mode (1.2 in both papers).
    pub roi_growth: f64,
    /// Shi-Tomasi points picked in L mode (15 in YOLBO).
    pub lock_points: usize,
    /// Minimum IoU to associate a detection with a track (tracklet association).
    pub iou_threshold: f64,
    /// Speed-adaptive search region (antelope paper 3.4.2): ROI margin `r = v / framerate` per elapsed
    /// frame, never below the `roi_growth` margin.
    pub speed_adaptive: bool,
    /// lookback and lookback-plus: after the IoU association, match a remaining detection to a remaining
    /// track whose search region (the speed-adaptive ROI of its box at the answer's frame) holds the
    /// detection's centre, nearest first. Off by default: the papers associate by IoU alone
    /// (lookback-plus has its own switch, [`PlusParams::centre_association`], on).
    pub centre_association: bool,
    /// Frames of per-track motion log kept (bounds how stale an answer can be marched exactly).
    pub history: usize,
    /// Lucas-Kanade parameters for every flow call.
    pub lk: LkParams,
    /// Corner detector parameters (`max_corners` is set per call).
    pub corners: CornerParams,
    /// Glimpse-like ROI margin in pixels (YOLBO VI.E: 10).
    pub roi_margin_px: f64,
    /// Points per object for `roi-every-frame`.
    pub roi_points: usize,
    /// Corners over the whole frame for `full-frame-flow`.
    pub full_frame_points: usize,
    /// Settings of `lookback-plus`.
    pub plus: PlusParams,
    /// Which frames the detector is offered (fixed stride by default; adaptive key frames when
    /// `key_frames.max_skip` is above the run's skip).
    pub key_frames: KeyFrameParams,
}

impl Default for LookbackParams {
    fn default() -> Self {
        let corners = CornerParams {
            max_corners: 15,
            quality_level: 0.01,
            min_distance: 3.0,
            ..CornerParams::default()
        };
        LookbackParams {
            keep_alive: 10,
            roi_growth: 1.2,
            lock_points: 15,
            iou_threshold: 0.3,
            speed_adaptive: true,
            centre_association: false,
            history: 64,
            // A 31 px window (OpenCV's default is 21): BlurCar2's shaking, blurred frames lose the
            // single centroid point with 21 px (IoU TP at skip 4: 84.0 % with 21, 92.5 % with 31 or 41).
            lk: LkParams {
                win_size: 31,
                ..LkParams::default()
            },
            corners,
            roi_margin_px: 10.0,
            roi_points: 50,
            full_frame_points: 400,
            plus: PlusParams::default(),
            key_frames: KeyFrameParams::default(),
        }
    }
}

/// Settings of `lookback-plus` (defaults: the configuration that measured best).
#[derive(Debug, Clone, PartialEq)]
pub struct PlusParams {
    /// Points kept per track.
    pub points: usize,
    /// Forward-backward error limit in pixels (`None`: no check).
    pub fb_threshold: Option<f32>,
    /// Median instead of mean displacement.
    pub median: bool,
    /// Select points against every fresh box (false: only once, as the published L -> T hand-over).
    pub relock_every_answer: bool,
    /// New points are picked inside the box scaled by this factor (keeps them off the background).
    pub seed_shrink: f64,
    /// Fewer followed points than this: fall back to the summed motion log.
    pub min_points: usize,
    /// Refill the point set during coasting when fewer than this fraction of the points are left.
    pub refill_fraction: f64,
    /// A new object (and a track whose points were all lost) is caught up from its stale frame to the
    /// present through the cached pyramids once, with points picked inside the fresh box itself, instead
    /// of being shown stale through an L phase. Costs one short re-tracking at a birth only.
    pub birth_catch_up: bool,
    /// Weight of the track's previous box size when a fresh box is applied (0: the detector's size as
    /// is); damps single blurred, oversized detections.
    pub size_smoothing: f64,
    /// Position fusion: the weight of the track's flow-followed position one frame after an answer, when
    /// a fresh box is applied (0: the marched detection's position as is); it falls with the frames since
    /// the track's last answer, as a Kalman gain would.
    pub position_fusion: f64,
    /// Position fusion is skipped (the detection taken as is) when the two positions differ by more than
    /// this fraction of the box's shorter side.
    pub position_gate: f64,
    /// Pick and select points only outside the other boxes of the answer (and the other tracks' boxes).
    pub exclusive_points: bool,
    /// Estimate each frame's displacement from the points whose LK residual is at most the median one.
    pub error_filter: bool,
    /// Detector answers a track survives without a match (0: keep-alive frames only).
    pub keep_alive_answers: u32,
    /// ByteTrack's two-stage association on the tracks' boxes at the answer's frame: detections scoring
    /// at least this are associated first; those below it (and above 0.1) then only with the tracks left,
    /// at an IoU of at least [`PlusParams::second_iou`], and they start no track (0: one stage, every
    /// detection alike).
    pub high_score: f64,
    /// The least IoU of the second association (ByteTrack's cost limit 0.5).
    pub second_iou: f64,
    /// An unmatched detection starts a track only when it scores at least this (0: every detection).
    /// ByteTrack's `track_thresh + 0.1` is 0.6; an answer here is older than its frame, so a birth asks
    /// a little more (0.65 keeps vtest795's ids within 1.2x ByteTrack's, docs/lookback-identity.md).
    pub birth_score: f64,
    /// A track started by an answer is output only once the next answer matches it, and dropped when that
    /// answer does not (ByteTrack's unconfirmed tracks); the first answer's tracks are confirmed at once.
    pub confirm: bool,
    /// With `confirm`, a new track whose detection scores at least this is confirmed (output) at once (1:
    /// every new track waits for the next answer, as in ByteTrack); at a high skip the wait is long.
    pub confirm_score: f64,
    /// ByteTrack's lost-track buffer: a track unmatched for longer than keep-alive is no longer output
    /// but kept, its box still followed, for this many more detector answers (never fewer than
    /// keep-alive frames), so that a later answer can find it again under its id (0: it ends).
    pub lost_answers: u32,
    /// After the IoU association, match a remaining detection to a remaining track whose search region
    /// holds the detection's centre (the shared `centre_association`, for lookback-plus alone).
    pub centre_association: bool,
    /// When an answer re-locks a track whose box overlaps another track's, and the points' motion from
    /// the answer's frame differs from the velocity of the track's fresh boxes by more than this fraction
    /// of its shorter side per frame (and comes nearer to the other track's), the fresh box is marched
    /// with that velocity instead: the points followed the occluder (0: off). Measured in
    /// `docs/lookback-identity.md`: with image velocities it cost BlurCar2 accuracy (the camera shakes);
    /// relative to the camera ([`PlusParams::camera_relative`]) and over at least
    /// [`PlusParams::velocity_span`] frames it keeps BlurCar2 as it was and is on by default.
    pub velocity_gate: f64,
    /// The velocity tests (`velocity_gate`, `transfer_test`) measure the fresh boxes' velocity and the
    /// points' motion relative to the camera: each frame's camera translation (the flow module's
    /// [`estimate_camera_motion`](crate::flow::estimate_camera_motion) on corners outside every track's
    /// box) is taken off both, so that a shaking camera moves neither.
    pub camera_relative: bool,
    /// The fresh boxes' velocity is measured between boxes at least this many frames apart (1: between
    /// consecutive answers); at a low skip, answers a frame or two apart divide the detector's box noise
    /// by little.
    pub velocity_span: usize,
    /// At a re-lock, march the fresh box by the fresh boxes' velocity where most of the points that carry
    /// it lay inside another track's box at the answer's frame and moved with that track (their median
    /// motion within this fraction of the box's shorter side of the other track's own): the points are on
    /// the other object (0: off).
    pub transfer_test: f64,
}

impl Default for PlusParams {
    fn default() -> Self {
        PlusParams {
            points: 30,
            fb_threshold: None,
            median: true,
            relock_every_answer: true,
            seed_shrink: 0.8,
            min_points: 3,
            refill_fraction: 0.0,
            birth_catch_up: true,
            size_smoothing: 0.5,
            position_fusion: 0.5,
            position_gate: 0.3,
            exclusive_points: true,
            error_filter: true,
            keep_alive_answers: 2,
            high_score: 0.5,
            second_iou: 0.5,
            birth_score: 0.65,
            confirm: true,
            confirm_score: 1.0,
            lost_answers: 2,
            centre_association: true,
            velocity_gate: 0.03,
            camera_relative: true,
            velocity_span: 3,
            transfer_test: 0.0,
        }
    }
}

/// The settable parameters, each listed once: its name, the field it sets, its type and what it does.
/// Generates [`LOOKBACK_KEYS`], [`LookbackParams::set`] and [`LookbackParams::get`].
macro_rules! lookback_keys {
    ($( $name:literal => $($field:ident).+ : $ty:ty, $doc:literal; )*) => {
        /// Every name [`LookbackParams::set`] takes, with its type and what it sets (for `--list-params`
        /// and errors).
        pub const LOOKBACK_KEYS: &[(&str, &str, &str)] =
            &[$( ($name, <$ty as ParamValue>::KIND, $doc), )*];

        impl LookbackParams {
            /// Sets one parameter by name (see [`LOOKBACK_KEYS`]); unknown names and bad values are
            /// errors that name the parameter and what was expected, and leave the parameters as they
            /// were.
            pub fn set(&mut self, key: &str, value: &str) -> Result<()> {
                let before = self.clone();
                match key {
                    $( $name => {
                        self.$($field).+ = <$ty as ParamValue>::parse_str(value).map_err(|why| {
                            Error::config(format!("look-back parameter `{key}`: {why}"))
                        })?;
                    } )*
                    _ => {
                        let known: Vec<&str> = LOOKBACK_KEYS.iter().map(|k| k.0).collect();
                        return Err(Error::config(format!(
                            "unknown look-back parameter `{key}`; known: {}",
                            known.join(", ")
                        )));
                    }
                }
                self.validate().inspect_err(|_| *self = before)
            }

            /// The current value of a parameter as text (`None` for an unknown name).
            pub fn get(&self, key: &str) -> Option<String> {
                match key {
                    $( $name => Some(ParamValue::to_text(&self.$($field).+)), )*
                    _ => None,
                }
            }
        }
    };
}

lookback_keys! {
    "keep_alive" => keep_alive: u32, "frames a track survives without a matched detection";
    "roi_growth" => roi_growth: f64, "ROI growth of a stale box in L mode";
    "lock_points" => lock_points: usize, "Shi-Tomasi points picked in L mode";
    "iou_threshold" => iou_threshold: f64, "minimum IoU of a tracklet association";
    "speed_adaptive" => speed_adaptive: bool, "speed-adaptive search region (antelope paper)";
    "centre_association" => centre_association: bool,
        "look-back modes: match what IoU left by centre in the search region";
    "history" => history: usize, "frames of per-track motion log";
    "lk.win_size" => lk.win_size: usize, "Lucas-Kanade window side in pixels";
    "lk.max_level" => lk.max_level: usize, "Lucas-Kanade top pyramid level";
    "corners.quality_level" => corners.quality_level: f64, "Shi-Tomasi quality level";
    "corners.min_distance" => corners.min_distance: f64, "minimum distance between corners";
    "roi_margin_px" => roi_margin_px: f64, "roi-every-frame: ROI margin in pixels";
    "roi_points" => roi_points: usize, "roi-every-frame: points per object";
    "full_frame_points" => full_frame_points: usize, "full-frame-flow: corners over the frame";
    "plus.points" => plus.points: usize, "lookback-plus: points per track";
    "plus.fb_threshold" => plus.fb_threshold: Option<f32>,
        "lookback-plus: forward-backward limit in pixels";
    "plus.median" => plus.median: bool, "lookback-plus: median instead of mean displacement";
    "plus.relock_every_answer" => plus.relock_every_answer: bool,
        "lookback-plus: select points against every fresh box";
    "plus.seed_shrink" => plus.seed_shrink: f64,
        "lookback-plus: new points inside the box scaled by this";
    "plus.min_points" => plus.min_points: usize,
        "lookback-plus: fewer points fall back to the motion log";
    "plus.refill_fraction" => plus.refill_fraction: f64,
        "lookback-plus: refill while coasting below this fraction";
    "plus.birth_catch_up" => plus.birth_catch_up: bool,
        "lookback-plus: catch new objects up through the cache";
    "plus.size_smoothing" => plus.size_smoothing: f64,
        "lookback-plus: weight of the previous box size";
    "plus.position_fusion" => plus.position_fusion: f64,
        "lookback-plus: weight of the followed position, 1 frame on";
    "plus.position_gate" => plus.position_gate: f64,
        "lookback-plus: larger innovations / box side skip the fusion";
    "plus.exclusive_points" => plus.exclusive_points: bool,
        "lookback-plus: points only outside the other boxes";
    "plus.error_filter" => plus.error_filter: bool,
        "lookback-plus: displacement from the better-matching half";
    "plus.keep_alive_answers" => plus.keep_alive_answers: u32,
        "lookback-plus: answers a track survives unmatched";
    "plus.high_score" => plus.high_score: f64,
        "lookback-plus: 2-stage association, lower scores second (0: off)";
    "plus.second_iou" => plus.second_iou: f64,
        "lookback-plus: least IoU of the second association";
    "plus.birth_score" => plus.birth_score: f64,
        "lookback-plus: least score of a detection starting a track";
    "plus.confirm" => plus.confirm: bool,
        "lookback-plus: output a new track once the next answer matches it";
"plus.confirm_score" => plus.confirm_score: f64,
        "lookback-plus: new tracks scoring this are confirmed at once";
    "plus.lost_answers" => plus.lost_answers: u32,
        "lookback-plus: answers a lost track is kept, hidden, to be found";
    "plus.centre_association" => plus.centre_association: bool,
        "lookback-plus: match what IoU left by centre in the search region";
    "plus.velocity_gate" => plus.velocity_gate: f64,
        "lookback-plus: re-lock marches by fresh-box velocity past this x side/frame";
    "plus.camera_relative" => plus.camera_relative: bool,
        "lookback-plus: velocity tests relative to the camera's motion";
    "plus.velocity_span" => plus.velocity_span: usize,
        "lookback-plus: fresh-box velocity over at least this many frames";
    "plus.transfer_test" => plus.transfer_test: f64,
        "lookback-plus: re-lock marches by velocity where points moved with another track";
    "key_frames.max_skip" => key_frames.max_skip: u32,
        "adaptive key frames: longest skip (<= --skip: fixed)";
    "key_frames.drift" => key_frames.drift: f64,
        "adaptive key frames: offer early past this motion / box side";
}

impl LookbackParams {
    /// The `--list-params` text: every parameter with its type, value and meaning.
    pub fn describe(&self) -> String {
        let mut out = String::from("look-back parameters (--set KEY=VALUE):\n");
        let width = LOOKBACK_KEYS.iter().map(|k| k.0.len()).max().unwrap_or(0);
        for (k, kind, doc) in LOOKBACK_KEYS {
            let v = self.get(k).unwrap_or_default();
            out.push_str(&format!("  {k:width$}  {kind:10}  {v:>6}  {doc}\n"));
        }
        out
    }

    pub(crate) fn validate(&self) -> Result<()> {
        if self.lk.win_size < 3 || self.lk.win_size % 2 == 0 {
            return Err(Error::config(format!(
                "look-back parameter `lk.win_size` must be an odd number >= 3, found {}",
                self.lk.win_size
            )));
        }
        let b = self.plus.position_fusion;
        if !(0.0..=1.0).contains(&b) {
            return Err(Error::config(format!(
                "look-back parameter `plus.position_fusion` must be between 0 and 1, found {b}"
            )));
        }
        if self.plus.position_gate < 0.0 {
            return Err(Error::config(format!(
                "look-back parameter `plus.position_gate` must be >= 0, found {}",
                self.plus.position_gate
            )));
        }
        let drift = self.key_frames.drift;
        if !(drift.is_finite() && drift >= 0.0) {
            return Err(Error::config(format!(
                "look-back parameter `key_frames.drift` must be a number >= 0, found {drift}"
            )));
        }
        if self.lk.win_size > 1001 {
            return Err(Error::config(format!(
                "look-back parameter `lk.win_size` must be at most 1001, found {}",
                self.lk.win_size
            )));
        }
        if self.key_frames.max_skip > MAX_SKIP {
            return Err(Error::config(format!(
                "look-back parameter `key_frames.max_skip` must be at most {}, found {}",
                MAX_SKIP, self.key_frames.max_skip
            )));
        }
        let unit = |name: &str, v: f64| -> Result<()> {
            if (0.0..=1.0).contains(&v) {
                Ok(())
            } else {
                Err(Error::config(format!(
                    "look-back parameter `{name}` must be between 0 and 1, found {v}"
                )))
            }
        };
        unit("iou_threshold", self.iou_threshold)?;
        unit("plus.high_score", self.plus.high_score)?;
        unit("plus.second_iou", self.plus.second_iou)?;
        unit("plus.birth_score", self.plus.birth_score)?;
        unit("plus.confirm_score", self.plus.confirm_score)?;
        unit("plus.size_smoothing", self.plus.size_smoothing)?;
        unit("plus.refill_fraction", self.plus.refill_fraction)?;
        for (name, v) in [
            ("roi_growth", self.roi_growth),
            ("plus.seed_shrink", self.plus.seed_shrink),
        ] {
            if !(v > 0.0 && v <= 100.0) {
                return Err(Error::config(format!(
                    "look-back parameter `{name}` must be a scale factor above 0 (at most 100), found {v}"
                )));
            }
        }
        if self
            .plus
            .fb_threshold
            .is_some_and(|t| t.is_nan() || t < 0.0)
        {
            return Err(Error::config(format!(
                "look-back parameter `plus.fb_threshold` must be >= 0, found {}",
                self.plus.fb_threshold.unwrap_or_default()
            )));
        }
        for (name, v) in [
            ("plus.velocity_gate", self.plus.velocity_gate),
            ("plus.transfer_test", self.plus.transfer_test),
        ] {
            if v.is_nan() || v < 0.0 {
                return Err(Error::config(format!(
                    "look-back parameter `{name}` must be >= 0, found {v}"
                )));
            }
        }
        if self.lk.max_level > 8 {
            return Err(Error::config(format!(
                "look-back parameter `lk.max_level` must be at most 8, found {}",
                self.lk.max_level
            )));
        }
        Ok(())
    }
}

/// Configuration of one run.
#[derive(Debug, Clone)]
pub struct RunConfig {
    /// Which tracker.
    pub mode: Mode,
    /// Every `(skip + 1)`-th frame is offered to the detector (with adaptive key frames,
    /// [`LookbackParams::key_frames`], the shortest gap between two offers).
    pub skip: u32,
    /// Virtual or real time.
    pub clock: Clock,
    /// Tracker parameters (keep-alive, ROI growth, ...).
    pub params: LookbackParams,
    /// The source's frame rate (frames per second), for speeds.
    pub frame_rate: f64,
}

impl RunConfig {
    /// Defaults for `mode` at `skip` under `clock`, 30 fps.
    pub fn new(mode: Mode, skip: u32, clock: Clock) -> Self {
        let frame_rate = match clock {
            Clock::Virtual { fps, .. } => fps,
            Clock::Real { fps, .. } => fps.unwrap_or(30.0),
        };
        RunConfig {
            mode,
            skip,
            clock,
            params: LookbackParams::default(),
            frame_rate,
        }
    }

    /// The longest skip the cached history must span: the skip, adaptive key frames' `max_skip`, or the
    /// frames an explicit detector time lags behind (the virtual clock's `D`, the real clock's padding;
    /// at most the motion log's `history`, beyond which an answer cannot be marched exactly anyway, and at most
    /// [`MAX_SKIP`]).
    ///
    /// ```
    /// use kestrel::lookback::{Clock, Mode, RunConfig};
    /// let clock = Clock::Virtual { fps: 30.0, detector_ms: Some(1000.0) };
    /// // One second at 30 fps: the answer for frame j is usable at j + 30, a skip of 29.
    /// assert_eq!(RunConfig::new(Mode::LookbackPlus, 4, clock).longest_skip(), 29);
    /// let clock = Clock::Virtual { fps: 30.0, detector_ms: None };
    /// assert_eq!(RunConfig::new(Mode::LookbackPlus, 4, clock).longest_skip(), 4);
    /// ```
    pub fn longest_skip(&self) -> u32 {
        let (ms, fps) = match self.clock {
            Clock::Virtual { fps, detector_ms } => (detector_ms, fps),
            Clock::Real { fps, detector_ms } => (detector_ms, fps.unwrap_or(self.frame_rate)),
        };
        let lag = match ms {
            Some(ms) if (ms * fps).is_finite() => {
                let frames = (ms / 1000.0 * fps)
                    .ceil()
                    .clamp(0.0, self.params.history as f64);
                (frames as u32).saturating_sub(1)
            }
            _ => 0,
        };
        self.skip
            .max(self.params.key_frames.max_skip)
            .max(lag)
            .min(MAX_SKIP)
    }

    /// Refuses a skip above [`MAX_SKIP`], a frame rate that is not a positive number and a detector time
    /// outside 0 to an hour (both clocks check before their first frame).
    pub(crate) fn validate(&self) -> Result<()> {
        if self.skip > MAX_SKIP {
            return Err(Error::config(format!(
                "skip {} is above the largest one a run takes, {}",
                self.skip, MAX_SKIP
            )));
        }
        let fps_ok = |f: f64| f.is_finite() && f > 0.0;
        // Beyond an hour a detector time only hangs the run (and overflows a `Duration`).
        let detector_ms_ok = |d: f64| (0.0..=3_600_000.0).contains(&d);
        match self.clock {
            Clock::Virtual { fps, detector_ms } => {
                if !fps_ok(fps) {
                    return Err(Error::config(format!(
                        "virtual clock: fps must be positive, got {fps}"
                    )));
                }
                if detector_ms.is_some_and(|d| !detector_ms_ok(d)) {
                    return Err(Error::config(
                        "virtual clock: detector time must be 0 to 3600000 ms (an hour)",
                    ));
                }
            }
            Clock::Real { fps, detector_ms } => {
                if fps.is_some_and(|f| !fps_ok(f)) {
                    return Err(Error::config("real clock: --fps must be positive"));
                }
                if detector_ms.is_some_and(|d| !detector_ms_ok(d)) {
                    return Err(Error::config(
                        "real clock: detector time must be 0 to 3600000 ms (an hour)",
                    ));
                }
            }
        }
        if !fps_ok(self.frame_rate) {
            return Err(Error::config("frame rate must be positive"));
        }
        Ok(())
    }
}
