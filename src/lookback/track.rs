//! One track with everything any mode keeps about it: its box, its phase in the published tracker, the
//! per-frame log of box and summed motion (what marches a stale answer), the points it follows and their
//! positions at the frames handed to the detector.
//!
//! A track's buffers are sized once, when it is first made: the log holds `history` entries, the points and
//! every snapshot the most points its mode picks, and a track keeps four snapshots. The engine hands the
//! tracks that end back to new ones ([`LbTrack::reset`]), so that once warm no frame allocates for them.

use crate::flow::{LkResult, Point2};
use crate::geometry::BBox;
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

/// One frame of a track's log.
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

/// The snapshots a track keeps, oldest first: at most [`Snapshots::MAX`], the oldest given up for a new one.
/// Snapshots that are dropped keep their buffers for the next ones.
#[derive(Debug, Clone, Default)]
pub(crate) struct Snapshots {
    live: VecDeque<Snapshot>,
    free: Vec<Snapshot>,
}

impl Snapshots {
    /// Snapshots kept per track (as many frames as the engine remembers handing to the detector).
    pub const MAX: usize = 4;

    /// [`Snapshots::MAX`] empty snapshots, each with room for `points` points.
    pub fn with_room(points: usize) -> Self {
        Snapshots {
            live: VecDeque::with_capacity(Self::MAX),
            free: (0..Self::MAX)
                .map(|_| Snapshot {
                    frame: 0,
                    points: Vec::with_capacity(points),
                })
                .collect(),
        }
    }

    /// Number of snapshots held.
    #[cfg(test)]
    pub fn len(&self) -> usize {
        self.live.len()
    }

    /// The snapshots, oldest first.
    #[cfg(test)]
    pub fn iter(&self) -> impl Iterator<Item = &Snapshot> {
        self.live.iter()
    }

    /// The snapshots, oldest first, to rewrite their points.
    pub fn iter_mut(&mut self) -> impl Iterator<Item = &mut Snapshot> {
        self.live.iter_mut()
    }

    /// The snapshot of frame `k`.
    pub fn find(&self, k: usize) -> Option<&Snapshot> {
        self.live.iter().find(|s| s.frame == k)
    }

    /// The newest snapshot.
    pub fn newest(&self) -> Option<&Snapshot> {
        self.live.back()
    }

    /// Drops every snapshot.
    pub fn clear(&mut self) {
        self.free.extend(self.live.drain(..));
    }

    /// Keeps the snapshots for which `keep` holds, in order.
    pub fn retain(&mut self, mut keep: impl FnMut(&Snapshot) -> bool) {
        for _ in 0..self.live.len() {
            let s = self.live.pop_front().expect("counted");
            if keep(&s) {
                self.live.push_back(s);
            } else {
                self.free.push(s);
            }
        }
    }

    /// A new newest snapshot of frame `k` holding `points` (the oldest is given up when [`Snapshots::MAX`]
    /// are held).
    pub fn push(&mut self, k: usize, points: impl IntoIterator<Item = Point2>) {
        let mut snap = if self.live.len() >= Self::MAX {
            self.live.pop_front().expect("non-empty")
        } else {
            self.free.pop().unwrap_or_default()
        };
        snap.frame = k;
        snap.points.clear();
        snap.points.extend(points);
        self.live.push_back(snap);
    }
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
    pub snaps: Snapshots,
    /// T mode: the centroid point was lost (re-lock through L at the next answer).
    pub centroid_lost: bool,
    /// Output at all (lookback-plus keeps a new track unconfirmed until the next answer matches it).
    pub confirmed: bool,
    /// Lost: unmatched beyond keep-alive, kept only to be found again, not output (lookback-plus).
    pub hidden: bool,
    /// Centre of the last fresh box it was matched with (or born from), and that answer's frame.
    pub det_c: Option<(f64, f64, usize)>,
    /// Velocity of its fresh boxes, pixels per frame (smoothed; lookback-plus's `plus.velocity_gate`).
    pub det_v: Option<(f64, f64)>,
}

