//! The association steps the trackers share: IoU cost matrices, `lapjv` with or without a cost limit, and the
//! matched / unmatched lists in the order the reference code builds them (that order decides which detection
//! starts which new track, hence the identities).
//!
//! - [`SortAssociation::associate`]: the SORT family's first association (SORT's
//!   `associate_detections_to_trackers`, OC-SORT's `associate`): IoU between detections and predicted
//!   tracks; when the pairs above the threshold are already one-to-one they are taken as they are, otherwise
//!   a full assignment maximises the IoU (plus OC-SORT's direction term); pairs below the threshold are undone.
//! - [`SortAssociation::rematch`]: OC-SORT's second rounds (BYTE, OCR): an assignment on the IoU alone, run
//!   only when some IoU exceeds the threshold.
//! - [`Matcher`]: ByteTrack's `1 - IoU` (optionally fused with the detection score) under a cost limit.
//!
//! ```
//! use kestrel::trackers::SortAssociation;
//! use kestrel::BBox;
//! let dets = [BBox::from_tlwh(0.0, 0.0, 10.0, 10.0), BBox::from_tlwh(50.0, 0.0, 10.0, 10.0)];
//! let trks = [BBox::from_tlwh(51.0, 0.0, 10.0, 10.0), BBox::from_tlwh(1.0, 0.0, 10.0, 10.0)];
//! let mut a = SortAssociation::default();
//! a.associate(&dets, &trks, 0.3, |_, _| 0.0);
//! assert_eq!(a.matches, [(0, 1), (1, 0)]);
//! assert!(a.unmatched_dets.is_empty() && a.unmatched_trks.is_empty());
//! ```

use crate::assignment::{Assignment, LapSolver};
use crate::geometry::{BBox, Matrix, PixelConvention, iou_matrix_into};

/// The SORT family's association, with its buffers reused from call to call.
#[derive(Debug, Clone, Default)]
pub struct SortAssociation {
    /// IoU (continuous pixels) of the last call: detections or rows (rows) x tracks or columns (columns).
    pub iou: Matrix,
    /// [`SortAssociation::associate`]: matched `(detection, track)` pairs, in the reference's order.
    pub matches: Vec<(usize, usize)>,
    /// [`SortAssociation::associate`]: detections in no candidate pair (increasing), then those whose
    /// candidate pair fell below the threshold (in pair order).
    pub unmatched_dets: Vec<usize>,
    /// [`SortAssociation::associate`]: the same for the tracks.
    pub unmatched_trks: Vec<usize>,
    /// [`SortAssociation::rematch`]: matched `(row, column)` pairs with IoU at least the threshold.
    pub pairs: Vec<(usize, usize)>,
    cost: Matrix,
    solver: LapSolver,
    assignment: Assignment,
    candidates: Vec<(usize, usize)>,
    det_in: Vec<bool>,
    trk_in: Vec<bool>,
}

impl SortAssociation {
    /// Associates `dets` with the predicted `trks` as SORT and OC-SORT do: candidates are the pairs with
    /// `IoU > thr` (row-major, as `np.where`) when they are one-to-one and some exist, else the assignment
    /// (`lap.lapjv`, no cost limit) maximising `IoU + extra(d, t)`; candidates with `IoU < thr` are undone.
    /// Fills [`SortAssociation::matches`], [`SortAssociation::unmatched_dets`] and
    /// [`SortAssociation::unmatched_trks`]. `extra` is OC-SORT's direction-consistency term (SORT: 0).
    pub fn associate(
        &mut self,
        dets: &[BBox],
        trks: &[BBox],
        thr: f64,
        extra: impl Fn(usize, usize) -> f64,
    ) {
        let (nd, nt) = (dets.len(), trks.len());
        self.matches.clear();
        self.unmatched_dets.clear();
        self.unmatched_trks.clear();
        if nt == 0 {
            self.unmatched_dets.extend(0..nd);
            return;
        }
        iou_matrix_into(dets, trks, PixelConvention::Continuous, &mut self.iou);
        self.candidates.clear();
        if nd > 0 {
            if self.is_one_to_one_above(thr) {
                for d in 0..nd {
                    for t in 0..nt {
                        if self.iou.get(d, t) > thr {
                            self.candidates.push((d, t));
                        }
                    }
                }
            } else {
                self.cost.reset(nd, nt, 0.0);
                for d in 0..nd {
                    let (iou, cost) = (self.iou.row(d), self.cost.row_mut(d));
                    for (t, (c, &v)) in cost.iter_mut().zip(iou).enumerate() {
                        *c = -(v + extra(d, t));
                    }
                }
                self.solver
                    .solve(&self.cost, f64::INFINITY, &mut self.assignment);
                self.candidates.extend_from_slice(&self.assignment.matches);
            }
        }
        self.det_in.clear();
        self.det_in.resize(nd, false);
        self.trk_in.clear();
        self.trk_in.resize(nt, false);
        for &(d, t) in &self.candidates {
            self.det_in[d] = true;
            self.trk_in[t] = true;
        }
        self.unmatched_dets
            .extend((0..nd).filter(|&d| !self.det_in[d]));
        self.unmatched_trks
            .extend((0..nt).filter(|&t| !self.trk_in[t]));
        for &(d, t) in &self.candidates {
            if self.iou.get(d, t) < thr {
                self.unmatched_dets.push(d);
                self.unmatched_trks.push(t);
            } else {
                self.matches.push((d, t));
            }
        }
    }

