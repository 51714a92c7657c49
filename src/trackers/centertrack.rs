//! CenterTrack's tracker (Zhou, Koltun, Krähenbühl, "Tracking Objects as Points", ECCV 2020), as its
//! `src/lib/utils/tracker.py` (xingyizhou/CenterTrack @ e4e7534) defines it, with the low-score recovery
//! of the efficient-tracking thesis (chapter 6) as an option.
//!
//! Objects are points. Each detection's centre is moved back, by an offset, to where the object was in the
//! previous frame; then, in score order, detection `i` takes the nearest remaining previous-frame track
//! centre `j` by squared distance. The pair is valid only when that distance is at most the track's box
//! area and at most the detection's box area (a radius that grows with the object) and the classes agree.
//! Unmatched detections scoring above `new_thresh` start tracks; an unmatched track is kept while its `age`
//! is below `max_age` (the default -1 drops it at once).
//!
//! The offset comes from one of:
//!
//! - (a) nothing: zero, which makes the network-free tracker a pure greedy centre matcher (the default, and
//!   what [`Tracker::update`] does);
//! - (b) `offset = kalman`: each track's constant-velocity Kalman filter ([`XyahKalman`]) predicts where its
//!   centre is now, which is the same as moving every detection back by that track's predicted motion;
//! - (c) `offset = flow`, optical flow: [`FlowOffsets`] gives each detection the median motion of the
//!   corner points inside its box from this frame back to the previous one; pass them to
//!   [`CenterTrack::update_with_offsets`] (the tracker has no frames: its plain [`Tracker::update`] is
//!   offset (a) whatever `offset` says; `kestrel track --set offset=flow` computes them from the frames).
//!
//! `recover_low = true` adds the thesis's step between the matching and the births: detections scoring in
//! `(low_thresh, track_thresh]` are matched to the tracks left unmatched, greedily in score order, within
//! the same radius and class gate, so a track survives a frame where its object's score dips.
//!
//! As in the original, boxes, centres, areas and distances are single precision (its `float32` arrays),
//! a matched track takes its detection's box and score, and the frame's tracks come out in the original's
//! order: matched detections in score order, recovered ones, new tracks, then kept unmatched tracks (at
//! their last box, or the Kalman prediction with `offset = kalman`). Identities start at 1 per instance.
//!
//! ```
//! use kestrel::trackers::{CenterTrack, CenterTrackParams, Tracker};
//! use kestrel::{BBox, Detection};
//! let mut tracker = CenterTrack::new(CenterTrackParams::default());
//! let car = |x: f64, score: f64| Detection::with_class(BBox::new(x, 100.0, x + 40.0, 130.0), score, 2);
//! assert_eq!(tracker.update(&[car(100.0, 5.0)])[0].id, 1);
//! // 10 px of motion: 100 px² of squared distance, within the 1200 px² box area.
//! assert_eq!(tracker.update(&[car(110.0, 5.0)])[0].id, 1);
//! // 40 px: 1600 px² > 1200 px², so a new track.
//! assert_eq!(tracker.update(&[car(150.0, 5.0)])[0].id, 2);
//! ```

use super::params::{FromDefault, ParamDef, ParamValue, Params, known_names, tracker_params};
use super::{IdCounter, Tracker};
use crate::assignment::{Assignment, LapSolver};
use crate::error::{Error, Result};
use crate::flow::{
    CornerParams, CornerWorkspace, LkParams, LkResult, LkWorkspace, Point2, Pyramid,
    corners_masked, track_points,
};
use crate::geometry::{BBox, Matrix};
use crate::motion::{XyahKalman, XyahState};
use crate::types::{Detection, Track, TrackState};

