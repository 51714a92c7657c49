//! The engine every mode runs on, and the published look-back tracker (YOLBO IV.C-D).
//!
//! Per frame the pipeline calls, in this order:
//! 1. [`Engine::begin_frame`] — the motion step from the previous frame (optical flow on the pyramids the
//!    frame loop built once for this frame);
//! 2. [`Engine::apply_detections`] for every detector answer that became usable at this frame (answers
//!    for an older frame `j`: associated by IoU against the tracks' boxes *at frame j*, then marched);
//! 3. [`Engine::detector_frame`] when this frame was handed to the detector (the look-back modes snapshot
//!    their points there, so that the answer can be matched against them later), and
//!    [`Engine::offer_withdrawn`] when an earlier offer was replaced before the detector took it. Steps 2
//!    and 3 may come in either order: the real-time loop hands the frame over first, so the detector
//!    starts at once, and the tracks an answer then starts or re-locks are snapshotted as well;
//! 4. [`Engine::end_frame`] — keep-alive, the motion log, and the output of every finished frame.
//!
//! Track modes of the published tracker ([`Phase`]):
//! - **U**: nothing known yet. The frames sent to the detector are in U until their answer comes; a track
//!   whose ROI held no corner stays in U (its stale box is shown unmoved) until the next answer re-locks it.
//! - **L**: a stale box arrived at frame `t`: up to 15 Shi-Tomasi points inside the box grown 1.2x (or by
//!   the speed-adaptive radius) are picked in frame `t` and followed; the box moves with their mean motion.
//!   When the next answer (for the frame these points were snapshotted in) arrives, only points that lay
//!   inside that fresh box are kept, their mean motion marches the fresh box to the present, and the track
//!   hands over to T.
//! - **T**: only the box centroid is followed (single-point Lucas-Kanade) every frame; its motion is summed
//!   into a per-frame log, so an answer for frame `j` is marched to frame `t` by one vector addition,
//!   `cum(t) - cum(j)` (motion pre-calculation), which also snaps back the drift.
//! - **F**: no detection matched for more than keep-alive frames; the track ends.

use super::Mode;
use super::baselines;
use super::params::LookbackParams;
use super::pipeline::PyramidHistory;
use super::plus;
use crate::assignment::{Assignment, LapSolver};
use crate::flow::{
    CornerParams, CornerWorkspace, GrayImage, LkResult, LkWorkspace, Point2, Pyramid,
    good_features_to_track, track_points,
};
use crate::geometry::{BBox, Matrix, PixelConvention, iou_matrix_into};
use crate::types::{Detection, Track, TrackState};
use std::collections::VecDeque;

/// Track mode of the published tracker.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Untracked: no usable motion yet (box shown as detected).
    Untracked,
    /// Locking: ROI points followed until the next answer selects the ones on the object.
    Locking,
    /// Tracking: centroid followed, answers marched by the pre-calculated motion.
    Tracking,
    /// Finished: expired by keep-alive (never output).
    Finished,
}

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

#[derive(Debug, Clone, Copy)]
pub(crate) struct LogEntry {
    pub frame: usize,
    pub bbox: BBox,
    pub cum: (f64, f64),
}

/// Point positions at a frame handed to the detector.
#[derive(Debug, Clone, Default)]
pub(crate) struct Snapshot {
    pub frame: usize,
    pub points: Vec<Point2>,
}

/// One track with everything any mode keeps about it.
#[derive(Debug, Clone)]
pub(crate) struct LbTrack {
    pub id: u64,
    pub bbox: BBox,
    pub score: f64,
    pub class: i32,
    pub phase: Phase,
    pub born: usize,
    pub hits: u32,
    /// Frame at which the last matched answer was applied.
    pub last_match: usize,
    /// Summed motion since birth (the pre-calculated motion vector is a difference of two of these).
    pub cum: (f64, f64),
    /// Per-frame log of box and summed motion, newest last.
    pub log: VecDeque<LogEntry>,
    /// Smoothed velocity, pixels per frame.
    pub vel: (f64, f64),
    /// Followed points (L-mode lock points, or the points of lookback-plus).
    pub points: Vec<Point2>,
    /// Whether each point is still followed.
    pub ok: Vec<bool>,
    /// Point positions at detector frames, oldest first.
    pub snaps: VecDeque<Snapshot>,
    /// T mode: the centroid point was lost (re-lock through L at the next answer).
    pub centroid_lost: bool,
}

