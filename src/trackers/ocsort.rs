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
//! MOT17 setting.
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

use super::{IdCounter, Tracker};
use crate::assignment::{Assignment, LapSolver};
use crate::error::{Error, Result};
use crate::geometry::{BBox, Matrix, PixelConvention};
use crate::motion::SortKalman;
use crate::trackers::params::{ParamDef, ParamValue, Params, in_range, known_names};
use crate::types::{Detection, Track, TrackState};

/// OC-SORT's parameters, under the original code's names, with its defaults (`OCSort.__init__`, and
/// `det_thresh` = the MOT17 evaluation's `track_thresh`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct OcSortParams {
    /// Detections scoring above this are associated (and start tracks).
    pub det_thresh: f64,
    /// Frames a track is kept without a matched detection before it is deleted.
    pub max_age: u32,
    /// Consecutive matched frames before a track is reported (also reported in the first min_hits frames).
    pub min_hits: u32,
    /// Minimum IoU for a match, in both associations.
    pub iou_threshold: f64,
    /// Frames between the two observations that estimate a track's direction of motion.
    pub delta_t: u32,
    /// Weight of the direction-consistency cost (OCM) against the IoU.
    pub inertia: f64,
    /// Also associate detections with 0.1 < score < det_thresh to unmatched tracks (BYTE), before OCR.
    pub use_byte: bool,
}

impl Default for OcSortParams {
    fn default() -> Self {
        OcSortParams {
            det_thresh: 0.6,
            max_age: 30,
            min_hits: 3,
            iou_threshold: 0.3,
            delta_t: 3,
            inertia: 0.2,
            use_byte: false,
        }
    }
}

const DEFS: &[ParamDef] = &[
    ParamDef {
        name: "det_thresh",
        kind: "float",
        default: "0.6",
        doc: "Detections scoring above this are associated and start tracks.",
    },
    ParamDef {
        name: "max_age",
        kind: "integer",
        default: "30",
        doc: "Frames a track is kept without a matched detection before it is deleted.",
    },
    ParamDef {
        name: "min_hits",
        kind: "integer",
        default: "3",
        doc: "Consecutive matched frames before a track is reported (also reported in the first min_hits frames).",
    },
    ParamDef {
        name: "iou_threshold",
        kind: "float",
        default: "0.3",
        doc: "Minimum IoU for a match, in the first association and in the recovery (OCR) association.",
    },
    ParamDef {
        name: "delta_t",
        kind: "integer",
        default: "3",
        doc: "Frames between the two observations that estimate a track's direction of motion (OCM).",
    },
    ParamDef {
        name: "inertia",
        kind: "float",
        default: "0.2",
        doc: "Weight of the direction-consistency cost (OCM) added to the IoU.",
    },
    ParamDef {
        name: "use_byte",
        kind: "bool",
        default: "false",
        doc: "Also match detections with 0.1 < score < det_thresh to unmatched tracks (BYTE), before OCR.",
    },
];

impl OcSortParams {
    fn assign<T: ParamValue>(
        slot: &mut T,
        v: std::result::Result<T, String>,
    ) -> std::result::Result<(), String> {
        *slot = v?;
        Ok(())
    }

    fn set_with(
        &mut self,
        key: &str,
        parse_f: impl Fn() -> std::result::Result<f64, String>,
        parse_u: impl Fn() -> std::result::Result<u32, String>,
        parse_b: impl Fn() -> std::result::Result<bool, String>,
    ) -> std::result::Result<(), String> {
        match key {
            "det_thresh" => Self::assign(
                &mut self.det_thresh,
                parse_f().and_then(|v| in_range(v, 0.0, 1.0)),
            ),
            "max_age" => Self::assign(&mut self.max_age, parse_u()),
            "min_hits" => Self::assign(&mut self.min_hits, parse_u()),
            "iou_threshold" => Self::assign(
                &mut self.iou_threshold,
                parse_f().and_then(|v| in_range(v, 0.0, 1.0)),
            ),
            "delta_t" => Self::assign(
                &mut self.delta_t,
                parse_u().and_then(|v| in_range(v, 0, 1000)),
            ),
            "inertia" => Self::assign(
                &mut self.inertia,
                parse_f().and_then(|v| in_range(v, 0.0, 100.0)),
            ),
            "use_byte" => Self::assign(&mut self.use_byte, parse_b()),
            _ => Err(format!(
                "unknown parameter `{key}`; known: {}",
                known_names(DEFS)
            )),
        }
    }
}

