//! HOTA (Luiten et al., IJCV 2020) exactly as TrackEval 1.3.0 computes it.
//!
//! For each of the 19 localisation thresholds alpha = 0.05, 0.10, ..., 0.95:
//! - per frame, gt and tracker boxes are matched with the Hungarian algorithm maximising
//!   `A(g, t) * IoU`, where `A` is the global alignment of the two ids over the sequence
//!   (`sum of IoU / (sum of own IoUs in the frame) / (|g| + |t| - that)`); pairs with IoU >= alpha are TPs;
//! - DetA = TP / (TP + FN + FP), DetRe = TP / (TP + FN), DetPr = TP / (TP + FP);
//! - AssA = mean over TPs of TPA / (TPA + FNA + FPA) (the Jaccard index of the two ids' matched frames),
//!   AssRe and AssPr likewise with TPA / (TPA + FNA) and TPA / (TPA + FPA);
//! - HOTA = sqrt(DetA * AssA), OWTA = sqrt(DetRe * AssA), LocA = mean IoU of the TPs.
//!
//! The printed HOTA is the mean of the 19 values; `HOTA(0)` / `LocA(0)` are the values at alpha = 0.05.

// Index loops mirror the numpy code they reproduce, which keeps its order of operations visible.
#![allow(clippy::needless_range_loop)]

use super::lsap::Lsap;
use super::{EPS, EvalSeq, np_sum};
use serde_json::{Map, Value, json};

/// Number of thresholds.
pub const N_ALPHAS: usize = 19;

/// The thresholds as TrackEval builds them, `np.arange(0.05, 0.99, 0.05)` (numpy fills `start + i * delta`
/// with `delta = (start + step) - start`, so the values are not the decimal ones: 0.15000000000000002, ...).
pub fn alphas() -> [f64; N_ALPHAS] {
    let start = 0.05f64;
    let delta = (start + 0.05) - start;
    let mut a = [0.0; N_ALPHAS];
    for (i, x) in a.iter_mut().enumerate() {
        *x = start + i as f64 * delta;
    }
    a
}

/// HOTA results: per-threshold arrays and the three scalars, TrackEval's fields.
#[derive(Debug, Clone, PartialEq)]
pub struct Hota {
    /// HOTA per threshold.
    pub hota: [f64; N_ALPHAS],
    /// Detection accuracy.
    pub det_a: [f64; N_ALPHAS],
    /// Association accuracy.
    pub ass_a: [f64; N_ALPHAS],
    /// Detection recall.
    pub det_re: [f64; N_ALPHAS],
    /// Detection precision.
    pub det_pr: [f64; N_ALPHAS],
    /// Association recall.
    pub ass_re: [f64; N_ALPHAS],
    /// Association precision.
    pub ass_pr: [f64; N_ALPHAS],
    /// Localisation accuracy.
    pub loc_a: [f64; N_ALPHAS],
    /// Open-world tracking accuracy sqrt(DetRe * AssA).
    pub owta: [f64; N_ALPHAS],
    /// True positives (TrackEval keeps them as floats).
    pub tp: [f64; N_ALPHAS],
    /// False negatives.
    pub fn_: [f64; N_ALPHAS],
    /// False positives.
    pub fp: [f64; N_ALPHAS],
    /// HOTA at alpha 0.05.
    pub hota0: f64,
    /// LocA at alpha 0.05.
    pub loca0: f64,
    /// HOTA(0) * LocA(0).
    pub hotaloca0: f64,
}

const Z: [f64; N_ALPHAS] = [0.0; N_ALPHAS];

impl Hota {
    fn zero() -> Hota {
        Hota {
            hota: Z,
            det_a: Z,
            ass_a: Z,
            det_re: Z,
            det_pr: Z,
            ass_re: Z,
            ass_pr: Z,
            loc_a: Z,
            owta: Z,
            tp: Z,
            fn_: Z,
            fp: Z,
            hota0: 0.0,
            loca0: 0.0,
            hotaloca0: 0.0,
        }
    }

