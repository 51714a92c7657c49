//! CLEAR MOT (Bernardin & Stiefelhagen 2008) exactly as TrackEval 1.3.0 computes it.
//!
//! Per frame, gt and tracker boxes with IoU >= 0.5 are matched with the Hungarian algorithm on
//! `1000 * [tracker id continues the gt's match of the previous frame] + IoU`, so that continuing a track
//! wins over a better overlap. An identity switch is a match whose tracker id differs from the gt's last
//! match at *any* earlier time. MT / PT / ML: tracked in > 80 %, >= 20 %, < 20 % of the gt's frames.
//! Frag: times a gt track is picked up again after having been tracked (frames without tracker boxes do not
//! interrupt the "previous frame" state, as in TrackEval).

// Index loops mirror the numpy code they reproduce, which keeps its order of operations visible.
#![allow(clippy::needless_range_loop)]

use super::lsap::Lsap;
use super::{EPS, EvalSeq};
use serde_json::{Map, Value, json};

/// CLEAR results, TrackEval's fields.
#[derive(Debug, Clone, PartialEq)]
pub struct Clear {
    /// 1 - (FN + FP + IDSW) / GT.
    pub mota: f64,
    /// Mean IoU of the matches.
    pub motp: f64,
    /// 1 - (FN + FP) / GT.
    pub moda: f64,
    /// Recall TP / (TP + FN).
    pub clr_re: f64,
    /// Precision TP / (TP + FP).
    pub clr_pr: f64,
    /// Mostly-tracked ratio.
    pub mtr: f64,
    /// Partially-tracked ratio.
    pub ptr: f64,
    /// Mostly-lost ratio.
    pub mlr: f64,
    /// (sum of match IoUs - FP - IDSW) / GT.
    pub smota: f64,
    /// TP / (TP + (FN + FP) / 2).
    pub clr_f1: f64,
    /// FP per frame.
    pub fp_per_frame: f64,
    /// MOTA with log10(IDSW).
    pub motal: f64,
    /// Sum of the match IoUs.
    pub motp_sum: f64,
    /// True positives.
    pub clr_tp: i64,
    /// False negatives.
    pub clr_fn: i64,
    /// False positives.
    pub clr_fp: i64,
    /// Identity switches.
    pub idsw: i64,
    /// Mostly tracked gt ids.
    pub mt: i64,
    /// Partially tracked gt ids.
    pub pt: i64,
    /// Mostly lost gt ids.
    pub ml: i64,
    /// Fragmentations (TrackEval keeps this one as a float).
    pub frag: f64,
    /// Frames evaluated (0 when TrackEval's quick return for an empty side applies).
    pub clr_frames: i64,
}

impl Clear {
    fn zero() -> Clear {
        Clear {
            mota: 0.0,
            motp: 0.0,
            moda: 0.0,
            clr_re: 0.0,
            clr_pr: 0.0,
            mtr: 0.0,
            ptr: 0.0,
            mlr: 0.0,
            smota: 0.0,
            clr_f1: 0.0,
            fp_per_frame: 0.0,
            motal: 0.0,
            motp_sum: 0.0,
            clr_tp: 0,
            clr_fn: 0,
            clr_fp: 0,
            idsw: 0,
            mt: 0,
            pt: 0,
            ml: 0,
            frag: 0.0,
            clr_frames: 0,
        }
    }

    /// TrackEval's `_compute_final_fields`.
    fn finish(&mut self) {
        let num_gt_ids = (self.mt + self.ml + self.pt) as f64;
        let (tp, fn_, fp, idsw) = (
            self.clr_tp as f64,
            self.clr_fn as f64,
            self.clr_fp as f64,
            self.idsw as f64,
        );
        self.mtr = self.mt as f64 / num_gt_ids.max(1.0);
        self.mlr = self.ml as f64 / num_gt_ids.max(1.0);
        self.ptr = self.pt as f64 / num_gt_ids.max(1.0);
        self.clr_re = tp / (tp + fn_).max(1.0);
        self.clr_pr = tp / (tp + fp).max(1.0);
        self.moda = (tp - fp) / (tp + fn_).max(1.0);
        self.mota = (tp - fp - idsw) / (tp + fn_).max(1.0);
        self.motp = self.motp_sum / tp.max(1.0);
        self.smota = (self.motp_sum - fp - idsw) / (tp + fn_).max(1.0);
        self.clr_f1 = tp / (tp + 0.5 * fn_ + 0.5 * fp).max(1.0);
        self.fp_per_frame = fp / (self.clr_frames as f64).max(1.0);
        let safe_log_idsw = if self.idsw > 0 { idsw.log10() } else { idsw };
        self.motal = (tp - fp - safe_log_idsw) / (tp + fn_).max(1.0);
    }

