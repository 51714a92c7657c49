//! Identity metrics (Ristani et al. 2016: IDF1, IDP, IDR) exactly as TrackEval 1.3.0 computes them.
//!
//! Each gt id is matched to at most one tracker id for the whole sequence so that the number of frames in
//! which the two boxes overlap with IoU >= 0.5 (IDTP) is largest. TrackEval solves this as one square
//! Hungarian problem of size (gt ids + tracker ids) with dummy rows and columns; its result depends only
//! on the optimal value (IDFN = gt boxes - IDTP, IDFP = tracker boxes - IDTP), so kestrel solves the
//! equivalent, much smaller rectangular problem: maximise the summed overlap counts over the ids that
//! overlap at all. Counts are integers, so every optimal matching gives the same IDTP.

// Index loops mirror the numpy code they reproduce, which keeps its order of operations visible.
#![allow(clippy::needless_range_loop)]

use super::EvalSeq;
use super::lsap::Lsap;
use serde_json::{Value, json};

/// Identity results, TrackEval's fields.
#[derive(Debug, Clone, PartialEq)]
pub struct Identity {
    /// IDTP / (IDTP + (IDFN + IDFP) / 2).
    pub idf1: f64,
    /// IDTP / (IDTP + IDFN).
    pub idr: f64,
    /// IDTP / (IDTP + IDFP).
    pub idp: f64,
    /// Identity true positives.
    pub idtp: i64,
    /// Identity false negatives.
    pub idfn: i64,
    /// Identity false positives.
    pub idfp: i64,
}

impl Identity {
    fn from_counts(idtp: i64, idfn: i64, idfp: i64) -> Identity {
        let (tp, fn_, fp) = (idtp as f64, idfn as f64, idfp as f64);
        Identity {
            idr: tp / (tp + fn_).max(1.0),
            idp: tp / (tp + fp).max(1.0),
            idf1: tp / (tp + 0.5 * fp + 0.5 * fn_).max(1.0),
            idtp,
            idfn,
            idfp,
        }
    }

    /// TrackEval's `combine_sequences`.
    pub fn combine<'a>(seqs: impl Iterator<Item = &'a Identity>) -> Identity {
        let (mut tp, mut fn_, mut fp) = (0, 0, 0);
        for s in seqs {
            tp += s.idtp;
            fn_ += s.idfn;
            fp += s.idfp;
        }
        Identity::from_counts(tp, fn_, fp)
    }

    /// TrackEval's fields as JSON.
    pub fn to_json(&self) -> Value {
        json!({"IDF1": self.idf1, "IDR": self.idr, "IDP": self.idp,
               "IDTP": self.idtp, "IDFN": self.idfn, "IDFP": self.idfp})
    }
}

/// Identity metrics of one preprocessed sequence (threshold 0.5, TrackEval's default).
pub fn eval_sequence(data: &EvalSeq) -> Identity {
    eval_sequence_at(data, 0.5)
}

/// Identity metrics with another IoU threshold (TrackEval compares `IoU >= threshold`, no eps).
pub fn eval_sequence_at(data: &EvalSeq, threshold: f64) -> Identity {
    if data.num_tracker_dets == 0 || data.num_gt_dets == 0 {
        // TrackEval's two quick returns (no tracker boxes; no ground truth): every box of the other side
        // unmatched, the ratios left at 0.
        return Identity {
            idf1: 0.0,
            idr: 0.0,
            idp: 0.0,
            idtp: 0,
            idfn: data.num_gt_dets as i64,
            idfp: data.num_tracker_dets as i64,
        };
    }
    let (ng, nt) = (data.num_gt_ids, data.num_tracker_ids);
    let mut potential = vec![0u32; ng * nt];
    for f in data.frames() {
        let m = f.tracker_ids.len();
        for (i, &g) in f.gt_ids.iter().enumerate() {
            let row = &mut potential[g as usize * nt..(g as usize + 1) * nt];
            for (j, &t) in f.tracker_ids.iter().enumerate() {
                if f.similarity[i * m + j] >= threshold {
                    row[t as usize] += 1;
                }
            }
        }
    }
    // Only ids with some overlap can add to IDTP.
    let rows: Vec<usize> = (0..ng)
        .filter(|&g| potential[g * nt..(g + 1) * nt].iter().any(|&c| c > 0))
        .collect();
    let mut col_used = vec![false; nt];
    for &g in &rows {
        for t in 0..nt {
            if potential[g * nt + t] > 0 {
                col_used[t] = true;
            }
        }
    }
    let cols: Vec<usize> = (0..nt).filter(|&t| col_used[t]).collect();
    let mut cost = Vec::with_capacity(rows.len() * cols.len());
    for &g in &rows {
        for &t in &cols {
            cost.push(-(potential[g * nt + t] as f64));
        }
    }
    let mut lsap = Lsap::new();
    let idtp: i64 = lsap
        .solve(rows.len(), cols.len(), &cost)
        .expect("finite counts")
        .iter()
        .map(|&(r, c)| potential[rows[r] * nt + cols[c]] as i64)
        .sum();
    let idfn = data.num_gt_dets as i64 - idtp;
    let idfp = data.num_tracker_dets as i64 - idtp;
    Identity::from_counts(idtp, idfn, idfp)
}
