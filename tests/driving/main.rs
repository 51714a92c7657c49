//! Around the trackers on the driving data: KITTI detection input and its errors, offline refinement
//! (`kestrel refine`) against StrongSORT's GSI and ByteTrack's interpolation, time to collision (`kestrel
//! ttc`) against KITTI's depth labels.
//!
//! One test binary per stage of the data path (link time); each file below is one subject.

#[path = "../common/mod.rs"]
mod common;

mod kitti_input;
mod refine;
mod ttc;
