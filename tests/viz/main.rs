//! Synthetic scenes (and their occlusion options), drawing, plots, video encoding and `kestrel demo`.
//!
//! One test binary per stage of the data path (link time); each file below is one subject.

#[path = "../common/mod.rs"]
mod common;

mod demo;
mod determinism;
mod occlusion;
mod render;
mod scene;
