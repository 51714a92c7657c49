//! What every mode shares: the live tracks, the IoU association of a detector answer with the tracks' boxes
//! at the answer's frame, keep-alive and the motion log, the output rows, and the frames handed to the
//! detector. The modes ([`super::published`], [`super::plus`], [`super::baselines`]) move the boxes; they
//! see the tracks and a [`Ctx`]: the parameters, the current frame, the detector's frames and the scratch
//! buffers.
//!
//! Once warm, nothing here allocates: the scratch buffers keep their size, and the tracks that end are kept
//! ([`Core::finish_frame`]) for the next births, with their buffers. The only allocation of a frame is the
//! `Vec<Track>` of its output ([`Core::output`]), which the caller keeps.

use super::frames::PyramidHistory;
use super::mode::Mode;
use super::params::LookbackParams;
use super::track::{LbTrack, Phase, Snapshots};
use crate::assignment::{Assignment, LapSolver};
use crate::flow::{
    CornerParams, CornerWorkspace, GrayImage, LkResult, LkWorkspace, Point2, good_features_to_track,
};
use crate::geometry::{BBox, Matrix, PixelConvention, iou_matrix_into};
use crate::trackers::Matcher;
use crate::types::{Detection, Track};
use std::collections::VecDeque;

/// The speed-adaptive search region: the box grown by `growth`, or by the radius the track can have moved
/// in `frames_elapsed` frames, `r = (v / framerate) * frames_elapsed` pixels each side (`v` in pixels per
/// second), whichever is larger (antelope paper, formulas 3-4).
///
/// ```
/// use kestrel::BBox;
/// use kestrel::lookback::speed_adaptive_roi;
/// let b = BBox::from_tlwh(100.0, 100.0, 50.0, 20.0);
/// // Slow: the 1.2x growth (5 px and 2 px each side).
/// assert_eq!(speed_adaptive_roi(&b, 30.0, 30.0, 1, 1.2), BBox::from_tlwh(95.0, 98.0, 60.0, 24.0));
/// // 300 px/s at 30 fps over 2 frames: r = 20 px each side.
/// assert_eq!(speed_adaptive_roi(&b, 300.0, 30.0, 2, 1.2), BBox::from_tlwh(80.0, 80.0, 90.0, 60.0));
/// ```
pub fn speed_adaptive_roi(
    b: &BBox,
    speed_px_per_s: f64,
    framerate: f64,
    frames_elapsed: usize,
    growth: f64,
) -> BBox {
    let r = if framerate > 0.0 {
        speed_px_per_s / framerate * frames_elapsed as f64
    } else {
        0.0
    };
    let mx = (b.width() * (growth - 1.0) / 2.0).max(r);
    let my = (b.height() * (growth - 1.0) / 2.0).max(r);
    BBox::new(b.x1 - mx, b.y1 - my, b.x2 + mx, b.y2 + my)
}

/// Buffers reused every frame (each grows to the largest size it is asked for, then stays).
#[derive(Default)]
pub(crate) struct Scratch {
    pub pts: Vec<Point2>,
    pub res: Vec<LkResult>,
    pub corners: Vec<Point2>,
    pub lk: LkWorkspace,
    pub cw: CornerWorkspace,
    pub ious: Matrix,
    pub det_boxes: Vec<BBox>,
    pub trk_boxes: Vec<BBox>,
    pub dx: Vec<f64>,
    pub dy: Vec<f64>,
    /// Point indices (lookback-plus: the points that carry a fresh box).
    pub sel: Vec<usize>,
    pub crop: GrayImage,
    pub cost: Matrix,
    pub lap: LapSolver,
    pub assignment: Assignment,
    /// The (track, detection) pairs of the answer being applied.
    pub pairs: Vec<(usize, usize)>,
    /// Whether each detection of the answer being applied was matched.
    pub det_used: Vec<bool>,
    /// Centre association: whether each track was matched, and the candidate pairs by distance.
    trk_used: Vec<bool>,
    cands: Vec<(f64, usize, usize)>,
    /// lookback-plus catch-up: each live point's index among the corners picked, the frames between the
    /// answer and now handed to the detector, the points' positions there (one row of points per frame),
    /// and the indices of the points kept at the end.
    pub idx: Vec<usize>,
    pub pending: Vec<usize>,
    pub at: Vec<Point2>,
    pub kept: Vec<usize>,
    /// Points of a snapshot while it is re-indexed.
    pub old: Vec<Point2>,
    /// lookback-plus: whether each track was matched by the answer being applied (`plus.confirm`).
    pub trk_matched: Vec<bool>,
    /// lookback-plus's second association (the trackers' IoU matcher): its rows (tracks) and columns
    /// (low-score detections), as indices and as boxes.
    matcher: Matcher,
    rows: Vec<usize>,
    cols: Vec<usize>,
    row_boxes: Vec<BBox>,
    col_boxes: Vec<BBox>,
}