    /// TrackEval's `_compute_final_fields`.
    fn finish(&mut self) {
        for a in 0..N_ALPHAS {
            let (tp, fn_, fp) = (self.tp[a], self.fn_[a], self.fp[a]);
            self.det_re[a] = tp / (tp + fn_).max(1.0);
            self.det_pr[a] = tp / (tp + fp).max(1.0);
            self.det_a[a] = tp / (tp + fn_ + fp).max(1.0);
            self.hota[a] = (self.det_a[a] * self.ass_a[a]).sqrt();
            self.owta[a] = (self.det_re[a] * self.ass_a[a]).sqrt();
        }
        self.hota0 = self.hota[0];
        self.loca0 = self.loc_a[0];
        self.hotaloca0 = self.hota0 * self.loca0;
    }

    /// TrackEval's `combine_sequences`.
    pub fn combine<'a>(seqs: impl Iterator<Item = &'a Hota> + Clone) -> Hota {
        let mut r = Hota::zero();
        let mut ass_re = Z;
        let mut ass_pr = Z;
        let mut ass_a = Z;
        let mut loca = Z;
        for s in seqs {
            for a in 0..N_ALPHAS {
                r.tp[a] += s.tp[a];
                r.fn_[a] += s.fn_[a];
                r.fp[a] += s.fp[a];
                ass_re[a] += s.ass_re[a] * s.tp[a];
                ass_pr[a] += s.ass_pr[a] * s.tp[a];
                ass_a[a] += s.ass_a[a] * s.tp[a];
                loca[a] += s.loc_a[a] * s.tp[a];
            }
        }
        for a in 0..N_ALPHAS {
            let w = r.tp[a].max(1.0);
            r.ass_re[a] = ass_re[a] / w;
            r.ass_pr[a] = ass_pr[a] / w;
            r.ass_a[a] = ass_a[a] / w;
            r.loc_a[a] = loca[a].max(1e-10) / r.tp[a].max(1e-10);
        }
        r.finish();
        r
    }

    /// TrackEval's fields as JSON.
    pub fn to_json(&self) -> Value {
        let mut m = Map::new();
        let arrays: [(&str, &[f64; N_ALPHAS]); 12] = [
            ("HOTA", &self.hota),
            ("DetA", &self.det_a),
            ("AssA", &self.ass_a),
            ("DetRe", &self.det_re),
            ("DetPr", &self.det_pr),
            ("AssRe", &self.ass_re),
            ("AssPr", &self.ass_pr),
            ("LocA", &self.loc_a),
            ("OWTA", &self.owta),
            ("HOTA_TP", &self.tp),
            ("HOTA_FN", &self.fn_),
            ("HOTA_FP", &self.fp),
        ];
        for (k, v) in arrays {
            m.insert(k.into(), json!(v.to_vec()));
        }
        m.insert("HOTA(0)".into(), json!(self.hota0));
        m.insert("LocA(0)".into(), json!(self.loca0));
        m.insert("HOTALocA(0)".into(), json!(self.hotaloca0));
        Value::Object(m)
    }
}

