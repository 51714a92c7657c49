//! Evaluation against TrackEval and scipy: reference results, TrackEval run in the test, `kestrel eval`.
//!
//! One test binary per stage of the data path (link time); each file below is one subject.

#[path = "../common/mod.rs"]
mod common;
#[path = "../eval_support/mod.rs"]
mod eval_support;

mod cli;
mod determinism;
mod lsap_scipy;
mod reference;
mod trackeval;
