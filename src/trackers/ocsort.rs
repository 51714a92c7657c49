//! OC-SORT: Observation-Centric SORT (Cao, Pang, Weng, Khirodkar, Kitani, CVPR 2023).
//!
//! SORT's Kalman filter and IoU association, with the paper's three observation-centric additions:
//!
//! - **OCM** (observation-centric momentum): the association cost adds, to the IoU, the consistency
//!   between a track's direction of motion (estimated from two of its *observations* `delta_t` frames
//!   apart, not from the filter) and the direction from its `delta_t`-old observation to each detection,
//!   weighted by `inertia` and the detection score.
//! - **OCR** (observation-centric recovery): tracks and detections left unmatched get a second IoU
//!   association against the tracks' *last observations* instead of their predictions.
//! - **ORU** (observation-centric re-update): when a track is found again after missed frames, its filter
//!   is rolled back to the moment it was lost and re-run over a virtual trajectory interpolated linearly
//!   between the last observation and the new one, which repairs the error accumulated while it coasted.
//!
//! Reproduces the original tracker (`noahcao/OC_SORT` `trackers/ocsort_tracker/`, `OCSort.update`) row for
//! row, including its details: detections need `score > det_thresh`; boxes are reported as the last
//! matched detection (the filter's state only for tracks without an observation); a track is reported
//! when matched this frame and matched in `min_hits` consecutive frames, or in the first `min_hits` frames
//! of the run; it is deleted after `max_age` frames without a match. Identities start at 1 per instance.
//! The BYTE-style association of low-score detections (`use_byte`) is off by default, as in the paper's
//! MOT17 setting; with it on, the low-score detections (0.1 < score < `det_thresh`) are matched to the
//! tracks left over by the first association, by IoU with their predictions, before OCR, and, as in the
//! original, the list of tracks left over is re-sorted (`np.setdiff1d`) only when that round's assignment
//! ran (some IoU above the threshold): otherwise it keeps the first association's order, which OCR's
//! tie-breaking then sees.
//!
//! The association steps are the SORT family's ([`super::SortAssociation`]), the counters SORT's. A track
//! keeps what the original's code reads and no more: its last `delta_t` observations (for OCM) and, for ORU,
//! the last measurement and the frames missed since, so its state does not grow with its age; deleted
//! tracks are kept for their buffers, and a steady stream of frames does not allocate
//! (`tests/trackers_alloc.rs`).
//!
//! ```
//! use kestrel::trackers::ocsort::{OcSort, OcSortParams};
//! use kestrel::trackers::Tracker;
//! use kestrel::{BBox, Detection};
//! let mut tracker = OcSort::new(OcSortParams::default());
//! for frame in 0..5 {
//!     let x = 100.0 + 3.0 * frame as f64;
//!     let tracks = tracker.update(&[Detection::new(BBox::from_tlwh(x, 50.0, 40.0, 100.0), 0.9)]);
//!     assert_eq!(tracks.len(), 1);
//!     assert_eq!(tracks[0].id, 1);
//!     if frame > 0 {
//!         assert_eq!(tracks[0].bbox.x1, x); // a matched track reports its detection
//!     }
//! }
//! ```

use super::sort::TrackLife;
use super::{IdCounter, SortAssociation, Tracker};
use crate::geometry::BBox;
use crate::motion::SortKalman;
use crate::types::{Detection, Track};

pub use crate::trackers::params::OcSortParams;

/// An observation as the original stores it: `[x1, y1, x2, y2, score]`; `[-1; 5]` means "none".
type Obs = [f64; 5];
const NO_OBS: Obs = [-1.0; 5];
/// Detections scoring at most this take no part (BYTE's lower bound).
const LOW_SCORE: f64 = 0.1;

