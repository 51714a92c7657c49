//! DeepSORT (Wojke, Bewley, Paulus 2017: "Simple online and realtime tracking with a deep association
//! metric") as nwojke/deep_sort runs it, and StrongSORT (Du et al. 2023) as dyhBUPT/StrongSORT runs it: the
//! same tracker with four options (EMA, NSA, MC, woC), so one type, [`DeepSort`].
//!
//! One frame ([`DeepSort::update`]), in the order of `deep_sort_app.py`'s frame callback and
//! `deep_sort/tracker.py`:
//!
//! 1. **Detections** ([`DetectionFilter`]): boxes lower than `min_detection_height` and scores below
//!    `min_confidence` are dropped, then non-maximum suppression by `nms_max_overlap` orders the rest by
//!    descending score (the original's `non_max_suppression`).
//! 2. **Predict** every track with the 8-state Kalman filter ([`XyahKalman`]).
//! 3. **Appearance matching** of the confirmed tracks: the cost is each track's smallest cosine distance
//!    from the detection to its gallery ([`Gallery`], `nn_budget` samples), entries whose Mahalanobis
//!    distance exceeds the chi-square 0.95 quantile with 4 degrees of freedom set to `1e5`, costs above
//!    `max_cosine_distance` refused. DeepSORT runs it as a *matching cascade*: tracks missed for 1 frame
//!    first, then 2, ... up to `max_age`, each level on the detections left over; StrongSORT's woC matches
//!    all confirmed tracks at once. StrongSORT's MC blends the cost with the Mahalanobis distance, and the
//!    thesis option `lambda` is the paper's weighted sum.
//! 4. **IoU matching** of the unconfirmed tracks and the confirmed ones missed for exactly one frame against
//!    the detections left, cost `1 - IoU` limited by `max_iou_distance`.
//! 5. **Track management**: matched tracks are updated (StrongSORT's NSA scales the measurement noise by
//!    `1 - confidence`) and keep the detection's feature (DeepSORT: into the gallery; StrongSORT's EMA:
//!    into a moving average); a tentative track that misses is deleted, a confirmed one after `max_age`
//!    misses; every detection left starts a tentative track, confirmed after `n_init` matches.
//! 6. **Output**: the confirmed tracks updated this frame or the frame before (`time_since_update <= 1`),
//!    as the Kalman state's box, in track-list order (what `deep_sort_app.py` writes).
//!
//! Exactness: the assignments are SciPy's `linear_sum_assignment` ([`Lsap`], DeepSORT) or scikit-learn
//! 0.19.2's Hungarian solver ([`Munkres`], StrongSORT), with their tie-breaking; the lists of unmatched
//! tracks keep the order Python's `set` gives them ([`py_set_difference`]), because that order becomes the
//! row order of the IoU matching. DeepSORT's features are float32 and StrongSORT's float64, as there
//! ([`Precision`]).
//!
//! ```
//! use kestrel::trackers::{DeepSort, DeepSortParams, Tracker};
//! use kestrel::{BBox, Detection};
//! let mut t = DeepSort::new(DeepSortParams::default());
//! for f in 0..4 {
//!     let mut d = Detection::new(BBox::from_tlwh(100.0 + f as f64, 50.0, 40.0, 100.0), 0.9);
//!     d.embedding = Some(vec![1.0, 0.5, 0.25]);
//!     let tracks = t.update(&[d]);
//!     // Confirmed on its third match (n_init = 3).
//!     assert_eq!(tracks.len(), usize::from(f >= 2));
//! }
//! ```

use super::Tracker;
use super::appearance::{Gallery, Precision, Query, ema_update, normalized_f64, normalized_query};
use super::params::{DeepSortParams, StrongSortParams};
use crate::BBox;
use crate::assignment::lsap::Lsap;
use crate::assignment::munkres::Munkres;
use crate::geometry::Matrix;
use crate::motion::{CHI2INV95, XyahKalman, XyahState};
use crate::types::{Detection, Track, TrackState};

/// The cost DeepSORT gives gated (impossible) pairs (`INFTY_COST`).
const INFTY_COST: f64 = 1e5;

/// The detection step of `deep_sort_app.py`: height and confidence filters, then non-maximum suppression.
/// The one place this is done, for the tracker and for deciding which crops need an embedding
/// (`kestrel track` embeds only the survivors).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DetectionFilter {
    /// `min_confidence`.
    pub min_confidence: f64,
    /// `min_detection_height`.
    pub min_detection_height: f64,
    /// `nms_max_overlap`.
    pub nms_max_overlap: f64,
}