impl Params for OcSortParams {
    const TRACKER: &'static str = "ocsort";
    const DEFS: &'static [ParamDef] = DEFS;

    fn set(&mut self, key: &str, value: &str) -> Result<()> {
        self.set_with(
            key,
            || f64::parse_str(value),
            || u32::parse_str(value),
            || bool::parse_str(value),
        )
        .map_err(|why| Error::config(format!("parameter `{key}` of tracker ocsort: {why}")))
    }

    fn set_toml(&mut self, key: &str, value: &toml::Value) -> std::result::Result<(), String> {
        self.set_with(
            key,
            || f64::from_toml(value),
            || u32::from_toml(value),
            || bool::from_toml(value),
        )
    }

    fn get(&self, key: &str) -> Option<String> {
        Some(match key {
            "det_thresh" => self.det_thresh.to_string(),
            "max_age" => self.max_age.to_string(),
            "min_hits" => self.min_hits.to_string(),
            "iou_threshold" => self.iou_threshold.to_string(),
            "delta_t" => self.delta_t.to_string(),
            "inertia" => self.inertia.to_string(),
            "use_byte" => self.use_byte.to_string(),
            _ => return None,
        })
    }
}

/// An observation as the original stores it: `[x1, y1, x2, y2, score]`; `[-1; 5]` means "none".
type Obs = [f64; 5];
const NO_OBS: Obs = [-1.0; 5];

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

/// `speed_direction`: the unit vector `[dy, dx]` from `a`'s centre to `b`'s (norm + 1e-6).
#[inline]
fn speed_direction(a: &Obs, b: &Obs) -> [f64; 2] {
    let (cx1, cy1) = ((a[0] + a[2]) / 2.0, (a[1] + a[3]) / 2.0);
    let (cx2, cy2) = ((b[0] + b[2]) / 2.0, (b[1] + b[3]) / 2.0);
    let (dy, dx) = (cy2 - cy1, cx2 - cx1);
    let norm = (dy * dy + dx * dx).sqrt() + 1e-6;
    [dy / norm, dx / norm]
}

#[inline]
fn obs_box(o: &Obs) -> BBox {
    BBox::new(o[0], o[1], o[2], o[3])
}

/// The filter state saved when a track loses its observations (the original's `freeze`).
#[derive(Debug, Clone)]
struct Frozen {
    kf: SortKalman,
    /// Length of the measurement history then. The history only grows until the unfreeze, so the saved
    /// history is this prefix of the current one (the original keeps a deep copy).
    history_len: usize,
}

/// SORT's Kalman filter with OC-SORT's re-update bookkeeping (`KalmanFilterNew`).
#[derive(Debug, Clone)]
struct OruKalman {
    kf: SortKalman,
    /// Every measurement given to `update`, `None` for frames without one.
    history: Vec<Option<[f64; 4]>>,
    observed: bool,
    frozen: Option<Box<Frozen>>,
}

impl OruKalman {
    fn new(first: &Obs) -> Self {
        let mut kf = SortKalman::new(&obs_box(first));
        kf.x[..4].copy_from_slice(&obs_to_z(first));
        OruKalman {
            kf,
            history: Vec::new(),
            observed: false,
            frozen: None,
        }
    }

    /// No measurement this frame: remember the state at the start of the gap.
    fn update_none(&mut self) {
        self.history.push(None);
        if self.observed {
            self.frozen = Some(Box::new(Frozen {
                kf: self.kf.clone(),
                history_len: self.history.len(),
            }));
        }
        self.observed = false;
    }

    fn update(&mut self, z: [f64; 4]) {
        self.history.push(Some(z));
        if !self.observed {
            self.unfreeze();
        }
        self.observed = true;
        self.kf.update_z(&z);
    }

