//! SORT: Simple Online and Realtime Tracking (Bewley, Ge, Ott, Ramos, Upcroft, ICIP 2016).
//!
//! Reproduces `abewley/sort` (`sort.py` @ 2236dff) row for row: a [`SortKalman`] per track, IoU between
//! the detections and the predicted tracks, Hungarian-style assignment (`lap.lapjv` on `-IoU`, skipped when
//! the thresholded IoU matrix is already a one-to-one matching), matches below `iou_threshold` rejected, a
//! new track per unmatched detection, deletion after `max_age` frames without a match.
//!
//! A track is reported in a frame when it was matched in that frame and has been matched in `min_hits`
//! consecutive frames, or at any match during the first `min_hits` frames of the run. Its box is the
//! filter's state after the update. Identities start at 1 per `Sort` instance (the original uses a
//! class-level counter that keeps counting across sequences; the rows are the same up to that offset).
//!
//! ```
//! use kestrel::trackers::{Sort, SortParams, Tracker};
//! use kestrel::{BBox, Detection};
//! let mut sort = Sort::new(SortParams::default());
//! let det = |x: f64| vec![Detection::new(BBox::from_tlwh(x, 10.0, 20.0, 40.0), 0.9)];
//! assert_eq!(sort.update(&det(0.0)).len(), 1);   // frames 1..=min_hits: reported at once
//! assert_eq!(sort.update(&det(1.0))[0].id, 1);
//! ```

use super::{IdCounter, Tracker};
use crate::assignment::{Assignment, LapSolver};
use crate::geometry::{BBox, Matrix, PixelConvention, iou_matrix_into};
use crate::motion::SortKalman;
use crate::trackers::params::SortParams;
use crate::types::{Detection, Track, TrackState};

#[derive(Debug, Clone)]
struct SortTrack {
    kf: SortKalman,
    id: u64,
    time_since_update: u32,
    hits: u32,
    hit_streak: u32,
    age: u32,
    score: f64,
    class: i32,
}

/// The SORT tracker.
#[derive(Debug, Clone)]
pub struct Sort {
    params: SortParams,
    tracks: Vec<SortTrack>,
    frame_count: u32,
    ids: IdCounter,
    // Per-frame buffers, reused.
    det_boxes: Vec<BBox>,
    trk_boxes: Vec<BBox>,
    iou: Matrix,
    neg_iou: Matrix,
    solver: LapSolver,
    assignment: Assignment,
    matches: Vec<(usize, usize)>,
    unmatched_dets: Vec<usize>,
    det_matched: Vec<bool>,
    output: Vec<Track>,
}

impl Sort {
    /// A tracker with these parameters.
    pub fn new(params: SortParams) -> Self {
        Sort {
            params,
            tracks: Vec::new(),
            frame_count: 0,
            ids: IdCounter::default(),
            det_boxes: Vec::new(),
            trk_boxes: Vec::new(),
            iou: Matrix::default(),
            neg_iou: Matrix::default(),
            solver: LapSolver::new(),
            assignment: Assignment::default(),
            matches: Vec::new(),
            unmatched_dets: Vec::new(),
            det_matched: Vec::new(),
            output: Vec::new(),
        }
    }

    /// The parameters.
    pub fn params(&self) -> &SortParams {
        &self.params
    }

    /// Predicts every track one frame ahead; drops tracks whose prediction is not a box (NaN), as
    /// `Sort.update` does.
    fn predict_tracks(&mut self) {
        self.tracks.retain_mut(|t| {
            // An area about to become negative stops shrinking (`KalmanBoxTracker.predict`).
            if t.kf.x[6] + t.kf.x[2] <= 0.0 {
                t.kf.x[6] *= 0.0;
            }
            t.kf.predict();
            t.age += 1;
            if t.time_since_update > 0 {
                t.hit_streak = 0;
            }
            t.time_since_update += 1;
            let b = t.kf.bbox();
            !(b.x1.is_nan() || b.y1.is_nan() || b.x2.is_nan() || b.y2.is_nan())
        });
        self.trk_boxes.clear();
        self.trk_boxes
            .extend(self.tracks.iter().map(|t| t.kf.bbox()));
    }

