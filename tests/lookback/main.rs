//! The look-back pipeline: modes, clocks, real data (BlurCar2, vtest), `kestrel lookback` and `track` end to end.
//!
//! One test binary per stage of the data path (link time); each file below is one subject.

#[path = "../common/mod.rs"]
mod common;

mod blurcar2;
mod cli;
mod determinism;
mod faults;
mod identity;
mod layers;
mod live;
mod modes;
mod pipeline;
mod realtime;
mod track_e2e;
mod vtest;