    /// ORU: back to the state frozen at the start of the gap, then predict/update along a linear virtual
    /// trajectory (constant velocity in x, y, w, h) from the last observation to the new one.
    fn unfreeze(&mut self) {
        let Some(frozen) = self.frozen.take() else {
            return;
        };
        self.kf = frozen.kf;
        // The frozen state was observed (it is only saved then): the virtual updates below must not
        // unfreeze again.
        self.observed = true;
        let mut seen = self
            .history
            .iter()
            .enumerate()
            .filter_map(|(i, z)| z.map(|z| (i, z)))
            .rev();
        let (Some((index2, box2)), Some((index1, box1))) = (seen.next(), seen.next()) else {
            return;
        };
        // Back to the saved history without its last entry (the `None` that froze the filter); the
        // virtual measurements replace the gap.
        self.history.truncate(frozen.history_len.saturating_sub(1));
        let [x1, y1, s1, r1] = box1;
        let (w1, h1) = ((s1 * r1).sqrt(), (s1 / r1).sqrt());
        let [x2, y2, s2, r2] = box2;
        let (w2, h2) = ((s2 * r2).sqrt(), (s2 / r2).sqrt());
        let gap = index2 - index1;
        let t = gap as f64;
        let (dx, dy, dw, dh) = ((x2 - x1) / t, (y2 - y1) / t, (w2 - w1) / t, (h2 - h1) / t);
        for i in 0..gap {
            let k = (i + 1) as f64;
            let x = x1 + k * dx;
            let y = y1 + k * dy;
            let w = w1 + k * dw;
            let h = h1 + k * dh;
            let virtual_z = [x, y, w * h, w / h];
            self.history.push(Some(virtual_z));
            self.kf.update_z(&virtual_z);
            if i != gap - 1 {
                self.kf.predict();
            }
        }
    }
}

/// One track (the original's `KalmanBoxTracker`).
#[derive(Debug, Clone)]
struct OcTrack {
    kf: OruKalman,
    id: u64,
    time_since_update: u32,
    hits: u32,
    hit_streak: u32,
    age: u32,
    last_observation: Obs,
    /// Observations by the track's age when they were made, in increasing age.
    observations: Vec<(u32, Obs)>,
    velocity: Option<[f64; 2]>,
    /// Score and class of the latest detection (the birth detection until the first match).
    score: f64,
    class: i32,
}

impl OcTrack {
    fn new(det: &Obs, class: i32, id: u64) -> Self {
        OcTrack {
            kf: OruKalman::new(det),
            id,
            time_since_update: 0,
            hits: 0,
            hit_streak: 0,
            age: 0,
            last_observation: NO_OBS,
            observations: Vec::new(),
            velocity: None,
            score: det[4],
            class,
        }
    }

    fn observation_at(&self, age: i64) -> Option<&Obs> {
        if age < 0 {
            return None;
        }
        self.observations
            .iter()
            .rev()
            .find(|(a, _)| *a as i64 == age)
            .map(|(_, o)| o)
    }

    /// `k_previous_obs`: the observation `delta_t` frames ago, else the closest younger one within
    /// `delta_t`, else the latest; `[-1; 5]` without observations.
    fn previous_obs(&self, delta_t: u32) -> Obs {
        let Some(&(_, latest)) = self.observations.last() else {
            return NO_OBS;
        };
        for dt in (1..=delta_t).rev() {
            if let Some(o) = self.observation_at(self.age as i64 - dt as i64) {
                return *o;
            }
        }
        latest
    }

    fn predict(&mut self) -> BBox {
        let x = &mut self.kf.kf.x;
        if x[6] + x[2] <= 0.0 {
            x[6] *= 0.0;
        }
        self.kf.kf.predict();
        self.age += 1;
        if self.time_since_update > 0 {
            self.hit_streak = 0;
        }
        self.time_since_update += 1;
        self.kf.kf.bbox()
    }

    fn update(&mut self, det: &Obs, class: i32, delta_t: u32) {
        if has_obs(&self.last_observation) {
            let mut previous = None;
            for dt in (1..=delta_t).rev() {
                if let Some(o) = self.observation_at(self.age as i64 - dt as i64) {
                    previous = Some(*o);
                    break;
                }
            }
            let previous = previous.unwrap_or(self.last_observation);
            self.velocity = Some(speed_direction(&previous, det));
        }
        self.last_observation = *det;
        self.observations.push((self.age, *det));
        self.time_since_update = 0;
        self.hits += 1;
        self.hit_streak += 1;
        self.score = det[4];
        self.class = class;
        self.kf.update(obs_to_z(det));
    }
}

/// Association buffers, reused from frame to frame.
#[derive(Debug, Clone, Default)]
struct Buffers {
    iou: Matrix,
    cost: Matrix,
    solver: LapSolver,
    assignment: Assignment,
    candidates: Vec<(usize, usize)>,
    pairs: Vec<(usize, usize)>,
    left: Vec<Obs>,
    det_in: Vec<bool>,
    trk_in: Vec<u32>,
    done: Vec<usize>,
}

