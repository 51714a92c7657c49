//! Greedy non-maximum suppression, per class.
//!
//! Candidates are visited in descending score (a stable sort, so equal scores keep their anchor order, as
//! `np.argsort(-s, kind="stable")` does); a candidate is dropped when its IoU with an already kept box of the
//! same class is **greater** than the threshold. IoU is continuous (`area = w * h`, no +1), as in the YOLO
//! repositories and torchvision.
//!
//! ```
//! use kestrel::detect::{nms::nms, Candidate};
//! let c = |x1: f32, score: f32| Candidate { bbox: [x1, 0.0, x1 + 10.0, 10.0], score, class: 0 };
//! // The second box overlaps the first with IoU 9/11 > 0.45 and is suppressed; the third does not overlap.
//! let cands = vec![c(0.0, 0.9), c(1.0, 0.8), c(50.0, 0.7)];
//! let mut keep = Vec::new();
//! nms(&cands, 0.45, &mut keep);
//! assert_eq!(keep, vec![0, 2]);
//! ```

use super::Candidate;

/// Continuous IoU of two `[x1, y1, x2, y2]` boxes, computed in f64.
#[inline]
pub fn iou_xyxy(a: &[f32; 4], b: &[f32; 4]) -> f64 {
    let (ax1, ay1, ax2, ay2) = (a[0] as f64, a[1] as f64, a[2] as f64, a[3] as f64);
    let (bx1, by1, bx2, by2) = (b[0] as f64, b[1] as f64, b[2] as f64, b[3] as f64);
    let iw = (ax2.min(bx2) - ax1.max(bx1)).max(0.0);
    let ih = (ay2.min(by2) - ay1.max(by1)).max(0.0);
    let inter = iw * ih;
    let union = (ax2 - ax1) * (ay2 - ay1) + (bx2 - bx1) * (by2 - by1) - inter;
    if union > 0.0 { inter / union } else { 0.0 }
}

/// Class-aware greedy NMS. Writes the indices of the kept candidates into `keep`, in descending score.
pub fn nms(candidates: &[Candidate], iou_threshold: f64, keep: &mut Vec<usize>) {
    nms_with(candidates, iou_threshold, true, keep)
}

/// Greedy NMS; `class_aware = false` lets boxes of any class suppress each other.
pub fn nms_with(
    candidates: &[Candidate],
    iou_threshold: f64,
    class_aware: bool,
    keep: &mut Vec<usize>,
) {
    keep.clear();
    let mut order: Vec<usize> = (0..candidates.len()).collect();
    // `sort_by` is stable: ties keep their original (anchor) order.
    order.sort_by(|&a, &b| candidates[b].score.total_cmp(&candidates[a].score));
    for i in order {
        let c = &candidates[i];
        let suppressed = keep.iter().any(|&k| {
            let kc = &candidates[k];
            (!class_aware || kc.class == c.class) && iou_xyxy(&kc.bbox, &c.bbox) > iou_threshold
        });
        if !suppressed {
            keep.push(i);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cand(b: [f32; 4], score: f32, class: u32) -> Candidate {
        Candidate {
            bbox: b,
            score,
            class,
        }
    }

    #[test]
    fn iou_by_hand() {
        // 10x10 boxes shifted by 5: inter 50, union 150.
        assert!(
            (iou_xyxy(&[0.0, 0.0, 10.0, 10.0], &[5.0, 0.0, 15.0, 10.0]) - 1.0 / 3.0).abs() < 1e-12
        );
        assert_eq!(
            iou_xyxy(&[0.0, 0.0, 10.0, 10.0], &[10.0, 0.0, 20.0, 10.0]),
            0.0
        );
    }

    #[test]
    fn suppression_is_per_class_and_strict() {
        let cands = vec![
            cand([0.0, 0.0, 10.0, 10.0], 0.5, 0),
            cand([0.0, 0.0, 10.0, 10.0], 0.9, 1), // same box, other class: both kept
            cand([0.5, 0.0, 10.5, 10.0], 0.8, 1), // IoU 9.5/10.5 with the 0.9 box: suppressed
            cand([5.0, 0.0, 15.0, 10.0], 0.7, 0), // IoU exactly 1/3 with the class-0 box
        ];
        let mut keep = Vec::new();
        nms(&cands, 0.45, &mut keep);
        assert_eq!(keep, vec![1, 3, 0]);
        // Threshold equal to the IoU: not suppressed (strict >).
        nms(
            &cands[..1]
                .iter()
                .chain(&cands[3..])
                .cloned()
                .collect::<Vec<_>>(),
            1.0 / 3.0,
            &mut keep,
        );
        assert_eq!(keep, vec![1, 0]);
        // Class-agnostic: the 0.9 box suppresses the identical class-0 box too.
        nms_with(&cands, 0.45, false, &mut keep);
        assert_eq!(keep, vec![1, 3]);
    }

    #[test]
    fn ties_keep_input_order() {
        let cands = vec![
            cand([0.0, 0.0, 10.0, 10.0], 0.6, 0),
            cand([0.0, 0.0, 10.0, 10.0], 0.6, 0),
        ];
        let mut keep = Vec::new();
        nms(&cands, 0.45, &mut keep);
        assert_eq!(keep, vec![0]);
    }
}
