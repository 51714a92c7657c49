//! The modes (the published tracker, lookback-plus and the baselines of YOLBO section VI) and the skip lists
//! a run or a sweep takes.

use crate::error::{Error, Result};
use std::fmt;
use std::str::FromStr;

/// Which tracker the pipeline runs. Every mode shares the frame loop, the clocks, the association and the
/// keep-alive bookkeeping; they differ only in how boxes move between detector answers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Mode {
    /// The published look-back tracker: U/L/T/F modes, ROI-to-centroid hand-over, motion pre-calculation.
    Lookback,
    /// kestrel's improved look-back (see [`PlusParams`](super::PlusParams)): many forward-backward checked
    /// points per track, re-locked against every fresh box, median motion.
    LookbackPlus,
    /// Stale detections shown as they arrive, no motion (YOLBO VI.D).
    MotionOff,
    /// Glimpse-like: many ROI points per object every frame, re-tracked through the cached frames when a
    /// stale answer arrives (YOLBO VI.E).
    RoiEveryFrame,
    /// Corners over the whole frame every frame; boxes move with the points inside them (YOLBO VI.F).
    FullFrameFlow,
    /// Detect every frame and wait for it: accuracy ceiling, latency = D (YOLBO VI.C).
    EveryFrame,
    /// Classic interpolation: boxes of a detected frame carried forward by motion, the output delayed
    /// until that frame's answer is in (bulk latency of one inference).
    InterpDelayed,
}

impl Mode {
    /// Every mode, in the order the tables list them.
    pub const ALL: [Mode; 7] = [
        Mode::Lookback,
        Mode::LookbackPlus,
        Mode::MotionOff,
        Mode::RoiEveryFrame,
        Mode::FullFrameFlow,
        Mode::EveryFrame,
        Mode::InterpDelayed,
    ];

    /// The command-line name (`lookback`, `lookback-plus`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Mode::Lookback => "lookback",
            Mode::LookbackPlus => "lookback-plus",
            Mode::MotionOff => "motion-off",
            Mode::RoiEveryFrame => "roi-every-frame",
            Mode::FullFrameFlow => "full-frame-flow",
            Mode::EveryFrame => "every-frame",
            Mode::InterpDelayed => "interp-delayed",
        }
    }

    /// Whether the mode needs optical flow at all (motion-off and every-frame do not).
    pub fn uses_flow(self) -> bool {
        !matches!(self, Mode::MotionOff | Mode::EveryFrame)
    }

    /// How many past frames' pyramids the mode reads at `skip` (a frame source keeps at least this many):
    /// the modes that re-track or catch up through cached frames need the frames back to the stalest answer,
    /// the others only the previous frame and this one.
    pub fn history_frames(self, skip: u32) -> usize {
        match self {
            Mode::RoiEveryFrame | Mode::InterpDelayed | Mode::LookbackPlus => {
                2 * (skip as usize + 1) + 4
            }
            _ => 2,
        }
    }

    /// Parses a comma-separated list of mode names.
    pub fn parse_list(s: &str) -> Result<Vec<Mode>> {
        let mut out = Vec::new();
        for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let m: Mode = part.parse()?;
            if !out.contains(&m) {
                out.push(m);
            }
        }
        if out.is_empty() {
            return Err(Error::config("--modes: expected at least one mode"));
        }
        Ok(out)
    }
}

impl fmt::Display for Mode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Mode {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        Mode::ALL
            .iter()
            .copied()
            .find(|m| m.name() == s)
            .ok_or_else(|| {
                let names: Vec<&str> = Mode::ALL.iter().map(|m| m.name()).collect();
                Error::config(format!(
                    "unknown look-back mode {s:?}: expected one of {}",
                    names.join(", ")
                ))
            })
    }
}

/// The largest skip a run takes (and the largest `key_frames.max_skip`): the frame ring of the modes that
/// re-read cached frames grows with the skip, and a detector a thousand frames behind (33 s at 30 fps) is
/// no longer a look-back set-up.
pub const MAX_SKIP: u32 = 1000;

/// Parses a skip list: `0-9`, `0,2,4`, or a mix (`0-3,8`); every skip at most [`MAX_SKIP`].
pub fn parse_skips(s: &str) -> Result<Vec<u32>> {
    let bad = |part: &str| {
        Error::config(format!(
            "expected numbers or ranges like 0-9 or 0,2,4, found {part:?}"
        ))
    };
    let too_large = |v: u32| Error::config(format!("a skip is at most {MAX_SKIP}, found {v}"));
    let mut out = Vec::new();
    for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        if let Some((a, b)) = part.split_once('-') {
            let a: u32 = a.trim().parse().map_err(|_| bad(part))?;
            let b: u32 = b.trim().parse().map_err(|_| bad(part))?;
            if a > b {
                return Err(bad(part));
            }
            if b > MAX_SKIP {
                return Err(too_large(b));
            }
            out.extend(a..=b);
        } else {
            let v: u32 = part.parse().map_err(|_| bad(part))?;
            if v > MAX_SKIP {
                return Err(too_large(v));
            }
            out.push(v);
        }
    }
    if out.is_empty() {
        return Err(bad(s));
    }
    out.sort_unstable();
    out.dedup();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mode_names_round_trip() {
        for m in Mode::ALL {
            assert_eq!(m.name().parse::<Mode>().unwrap(), m);
        }
        assert!("nope".parse::<Mode>().is_err());
        assert_eq!(
            Mode::parse_list("lookback, motion-off,lookback").unwrap(),
            vec![Mode::Lookback, Mode::MotionOff]
        );
    }

    #[test]
    fn skip_lists() {
        assert_eq!(parse_skips("0-3,8").unwrap(), vec![0, 1, 2, 3, 8]);
        assert_eq!(parse_skips("4").unwrap(), vec![4]);
        assert!(parse_skips("3-1").is_err());
        assert!(parse_skips("x").is_err());
        assert_eq!(parse_skips("0-1000").unwrap().len(), 1001);
        let e = parse_skips("0-4000000000").unwrap_err().to_string();
        assert!(e.contains("at most 1000, found 4000000000"), "{e}");
        assert!(parse_skips("1001").is_err());
    }
}
