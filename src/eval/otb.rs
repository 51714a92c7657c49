//! Single-object (OTB-style) metrics, as the look-back papers report them.
//!
//! Per frame, with `g` the ground-truth box and `p` the tracker's box (if any):
//! - IoU (continuous pixels, no +1); a frame without a box has IoU 0;
//! - centre error `|c(p) - c(g)|` in pixels; NCD (normalised centroid drift)
//!   `sqrt(((cx_p - cx_g) / w_g)^2 + ((cy_p - cy_g) / h_g)^2)`; both infinite without a box.
//!
//! Over the sequence (fractions, not percent):
//! - `iou_tp`: frames with IoU > 0.5; `mean_iou`: mean IoU;
//! - `ncd_tp`: frames with NCD < the given threshold;
//! - `success_auc`: mean over the 21 thresholds 0, 0.05, ..., 1 of the fraction of frames with IoU > threshold
//!   (the area under OTB's success plot);
//! - `precision_20`: frames with centre error <= 20 px (OTB's precision plot at 20 px).
//!
//! Frames whose ground truth is not a box (width or height <= 0, or not finite: OTB marks an absent target
//! that way) are left out of every metric; `frames` counts the frames that were evaluated.
//!
//! A multi-object result on single-target ground truth is reduced per frame with [`best_iou_box`]: the
//! candidate with the highest IoU with the ground truth (the first one on ties); when no candidate overlaps,
//! the one whose centre is nearest.
//!
//! ```
//! use kestrel::BBox;
//! use kestrel::eval::otb::{evaluate_otb, ncd};
//! let gt = [BBox::from_tlwh(0.0, 0.0, 10.0, 10.0), BBox::from_tlwh(0.0, 0.0, 10.0, 10.0)];
//! let pred = [Some(BBox::from_tlwh(0.0, 0.0, 10.0, 10.0)), None];
//! let m = evaluate_otb(&gt, &pred, 0.5);
//! assert_eq!((m.frames, m.iou_tp, m.mean_iou, m.precision_20), (2, 0.5, 0.5, 0.5));
//! assert_eq!(ncd(&BBox::from_tlwh(5.0, 0.0, 10.0, 10.0), &gt[0]), 0.5);
//! ```

use crate::error::Result;
use crate::geometry::{BBox, PixelConvention};
use serde::Serialize;
use std::path::Path;

/// OTB-style results of one sequence (fractions).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct OtbMetrics {
    /// Frames evaluated (ground truth present).
    pub frames: usize,
    /// Fraction of frames with IoU > 0.5.
    pub iou_tp: f64,
    /// Fraction of frames with NCD below the threshold.
    pub ncd_tp: f64,
    /// Mean IoU (0 for frames without a box).
    pub mean_iou: f64,
    /// Area under the success plot (IoU thresholds 0..1 step 0.05).
    pub success_auc: f64,
    /// Fraction of frames with centre error <= 20 px.
    pub precision_20: f64,
}

/// Number of success-plot thresholds (0, 0.05, ..., 1).
pub const SUCCESS_THRESHOLDS: usize = 21;

fn centre(b: &BBox) -> (f64, f64) {
    ((b.x1 + b.x2) / 2.0, (b.y1 + b.y2) / 2.0)
}

fn valid_gt(b: &BBox) -> bool {
    b.xyxy().iter().all(|v| v.is_finite()) && b.width() > 0.0 && b.height() > 0.0
}

/// Normalised centroid drift of `pred` against `gt`: the centre offset with each axis divided by the
/// ground truth's width / height.
pub fn ncd(pred: &BBox, gt: &BBox) -> f64 {
    let (px, py) = centre(pred);
    let (gx, gy) = centre(gt);
    (((px - gx) / gt.width()).powi(2) + ((py - gy) / gt.height()).powi(2)).sqrt()
}