impl LbTrack {
    /// An empty stand-in used while a track is taken out of the list to be updated.
    pub fn placeholder() -> Self {
        LbTrack::new(0, &Detection::default(), 0)
    }

    fn new(id: u64, det: &Detection, frame: usize) -> Self {
        LbTrack {
            id,
            bbox: det.bbox,
            score: det.score,
            class: det.class,
            phase: Phase::Untracked,
            born: frame,
            hits: 1,
            last_match: frame,
            cum: (0.0, 0.0),
            log: VecDeque::new(),
            vel: (0.0, 0.0),
            points: Vec::new(),
            ok: Vec::new(),
            snaps: VecDeque::new(),
            centroid_lost: false,
        }
    }

    /// Box at frame `j` from the log (the current box when `j` is now or later, the oldest logged box
    /// when `j` is older than the log).
    pub fn box_at(&self, j: usize, now: Option<usize>) -> BBox {
        if now.is_none_or(|n| j >= n) {
            return self.bbox;
        }
        self.entry_at(j).map_or(self.bbox, |e| e.bbox)
    }

    /// Summed motion at frame `j`.
    pub fn cum_at(&self, j: usize, now: Option<usize>) -> (f64, f64) {
        if now.is_none_or(|n| j >= n) {
            return self.cum;
        }
        self.entry_at(j).map_or(self.cum, |e| e.cum)
    }

    fn entry_at(&self, j: usize) -> Option<&LogEntry> {
        let first = self.log.front()?;
        if j <= first.frame {
            return Some(first);
        }
        let idx = j - first.frame;
        // Log entries are consecutive frames, so the index is direct; fall back to a search if not.
        match self.log.get(idx) {
            Some(e) if e.frame == j => Some(e),
            _ => self.log.iter().rev().find(|e| e.frame <= j),
        }
    }

    /// The followed points still marked ok, into `out` (cleared first): what a motion step tracks.
    pub fn live_points_into(&self, out: &mut Vec<Point2>) {
        out.clear();
        out.extend(
            self.points
                .iter()
                .zip(&self.ok)
                .filter(|(_, ok)| **ok)
                .map(|(p, _)| *p),
        );
    }

    /// Moves the box and the summed motion by `d`, and updates the smoothed velocity.
    pub fn moved(&mut self, d: (f64, f64)) {
        self.bbox = self.bbox.translated(d.0, d.1);
        self.cum.0 += d.0;
        self.cum.1 += d.1;
        const A: f64 = 0.3;
        self.vel = (
            (1.0 - A) * self.vel.0 + A * d.0,
            (1.0 - A) * self.vel.1 + A * d.1,
        );
    }

    /// Speed in pixels per second.
    pub fn speed(&self, framerate: f64) -> f64 {
        self.vel.0.hypot(self.vel.1) * framerate
    }

    fn state(&self, now: usize) -> TrackState {
        if now == self.last_match {
            TrackState::Tracked
        } else {
            TrackState::Lost
        }
    }
}

/// Scratch buffers reused every frame (the per-frame path allocates nothing once warm).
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
}

/// The tracker behind every look-back mode: tracks, association, keep-alive, motion log, output.
pub struct Engine {
    pub(crate) mode: Mode,
    pub(crate) p: LookbackParams,
    pub(crate) frame_rate: f64,
    pub(crate) tracks: Vec<LbTrack>,
    next_id: u64,
    /// The frame the tracks' boxes refer to (the emitted frontier for `interp-delayed`).
    pub(crate) now: Option<usize>,
    pub(crate) s: Scratch,
    /// `full-frame-flow`: point pairs of recent frames.
    pub(crate) fields: VecDeque<baselines::FlowField>,
    /// `interp-delayed`: frames handed to the detector whose answer has not been applied.
    sent: VecDeque<usize>,
    /// `interp-delayed`: answers waiting for the frontier to reach their frame.
    arrived: VecDeque<(usize, Vec<Detection>)>,
    /// Last frame seen by `begin_frame` (the newest frame read).
    newest: Option<usize>,
    /// Frame at which the latest detector answer was applied, and the frames since the one before it.
    last_answer: Option<usize>,
    answer_interval: usize,
    /// The latest frames handed to the detector (at most 4, as many as a track keeps snapshots).
    pub(crate) offers: VecDeque<usize>,
}

