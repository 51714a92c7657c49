//! Trackers by detection. Each tracker is one file whose `update` reads like its paper's algorithm box.
//!
//! - [`Sort`]: SORT (Bewley et al. 2016), the original `abewley/sort` behaviour.
//! - [`ByteTrack`]: ByteTrack (Zhang et al. 2022), the original `ifzhang/ByteTrack` tracker.
//! - [`OcSort`]: OC-SORT (Cao et al. 2023), the original `noahcao/OC_SORT` tracker.
//! - [`CenterTrack`]: CenterTrack's association (Zhou et al. 2020), `xingyizhou/CenterTrack`'s tracker module.
//! - [`BotSort`]: BoT-SORT (Aharon et al. 2022), the original `NirAharon/BoT-SORT` tracker, with camera-motion
//!   compensation from [`cmc`].
//! - [`Best`]: kestrel's own online tracker, built from the pieces of the others (`docs/best.md`).
//!
//! Every tracker implements [`Tracker`]: feed it one frame's detections, get the frame's tracks back.
//!
//! ```
//! use kestrel::trackers::{ByteTrack, ByteTrackParams, Tracker};
//! use kestrel::{BBox, Detection};
//!
//! let mut tracker = ByteTrack::new(ByteTrackParams::default());
//! for frame in 0..5 {
//!     let x = 100.0 + 2.0 * frame as f64;
//!     let detections = vec![Detection::new(BBox::from_tlwh(x, 50.0, 40.0, 100.0), 0.9)];
//!     let tracks = tracker.update(&detections);
//!     assert_eq!(tracks.len(), 1);
//!     assert_eq!(tracks[0].id, 1);
//! }
//! ```
//!
//! Shared steps live once: the association steps in [`association`] (the SORT family's [`SortAssociation`],
//! ByteTrack's [`Matcher`]), identity allocation ([`IdCounter`]) here, every parameter in [`params`].

pub mod appearance;
pub(crate) mod arena;
pub mod association;
pub mod bench;
pub mod best;
pub mod botsort;
pub mod bytetrack;
pub mod centertrack;
pub mod cmc;
pub mod deepsort;
pub mod kitti;
pub mod ocsort;
pub mod params;
pub mod per_class;
pub mod run;
pub mod sort;

pub use association::{Matcher, SortAssociation};
pub use best::{Best, BestParams};
pub use botsort::{BotSort, BotSortParams};
pub use bytetrack::ByteTrack;
pub use centertrack::{CenterTrack, CenterTrackParams};
pub use deepsort::DeepSort;
pub use ocsort::OcSort;
pub use params::{ByteTrackParams, OcSortParams, Params, SortParams};
pub use params::{DeepSortParams, StrongSortParams};
pub use per_class::PerClass;
pub use run::{
    OutputFilter, ResultRows, Sequence, SequenceRun, TrackerSetup, read_split_sequences,
    run_sequence, run_sequence_with_motion,
};
pub use sort::Sort;

use crate::error::Result;
use crate::flow::Transform;
use crate::types::{Detection, Track};
use std::path::Path;

/// A multi-object tracker fed one frame at a time.
pub trait Tracker {
    /// Advances one frame with that frame's detections and returns the tracks to report for it. The
    /// slice is valid until the next call.
    fn update(&mut self, detections: &[Detection]) -> &[Track];
    /// [`Tracker::update`] with the camera motion `warp` from the previous frame to this one (it maps the
    /// previous frame's pixels to this frame's), for the trackers that compensate it
    /// ([`Tracker::compensates_camera_motion`]); the others ignore it.
    fn update_with_motion(&mut self, detections: &[Detection], warp: &Transform) -> &[Track] {
        let _ = warp;
        self.update(detections)
    }
    /// Whether [`Tracker::update_with_motion`] uses its warp (BoT-SORT does).
    fn compensates_camera_motion(&self) -> bool {
        false
    }
    /// Forgets every track and restarts identities and frame counting, as a fresh tracker.
    fn reset(&mut self);
}

