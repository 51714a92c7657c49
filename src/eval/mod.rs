//! Evaluation with the numbers of the reference tools.
//!
//! - MOTChallenge 2D boxes ([`evaluate_mot_sequence`], [`evaluate_mot_files`]) and KITTI 2D boxes
//!   ([`kitti`]): TrackEval 1.3.0's preprocessing and its HOTA, CLEAR, Identity and Count metrics,
//!   value for value (every count exact, every fraction to the last bits in practice, checked against
//!   TrackEval's own results to 1e-9).
//! - A whole split at once ([`evaluate_split`]: ground-truth folder, results folder, benchmark, sequences ->
//!   per-sequence and COMBINED results), what `kestrel eval` runs.
//! - Single-object OTB metrics ([`otb`]) and detection metrics ([`det`]).
//!
//! The pipeline is the one of TrackEval: rows of a sequence are grouped by frame, the per-frame IoU matrix
//! is computed once ([`box_iou`]), the benchmark's preprocessing removes tracker boxes matched to
//! distractors and keeps the ground truth that counts ([`EvalSeq`]), then each metric reads that sequence.
//! Sequences combine with [`combine`] exactly as TrackEval's `COMBINED_SEQ`.
//!
//! ```
//! use kestrel::eval::{Benchmark, SequenceInput, evaluate_mot_sequence};
//! use kestrel::io::mot::MotRow;
//! use kestrel::BBox;
//! let mut gt = MotRow::result(1, 1, BBox::from_tlwh(0.0, 0.0, 10.0, 20.0), 1.0);
//! gt.class = 1;
//! let hyp = MotRow::result(1, 7, BBox::from_tlwh(1.0, 0.0, 10.0, 20.0), 1.0);
//! let m = evaluate_mot_sequence(&SequenceInput { gt: &[gt], tracker: &[hyp], seq_length: 1 }, Benchmark::Mot17)
//!     .unwrap();
//! assert_eq!(m.clear.as_ref().unwrap().clr_tp, 1);
//! assert!((m.mota() - 1.0).abs() < 1e-12);
//! ```

pub mod clear;
pub mod count;
pub mod det;
pub mod hota;
pub mod identity;
pub mod kitti;
/// The SciPy-exact assignment solver, shared with the trackers (it lives in [`crate::assignment`]).
pub use crate::assignment::lsap;
pub mod mot;
pub mod otb;
mod report;
pub mod split;

pub use clear::Clear;
pub use count::Count;
pub use hota::Hota;
pub use identity::Identity;
pub use mot::{
    MotFiles, SequenceInput, evaluate_mot_files, evaluate_mot_sequence, evaluate_mot_sequence_with,
};
pub use report::{results_json, table};
pub use split::{
    ClassResults, CoverageGap, SequenceList, SplitConfig, SplitResults, SplitRules, evaluate_split,
    evaluate_split_with_progress,
};

use crate::geometry::BBox;
use serde_json::{Map, Value};

/// `np.finfo(float).eps`, the slack TrackEval puts on its threshold comparisons.
pub(crate) const EPS: f64 = f64::EPSILON;

/// The MOTChallenge benchmarks (their preprocessing differs) and KITTI.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Benchmark {
    /// 2DMOT2015: no preprocessing; every ground-truth row with a non-zero flag counts.
    Mot15,
    /// MOT16: distractor classes 2, 7, 8, 12 (person on vehicle, static person, distractor, reflection).
    Mot16,
    /// MOT17: as MOT16.
    Mot17,
    /// MOT20: as MOT16 plus class 6 (non-motorised vehicle).
    Mot20,
}

impl Benchmark {
    /// Parses `MOT15`, `MOT16`, `MOT17`, `MOT20` (case-insensitive; `2DMOT2015` too).
    pub fn parse(s: &str) -> Option<Benchmark> {
        match s.to_ascii_uppercase().as_str() {
            "MOT15" | "2DMOT2015" | "2DMOT15" => Some(Benchmark::Mot15),
            "MOT16" => Some(Benchmark::Mot16),
            "MOT17" => Some(Benchmark::Mot17),
            "MOT20" => Some(Benchmark::Mot20),
            _ => None,
        }
    }