impl Buffers {
    /// A second IoU association of `rows` (indices into `row_obs`) against `cols` (track indices, with
    /// boxes from `col_box`), as BYTE and OCR do it: only if some IoU exceeds the threshold, a full
    /// assignment on `-IoU`, pairs below the threshold skipped. Leaves the matched `(row, track)` pairs in
    /// `pairs`; returns whether the assignment ran.
    fn rematch(
        &mut self,
        rows: &[usize],
        row_obs: &[Obs],
        cols: &[usize],
        col_box: impl Fn(usize) -> BBox,
        thr: f64,
    ) -> bool {
        self.left.clear();
        self.left.extend(rows.iter().map(|&r| row_obs[r]));
        fill_iou(&mut self.iou, &self.left, |j| col_box(cols[j]), cols.len());
        let max = (0..self.left.len())
            .flat_map(|i| self.iou.row(i).iter().copied())
            .fold(f64::NEG_INFINITY, f64::max);
        self.pairs.clear();
        if max > thr {
            self.cost.reset(self.left.len(), cols.len(), 0.0);
            for i in 0..self.left.len() {
                for j in 0..cols.len() {
                    self.cost.set(i, j, -self.iou.get(i, j));
                }
            }
            self.solver
                .solve(&self.cost, f64::INFINITY, &mut self.assignment);
            for &(i, j) in &self.assignment.matches {
                if self.iou.get(i, j) < thr {
                    continue;
                }
                self.pairs.push((rows[i], cols[j]));
            }
        }
        max > thr
    }
}

/// Fills `iou` with IoU(`dets[d]`, `boxes(t)`) (rows = detections), continuous pixels.
fn fill_iou(iou: &mut Matrix, dets: &[Obs], boxes: impl Fn(usize) -> BBox, n: usize) {
    iou.reset(dets.len(), n, 0.0);
    for (d, det) in dets.iter().enumerate() {
        let db = obs_box(det);
        let row = iou.row_mut(d);
        for (t, v) in row.iter_mut().enumerate() {
            *v = db.iou(&boxes(t), PixelConvention::Continuous);
        }
    }
}

/// The OC-SORT tracker.
#[derive(Debug, Clone)]
pub struct OcSort {
    params: OcSortParams,
    tracks: Vec<OcTrack>,
    frame_count: u32,
    ids: IdCounter,
    // Per-frame buffers, reused.
    dets: Vec<Obs>,
    det_class: Vec<i32>,
    dets_second: Vec<Obs>,
    second_class: Vec<i32>,
    trk_boxes: Vec<BBox>,
    velocities: Vec<[f64; 2]>,
    last_boxes: Vec<Obs>,
    k_obs: Vec<Obs>,
    buf: Buffers,
    matches: Vec<(usize, usize)>,
    unmatched_dets: Vec<usize>,
    unmatched_trks: Vec<usize>,
    rows: Vec<usize>,
    output: Vec<Track>,
}

impl OcSort {
    /// A tracker with these parameters.
    pub fn new(params: OcSortParams) -> Self {
        OcSort {
            params,
            tracks: Vec::new(),
            frame_count: 0,
            ids: IdCounter::default(),
            dets: Vec::new(),
            det_class: Vec::new(),
            dets_second: Vec::new(),
            second_class: Vec::new(),
            trk_boxes: Vec::new(),
            velocities: Vec::new(),
            last_boxes: Vec::new(),
            k_obs: Vec::new(),
            buf: Buffers::default(),
            matches: Vec::new(),
            unmatched_dets: Vec::new(),
            unmatched_trks: Vec::new(),
            rows: Vec::new(),
            output: Vec::new(),
        }
    }

    /// The parameters.
    pub fn params(&self) -> &OcSortParams {
        &self.params
    }