/// `[x, y, s, r]` as OC-SORT's `convert_bbox_to_z` computes it (note the `1e-6` in the aspect ratio, which
/// SORT does not have).
#[inline]
fn obs_to_z(o: &Obs) -> [f64; 4] {
    let w = o[2] - o[0];
    let h = o[3] - o[1];
    [o[0] + w / 2.0, o[1] + h / 2.0, w * h, w / (h + 1e-6)]
}

/// Whether an observation counts as present: the original tests `sum(obs) >= 0`, which also treats a real
/// box whose coordinates and score sum below zero as absent; kept for identical results.
#[inline]
fn has_obs(o: &Obs) -> bool {
    o.iter().sum::<f64>() >= 0.0
}

#[inline]
fn centre(o: &Obs) -> (f64, f64) {
    ((o[0] + o[2]) / 2.0, (o[1] + o[3]) / 2.0)
}

/// `speed_direction`: the unit vector `[dy, dx]` from `a`'s centre to `b`'s (norm + 1e-6).
#[inline]
fn speed_direction(a: &Obs, b: &Obs) -> [f64; 2] {
    let ((cx1, cy1), (cx2, cy2)) = (centre(a), centre(b));
    let (dy, dx) = (cy2 - cy1, cx2 - cx1);
    let norm = (dy * dy + dx * dx).sqrt() + 1e-6;
    [dy / norm, dx / norm]
}

/// OCM's cost term for one (detection, track) pair, added to their IoU: how well the direction from the
/// track's `delta_t`-old observation `prev` to the detection agrees with the track's own direction
/// `velocity` (`[dy, dx]`), weighted by `inertia` and the detection score; 0 without an old observation.
/// In the original's order of operations (`associate`, `speed_direction_batch`).
#[inline]
fn direction_cost(det: &Obs, prev: &Obs, velocity: [f64; 2], inertia: f64) -> f64 {
    let ((cx1, cy1), (cx2, cy2)) = (centre(det), centre(prev));
    let (dx, dy) = (cx1 - cx2, cy1 - cy2);
    let norm = (dx * dx + dy * dy).sqrt() + 1e-6;
    let (x, y) = (dx / norm, dy / norm);
    let [vy, vx] = velocity;
    let cos = (vx * x + vy * y).clamp(-1.0, 1.0);
    let diff_angle = (std::f64::consts::PI / 2.0 - cos.acos().abs()) / std::f64::consts::PI;
    let valid = if prev[4] < 0.0 { 0.0 } else { 1.0 };
    valid * diff_angle * inertia * det[4]
}

#[inline]
fn obs_box(o: &Obs) -> BBox {
    BBox::new(o[0], o[1], o[2], o[3])
}

/// SORT's Kalman filter with OC-SORT's re-update bookkeeping (`KalmanFilterNew`).
///
/// The original keeps every measurement given to `update` (`history_obs`, `None` for frames without one)
/// and a deep copy of the filter when a gap starts (`freeze`). The re-update (`unfreeze`) reads only the
/// last two non-`None` entries of that history and the distance between them, so this keeps exactly those:
/// the last measurement and the frames missed since. Nothing grows with the track's age.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
struct OruKalman {
    kf: SortKalman,
    /// The last measurement in the original's history: the last observation, or after a re-update the last
    /// virtual one (the original's history holds the virtual trajectory in place of the gap).
    last_z: [f64; 4],
    /// `update_none` calls since `last_z`.
    missed: usize,
    observed: bool,
    /// The filter saved when the current gap began.
    frozen: Option<SortKalman>,
}

impl OruKalman {
    fn new(first: &Obs) -> Self {
        let mut kf = SortKalman::new(&obs_box(first));
        kf.x[..4].copy_from_slice(&obs_to_z(first));
        OruKalman {
            kf,
            last_z: [0.0; 4],
            missed: 0,
            observed: false,
            frozen: None,
        }
    }

    /// No measurement this frame: remember the state at the start of the gap.
    fn update_none(&mut self) {
        self.missed += 1;
        if self.observed {
            self.frozen = Some(self.kf.clone());
        }
        self.observed = false;
    }