/// How an answer is associated with the tracks.
#[derive(Debug, Clone, Copy)]
pub(crate) struct AssocParams {
    /// Centre association of what the IoU association left.
    pub centre: bool,
    /// ByteTrack's two stages (lookback-plus): detections scoring below `high` are associated second,
    /// only with the tracks left, at an IoU of at least `second_iou` (`high` 0: one stage).
    pub high: f64,
    pub second_iou: f64,
}

/// A detector answer for frame `j` being applied at frame `t`, with the pyramids of the frames between.
#[derive(Clone, Copy)]
pub(crate) struct Arrival<'h> {
    pub j: usize,
    pub t: usize,
    pub hist: &'h dyn PyramidHistory,
}

/// What a mode's step sees besides the tracks: the parameters, the frame rate, the current frame, the
/// latest frames handed to the detector, and the scratch buffers.
pub(crate) struct Ctx<'a> {
    pub p: &'a LookbackParams,
    pub frame_rate: f64,
    /// The frame the tracks' boxes refer to.
    pub now: Option<usize>,
    /// The latest frames handed to the detector, oldest first.
    pub offers: &'a VecDeque<usize>,
    pub s: &'a mut Scratch,
}

impl Ctx<'_> {
    /// L mode: picks up to `max_points` corners inside `roi` in frame `t` as the track's points; U when none
    /// is found.
    pub fn lock(
        &mut self,
        tr: &mut LbTrack,
        roi: BBox,
        t: usize,
        hist: &dyn PyramidHistory,
        max_points: usize,
    ) {
        tr.points.clear();
        tr.ok.clear();
        tr.snaps.clear();
        tr.centroid_lost = false;
        if let Some(pyr) = hist.get(t) {
            let params = CornerParams {
                max_corners: max_points,
                ..self.p.corners.clone()
            };
            roi_corners(pyr.base(), &params, &roi, self.s);
            tr.points.extend_from_slice(&self.s.corners);
            tr.ok.resize(tr.points.len(), true);
        }
        tr.phase = if tr.points.is_empty() {
            Phase::Untracked
        } else {
            Phase::Locking
        };
    }
}

/// The tracks and what every mode does with them.
pub(crate) struct Core {
    pub p: LookbackParams,
    pub frame_rate: f64,
    pub tracks: Vec<LbTrack>,
    /// Tracks that ended, kept with their buffers for the next births.
    spare: Vec<LbTrack>,
    next_id: u64,
    /// The frame the tracks' boxes refer to (the emitted frontier for `interp-delayed`).
    pub now: Option<usize>,
    /// The latest frames handed to the detector (at most as many as a track keeps snapshots).
    pub offers: VecDeque<usize>,
    pub s: Scratch,
    /// The most points a track of this mode follows (the room its buffers are made with).
    points_room: usize,
}

impl Core {
    /// The shared state of an engine for `mode`.
    pub fn new(mode: Mode, p: LookbackParams, frame_rate: f64) -> Self {
        let points_room = match mode {
            Mode::Lookback => p.lock_points,
            Mode::LookbackPlus => p.plus.points,
            _ => 0,
        };
        let mut s = Scratch::default();
        // The point buffer changes places with the tracks' (lookback-plus), so it gets the same room.
        s.pts.reserve(points_room);
        Core {
            p,
            frame_rate,
            tracks: Vec::new(),
            spare: Vec::new(),
            next_id: 1,
            now: None,
            offers: VecDeque::with_capacity(Snapshots::MAX),
            s,
            points_room,
        }
    }