    /// TrackEval's name of the benchmark.
    pub fn name(self) -> &'static str {
        match self {
            Benchmark::Mot15 => "MOT15",
            Benchmark::Mot16 => "MOT16",
            Benchmark::Mot17 => "MOT17",
            Benchmark::Mot20 => "MOT20",
        }
    }
}

/// Which metric families to compute (Count is always computed, as in TrackEval).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MetricSet {
    /// HOTA and its sub-metrics over the 19 thresholds.
    pub hota: bool,
    /// CLEAR MOT (MOTA, MOTP, IDSW, MT/PT/ML, Frag, ...).
    pub clear: bool,
    /// Identity (IDF1, IDP, IDR, ...).
    pub identity: bool,
}

impl Default for MetricSet {
    fn default() -> Self {
        MetricSet {
            hota: true,
            clear: true,
            identity: true,
        }
    }
}

impl MetricSet {
    /// Parses a comma-separated list of `hota`, `clear`, `identity`, `count` (`count` is implied).
    pub fn parse(list: &str) -> crate::Result<MetricSet> {
        let mut m = MetricSet {
            hota: false,
            clear: false,
            identity: false,
        };
        for name in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            match name.to_ascii_lowercase().as_str() {
                "hota" => m.hota = true,
                "clear" => m.clear = true,
                "identity" => m.identity = true,
                "count" => {}
                other => {
                    return Err(crate::Error::config(format!(
                        "unknown metric `{other}`: expected a comma-separated list of hota, clear, identity, count"
                    )));
                }
            }
        }
        Ok(m)
    }
}

/// The results of one sequence (or of a combination of sequences) in TrackEval's fields.
#[derive(Debug, Clone, PartialEq)]
pub struct MotMetrics {
    /// HOTA family, when computed.
    pub hota: Option<Hota>,
    /// CLEAR MOT, when computed.
    pub clear: Option<Clear>,
    /// Identity metrics, when computed.
    pub identity: Option<Identity>,
    /// Counts of detections and ids.
    pub count: Count,
}

impl MotMetrics {
    /// HOTA as TrackEval prints it: the mean over the 19 thresholds (a fraction). NaN when not computed.
    pub fn hota(&self) -> f64 {
        self.hota.as_ref().map_or(f64::NAN, |h| mean(&h.hota))
    }

    /// MOTA (a fraction). NaN when CLEAR was not computed.
    pub fn mota(&self) -> f64 {
        self.clear.as_ref().map_or(f64::NAN, |c| c.mota)
    }

    /// IDF1 (a fraction). NaN when Identity was not computed.
    pub fn idf1(&self) -> f64 {
        self.identity.as_ref().map_or(f64::NAN, |i| i.idf1)
    }

    /// `{"HOTA": {...}, "CLEAR": {...}, "Identity": {...}, "Count": {...}}` with TrackEval's field names and
    /// values (fractions; the HOTA family as 19 per-threshold values), as in
    /// `shared/data/reference/trackeval/*.json`.
    pub fn to_json(&self) -> Value {
        let mut m = Map::new();
        if let Some(h) = &self.hota {
            m.insert("HOTA".into(), h.to_json());
        }
        if let Some(c) = &self.clear {
            m.insert("CLEAR".into(), c.to_json());
        }
        if let Some(i) = &self.identity {
            m.insert("Identity".into(), i.to_json());
        }
        m.insert("Count".into(), self.count.to_json());
        Value::Object(m)
    }
}

/// Combines sequences as TrackEval's `COMBINED_SEQ`: counts are summed, HOTA's association terms and LocA
/// are averaged weighted by each sequence's HOTA_TP, and every ratio is recomputed from the sums.
pub fn combine(seqs: &[MotMetrics]) -> MotMetrics {
    let all_hota = seqs.iter().all(|s| s.hota.is_some());
    let all_clear = seqs.iter().all(|s| s.clear.is_some());
    let all_id = seqs.iter().all(|s| s.identity.is_some());
    MotMetrics {
        hota: (all_hota && !seqs.is_empty())
            .then(|| Hota::combine(seqs.iter().map(|s| s.hota.as_ref().unwrap()))),
        clear: (all_clear && !seqs.is_empty())
            .then(|| Clear::combine(seqs.iter().map(|s| s.clear.as_ref().unwrap()))),
        identity: (all_id && !seqs.is_empty())
            .then(|| Identity::combine(seqs.iter().map(|s| s.identity.as_ref().unwrap()))),
        count: Count::combine(seqs.iter().map(|s| &s.count)),
    }
}