    fn update(&mut self, z: [f64; 4]) {
        if !self.observed {
            self.unfreeze(z);
        } else {
            self.last_z = z;
        }
        self.missed = 0;
        self.observed = true;
        self.kf.update_z(&z);
    }

    /// ORU: back to the state frozen at the start of the gap, then predict/update along a linear virtual
    /// trajectory (constant velocity in x, y, w, h) from the last observation to the new one, `z`.
    fn unfreeze(&mut self, z: [f64; 4]) {
        let Some(frozen) = self.frozen.take() else {
            self.last_z = z;
            return;
        };
        self.kf = frozen;
        let [x1, y1, s1, r1] = self.last_z;
        let (w1, h1) = ((s1 * r1).sqrt(), (s1 / r1).sqrt());
        let [x2, y2, s2, r2] = z;
        let (w2, h2) = ((s2 * r2).sqrt(), (s2 / r2).sqrt());
        let gap = self.missed + 1;
        let t = gap as f64;
        let (dx, dy, dw, dh) = ((x2 - x1) / t, (y2 - y1) / t, (w2 - w1) / t, (h2 - h1) / t);
        for i in 0..gap {
            let k = (i + 1) as f64;
            let x = x1 + k * dx;
            let y = y1 + k * dy;
            let w = w1 + k * dw;
            let h = h1 + k * dh;
            let virtual_z = [x, y, w * h, w / h];
            self.kf.update_z(&virtual_z);
            self.last_z = virtual_z;
            if i != gap - 1 {
                self.kf.predict();
            }
        }
    }
}

/// One track (the original's `KalmanBoxTracker`).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
struct OcTrack {
    kf: OruKalman,
    life: TrackLife,
    last_observation: Obs,
    /// The observations made in the last `delta_t` frames of the track's age, by age, increasing: all that
    /// the original's `observations` dict is ever read for (`k_previous_obs` and `update` look `1..=delta_t`
    /// frames back, else take the latest, which is `last_observation`).
    recent: Vec<(u32, Obs)>,
    velocity: Option<[f64; 2]>,
}

impl OcTrack {
    /// A new track from detection `index` of this frame, in `spare`'s storage when given one (so that its
    /// buffer is reused).
    fn new(
        spare: Option<OcTrack>,
        det: &Obs,
        class: i32,
        index: usize,
        id: u64,
        delta_t: u32,
    ) -> Self {
        let mut recent = match spare {
            Some(t) => t.recent,
            // The bound `observe` keeps, plus the entry pushed before it trims.
            None => Vec::with_capacity(delta_t as usize + 1),
        };
        recent.clear();
        OcTrack {
            kf: OruKalman::new(det),
            life: TrackLife::new(id, det[4], class, index),
            last_observation: NO_OBS,
            recent,
            velocity: None,
        }
    }

    /// The observation made `delta_t` frames ago, else the closest younger one within `delta_t`
    /// (`k_previous_obs`, and the loop in `update`).
    fn observation_back(&self, delta_t: u32) -> Option<Obs> {
        (1..=delta_t).rev().find_map(|dt| {
            let age = self.life.age.checked_sub(dt)?;
            self.recent
                .iter()
                .rev()
                .find(|(a, _)| *a == age)
                .map(|(_, o)| *o)
        })
    }

    /// `k_previous_obs`: [`OcTrack::observation_back`], else the latest observation (`[-1; 5]` without one).
    fn previous_obs(&self, delta_t: u32) -> Obs {
        self.observation_back(delta_t)
            .unwrap_or(self.last_observation)
    }

    fn predict(&mut self) -> BBox {
        self.kf.kf.predict_track();
        self.life.predicted();
        self.kf.kf.bbox()
    }

