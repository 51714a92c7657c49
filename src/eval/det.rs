//! Detection metrics as reported in the YOLOv4 + DeepSORT thesis (section 5.3): TP, FP, FN, precision,
//! recall, F1 and the mean IoU of the TPs at a score threshold; AP@0.5 with all-point interpolation; the
//! COCO-style AP@[.5:.95]; per class and their mean.
//!
//! Matching, per image and class, predictions in decreasing score (input order on equal scores):
//! - for TP/FP/FN, mean IoU and AP@0.5 (Pascal VOC / darknet rule): a prediction is compared with every
//!   ground-truth box; the one with the highest IoU (first on ties) is its match if IoU >= 0.5 and that box
//!   is not taken yet, otherwise the prediction is a FP;
//! - for AP@[.5:.95] (COCO rule), at each threshold 0.50, 0.55, ..., 0.95: the prediction takes the
//!   untaken box with the highest IoU >= the threshold.
//!
//! AP@0.5 is the area under the precision envelope (VOC 2010+ "all points"); COCO AP averages the envelope
//! at the 101 recall points 0, 0.01, ..., 1 and then over the 10 thresholds. IoU uses continuous pixels.
//! Classes without ground truth have no AP and are left out of the means (as in COCO).
//!
//! ```
//! use kestrel::BBox;
//! use kestrel::eval::det::{DetEvalOptions, GtObject, Prediction, evaluate_detections};
//! let gt = [GtObject { image: 1, class: 0, bbox: BBox::from_tlwh(0.0, 0.0, 10.0, 10.0) }];
//! let preds = [Prediction { image: 1, class: 0, bbox: BBox::from_tlwh(0.0, 0.0, 10.0, 10.0), score: 0.9 }];
//! let m = evaluate_detections(&gt, &preds, &DetEvalOptions::default());
//! assert_eq!((m.counts.tp, m.counts.fp, m.counts.fn_), (1, 0, 0));
//! assert_eq!(m.map50, 1.0);
//! ```

use crate::geometry::{BBox, PixelConvention};
use crate::io::mot::MotRow;
use serde::Serialize;
use std::collections::BTreeMap;

/// A ground-truth object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GtObject {
    /// Image (frame) the object is in.
    pub image: u64,
    /// Class index.
    pub class: i32,
    /// Its box.
    pub bbox: BBox,
}

/// A detector output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prediction {
    /// Image (frame).
    pub image: u64,
    /// Class index.
    pub class: i32,
    /// Its box.
    pub bbox: BBox,
    /// Confidence.
    pub score: f64,
}

/// The ground truth of MOTChallenge rows (`gt.txt`): rows flagged 0 (column 7) are left out, and with
/// `class` `Some(c)` so is every row of another class (column 8). With `per_class` objects keep their class,
/// otherwise all are class 0 (one class, every detection a candidate for every object).
pub fn mot_ground_truth(rows: &[MotRow], class: Option<i32>, per_class: bool) -> Vec<GtObject> {
    rows.iter()
        .filter(|r| r.conf as i64 != 0 && class.is_none_or(|c| r.class == c))
        .map(|r| GtObject {
            image: r.frame as u64,
            class: if per_class { r.class } else { 0 },
            bbox: r.bbox,
        })
        .collect()
}

/// The predictions of MOTChallenge detection rows (`frame,-1,box,score[,class]`); with `per_class` they
/// keep their class (column 8), otherwise all are class 0.
pub fn mot_predictions(rows: &[MotRow], per_class: bool) -> Vec<Prediction> {
    rows.iter()
        .map(|r| Prediction {
            image: r.frame as u64,
            class: if per_class { r.class } else { 0 },
            bbox: r.bbox,
            score: r.conf,
        })
        .collect()
}

/// Thresholds of the count metrics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetEvalOptions {
    /// Predictions with score >= this count for TP / FP / FN, precision, recall, F1, mean IoU (darknet's
    /// default 0.25). AP always uses every prediction.
    pub score_threshold: f64,
    /// IoU for a TP in the counts and AP@0.5.
    pub iou_threshold: f64,
}

impl Default for DetEvalOptions {
    fn default() -> Self {
        DetEvalOptions {
            score_threshold: 0.25,
            iou_threshold: 0.5,
        }
    }
}