/// Mean as `np.mean` computes it (pairwise sum divided by the length).
pub(crate) fn mean(a: &[f64]) -> f64 {
    np_sum(a) / a.len() as f64
}

/// `np.sum` of a contiguous f64 array (numpy's pairwise summation). TrackEval's HOTA uses row sums of the
/// similarity matrix inside its matching scores; summing in numpy's order keeps those scores identical to
/// the last bit, and with them the Hungarian matches.
pub(crate) fn np_sum(a: &[f64]) -> f64 {
    crate::numeric::pairwise_sum(a)
}

/// TrackEval's `_calculate_box_ious` for one pair of boxes (corners; no +1 pixel): the intersection is
/// zeroed when either area or the union is not above `eps`, and such a union counts as 1.
#[inline]
pub fn box_iou(a: &BBox, b: &BBox) -> f64 {
    iou_with_areas(a, b, box_area(a), box_area(b))
}

/// The area as TrackEval's IoU computes it.
#[inline]
pub(crate) fn box_area(b: &BBox) -> f64 {
    (b.x2 - b.x1) * (b.y2 - b.y1)
}

/// [`box_iou`] with the two areas given ([`box_area`] of each box: the evaluation computes the tracker
/// boxes' areas once per frame instead of once per pair, the same values).
#[inline]
pub(crate) fn iou_with_areas(a: &BBox, b: &BBox, area1: f64, area2: f64) -> f64 {
    let iw = a.x2.min(b.x2) - a.x1.max(b.x1);
    let ih = a.y2.min(b.y2) - a.y1.max(b.y1);
    let mut inter = iw.max(0.0) * ih.max(0.0);
    let mut union = area1 + area2 - inter;
    if area1 <= EPS || area2 <= EPS || union <= EPS {
        inter = 0.0;
    }
    if union <= EPS {
        union = 1.0;
    }
    inter / union
}

/// TrackEval's intersection over the area of `a` (`do_ioa=True`), used for KITTI's DontCare regions.
#[inline]
pub(crate) fn box_ioa(a: &BBox, region: &BBox) -> f64 {
    let iw = a.x2.min(region.x2) - a.x1.max(region.x1);
    let ih = a.y2.min(region.y2) - a.y1.max(region.y1);
    let inter = iw.max(0.0) * ih.max(0.0);
    let area1 = (a.x2 - a.x1) * (a.y2 - a.y1);
    if area1 > EPS { inter / area1 } else { 0.0 }
}

/// One sequence after preprocessing, as TrackEval's metrics see it: per frame, the ground-truth ids and
/// tracker ids (relabelled to `0..num_ids` in increasing order of the original ids) and their IoU matrix.
#[derive(Debug, Clone, Default)]
pub struct EvalSeq {
    /// Number of frames (TrackEval's `num_timesteps`).
    pub num_timesteps: usize,
    /// Distinct ground-truth ids that count.
    pub num_gt_ids: usize,
    /// Distinct tracker ids kept.
    pub num_tracker_ids: usize,
    /// Ground-truth boxes that count.
    pub num_gt_dets: usize,
    /// Tracker boxes kept.
    pub num_tracker_dets: usize,
    gt_ids: Vec<u32>,
    gt_start: Vec<usize>,
    tr_ids: Vec<u32>,
    tr_start: Vec<usize>,
    sim: Vec<f64>,
    sim_start: Vec<usize>,
}

/// One frame of an [`EvalSeq`].
#[derive(Debug, Clone, Copy)]
pub struct FrameData<'a> {
    /// Ground-truth ids (relabelled) in file order.
    pub gt_ids: &'a [u32],
    /// Tracker ids (relabelled) in file order.
    pub tracker_ids: &'a [u32],
    /// IoU, row-major `gt_ids.len() x tracker_ids.len()`.
    pub similarity: &'a [f64],
}