    fn update(&mut self, det: &Obs, class: i32, index: usize, delta_t: u32) {
        if has_obs(&self.last_observation) {
            let previous = self.previous_obs(delta_t);
            self.velocity = Some(speed_direction(&previous, det));
        }
        self.last_observation = *det;
        let age = self.life.age;
        self.recent.push((age, *det));
        self.recent.retain(|&(a, _)| age - a < delta_t);
        self.life.matched(det[4], class, index);
        self.kf.update(obs_to_z(det));
    }
}

/// One frame's detections of one score band, as the original's `dets` arrays, with each one's position in
/// the frame's input.
#[derive(Debug, Clone, Default)]
struct Dets {
    obs: Vec<Obs>,
    boxes: Vec<BBox>,
    class: Vec<i32>,
    index: Vec<usize>,
}

impl Dets {
    fn clear(&mut self) {
        self.obs.clear();
        self.boxes.clear();
        self.class.clear();
        self.index.clear();
    }

    fn push(&mut self, index: usize, d: &Detection) {
        let b = d.bbox;
        self.obs.push([b.x1, b.y1, b.x2, b.y2, d.score]);
        self.boxes.push(b);
        self.class.push(d.class);
        self.index.push(index);
    }

    fn is_empty(&self) -> bool {
        self.obs.is_empty()
    }
}

/// `np.setdiff1d(a, remove)`: the values of `a` not in `remove`, sorted and unique.
fn setdiff_sorted(a: &mut Vec<usize>, remove: &[usize]) {
    a.retain(|x| !remove.contains(x));
    a.sort_unstable();
    a.dedup();
}

/// The OC-SORT tracker.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct OcSort {
    params: OcSortParams,
    tracks: Vec<OcTrack>,
    /// Deleted tracks, kept so that new ones reuse their buffers.
    #[serde(skip)]
    spare: Vec<OcTrack>,
    frame_count: u32,
    ids: IdCounter,
    // Per-frame buffers, reused.
    #[serde(skip)]
    high: Dets,
    #[serde(skip)]
    low: Dets,
    #[serde(skip)]
    trk_boxes: Vec<BBox>,
    #[serde(skip)]
    velocities: Vec<[f64; 2]>,
    #[serde(skip)]
    last_boxes: Vec<BBox>,
    #[serde(skip)]
    k_obs: Vec<Obs>,
    #[serde(skip)]
    association: SortAssociation,
    #[serde(skip)]
    left_dets: Vec<BBox>,
    #[serde(skip)]
    left_trks: Vec<BBox>,
    #[serde(skip)]
    done: Vec<usize>,
    #[serde(skip)]
    output: Vec<Track>,
}

impl OcSort {
    /// A tracker with these parameters.
    pub fn new(params: OcSortParams) -> Self {
        OcSort {
            params,
            tracks: Vec::new(),
            spare: Vec::new(),
            frame_count: 0,
            ids: IdCounter::default(),
            high: Dets::default(),
            low: Dets::default(),
            trk_boxes: Vec::new(),
            velocities: Vec::new(),
            last_boxes: Vec::new(),
            k_obs: Vec::new(),
            association: SortAssociation::default(),
            left_dets: Vec::new(),
            left_trks: Vec::new(),
            done: Vec::new(),
            output: Vec::new(),
        }
    }

    /// The parameters.
    pub fn params(&self) -> &OcSortParams {
        &self.params
    }
}