impl LbTrack {
    /// An empty stand-in used while a track is taken out of the list to be updated (allocates nothing).
    pub fn placeholder() -> Self {
        LbTrack {
            id: 0,
            bbox: BBox::default(),
            score: 0.0,
            class: 0,
            phase: Phase::Untracked,
            born: 0,
            hits: 0,
            last_match: 0,
            cum: (0.0, 0.0),
            log: VecDeque::new(),
            vel: (0.0, 0.0),
            points: Vec::new(),
            ok: Vec::new(),
            snaps: Snapshots::default(),
            centroid_lost: false,
            confirmed: true,
            hidden: false,
            det_c: None,
            det_v: None,
        }
    }

    /// A track with room for `history` log entries and `points` followed points (and as many in each
    /// snapshot; none when the mode follows no points of its own).
    pub fn with_room(history: usize, points: usize) -> Self {
        LbTrack {
            log: VecDeque::with_capacity(history),
            points: Vec::with_capacity(points),
            ok: Vec::with_capacity(points),
            snaps: if points > 0 {
                Snapshots::with_room(points)
            } else {
                Snapshots::default()
            },
            ..LbTrack::placeholder()
        }
    }

    /// Makes this the new track `id` for `det`, first applied at `frame`, keeping the buffers.
    pub fn reset(&mut self, id: u64, det: &Detection, frame: usize) {
        self.id = id;
        self.bbox = det.bbox;
        self.score = det.score;
        self.class = det.class;
        self.phase = Phase::Untracked;
        self.born = frame;
        self.hits = 1;
        self.last_match = frame;
        self.cum = (0.0, 0.0);
        self.log.clear();
        self.vel = (0.0, 0.0);
        self.points.clear();
        self.ok.clear();
        self.snaps.clear();
        self.centroid_lost = false;
        self.confirmed = true;
        self.hidden = false;
        self.det_c = None;
        self.det_v = None;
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

    /// Applies a motion step to the followed points: `results` holds one result per live point, in order
    /// (what tracking [`LbTrack::live_points_into`]'s points gave). A point that was found is first shown
    /// to `found` (its position before, and its result), then moved; a point that was lost is no longer
    /// followed.
    pub fn follow(&mut self, results: &[LkResult], mut found: impl FnMut(Point2, &LkResult)) {
        let mut r = results.iter();
        for (p, ok) in self.points.iter_mut().zip(self.ok.iter_mut()) {
            if !*ok {
                continue;
            }
            let res = r.next().expect("one result per point");
            if res.found {
                found(*p, res);
                *p = res.point;
            } else {
                *ok = false;
            }
        }
    }

    /// A fresh box centred at `(cx, cy)` in frame `j` was applied: updates the velocity of the fresh
    /// boxes (half the new estimate, half the old one), measured from the centre kept at least `span`
    /// frames before `j`; a box less than `span` frames after that centre leaves both as they are, so that
    /// the detector's box noise is divided by at least `span` frames.
    pub fn fresh_centre(&mut self, cx: f64, cy: f64, j: usize, span: usize) {
        match self.det_c.filter(|c| c.2 < j) {
            Some((px, py, pj)) if j - pj >= span => {
                let n = (j - pj) as f64;
                let v = ((cx - px) / n, (cy - py) / n);
                self.det_v = Some(match self.det_v {
                    Some(o) => (0.5 * (o.0 + v.0), 0.5 * (o.1 + v.1)),
                    None => v,
                });
            }
            Some(_) => return,
            None => {}
        }
        self.det_c = Some((cx, cy, j));
    }

    /// `d`, the flow's motion over `n` frames, or the fresh boxes' velocity times `n` where the two differ
    /// by more than `gate` times the box's shorter side per frame (the flow followed something else: an
    /// occluder's texture); `d` as is without a velocity or with `gate` 0.
    pub fn gated(&self, d: (f64, f64), n: usize, gate: f64) -> (f64, f64) {
        let Some(v) = self.det_v.filter(|_| gate > 0.0) else {
            return d;
        };
        let n = n.max(1) as f64;
        let side = self.bbox.width().min(self.bbox.height()).max(1.0);
        let p = (v.0 * n, v.1 * n);
        if (d.0 - p.0).hypot(d.1 - p.1) > gate * side * n {
            p
        } else {
            d
        }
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

    /// Appends frame `k` to the log, giving up the oldest entry once `history` are held.
    pub fn log_frame(&mut self, k: usize, history: usize) {
        if self.log.len() >= history {
            self.log.pop_front();
        }
        self.log.push_back(LogEntry {
            frame: k,
            bbox: self.bbox,
            cum: self.cum,
        });
    }

    /// Snapshots the followed points at detector frame `k`.
    pub fn snapshot(&mut self, k: usize) {
        self.snaps.push(k, self.points.iter().copied());
    }

    /// The track as an output row at frame `now`.
    pub fn to_track(&self, now: usize) -> Track {
        Track {
            id: self.id,
            bbox: self.bbox,
            score: self.score,
            class: self.class,
            state: if now == self.last_match {
                TrackState::Tracked
            } else {
                TrackState::Lost
            },
            age: (now.saturating_sub(self.born)) as u32,
            hits: self.hits,
            time_since_update: now.saturating_sub(self.last_match) as u32,
            det_index: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(x: f32) -> Point2 {
        Point2 { x, y: x }
    }

    #[test]
    fn snapshots_keep_the_newest_four_in_order() {
        let mut s = Snapshots::with_room(2);
        for k in [3, 5, 7, 9, 11] {
            s.push(k, [p(k as f32)]);
        }
        let frames: Vec<usize> = s.iter().map(|s| s.frame).collect();
        assert_eq!(frames, [5, 7, 9, 11]);
        assert_eq!(s.find(7).unwrap().points, [p(7.0)]);
        assert_eq!(s.newest().unwrap().frame, 11);
        s.retain(|s| s.frame != 7);
        let frames: Vec<usize> = s.iter().map(|s| s.frame).collect();
        assert_eq!(frames, [5, 9, 11]);
        s.push(13, [p(1.0), p(2.0)]);
        assert_eq!(s.len(), 4);
        s.clear();
        assert_eq!((s.len(), s.free.len()), (0, Snapshots::MAX));
    }

    #[test]
    fn the_velocity_gate_replaces_flow_that_leaves_the_fresh_boxes_velocity() {
        let det = Detection::new(BBox::from_tlwh(0.0, 0.0, 20.0, 40.0), 0.9);
        let mut t = LbTrack::with_room(8, 4);
        t.reset(1, &det, 0);
        assert_eq!(t.gated((5.0, 0.0), 1, 0.1), (5.0, 0.0), "no velocity yet");
        // Centres 10 px apart over 5 frames: -2 px a frame; then -4: the estimate halves the two.
        t.fresh_centre(100.0, 50.0, 0, 1);
        t.fresh_centre(90.0, 50.0, 5, 1);
        assert_eq!(t.det_v, Some((-2.0, 0.0)));
        t.fresh_centre(70.0, 50.0, 10, 1);
        assert_eq!(t.det_v, Some((-3.0, 0.0)));
        // Shorter side 20, gate 0.1: 2 px a frame. Over 5 frames the velocity says -15 px.
        assert_eq!(
            t.gated((-10.0, 0.0), 5, 0.1),
            (-10.0, 0.0),
            "5 px off: kept"
        );
        assert_eq!(
            t.gated((2.0, 0.0), 5, 0.1),
            (-15.0, 0.0),
            "17 px off: replaced"
        );
        assert_eq!(t.gated((2.0, 0.0), 5, 0.0), (2.0, 0.0), "gate 0: off");
    }

    #[test]
    fn a_reset_track_is_a_new_one_with_its_buffers() {
        let det = Detection::new(BBox::from_tlwh(1.0, 2.0, 3.0, 4.0), 0.5);
        let mut t = LbTrack::with_room(8, 4);
        t.moved((1.0, 1.0));
        t.log_frame(0, 8);
        t.points.push(p(1.0));
        t.snapshot(0);
        t.reset(7, &det, 3);
        assert_eq!(
            (t.id, t.bbox, t.born, t.last_match, t.hits),
            (7, det.bbox, 3, 3, 1)
        );
        assert!(t.log.is_empty() && t.points.is_empty() && t.snaps.len() == 0);
        assert!(t.log.capacity() >= 8 && t.points.capacity() >= 4);
        assert_eq!(
            (t.cum, t.vel, t.phase),
            ((0.0, 0.0), (0.0, 0.0), Phase::Untracked)
        );
    }
}