/// The counts at the score threshold and what follows from them (one class, or the sums over classes).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DetCounts {
    /// True positives.
    pub tp: usize,
    /// False positives.
    pub fp: usize,
    /// False negatives (ground truth - TP).
    #[serde(rename = "fn")]
    pub fn_: usize,
    /// TP / (TP + FP) (0 when no predictions).
    pub precision: f64,
    /// TP / (TP + FN), the ground truth found (0 when no ground truth).
    pub recall: f64,
    /// 2 TP / (2 TP + FP + FN).
    pub f1: f64,
    /// Mean IoU of the TPs (0 when none).
    pub mean_iou: f64,
}

impl DetCounts {
    /// The ratios of the counts, with `iou_sum` the summed IoU of the TPs.
    fn from_sums(tp: usize, fp: usize, fn_: usize, iou_sum: f64) -> DetCounts {
        DetCounts {
            tp,
            fp,
            fn_,
            precision: ratio(tp as f64, (tp + fp) as f64),
            recall: ratio(tp as f64, (tp + fn_) as f64),
            f1: ratio(2.0 * tp as f64, (2 * tp + fp + fn_) as f64),
            mean_iou: ratio(iou_sum, tp as f64),
        }
    }
}

/// Metrics of one class.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClassDetMetrics {
    /// The class.
    pub class: i32,
    /// Ground-truth objects.
    pub gt: usize,
    /// The counts at the score threshold.
    #[serde(flatten)]
    pub counts: DetCounts,
    /// AP at IoU 0.5, all-point interpolation; `None` without ground truth.
    pub ap50: Option<f64>,
    /// COCO AP@[.5:.95]; `None` without ground truth.
    pub ap50_95: Option<f64>,
}

/// Metrics over all classes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DetMetrics {
    /// Per class, by class index.
    pub classes: Vec<ClassDetMetrics>,
    /// The counts summed over the classes, and their ratios.
    #[serde(flatten)]
    pub counts: DetCounts,
    /// Mean AP@0.5 over the classes with ground truth (0 if none).
    pub map50: f64,
    /// Mean COCO AP over the classes with ground truth (0 if none).
    pub map50_95: f64,
}

fn ratio(a: f64, b: f64) -> f64 {
    if b > 0.0 { a / b } else { 0.0 }
}

/// The two matching rules, prediction by prediction in the given order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Rule {
    /// Pascal VOC / darknet: the ground-truth box of highest IoU (first on ties) is the match if its IoU
    /// reaches the threshold and it is not taken yet.
    Voc,
    /// COCO: the untaken ground-truth box of highest IoU at or above the threshold.
    Coco,
}

/// Match outcome of each prediction (in the given order): `Some(iou)` for a TP.
fn match_greedy(gt: &[BBox], preds: &[(f64, BBox)], thr: f64, rule: Rule) -> Vec<Option<f64>> {
    let mut taken = vec![false; gt.len()];
    preds
        .iter()
        .map(|(_, p)| {
            let mut best: Option<(f64, usize)> = None;
            for (k, g) in gt.iter().enumerate() {
                if rule == Rule::Coco && taken[k] {
                    continue;
                }
                let iou = p.iou(g, PixelConvention::Continuous);
                let candidate = rule == Rule::Voc || iou >= thr;
                if candidate && best.is_none_or(|(b, _)| iou > b) {
                    best = Some((iou, k));
                }
            }
            match best {
                Some((iou, k)) if iou >= thr && !taken[k] => {
                    taken[k] = true;
                    Some(iou)
                }
                _ => None,
            }
        })
        .collect()
}

/// Precision/recall points from TP flags of predictions sorted by decreasing score.
fn pr_curve(tp_flags: &[bool], n_gt: usize) -> (Vec<f64>, Vec<f64>) {
    let (mut tp, mut fp) = (0usize, 0usize);
    let mut rec = Vec::with_capacity(tp_flags.len());
    let mut prec = Vec::with_capacity(tp_flags.len());
    for &t in tp_flags {
        if t {
            tp += 1;
        } else {
            fp += 1;
        }
        rec.push(tp as f64 / n_gt as f64);
        prec.push(tp as f64 / (tp + fp) as f64);
    }
    (rec, prec)
}

/// All-point interpolated AP (VOC 2010+).
pub fn ap_all_points(rec: &[f64], prec: &[f64]) -> f64 {
    let mut mrec = Vec::with_capacity(rec.len() + 2);
    mrec.push(0.0);
    mrec.extend_from_slice(rec);
    mrec.push(1.0);
    let mut mpre = Vec::with_capacity(prec.len() + 2);
    mpre.push(0.0);
    mpre.extend_from_slice(prec);
    mpre.push(0.0);
    for i in (0..mpre.len() - 1).rev() {
        mpre[i] = mpre[i].max(mpre[i + 1]);
    }
    (0..mrec.len() - 1)
        .filter(|&i| mrec[i + 1] != mrec[i])
        .map(|i| (mrec[i + 1] - mrec[i]) * mpre[i + 1])
        .sum()
}