/// Hands out track identities 1, 2, 3, ... (per tracker instance).
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct IdCounter {
    last: u64,
}

impl IdCounter {
    /// The next identity.
    #[inline]
    pub fn next_id(&mut self) -> u64 {
        self.last += 1;
        self.last
    }

    /// Restarts at 1.
    pub fn reset(&mut self) {
        self.last = 0;
    }
}

/// The trackers `kestrel track --tracker` knows. A new tracker adds a variant here and in
/// [`TrackerConfig`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TrackerKind {
    /// SORT (max_age, min_hits, iou_threshold).
    Sort,
    /// ByteTrack (track_thresh, match_thresh, track_buffer, ...).
    #[value(name = "bytetrack")]
    ByteTrack,
    /// OC-SORT (det_thresh, iou_threshold, delta_t, inertia, ...).
    #[value(name = "ocsort")]
    OcSort,
    /// CenterTrack's greedy centre association (track_thresh, new_thresh, max_age, kalman, recover_low, ...).
    #[value(name = "centertrack")]
    CenterTrack,
    /// BoT-SORT (track_high_thresh, new_track_thresh, proximity_thresh, appearance_thresh, cmc, ...);
    /// appearance where the detections carry embeddings.
    #[value(name = "botsort")]
    BotSort,
    /// DeepSORT (min_confidence, max_cosine_distance, nn_budget, max_age, n_init, ...); needs embeddings.
    #[value(name = "deepsort")]
    DeepSort,
    /// StrongSORT: DeepSORT with EMA, NSA, MC and woC; needs embeddings.
    #[value(name = "strongsort")]
    StrongSort,
    /// kestrel's own online tracker: BoT-SORT's filter and camera motion, BYTE, OC-SORT's OCR and ORU,
    /// appearance where the detections carry embeddings (docs/best.md).
    #[value(name = "best")]
    Best,
}

impl TrackerKind {
    /// Whether the tracker compares appearance, so its detections need embeddings (a `.npy` detection
    /// file, or a re-identification model on the frames).
    pub fn needs_embeddings(self) -> bool {
        matches!(self, TrackerKind::DeepSort | TrackerKind::StrongSort)
    }

    /// The name used on the command line and in config files.
    pub fn name(self) -> &'static str {
        match self {
            TrackerKind::Sort => SortParams::TRACKER,
            TrackerKind::ByteTrack => ByteTrackParams::TRACKER,
            TrackerKind::OcSort => OcSortParams::TRACKER,
            TrackerKind::CenterTrack => CenterTrackParams::TRACKER,
            TrackerKind::BotSort => BotSortParams::TRACKER,
            TrackerKind::DeepSort => DeepSortParams::TRACKER,
            TrackerKind::StrongSort => StrongSortParams::TRACKER,
            TrackerKind::Best => BestParams::TRACKER,
        }
    }
}

/// A tracker kind with its parameters: what the CLI builds from `--tracker`, `--config` and `--set`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum TrackerConfig {
    /// SORT.
    Sort(SortParams),
    /// ByteTrack.
    ByteTrack(ByteTrackParams),
    /// OC-SORT.
    OcSort(OcSortParams),
    /// CenterTrack.
    CenterTrack(CenterTrackParams),
    /// BoT-SORT.
    BotSort(BotSortParams),
    /// Another configuration run class by class ([`PerClass`], `--per-class`).
    PerClass(Box<TrackerConfig>),
    /// DeepSORT.
    DeepSort(DeepSortParams),
    /// StrongSORT.
    StrongSort(StrongSortParams),
    /// kestrel's best.
    Best(BestParams),
}