impl DetectionFilter {
    /// Indices of the detections the tracker sees, in the order it sees them (descending score; among
    /// equal scores the later detection first, as NumPy's small-array `argsort` leaves them).
    ///
    /// ```
    /// use kestrel::trackers::deepsort::DetectionFilter;
    /// use kestrel::{BBox, Detection};
    /// let f = DetectionFilter { min_confidence: 0.5, min_detection_height: 20.0, nms_max_overlap: 0.5 };
    /// let d = [
    ///     Detection::new(BBox::from_tlwh(0.0, 0.0, 10.0, 40.0), 0.6),
    ///     Detection::new(BBox::from_tlwh(1.0, 0.0, 10.0, 40.0), 0.9), // covers most of the first
    ///     Detection::new(BBox::from_tlwh(50.0, 0.0, 10.0, 10.0), 0.9), // too low
    ///     Detection::new(BBox::from_tlwh(90.0, 0.0, 10.0, 40.0), 0.4), // below min_confidence
    ///     Detection::new(BBox::from_tlwh(70.0, 0.0, 10.0, 40.0), 0.7),
    /// ];
    /// assert_eq!(f.survivors(&d), [1, 4]);
    /// ```
    pub fn survivors(&self, dets: &[Detection]) -> Vec<usize> {
        let mut kept = Vec::new();
        self.survivors_into(dets, &mut kept);
        kept
    }

    /// [`DetectionFilter::survivors`] into a reused buffer.
    pub fn survivors_into(&self, dets: &[Detection], out: &mut Vec<usize>) {
        out.clear();
        let cand: Vec<usize> = (0..dets.len())
            .filter(|&i| {
                let [_, _, _, h] = dets[i].bbox.tlwh();
                (h >= self.min_detection_height || h.is_nan())
                    && dets[i].score >= self.min_confidence
            })
            .collect();
        // application_util/preprocessing.py: boxes as x1, y1, x2 = x + w, y2 = y + h, +1-pixel areas; the
        // highest score is kept, boxes overlapping it by more than the limit (of their own area) dropped.
        let tlwh: Vec<[f64; 4]> = cand.iter().map(|&i| dets[i].bbox.tlwh()).collect();
        let corner = |k: usize| {
            let [x, y, w, h] = tlwh[k];
            (x, y, w + x, h + y)
        };
        let area = |k: usize| {
            let (x1, y1, x2, y2) = corner(k);
            (x2 - x1 + 1.0) * (y2 - y1 + 1.0)
        };
        let mut idxs: Vec<usize> = (0..cand.len()).collect();
        idxs.sort_by(|&a, &b| dets[cand[a]].score.total_cmp(&dets[cand[b]].score));
        while let Some(&i) = idxs.last() {
            out.push(cand[i]);
            idxs.pop();
            let (ix1, iy1, ix2, iy2) = corner(i);
            idxs.retain(|&k| {
                let (x1, y1, x2, y2) = corner(k);
                let w = (ix2.min(x2) - ix1.max(x1) + 1.0).max(0.0);
                let h = (iy2.min(y2) - iy1.max(y1) + 1.0).max(0.0);
                {
                    // Kept unless the overlap is over the limit (a NaN overlap is kept, as by np.where).
                    let overlap = (w * h) / area(k);
                    overlap <= self.nms_max_overlap || overlap.is_nan()
                }
            });
        }
    }
}

/// The settings of one [`DeepSort`], from [`DeepSortParams`] or [`StrongSortParams`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DeepSortSettings {
    /// The detection step.
    pub filter: DetectionFilter,
    /// Appearance matching limit.
    pub max_cosine_distance: f64,
    /// Gallery size per track (`None`: unlimited).
    pub nn_budget: Option<usize>,
    /// IoU matching limit (1 - IoU).
    pub max_iou_distance: f64,
    /// Misses a confirmed track survives; the cascade depth.
    pub max_age: u32,
    /// Matches to confirmation.
    pub n_init: u32,
    /// The thesis's weight of the Mahalanobis distance (0: cosine only).
    pub lambda: f64,
    /// StrongSORT's EMA weight of the old feature (`None`: DeepSORT's gallery of raw features).
    pub ema_alpha: Option<f64>,
    /// StrongSORT's NSA Kalman update.
    pub nsa: bool,
    /// StrongSORT's MC weight of the cosine distance (`None`: no blending).
    pub mc_lambda: Option<f64>,
    /// DeepSORT's matching cascade (`false`: StrongSORT's woC).
    pub cascade: bool,
    /// Which solver's tie-breaking to reproduce.
    pub solver: Solver,
    /// The arithmetic of the features.
    pub precision: Precision,
}