    /// TrackEval's `combine_sequences`: sums, then the ratios again.
    pub fn combine<'a>(seqs: impl Iterator<Item = &'a Clear>) -> Clear {
        let mut r = Clear::zero();
        for s in seqs {
            r.clr_tp += s.clr_tp;
            r.clr_fn += s.clr_fn;
            r.clr_fp += s.clr_fp;
            r.idsw += s.idsw;
            r.mt += s.mt;
            r.pt += s.pt;
            r.ml += s.ml;
            r.frag += s.frag;
            r.clr_frames += s.clr_frames;
            r.motp_sum += s.motp_sum;
        }
        r.finish();
        r
    }

    /// TrackEval's fields as JSON.
    pub fn to_json(&self) -> Value {
        let mut m = Map::new();
        for (k, v) in [
            ("MOTA", self.mota),
            ("MOTP", self.motp),
            ("MODA", self.moda),
            ("CLR_Re", self.clr_re),
            ("CLR_Pr", self.clr_pr),
            ("MTR", self.mtr),
            ("PTR", self.ptr),
            ("MLR", self.mlr),
            ("sMOTA", self.smota),
            ("CLR_F1", self.clr_f1),
            ("FP_per_frame", self.fp_per_frame),
            ("MOTAL", self.motal),
            ("MOTP_sum", self.motp_sum),
        ] {
            m.insert(k.into(), json!(v));
        }
        for (k, v) in [
            ("CLR_TP", self.clr_tp),
            ("CLR_FN", self.clr_fn),
            ("CLR_FP", self.clr_fp),
            ("IDSW", self.idsw),
            ("MT", self.mt),
            ("PT", self.pt),
            ("ML", self.ml),
        ] {
            m.insert(k.into(), json!(v));
        }
        m.insert("Frag".into(), json!(self.frag));
        m.insert("CLR_Frames".into(), json!(self.clr_frames));
        Value::Object(m)
    }
}

const NO_ID: u32 = u32::MAX;

/// CLEAR of one preprocessed sequence (TrackEval's `CLEAR.eval_sequence`, threshold 0.5).
pub fn eval_sequence(data: &EvalSeq) -> Clear {
    eval_sequence_at(data, 0.5)
}

/// CLEAR with another match threshold.
pub fn eval_sequence_at(data: &EvalSeq, threshold: f64) -> Clear {
    let mut res = Clear::zero();
    if data.num_tracker_dets == 0 {
        res.clr_fn = data.num_gt_dets as i64;
        res.ml = data.num_gt_ids as i64;
        res.mlr = 1.0;
        return res;
    }
    if data.num_gt_dets == 0 {
        res.clr_fp = data.num_tracker_dets as i64;
        res.mlr = 1.0;
        return res;
    }
    let ng = data.num_gt_ids;
    let mut gt_count = vec![0u32; ng];
    let mut gt_matched = vec![0u32; ng];
    let mut gt_frag = vec![0u32; ng];
    // Last match at any earlier time (for IDSW) and in the previous evaluated frame (for continuity).
    let mut prev_id = vec![NO_ID; ng];
    let mut prev_step = vec![NO_ID; ng];
    let mut prev_step_set: Vec<u32> = Vec::new();
    let mut lsap = Lsap::new();
    let mut cost = Vec::new();
    let mut matched: Vec<(u32, u32, f64)> = Vec::new();
    for f in data.frames() {
        let (n, m) = (f.gt_ids.len(), f.tracker_ids.len());
        if n == 0 {
            res.clr_fp += m as i64;
            continue;
        }
        if m == 0 {
            res.clr_fn += n as i64;
            for &g in f.gt_ids {
                gt_count[g as usize] += 1;
            }
            continue;
        }
        let sim = f.similarity;
        cost.clear();
        for i in 0..n {
            let prev = prev_step[f.gt_ids[i] as usize];
            for j in 0..m {
                let s = sim[i * m + j];
                let score = if s < threshold - EPS {
                    0.0
                } else {
                    let bonus = if f.tracker_ids[j] == prev {
                        1000.0
                    } else {
                        0.0
                    };
                    bonus + s
                };
                cost.push(-score);
            }
        }
        let pairs = lsap
            .solve_sparse(n, m, &cost)
            .expect("CLEAR scores are finite");
        matched.clear();
        for &(r, c) in pairs {
            if -cost[r * m + c] > EPS {
                matched.push((f.gt_ids[r], f.tracker_ids[c], sim[r * m + c]));
            }
        }
        for &(g, t, _) in &matched {
            let p = prev_id[g as usize];
            if p != NO_ID && p != t {
                res.idsw += 1;
            }
        }
        for &g in f.gt_ids {
            gt_count[g as usize] += 1;
        }
        for &(g, t, _) in &matched {
            let g = g as usize;
            gt_matched[g] += 1;
            // A fragment starts where a gt is tracked now but was not in the previous frame.
            if prev_step[g] == NO_ID {
                gt_frag[g] += 1;
            }
            prev_id[g] = t;
        }
        for &g in &prev_step_set {
            prev_step[g as usize] = NO_ID;
        }
        prev_step_set.clear();
        for &(g, t, _) in &matched {
            prev_step[g as usize] = t;
            prev_step_set.push(g);
        }
        res.clr_tp += matched.len() as i64;
        res.clr_fn += (n - matched.len()) as i64;
        res.clr_fp += (m - matched.len()) as i64;
        if !matched.is_empty() {
            // Python's sum() of the matched IoUs, in row order, then added to the total.
            let mut s = 0.0;
            for &(_, _, iou) in &matched {
                s += iou;
            }
            res.motp_sum += s;
        }
    }
    let (mut mt, mut pt) = (0i64, 0i64);
    for g in 0..ng {
        if gt_count[g] > 0 {
            let ratio = gt_matched[g] as f64 / gt_count[g] as f64;
            if ratio > 0.8 {
                mt += 1;
            }
            if ratio >= 0.2 {
                pt += 1;
            }
        }
    }
    res.mt = mt;
    res.pt = pt - mt;
    res.ml = ng as i64 - res.mt - res.pt;
    res.frag = gt_frag
        .iter()
        .filter(|&&c| c > 0)
        .map(|&c| (c - 1) as f64)
        .sum();
    res.clr_frames = data.num_timesteps as i64;
    res.finish();
    res
}