tracker_params! {
    /// CenterTrack's tracker parameters under the original option names, with the settings of its KITTI
    /// experiment (`experiments/kitti_half.sh --track_thresh 0.4` after `opts.parse`'s tracking rules;
    /// `max_age -1`, greedy matching). Scores are the detector's own scale (PointRCNN's are logits).
    pub struct CenterTrackParams for "centertrack" {
        /// Detections scoring above this are tracked (the detector's out_thresh, which opts.parse raises
        /// to track_thresh); with recover_low, those in (low_thresh, track_thresh] are only recovered.
        track_thresh: f64 = 0.4,
        /// Unmatched detections scoring above this start new tracks.
        new_thresh: f64 = 0.4,
        /// An unmatched track is kept, and reported at its last box, while its age (frames since its last
        /// match, plus one) is below max_age; -1, 0 or 1 drop it at once.
        max_age: i32 = -1,
        /// Minimum-cost assignment of the gated distances instead of the greedy matching (the original
        /// uses scikit-learn's Hungarian solver; this one is Jonker-Volgenant, which may break ties
        /// differently).
        hungarian: bool = false,
        /// Where each detection's offset comes from: none = offset (a), zero; kalman = offset (b), a
        /// constant-velocity Kalman filter per track (DeepSORT's x, y, a, h filter) predicts each track's
        /// centre in the new frame, and detections are matched to the predictions; flow = offset (c), the
        /// median optical flow of the points in each box back to the previous frame (needs the frames:
        /// kestrel track with --frames or --video; in the library, FlowOffsets and update_with_offsets).
        offset: Offset = "none",
        /// The thesis's low-score recovery: detections scoring in (low_thresh, track_thresh] are matched
        /// to the tracks left unmatched (same radius and class gate) before new tracks start.
        recover_low: bool = false,
        /// Lower bound of the scores recover_low considers (exclusive; ByteTrack's bound for scores in
        /// [0, 1]).
        low_thresh: f64 = 0.1,
    }
}

/// The `offset` parameter: where the motion that moves each detection's centre back to the previous frame
/// comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Offset {
    /// (a) Zero.
    None,
    /// (b) Each track's Kalman prediction.
    Kalman,
    /// (c) Optical flow on the frames ([`FlowOffsets`], given to [`CenterTrack::update_with_offsets`]).
    Flow,
}

impl Offset {
    /// The names `--set offset=...` takes, in declaration order.
    pub const NAMES: [&'static str; 3] = ["none", "kalman", "flow"];

    /// The parameter's text.
    pub fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }
}

impl std::fmt::Display for Offset {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl ParamValue for Offset {
    const KIND: &'static str = "none|kalman|flow";
    fn parse_str(s: &str) -> std::result::Result<Self, String> {
        match s.trim() {
            "none" => Ok(Offset::None),
            "kalman" => Ok(Offset::Kalman),
            "flow" => Ok(Offset::Flow),
            other => Err(format!(
                "expected one of {}, found {other:?}",
                Offset::NAMES.join(", ")
            )),
        }
    }
    fn from_toml(v: &toml::Value) -> std::result::Result<Self, String> {
        match v {
            toml::Value::String(s) => Self::parse_str(s),
            other => Err(format!(
                "expected one of the strings {}, found {other}",
                Offset::NAMES.join(", ")
            )),
        }
    }
    fn to_text(&self) -> String {
        self.name().to_string()
    }
}

impl FromDefault<&'static str> for Offset {
    /// The declared default, a name of [`Offset::NAMES`] (checked by this module's tests).
    fn from_default(literal: &'static str) -> Self {
        Self::parse_str(literal).unwrap_or(Offset::None)
    }
}

/// What the original adds to the distance of a pair that may not match (`invalid * 1e18`).
const INVALID: f64 = 1e18;
/// The greedy matching's acceptance bound (`dist[i][j] < 1e16`).
const ACCEPT: f64 = 1e16;

/// One track: the original's result dict (box, centre, score, class, id, age, active), plus the Kalman
/// state of offset (b).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
struct CtTrack {
    id: u64,
    bbox: [f32; 4],
    ct: [f32; 2],
    score: f64,
    class: i32,
    /// 1 when matched in the last frame, +1 for every frame kept unmatched.
    age: i32,
    /// Consecutive matched frames (0 while unmatched).
    active: u32,
    hits: u32,
    /// Frames since the track was born.
    frames: u32,
    /// The detection (index in this frame's input) that started or continued the track this frame;
    /// `None` while it is kept unmatched.
    det_index: Option<u32>,
    kf: Option<XyahState>,
}

/// A detection as the original feeds it: float32 box, centre and area.
#[derive(Debug, Clone, Copy)]
struct Item {
    bbox: [f32; 4],
    ct: [f32; 2],
    /// The centre moved back by the offset (`ct + tracking`).
    moved: [f32; 2],
    size: f32,
    score: f64,
    class: i32,
    /// Position in the frame's input.
    index: u32,
}