/// The candidate with the highest IoU with `gt` (first on ties); if none overlaps, the nearest centre;
/// `None` when there are no candidates.
pub fn best_iou_box(gt: &BBox, candidates: &[BBox]) -> Option<BBox> {
    let mut best: Option<(f64, usize)> = None;
    for (i, c) in candidates.iter().enumerate() {
        let iou = gt.iou(c, PixelConvention::Continuous);
        if iou > 0.0 && best.is_none_or(|(b, _)| iou > b) {
            best = Some((iou, i));
        }
    }
    if let Some((_, i)) = best {
        return Some(candidates[i]);
    }
    let (gx, gy) = centre(gt);
    candidates
        .iter()
        .map(|c| {
            let (cx, cy) = centre(c);
            ((cx - gx).hypot(cy - gy), c)
        })
        .fold(None::<(f64, &BBox)>, |acc, (d, c)| match acc {
            Some((bd, _)) if bd <= d => acc,
            _ => Some((d, c)),
        })
        .map(|(_, c)| *c)
}

/// A tracker's result read for scoring against `frames` ground-truth frames (see [`read_otb_result`]).
#[derive(Debug, Clone, PartialEq)]
pub struct OtbResult {
    /// The box of each ground-truth frame (`None`: no box).
    pub boxes: Vec<Option<BBox>>,
    /// What was not used as it stands (rows past the last frame, too few rows), to tell the user.
    pub note: Option<String>,
}

/// Reads a single-target result for `gt`: OTB lines (`x,y,w,h` per frame) when the file parses as such,
/// otherwise MOTChallenge rows, reduced per frame with [`best_iou_box`] (frames without rows have no box).
/// Rows past the ground truth's frames are not scored and frames without a row count as misses; either is
/// said in [`OtbResult::note`]. A file that is neither is an error naming both readers' complaints.
pub fn read_otb_result(path: &Path, gt: &[BBox]) -> Result<OtbResult> {
    let frames = gt.len();
    let otb_err = match crate::io::otb::read_otb(path) {
        Ok(boxes) => {
            let note = (boxes.len() != frames).then(|| {
                format!(
                    "{} has {} rows for the {frames} frames of the ground truth: {}",
                    path.display(),
                    boxes.len(),
                    if boxes.len() > frames {
                        "the rows past the last frame are not scored"
                    } else {
                        "the frames without a row are scored as misses"
                    }
                )
            });
            let mut boxes: Vec<Option<BBox>> = boxes.into_iter().map(Some).collect();
            boxes.truncate(frames);
            return Ok(OtbResult { boxes, note });
        }
        Err(e) => e,
    };
    let rows = crate::io::mot::read_rows(path).map_err(|e| {
        crate::Error::invalid(
            crate::error::Location::file(path),
            format!("neither OTB boxes ({otb_err}) nor MOTChallenge rows ({e})"),
        )
    })?;
    let mut per_frame: Vec<Vec<BBox>> = vec![Vec::new(); frames];
    let mut past = 0usize;
    for r in &rows {
        match (r.frame as usize)
            .checked_sub(1)
            .and_then(|k| per_frame.get_mut(k))
        {
            Some(f) => f.push(r.bbox),
            None => past += 1,
        }
    }
    let note = (past > 0).then(|| {
        format!(
            "{}: {past} row(s) lie past the {frames} frames of the ground truth and are not scored",
            path.display()
        )
    });
    let boxes = per_frame
        .iter()
        .zip(gt)
        .map(|(c, g)| best_iou_box(g, c))
        .collect();
    Ok(OtbResult { boxes, note })
}

/// Per-frame values behind [`OtbMetrics`], for plots.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OtbFrame {
    /// IoU (0 without a box).
    pub iou: f64,
    /// Centre error in pixels (infinite without a box).
    pub centre_error: f64,
    /// NCD (infinite without a box).
    pub ncd: f64,
}

/// Per-frame IoU, centre error and NCD; `None` for frames whose ground truth is not a box. `pred` may be
/// shorter than `gt` (missing frames have no box).
pub fn otb_frames(gt: &[BBox], pred: &[Option<BBox>]) -> Vec<Option<OtbFrame>> {
    gt.iter()
        .enumerate()
        .map(|(k, g)| {
            if !valid_gt(g) {
                return None;
            }
            Some(match pred.get(k).copied().flatten() {
                Some(p) => {
                    let (px, py) = centre(&p);
                    let (gx, gy) = centre(g);
                    OtbFrame {
                        iou: g.iou(&p, PixelConvention::Continuous),
                        centre_error: (px - gx).hypot(py - gy),
                        ncd: ncd(&p, g),
                    }
                }
                None => OtbFrame {
                    iou: 0.0,
                    centre_error: f64::INFINITY,
                    ncd: f64::INFINITY,
                },
            })
        })
        .collect()
}