    /// The first association (`associate`): IoU plus the OCM direction-consistency term, solved as a
    /// full assignment unless the thresholded IoU is already one-to-one; matches below the IoU threshold
    /// are rejected. Leaves `matches`, `unmatched_dets`, `unmatched_trks` in the original's order.
    fn associate(&mut self) {
        let (nd, nt) = (self.dets.len(), self.trk_boxes.len());
        self.matches.clear();
        self.unmatched_dets.clear();
        self.unmatched_trks.clear();
        if nt == 0 {
            self.unmatched_dets.extend(0..nd);
            return;
        }
        let b = &mut self.buf;
        let trk_boxes = &self.trk_boxes;
        fill_iou(&mut b.iou, &self.dets, |t| trk_boxes[t], nt);
        let thr = self.params.iou_threshold;
        b.candidates.clear();
        // Per track: how many detections exceed the threshold (then reused as "in a candidate pair").
        b.trk_in.clear();
        b.trk_in.resize(nt, 0);
        if nd > 0 {
            let mut rows_ok = true;
            let mut any = false;
            for d in 0..nd {
                let mut n = 0;
                for (t, c) in b.trk_in.iter_mut().enumerate() {
                    if b.iou.get(d, t) > thr {
                        n += 1;
                        *c += 1;
                        any = true;
                    }
                }
                rows_ok &= n <= 1;
            }
            if any && rows_ok && b.trk_in.iter().all(|&c| c <= 1) {
                // The thresholded IoU is already one-to-one: take it (row-major, like np.where).
                for d in 0..nd {
                    for t in 0..nt {
                        if b.iou.get(d, t) > thr {
                            b.candidates.push((d, t));
                        }
                    }
                }
            } else {
                b.cost.reset(nd, nt, 0.0);
                let w = self.params.inertia;
                for d in 0..nd {
                    let det = &self.dets[d];
                    let (cx1, cy1) = ((det[0] + det[2]) / 2.0, (det[1] + det[3]) / 2.0);
                    let score = det[4];
                    for t in 0..nt {
                        // OCM: direction from the track's delta_t-old observation to this detection,
                        // against the track's own direction, in the original's order of operations.
                        let prev = &self.k_obs[t];
                        let (cx2, cy2) = ((prev[0] + prev[2]) / 2.0, (prev[1] + prev[3]) / 2.0);
                        let (dx, dy) = (cx1 - cx2, cy1 - cy2);
                        let norm = (dx * dx + dy * dy).sqrt() + 1e-6;
                        let (x, y) = (dx / norm, dy / norm);
                        let [vy, vx] = self.velocities[t];
                        let cos = (vx * x + vy * y).clamp(-1.0, 1.0);
                        let diff_angle =
                            (std::f64::consts::PI / 2.0 - cos.acos().abs()) / std::f64::consts::PI;
                        let valid = if prev[4] < 0.0 { 0.0 } else { 1.0 };
                        let angle_cost = valid * diff_angle * w * score;
                        b.cost.set(d, t, -(b.iou.get(d, t) + angle_cost));
                    }
                }
                b.solver.solve(&b.cost, f64::INFINITY, &mut b.assignment);
                b.candidates.extend_from_slice(&b.assignment.matches);
            }
        }
        // Unmatched: those in no candidate pair (increasing), then candidates below the threshold.
        b.det_in.clear();
        b.det_in.resize(nd, false);
        b.trk_in.iter_mut().for_each(|c| *c = 0);
        for &(d, t) in &b.candidates {
            b.det_in[d] = true;
            b.trk_in[t] = 1;
        }
        self.unmatched_dets
            .extend((0..nd).filter(|&d| !b.det_in[d]));
        self.unmatched_trks
            .extend((0..nt).filter(|&t| b.trk_in[t] == 0));
        for &(d, t) in &b.candidates {
            if b.iou.get(d, t) < thr {
                self.unmatched_dets.push(d);
                self.unmatched_trks.push(t);
            } else {
                self.matches.push((d, t));
            }
        }
    }
}

/// `np.setdiff1d(a, remove)`: the values of `a` not in `remove`, sorted and unique.
fn setdiff_sorted(a: &mut Vec<usize>, remove: &[usize]) {
    a.retain(|x| !remove.contains(x));
    a.sort_unstable();
    a.dedup();
}

