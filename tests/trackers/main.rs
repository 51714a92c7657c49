//! Trackers against their original code's outputs, the assignment solver against brute force, `kestrel track`.
//!
//! One test binary per stage of the data path (link time); each file below is one subject.

#[path = "../common/mod.rs"]
mod common;
#[path = "../eval_support/mod.rs"]
mod eval_support;

mod assignment_bruteforce;
mod best_benchmarks;
mod botsort_reference;
mod bytetrack_reference;
mod centertrack_flow;
mod centertrack_flow_cli;
mod centertrack_kitti;
mod centertrack_reference;
mod cli_messages;
mod cli_track;
mod deepsort_cli;
mod deepsort_reference;
mod det_index;
mod determinism;
mod munkres_sklearn;
mod ocsort_reference;
mod ocsort_use_byte;
mod per_class;
mod scene_identity;
mod sort_reference;
mod strongsort_reference;
mod ttc_cli;
