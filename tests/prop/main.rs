//! Property tests (proptest) of the core: trackers on arbitrary finite detections, the assignment solver
//! against brute force, box conversions and IoU, and the evaluator's ranges.
//!
//! Case counts are proptest's defaults except where a case is expensive (said there), so that the whole
//! binary runs in a few seconds in a debug build. A failure prints the minimal input proptest shrank it to;
//! fixed findings stay as plain regression tests beside the property that found them.

mod assignment;
mod eval;
mod geometry;
mod trackers;