impl EvalSeq {
    /// Frame `t` (0-based timestep).
    #[inline]
    pub fn frame(&self, t: usize) -> FrameData<'_> {
        FrameData {
            gt_ids: &self.gt_ids[self.gt_start[t]..self.gt_start[t + 1]],
            tracker_ids: &self.tr_ids[self.tr_start[t]..self.tr_start[t + 1]],
            similarity: &self.sim[self.sim_start[t]..self.sim_start[t + 1]],
        }
    }

    /// All frames in order.
    pub fn frames(&self) -> impl Iterator<Item = FrameData<'_>> + '_ {
        (0..self.num_timesteps).map(|t| self.frame(t))
    }

    /// Builds a sequence from per-frame data with original (any) ids; relabels them as TrackEval does.
    /// Used by the benchmark readers.
    pub(crate) fn builder(num_timesteps: usize) -> EvalSeqBuilder {
        EvalSeqBuilder {
            seq: EvalSeq {
                num_timesteps,
                gt_start: vec![0],
                tr_start: vec![0],
                sim_start: vec![0],
                ..Default::default()
            },
            gt_raw: Vec::new(),
            tr_raw: Vec::new(),
        }
    }

    /// Computes the chosen metrics on this sequence.
    pub fn evaluate(&self, metrics: MetricSet) -> MotMetrics {
        MotMetrics {
            hota: metrics.hota.then(|| hota::eval_sequence(self)),
            clear: metrics.clear.then(|| clear::eval_sequence(self)),
            identity: metrics.identity.then(|| identity::eval_sequence(self)),
            count: count::eval_sequence(self),
        }
    }
}

/// Accumulates the frames of an [`EvalSeq`] with raw ids; [`EvalSeqBuilder::finish`] relabels.
pub(crate) struct EvalSeqBuilder {
    seq: EvalSeq,
    gt_raw: Vec<i64>,
    tr_raw: Vec<i64>,
}

impl EvalSeqBuilder {
    /// Appends one frame: raw ids and the row-major similarity of the kept boxes.
    pub(crate) fn push_frame(
        &mut self,
        gt_ids: &[i64],
        tr_ids: &[i64],
        sim: impl IntoIterator<Item = f64>,
    ) {
        self.gt_raw.extend_from_slice(gt_ids);
        self.tr_raw.extend_from_slice(tr_ids);
        self.seq.sim.extend(sim);
        self.seq.gt_start.push(self.gt_raw.len());
        self.seq.tr_start.push(self.tr_raw.len());
        self.seq.sim_start.push(self.seq.sim.len());
        debug_assert_eq!(
            self.seq.sim_start[self.seq.sim_start.len() - 1]
                - self.seq.sim_start[self.seq.sim_start.len() - 2],
            gt_ids.len() * tr_ids.len()
        );
    }

    pub(crate) fn finish(mut self) -> EvalSeq {
        let (gt, ngt) = relabel(&self.gt_raw);
        let (tr, ntr) = relabel(&self.tr_raw);
        self.seq.num_gt_dets = gt.len();
        self.seq.num_tracker_dets = tr.len();
        self.seq.gt_ids = gt;
        self.seq.tr_ids = tr;
        self.seq.num_gt_ids = ngt;
        self.seq.num_tracker_ids = ntr;
        debug_assert_eq!(self.seq.gt_start.len(), self.seq.num_timesteps + 1);
        self.seq
    }
}

/// Maps ids to their rank among the distinct ids (TrackEval's `np.unique` relabelling).
fn relabel(raw: &[i64]) -> (Vec<u32>, usize) {
    let mut uniq: Vec<i64> = raw.to_vec();
    uniq.sort_unstable();
    uniq.dedup();
    let ids = raw
        .iter()
        .map(|id| uniq.binary_search(id).unwrap() as u32)
        .collect();
    (ids, uniq.len())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iou_matches_trackeval_formula() {
        let a = BBox::from_tlwh(0.0, 0.0, 10.0, 10.0);
        let b = BBox::from_tlwh(5.0, 5.0, 10.0, 10.0);
        assert_eq!(box_iou(&a, &b), 25.0 / 175.0);
        // Degenerate boxes give 0, not NaN.
        let z = BBox::from_tlwh(1.0, 1.0, 0.0, 0.0);
        assert_eq!(box_iou(&z, &z), 0.0);
        assert_eq!(box_ioa(&b, &a), 0.25);
    }

    #[test]
    fn metric_set_parse() {
        assert_eq!(
            MetricSet::parse("hota,count").unwrap(),
            MetricSet {
                hota: true,
                clear: false,
                identity: false
            }
        );
        assert!(MetricSet::parse("mota").is_err());
    }
}