/// HOTA of one preprocessed sequence (TrackEval's `HOTA.eval_sequence`).
pub fn eval_sequence(data: &EvalSeq) -> Hota {
    let mut res = Hota::zero();
    // Quick returns: TrackEval leaves the derived fields at zero here.
    if data.num_tracker_dets == 0 {
        res.fn_ = [data.num_gt_dets as f64; N_ALPHAS];
        res.loc_a = [1.0; N_ALPHAS];
        res.loca0 = 1.0;
        return res;
    }
    if data.num_gt_dets == 0 {
        res.fp = [data.num_tracker_dets as f64; N_ALPHAS];
        res.loc_a = [1.0; N_ALPHAS];
        res.loca0 = 1.0;
        return res;
    }
    let (ng, nt) = (data.num_gt_ids, data.num_tracker_ids);
    let mut potential = vec![0.0f64; ng * nt];
    let mut gt_count = vec![0.0f64; ng];
    let mut tr_count = vec![0.0f64; nt];
    let mut col_sum = Vec::new();
    let mut row_sum = Vec::new();

    // Pass 1: global alignment between ids, weighted by each frame's normalised IoU.
    for f in data.frames() {
        let (n, m) = (f.gt_ids.len(), f.tracker_ids.len());
        let sim = f.similarity;
        // similarity.sum(0): numpy adds the rows in order; sum(1): pairwise along each row.
        col_sum.clear();
        col_sum.resize(m, 0.0);
        for i in 0..n {
            for j in 0..m {
                col_sum[j] += sim[i * m + j];
            }
        }
        row_sum.clear();
        row_sum.extend((0..n).map(|i| np_sum(&sim[i * m..(i + 1) * m])));
        for i in 0..n {
            let g = f.gt_ids[i] as usize;
            let prow = &mut potential[g * nt..(g + 1) * nt];
            for j in 0..m {
                let s = sim[i * m + j];
                // A zero IoU adds (+/-)0 / denom: nothing (the potentials start at +0.0).
                if s == 0.0 {
                    continue;
                }
                let denom = col_sum[j] + row_sum[i] - s;
                let v = if denom > EPS { s / denom } else { 0.0 };
                prow[f.tracker_ids[j] as usize] += v;
            }
        }
        for &g in f.gt_ids {
            gt_count[g as usize] += 1.0;
        }
        for &t in f.tracker_ids {
            tr_count[t as usize] += 1.0;
        }
    }
    let mut align = vec![0.0f64; ng * nt];
    for g in 0..ng {
        for t in 0..nt {
            let p = potential[g * nt + t];
            align[g * nt + t] = p / (gt_count[g] + tr_count[t] - p);
        }
    }

    // Pass 2: per-frame matching and the per-alpha counts.
    let alphas = alphas();
    // Match counts per threshold of the id pairs matched at least once. A pair matched at some threshold
    // is matched at the lowest, so these are all the pairs with a non-zero count; the other `ng * nt`
    // pairs are zeros that the association sums below need not visit.
    let mut slot_of = vec![u32::MAX; ng * nt];
    let mut pair_key: Vec<usize> = Vec::new();
    let mut pair_counts: Vec<[f64; N_ALPHAS]> = Vec::new();
    let mut lsap = Lsap::new();
    let mut cost = Vec::new();
    let mut loc_sum = [0.0f64; N_ALPHAS];
    for f in data.frames() {
        let (n, m) = (f.gt_ids.len(), f.tracker_ids.len());
        if n == 0 {
            for a in 0..N_ALPHAS {
                res.fp[a] += m as f64;
            }
            continue;
        }
        if m == 0 {
            for a in 0..N_ALPHAS {
                res.fn_[a] += n as f64;
            }
            continue;
        }
        let sim = f.similarity;
        cost.clear();
        // The shortcut of `solve_sparse` needs "score 0" to mean "IoU 0" (a zero-score pair with some IoU
        // could still be a TP at the lowest threshold when scipy happens to pick it).
        let mut zero_score_overlap = false;
        for i in 0..n {
            let arow = &align[f.gt_ids[i] as usize * nt..];
            for j in 0..m {
                let s = sim[i * m + j];
                if s == 0.0 {
                    // The alignment is finite and >= +0 (the ids of the frame have counts >= 1), so its
                    // product with a zero IoU is that zero, sign included.
                    cost.push(-s);
                    continue;
                }
                let score = arow[f.tracker_ids[j] as usize] * s;
                zero_score_overlap |= score == 0.0 && s > 0.0;
                cost.push(-score);
            }
        }
        let pairs = if zero_score_overlap {
            lsap.solve(n, m, &cost)
        } else {
            lsap.solve_sparse(n, m, &cost)
        }
        .expect("HOTA scores are finite");
        let mut frame_loc = [0.0f64; N_ALPHAS];
        let mut frame_tp = [0usize; N_ALPHAS];
        for &(r, c) in pairs {
            let s = sim[r * m + c];
            if s < alphas[0] - EPS {
                continue;
            }
            let key = f.gt_ids[r] as usize * nt + f.tracker_ids[c] as usize;
            if slot_of[key] == u32::MAX {
                slot_of[key] = pair_key.len() as u32;
                pair_key.push(key);
                pair_counts.push(Z);
            }
            let counts = &mut pair_counts[slot_of[key] as usize];
            for a in 0..N_ALPHAS {
                if s >= alphas[a] - EPS {
                    frame_tp[a] += 1;
                    // Python's sum() over the matched IoUs of the frame, in row order.
                    frame_loc[a] += s;
                    counts[a] += 1.0;
                } else {
                    // Thresholds increase: no higher alpha can match this pair.
                    break;
                }
            }
        }
        for a in 0..N_ALPHAS {
            let k = frame_tp[a];
            res.tp[a] += k as f64;
            res.fn_[a] += (n - k) as f64;
            res.fp[a] += (m - k) as f64;
            if k > 0 {
                loc_sum[a] += frame_loc[a];
            }
        }
    }

    // Association scores: per id pair, then averaged over the TPs (np.sum = pairwise over the matrix).
    // A pair with no match adds `0 * (0 / d) = 0` (d >= 1), so the matrices are zero but at the pairs
    // matched at this threshold: those are written, summed in numpy's order with the zero blocks skipped
    // ([`sparse_np_sum`]), and cleared again.
    let mut order: Vec<usize> = (0..pair_key.len()).collect();
    order.sort_unstable_by_key(|&p| pair_key[p]);
    let mut buf_a = vec![0.0f64; ng * nt];
    let mut buf_re = vec![0.0f64; ng * nt];
    let mut buf_pr = vec![0.0f64; ng * nt];
    let mut nonzero = Vec::with_capacity(order.len());
    for a in 0..N_ALPHAS {
        nonzero.clear();
        for &p in &order {
            let x = pair_counts[p][a];
            if x == 0.0 {
                continue;
            }
            let k = pair_key[p];
            let (g, t) = (k / nt, k % nt);
            let ass_a = x / (gt_count[g] + tr_count[t] - x).max(1.0);
            let ass_re = x / gt_count[g].max(1.0);
            let ass_pr = x / tr_count[t].max(1.0);
            buf_a[k] = x * ass_a;
            buf_re[k] = x * ass_re;
            buf_pr[k] = x * ass_pr;
            nonzero.push(k);
        }
        let w = res.tp[a].max(1.0);
        res.ass_a[a] = sparse_np_sum(&buf_a, &nonzero, 0) / w;
        res.ass_re[a] = sparse_np_sum(&buf_re, &nonzero, 0) / w;
        res.ass_pr[a] = sparse_np_sum(&buf_pr, &nonzero, 0) / w;
        for &k in &nonzero {
            buf_a[k] = 0.0;
            buf_re[k] = 0.0;
            buf_pr[k] = 0.0;
        }
    }
    for a in 0..N_ALPHAS {
        res.loc_a[a] = loc_sum[a].max(1e-10) / res.tp[a].max(1e-10);
    }
    res.finish();
    res
}