impl Engine {
    /// An engine for `mode`; `frame_rate` is the source's frames per second (for the speed-adaptive ROI).
    pub fn new(mode: Mode, params: LookbackParams, frame_rate: f64) -> Self {
        Engine {
            mode,
            p: params,
            frame_rate,
            tracks: Vec::new(),
            next_id: 1,
            now: None,
            s: Scratch::default(),
            fields: VecDeque::new(),
            sent: VecDeque::new(),
            arrived: VecDeque::new(),
            newest: None,
            last_answer: None,
            answer_interval: 0,
            offers: VecDeque::new(),
        }
    }

    /// The mode this engine runs.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// The live tracks as output rows (boxes at the engine's current frame).
    pub fn tracks(&self) -> Vec<Track> {
        let now = self.now.unwrap_or(0);
        self.tracks.iter().map(|t| to_track(t, now)).collect()
    }

    /// `(id, phase)` of every live track.
    pub fn phases(&self) -> Vec<(u64, Phase)> {
        self.tracks.iter().map(|t| (t.id, t.phase)).collect()
    }

    /// The largest motion of any track since frame `j`, as a fraction of the shorter side of its box (0
    /// without tracks): how far the flow has carried the boxes since the detector last looked, which is
    /// what adaptive key frames ([`super::KeyFrames`]) watch. A track born after `j` counts from birth.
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

    /// How many past frames' pyramids the mode reads (the frame loop keeps at least this many).
    pub fn history_frames(mode: Mode, skip: u32) -> usize {
        match mode {
            Mode::RoiEveryFrame | Mode::InterpDelayed | Mode::LookbackPlus => {
                2 * (skip as usize + 1) + 4
            }
            _ => 2,
        }
    }

    /// Step 1: motion from the previous frame to frame `k`.
    pub fn begin_frame(&mut self, k: usize, hist: &dyn PyramidHistory) {
        self.newest = Some(k);
        if self.mode == Mode::InterpDelayed {
            return; // the frontier moves in `end_frame`
        }
        let prev = self.now;
        self.now = Some(k);
        let (Some(prev), Some(next)) = (prev.and_then(|p| hist.get(p)), hist.get(k)) else {
            return;
        };
        self.motion_step(prev, next, k);
    }

    fn motion_step(&mut self, prev: &Pyramid, next: &Pyramid, k: usize) {
        match self.mode {
            Mode::Lookback => self.lookback_step(prev, next),
            Mode::LookbackPlus => plus::step(self, prev, next),
            Mode::RoiEveryFrame | Mode::InterpDelayed => baselines::roi_step(self, prev, next),
            Mode::FullFrameFlow => baselines::full_frame_step(self, prev, next, k),
            Mode::MotionOff | Mode::EveryFrame => {}
        }
    }

    /// Step 3: frame `k` was handed to the detector.
    pub fn detector_frame(&mut self, k: usize) {
        if self.offers.len() >= 4 {
            self.offers.pop_front();
        }
        self.offers.push_back(k);
        match self.mode {
            Mode::Lookback | Mode::LookbackPlus => self.snapshot_tracks(k),
            Mode::InterpDelayed => self.sent.push_back(k),
            _ => {}
        }
    }

    /// Step 3b: frame `k`, handed to the detector earlier, was replaced by a newer frame before the
    /// detector took it (its mailbox holds one frame), so no answer for it will come: its snapshots are
    /// dropped, leaving room for the frames whose answers will.
    pub fn offer_withdrawn(&mut self, k: usize) {
        self.offers.retain(|&f| f != k);
        for t in &mut self.tracks {
            t.snaps.retain(|s| s.frame != k);
        }
    }