impl Item {
    fn new(index: usize, d: &Detection, offset: [f32; 2]) -> Item {
        let b = [
            d.bbox.x1 as f32,
            d.bbox.y1 as f32,
            d.bbox.x2 as f32,
            d.bbox.y2 as f32,
        ];
        let ct = [(b[0] + b[2]) / 2.0, (b[1] + b[3]) / 2.0];
        Item {
            bbox: b,
            ct,
            moved: [ct[0] + offset[0], ct[1] + offset[1]],
            size: (b[2] - b[0]) * (b[3] - b[1]),
            score: d.score,
            class: d.class,
            index: index as u32,
        }
    }
}

fn area(b: &[f32; 4]) -> f32 {
    (b[2] - b[0]) * (b[3] - b[1])
}

fn to_bbox(b: &[f32; 4]) -> BBox {
    BBox::new(b[0] as f64, b[1] as f64, b[2] as f64, b[3] as f64)
}

fn xyah(b: &[f32; 4]) -> [f64; 4] {
    let [x1, y1, x2, y2] = b.map(f64::from);
    let (w, h) = (x2 - x1, y2 - y1);
    [x1 + w / 2.0, y1 + h / 2.0, w / h, h]
}

/// The CenterTrack tracker.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct CenterTrack {
    params: CenterTrackParams,
    kf: XyahKalman,
    tracks: Vec<CtTrack>,
    ids: IdCounter,
    // Per-frame buffers, reused.
    #[serde(skip)]
    items: Vec<Item>,
    #[serde(skip)]
    low: Vec<Item>,
    /// Where each track is compared: its centre, or its Kalman prediction.
    #[serde(skip)]
    track_pos: Vec<[f32; 2]>,
    #[serde(skip)]
    dist: Matrix,
    #[serde(skip)]
    cost: Matrix,
    #[serde(skip)]
    taken: Vec<bool>,
    #[serde(skip)]
    matches: Vec<(usize, usize)>,
    #[serde(skip)]
    recovered: Vec<(usize, usize)>,
    #[serde(skip)]
    item_taken: Vec<bool>,
    #[serde(skip)]
    unmatched_tracks: Vec<usize>,
    #[serde(skip)]
    solver: LapSolver,
    #[serde(skip)]
    assignment: Assignment,
    #[serde(skip)]
    next: Vec<CtTrack>,
    #[serde(skip)]
    output: Vec<Track>,
}

impl CenterTrack {
    /// A tracker with these parameters.
    pub fn new(params: CenterTrackParams) -> Self {
        CenterTrack {
            params,
            kf: XyahKalman::new(),
            tracks: Vec::new(),
            ids: IdCounter::default(),
            items: Vec::new(),
            low: Vec::new(),
            track_pos: Vec::new(),
            dist: Matrix::default(),
            cost: Matrix::default(),
            taken: Vec::new(),
            matches: Vec::new(),
            recovered: Vec::new(),
            item_taken: Vec::new(),
            unmatched_tracks: Vec::new(),
            solver: LapSolver::new(),
            assignment: Assignment::default(),
            next: Vec::new(),
            output: Vec::new(),
        }
    }

    /// The parameters.
    pub fn params(&self) -> &CenterTrackParams {
        &self.params
    }

    /// One frame with an offset per detection (`offsets[i]` moves `detections[i]`'s centre back to the
    /// previous frame, CenterTrack's `tracking` output; [`FlowOffsets`] computes them from frames).
    ///
    /// # Panics
    /// When `offsets` and `detections` differ in length.
    pub fn update_with_offsets(
        &mut self,
        detections: &[Detection],
        offsets: &[[f32; 2]],
    ) -> &[Track] {
        assert_eq!(detections.len(), offsets.len(), "one offset per detection");
        self.step(detections, |i| offsets[i])
    }