/// COCO's 101-point interpolated AP.
pub fn ap_101_points(rec: &[f64], prec: &[f64]) -> f64 {
    let mut env = prec.to_vec();
    for i in (0..env.len().saturating_sub(1)).rev() {
        env[i] = env[i].max(env[i + 1]);
    }
    let mut sum = 0.0;
    for k in 0..=100 {
        let r = k as f64 / 100.0;
        // First point whose recall reaches r (COCO: searchsorted left).
        let idx = rec.partition_point(|&x| x < r);
        if idx < env.len() {
            sum += env[idx];
        }
    }
    sum / 101.0
}

/// Evaluates predictions against ground truth, per class and overall.
pub fn evaluate_detections(
    gt: &[GtObject],
    preds: &[Prediction],
    opts: &DetEvalOptions,
) -> DetMetrics {
    // (class) -> (image) -> boxes / scored boxes, predictions sorted by decreasing score (stable).
    type PerImage<T> = BTreeMap<u64, Vec<T>>;
    type PerClass = BTreeMap<i32, (PerImage<BBox>, PerImage<(f64, BBox)>)>;
    let mut classes: PerClass = BTreeMap::new();
    for g in gt {
        classes
            .entry(g.class)
            .or_default()
            .0
            .entry(g.image)
            .or_default()
            .push(g.bbox);
    }
    let mut order: Vec<usize> = (0..preds.len()).collect();
    order.sort_by(|&a, &b| preds[b].score.total_cmp(&preds[a].score));
    for &k in &order {
        let p = &preds[k];
        classes
            .entry(p.class)
            .or_default()
            .1
            .entry(p.image)
            .or_default()
            .push((p.score, p.bbox));
    }
    let mut out = Vec::new();
    let (mut all_tp, mut all_fp, mut all_fn, mut iou_sum) = (0usize, 0usize, 0usize, 0.0f64);
    for (&class, (gts, pds)) in &classes {
        let n_gt: usize = gts.values().map(Vec::len).sum();
        let empty = Vec::new();
        // Counts at the score threshold.
        let (mut tp, mut fp, mut tp_iou) = (0usize, 0usize, 0.0f64);
        // (score, is_tp) of every prediction for AP@0.5, and per COCO threshold.
        let mut scored: Vec<(f64, bool)> = Vec::new();
        let mut scored_coco: Vec<Vec<(f64, bool)>> = vec![Vec::new(); 10];
        for (image, list) in pds {
            let g = gts.get(image).unwrap_or(&empty);
            let kept: Vec<(f64, BBox)> = list
                .iter()
                .copied()
                .filter(|(s, _)| *s >= opts.score_threshold)
                .collect();
            for m in match_greedy(g, &kept, opts.iou_threshold, Rule::Voc) {
                match m {
                    Some(iou) => {
                        tp += 1;
                        tp_iou += iou;
                    }
                    None => fp += 1,
                }
            }
            for ((s, _), m) in list
                .iter()
                .zip(match_greedy(g, list, opts.iou_threshold, Rule::Voc))
            {
                scored.push((*s, m.is_some()));
            }
            for (t, sc) in scored_coco.iter_mut().enumerate() {
                let thr = 0.5 + 0.05 * t as f64;
                for ((s, _), m) in list.iter().zip(match_greedy(g, list, thr, Rule::Coco)) {
                    sc.push((*s, m.is_some()));
                }
            }
        }
        let fn_ = n_gt - tp;
        let ap = |mut v: Vec<(f64, bool)>, f: fn(&[f64], &[f64]) -> f64| {
            // Across images, by decreasing score (stable: image order, then score order within images).
            v.sort_by(|a, b| b.0.total_cmp(&a.0));
            let flags: Vec<bool> = v.iter().map(|x| x.1).collect();
            let (rec, prec) = pr_curve(&flags, n_gt);
            f(&rec, &prec)
        };
        let (ap50, ap50_95) = if n_gt > 0 {
            let coco: f64 = scored_coco
                .into_iter()
                .map(|v| ap(v, ap_101_points))
                .sum::<f64>()
                / 10.0;
            (Some(ap(scored, ap_all_points)), Some(coco))
        } else {
            (None, None)
        };
        all_tp += tp;
        all_fp += fp;
        all_fn += fn_;
        iou_sum += tp_iou;
        out.push(ClassDetMetrics {
            class,
            gt: n_gt,
            counts: DetCounts::from_sums(tp, fp, fn_, tp_iou),
            ap50,
            ap50_95,
        });
    }
    let aps: Vec<f64> = out.iter().filter_map(|c| c.ap50).collect();
    let cocos: Vec<f64> = out.iter().filter_map(|c| c.ap50_95).collect();
    let mean_of = |v: &[f64]| {
        if v.is_empty() {
            0.0
        } else {
            v.iter().sum::<f64>() / v.len() as f64
        }
    };
    DetMetrics {
        counts: DetCounts::from_sums(all_tp, all_fp, all_fn, iou_sum),
        map50: mean_of(&aps),
        map50_95: mean_of(&cocos),
        classes: out,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn b(x: f64) -> BBox {
        BBox::from_tlwh(x, 0.0, 10.0, 10.0)
    }

    #[test]
    fn hand_computed_single_class() {
        // Image 1: gt at 0 and 100. Image 2: gt at 0.
        let gt = [
            GtObject {
                image: 1,
                class: 0,
                bbox: b(0.0),
            },
            GtObject {
                image: 1,
                class: 0,
                bbox: b(100.0),
            },
            GtObject {
                image: 2,
                class: 0,
                bbox: b(0.0),
            },
        ];
        // Scores: 0.9 TP (IoU 1) img1; 0.8 FP (duplicate of the same gt) img1; 0.7 TP (IoU 2/3... x=2: 80/120)
        // img2; 0.1 TP img1 at 100 (IoU 1) but below the count threshold.
        let preds = [
            Prediction {
                image: 1,
                class: 0,
                bbox: b(0.0),
                score: 0.9,
            },
            Prediction {
                image: 1,
                class: 0,
                bbox: b(1.0),
                score: 0.8,
            },
            Prediction {
                image: 2,
                class: 0,
                bbox: b(2.0),
                score: 0.7,
            },
            Prediction {
                image: 1,
                class: 0,
                bbox: b(100.0),
                score: 0.1,
            },
        ];
        let m = evaluate_detections(&gt, &preds, &DetEvalOptions::default());
        assert_eq!((m.counts.tp, m.counts.fp, m.counts.fn_), (2, 1, 1));
        assert_eq!(m.counts.precision, 2.0 / 3.0);
        assert_eq!(m.counts.recall, 2.0 / 3.0);
        assert_eq!(m.counts.f1, 4.0 / 6.0);
        assert!((m.counts.mean_iou - (1.0 + 80.0 / 120.0) / 2.0).abs() < 1e-15);
        // PR over all 4 (by score): TP, FP, TP, TP -> rec 1/3, 1/3, 2/3, 1; prec 1, 1/2, 2/3, 3/4.
        // Envelope: 1, 3/4, 3/4, 3/4 -> AP = 1/3 * 1 + 1/3 * 3/4 + 1/3 * 3/4 = 5/6.
        assert!((m.map50 - 5.0 / 6.0).abs() < 1e-15, "{}", m.map50);
        // COCO at 0.5..0.65: same matches (IoU 2/3 >= t): 101-point AP = (34 * 1 + 67 * 0.75) / 101.
        // At 0.7..0.95 the x=2 box is a FP: TP, FP, FP, TP -> rec 1/3,1/3,1/3,2/3, prec 1,1/2,1/3,1/2:
        // envelope 1,1/2,1/2,1/2 -> r in [0,1/3]: 1 (34 points), (1/3,2/3]: 1/2 (33 points), above: 0.
        let a1 = (34.0 + 67.0 * 0.75) / 101.0;
        let a2 = (34.0 + 33.0 * 0.5) / 101.0;
        let expected = (4.0 * a1 + 6.0 * a2) / 10.0;
        assert!(
            (m.map50_95 - expected).abs() < 1e-12,
            "{} vs {expected}",
            m.map50_95
        );
    }

    #[test]
    fn ap_all_points_textbook() {
        // Two gt, predictions TP, TP -> AP 1; FP, TP -> 0.5 * 0.5.
        assert_eq!(ap_all_points(&[0.5, 1.0], &[1.0, 1.0]), 1.0);
        assert_eq!(ap_all_points(&[0.0, 0.5], &[0.0, 0.5]), 0.25);
    }
}
