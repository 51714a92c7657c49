//! One run over a folder of frames under the clock its configuration names, and the same as
//! MOTChallenge rows (what `kestrel track --tracker lookback` writes).

use super::clock::Clock;
use super::detectors::{DetectorSource, FileDetector};
use super::frames::FrameFolder;
use super::mode::Mode;
use super::output::RunOutput;
use super::params::RunConfig;
use super::real_time::run_real;
use super::virtual_clock::run_virtual;
use crate::error::Result;
use std::path::PathBuf;

/// Runs one configuration over a folder of frames, under the clock `cfg.clock` says.
pub fn run(
    frames: &[PathBuf],
    detector: Box<dyn DetectorSource>,
    cfg: &RunConfig,
) -> Result<RunOutput> {
    cfg.validate()?;
    match cfg.clock {
        Clock::Virtual { .. } => {
            let mut src = FrameFolder::for_config(frames.to_vec(), cfg, detector.needs_image());
            let mut detector = detector;
            run_virtual(&mut src, detector.as_mut(), cfg)
        }
        Clock::Real { .. } => run_real(frames, detector, cfg),
    }
}

/// One look-back configuration over a frame folder and a detection file of every frame, as MOTChallenge
/// result rows (1-based frames, ready for `io::mot::write_results`) — what `kestrel track --tracker
/// lookback` runs (virtual clock, deterministic).
pub fn track_rows(
    frames: &[PathBuf],
    dets: &std::path::Path,
    mode: Mode,
    skip: u32,
    fps: f64,
) -> Result<Vec<crate::io::mot::MotRow>> {
    let det = FileDetector::from_file(dets)?;
    let cfg = RunConfig::new(
        mode,
        skip,
        Clock::Virtual {
            fps,
            detector_ms: None,
        },
    );
    Ok(run(frames, Box::new(det), &cfg)?.rows())
}