    /// The tracks and the context a mode's step sees.
    pub fn split(&mut self) -> (Ctx<'_>, &mut Vec<LbTrack>) {
        (
            Ctx {
                p: &self.p,
                frame_rate: self.frame_rate,
                now: self.now,
                offers: &self.offers,
                s: &mut self.s,
            },
            &mut self.tracks,
        )
    }

    /// Forgets every track and frame (a new sequence), keeping the buffers.
    pub fn reset(&mut self) {
        self.spare.append(&mut self.tracks);
        self.next_id = 1;
        self.now = None;
        self.offers.clear();
    }

    /// Frame `k` was handed to the detector.
    pub fn offer(&mut self, k: usize) {
        if self.offers.len() >= Snapshots::MAX {
            self.offers.pop_front();
        }
        self.offers.push_back(k);
    }

    /// Frame `k`, handed to the detector earlier, will get no answer: its snapshots are dropped.
    pub fn withdraw(&mut self, k: usize) {
        self.offers.retain(|&f| f != k);
        for t in &mut self.tracks {
            t.snaps.retain(|s| s.frame != k);
        }
    }

    /// Snapshots, at detector frame `k`, the points of every track that selects against a fresh box (all
    /// tracks with `all`, else those in L) and holds no snapshot of `k` yet.
    pub fn snapshot_tracks(&mut self, k: usize, all: bool) {
        for t in &mut self.tracks {
            let has = t.snaps.newest().is_some_and(|s| s.frame == k);
            if (all || t.phase == Phase::Locking) && !has {
                t.snapshot(k);
            }
        }
    }

    /// Associates an answer for frame `j` with the tracks' boxes at `j`: the optimal IoU assignment, then,
    /// with `a.centre`, the centre association of what it left; with `a.high` above 0 (lookback-plus,
    /// ByteTrack's two stages) these see only the detections scoring at least `a.high`, and the others are
    /// then associated with the tracks still unmatched ([`Core::second_stage`]). The pairs are left in
    /// `s.pairs`, and whether each detection was matched in `s.det_used`.
    pub fn associate(&mut self, j: usize, dets: &[Detection], a: AssocParams) {
        let now = self.now;
        self.s.det_boxes.clear();
        self.s.det_boxes.extend(dets.iter().map(|d| d.bbox));
        self.s.trk_boxes.clear();
        self.s
            .trk_boxes
            .extend(self.tracks.iter().map(|t| t.box_at(j, now)));
        iou_matrix_into(
            &self.s.trk_boxes,
            &self.s.det_boxes,
            PixelConvention::Continuous,
            &mut self.s.ious,
        );
        if a.high > 0.0 {
            // The first stage sees no low-score detection: an IoU of -1 is below any threshold.
            for (c, d) in dets.iter().enumerate() {
                if d.score < a.high {
                    for r in 0..self.s.ious.rows() {
                        self.s.ious.set(r, c, -1.0);
                    }
                }
            }
        }
        iou_pairs(&mut self.s, self.p.iou_threshold);
        if a.centre {
            self.centre_pairs(dets, a.high);
        }
        if a.high > 0.0 {
            self.second_stage(dets, a.high, a.second_iou);
        }
        let s = &mut self.s;
        s.det_used.clear();
        s.det_used.resize(dets.len(), false);
        for &(_, d) in &s.pairs {
            s.det_used[d] = true;
        }
    }

    /// Adds to `s.pairs` the (track, detection) pairs the IoU association left, when the detection's
    /// centre lies in the track's search region (its box at the answer's frame, grown by `roi_growth` or by
    /// one frame of its speed), nearest centres first; detections scoring below `high` are left out.
    fn centre_pairs(&mut self, dets: &[Detection], high: f64) {
        let s = &mut self.s;
        let (trk, det) = (&s.trk_boxes, &s.det_boxes);
        s.trk_used.clear();
        s.trk_used.resize(trk.len(), false);
        s.det_used.clear();
        s.det_used.resize(det.len(), false);
        for &(t, d) in &s.pairs {
            s.trk_used[t] = true;
            s.det_used[d] = true;
        }
        s.cands.clear();
        for (ti, tb) in trk.iter().enumerate() {
            if s.trk_used[ti] {
                continue;
            }
            let speed = self.tracks[ti].speed(self.frame_rate);
            let region = speed_adaptive_roi(tb, speed, self.frame_rate, 1, self.p.roi_growth);
            let (tx, ty) = tb.center();
            for (di, db) in det.iter().enumerate() {
                let (cx, cy) = db.center();
                if !s.det_used[di] && dets[di].score >= high && region.contains(cx, cy) {
                    s.cands.push(((cx - tx).hypot(cy - ty), ti, di));
                }
            }
        }
        s.cands
            .sort_by(|a, b| a.0.total_cmp(&b.0).then((a.1, a.2).cmp(&(b.1, b.2))));
        for &(_, ti, di) in &s.cands {
            if !s.trk_used[ti] && !s.det_used[di] {
                s.trk_used[ti] = true;
                s.det_used[di] = true;
                s.pairs.push((ti, di));
            }
        }
    }

