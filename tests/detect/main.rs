//! Detection and re-identification: YOLOX on real frames, OSNet, video sources, the CLI.
//!
//! One test binary per stage of the data path (link time); each file below is one subject.

#[path = "../common/mod.rs"]
mod common;

mod cli;
mod mot17;
mod ort;
mod reid;
mod video;
mod yolox;