/// OTB-style metrics of a single-target result (`pred[k]` is the box for frame `k`, `None` when the
/// tracker output nothing).
pub fn evaluate_otb(gt: &[BBox], pred: &[Option<BBox>], ncd_threshold: f64) -> OtbMetrics {
    let frames: Vec<OtbFrame> = otb_frames(gt, pred).into_iter().flatten().collect();
    let n = frames.len();
    if n == 0 {
        return OtbMetrics {
            frames: 0,
            iou_tp: 0.0,
            ncd_tp: 0.0,
            mean_iou: 0.0,
            success_auc: 0.0,
            precision_20: 0.0,
        };
    }
    let frac = |count: usize| count as f64 / n as f64;
    let iou_tp = frac(frames.iter().filter(|f| f.iou > 0.5).count());
    let ncd_tp = frac(frames.iter().filter(|f| f.ncd < ncd_threshold).count());
    let mean_iou = frames.iter().map(|f| f.iou).sum::<f64>() / n as f64;
    let precision_20 = frac(frames.iter().filter(|f| f.centre_error <= 20.0).count());
    let success_auc = (0..SUCCESS_THRESHOLDS)
        .map(|k| {
            let t = k as f64 * 0.05;
            frac(frames.iter().filter(|f| f.iou > t).count())
        })
        .sum::<f64>()
        / SUCCESS_THRESHOLDS as f64;
    OtbMetrics {
        frames: n,
        iou_tp,
        ncd_tp,
        mean_iou,
        success_auc,
        precision_20,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_sequence() {
        let g = BBox::from_tlwh(100.0, 100.0, 40.0, 20.0);
        let gt = [g, g, g, g, BBox::from_tlwh(0.0, 0.0, 0.0, 0.0)];
        let pred = [
            Some(g),                                         // IoU 1, NCD 0, err 0
            Some(BBox::from_tlwh(110.0, 100.0, 40.0, 20.0)), // IoU 30/50 = 0.6, NCD 0.25, err 10
            Some(BBox::from_tlwh(130.0, 105.0, 40.0, 20.0)), // IoU 150/1450, NCD sqrt(0.75^2+0.25^2), err sqrt(925)
            None,                                            // IoU 0
            Some(g),                                         // gt absent: not evaluated
        ];
        let m = evaluate_otb(&gt, &pred, 0.5);
        assert_eq!(m.frames, 4);
        assert_eq!(m.iou_tp, 0.5);
        assert_eq!(m.ncd_tp, 0.5);
        let iou3 = 150.0 / 1450.0;
        assert!((m.mean_iou - (1.0 + 0.6 + iou3) / 4.0).abs() < 1e-15);
        assert_eq!(m.precision_20, 0.5);
        // Success: t=0 -> 3/4; 0.05 -> 3/4 (iou3 = 0.103 > 0.05); 0.1 -> 3/4; 0.15..0.55 -> 2/4 (9 thresholds);
        // 0.6 -> 1/4 (0.6 is not > 0.6... but 0.6 as 12 * 0.05 = 0.6000000000000001); 0.65..0.95 -> 1/4; 1.0 -> 0.
        let expected = (3.0 * 0.75 + 9.0 * 0.5 + 8.0 * 0.25) / 21.0;
        assert!(
            (m.success_auc - expected).abs() < 1e-15,
            "{} vs {expected}",
            m.success_auc
        );
        assert!(
            (ncd(&BBox::from_tlwh(130.0, 105.0, 40.0, 20.0), &g) - (0.5625f64 + 0.0625).sqrt())
                .abs()
                < 1e-15
        );
    }

    #[test]
    fn best_box() {
        let g = BBox::from_tlwh(0.0, 0.0, 10.0, 10.0);
        let a = BBox::from_tlwh(5.0, 0.0, 10.0, 10.0);
        let b = BBox::from_tlwh(1.0, 0.0, 10.0, 10.0);
        let far = BBox::from_tlwh(100.0, 0.0, 10.0, 10.0);
        let near = BBox::from_tlwh(30.0, 0.0, 10.0, 10.0);
        assert_eq!(best_iou_box(&g, &[a, b, far]), Some(b));
        assert_eq!(best_iou_box(&g, &[far, near]), Some(near));
        assert_eq!(best_iou_box(&g, &[]), None);
    }
}