    /// ByteTrack's second association: the detections scoring below `high` and above [`LOW_SCORE`] with
    /// the tracks the first stage left, `1 - IoU` under the cost limit `1 - second_iou` through the
    /// trackers' [`Matcher`]; the pairs are added to `s.pairs`.
    fn second_stage(&mut self, dets: &[Detection], high: f64, second_iou: f64) {
        let s = &mut self.s;
        s.trk_used.clear();
        s.trk_used.resize(s.trk_boxes.len(), false);
        for &(t, _) in &s.pairs {
            s.trk_used[t] = true;
        }
        s.rows.clear();
        s.rows
            .extend((0..s.trk_boxes.len()).filter(|&t| !s.trk_used[t]));
        s.cols.clear();
        s.cols
            .extend((0..dets.len()).filter(|&c| dets[c].score < high && dets[c].score > LOW_SCORE));
        if s.rows.is_empty() || s.cols.is_empty() {
            return;
        }
        s.row_boxes.clear();
        s.row_boxes.extend(s.rows.iter().map(|&t| s.trk_boxes[t]));
        s.col_boxes.clear();
        s.col_boxes.extend(s.cols.iter().map(|&c| s.det_boxes[c]));
        s.matcher.iou_cost(
            &s.row_boxes,
            &s.col_boxes,
            PixelConvention::Continuous,
            None,
        );
        let limit = 1.0 - second_iou;
        s.matcher.assign(limit);
        for &(r, c) in &s.matcher.result.matches {
            if s.matcher.cost.get(r, c) <= limit {
                s.pairs.push((s.rows[r], s.cols[c]));
            }
        }
    }

    /// Ends the unconfirmed tracks that the answer just applied did not match (lookback-plus's
    /// `plus.confirm`, ByteTrack's unconfirmed tracks): `s.trk_matched[i]` says whether track `i` was.
    pub fn drop_unconfirmed(&mut self) {
        let mut live = 0;
        for i in 0..self.tracks.len() {
            let matched = self.s.trk_matched.get(i).copied().unwrap_or(false);
            if !self.tracks[i].confirmed && !matched {
                self.tracks[i].phase = Phase::Finished;
                continue;
            }
            self.tracks.swap(live, i);
            live += 1;
        }
        self.spare.extend(self.tracks.drain(live..));
    }

    /// Track `ti` was matched with `det` at frame `t` (after its mode updated the box).
    pub fn matched(&mut self, ti: usize, det: &Detection, t: usize) {
        let tr = &mut self.tracks[ti];
        tr.confirmed = true;
        tr.score = det.score;
        tr.class = det.class;
        tr.hits += 1;
        tr.last_match = t;
    }

    /// A new track for `det`, first applied at frame `t` (not yet in the list: its mode sets it up, then
    /// [`Core::tracks`] takes it), made from a track that ended when there is one.
    pub fn new_track(&mut self, det: &Detection, t: usize) -> LbTrack {
        let id = self.next_id;
        self.next_id += 1;
        let mut tr = self
            .spare
            .pop()
            .unwrap_or_else(|| LbTrack::with_room(self.p.history.max(2), self.points_room));
        tr.reset(id, det, t);
        tr
    }