impl Tracker for OcSort {
    fn update(&mut self, detections: &[Detection]) -> &[Track] {
        self.frame_count += 1;
        let p = self.params.clone();

        // Detections above det_thresh take part; with BYTE, 0.1 < score < det_thresh go to its round.
        self.high.clear();
        self.low.clear();
        for (i, d) in detections.iter().enumerate() {
            // The (centre, area, aspect) state cannot hold a box without area: such a detection would
            // start a track reported with a NaN box (as in the original). It takes no part.
            if !d.bbox.is_valid() {
                continue;
            }
            if d.score > p.det_thresh {
                self.high.push(i, d);
            } else if d.score > LOW_SCORE && d.score < p.det_thresh {
                self.low.push(i, d);
            }
        }

        // Predict every track; drop those whose state turned invalid.
        self.trk_boxes.clear();
        let mut i = 0;
        while i < self.tracks.len() {
            let b = self.tracks[i].predict();
            if b.xyxy().iter().all(|v| v.is_finite()) {
                self.trk_boxes.push(b);
                i += 1;
            } else {
                self.spare.push(self.tracks.remove(i));
            }
        }
        self.velocities.clear();
        self.last_boxes.clear();
        self.k_obs.clear();
        for t in &self.tracks {
            self.velocities.push(t.velocity.unwrap_or([0.0, 0.0]));
            self.last_boxes.push(obs_box(&t.last_observation));
            self.k_obs.push(t.previous_obs(p.delta_t));
        }

        // First association: IoU + observation-centric momentum.
        let a = &mut self.association;
        let (high, k_obs, velocities) = (&self.high, &self.k_obs, &self.velocities);
        a.associate(&high.boxes, &self.trk_boxes, p.iou_threshold, |d, t| {
            direction_cost(&high.obs[d], &k_obs[t], velocities[t], p.inertia)
        });
        for &(d, t) in &a.matches {
            self.tracks[t].update(&high.obs[d], high.class[d], high.index[d], p.delta_t);
        }

        // BYTE: low-score detections against the still unmatched tracks' predictions. The original sorts
        // the unmatched tracks (setdiff1d) only when its assignment ran.
        if p.use_byte && !self.low.is_empty() && !a.unmatched_trks.is_empty() {
            self.left_trks.clear();
            self.left_trks
                .extend(a.unmatched_trks.iter().map(|&t| self.trk_boxes[t]));
            if a.rematch(&self.low.boxes, &self.left_trks, p.iou_threshold) {
                self.done.clear();
                for &(d, j) in &a.pairs {
                    let t = a.unmatched_trks[j];
                    let low = &self.low;
                    self.tracks[t].update(&low.obs[d], low.class[d], low.index[d], p.delta_t);
                    self.done.push(t);
                }
                setdiff_sorted(&mut a.unmatched_trks, &self.done);
            }
        }

        // OCR: unmatched detections against the unmatched tracks' last observations; sorted as above.
        if !a.unmatched_dets.is_empty() && !a.unmatched_trks.is_empty() {
            self.left_dets.clear();
            self.left_dets
                .extend(a.unmatched_dets.iter().map(|&d| high.boxes[d]));
            self.left_trks.clear();
            self.left_trks
                .extend(a.unmatched_trks.iter().map(|&t| self.last_boxes[t]));
            if a.rematch(&self.left_dets, &self.left_trks, p.iou_threshold) {
                for &(i, j) in &a.pairs {
                    let (d, t) = (a.unmatched_dets[i], a.unmatched_trks[j]);
                    self.tracks[t].update(&high.obs[d], high.class[d], high.index[d], p.delta_t);
                }
                self.done.clear();
                self.done
                    .extend(a.pairs.iter().map(|&(i, _)| a.unmatched_dets[i]));
                setdiff_sorted(&mut a.unmatched_dets, &self.done);
                self.done.clear();
                self.done
                    .extend(a.pairs.iter().map(|&(_, j)| a.unmatched_trks[j]));
                setdiff_sorted(&mut a.unmatched_trks, &self.done);
            }
        }

        for &t in &a.unmatched_trks {
            self.tracks[t].kf.update_none();
        }

        // New tracks for the detections still unmatched.
        for &d in &a.unmatched_dets {
            let id = self.ids.next_id();
            let (obs, class, index) = (&high.obs[d], high.class[d], high.index[d]);
            let t = OcTrack::new(self.spare.pop(), obs, class, index, id, p.delta_t);
            self.tracks.push(t);
        }

        // Report (in reverse track order, as the original) and delete dead tracks.
        self.output.clear();
        for i in (0..self.tracks.len()).rev() {
            let t = &self.tracks[i];
            if t.life.reported(p.min_hits, self.frame_count) {
                let bbox = if has_obs(&t.last_observation) {
                    obs_box(&t.last_observation)
                } else {
                    t.kf.kf.bbox()
                };
                self.output.push(t.life.track(bbox));
            }
            if t.life.time_since_update > p.max_age {
                self.spare.push(self.tracks.remove(i));
            }
        }
        &self.output
    }

