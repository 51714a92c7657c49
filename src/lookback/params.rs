//! The look-back modes' parameters: one definition each, the papers' values as defaults, settable by name
//! (`kestrel lookback --set plus.points=50`).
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
//! // Every listed name can be read back and set to its own value.
//! for (k, _, _) in kestrel::lookback::LOOKBACK_KEYS {
//!     let v = p.get(k).unwrap();
//!     p.set(k, &v).unwrap();
//! }
//! ```

use super::plus::PlusParams;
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
        }
    }
}

/// Every name [`LookbackParams::set`] takes, with its type and what it sets (for `--help` and errors).
pub const LOOKBACK_KEYS: &[(&str, &str, &str)] = &[
    (
        "keep_alive",
        "integer",
        "frames a track survives without a matched detection",
    ),
    ("roi_growth", "float", "ROI growth of a stale box in L mode"),
    (
        "lock_points",
        "integer",
        "Shi-Tomasi points picked in L mode",
    ),
    (
        "iou_threshold",
        "float",
        "minimum IoU of a tracklet association",
    ),
    (
        "speed_adaptive",
        "bool",
        "speed-adaptive search region (antelope paper)",
    ),
    ("history", "integer", "frames of per-track motion log"),
    (
        "lk.win_size",
        "integer",
        "Lucas-Kanade window side in pixels",
    ),
    ("lk.max_level", "integer", "Lucas-Kanade top pyramid level"),
    ("corners.quality_level", "float", "Shi-Tomasi quality level"),
    (
        "corners.min_distance",
        "float",
        "minimum distance between corners",
    ),
    (
        "roi_margin_px",
        "float",
        "roi-every-frame: ROI margin in pixels",
    ),
    (
        "roi_points",
        "integer",
        "roi-every-frame: points per object",
    ),
    (
        "full_frame_points",
        "integer",
        "full-frame-flow: corners over the frame",
    ),
    ("plus.points", "integer", "lookback-plus: points per track"),
    (
        "plus.fb_threshold",
        "float|none",
        "lookback-plus: forward-backward limit in pixels",
    ),
    (
        "plus.median",
        "bool",
        "lookback-plus: median instead of mean displacement",
    ),
    (
        "plus.relock_every_answer",
        "bool",
        "lookback-plus: select points against every fresh box",
    ),
    (
        "plus.seed_shrink",
        "float",
        "lookback-plus: new points inside the box scaled by this",
    ),
    (
        "plus.min_points",
        "integer",
        "lookback-plus: fewer points fall back to the motion log",
    ),
    (
        "plus.refill_fraction",
        "float",
        "lookback-plus: refill while coasting below this fraction",
    ),
    (
        "plus.birth_catch_up",
        "bool",
        "lookback-plus: catch new objects up through the cache",
    ),
    (
        "plus.size_smoothing",
        "float",
        "lookback-plus: weight of the previous box size",
    ),
    (
        "plus.exclusive_points",
        "bool",
        "lookback-plus: points only outside the other boxes",
    ),
    (
        "plus.error_filter",
        "bool",
        "lookback-plus: displacement from the better-matching half",
    ),
    (
        "plus.keep_alive_answers",
        "integer",
        "lookback-plus: answers a track survives unmatched",
    ),
];