    /// Keep-alive and the motion log at frame `k`: a track unmatched for more than `keep + lost` frames
    /// ends (its buffers are kept for a birth), one unmatched for more than `keep` is no longer output
    /// (lookback-plus's lost-track buffer); the others log their box and summed motion.
    pub fn finish_frame(&mut self, k: usize, keep: usize, lost: usize) {
        let history = self.p.history.max(2);
        // A stable partition: the live tracks keep their order (association and output read it).
        let mut live = 0;
        for i in 0..self.tracks.len() {
            let t = &mut self.tracks[i];
            let unmatched = k.saturating_sub(t.last_match);
            if unmatched > keep + lost {
                t.phase = Phase::Finished;
                continue;
            }
            t.hidden = unmatched > keep;
            t.log_frame(k, history);
            self.tracks.swap(live, i);
            live += 1;
        }
        self.spare.extend(self.tracks.drain(live..));
    }

    /// The live tracks as output rows (boxes at the current frame), but those not yet confirmed or lost
    /// (lookback-plus). One allocation, of the exact size (none without a track to output).
    pub fn output(&self) -> Vec<Track> {
        let now = self.now.unwrap_or(0);
        let shown = |t: &&LbTrack| t.confirmed && !t.hidden;
        let mut out = Vec::with_capacity(self.tracks.iter().filter(shown).count());
        out.extend(self.tracks.iter().filter(shown).map(|t| t.to_track(now)));
        out
    }

    /// The largest motion of any track since frame `j`, as a fraction of the shorter side of its box (0
    /// without tracks). A track born after `j` counts from birth.
    pub fn drift_since(&self, j: usize) -> f64 {
        self.tracks
            .iter()
            .map(|t| {
                let c = t.cum_at(j, self.now);
                let side = t.bbox.width().min(t.bbox.height()).max(1.0);
                (t.cum.0 - c.0).hypot(t.cum.1 - c.1) / side
            })
            .fold(0.0, f64::max)
    }
}

/// Detections scoring at most this are ignored by lookback-plus's second association (ByteTrack's).
const LOW_SCORE: f64 = 0.1;

/// IoU association between tracklets: the optimal assignment (Jonker-Volgenant, [`crate::assignment`])
/// on cost `1 - IoU`, pairs below `threshold` IoU never matched; into `s.pairs`.
fn iou_pairs(s: &mut Scratch, threshold: f64) {
    s.cost.reset(s.ious.rows(), s.ious.cols(), 0.0);
    for (c, v) in s.cost.as_mut_slice().iter_mut().zip(s.ious.as_slice()) {
        *c = 1.0 - v;
    }
    s.lap.solve(&s.cost, 1.0 - threshold, &mut s.assignment);
    let ious = &s.ious;
    s.pairs.clear();
    s.pairs.extend(
        s.assignment
            .matches
            .iter()
            .copied()
            .filter(|&(r, c)| ious.get(r, c) >= threshold),
    );
}

/// Corners inside `roi`, computed on a crop around it: the flow module's ROI variant scores the whole
/// frame, so cropping keeps the cost of a track proportional to its box. The crop keeps enough border for
/// the derivative, block and non-maximum windows, so the corners are the ones the whole frame would give.
pub(crate) fn roi_corners(img: &GrayImage, params: &CornerParams, roi: &BBox, s: &mut Scratch) {
    s.corners.clear();
    let roi = roi.clipped(img.width as f64, img.height as f64);
    if !roi.is_valid() || img.width < 3 || img.height < 3 {
        return;
    }
    let pad = (params.block_size / 2 + 3) as f64;
    let x0 = (roi.x1.floor() - pad).max(0.0) as usize;
    let y0 = (roi.y1.floor() - pad).max(0.0) as usize;
    let x1 = ((roi.x2.ceil() + pad + 1.0) as usize).min(img.width);
    let y1 = ((roi.y2.ceil() + pad + 1.0) as usize).min(img.height);
    if x1 <= x0 + 2 || y1 <= y0 + 2 {
        return;
    }
    let (cw, ch) = (x1 - x0, y1 - y0);
    s.crop.width = cw;
    s.crop.height = ch;
    s.crop.data.clear();
    for y in y0..y1 {
        s.crop
            .data
            .extend_from_slice(&img.data[y * img.width + x0..y * img.width + x1]);
    }
    let local = roi.translated(-(x0 as f64), -(y0 as f64));
    good_features_to_track(&s.crop, params, Some(local), &mut s.cw, &mut s.corners);
    for p in &mut s.corners {
        p.x += x0 as f32;
        p.y += y0 as f32;
    }
}