    fn step(&mut self, detections: &[Detection], offset: impl Fn(usize) -> [f32; 2]) -> &[Track] {
        let p = &self.params;
        // The detector's output: scores above the threshold, best first (stable: ties keep their order).
        self.items.clear();
        self.low.clear();
        for (i, d) in detections.iter().enumerate() {
            if d.score > p.track_thresh {
                self.items.push(Item::new(i, d, offset(i)));
            } else if p.recover_low && d.score > p.low_thresh {
                self.low.push(Item::new(i, d, offset(i)));
            }
        }
        let by_score = |a: &Item, b: &Item| b.score.total_cmp(&a.score);
        self.items.sort_by(by_score);
        self.low.sort_by(by_score);

        // Offset (b): every track predicted into this frame.
        if p.offset == Offset::Kalman {
            for t in &mut self.tracks {
                if let Some(st) = &mut t.kf {
                    self.kf.predict(st);
                }
            }
        }
        self.track_pos.clear();
        self.track_pos
            .extend(self.tracks.iter().map(|t| match &t.kf {
                Some(st) => [st.mean[0] as f32, st.mean[1] as f32],
                None => t.ct,
            }));

        // Association: gated squared distances, then greedy (or minimum-cost) matching.
        self.unmatched_tracks.clear();
        self.unmatched_tracks.extend(0..self.tracks.len());
        let hungarian = p.hungarian;
        Self::gated_distances(
            &self.items,
            &self.tracks,
            &self.track_pos,
            &self.unmatched_tracks,
            &mut self.dist,
        );
        self.matches.clear();
        if hungarian {
            Self::hungarian(
                &self.dist,
                &mut self.cost,
                &mut self.solver,
                &mut self.assignment,
                &mut self.matches,
            );
        } else {
            Self::greedy(&mut self.dist, &mut self.matches);
        }
        self.taken.clear();
        self.taken.resize(self.tracks.len(), false);
        for &(_, j) in &self.matches {
            self.taken[j] = true;
        }
        self.unmatched_tracks.retain(|&j| !self.taken[j]);

        // The thesis's recovery: low-score detections against the tracks left unmatched.
        self.recovered.clear();
        if self.params.recover_low && !self.low.is_empty() && !self.unmatched_tracks.is_empty() {
            Self::gated_distances(
                &self.low,
                &self.tracks,
                &self.track_pos,
                &self.unmatched_tracks,
                &mut self.dist,
            );
            Self::greedy(&mut self.dist, &mut self.recovered);
            for m in &mut self.recovered {
                m.1 = self.unmatched_tracks[m.1];
                self.taken[m.1] = true;
            }
            self.unmatched_tracks.retain(|&j| !self.taken[j]);
        }

        self.item_taken.clear();
        self.item_taken.resize(self.items.len(), false);
        for &(i, _) in &self.matches {
            self.item_taken[i] = true;
        }

        self.next.clear();
        self.output.clear();
        for k in 0..self.matches.len() {
            let (i, j) = self.matches[k];
            let item = self.items[i];
            self.continue_track(j, &item);
        }
        for k in 0..self.recovered.len() {
            let (i, j) = self.recovered[k];
            let item = self.low[i];
            self.continue_track(j, &item);
        }
        // Private detections: every unmatched one above new_thresh starts a track.
        for i in 0..self.items.len() {
            if self.item_taken[i] || self.items[i].score <= self.params.new_thresh {
                continue;
            }
            let item = self.items[i];
            let kf =
                (self.params.offset == Offset::Kalman).then(|| self.kf.initiate(xyah(&item.bbox)));
            let t = CtTrack {
                id: self.ids.next_id(),
                bbox: item.bbox,
                ct: item.ct,
                score: item.score,
                class: item.class,
                age: 1,
                active: 1,
                hits: 1,
                frames: 1,
                det_index: Some(item.index),
                kf,
            };
            self.push(t);
        }
        // Unmatched tracks: kept while young enough, at their place (the original's zero velocity `v`)
        // or, with the Kalman filter, at its prediction.
        for k in 0..self.unmatched_tracks.len() {
            let j = self.unmatched_tracks[k];
            let mut t = self.tracks[j].clone();
            if t.age >= self.params.max_age {
                continue;
            }
            t.age += 1;
            t.active = 0;
            t.frames += 1;
            t.det_index = None;
            if let Some(st) = &t.kf {
                let [l, tp, w, h] = st.tlwh();
                t.bbox = [l as f32, tp as f32, (l + w) as f32, (tp + h) as f32];
                t.ct = [st.mean[0] as f32, st.mean[1] as f32];
            }
            self.push(t);
        }
        std::mem::swap(&mut self.tracks, &mut self.next);
        &self.output
    }