    fn reset(&mut self) {
        self.spare.append(&mut self.tracks);
        self.frame_count = 0;
        self.ids.reset();
        self.output.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trackers::params::Params;

    fn det(x: f64, y: f64, score: f64) -> Detection {
        Detection::new(BBox::from_tlwh(x, y, 40.0, 100.0), score)
    }

    #[test]
    fn helpers_by_hand() {
        // Centres (20, 50) -> (23, 54): direction (dy, dx) = (4, 3) / (5 + 1e-6).
        let a = [0.0, 0.0, 40.0, 100.0, 0.9];
        let b = [3.0, 4.0, 43.0, 104.0, 0.9];
        let v = speed_direction(&a, &b);
        assert_eq!(v, [4.0 / (5.0 + 1e-6), 3.0 / (5.0 + 1e-6)]);
        assert_eq!(obs_to_z(&a), [20.0, 50.0, 4000.0, 40.0 / (100.0 + 1e-6)]);
        assert!(!has_obs(&NO_OBS));
        // The original's "sum >= 0" test: a real box far left of the image counts as no observation.
        assert!(!has_obs(&[-300.0, 10.0, -260.0, 110.0, 0.9]));
    }

    #[test]
    fn params_by_name() {
        let mut p = OcSortParams::default();
        p.set("inertia", "0.5").unwrap();
        p.set("use_byte", "true").unwrap();
        assert_eq!((p.inertia, p.use_byte), (0.5, true));
        assert_eq!(p.get("max_age").as_deref(), Some("30"));
        let e = p.set("intertia", "1").unwrap_err().to_string();
        assert!(e.contains("unknown parameter `intertia`"), "{e}");
        assert_eq!(OcSortParams::DEFS.len(), 7);
    }

    #[test]
    fn reports_confirmed_tracks_and_recovers_after_a_gap() {
        let mut t = OcSort::new(OcSortParams::default());
        // Below det_thresh: ignored (but the frame counts).
        assert!(t.update(&[det(0.0, 0.0, 0.5)]).is_empty());
        // Born in frame 2: reported in frames 2 and 3 (the first min_hits frames of the run), not in
        // frame 4 (hit streak 2), then from frame 5 on (hit streak 3).
        let reported: Vec<usize> = (0..6)
            .map(|k| t.update(&[det(100.0 + 2.0 * k as f64, 50.0, 0.9)]).len())
            .collect();
        assert_eq!(reported, [1, 1, 0, 1, 1, 1]);
        // Three frames without detections: not reported, kept (max_age 30).
        for _ in 0..3 {
            assert!(t.update(&[]).is_empty());
        }
        // Found again: same identity; the hit streak restarts, so it is reported again only after
        // min_hits consecutive matches, with the detection's own box.
        let again: Vec<Vec<Track>> = (0..3)
            .map(|k| t.update(&[det(118.0 + 2.0 * k as f64, 50.0, 0.9)]).to_vec())
            .collect();
        assert!(again[0].is_empty() && again[1].is_empty());
        assert_eq!(again[2].len(), 1);
        assert_eq!(again[2][0].id, 1);
        assert_eq!(again[2][0].bbox, BBox::from_tlwh(122.0, 50.0, 40.0, 100.0));
        t.reset();
        assert_eq!(t.update(&[det(0.0, 0.0, 0.9)])[0].id, 1);
    }
}