/// Which assignment solver's choices to reproduce.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Solver {
    /// `scipy.optimize.linear_sum_assignment` (nwojke/deep_sort).
    Scipy,
    /// scikit-learn 0.19.2's `linear_assignment` (dyhBUPT/StrongSORT).
    Sklearn0192,
}

impl From<&DeepSortParams> for DeepSortSettings {
    fn from(p: &DeepSortParams) -> Self {
        DeepSortSettings {
            filter: DetectionFilter {
                min_confidence: p.min_confidence,
                min_detection_height: p.min_detection_height,
                nms_max_overlap: p.nms_max_overlap,
            },
            max_cosine_distance: p.max_cosine_distance,
            nn_budget: (p.nn_budget > 0).then_some(p.nn_budget as usize),
            max_iou_distance: p.max_iou_distance,
            max_age: p.max_age,
            n_init: p.n_init,
            lambda: p.lambda,
            ema_alpha: None,
            nsa: false,
            mc_lambda: None,
            cascade: true,
            solver: Solver::Scipy,
            precision: Precision::F32,
        }
    }
}

impl From<&StrongSortParams> for DeepSortSettings {
    fn from(p: &StrongSortParams) -> Self {
        DeepSortSettings {
            filter: DetectionFilter {
                min_confidence: p.min_confidence,
                min_detection_height: p.min_detection_height,
                nms_max_overlap: p.nms_max_overlap,
            },
            max_cosine_distance: p.max_cosine_distance,
            nn_budget: (p.nn_budget > 0).then_some(p.nn_budget as usize),
            max_iou_distance: p.max_iou_distance,
            max_age: p.max_age,
            n_init: p.n_init,
            lambda: 0.0,
            ema_alpha: p.ema.then_some(p.ema_alpha),
            nsa: p.nsa,
            mc_lambda: p.mc.then_some(p.mc_lambda),
            cascade: !p.woc,
            solver: if p.scipy_assignment {
                Solver::Scipy
            } else {
                Solver::Sklearn0192
            },
            precision: Precision::F64,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
enum State {
    Tentative,
    Confirmed,
    Deleted,
}

/// One track (`deep_sort/track.py`).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
struct DsTrack {
    id: u64,
    kf: XyahState,
    hits: u32,
    age: u32,
    time_since_update: u32,
    state: State,
    /// `track.features`: unit features not yet handed to the gallery (DeepSORT), or the one smoothed
    /// feature (EMA).
    features: Vec<Query>,
    /// The metric's samples of this target (held only while confirmed).
    gallery: Gallery,
    score: f64,
    /// The detection (index in this frame's input) that started or updated the track this frame.
    det_index: Option<u32>,
}

impl DsTrack {
    /// `to_tlwh()`: `(x - a h / 2, y - h / 2, a h, h)` of the state.
    fn tlwh(&self) -> [f64; 4] {
        let m = &self.kf.mean;
        let w = m[2] * m[3];
        let h = m[3];
        [m[0] - w / 2.0, m[1] - h / 2.0, w, h]
    }
}

/// A detection as the tracker holds it for a frame.
#[derive(Debug, Clone)]
struct Det {
    tlwh: [f64; 4],
    xyah: [f64; 4],
    score: f64,
    /// The unit feature (`None` without an embedding: such a detection is never matched by appearance).
    feature: Option<Query>,
    /// Position in the frame's input.
    index: u32,
}

/// Which cost [`DeepSort::min_cost_matching`] builds.
#[derive(Clone, Copy)]
enum Metric {
    Appearance,
    Iou,
}

/// DeepSORT / StrongSORT (see the module documentation).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct DeepSort {
    s: DeepSortSettings,
    kf: XyahKalman,
    tracks: Vec<DsTrack>,
    next_id: u64,
    #[serde(skip)]
    dets: Vec<Det>,
    #[serde(skip)]
    kept: Vec<usize>,
    #[serde(skip)]
    cost: Matrix,
    #[serde(skip)]
    lsap: Lsap,
    #[serde(skip)]
    munkres: Munkres,
    /// Per row of the appearance cost: the Mahalanobis distance to each detection, the columns inside the
    /// gate, and their nearest gallery distances.
    #[serde(skip)]
    row_maha: Vec<f64>,
    #[serde(skip)]
    row_inside: Vec<usize>,
    #[serde(skip)]
    row_cos: Vec<f64>,
    #[serde(skip)]
    pairs: Vec<(usize, usize)>,
    #[serde(skip)]
    out: Vec<Track>,
}

impl DeepSort {
    /// DeepSORT with `params`.
    pub fn new(params: DeepSortParams) -> Self {
        Self::with_settings(DeepSortSettings::from(&params))
    }

    /// StrongSORT with `params`.
    pub fn strongsort(params: StrongSortParams) -> Self {
        Self::with_settings(DeepSortSettings::from(&params))
    }

    /// A tracker with explicit settings.
    pub fn with_settings(s: DeepSortSettings) -> Self {
        DeepSort {
            s,
            kf: XyahKalman::new(),
            tracks: Vec::new(),
            next_id: 1,
            dets: Vec::new(),
            kept: Vec::new(),
            cost: Matrix::default(),
            lsap: Lsap::new(),
            munkres: Munkres::new(),
            row_maha: Vec::new(),
            row_inside: Vec::new(),
            row_cos: Vec::new(),
            pairs: Vec::new(),
            out: Vec::new(),
        }
    }

    /// The settings.
    pub fn settings(&self) -> &DeepSortSettings {
        &self.s
    }

    /// Solves `self.cost` with the configured solver into `self.pairs` (row-sorted).
    fn solve(&mut self) {
        let (r, c) = (self.cost.rows(), self.cost.cols());
        let pairs = match self.s.solver {
            Solver::Scipy => self.lsap.solve(r, c, self.cost.as_slice()),
            Solver::Sklearn0192 => self.munkres.solve(r, c, self.cost.as_slice()),
        };
        self.pairs.clear();
        // Every entry is finite (gated entries are capped below), so both solvers answer.
        self.pairs
            .extend_from_slice(pairs.expect("finite cost matrix"));
    }

    /// The gated appearance cost (`gated_metric`) of `tracks x dets` into `self.cost`.
    fn appearance_cost(&mut self, track_idx: &[usize], det_idx: &[usize]) {
        let chi2 = CHI2INV95[4];
        // Without MC every distance above `max_cosine_distance` gives the same cost (clipped to the limit
        // in `min_cost_matching`, or infinite in eq. 5), so distances beyond it need not be exact; MC
        // mixes the distance itself into the cost.
        let limit = if self.s.mc_lambda.is_some() {
            f64::INFINITY
        } else {
            self.s.max_cosine_distance
        };
        self.cost.reset(track_idx.len(), det_idx.len(), 0.0);
        let (maha, inside, cos) = (&mut self.row_maha, &mut self.row_inside, &mut self.row_cos);
        for (row, &t) in track_idx.iter().enumerate() {
            let track = &self.tracks[t];
            maha.clear();
            inside.clear();
            let gate = self.kf.gate(&track.kf);
            for (col, &d) in det_idx.iter().enumerate() {
                let det = &self.dets[d];
                let m = gate.distance(&det.xyah);
                maha.push(m);
                // The original computes every distance and then gates; a gated entry's distance is never
                // read below, so only the detections inside the gate are compared with the gallery.
                if m <= chi2 && det.feature.is_some() {
                    inside.push(col);
                }
            }
            cos.clear();
            cos.resize(inside.len(), 0.0);
            let dets = &self.dets;
            // `inside` holds only detections with a feature: one query per entry of `cos`.
            let feature = |col: &usize| dets[det_idx[*col]].feature.as_ref();
            track.gallery.nearest_each_within(
                inside.iter().filter_map(feature),
                self.s.precision,
                limit,
                cos,
            );
            let mut next = inside.iter().zip(cos.iter()).peekable();
            for (col, &maha) in maha.iter().enumerate() {
                let cos = match next.peek() {
                    Some(&(&c, &d)) if c == col => {
                        next.next();
                        d
                    }
                    _ => INFTY_COST,
                };
                let gated = if maha > chi2 { INFTY_COST } else { cos };
                let c = if let Some(l) = self.s.mc_lambda {
                    // StrongSORT's MC, after the gate (gated entries stay far above the limit).
                    l * gated + (1.0 - l) * maha
                } else if self.s.lambda > 0.0 {
                    // DeepSORT paper eq. 5: admissible only inside both gates.
                    if maha > chi2 || cos > self.s.max_cosine_distance {
                        INFTY_COST
                    } else {
                        self.s.lambda * maha + (1.0 - self.s.lambda) * cos
                    }
                } else {
                    gated
                };
                self.cost.set(row, col, c);
            }
        }
    }

    /// `1 - IoU` of the tracks' boxes and the detections (`iou_matching.iou_cost`).
    fn iou_cost(&mut self, track_idx: &[usize], det_idx: &[usize]) {
        self.cost.reset(track_idx.len(), det_idx.len(), 0.0);
        for (row, &t) in track_idx.iter().enumerate() {
            let track = &self.tracks[t];
            if track.time_since_update > 1 {
                self.cost.row_mut(row).fill(INFTY_COST);
                continue;
            }
            let [bx, by, bw, bh] = track.tlwh();
            let (bx2, by2) = (bx + bw, by + bh);
            let area_b = bw * bh;
            for (col, &d) in det_idx.iter().enumerate() {
                let [cx, cy, cw, ch] = self.dets[d].tlwh;
                let (cx2, cy2) = (cx + cw, cy + ch);
                let w = (bx2.min(cx2) - bx.max(cx)).max(0.0);
                let h = (by2.min(cy2) - by.max(cy)).max(0.0);
                let inter = w * h;
                let iou = inter / (area_b + cw * ch - inter);
                self.cost.set(row, col, 1.0 - iou);
            }
        }
    }

    /// `linear_assignment.min_cost_matching`: matches appended to `matches`; returns the unmatched track
    /// and detection lists in the original's order (never-assigned rows / columns in input order, then
    /// assigned pairs over the limit in row order).
    fn min_cost_matching(
        &mut self,
        metric: Metric,
        max_distance: f64,
        track_idx: &[usize],
        det_idx: &[usize],
        matches: &mut Vec<(usize, usize)>,
    ) -> (Vec<usize>, Vec<usize>) {
        if track_idx.is_empty() || det_idx.is_empty() {
            return (track_idx.to_vec(), det_idx.to_vec());
        }
        match metric {
            Metric::Appearance => self.appearance_cost(track_idx, det_idx),
            Metric::Iou => self.iou_cost(track_idx, det_idx),
        }
        for c in self.cost.as_mut_slice() {
            if *c > max_distance {
                *c = max_distance + 1e-5;
            }
        }
        self.solve();
        let mut row_used = vec![false; track_idx.len()];
        let mut col_used = vec![false; det_idx.len()];
        for &(r, c) in &self.pairs {
            row_used[r] = true;
            col_used[c] = true;
        }
        let mut unmatched_dets: Vec<usize> = (0..det_idx.len())
            .filter(|&c| !col_used[c])
            .map(|c| det_idx[c])
            .collect();
        let mut unmatched_tracks: Vec<usize> = (0..track_idx.len())
            .filter(|&r| !row_used[r])
            .map(|r| track_idx[r])
            .collect();
        for &(r, c) in &self.pairs {
            if self.cost.get(r, c) > max_distance {
                unmatched_tracks.push(track_idx[r]);
                unmatched_dets.push(det_idx[c]);
            } else {
                matches.push((track_idx[r], det_idx[c]));
            }
        }
        (unmatched_tracks, unmatched_dets)
    }

    /// `Tracker._match`: the appearance matching (cascade or woC), then the IoU matching.
    fn associate(&mut self) -> (Vec<(usize, usize)>, Vec<usize>, Vec<usize>) {
        let confirmed: Vec<usize> = (0..self.tracks.len())
            .filter(|&i| self.tracks[i].state == State::Confirmed)
            .collect();
        let unconfirmed: Vec<usize> = (0..self.tracks.len())
            .filter(|&i| self.tracks[i].state != State::Confirmed)
            .collect();
        let max_app = if self.s.lambda > 0.0 && self.s.mc_lambda.is_none() {
            self.s.lambda * CHI2INV95[4] + (1.0 - self.s.lambda) * self.s.max_cosine_distance
        } else {
            self.s.max_cosine_distance
        };
        // matching_cascade
        let mut matches_a = Vec::new();
        let mut unmatched_dets: Vec<usize> = (0..self.dets.len()).collect();
        if self.s.cascade {
            for level in 0..self.s.max_age {
                if unmatched_dets.is_empty() {
                    break;
                }
                let level_tracks: Vec<usize> = confirmed
                    .iter()
                    .copied()
                    .filter(|&k| self.tracks[k].time_since_update == 1 + level)
                    .collect();
                if level_tracks.is_empty() {
                    continue;
                }
                let (_, left) = self.min_cost_matching(
                    Metric::Appearance,
                    max_app,
                    &level_tracks,
                    &unmatched_dets,
                    &mut matches_a,
                );
                unmatched_dets = left;
            }
        } else {
            let (_, left) = self.min_cost_matching(
                Metric::Appearance,
                max_app,
                &confirmed,
                &unmatched_dets,
                &mut matches_a,
            );
            unmatched_dets = left;
        }
        let matched: Vec<usize> = matches_a.iter().map(|m| m.0).collect();
        let unmatched_a = py_set_difference(&confirmed, &matched);
        // The IoU matching: unconfirmed tracks, then the cascade's leftovers missed for one frame.
        let mut candidates = unconfirmed;
        candidates.extend(
            unmatched_a
                .iter()
                .copied()
                .filter(|&k| self.tracks[k].time_since_update == 1),
        );
        let mut unmatched_tracks: Vec<usize> = unmatched_a
            .into_iter()
            .filter(|&k| self.tracks[k].time_since_update != 1)
            .collect();
        let mut matches = matches_a;
        let (unmatched_b, unmatched_dets) = self.min_cost_matching(
            Metric::Iou,
            self.s.max_iou_distance,
            &candidates,
            &unmatched_dets,
            &mut matches,
        );
        // Each unmatched track is marked missed once; the order does not matter.
        unmatched_tracks.extend(unmatched_b);
        unmatched_tracks.sort_unstable();
        unmatched_tracks.dedup();
        (matches, unmatched_tracks, unmatched_dets)
    }
}

impl Tracker for DeepSort {
    fn update(&mut self, detections: &[Detection]) -> &[Track] {
        // The app's detection step.
        let mut kept = std::mem::take(&mut self.kept);
        self.s.filter.survivors_into(detections, &mut kept);
        self.dets.clear();
        for &i in &kept {
            let d = &detections[i];
            let tlwh = d.bbox.tlwh();
            let [x, y, w, h] = tlwh;
            // Detection.to_xyah: centre = top-left + size / 2, aspect = w / h.
            let xyah = [x + w / 2.0, y + h / 2.0, w / h, h];
            self.dets.push(Det {
                tlwh,
                xyah,
                score: d.score,
                feature: d
                    .embedding
                    .as_deref()
                    .map(|e| normalized_query(e, self.s.precision)),
                index: i as u32,
            });
        }
        self.kept = kept;

        // tracker.predict()
        for t in &mut self.tracks {
            self.kf.predict(&mut t.kf);
            t.age += 1;
            t.time_since_update += 1;
            t.det_index = None;
        }

        // tracker.update()
        let (matches, unmatched_tracks, unmatched_dets) = self.associate();
        for &(ti, di) in &matches {
            let det = &self.dets[di];
            let t = &mut self.tracks[ti];
            if self.s.nsa {
                self.kf.update_scaled(&mut t.kf, &det.xyah, 1.0 - det.score);
            } else {
                self.kf.update(&mut t.kf, &det.xyah);
            }
            if let Some(f) = &det.feature {
                match self.s.ema_alpha {
                    Some(alpha) => match t.features.last_mut() {
                        Some(smooth) => {
                            let mut v = smooth.values().to_vec();
                            ema_update(&mut v, f.values(), alpha);
                            *smooth = Query::new(v);
                        }
                        None => t.features.push(f.clone()),
                    },
                    None => t.features.push(f.clone()),
                }
            }
            t.score = det.score;
            t.det_index = Some(det.index);
            t.hits += 1;
            t.time_since_update = 0;
            if t.state == State::Tentative && t.hits >= self.s.n_init {
                t.state = State::Confirmed;
            }
        }
        for &ti in &unmatched_tracks {
            let t = &mut self.tracks[ti];
            if t.state == State::Tentative || t.time_since_update > self.s.max_age {
                t.state = State::Deleted;
            }
        }
        for &di in &unmatched_dets {
            let det = &self.dets[di];
            self.tracks.push(DsTrack {
                id: self.next_id,
                kf: self.kf.initiate(det.xyah),
                hits: 1,
                age: 1,
                time_since_update: 0,
                state: State::Tentative,
                features: det.feature.iter().cloned().collect(),
                gallery: Gallery::new(self.s.nn_budget),
                score: det.score,
                det_index: Some(det.index),
            });
            self.next_id += 1;
        }
        self.tracks.retain(|t| t.state != State::Deleted);

        // metric.partial_fit: confirmed tracks hand their new features to their gallery (with EMA the
        // smoothed feature, again every frame, as the original's list is never emptied).
        for t in &mut self.tracks {
            if t.state != State::Confirmed {
                continue;
            }
            if self.s.ema_alpha.is_some() {
                // `_cosine_distance` normalises the samples again before comparing.
                for f in &t.features {
                    t.gallery.push(normalized_f64(f.values()));
                }
            } else {
                for f in t.features.drain(..) {
                    t.gallery.push_query(f);
                }
            }
        }

        self.out.clear();
        for t in &self.tracks {
            if t.state != State::Confirmed || t.time_since_update > 1 {
                continue;
            }
            let [x, y, w, h] = t.tlwh();
            self.out.push(Track {
                id: t.id,
                bbox: BBox::from_tlwh(x, y, w, h),
                score: t.score,
                class: -1,
                state: TrackState::Tracked,
                age: t.age,
                hits: t.hits,
                time_since_update: t.time_since_update,
                det_index: t.det_index,
            });
        }
        &self.out
    }

    fn reset(&mut self) {
        self.tracks.clear();
        self.next_id = 1;
        self.out.clear();
    }
}

/// `list(set(a) - set(b))` for distinct non-negative integers, in the order CPython 3.11 iterates the
/// result (its hash-table order: `hash(i) == i`, 8 slots to start, linear probing of 9 then perturbation,
/// growth at 3/5 full, and `set_difference`'s two strategies). DeepSORT's matching cascade returns its
/// unmatched tracks this way, and that order is the row order of the IoU matching that follows; with
/// more than 8 tracks it is not ascending (`[3, 9]` comes out as `[9, 3]`).
///
/// ```
/// use kestrel::trackers::deepsort::py_set_difference;
/// assert_eq!(py_set_difference(&[3, 9], &[]), [9, 3]);
/// assert_eq!(py_set_difference(&[0, 1, 2, 3, 9, 12], &[1]), [0, 2, 3, 9, 12]);
/// ```
pub fn py_set_difference(a: &[usize], b: &[usize]) -> Vec<usize> {
    let sa = PySet::from_iter(a.iter().copied());
    let in_b = |k: usize| b.contains(&k);
    let b_len = {
        let mut u = b.to_vec();
        u.sort_unstable();
        u.dedup();
        u.len()
    };
    let result = if (sa.used >> 2) > b_len {
        // set_copy_and_difference: copy (set_merge into an empty set), then discard b's members.
        let mut r = PySet::new();
        r.merge(&sa);
        for slot in r.table.iter_mut() {
            if let Slot::Key(k) = *slot
                && in_b(k)
            {
                *slot = Slot::Dummy;
                r.used -= 1;
            }
        }
        r
    } else {
        let mut r = PySet::new();
        for k in sa.iter() {
            if !in_b(k) {
                r.add(k);
            }
        }
        r
    };
    result.iter().collect()
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Slot {
    Empty,
    Dummy,
    Key(usize),
}

/// The part of CPython 3.11's `setobject.c` that decides iteration order, for small-int keys.
struct PySet {
    table: Vec<Slot>,
    fill: usize,
    used: usize,
}

const LINEAR_PROBES: usize = 9;
const PERTURB_SHIFT: u32 = 5;

impl PySet {
    fn new() -> Self {
        PySet {
            table: vec![Slot::Empty; 8],
            fill: 0,
            used: 0,
        }
    }

    fn from_iter(keys: impl Iterator<Item = usize>) -> Self {
        let mut s = PySet::new();
        for k in keys {
            s.add(k);
        }
        s
    }

    fn mask(&self) -> usize {
        self.table.len() - 1
    }

    fn iter(&self) -> impl Iterator<Item = usize> + '_ {
        self.table.iter().filter_map(|s| match s {
            Slot::Key(k) => Some(*k),
            _ => None,
        })
    }

    /// `set_add_entry`.
    fn add(&mut self, key: usize) {
        let mask = self.mask();
        let mut i = key & mask;
        let mut perturb = key;
        let mut freeslot = None;
        loop {
            let probes = if i + LINEAR_PROBES <= mask {
                LINEAR_PROBES
            } else {
                0
            };
            for j in i..=i + probes {
                match self.table[j] {
                    Slot::Empty => {
                        if let Some(f) = freeslot {
                            self.table[f] = Slot::Key(key);
                            self.used += 1;
                            return;
                        }
                        self.table[j] = Slot::Key(key);
                        self.fill += 1;
                        self.used += 1;
                        if self.fill * 5 >= mask * 3 {
                            let minused = if self.used > 50000 {
                                self.used * 2
                            } else {
                                self.used * 4
                            };
                            self.resize(minused);
                        }
                        return;
                    }
                    Slot::Key(k) if k == key => return,
                    Slot::Dummy => {
                        if freeslot.is_none() {
                            freeslot = Some(j);
                        }
                    }
                    Slot::Key(_) => {}
                }
            }
            perturb >>= PERTURB_SHIFT;
            i = (i * 5 + 1 + perturb) & mask;
        }
    }

    /// `set_insert_clean` into `table`.
    fn insert_clean(table: &mut [Slot], key: usize) {
        let mask = table.len() - 1;
        let mut i = key & mask;
        let mut perturb = key;
        loop {
            if table[i] == Slot::Empty {
                table[i] = Slot::Key(key);
                return;
            }
            if i + LINEAR_PROBES <= mask
                && let Some(slot) = table[i + 1..=i + LINEAR_PROBES]
                    .iter_mut()
                    .find(|s| **s == Slot::Empty)
            {
                *slot = Slot::Key(key);
                return;
            }
            perturb >>= PERTURB_SHIFT;
            i = (i * 5 + 1 + perturb) & mask;
        }
    }

    /// `set_table_resize`: the smallest power of two above `minused` (at least 8), entries re-inserted
    /// in table order.
    fn resize(&mut self, minused: usize) {
        let mut size = 8;
        while size <= minused {
            size <<= 1;
        }
        let old = std::mem::replace(&mut self.table, vec![Slot::Empty; size]);
        for s in old {
            if let Slot::Key(k) = s {
                Self::insert_clean(&mut self.table, k);
            }
        }
        self.fill = self.used;
    }

    /// `set_merge(self, other)` for an empty `self`.
    fn merge(&mut self, other: &PySet) {
        if other.used == 0 {
            return;
        }
        if (self.fill + other.used) * 5 >= self.mask() * 3 {
            self.resize((self.used + other.used) * 2);
        }
        if self.fill == 0 && self.mask() == other.mask() && other.fill == other.used {
            self.table.clone_from(&other.table);
        } else {
            for k in other.iter() {
                Self::insert_clean(&mut self.table, k);
            }
        }
        self.fill = other.used;
        self.used = other.used;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn python_set_order_by_hand() {
        // Table of 8: 9 lands in slot 1, before 3.
        assert_eq!(py_set_difference(&[3, 9], &[]), [9, 3]);
        // Growth: the 5th key fills 5 of 8 (5 * 5 >= 7 * 3) and the table becomes 32 slots; the copy made
        // for the difference has 16, where 33 probes from slot 1 to the free slot 4 and pushes 20 to 5.
        assert_eq!(
            py_set_difference(&[0, 1, 2, 3, 20, 33], &[]),
            [0, 1, 2, 3, 33, 20]
        );
        assert!(py_set_difference(&[1, 2], &[1, 2]).is_empty());
    }

    /// One stationary confirmed track, then two candidates: A 5 px to the right with the track's own
    /// feature (cosine 0, Mahalanobis about 1.7), B exactly at the prediction with another feature
    /// (cosine 1 - 1/sqrt(1.25) = 0.106, Mahalanobis 0). The cosine-only cost (lambda 0) takes A; the
    /// thesis's weighted cost with lambda 0.9 takes B (0.9 * 0 + 0.1 * 0.106 < 0.9 * 1.7 + 0.1 * 0).
    #[test]
    fn lambda_weighs_motion_against_appearance() {
        let det = |x: f64, e: Vec<f32>| {
            let mut d = Detection::new(BBox::from_tlwh(x, 50.0, 40.0, 100.0), 0.9);
            d.embedding = Some(e);
            d
        };
        let first_x = |lambda: f64| {
            let mut t = DeepSort::new(DeepSortParams {
                lambda,
                ..Default::default()
            });
            for _ in 0..3 {
                t.update(&[det(100.0, vec![1.0, 0.0, 0.0])]);
            }
            let tracks = t.update(&[
                det(105.0, vec![1.0, 0.0, 0.0]),
                det(100.0, vec![1.0, 0.5, 0.0]),
            ]);
            let one = tracks
                .iter()
                .find(|tr| tr.id == 1)
                .expect("track 1 reported");
            one.bbox.x1
        };
        let (cosine_only, weighted) = (first_x(0.0), first_x(0.9));
        assert!(cosine_only > 101.0, "took A: {cosine_only}");
        assert!((weighted - 100.0).abs() < 1e-9, "took B: {weighted}");
    }

    #[test]
    fn nms_keeps_everything_at_one_and_orders_by_score() {
        let f = DetectionFilter {
            min_confidence: 0.0,
            min_detection_height: 0.0,
            nms_max_overlap: 1.0,
        };
        let d: Vec<Detection> = [0.5, 0.9, 0.7, 0.7]
            .iter()
            .map(|&s| Detection::new(BBox::from_tlwh(0.0, 0.0, 10.0, 10.0), s))
            .collect();
        // Identical boxes overlap by exactly 1, which is not more than 1; ties: the later first.
        assert_eq!(f.survivors(&d), [1, 3, 2, 0]);
    }
}
