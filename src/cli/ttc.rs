//! `kestrel ttc`: time to collision per object from the scale change of its boxes (`kestrel::ttc`), on
//! KITTI ground-truth boxes or on tracker results, scored against the labels' depth.

use anyhow::Context;
use kestrel::io::kitti::{read_kitti, read_kitti_seqmap};
use kestrel::ttc::{
    Scale, TtcParams, TtcSample, TtcScores, samples_from_labels, samples_from_results, score,
};
use serde_json::json;
use std::path::PathBuf;

/// Flags of `kestrel ttc`.
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
    kestrel ttc --labels KITTI/tracking/training/label_02 --seqmap evaluate_tracking.seqmap.val \\\n      \
    --csv ttc.csv --json ttc.json\n  \
    kestrel ttc --labels KITTI/tracking/training/label_02 --seqmap evaluate_tracking.seqmap.val \\\n      \
    --results centertrack_kitti/ --csv ttc.csv --json ttc.json")]
pub struct Args {
    /// KITTI label folder (label_02/ with <SEQ>.txt): the ground-truth depth, and the boxes to estimate
    /// from when --results is not given.
    #[arg(long, value_name = "DIR")]
    labels: PathBuf,

    /// KITTI seqmap: the sequences to use.
    #[arg(long, value_name = "FILE")]
    seqmap: PathBuf,

    /// Tracker results (KITTI files, <SEQ>.txt) to estimate from instead of the labels' boxes; each track
    /// is matched to the labelled objects as CLEAR MOT matches them.
    #[arg(long, value_name = "DIR")]
    results: Option<PathBuf>,

    /// Frame pairs the log-scale line is fitted over (1 = the raw frame-to-frame ratio).
    #[arg(long, value_name = "N", default_value_t = 5, value_parser = crate::cli::at_least_one)]
    window: usize,

    /// The largest window of the sweep in the JSON summary (windows 1..=N are scored).
    #[arg(long, value_name = "N", default_value_t = 12, value_parser = crate::cli::at_least_one)]
    sweep: usize,

    /// Box scale: height, or sqrt-area.
    #[arg(long, value_enum, default_value_t = ScaleArg::Height)]
    scale: ScaleArg,

    /// Frames per second (KITTI: 10).
    #[arg(long, value_name = "FPS", default_value_t = 10.0, value_parser = positive)]
    fps: f64,

    /// CSV of every estimate: seq,frame,track_id,type,ttc_s,ratio.
    #[arg(long, value_name = "FILE")]
    csv: PathBuf,

    /// JSON summary: MiD (all objects, approaching), median relative TTC error, the window sweep.
    #[arg(long, value_name = "FILE")]
    json: PathBuf,
}

/// `--scale` (and `kestrel track --ttc-scale`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum ScaleArg {
    Height,
    #[value(alias = "area")]
    SqrtArea,
}

impl ScaleArg {
    /// The library's scale measure.
    pub(crate) fn scale(self) -> Scale {
        match self {
            ScaleArg::Height => Scale::Height,
            ScaleArg::SqrtArea => Scale::SqrtArea,
        }
    }
}

fn positive(s: &str) -> Result<f64, String> {
    match super::finite(s)? {
        v if v > 0.0 => Ok(v),
        _ => Err(format!("expected a number > 0, found {s:?}")),
    }
}

fn scores_json(s: &TtcScores) -> serde_json::Value {
    json!({
        "mid_all": s.mid_all,
        "count_all": s.n_all,
        "mid_approaching": s.mid_approaching,
        "count_approaching": s.n_approaching,
        "median_rel_ttc_error": s.median_rel_ttc_error,
        "count_ttc_0_10s": s.n_ttc,
    })
}

/// Runs `kestrel ttc`.
pub fn run(a: Args) -> anyhow::Result<()> {
    super::check_outputs(&[Some(&a.csv), Some(&a.json)])?;
    let entries = read_kitti_seqmap(&a.seqmap)?;
    let scale = a.scale.scale();
    let params = |window: usize| TtcParams {
        scale,
        window,
        fps: a.fps,
    };
    let mut inputs = Vec::with_capacity(entries.len());
    for e in &entries {
        let labels = read_kitti(&a.labels.join(format!("{}.txt", e.name)))?;
        let results = match &a.results {
            Some(dir) => Some(read_kitti(&dir.join(format!("{}.txt", e.name)))?),
            None => None,
        };
        inputs.push((e.name.clone(), labels, results));
    }
    let samples_at = |window: usize| -> Vec<TtcSample> {
        let p = params(window);
        inputs
            .iter()
            .flat_map(|(name, labels, results)| match results {
                Some(r) => samples_from_results(name, labels, r, &p),
                None => samples_from_labels(name, labels, &p),
            })
            .collect()
    };
    let samples = samples_at(a.window);
    let main = score(&samples);
    let mut sweep = Vec::new();
    let (mut best_all, mut best_app) = ((0, f64::INFINITY), (0, f64::INFINITY));
    for w in 1..=a.sweep.max(a.window) {
        let s = if w == a.window {
            main
        } else {
            score(&samples_at(w))
        };
        if s.mid_all < best_all.1 {
            best_all = (w, s.mid_all);
        }
        if s.mid_approaching < best_app.1 {
            best_app = (w, s.mid_approaching);
        }
        let mut j = scores_json(&s);
        j["window"] = json!(w);
        sweep.push(j);
    }

    kestrel::io::atomic::write_atomic(&a.csv, |w| {
        (|| -> std::io::Result<()> {
            writeln!(w, "seq,frame,track_id,type,ttc_s,ratio")?;
            for s in &samples {
                writeln!(
                    w,
                    "{},{},{},{},{:.4},{:.6}",
                    s.seq, s.frame, s.track_id, s.class, s.estimate.ttc, s.estimate.ratio
                )?;
            }
            Ok(())
        })()
        .map_err(|e| kestrel::Error::io(&a.csv, e))
    })?;
    let mut summary = scores_json(&main);
    summary["source"] = json!(if a.results.is_some() {
        "results"
    } else {
        "labels"
    });
    summary["window"] = json!(a.window);
    summary["scale"] = json!(match scale {
        Scale::Height => "height",
        Scale::SqrtArea => "sqrt_area",
    });
    summary["fps"] = json!(a.fps);
    summary["sequences"] = json!(entries.iter().map(|e| &e.name).collect::<Vec<_>>());
    summary["best_window"] = json!({
        "all": {"window": best_all.0, "mid": best_all.1},
        "approaching": {"window": best_app.0, "mid": best_app.1},
    });
    summary["sweep"] = json!(sweep);
    summary["thesis_table_7_1"] = json!({
        "Stereo PRSM": 124.0, "OSF": 115.0, "BiTTC": 120.0, "BiTTC (approaching)": 124.0,
        "CenterTrack depth-ratio head": 115.9, "CenterTrack depth-ratio head (approaching)": 107.5,
    });
    super::write_json(&a.json, &summary).context("writing --json")?;
    println!(
        "ttc ({}, window {}): {} estimates; MiD {:.1} over {} with ground truth, {:.1} over {} approaching; \
         median relative TTC error {:.3} over {} with 0 < TTC_gt < 10 s; best window {} (MiD {:.1}), {} \
         approaching ({:.1})",
        if a.results.is_some() {
            "results"
        } else {
            "labels"
        },
        a.window,
        samples.len(),
        main.mid_all,
        main.n_all,
        main.mid_approaching,
        main.n_approaching,
        main.median_rel_ttc_error,
        main.n_ttc,
        best_all.0,
        best_all.1,
        best_app.0,
        best_app.1,
    );
    Ok(())
}