impl Tracker for OcSort {
    fn update(&mut self, detections: &[Detection]) -> &[Track] {
        self.frame_count += 1;
        let p = self.params.clone();

        // Detections above det_thresh take part; with BYTE, 0.1 < score < det_thresh go to its round.
        self.dets.clear();
        self.det_class.clear();
        self.dets_second.clear();
        self.second_class.clear();
        for d in detections {
            // The (centre, area, aspect) state cannot hold a box without area: such a detection would
            // start a track reported with a NaN box (as in the original). It takes no part.
            if !d.bbox.is_valid() {
                continue;
            }
            let o = [d.bbox.x1, d.bbox.y1, d.bbox.x2, d.bbox.y2, d.score];
            if d.score > p.det_thresh {
                self.dets.push(o);
                self.det_class.push(d.class);
            } else if d.score > 0.1 && d.score < p.det_thresh {
                self.dets_second.push(o);
                self.second_class.push(d.class);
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
                self.tracks.remove(i);
            }
        }
        self.velocities.clear();
        self.last_boxes.clear();
        self.k_obs.clear();
        for t in &self.tracks {
            self.velocities.push(t.velocity.unwrap_or([0.0, 0.0]));
            self.last_boxes.push(t.last_observation);
            self.k_obs.push(t.previous_obs(p.delta_t));
        }

        // First association: IoU + observation-centric momentum.
        self.associate();
        for k in 0..self.matches.len() {
            let (d, t) = self.matches[k];
            let det = self.dets[d];
            self.tracks[t].update(&det, self.det_class[d], p.delta_t);
        }

        // BYTE: low-score detections against the still unmatched tracks' predictions.
        if p.use_byte && !self.dets_second.is_empty() && !self.unmatched_trks.is_empty() {
            self.rows.clear();
            self.rows.extend(0..self.dets_second.len());
            let boxes = &self.trk_boxes;
            self.buf.rematch(
                &self.rows,
                &self.dets_second,
                &self.unmatched_trks,
                |t| boxes[t],
                p.iou_threshold,
            );
            self.buf.done.clear();
            for &(d, t) in &self.buf.pairs {
                self.tracks[t].update(&self.dets_second[d], self.second_class[d], p.delta_t);
                self.buf.done.push(t);
            }
            setdiff_sorted(&mut self.unmatched_trks, &self.buf.done);
        }

        // OCR: unmatched detections against the unmatched tracks' last observations.
        if !self.unmatched_dets.is_empty() && !self.unmatched_trks.is_empty() {
            let last = &self.last_boxes;
            let ran = self.buf.rematch(
                &self.unmatched_dets,
                &self.dets,
                &self.unmatched_trks,
                |t| obs_box(&last[t]),
                p.iou_threshold,
            );
            for &(d, t) in &self.buf.pairs {
                self.tracks[t].update(&self.dets[d], self.det_class[d], p.delta_t);
            }
            // setdiff1d (which sorts) runs only when the assignment ran.
            if ran {
                self.buf.done.clear();
                self.buf.done.extend(self.buf.pairs.iter().map(|&(d, _)| d));
                setdiff_sorted(&mut self.unmatched_dets, &self.buf.done);
                self.buf.done.clear();
                self.buf.done.extend(self.buf.pairs.iter().map(|&(_, t)| t));
                setdiff_sorted(&mut self.unmatched_trks, &self.buf.done);
            }
        }

        for k in 0..self.unmatched_trks.len() {
            let t = self.unmatched_trks[k];
            self.tracks[t].kf.update_none();
        }

        // New tracks for the detections still unmatched.
        for k in 0..self.unmatched_dets.len() {
            let d = self.unmatched_dets[k];
            let id = self.ids.next_id();
            self.tracks
                .push(OcTrack::new(&self.dets[d], self.det_class[d], id));
        }

        // Report (in reverse track order, as the original) and delete dead tracks.
        self.output.clear();
        for i in (0..self.tracks.len()).rev() {
            let t = &self.tracks[i];
            if t.time_since_update < 1
                && (t.hit_streak >= p.min_hits || self.frame_count <= p.min_hits)
            {
                let bbox = if has_obs(&t.last_observation) {
                    obs_box(&t.last_observation)
                } else {
                    t.kf.kf.bbox()
                };
                let score = t.score;
                self.output.push(Track {
                    id: t.id,
                    bbox,
                    score,
                    class: t.class,
                    state: TrackState::Tracked,
                    age: t.age,
                    hits: t.hits,
                    time_since_update: t.time_since_update,
                });
            }
            if t.time_since_update > p.max_age {
                self.tracks.remove(i);
            }
        }
        &self.output
    }

    fn reset(&mut self) {
        self.tracks.clear();
        self.frame_count = 0;
        self.ids.reset();
        self.output.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
