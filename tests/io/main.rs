//! Readers and writers of every format on real files, malformed inputs, round trips, TrackEval's reader, the
//! JPEG decoder against OpenCV's pixels and Pillow run in the same test.
//!
//! One test binary per stage of the data path (link time); each file below is one subject.

#[path = "../common/mod.rs"]
mod common;

mod data;
mod jpeg;
mod jpeg_pillow;
mod malformed;
mod roundtrip;
mod trackeval_crosscheck;