    /// Snapshots, at detector frame `k`, the points of every track that selects against a fresh box
    /// (all tracks in `lookback-plus`, those in L in `lookback`) and holds no snapshot of `k` yet.
    fn snapshot_tracks(&mut self, k: usize) {
        let all = self.mode == Mode::LookbackPlus;
        for t in &mut self.tracks {
            let has = t.snaps.back().is_some_and(|s| s.frame == k);
            if (all || t.phase == Phase::Locking) && !has {
                push_snapshot(t, k);
            }
        }
    }

    /// Step 2: the detector's answer for frame `j` became usable now.
    pub fn apply_detections(&mut self, j: usize, dets: &[Detection], hist: &dyn PyramidHistory) {
        if self.mode == Mode::InterpDelayed {
            // Offers the detector never took (replaced by a newer one) will get no answer.
            while self.sent.front().is_some_and(|&f| f < j) {
                self.sent.pop_front();
            }
            if self.sent.front() == Some(&j) {
                self.sent.pop_front();
            }
            self.arrived.push_back((j, dets.to_vec()));
            return;
        }
        self.associate_and_update(j, dets, hist);
    }

    /// IoU association of an answer for frame `j` with the tracks' boxes at `j`, then the mode's update
    /// of matched tracks and births of new ones.
    fn associate_and_update(&mut self, j: usize, dets: &[Detection], hist: &dyn PyramidHistory) {
        let now = self.now;
        let t_now = now.unwrap_or(j);
        if let Some(prev) = self.last_answer.filter(|&a| a < t_now) {
            self.answer_interval = t_now - prev;
        } else if self.answer_interval == 0 {
            // Until a second answer comes, the first one's age is the best guess of the detector's pace.
            self.answer_interval = t_now.saturating_sub(j);
        }
        self.last_answer = Some(t_now);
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
        let mut pairs = associate(&mut self.s, self.p.iou_threshold);
        // The baselines associate as published, by IoU alone.
        let look_back = matches!(self.mode, Mode::Lookback | Mode::LookbackPlus);
        if look_back && self.p.centre_association {
            self.centre_pairs(&mut pairs);
        }
        let mut det_used = vec![false; dets.len()];
        for &(ti, di) in &pairs {
            det_used[di] = true;
            let det = &dets[di];
            self.update_matched(ti, det, j, t_now, hist);
            let t = &mut self.tracks[ti];
            t.score = det.score;
            t.class = det.class;
            t.hits += 1;
            t.last_match = t_now;
        }
        for (di, det) in dets.iter().enumerate() {
            if !det_used[di] {
                self.birth(det, j, t_now, hist);
            }
        }
        // The answer came in the frame just handed to the detector (real time: the offer goes out
        // before the answers are polled, so the detector starts at once). The tracks it re-locked or
        // started hold points of this frame that the snapshot missed; without one, the next answer
        // could not select against its fresh box.
        if look_back && self.offers.back() == Some(&t_now) {
            self.snapshot_tracks(t_now);
        }
    }

    /// Adds to `pairs` the (track, detection) pairs the IoU association left, when the detection's centre
    /// lies in the track's search region (its box at the answer's frame, grown by `roi_growth` or by one
    /// frame of its speed), nearest centres first.
    fn centre_pairs(&self, pairs: &mut Vec<(usize, usize)>) {
        let (trk, det) = (&self.s.trk_boxes, &self.s.det_boxes);
        let mut trk_used = vec![false; trk.len()];
        let mut det_used = vec![false; det.len()];
        for &(t, d) in pairs.iter() {
            trk_used[t] = true;
            det_used[d] = true;
        }
        let mut cands = Vec::new();
        for (ti, tb) in trk.iter().enumerate() {
            if trk_used[ti] {
                continue;
            }
            let speed = self.tracks[ti].speed(self.frame_rate);
            let region = speed_adaptive_roi(tb, speed, self.frame_rate, 1, self.p.roi_growth);
            let (tx, ty) = tb.center();
            for (di, db) in det.iter().enumerate() {
                let (cx, cy) = db.center();
                if !det_used[di] && region.contains(cx, cy) {
                    cands.push(((cx - tx).hypot(cy - ty), ti, di));
                }
            }
        }
        cands.sort_by(|a, b| a.0.total_cmp(&b.0).then((a.1, a.2).cmp(&(b.1, b.2))));
        for (_, ti, di) in cands {
            if !trk_used[ti] && !det_used[di] {
                trk_used[ti] = true;
                det_used[di] = true;
                pairs.push((ti, di));
            }
        }
    }

