//! Look-back tracking: a slow detector thread and a fast motion thread, stale detections marched to the
//! present (Kaputa & Landy, "YOLBO", IEEE Access 2021; the antelope paper's speed-adaptive search region).
//!
//! A detector that takes `D` seconds per frame can only look at every `N`-th frame, and its answer for frame
//! `j` arrives while frame `j + N` is being read. Look-back answers every frame at once from sparse optical
//! flow and, when the stale answer arrives, carries each detected box from `j` to the present with a motion
//! vector that was summed up while the detector worked: one vector addition.
//!
//! The pieces, in layers (a file uses only the files of the layers before it in this list; `tests/lookback/
//! layers.rs` checks it):
//!
//! 1. `mode` ([`Mode`]: the published tracker [`Mode::Lookback`], the improved one [`Mode::LookbackPlus`]
//!    and the baselines of YOLBO section VI; skip lists), `clock` ([`Clock`]: a deterministic virtual clock,
//!    frame `k` read at `k / fps` and an answer for frame `j` usable from the first frame read at or after
//!    `j / fps + D`, or real time; [`KeyFrames`]), `detectors` ([`DetectorSource`]: [`FileDetector`],
//!    [`SimulatedDetector`], [`OnnxSource`]);
//! 2. `params`: [`LookbackParams`] and [`PlusParams`] by name, [`RunConfig`]; `faults`: detector faults
//!    injected ([`Fault`], [`FaultyDetector`]), bad boxes kept out ([`sanitize_detections`]), what a run
//!    saw of its detector ([`DetectorHealth`]);
//! 3. `frames`: the pyramids of past frames ([`PyramidHistory`], [`PyramidRing`]) and their providers, [`FrameFolder`] and
//!    [`PreparedFrames`];
//! 4. `track`: one track, its phase ([`Phase`]), motion log and snapshots;
//! 5. `core`: the tracks, IoU association, keep-alive, output, and the context the modes see;
//! 6. the modes, each on its own: `published` (YOLBO IV.C-D), `plus` (lookback-plus), `baselines`;
//! 7. `engine`: [`Engine`], the frame-step calls, each mode's own state;
//! 8. `output` ([`RunOutput`], [`FrameOutput`], [`FrameEvent`], [`latency_stats`]), `worker` (the
//!    real-time detector thread and its one-frame mailbox) and `live` ([`LiveTracker`]: the loop stepped
//!    one camera frame at a time by a program that runs its own detector);
//! 9. the runs: `virtual_clock` ([`run_virtual`], [`run_virtual_with`]: a callback per frame) and
//!    `real_time` ([`run_real`]; [`run_real_from`]: any frame source, a decoded video, each frame's output
//!    handed to a callback as soon as it is ready);
//! 10. `run`: [`run`] under the clock a configuration names, [`track_rows`];
//! 11. [`sweep`]: modes x skips with latency and accuracy figures, written as JSON;
//! 12. [`demo`]: the `kestrel demo` pipeline (scene, simulated detector, runs, scores).
//!
//! The detector's stale answer is shown as it arrives by `motion-off`; the other modes march it:
//!
//! ```
//! use kestrel::BBox;
//! use kestrel::flow::{GrayImage, Pyramid};
//! use kestrel::lookback::{Engine, LookbackParams, Mode, PyramidHistory};
//! use kestrel::types::Detection;
//! struct Frames(Vec<Pyramid>);
//! impl PyramidHistory for Frames {
//!     fn get(&self, k: usize) -> Option<&Pyramid> { self.0.get(k) }
//! }
//! let frames = Frames((0..3).map(|_| { let mut p = Pyramid::new(); p.build(&GrayImage::filled(64, 48, 9), 2); p }).collect());
//! let mut engine = Engine::new(Mode::MotionOff, LookbackParams::default(), 30.0);
//! let mut out = Vec::new();
//! for k in 0..3 {
//!     engine.begin_frame(k, &frames);
//!     if k == 2 {
//!         // The answer for frame 0 arrives at frame 2 (skip 1).
//!         engine.apply_detections(0, &[Detection::new(BBox::from_tlwh(5.0, 5.0, 10.0, 10.0), 0.9)], &frames);
//!     }
//!     engine.end_frame(k, &frames, &mut out);
//! }
//! assert!(out[1].1.is_empty());
//! assert_eq!(out[2].1[0].bbox, BBox::from_tlwh(5.0, 5.0, 10.0, 10.0));
//! ```

mod baselines;
mod clock;
mod core;
pub mod demo;
mod detectors;
mod engine;
mod faults;
mod frames;
mod live;
mod mode;
mod output;
mod params;
mod plus;
mod published;
mod real_time;
mod run;
mod sweep;
mod track;
mod virtual_clock;
mod worker;

pub use self::core::speed_adaptive_roi;
pub use clock::{Clock, DetectorSim, KeyFrameParams, KeyFrames, VirtualSchedule};
pub use detectors::{DetectorSource, FileDetector, OnnxSource, SimulatedDetector, SimulatedParams};
pub use engine::Engine;
pub use faults::{
    DetectorHealth, DetectorStatus, Fault, FaultLog, FaultyDetector, Injected, fault_draw,
    sanitize_detections,
};
pub use frames::{FrameFolder, FrameProvider, PreparedFrames, PyramidHistory, PyramidRing};
pub use live::LiveTracker;
pub use mode::{MAX_SKIP, Mode, parse_skips};
pub use output::{FrameEvent, FrameOutput, RunOutput, latency_stats};
pub use params::{LOOKBACK_KEYS, LookbackParams, PlusParams, RunConfig};
pub use real_time::{run_real, run_real_from};
pub use run::{run, track_rows};
pub use sweep::{
    NcdThreshold, RunSummary, SweepConfig, SweepGroundTruth, SweepResult, TimedRun, run_prepared,
    summaries_to_json, sweep, sweep_prepared, thread_cpu_seconds,
};
pub use track::Phase;
pub use virtual_clock::{run_virtual, run_virtual_with};
