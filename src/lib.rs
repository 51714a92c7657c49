//! # kestrel — low-latency multi-object tracking
//!
//! The modules follow the data path of a tracker:
//!
//! ```text
//! frames ──► detect ──► detections ──► trackers (motion + assignment) ──► tracks ──► eval / viz
//!    │                                     ▲
//!    └──────────► flow (optical flow) ─────┘   lookback: slow detector + fast motion, concurrently
//! ```
//!
//! - [`geometry`]: boxes, their conversions, IoU.
//! - [`types`]: [`Detection`], [`Track`].
//! - [`io`]: MOTChallenge, KITTI, OTB and JSON Lines formats; atomic writes.
//! - [`motion`]: Kalman filters.
//! - [`assignment`]: linear assignment with a cost limit, greedy matching.
//! - [`bench`]: benchmark crowds of a chosen density and tracker timings.
//! - [`trackers`]: SORT, ByteTrack and the trackers built on them.
//! - [`flow`]: corners, pyramidal Lucas-Kanade, global motion.
//! - [`detect`]: ONNX detectors and re-identification models, frame sources.
//! - [`lookback`]: the look-back pipeline (detector thread + motion thread) and its baselines.
//! - [`eval`]: TrackEval-exact HOTA / CLEAR / Identity, KITTI, OTB and detection metrics.
//! - [`refine`]: offline refinement of results: interpolation, Gaussian smoothing, short-track removal.
//! - [`ttc`]: time to collision per track from the scale change of its boxes, scored against KITTI depth.
//! - [`rng`]: the seeded PRNG (SplitMix64) every deterministic draw uses.
//! - [`scene`]: synthetic videos with ground truth.
//! - [`streams`]: many independent trackers (cameras) on a thread pool.
//! - [`viz`]: plots, annotated frames, HTML reports.
#![warn(missing_docs)]

pub mod assignment;
pub mod bench;
pub mod detect;
pub mod error;
pub mod eval;
pub mod flow;
pub mod geometry;
pub mod io;
pub mod lookback;
pub mod motion;
mod numeric;
pub mod refine;
pub mod rng;
pub mod scene;
pub mod soak;
pub mod streams;
pub mod trackers;
pub mod ttc;
pub mod types;
pub mod viz;

pub use error::{Error, Result};
pub use geometry::BBox;
pub use types::{Detection, Track, TrackState};