impl LookbackParams {
    /// The current value of a parameter as text (`None` for an unknown name).
    pub fn get(&self, key: &str) -> Option<String> {
        Some(match key {
            "keep_alive" => self.keep_alive.to_string(),
            "roi_growth" => self.roi_growth.to_string(),
            "lock_points" => self.lock_points.to_string(),
            "iou_threshold" => self.iou_threshold.to_string(),
            "speed_adaptive" => self.speed_adaptive.to_string(),
            "history" => self.history.to_string(),
            "lk.win_size" => self.lk.win_size.to_string(),
            "lk.max_level" => self.lk.max_level.to_string(),
            "corners.quality_level" => self.corners.quality_level.to_string(),
            "corners.min_distance" => self.corners.min_distance.to_string(),
            "roi_margin_px" => self.roi_margin_px.to_string(),
            "roi_points" => self.roi_points.to_string(),
            "full_frame_points" => self.full_frame_points.to_string(),
            "plus.points" => self.plus.points.to_string(),
            "plus.fb_threshold" => self
                .plus
                .fb_threshold
                .map_or_else(|| "none".into(), |v| v.to_string()),
            "plus.median" => self.plus.median.to_string(),
            "plus.relock_every_answer" => self.plus.relock_every_answer.to_string(),
            "plus.seed_shrink" => self.plus.seed_shrink.to_string(),
            "plus.min_points" => self.plus.min_points.to_string(),
            "plus.refill_fraction" => self.plus.refill_fraction.to_string(),
            "plus.birth_catch_up" => self.plus.birth_catch_up.to_string(),
            "plus.size_smoothing" => self.plus.size_smoothing.to_string(),
            "plus.exclusive_points" => self.plus.exclusive_points.to_string(),
            "plus.error_filter" => self.plus.error_filter.to_string(),
            "plus.keep_alive_answers" => self.plus.keep_alive_answers.to_string(),
            _ => return None,
        })
    }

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

    /// Sets one parameter by name (see [`LOOKBACK_KEYS`]); unknown names and bad values are errors that
    /// name the parameter and what was expected.
    pub fn set(&mut self, key: &str, value: &str) -> Result<()> {
        fn parse<T: ParamValue>(key: &str, value: &str) -> Result<T> {
            T::parse_str(value)
                .map_err(|why| Error::config(format!("look-back parameter `{key}`: {why}")))
        }
        let size = |v: &str| parse::<u32>(key, v).map(|n| n as usize);
        match key {
            "keep_alive" => self.keep_alive = parse(key, value)?,
            "roi_growth" => self.roi_growth = parse(key, value)?,
            "lock_points" => self.lock_points = size(value)?,
            "iou_threshold" => self.iou_threshold = parse(key, value)?,
            "speed_adaptive" => self.speed_adaptive = parse(key, value)?,
            "history" => self.history = size(value)?,
            "lk.win_size" => self.lk.win_size = size(value)?,
            "lk.max_level" => self.lk.max_level = size(value)?,
            "corners.quality_level" => self.corners.quality_level = parse(key, value)?,
            "corners.min_distance" => self.corners.min_distance = parse(key, value)?,
            "roi_margin_px" => self.roi_margin_px = parse(key, value)?,
            "roi_points" => self.roi_points = size(value)?,
            "full_frame_points" => self.full_frame_points = size(value)?,
            "plus.points" => self.plus.points = size(value)?,
            "plus.fb_threshold" => {
                self.plus.fb_threshold = match value.trim() {
                    "none" | "off" => None,
                    v => Some(parse::<f64>(key, v)? as f32),
                }
            }
            "plus.median" => self.plus.median = parse(key, value)?,
            "plus.relock_every_answer" => self.plus.relock_every_answer = parse(key, value)?,
            "plus.seed_shrink" => self.plus.seed_shrink = parse(key, value)?,
            "plus.min_points" => self.plus.min_points = size(value)?,
            "plus.refill_fraction" => self.plus.refill_fraction = parse(key, value)?,
            "plus.birth_catch_up" => self.plus.birth_catch_up = parse(key, value)?,
            "plus.size_smoothing" => self.plus.size_smoothing = parse(key, value)?,
            "plus.exclusive_points" => self.plus.exclusive_points = parse(key, value)?,
            "plus.error_filter" => self.plus.error_filter = parse(key, value)?,
            "plus.keep_alive_answers" => self.plus.keep_alive_answers = parse(key, value)?,
            _ => {
                let known: Vec<&str> = LOOKBACK_KEYS.iter().map(|k| k.0).collect();
                return Err(Error::config(format!(
                    "unknown look-back parameter `{key}`; known: {}",
                    known.join(", ")
                )));
            }
        }
        if self.lk.win_size < 3 || self.lk.win_size % 2 == 0 {
            return Err(Error::config(format!(
                "look-back parameter `lk.win_size` must be an odd number >= 3, found {}",
                self.lk.win_size
            )));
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
