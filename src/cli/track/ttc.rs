//! `kestrel track --ttc`: time to collision per track as the run goes ([`kestrel::ttc::OnlineTtc`], the
//! arithmetic of `kestrel ttc`): `ttc_s` and `ratio` on every track of the `--jsonl` lines, a `ttc_s`
//! column after the last column of the result rows, and a warning label on the `--render` frames.

use crate::cli::ttc::ScaleArg;
use anyhow::bail;
use kestrel::BBox;
use kestrel::io::jsonl::TrackTtc;
use kestrel::io::mot::{MotRow, WriteOptions, write_results_with, write_results_with_column};
use kestrel::ttc::{OnlineTtc, TtcEstimate, TtcParams};
use kestrel::types::Track;
use std::path::Path;

/// The TTC flags of `kestrel track`.
#[derive(Debug, Clone, clap::Args)]
pub struct TtcArgs {
    /// Time to collision per track, from the rate of change of its box scale (`kestrel ttc`'s estimate,
    /// online: each frame's estimate uses that frame and the ones before it). Adds `ttc_s` and `ratio`
    /// (n = s_t / s_{t-1}, > 1 approaching) to every track of the --jsonl lines (`null` until a track has
    /// two boxes in the window; `ttc_s` `null` also when the scale holds), and a `ttc_s` column to the
    /// result rows: the 11th of MOTChallenge rows, the 19th (after the score) of KITTI rows; seconds,
    /// positive approaching, negative receding, `inf` at a constant scale, `nan` without an estimate,
    /// with --decimals. kestrel's eval and refine refuse files with that column (they say so): track
    /// without --ttc for them. The frame rate is the run's (seqinfo.ini, --frame-rate, the video's; KITTI
    /// 10 Hz). With --render, tracks closing in faster than --ttc-warn get a label.
    #[arg(long)]
    pub ttc: bool,

    /// Frame pairs the log-scale line is fitted over (1 = the raw frame-to-frame ratio), as `kestrel ttc
    /// --window`.
    #[arg(long, value_name = "N", default_value_t = 5, value_parser = crate::cli::at_least_one, requires = "ttc")]
    pub ttc_window: usize,

    /// Box scale of the estimate: height, or sqrt-area (alias area), as `kestrel ttc --scale`.
    #[arg(long, value_enum, value_name = "SCALE", default_value_t = ScaleArg::Height, requires = "ttc")]
    pub ttc_scale: ScaleArg,

    /// With --render: tracks whose TTC is positive and below this many seconds get a `TTC 1.4 s` label in
    /// the warning colour.
    #[arg(long, value_name = "SECONDS", default_value_t = 2.0, value_parser = crate::cli::non_negative, requires = "ttc")]
    pub ttc_warn: f64,
}

impl TtcArgs {
    /// The estimator of a run at `fps` frames per second; `None` without --ttc.
    pub fn online(&self, fps: Option<f64>) -> anyhow::Result<Option<OnlineTtc>> {
        if !self.ttc {
            return Ok(None);
        }
        let Some(fps) = fps.filter(|f| f.is_finite() && *f > 0.0) else {
            bail!(
                "--ttc gives seconds and needs the frame rate: give --frame-rate FPS, or --seqinfo with a \
                 frameRate"
            );
        };
        Ok(Some(OnlineTtc::new(TtcParams {
            scale: self.ttc_scale.scale(),
            window: self.ttc_window,
            fps,
        })))
    }
}

/// The label of a track with estimate `e`, when it warns (`0 < TTC < warn` seconds).
fn warning(warn: f64, e: Option<&TtcEstimate>) -> Option<String> {
    let t = e?.ttc;
    (t > 0.0 && t < warn).then(|| format!("TTC {t:.1} s"))
}

/// The `ttc_s` column of result rows `(frame, id, box)` in the order written by the tracker (frame by
/// frame; a KITTI sequence's classes one after the other, each from frame 0), fed to `ttc` as the run
/// went: NaN without an estimate.
pub fn column<'a>(
    ttc: &mut OnlineTtc,
    rows: impl IntoIterator<Item = (u32, u64, &'a BBox)>,
) -> Vec<f64> {
    let mut out = Vec::new();
    let mut current = None;
    for (frame, id, b) in rows {
        match current {
            // Frames going back: the next class of a KITTI sequence (its own ids), a fresh start.
            Some(f) if frame < f => ttc.reset(),
            Some(f) if frame > f => ttc.end_frame(f),
            _ => {}
        }
        current = Some(frame);
        out.push(ttc.observe(frame, id, b).map_or(f64::NAN, |e| e.ttc));
    }
    out
}

/// Writes MOTChallenge result rows, with their `ttc_s` column ([`column`]) when `ttc` is given.
pub fn write_mot(
    path: &Path,
    rows: &[MotRow],
    opts: &WriteOptions,
    ttc: Option<OnlineTtc>,
) -> kestrel::Result<()> {
    match ttc {
        Some(mut t) => {
            let c = column(&mut t, rows.iter().map(|r| (r.frame, r.id as u64, &r.bbox)));
            write_results_with_column(path, rows, &c, opts)
        }
        None => write_results_with(path, rows, opts),
    }
}

/// The estimates of each frame's tracks in a frame loop: the JSON Lines fields and the render labels.
pub struct FrameTtc {
    online: OnlineTtc,
    warn: f64,
    /// This frame's fields, one per track.
    pub fields: Vec<TrackTtc>,
    /// This frame's labels, one per track (`None`: no warning).
    pub notes: Vec<Option<String>>,
}

impl FrameTtc {
    /// The frame loop's estimator at `fps`; `None` without --ttc.
    pub fn new(args: &TtcArgs, fps: f64) -> anyhow::Result<Option<FrameTtc>> {
        Ok(args.online(Some(fps))?.map(|online| FrameTtc {
            online,
            warn: args.ttc_warn,
            fields: Vec::new(),
            notes: Vec::new(),
        }))
    }

    /// Estimates frame `frame`'s `tracks` (frames increasing).
    pub fn observe(&mut self, frame: u32, tracks: &[Track]) {
        self.fields.clear();
        self.notes.clear();
        for t in tracks {
            let e = self.online.observe(frame, t.id, &t.bbox);
            self.fields.push(TrackTtc::of(e.as_ref()));
            self.notes.push(warning(self.warn, e.as_ref()));
        }
        self.online.end_frame(frame);
    }
}