    /// Whether `iou > thr` has at most one entry in every row and column and at least one somewhere
    /// (numpy: `a.sum(1).max() == 1 and a.sum(0).max() == 1`).
    fn is_one_to_one_above(&mut self, thr: f64) -> bool {
        let (nd, nt) = (self.iou.rows(), self.iou.cols());
        // Reused as a per-column count of entries above the threshold.
        self.trk_in.clear();
        self.trk_in.resize(nt, false);
        let mut any = false;
        for d in 0..nd {
            let mut in_row = 0;
            for (t, seen) in self.iou.row(d).iter().zip(self.trk_in.iter_mut()) {
                if *t > thr {
                    if *seen {
                        return false;
                    }
                    *seen = true;
                    in_row += 1;
                }
            }
            if in_row > 1 {
                return false;
            }
            any |= in_row == 1;
        }
        any
    }

    /// OC-SORT's second-round association of `rows` against `cols` (BYTE: low-score detections against the
    /// unmatched tracks' predictions; OCR: unmatched detections against the unmatched tracks' last
    /// observations): only when some IoU exceeds `thr`, the assignment (`lap.lapjv`, no cost limit) maximising
    /// the IoU, its pairs with `IoU < thr` skipped. Fills [`SortAssociation::pairs`] (indices into `rows` and
    /// `cols`); returns whether the assignment ran (the original sorts its unmatched lists only then).
    pub fn rematch(&mut self, rows: &[BBox], cols: &[BBox], thr: f64) -> bool {
        iou_matrix_into(rows, cols, PixelConvention::Continuous, &mut self.iou);
        self.pairs.clear();
        // The fold starts at -inf, so `max` is never NaN.
        let max = self
            .iou
            .as_slice()
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max);
        if max <= thr {
            return false;
        }
        self.cost.reset(rows.len(), cols.len(), 0.0);
        for (c, &v) in self.cost.as_mut_slice().iter_mut().zip(self.iou.as_slice()) {
            *c = -v;
        }
        self.solver
            .solve(&self.cost, f64::INFINITY, &mut self.assignment);
        let iou = &self.iou;
        self.pairs.extend(
            self.assignment
                .matches
                .iter()
                .filter(|&&(i, j)| iou.get(i, j) >= thr),
        );
        true
    }
}

/// Reusable buffers for "IoU cost matrix, then assignment with a cost limit", ByteTrack's association step.
#[derive(Debug, Clone, Default)]
pub struct Matcher {
    /// The last cost (or similarity) matrix computed.
    pub cost: Matrix,
    /// The last assignment.
    pub result: Assignment,
    solver: LapSolver,
    col_area: Vec<f64>,
    sweep: Sweep,
}

/// Below this many rows x columns the IoU matrix is filled densely: the sweep only pays in crowds.
const SPARSE_MIN_PAIRS: usize = 32 * 32;

/// Columns sorted by left edge, for finding the ones a row's box can overlap (the sweep on x).
#[derive(Debug, Clone, Default)]
struct Sweep {
    order: Vec<usize>,
    x1: Vec<f64>,
}

impl Matcher {
    /// An empty matcher.
    pub fn new() -> Self {
        Self::default()
    }

