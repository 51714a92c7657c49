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

use super::{IdCounter, SortAssociation, Tracker};
use crate::geometry::BBox;
use crate::motion::SortKalman;
use crate::trackers::params::SortParams;
use crate::types::{Detection, Track, TrackState};

/// A SORT-family track's counters (`KalmanBoxTracker`'s), shared by SORT and OC-SORT: when it is
/// reported and when it is deleted follow from them.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub(crate) struct TrackLife {
    pub(crate) id: u64,
    pub(crate) time_since_update: u32,
    pub(crate) hits: u32,
    pub(crate) hit_streak: u32,
    pub(crate) age: u32,
    /// Score and class of the latest detection (the birth detection until the first match).
    pub(crate) score: f64,
    pub(crate) class: i32,
    /// The detection (index in this frame's input) that started or updated the track this frame.
    pub(crate) det_index: Option<u32>,
}

impl TrackLife {
    /// A track just born from detection `det_index` of this frame.
    pub(crate) fn new(id: u64, score: f64, class: i32, det_index: usize) -> Self {
        TrackLife {
            id,
            time_since_update: 0,
            hits: 0,
            hit_streak: 0,
            age: 0,
            score,
            class,
            det_index: Some(det_index as u32),
        }
    }

    /// `predict`'s counters: one frame older; a frame without a match ends the hit streak.
    pub(crate) fn predicted(&mut self) {
        self.age += 1;
        if self.time_since_update > 0 {
            self.hit_streak = 0;
        }
        self.time_since_update += 1;
        self.det_index = None;
    }

    /// `update`'s counters, with the matched detection's score, class and index.
    pub(crate) fn matched(&mut self, score: f64, class: i32, det_index: usize) {
        self.time_since_update = 0;
        self.hits += 1;
        self.hit_streak += 1;
        self.score = score;
        self.class = class;
        self.det_index = Some(det_index as u32);
    }

    /// Whether the track is reported in frame `frame_count` of the run: matched in it, and matched in
    /// `min_hits` consecutive frames or within the run's first `min_hits` frames.
    pub(crate) fn reported(&self, min_hits: u32, frame_count: u32) -> bool {
        self.time_since_update < 1 && (self.hit_streak >= min_hits || frame_count <= min_hits)
    }

    /// The reported track, with its box.
    pub(crate) fn track(&self, bbox: BBox) -> Track {
        Track {
            id: self.id,
            bbox,
            score: self.score,
            class: self.class,
            state: TrackState::Tracked,
            age: self.age,
            hits: self.hits,
            time_since_update: self.time_since_update,
            det_index: self.det_index,
        }
    }
}

#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
struct SortTrack {
    kf: SortKalman,
    life: TrackLife,
}

/// The SORT tracker.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Sort {
    params: SortParams,
    tracks: Vec<SortTrack>,
    frame_count: u32,
    ids: IdCounter,
    // Per-frame buffers, reused.
    #[serde(skip)]
    det_boxes: Vec<BBox>,
    #[serde(skip)]
    trk_boxes: Vec<BBox>,
    #[serde(skip)]
    association: SortAssociation,
    #[serde(skip)]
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
            association: SortAssociation::default(),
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
            t.kf.predict_track();
            t.life.predicted();
            let b = t.kf.bbox();
            !(b.x1.is_nan() || b.y1.is_nan() || b.x2.is_nan() || b.y2.is_nan())
        });
        self.trk_boxes.clear();
        self.trk_boxes
            .extend(self.tracks.iter().map(|t| t.kf.bbox()));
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

        // Step 2: associate detections to predicted tracks by IoU (`associate_detections_to_trackers`).
        self.det_boxes.clear();
        self.det_boxes.extend(detections.iter().map(|d| d.bbox));
        let a = &mut self.association;
        a.associate(
            &self.det_boxes,
            &self.trk_boxes,
            self.params.iou_threshold,
            |_, _| 0.0,
        );

        // Step 3: update matched tracks with their detections.
        for &(d, t) in &a.matches {
            let trk = &mut self.tracks[t];
            trk.kf.update(&detections[d].bbox);
            trk.life
                .matched(detections[d].score, detections[d].class, d);
        }

        // Step 4: start a track for each unmatched detection, in the original's order (which decides the
        // identities).
        for &d in &a.unmatched_dets {
            let det = &detections[d];
            self.tracks.push(SortTrack {
                kf: SortKalman::new(&det.bbox),
                life: TrackLife::new(self.ids.next_id(), det.score, det.class, d),
            });
        }

        // Step 5: report confirmed tracks (newest first, as the original), delete the stale ones.
        self.output.clear();
        let (min_hits, max_age) = (self.params.min_hits, self.params.max_age);
        for t in self.tracks.iter().rev() {
            if t.life.reported(min_hits, self.frame_count) {
                self.output.push(t.life.track(t.kf.bbox()));
            }
        }
        self.tracks.retain(|t| t.life.time_since_update <= max_age);
        &self.output
    }

    fn reset(&mut self) {
        self.tracks.clear();
        self.frame_count = 0;
        self.ids.reset();
        self.output.clear();
    }
}