    /// Track `j` continues with `item`: the original copies the detection and carries the id over.
    fn continue_track(&mut self, j: usize, item: &Item) {
        let old = &self.tracks[j];
        let mut kf = old.kf.clone();
        if let Some(st) = &mut kf {
            self.kf.update(st, &xyah(&item.bbox));
        }
        let t = CtTrack {
            id: old.id,
            bbox: item.bbox,
            ct: item.ct,
            score: item.score,
            class: item.class,
            age: 1,
            active: old.active + 1,
            hits: old.hits + 1,
            frames: old.frames + 1,
            det_index: Some(item.index),
            kf,
        };
        self.push(t);
    }

    fn push(&mut self, t: CtTrack) {
        self.output.push(Track {
            id: t.id,
            bbox: to_bbox(&t.bbox),
            score: t.score,
            class: t.class,
            state: if t.active > 0 {
                TrackState::Tracked
            } else {
                TrackState::Lost
            },
            age: t.frames,
            hits: t.hits,
            time_since_update: (t.age - 1) as u32,
            det_index: t.det_index,
        });
        self.next.push(t);
    }

    /// `dist[i][k]` = squared distance between item `i`'s moved centre and track `cols[k]`'s position,
    /// in float32, plus 1e18 where it exceeds either box's area or the classes differ.
    fn gated_distances(
        items: &[Item],
        tracks: &[CtTrack],
        pos: &[[f32; 2]],
        cols: &[usize],
        dist: &mut Matrix,
    ) {
        dist.reset(items.len(), cols.len(), 0.0);
        for (i, it) in items.iter().enumerate() {
            for (d, &j) in dist.row_mut(i).iter_mut().zip(cols) {
                let t = &tracks[j];
                let dx = pos[j][0] - it.moved[0];
                let dy = pos[j][1] - it.moved[1];
                let d2 = dx * dx + dy * dy;
                let invalid = d2 > area(&t.bbox) || d2 > it.size || it.class != t.class;
                *d = d2 as f64 + if invalid { INVALID } else { 0.0 };
            }
        }
    }

    /// `greedy_assignment`: each row in turn takes its cheapest column (the first on ties) when that costs
    /// below 1e16, and the column is closed.
    fn greedy(dist: &mut Matrix, out: &mut Vec<(usize, usize)>) {
        out.clear();
        if dist.cols() == 0 {
            return;
        }
        for i in 0..dist.rows() {
            let row = dist.row(i);
            let mut j = 0;
            for (k, &v) in row.iter().enumerate() {
                if v < row[j] {
                    j = k;
                }
            }
            if row[j] < ACCEPT {
                for r in 0..dist.rows() {
                    dist.set(r, j, INVALID);
                }
                out.push((i, j));
            }
        }
    }

    /// The minimum-cost assignment of the valid pairs (the invalid ones can never be matched), in row order.
    fn hungarian(
        dist: &Matrix,
        cost: &mut Matrix,
        solver: &mut LapSolver,
        assignment: &mut Assignment,
        out: &mut Vec<(usize, usize)>,
    ) {
        out.clear();
        cost.reset(dist.rows(), dist.cols(), 0.0);
        for (c, &d) in cost.as_mut_slice().iter_mut().zip(dist.as_slice()) {
            *c = if d > ACCEPT { f64::INFINITY } else { d };
        }
        solver.solve(cost, f64::INFINITY, assignment);
        out.extend_from_slice(&assignment.matches);
    }
}

impl Tracker for CenterTrack {
    fn update(&mut self, detections: &[Detection]) -> &[Track] {
        self.step(detections, |_| [0.0, 0.0])
    }

    fn reset(&mut self) {
        self.tracks.clear();
        self.ids.reset();
        self.output.clear();
    }
}

