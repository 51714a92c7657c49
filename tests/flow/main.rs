//! Optical flow: OpenCV agreement, global motion on real frames, `kestrel flow`.
//!
//! One test binary per stage of the data path (link time); each file below is one subject.

#[path = "../common/mod.rs"]
mod common;

mod cli;
mod global;
mod opencv;