impl TrackerConfig {
    /// The kind's defaults.
    pub fn defaults(kind: TrackerKind) -> Self {
        match kind {
            TrackerKind::Sort => TrackerConfig::Sort(SortParams::default()),
            TrackerKind::ByteTrack => TrackerConfig::ByteTrack(ByteTrackParams::default()),
            TrackerKind::OcSort => TrackerConfig::OcSort(OcSortParams::default()),
            TrackerKind::CenterTrack => TrackerConfig::CenterTrack(CenterTrackParams::default()),
            TrackerKind::BotSort => TrackerConfig::BotSort(BotSortParams::default()),
            TrackerKind::DeepSort => TrackerConfig::DeepSort(DeepSortParams::default()),
            TrackerKind::StrongSort => TrackerConfig::StrongSort(StrongSortParams::default()),
            TrackerKind::Best => TrackerConfig::Best(BestParams::default()),
        }
    }

    /// Which tracker.
    pub fn kind(&self) -> TrackerKind {
        match self {
            TrackerConfig::Sort(_) => TrackerKind::Sort,
            TrackerConfig::ByteTrack(_) => TrackerKind::ByteTrack,
            TrackerConfig::OcSort(_) => TrackerKind::OcSort,
            TrackerConfig::CenterTrack(_) => TrackerKind::CenterTrack,
            TrackerConfig::BotSort(_) => TrackerKind::BotSort,
            TrackerConfig::PerClass(c) => c.kind(),
            TrackerConfig::DeepSort(_) => TrackerKind::DeepSort,
            TrackerConfig::StrongSort(_) => TrackerKind::StrongSort,
            TrackerConfig::Best(_) => TrackerKind::Best,
        }
    }

    /// `--set key=value`.
    pub fn set(&mut self, key: &str, value: &str) -> Result<()> {
        match self {
            TrackerConfig::Sort(p) => p.set(key, value),
            TrackerConfig::ByteTrack(p) => p.set(key, value),
            TrackerConfig::OcSort(p) => p.set(key, value),
            TrackerConfig::CenterTrack(p) => p.set(key, value),
            TrackerConfig::BotSort(p) => p.set(key, value),
            TrackerConfig::PerClass(c) => c.set(key, value),
            TrackerConfig::DeepSort(p) => p.set(key, value),
            TrackerConfig::StrongSort(p) => p.set(key, value),
            TrackerConfig::Best(p) => p.set(key, value),
        }
    }

    /// `--config FILE.toml`.
    pub fn apply_toml_file(&mut self, path: &Path) -> Result<()> {
        match self {
            TrackerConfig::Sort(p) => p.apply_toml_file(path),
            TrackerConfig::ByteTrack(p) => p.apply_toml_file(path),
            TrackerConfig::OcSort(p) => p.apply_toml_file(path),
            TrackerConfig::CenterTrack(p) => p.apply_toml_file(path),
            TrackerConfig::BotSort(p) => p.apply_toml_file(path),
            TrackerConfig::PerClass(c) => c.apply_toml_file(path),
            TrackerConfig::DeepSort(p) => p.apply_toml_file(path),
            TrackerConfig::StrongSort(p) => p.apply_toml_file(path),
            TrackerConfig::Best(p) => p.apply_toml_file(path),
        }
    }

    /// The `--list-params` text.
    pub fn describe(&self) -> String {
        match self {
            TrackerConfig::Sort(p) => params::describe(p),
            TrackerConfig::ByteTrack(p) => params::describe(p),
            TrackerConfig::OcSort(p) => params::describe(p),
            TrackerConfig::CenterTrack(p) => params::describe(p),
            TrackerConfig::BotSort(p) => params::describe(p),
            TrackerConfig::PerClass(c) => c.describe(),
            TrackerConfig::DeepSort(p) => params::describe(p),
            TrackerConfig::StrongSort(p) => params::describe(p),
            TrackerConfig::Best(p) => params::describe(p),
        }
    }

    /// Sets the video frame rate for trackers that use one (ByteTrack's lost-track buffer); others ignore it.
    pub fn set_frame_rate(&mut self, fps: f64) {
        if let TrackerConfig::ByteTrack(p) = self {
            p.frame_rate = fps;
        }
        if let TrackerConfig::BotSort(p) = self {
            p.frame_rate = fps;
        }
        if let TrackerConfig::Best(p) = self {
            p.frame_rate = fps;
        }
        if let TrackerConfig::PerClass(c) = self {
            c.set_frame_rate(fps);
        }
    }