    /// `associate_detections_to_trackers`: fills `matches` (detection, track) and `unmatched_dets` in the
    /// order the original builds them (that order decides the identities of new tracks).
    fn associate(&mut self) {
        self.matches.clear();
        self.unmatched_dets.clear();
        let (nd, nt) = (self.det_boxes.len(), self.trk_boxes.len());
        if nt == 0 {
            self.unmatched_dets.extend(0..nd);
            return;
        }
        iou_matrix_into(
            &self.det_boxes,
            &self.trk_boxes,
            PixelConvention::Continuous,
            &mut self.iou,
        );
        let thr = self.params.iou_threshold;
        if nd > 0 {
            if self.is_one_to_one_above(thr) {
                for d in 0..nd {
                    for t in 0..nt {
                        if self.iou.get(d, t) > thr {
                            self.matches.push((d, t));
                        }
                    }
                }
            } else {
                self.neg_iou.reset(nd, nt, 0.0);
                for (n, &v) in self
                    .neg_iou
                    .as_mut_slice()
                    .iter_mut()
                    .zip(self.iou.as_slice())
                {
                    *n = -v;
                }
                self.solver
                    .solve(&self.neg_iou, f64::INFINITY, &mut self.assignment);
                self.matches.extend_from_slice(&self.assignment.matches);
            }
        }
        self.det_matched.clear();
        self.det_matched.resize(nd, false);
        for &(d, _) in &self.matches {
            self.det_matched[d] = true;
        }
        self.unmatched_dets
            .extend((0..nd).filter(|&d| !self.det_matched[d]));
        // Matches below the threshold are undone; their detections go to the end of the unmatched list.
        let iou = &self.iou;
        let unmatched = &mut self.unmatched_dets;
        self.matches.retain(|&(d, t)| {
            let keep = iou.get(d, t) >= thr;
            if !keep {
                unmatched.push(d);
            }
            keep
        });
    }

    /// Whether `iou > thr` has at most one entry in every row and column and at least one in some row
    /// (numpy: `a.sum(1).max() == 1 and a.sum(0).max() == 1`).
    fn is_one_to_one_above(&self, thr: f64) -> bool {
        let (nd, nt) = (self.iou.rows(), self.iou.cols());
        let mut max_row = 0;
        for d in 0..nd {
            let c = self.iou.row(d).iter().filter(|&&v| v > thr).count();
            max_row = max_row.max(c);
        }
        if max_row != 1 {
            return false;
        }
        for t in 0..nt {
            let c = (0..nd).filter(|&d| self.iou.get(d, t) > thr).count();
            if c > 1 {
                return false;
            }
        }
        true
    }
}

impl Tracker for Sort {
    fn update(&mut self, detections: &[Detection]) -> &[Track] {
        // The (centre, area, aspect) state cannot hold a box without area: such a detection would start
        // a track reported with a NaN box (as in the original). It takes no part; the copy is only made
        // for a frame that has one.
        if detections.iter().any(|d| !d.bbox.is_valid()) {
            let usable: Vec<Detection> = detections
                .iter()
                .filter(|d| d.bbox.is_valid())
                .cloned()
                .collect();
            return self.update(&usable);
        }
        self.frame_count += 1;

        // Step 1: predict the existing tracks' boxes in this frame.
        self.predict_tracks();

        // Step 2: associate detections to predicted tracks by IoU.
        self.det_boxes.clear();
        self.det_boxes.extend(detections.iter().map(|d| d.bbox));
        self.associate();

        // Step 3: update matched tracks with their detections.
        for &(d, t) in &self.matches {
            let trk = &mut self.tracks[t];
            trk.time_since_update = 0;
            trk.hits += 1;
            trk.hit_streak += 1;
            trk.kf.update(&detections[d].bbox);
            trk.score = detections[d].score;
            trk.class = detections[d].class;
        }

        // Step 4: start a track for each unmatched detection.
        for &d in &self.unmatched_dets {
            let det = &detections[d];
            self.tracks.push(SortTrack {
                kf: SortKalman::new(&det.bbox),
                id: self.ids.next_id(),
                time_since_update: 0,
                hits: 0,
                hit_streak: 0,
                age: 0,
                score: det.score,
                class: det.class,
            });
        }

        // Step 5: report confirmed tracks (newest first, as the original), delete the stale ones.
        self.output.clear();
        let (min_hits, max_age) = (self.params.min_hits, self.params.max_age);
        let early = self.frame_count <= min_hits;
        for t in self.tracks.iter().rev() {
            if t.time_since_update < 1 && (t.hit_streak >= min_hits || early) {
                self.output.push(Track {
                    id: t.id,
                    bbox: t.kf.bbox(),
                    score: t.score,
                    class: t.class,
                    state: TrackState::Tracked,
                    age: t.age,
                    hits: t.hits,
                    time_since_update: t.time_since_update,
                });
            }
        }
        self.tracks.retain(|t| t.time_since_update <= max_age);
        &self.output
    }

    fn reset(&mut self) {
        self.tracks.clear();
        self.frame_count = 0;
        self.ids.reset();
        self.output.clear();
    }
}