    fn update_matched(
        &mut self,
        ti: usize,
        det: &Detection,
        j: usize,
        t: usize,
        hist: &dyn PyramidHistory,
    ) {
        match self.mode {
            Mode::Lookback => self.lookback_matched(ti, det.bbox, j, t, hist),
            Mode::LookbackPlus => plus::matched(self, ti, det.bbox, j, t, hist),
            Mode::MotionOff | Mode::EveryFrame | Mode::InterpDelayed => {
                let tr = &mut self.tracks[ti];
                tr.bbox = det.bbox;
                tr.phase = Phase::Tracking;
            }
            Mode::RoiEveryFrame => {
                let b = baselines::march_through_cache(self, det.bbox, j, t, hist);
                let tr = &mut self.tracks[ti];
                tr.bbox = b;
                tr.phase = Phase::Tracking;
            }
            Mode::FullFrameFlow => {
                let b = baselines::march_fields(&self.fields, det.bbox, j, t);
                let tr = &mut self.tracks[ti];
                tr.bbox = b;
                tr.phase = Phase::Tracking;
            }
        }
    }

    /// A new track for an unmatched detection of frame `j`, applied at frame `t`.
    fn birth(&mut self, det: &Detection, j: usize, t: usize, hist: &dyn PyramidHistory) {
        let id = self.next_id;
        self.next_id += 1;
        let mut tr = LbTrack::new(id, det, t);
        match self.mode {
            Mode::Lookback => {
                let roi = det.bbox.scaled(self.p.roi_growth);
                self.lock(&mut tr, roi, t, hist, self.p.lock_points);
            }
            Mode::LookbackPlus => plus::birth(self, &mut tr, det.bbox, j, t, hist),
            Mode::MotionOff | Mode::EveryFrame | Mode::InterpDelayed => tr.phase = Phase::Tracking,
            Mode::RoiEveryFrame => {
                tr.bbox = baselines::march_through_cache(self, det.bbox, j, t, hist);
                tr.phase = Phase::Tracking;
            }
            Mode::FullFrameFlow => {
                tr.bbox = baselines::march_fields(&self.fields, det.bbox, j, t);
                tr.phase = Phase::Tracking;
            }
        }
        self.tracks.push(tr);
    }