    /// Fills [`Matcher::cost`] with `1 - IoU(rows[i], cols[j])`, and with `1 - (1 - cost) * scores[j]` (the
    /// reference's score fusion, in its operation order) when `fuse_scores` is given.
    ///
    /// The same values as [`BBox::iou`], computed branch-free with each box's area taken once.
    pub fn iou_cost(
        &mut self,
        rows: &[BBox],
        cols: &[BBox],
        conv: PixelConvention,
        fuse_scores: Option<&[f64]>,
    ) {
        let nc = cols.len();
        self.col_area.clear();
        self.col_area.extend(cols.iter().map(|b| b.area(conv)));
        let e = match conv {
            PixelConvention::Continuous => 0.0,
            PixelConvention::Inclusive => 1.0,
        };
        let iou = |a: &BBox, area_a: f64, b: &BBox, area_b: f64| {
            let iw = (a.x2.min(b.x2) - a.x1.max(b.x1) + e).max(0.0);
            let ih = (a.y2.min(b.y2) - a.y1.max(b.y1) + e).max(0.0);
            let inter = iw * ih;
            let union = area_a + area_b - inter;
            if inter > 0.0 && union > 0.0 {
                inter / union
            } else {
                0.0
            }
        };
        let finite = |b: &BBox| b.x1.is_finite() && b.x2.is_finite();
        let sparse = rows.len() * nc >= SPARSE_MIN_PAIRS
            && rows.iter().all(finite)
            && cols.iter().all(finite)
            && fuse_scores.is_none_or(|s| s.iter().all(|x| x.is_finite()));
        if sparse {
            // A pair whose boxes do not overlap on x has IoU 0, cost 1 - 0 = 1 (and fused 1 - 0 * s = 1, the
            // scores being finite): fill every cost with 1, then compute, with the same formula as the dense
            // loop, only the columns whose left edge lies within (x1 - e - widest, x2 + e) of the row's box.
            self.cost.reset(rows.len(), nc, 1.0);
            let sw = &mut self.sweep;
            sw.order.clear();
            sw.order.extend(0..nc);
            sw.order
                .sort_unstable_by(|&i, &j| cols[i].x1.total_cmp(&cols[j].x1));
            sw.x1.clear();
            sw.x1.extend(sw.order.iter().map(|&j| cols[j].x1));
            let widest = cols.iter().map(|b| b.x2 - b.x1).fold(0.0, f64::max);
            for (i, a) in rows.iter().enumerate() {
                let area_a = a.area(conv);
                // One pixel of slack on each side keeps rounding from ever dropping a pair the dense
                // loop would give an overlap; the extra candidates get the same formula's 1.
                let lo = sw.x1.partition_point(|&x| x < a.x1 - e - widest - 1.0);
                let hi = sw.x1.partition_point(|&x| x < a.x2 + e + 1.0);
                let row = self.cost.row_mut(i);
                for &j in &sw.order[lo..hi.max(lo)] {
                    let b = &cols[j];
                    // No overlap on y: the formula's intersection is 0, the cost the 1 already there (a NaN
                    // extent fails the test and goes through the formula).
                    if a.y2.min(b.y2) - a.y1.max(b.y1) + e <= 0.0 {
                        continue;
                    }
                    let v = 1.0 - iou(a, area_a, b, self.col_area[j]);
                    row[j] = match fuse_scores {
                        Some(scores) => 1.0 - (1.0 - v) * scores[j],
                        None => v,
                    };
                }
            }
            return;
        }
        self.cost.reset(rows.len(), nc, 0.0);
        for (i, a) in rows.iter().enumerate() {
            let area_a = a.area(conv);
            let row = self.cost.row_mut(i);
            for ((c, b), &area_b) in row.iter_mut().zip(cols).zip(&self.col_area) {
                *c = 1.0 - iou(a, area_a, b, area_b);
            }
            if let Some(scores) = fuse_scores {
                for (c, &s) in row.iter_mut().zip(scores) {
                    let sim = 1.0 - *c;
                    *c = 1.0 - sim * s;
                }
            }
        }
    }