/// Offset (c): per detection, the median optical flow of the corner points inside its box, from the
/// current frame back to the previous one (CenterTrack's `tracking` output, measured instead of learned).
///
/// Corners are found once per frame inside the union of the detection boxes (Shi-Tomasi, the flow module's
/// [`corners_masked`]), tracked into the previous frame with pyramidal Lucas-Kanade ([`track_points`]);
/// each box takes the component-wise median of `previous - current` over its points found. A box with
/// fewer than `min_points` such points gets offset 0, offset (a).
#[derive(Debug, Clone)]
pub struct FlowOffsets {
    /// Corner detector settings (at most `max_corners` over all boxes together).
    pub corners: CornerParams,
    /// Lucas-Kanade settings.
    pub lk: LkParams,
    /// Fewer points found in a box than this: offset 0.
    pub min_points: usize,
    mask: Vec<u8>,
    points: Vec<Point2>,
    results: Vec<LkResult>,
    corner_ws: CornerWorkspace,
    lk_ws: LkWorkspace,
    dx: Vec<f32>,
    dy: Vec<f32>,
}

impl Default for FlowOffsets {
    fn default() -> Self {
        FlowOffsets {
            corners: CornerParams {
                max_corners: 2000,
                min_distance: 3.0,
                ..CornerParams::default()
            },
            lk: LkParams::default(),
            min_points: 3,
            mask: Vec::new(),
            points: Vec::new(),
            results: Vec::new(),
            corner_ws: CornerWorkspace::default(),
            lk_ws: LkWorkspace::default(),
            dx: Vec::new(),
            dy: Vec::new(),
        }
    }
}

impl FlowOffsets {
    /// Fills `out` with one offset per detection: where its centre was in `prev` relative to `cur`.
    /// Both pyramids are built from the frames' grayscale images (same size).
    pub fn compute(
        &mut self,
        prev: &Pyramid,
        cur: &Pyramid,
        detections: &[Detection],
        out: &mut Vec<[f32; 2]>,
    ) {
        out.clear();
        out.resize(detections.len(), [0.0, 0.0]);
        let img = cur.base();
        let (w, h) = (img.width, img.height);
        if detections.is_empty() || w < 3 || h < 3 {
            return;
        }
        self.mask.clear();
        self.mask.resize(w * h, 0);
        for d in detections {
            let b = d.bbox.clipped(w as f64, h as f64);
            if !b.is_valid() {
                continue;
            }
            let (x0, y0) = (b.x1.ceil() as usize, b.y1.ceil() as usize);
            let x1 = ((b.x2.floor() + 1.0) as usize).min(w);
            let y1 = ((b.y2.floor() + 1.0) as usize).min(h);
            for y in y0..y1 {
                if x0 < x1 {
                    self.mask[y * w + x0..y * w + x1].fill(1);
                }
            }
        }
        corners_masked(
            img,
            &self.corners,
            Some(&self.mask),
            &mut self.corner_ws,
            &mut self.points,
        );
        track_points(
            cur,
            prev,
            &self.points,
            &self.lk,
            &mut self.lk_ws,
            &mut self.results,
        );
        for (d, o) in detections.iter().zip(out.iter_mut()) {
            self.dx.clear();
            self.dy.clear();
            for (p, r) in self.points.iter().zip(&self.results) {
                if r.found && d.bbox.contains(p.x as f64, p.y as f64) {
                    self.dx.push(r.point.x - p.x);
                    self.dy.push(r.point.y - p.y);
                }
            }
            if self.dx.len() >= self.min_points.max(1) {
                *o = [median(&mut self.dx), median(&mut self.dy)];
            }
        }
    }
}