/// `np_sum(a)` for `a >= +0.0` that is zero outside the sorted positions `nonzero` (indices of the
/// whole array, `a` starting at `offset`). numpy's pairwise tree is followed; a part holding no non-zero
/// value sums to +0.0 and `x + 0.0 = x` for every `x >= +0.0`, so skipping such parts changes no bit. Parts
/// of up to 128 values (numpy's blocks) that hold one are summed as numpy does.
fn sparse_np_sum(a: &[f64], nonzero: &[usize], offset: usize) -> f64 {
    if nonzero.is_empty() {
        return 0.0;
    }
    let n = a.len();
    if n <= 128 {
        return np_sum(a);
    }
    // numpy's split: half, rounded down to a multiple of 8.
    let mut n2 = n / 2;
    n2 -= n2 % 8;
    let split = nonzero.partition_point(|&k| k < offset + n2);
    sparse_np_sum(&a[..n2], &nonzero[..split], offset)
        + sparse_np_sum(&a[n2..], &nonzero[split..], offset + n2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sparse_sum_is_numpys_sum() {
        let mut rng = crate::rng::SplitMix64::new(17);
        for len in [0usize, 1, 7, 8, 127, 128, 129, 300, 1000, 4099, 11_550] {
            for density in [0u64, 1, 5, 50, 100] {
                let mut a = vec![0.0f64; len];
                let mut nonzero = Vec::new();
                for (k, x) in a.iter_mut().enumerate() {
                    if rng.below(100) < density {
                        // Values spread over many magnitudes, so that the order of the additions shows.
                        *x = (1 + rng.below(1000)) as f64 * 10f64.powi(rng.below(30) as i32 - 15);
                        nonzero.push(k);
                    }
                }
                let want = np_sum(&a);
                assert_eq!(
                    sparse_np_sum(&a, &nonzero, 0).to_bits(),
                    want.to_bits(),
                    "{len} {density}"
                );
            }
        }
    }

    #[test]
    fn alphas_as_numpy_arange() {
        // Printed by numpy 2.4: np.arange(0.05, 0.99, 0.05).tolist()
        let a = alphas();
        assert_eq!(a[0], 0.05);
        assert_eq!(a[2], 0.15000000000000002);
        assert_eq!(a[6], 0.35000000000000003);
        assert_eq!(a[11], 0.6000000000000001);
        assert_eq!(a[18], 0.9500000000000001);
    }
}