    /// Where the tracker's camera motion comes from (its `cmc` parameter; none for trackers without one).
    pub fn cmc(&self) -> cmc::CmcMethod {
        match self {
            TrackerConfig::BotSort(p) => p.cmc,
            TrackerConfig::Best(p) => p.cmc,
            TrackerConfig::PerClass(c) => c.cmc(),
            _ => cmc::CmcMethod::None,
        }
    }

    /// Sets the camera-motion source of trackers that have one (`--gmc-dir` selects the files); an error
    /// for the others.
    pub fn set_cmc(&mut self, method: cmc::CmcMethod) -> Result<()> {
        match self {
            TrackerConfig::BotSort(p) => p.cmc = method,
            TrackerConfig::Best(p) => p.cmc = method,
            TrackerConfig::PerClass(c) => c.set_cmc(method)?,
            other => {
                return Err(crate::Error::config(format!(
                    "tracker {} does not compensate camera motion (cmc {method})",
                    other.kind().name()
                )));
            }
        }
        Ok(())
    }

    /// A fresh tracker.
    pub fn build(&self) -> Box<dyn Tracker + Send> {
        match self {
            TrackerConfig::Sort(p) => Box::new(Sort::new(p.clone())),
            TrackerConfig::ByteTrack(p) => Box::new(ByteTrack::new(p.clone())),
            TrackerConfig::OcSort(p) => Box::new(OcSort::new(p.clone())),
            TrackerConfig::CenterTrack(p) => Box::new(CenterTrack::new(p.clone())),
            TrackerConfig::BotSort(p) => Box::new(BotSort::new(p.clone())),
            TrackerConfig::PerClass(c) => Box::new(PerClass::new((**c).clone())),
            TrackerConfig::DeepSort(p) => Box::new(DeepSort::new(p.clone())),
            TrackerConfig::StrongSort(p) => Box::new(DeepSort::strongsort(p.clone())),
            TrackerConfig::Best(p) => Box::new(Best::new(p.clone())),
        }
    }

    /// Whether result files carry the track's score in the confidence column (ByteTrack's output files
    /// do); otherwise it is 1, as in SORT's and OC-SORT's own output files.
    pub fn reports_scores(&self) -> bool {
        match self {
            TrackerConfig::Sort(_) | TrackerConfig::OcSort(_) => false,
            TrackerConfig::ByteTrack(_) | TrackerConfig::CenterTrack(_) => true,
            TrackerConfig::BotSort(_) | TrackerConfig::Best(_) => true,
            TrackerConfig::PerClass(c) => c.reports_scores(),
            TrackerConfig::DeepSort(_) | TrackerConfig::StrongSort(_) => false,
        }
    }

    /// The detection step of the appearance trackers (which detections they look at, so which crops
    /// need an embedding); `None` for trackers without appearance.
    pub fn appearance_filter(&self) -> Option<deepsort::DetectionFilter> {
        match self {
            TrackerConfig::DeepSort(p) => Some(deepsort::DeepSortSettings::from(p).filter),
            TrackerConfig::StrongSort(p) => Some(deepsort::DeepSortSettings::from(p).filter),
            TrackerConfig::PerClass(c) => c.appearance_filter(),
            _ => None,
        }
    }

    /// This configuration run class by class ([`PerClass`]); already per-class stays as it is.
    pub fn per_class(self) -> TrackerConfig {
        match self {
            TrackerConfig::PerClass(_) => self,
            other => TrackerConfig::PerClass(Box::new(other)),
        }
    }

    /// Whether tracks are kept per class, so result rows carry the class.
    pub fn is_per_class(&self) -> bool {
        matches!(self, TrackerConfig::PerClass(_))
    }

    /// The confidence column a result row gets for a track (see [`TrackerConfig::reports_scores`]).
    pub fn result_conf(&self, track: &Track) -> f64 {
        if self.reports_scores() {
            track.score
        } else {
            1.0
        }
    }
}