/// The median (the mean of the two middle values for an even count) of a non-empty slice.
fn median(v: &mut [f32]) -> f32 {
    v.sort_unstable_by(f32::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn det(x1: f64, y1: f64, x2: f64, y2: f64, score: f64, class: i32) -> Detection {
        Detection::with_class(BBox::new(x1, y1, x2, y2), score, class)
    }

    fn ids(t: &[Track]) -> Vec<u64> {
        t.iter().map(|t| t.id).collect()
    }

    #[test]
    fn greedy_in_score_order_takes_the_nearest_remaining_centre() {
        let mut ct = CenterTrack::new(CenterTrackParams::default());
        // Two cars 20 px apart (boxes 30 x 30: radius² 900).
        let out = ids(ct.update(&[
            det(0.0, 0.0, 30.0, 30.0, 2.0, 2),
            det(20.0, 0.0, 50.0, 30.0, 1.0, 2),
        ]));
        assert_eq!(out, vec![1, 2]);
        // Both move to x = 12 and x = 8 (centres 27 and 23): the higher score (listed second) goes
        // first and takes the nearest centre: |27 - 15|² = 144 vs |27 - 35|² = 64, so track 2.
        let out = ct.update(&[
            det(8.0, 0.0, 38.0, 30.0, 1.0, 2),
            det(12.0, 0.0, 42.0, 30.0, 3.0, 2),
        ]);
        assert_eq!(ids(out), vec![2, 1]);
        assert_eq!(out[0].bbox.x1, 12.0);
        // Tracks at centres 27 (id 2) and 23 (id 1); a detection at 27 + 31: 961 > 900, outside both
        // radii: a new id. At 27 + 30 (900, equality is valid) it is id 2's.
        assert_eq!(
            ids(ct.update(&[det(42.0, 0.0, 72.0, 30.0, 3.0, 2)])),
            vec![2]
        );
        let out = ct.update(&[det(73.0, 0.0, 103.0, 30.0, 3.0, 2)]);
        assert_eq!(ids(out), vec![3]);
    }

    #[test]
    fn gates_radius_by_both_areas_and_by_class() {
        let mut ct = CenterTrack::new(CenterTrackParams::default());
        ct.update(&[det(0.0, 0.0, 100.0, 100.0, 1.0, 2)]);
        // A small box 20 px from the big one's centre: 400 <= 10000 (track) but > 10 x 10 = 100 (item).
        assert_eq!(
            ids(ct.update(&[det(60.0, 45.0, 70.0, 55.0, 1.0, 2)])),
            vec![2]
        );
        // Same place, other class: never matched.
        assert_eq!(
            ids(ct.update(&[det(60.0, 45.0, 70.0, 55.0, 1.0, 1)])),
            vec![3]
        );
        // Equality is valid (`dist > size` is the invalid test): 10 px from a 10 x 10 box.
        assert_eq!(
            ids(ct.update(&[det(70.0, 45.0, 80.0, 55.0, 1.0, 1)])),
            vec![3]
        );
    }

    #[test]
    fn thresholds_and_max_age() {
        let p = CenterTrackParams {
            max_age: 3,
            ..Default::default()
        };
        let mut ct = CenterTrack::new(p);
        // 0.4 is not above track_thresh: dropped.
        assert!(ct.update(&[det(0.0, 0.0, 10.0, 10.0, 0.4, 2)]).is_empty());
        assert_eq!(ct.update(&[det(0.0, 0.0, 10.0, 10.0, 0.5, 2)]).len(), 1);
        // Unmatched: kept for max_age - 1 = 2 frames, reported at the last box, then dropped.
        for expect in [2, 3] {
            let out = ct.update(&[]);
            assert_eq!(out.len(), 1);
            assert_eq!(out[0].state, TrackState::Lost);
            assert_eq!(out[0].time_since_update, expect - 1);
            assert_eq!(out[0].bbox, BBox::new(0.0, 0.0, 10.0, 10.0));
        }
        assert!(ct.update(&[]).is_empty());
        let out = ids(ct.update(&[det(0.0, 0.0, 10.0, 10.0, 0.5, 2)]));
        assert_eq!(out, vec![2]);
    }

    #[test]
    fn new_thresh_above_track_thresh_matches_but_does_not_start() {
        let p = CenterTrackParams {
            new_thresh: 0.8,
            ..Default::default()
        };
        let mut ct = CenterTrack::new(p);
        assert!(ct.update(&[det(0.0, 0.0, 10.0, 10.0, 0.6, 2)]).is_empty());
        assert_eq!(
            ids(ct.update(&[det(0.0, 0.0, 10.0, 10.0, 0.9, 2)])),
            vec![1]
        );
        assert_eq!(
            ids(ct.update(&[det(1.0, 0.0, 11.0, 10.0, 0.6, 2)])),
            vec![1]
        );
    }

    #[test]
    fn recovery_matches_low_scores_to_unmatched_tracks_only() {
        let frames = |recover: bool| {
            let p = CenterTrackParams {
                recover_low: recover,
                low_thresh: 0.1,
                ..Default::default()
            };
            let mut ct = CenterTrack::new(p);
            ct.update(&[
                det(0.0, 0.0, 20.0, 20.0, 0.9, 2),
                det(100.0, 0.0, 120.0, 20.0, 0.9, 2),
            ]);
            // Track 1 seen with a high score; track 2 only with 0.3; a third low one far away; one at 0.05.
            let out = ct.update(&[
                det(1.0, 0.0, 21.0, 20.0, 0.9, 2),
                det(102.0, 0.0, 122.0, 20.0, 0.3, 2),
                det(300.0, 0.0, 320.0, 20.0, 0.35, 2),
                det(2.0, 0.0, 22.0, 20.0, 0.05, 2),
            ]);
            out.iter().map(|t| (t.id, t.bbox.x1)).collect::<Vec<_>>()
        };
        assert_eq!(frames(false), vec![(1, 1.0)]);
        assert_eq!(frames(true), vec![(1, 1.0), (2, 102.0)]);
    }

    #[test]
    fn kalman_prediction_follows_a_fast_object() {
        // A 20 x 20 box (radius 20 px) at 15 px per frame, then 25: without an offset every frame after
        // the change starts a new id; the Kalman prediction carries the 15 px and is 10 px off.
        let run = |kalman: bool| {
            let mut ct = CenterTrack::new(CenterTrackParams {
                offset: if kalman { Offset::Kalman } else { Offset::None },
                ..Default::default()
            });
            let mut last = Vec::new();
            for f in 0..8 {
                let x = if f <= 4 {
                    15.0 * f as f64
                } else {
                    60.0 + 25.0 * (f - 4) as f64
                };
                last = ids(ct.update(&[det(x, 0.0, x + 20.0, 20.0, 1.0, 2)]));
            }
            last
        };
        assert_eq!(run(false), vec![4]);
        assert_eq!(run(true), vec![1]);
    }

    #[test]
    fn hungarian_finds_the_cheaper_total() {
        let setup = |hungarian: bool| {
            let mut ct = CenterTrack::new(CenterTrackParams {
                hungarian,
                ..Default::default()
            });
            ct.update(&[
                det(0.0, 0.0, 40.0, 40.0, 1.0, 2),
                det(30.0, 0.0, 70.0, 40.0, 1.0, 2),
            ]);
            // Centres 20 and 50 -> the best detection at 34 takes track 1 (14 < 16) greedily, leaving the
            // second (at 8, 12 px from track 1, 42 px from track 2: outside) unmatched.
            ids(ct.update(&[
                det(14.0, 0.0, 54.0, 40.0, 2.0, 2),
                det(-12.0, 0.0, 28.0, 40.0, 1.0, 2),
            ]))
        };
        assert_eq!(setup(false), vec![1, 3]);
        assert_eq!(setup(true), vec![2, 1]);
    }

    #[test]
    fn offsets_move_detections_back() {
        let mut ct = CenterTrack::new(CenterTrackParams::default());
        ct.update(&[det(0.0, 0.0, 20.0, 20.0, 1.0, 2)]);
        let d = [det(50.0, 0.0, 70.0, 20.0, 1.0, 2)];
        assert_eq!(ids(ct.update_with_offsets(&d, &[[-50.0, 0.0]])), vec![1]);
    }

    #[test]
    fn median_of_even_and_odd_counts() {
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&mut [4.0, 1.0, 3.0, 2.0]), 2.5);
    }

    #[test]
    fn offset_parameter() {
        let p = CenterTrackParams::default();
        assert_eq!(p.offset, Offset::None);
        let def = CenterTrackParams::DEFS
            .iter()
            .find(|d| d.name == "offset")
            .unwrap();
        assert_eq!((def.default, def.kind), ("none", "none|kalman|flow"));
        let mut q = p.clone();
        for (text, want) in [
            ("kalman", Offset::Kalman),
            ("flow", Offset::Flow),
            ("none", Offset::None),
        ] {
            q.set("offset", text).unwrap();
            assert_eq!(q.offset, want);
            assert_eq!(q.get("offset").unwrap(), text);
        }
        let e = q.set("offset", "optical").unwrap_err().to_string();
        assert!(e.contains("expected one of none, kalman, flow"), "{e}");
    }
}