    /// Solves [`Matcher::cost`] like `lap.lapjv(cost, extend_cost=True, cost_limit=limit)` into
    /// [`Matcher::result`].
    ///
    /// The whole matrix is solved at once, even in a crowd: splitting it into independent blocks (rows and
    /// columns joined by pairs under the limit) gives an assignment of the same cost but, where several cost
    /// exactly the same, not always `lap`'s choice (a tie-heavy test found one), so it is not done. A crowd's
    /// matrix is mostly `1 - 0`, which the solver's sparse loops exploit without changing a comparison.
    pub fn assign(&mut self, limit: f64) -> &Assignment {
        self.solver.solve(&self.cost, limit, &mut self.result);
        &self.result
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn b(x: f64, w: f64) -> BBox {
        BBox::from_tlwh(x, 0.0, w, 10.0)
    }

    #[test]
    fn one_to_one_pairs_are_taken_without_an_assignment() {
        // d0 overlaps t1 only (IoU 80 / 120), d1 nothing: one-to-one, so d1 is unmatched and
        // t0 too, in increasing order.
        let mut a = SortAssociation::default();
        a.associate(
            &[b(0.0, 10.0), b(100.0, 10.0)],
            &[b(40.0, 10.0), b(2.0, 10.0)],
            0.3,
            |_, _| 0.0,
        );
        assert_eq!(a.matches, [(0, 1)]);
        assert_eq!(a.unmatched_dets, [1]);
        assert_eq!(a.unmatched_trks, [0]);
    }

    #[test]
    fn pairs_below_the_threshold_go_to_the_end_of_the_unmatched_lists() {
        // d0 overlaps both tracks above 0.3 (not one-to-one): the assignment gives d0-t0 (IoU 90 / 110) and
        // d1-t1 (IoU 0); the latter is undone and listed after the never-candidate ones (none here).
        let mut a = SortAssociation::default();
        let dets = [b(0.0, 10.0), b(200.0, 10.0)];
        let trks = [b(1.0, 10.0), b(4.0, 10.0)];
        a.associate(&dets, &trks, 0.3, |_, _| 0.0);
        assert_eq!(a.matches, [(0, 0)]);
        assert_eq!(a.unmatched_dets, [1]);
        assert_eq!(a.unmatched_trks, [1]);
        // An extra term on d0-t1 moves d0 there: d0-t1 (IoU 60 / 140) is kept, d1-t0 undone.
        a.associate(
            &dets,
            &trks,
            0.3,
            |d, t| if (d, t) == (0, 1) { 1.0 } else { 0.0 },
        );
        assert_eq!(a.matches, [(0, 1)]);
        assert_eq!(
            (a.unmatched_dets.as_slice(), a.unmatched_trks.as_slice()),
            ([1].as_slice(), [0].as_slice())
        );
        // No tracks: every detection unmatched.
        a.associate(&dets, &[], 0.3, |_, _| 0.0);
        assert_eq!(
            (a.matches.len(), a.unmatched_dets.as_slice()),
            (0, [0, 1].as_slice())
        );
    }

    #[test]
    fn crowd_costs_equal_the_dense_ones_bit_for_bit() {
        use crate::scene::SplitMix64;
        let mut rng = SplitMix64::new(7);
        let mut m = Matcher::new();
        let mut sparse_rounds = 0;
        for round in 0..60 {
            // Boxes on a coarse grid (whole pixels, few sizes) so that equal costs, hence ties, are common.
            let n = 30 + rng.below(50) as usize;
            let boxes = |rng: &mut SplitMix64, k: usize| -> Vec<BBox> {
                (0..k)
                    .map(|_| {
                        let (x, y) = (rng.below(60) as f64 * 8.0, rng.below(20) as f64 * 8.0);
                        BBox::from_tlwh(x, y, 16.0 + 8.0 * rng.below(2) as f64, 40.0)
                    })
                    .collect()
            };
            let rows = boxes(&mut rng, n);
            let nc = n + rng.below(10) as usize;
            let cols = boxes(&mut rng, nc);
            let scores: Vec<f64> = (0..cols.len())
                .map(|_| rng.below(4) as f64 * 0.25)
                .collect();
            let conv = if round % 2 == 0 {
                PixelConvention::Inclusive
            } else {
                PixelConvention::Continuous
            };
            let fuse = (round % 3 == 0).then_some(scores.as_slice());
            m.iou_cost(&rows, &cols, conv, fuse);
            for (i, a) in rows.iter().enumerate() {
                for (j, b) in cols.iter().enumerate() {
                    let mut c = 1.0 - a.iou(b, conv);
                    if let Some(s) = fuse {
                        c = 1.0 - (1.0 - c) * s[j];
                    }
                    assert_eq!(
                        m.cost.get(i, j).to_bits(),
                        c.to_bits(),
                        "round {round} ({i}, {j})"
                    );
                }
            }
            sparse_rounds += usize::from(rows.len() * cols.len() >= SPARSE_MIN_PAIRS);
        }
        assert!(sparse_rounds > 30, "{sparse_rounds}");
    }

    #[test]
    fn rematch_runs_only_above_the_threshold() {
        let mut a = SortAssociation::default();
        // Best IoU 90 / 110 > 0.3: runs; the second row's pair (IoU 0) is skipped.
        assert!(a.rematch(
            &[b(0.0, 10.0), b(300.0, 10.0)],
            &[b(200.0, 10.0), b(1.0, 10.0)],
            0.3
        ));
        assert_eq!(a.pairs, [(0, 1)]);
        // IoU 20 / 180 below 0.3: does not run, no pairs.
        assert!(!a.rematch(&[b(0.0, 10.0)], &[b(8.0, 10.0)], 0.3));
        assert!(a.pairs.is_empty());
    }
}