    /// L mode: picks up to `max_points` corners inside `roi` in frame `t`; U when none is found.
    pub(crate) fn lock(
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
            roi_corners(pyr.base(), &params, &roi, &mut self.s);
            tr.points.extend_from_slice(&self.s.corners);
            tr.ok.resize(tr.points.len(), true);
        }
        tr.phase = if tr.points.is_empty() {
            Phase::Untracked
        } else {
            Phase::Locking
        };
    }

    /// The published tracker's per-frame motion: mean of the lock points in L, the centroid in T.
    fn lookback_step(&mut self, prev: &Pyramid, next: &Pyramid) {
        let s = &mut self.s;
        for tr in &mut self.tracks {
            let d = match tr.phase {
                Phase::Locking => {
                    tr.live_points_into(&mut s.pts);
                    track_points(prev, next, &s.pts, &self.p.lk, &mut s.lk, &mut s.res);
                    let (mut sx, mut sy, mut n) = (0.0, 0.0, 0usize);
                    let mut r = s.res.iter();
                    for (p, ok) in tr.points.iter_mut().zip(tr.ok.iter_mut()) {
                        if !*ok {
                            continue;
                        }
                        let res = r.next().expect("one result per point");
                        if res.found {
                            sx += (res.point.x - p.x) as f64;
                            sy += (res.point.y - p.y) as f64;
                            n += 1;
                            *p = res.point;
                        } else {
                            *ok = false;
                        }
                    }
                    if n > 0 {
                        (sx / n as f64, sy / n as f64)
                    } else {
                        (0.0, 0.0)
                    }
                }
                Phase::Tracking if !tr.centroid_lost => {
                    let (cx, cy) = tr.bbox.center();
                    s.pts.clear();
                    s.pts.push(Point2 {
                        x: cx as f32,
                        y: cy as f32,
                    });
                    track_points(prev, next, &s.pts, &self.p.lk, &mut s.lk, &mut s.res);
                    match s.res.first() {
                        Some(r) if r.found => (
                            (r.point.x - s.pts[0].x) as f64,
                            (r.point.y - s.pts[0].y) as f64,
                        ),
                        _ => {
                            tr.centroid_lost = true;
                            (0.0, 0.0)
                        }
                    }
                }
                _ => (0.0, 0.0),
            };
            tr.moved(d);
        }
    }

    /// The published tracker's handling of a matched answer for frame `j` applied at frame `t`.
    fn lookback_matched(
        &mut self,
        ti: usize,
        det: BBox,
        j: usize,
        t: usize,
        hist: &dyn PyramidHistory,
    ) {
        let now = self.now;
        let frame_rate = self.frame_rate;
        let tr = &mut self.tracks[ti];
        // Motion pre-calculation: the centroid motion from j to t, one vector difference.
        let c_j = tr.cum_at(j, now);
        let precalc = (tr.cum.0 - c_j.0, tr.cum.1 - c_j.1);
        match tr.phase {
            Phase::Tracking if !tr.centroid_lost => {
                tr.bbox = det.translated(precalc.0, precalc.1);
                return;
            }
            Phase::Locking => {
                // Point selection against the fresh box: only points that lay inside it in frame j.
                let d = select_motion(tr, &det, j).unwrap_or(precalc);
                tr.bbox = det.translated(d.0, d.1);
                tr.phase = Phase::Tracking;
                tr.points.clear();
                tr.ok.clear();
                tr.snaps.clear();
                return;
            }
            _ => {}
        }
        // U, or T with the centroid lost: show the marched box and re-lock around it, with the ROI
        // following the track's speed over the stale interval.
        let b = det.translated(precalc.0, precalc.1);
        let speed = if self.p.speed_adaptive {
            tr.speed(frame_rate)
        } else {
            0.0
        };
        let roi = speed_adaptive_roi(
            &b,
            speed,
            frame_rate,
            t.saturating_sub(j),
            self.p.roi_growth,
        );
        let mut tr = std::mem::replace(&mut self.tracks[ti], LbTrack::placeholder());
        tr.bbox = b;
        self.lock(&mut tr, roi, t, hist, self.p.lock_points);
        self.tracks[ti] = tr;
    }

    /// Step 4: keep-alive, motion log, and the output of every frame that is ready.
    pub fn end_frame(
        &mut self,
        k: usize,
        hist: &dyn PyramidHistory,
        out: &mut Vec<(usize, Vec<Track>)>,
    ) {
        if self.mode == Mode::InterpDelayed {
            self.advance_frontier(k, hist, out);
            return;
        }
        self.finish_frame(k);
        out.push((k, self.tracks()));
    }

    fn finish_frame(&mut self, k: usize) {
        let mut keep = self.p.keep_alive as usize;
        if self.mode == Mode::LookbackPlus {
            keep = keep.max(self.p.plus.keep_alive_answers as usize * self.answer_interval);
        }
        let history = self.p.history.max(2);
        self.tracks.retain_mut(|t| {
            if k.saturating_sub(t.last_match) > keep {
                t.phase = Phase::Finished;
                return false;
            }
            if t.log.len() >= history {
                t.log.pop_front();
            }
            t.log.push_back(LogEntry {
                frame: k,
                bbox: t.bbox,
                cum: t.cum,
            });
            true
        });
    }

    /// `interp-delayed`: emits every frame up to `k` whose detector answer (the last detector frame at or
    /// before it) is in, carrying the boxes forward with ROI flow through the cached pyramids.
    fn advance_frontier(
        &mut self,
        k: usize,
        hist: &dyn PyramidHistory,
        out: &mut Vec<(usize, Vec<Track>)>,
    ) {
        loop {
            let f = self.now.map_or(0, |n| n + 1);
            if f > k || self.sent.front().is_some_and(|&s| s <= f) {
                return;
            }
            self.frontier_step(f, hist, out);
        }
    }

    fn frontier_step(
        &mut self,
        f: usize,
        hist: &dyn PyramidHistory,
        out: &mut Vec<(usize, Vec<Track>)>,
    ) {
        let prev = self.now;
        self.now = Some(f);
        if let (Some(a), Some(b)) = (prev.and_then(|p| hist.get(p)), hist.get(f)) {
            self.motion_step(a, b, f);
        }
        while self.arrived.front().is_some_and(|(j, _)| *j <= f) {
            let (j, dets) = self.arrived.pop_front().expect("checked");
            self.associate_and_update(j, &dets, hist);
        }
        self.finish_frame(f);
        out.push((f, self.tracks()));
    }

    /// End of the sequence: emits whatever is still waiting (`interp-delayed` frames whose answer never
    /// came are carried on motion alone).
    pub fn finish(&mut self, hist: &dyn PyramidHistory, out: &mut Vec<(usize, Vec<Track>)>) {
        if self.mode != Mode::InterpDelayed {
            return;
        }
        self.sent.clear();
        if let Some(k) = self.newest {
            self.advance_frontier(k, hist, out);
        }
    }

    /// Whether frames are waiting for a detector answer before they can be output.
    pub fn waiting(&self) -> bool {
        self.mode == Mode::InterpDelayed && !self.sent.is_empty()
    }
}

