//! `kestrel track --kitti-dets DIR --seqmap FILE --out-dir OUT`: any tracker over KITTI detection folders,
//! per class, one KITTI tracking result per sequence of the seqmap (`kestrel::trackers::kitti`).

use anyhow::Context;
use kestrel::trackers::TrackerConfig;
use kestrel::trackers::kitti::track_kitti_with;
use std::path::{Path, PathBuf};

/// The KITTI input flags of `kestrel track`.
#[derive(Debug, Clone, clap::Args)]
pub struct KittiArgs {
    /// A folder of KITTI detections in AB3DMOT's layout, <SEQ>.txt per sequence (15 comma-separated
    /// columns: frame, type 1 Pedestrian / 2 Car / 3 Cyclist, x1, y1, x2, y2, score, h, w, l, x, y, z,
    /// rot_y, alpha), e.g. pointrcnn_Car_val/. Repeatable; each class is tracked on its own.
    #[arg(
        long,
        value_name = "DIR",
        requires = "seqmap",
        conflicts_with_all = ["dets", "mot_dir", "video", "frames"]
    )]
    pub kitti_dets: Vec<PathBuf>,

    /// The KITTI seqmap of the sequences to track (`seq empty first last`, the last column = the number
    /// of frames, e.g. evaluate_tracking.seqmap.val); needs --kitti-dets and --out-dir.
    #[arg(long, value_name = "FILE", requires = "kitti_dets")]
    pub seqmap: Option<PathBuf>,
}

impl KittiArgs {
    /// Whether the KITTI input was asked for.
    pub fn is_set(&self) -> bool {
        !self.kitti_dets.is_empty()
    }
}

/// Runs the KITTI driver with the tracker configuration built from `--tracker`, `--config` and `--set`
/// (on [`kestrel::trackers::kitti::kitti_defaults`]).
pub fn run(
    args: &KittiArgs,
    cfg: &TrackerConfig,
    out_dir: Option<&Path>,
    decimals: u8,
    ttc: Option<kestrel::ttc::OnlineTtc>,
) -> anyhow::Result<()> {
    let seqmap = args
        .seqmap
        .as_deref()
        .context("--kitti-dets needs --seqmap FILE (e.g. evaluate_tracking.seqmap.val)")?;
    let out_dir =
        out_dir.context("--kitti-dets needs --out-dir DIR (one <SEQ>.txt per sequence)")?;
    // With --ttc, each sequence's rows get their ttc_s column (estimator reset per sequence and class).
    let mut ttc_column = ttc.map(|mut t| {
        move |rows: &[kestrel::io::kitti::KittiRow]| {
            t.reset();
            super::track::ttc::column(&mut t, rows.iter().map(|r| (r.frame, r.id as u64, &r.bbox)))
        }
    });
    let stats = track_kitti_with(
        cfg,
        &args.kitti_dets,
        seqmap,
        out_dir,
        decimals as usize,
        ttc_column
            .as_mut()
            .map(|c| c as &mut kestrel::trackers::kitti::ExtraColumn<'_>),
    )?;
    let secs = stats.assoc.as_secs_f64();
    let rate = if secs > 0.0 {
        format!(" = {:.0} updates/s", stats.updates as f64 / secs)
    } else {
        String::new()
    };
    println!(
        "{}: {} sequence(s), {} tracker updates (frames x classes), {} tracks, {} rows -> {}; association {secs:.4} s{rate}",
        cfg.kind().name(),
        stats.sequences,
        stats.updates,
        stats.tracks,
        stats.rows,
        out_dir.display(),
    );
    Ok(())
}