fn to_track(t: &LbTrack, now: usize) -> Track {
    Track {
        id: t.id,
        bbox: t.bbox,
        score: t.score,
        class: t.class,
        state: t.state(now),
        age: (now.saturating_sub(t.born)) as u32,
        hits: t.hits,
        time_since_update: now.saturating_sub(t.last_match) as u32,
    }
}

/// Snapshots the followed points of `t` at detector frame `k` (at most 4 kept; buffers reused).
pub(crate) fn push_snapshot(t: &mut LbTrack, k: usize) {
    let mut snap = if t.snaps.len() >= 4 {
        t.snaps.pop_front().expect("non-empty")
    } else {
        Snapshot::default()
    };
    snap.frame = k;
    snap.points.clear();
    snap.points.extend_from_slice(&t.points);
    t.snaps.push_back(snap);
}

/// Mean motion, from frame `j` to now, of the followed points that lay inside `fresh` in frame `j`
/// (the published point selection). `None` when no snapshot of `j` exists or no point qualifies.
fn select_motion(t: &LbTrack, fresh: &BBox, j: usize) -> Option<(f64, f64)> {
    let snap = t.snaps.iter().find(|s| s.frame == j)?;
    let (mut sx, mut sy, mut n) = (0.0, 0.0, 0usize);
    for ((p0, p), ok) in snap.points.iter().zip(&t.points).zip(&t.ok) {
        if *ok && fresh.contains(p0.x as f64, p0.y as f64) {
            sx += (p.x - p0.x) as f64;
            sy += (p.y - p0.y) as f64;
            n += 1;
        }
    }
    (n > 0).then(|| (sx / n as f64, sy / n as f64))
}

/// IoU association between tracklets: the optimal assignment (Jonker-Volgenant, [`crate::assignment`])
/// on cost `1 - IoU`, pairs below `threshold` IoU never matched.
pub(crate) fn associate(s: &mut Scratch, threshold: f64) -> Vec<(usize, usize)> {
    s.cost.reset(s.ious.rows(), s.ious.cols(), 0.0);
    for (c, v) in s.cost.as_mut_slice().iter_mut().zip(s.ious.as_slice()) {
        *c = 1.0 - v;
    }
    s.lap.solve(&s.cost, 1.0 - threshold, &mut s.assignment);
    let ious = &s.ious;
    s.assignment
        .matches
        .iter()
        .copied()
        .filter(|&(r, c)| ious.get(r, c) >= threshold)
        .collect()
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
