//! ByteTrack: Multi-Object Tracking by Associating Every Detection Box (Zhang et al., ECCV 2022).
//!
//! Reproduces the original tracker (`ifzhang/ByteTrack` `yolox/tracker/byte_tracker.py`, with its
//! `kalman_filter.py` and `matching.py`) row for row, including its bookkeeping details:
//!
//! - IoU counts pixels inclusively (`cython_bbox`, [`PixelConvention::Inclusive`]); the first and the
//!   unconfirmed associations fuse the IoU with the detection score (`1 - IoU * score`) unless `mot20`;
//!   assignments are `lap.lapjv` with a cost limit ([`crate::assignment::LapSolver`]).
//! - Tracks born on the tracker's first frame are confirmed at once; later ones need a second match.
//! - Unconfirmed tracks are not predicted before their association; a lost track's height velocity is
//!   zeroed before each prediction.
//! - A lost track removed for age stays in the lost list for one more frame (where it can still be found
//!   again), because the original drops removed tracks from the lost list before adding this frame's.
//! - The output is the confirmed tracked tracks with `w * h > min_box_area` and not `w / h >
//!   aspect_ratio_thresh` (ByteTrack's MOT17 filter), boxes from the Kalman state, score of the last
//!   matched detection.
//!
//! The frame counter starts at the first [`Tracker::update`] call: call it from the first frame with
//! detections to reproduce the reference evaluation.
//!
//! ```
//! use kestrel::trackers::{ByteTrack, ByteTrackParams, Tracker};
//! use kestrel::{BBox, Detection};
//! let mut bt = ByteTrack::new(ByteTrackParams { track_thresh: 0.6, match_thresh: 0.9, ..Default::default() });
//! let dets = vec![Detection::new(BBox::from_tlwh(100.0, 100.0, 40.0, 100.0), 0.95)];
//! let tracks = bt.update(&dets);
//! assert_eq!(tracks[0].id, 1);
//! assert_eq!(tracks[0].bbox, BBox::from_tlwh(100.0, 100.0, 40.0, 100.0));
//! ```

use super::{IdCounter, Matcher, Tracker};
use crate::geometry::{BBox, PixelConvention};
use crate::motion::{XyahKalman, XyahState};
use crate::trackers::params::ByteTrackParams;
use crate::types::{Detection, Track, TrackState};

/// Detections scoring at most this are ignored (the second association's lower bound).
const LOW_SCORE: f64 = 0.1;
/// Cost limit of the second association (low-score detections, IoU only).
const SECOND_MATCH_THRESH: f64 = 0.5;
/// Cost limit of the association of unconfirmed tracks.
const UNCONFIRMED_MATCH_THRESH: f64 = 0.7;
/// New tracks need a score of `track_thresh` plus this.
const NEW_TRACK_MARGIN: f64 = 0.1;
/// Tracked/lost pairs closer than this IoU distance are duplicates; the younger one is dropped.
const DUPLICATE_DIST: f64 = 0.15;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum State {
    Tracked,
    Lost,
    Removed,
}

/// One track (the original's `STrack`).
#[derive(Debug, Clone)]
struct STrack {
    id: u64,
    kf: XyahState,
    state: State,
    is_activated: bool,
    score: f64,
    class: i32,
    frame_id: u32,
    start_frame: u32,
    hits: u32,
    /// In the original's `removed_stracks` list (only ever used to filter the lost list).
    in_removed: bool,
    /// Slot in use.
    alive: bool,
    /// Scratch stamp for list operations.
    mark: u64,
}

impl STrack {
    /// The box of the Kalman state (`STrack.tlbr`).
    #[inline]
    fn tlbr(&self) -> BBox {
        let [x, y, w, h] = self.kf.tlwh();
        BBox::new(x, y, x + w, y + h)
    }
}

/// A detection as the original sees it: `tlwh` from `x2 - x1`, and `tlbr` back from it.
#[derive(Debug, Clone, Copy)]
struct Det {
    tlwh: [f64; 4],
    score: f64,
    class: i32,
}

impl Det {
    fn new(d: &Detection) -> Self {
        let b = &d.bbox;
        Det {
            tlwh: [b.x1, b.y1, b.x2 - b.x1, b.y2 - b.y1],
            score: d.score,
            class: d.class,
        }
    }

    #[inline]
    fn tlbr(&self) -> BBox {
        let [x, y, w, h] = self.tlwh;
        BBox::new(x, y, x + w, y + h)
    }

    /// `tlwh_to_xyah`.
    #[inline]
    fn xyah(&self) -> [f64; 4] {
        let [x, y, w, h] = self.tlwh;
        [x + w / 2.0, y + h / 2.0, w / h, h]
    }
}

/// The ByteTrack tracker.
#[derive(Debug, Clone)]
pub struct ByteTrack {
    params: ByteTrackParams,
    kf: XyahKalman,
    frame_id: u32,
    ids: IdCounter,
    det_thresh: f64,
    max_time_lost: u32,
    arena: Vec<STrack>,
    free: Vec<usize>,
    stamp: u64,
    tracked: Vec<usize>,
    lost: Vec<usize>,
    // Per-frame buffers, reused.
    dets_high: Vec<Det>,
    dets_low: Vec<Det>,
    remaining: Vec<Det>,
    unconfirmed: Vec<usize>,
    pool: Vec<usize>,
    r_tracked: Vec<usize>,
    activated: Vec<usize>,
    refind: Vec<usize>,
    lost_new: Vec<usize>,
    removed_new: Vec<usize>,
    u_track: Vec<usize>,
    u_det: Vec<usize>,
    dup_a: Vec<bool>,
    dup_b: Vec<bool>,
    boxes_a: Vec<BBox>,
    boxes_b: Vec<BBox>,
    scores: Vec<f64>,
    matcher: Matcher,
    output: Vec<Track>,
}

impl ByteTrack {
    /// A tracker with these parameters.
    pub fn new(params: ByteTrackParams) -> Self {
        let mut t = ByteTrack {
            params,
            kf: XyahKalman::new(),
            frame_id: 0,
            ids: IdCounter::default(),
            det_thresh: 0.0,
            max_time_lost: 0,
            arena: Vec::new(),
            free: Vec::new(),
            stamp: 0,
            tracked: Vec::new(),
            lost: Vec::new(),
            dets_high: Vec::new(),
            dets_low: Vec::new(),
            remaining: Vec::new(),
            unconfirmed: Vec::new(),
            pool: Vec::new(),
            r_tracked: Vec::new(),
            activated: Vec::new(),
            refind: Vec::new(),
            lost_new: Vec::new(),
            removed_new: Vec::new(),
            u_track: Vec::new(),
            u_det: Vec::new(),
            dup_a: Vec::new(),
            dup_b: Vec::new(),
            boxes_a: Vec::new(),
            boxes_b: Vec::new(),
            scores: Vec::new(),
            matcher: Matcher::new(),
            output: Vec::new(),
        };
        t.configure();
        t
    }

    fn configure(&mut self) {
        let p = &self.params;
        self.det_thresh = p.track_thresh + NEW_TRACK_MARGIN;
        // int(frame_rate / 30.0 * track_buffer)
        self.max_time_lost = (p.frame_rate / 30.0 * p.track_buffer as f64).max(0.0) as u32;
    }

    /// The parameters.
    pub fn params(&self) -> &ByteTrackParams {
        &self.params
    }

    /// Frames a lost track is kept: `int(frame_rate / 30 * track_buffer)`.
    pub fn max_time_lost(&self) -> u32 {
        self.max_time_lost
    }

    /// Number of tracks currently held (tracked, unconfirmed and lost).
    pub fn live_tracks(&self) -> usize {
        self.tracked.len() + self.lost.len()
    }

    fn next_stamp(&mut self) -> u64 {
        self.stamp += 1;
        self.stamp
    }

    /// `STrack.activate`: a new track from a detection.
    fn start_track(&mut self, det: &Det) -> usize {
        let t = STrack {
            id: self.ids.next_id(),
            kf: self.kf.initiate(det.xyah()),
            state: State::Tracked,
            // Only tracks born on the first frame are confirmed without a second match.
            is_activated: self.frame_id == 1,
            score: det.score,
            class: det.class,
            frame_id: self.frame_id,
            start_frame: self.frame_id,
            hits: 1,
            in_removed: false,
            alive: true,
            mark: 0,
        };
        match self.free.pop() {
            Some(slot) => {
                self.arena[slot] = t;
                slot
            }
            None => {
                self.arena.push(t);
                self.arena.len() - 1
            }
        }
    }

    /// `STrack.update` / `STrack.re_activate` (same effect on the state we keep).
    fn update_track(&mut self, idx: usize, det: &Det) {
        let frame_id = self.frame_id;
        let kf = self.kf;
        let t = &mut self.arena[idx];
        kf.update(&mut t.kf, &det.xyah());
        t.frame_id = frame_id;
        t.state = State::Tracked;
        t.is_activated = true;
        t.score = det.score;
        t.class = det.class;
        t.hits += 1;
    }

    /// Fills the matcher's cost with `1 - IoU(track, detection)` (inclusive pixels), fused with the
    /// detection scores when asked.
    fn track_det_cost(&mut self, tracks: &[usize], dets: &[Det], fuse: bool) {
        self.boxes_a.clear();
        self.boxes_a
            .extend(tracks.iter().map(|&i| self.arena[i].tlbr()));
        self.boxes_b.clear();
        self.boxes_b.extend(dets.iter().map(Det::tlbr));
        self.scores.clear();
        self.scores.extend(dets.iter().map(|d| d.score));
        let scores = fuse.then_some(self.scores.as_slice());
        self.matcher.iou_cost(
            &self.boxes_a,
            &self.boxes_b,
            PixelConvention::Inclusive,
            scores,
        );
    }

    /// `joint_stracks(a, b)` into `a`: appends the tracks of `b` not already in `a`.
    fn joint_into(arena: &mut [STrack], stamp: u64, a: &mut Vec<usize>, b: &[usize]) {
        for &i in a.iter() {
            arena[i].mark = stamp;
        }
        for &i in b {
            if arena[i].mark != stamp {
                arena[i].mark = stamp;
                a.push(i);
            }
        }
    }

    /// Step 5's list bookkeeping, exactly in the original's order.
    fn update_lists(&mut self) {
        // tracked = [t for t in tracked if Tracked] + activated + refind (joint: no duplicates)
        let arena = &mut self.arena;
        self.tracked.retain(|&i| arena[i].state == State::Tracked);
        let s = self.next_stamp();
        Self::joint_into(&mut self.arena, s, &mut self.tracked, &self.activated);
        Self::joint_into(&mut self.arena, s, &mut self.tracked, &self.refind);
        // lost = sub(lost, tracked) + lost_new, then sub(lost, removed) with the removed list as it was
        // before this frame's removals are added to it.
        let arena = &self.arena;
        self.lost.retain(|&i| arena[i].mark != s);
        self.lost.extend_from_slice(&self.lost_new);
        self.lost.retain(|&i| !arena[i].in_removed);
        for &i in &self.removed_new {
            self.arena[i].in_removed = true;
        }
        self.remove_duplicates();
        // Free the tracks in neither list.
        let s = self.next_stamp();
        for &i in self.tracked.iter().chain(&self.lost) {
            self.arena[i].mark = s;
        }
        for (slot, t) in self.arena.iter_mut().enumerate() {
            if t.alive && t.mark != s {
                t.alive = false;
                self.free.push(slot);
            }
        }
    }

    /// `remove_duplicate_stracks(tracked, lost)`: of a tracked and a lost track overlapping with IoU
    /// distance < 0.15, the one tracked for fewer frames is dropped (the tracked one on ties, as the
    /// original's `timep > timeq` test decides).
    fn remove_duplicates(&mut self) {
        let (na, nb) = (self.tracked.len(), self.lost.len());
        if na == 0 || nb == 0 {
            return;
        }
        self.boxes_a.clear();
        self.boxes_a
            .extend(self.tracked.iter().map(|&i| self.arena[i].tlbr()));
        self.boxes_b.clear();
        self.boxes_b
            .extend(self.lost.iter().map(|&i| self.arena[i].tlbr()));
        self.dup_a.clear();
        self.dup_a.resize(na, false);
        self.dup_b.clear();
        self.dup_b.resize(nb, false);
        self.matcher.iou_cost(
            &self.boxes_a,
            &self.boxes_b,
            PixelConvention::Inclusive,
            None,
        );
        for p in 0..na {
            let row = self.matcher.cost.row(p);
            for (q, &dist) in row.iter().enumerate() {
                if dist < DUPLICATE_DIST {
                    let tp = &self.arena[self.tracked[p]];
                    let tq = &self.arena[self.lost[q]];
                    let timep = tp.frame_id as i64 - tp.start_frame as i64;
                    let timeq = tq.frame_id as i64 - tq.start_frame as i64;
                    if timep > timeq {
                        self.dup_b[q] = true;
                    } else {
                        self.dup_a[p] = true;
                    }
                }
            }
        }
        let mut k = 0;
        let dup_a = &self.dup_a;
        self.tracked.retain(|_| {
            k += 1;
            !dup_a[k - 1]
        });
        let mut k = 0;
        let dup_b = &self.dup_b;
        self.lost.retain(|_| {
            k += 1;
            !dup_b[k - 1]
        });
    }

    fn write_output(&mut self) {
        self.output.clear();
        let p = &self.params;
        for &i in &self.tracked {
            let t = &self.arena[i];
            if !t.is_activated {
                continue;
            }
            let [x, y, w, h] = t.kf.tlwh();
            // ByteTrack's MOT17 output filter.
            let vertical = w / h > p.aspect_ratio_thresh;
            let big_enough = w * h > p.min_box_area;
            if !big_enough || vertical {
                continue;
            }
            self.output.push(Track {
                id: t.id,
                bbox: BBox::from_tlwh(x, y, w, h),
                score: t.score,
                class: t.class,
                state: TrackState::Tracked,
                age: self.frame_id - t.start_frame,
                hits: t.hits,
                time_since_update: 0,
            });
        }
    }
}

impl Tracker for ByteTrack {
    fn update(&mut self, detections: &[Detection]) -> &[Track] {
        self.frame_id += 1;
        for v in [
            &mut self.activated,
            &mut self.refind,
            &mut self.lost_new,
            &mut self.removed_new,
        ] {
            v.clear();
        }

        // Step 1: split the detections by score: high (> track_thresh) and low (0.1 < score < track_thresh).
        let thr = self.params.track_thresh;
        self.dets_high.clear();
        self.dets_low.clear();
        for d in detections {
            if d.score > thr {
                self.dets_high.push(Det::new(d));
            } else if d.score > LOW_SCORE && d.score < thr {
                self.dets_low.push(Det::new(d));
            }
        }

        // Confirmed tracks go to the pool; unconfirmed ones (one detection so far) wait for step 3b.
        self.unconfirmed.clear();
        self.pool.clear();
        for &i in &self.tracked {
            if self.arena[i].is_activated {
                self.pool.push(i);
            } else {
                self.unconfirmed.push(i);
            }
        }

        // Step 2: first association, tracked + lost tracks with the high-score detections.
        let s = self.next_stamp();
        Self::joint_into(&mut self.arena, s, &mut self.pool, &self.lost);
        let kf = self.kf;
        for &i in &self.pool {
            let t = &mut self.arena[i];
            if t.state != State::Tracked {
                t.kf.mean[7] = 0.0;
            }
            kf.predict(&mut t.kf);
        }
        let pool = std::mem::take(&mut self.pool);
        let high = std::mem::take(&mut self.dets_high);
        self.track_det_cost(&pool, &high, !self.params.mot20);
        self.matcher.assign(self.params.match_thresh);
        let result = std::mem::take(&mut self.matcher.result);
        for &(it, id) in &result.matches {
            let idx = pool[it];
            let was_tracked = self.arena[idx].state == State::Tracked;
            self.update_track(idx, &high[id]);
            if was_tracked {
                self.activated.push(idx);
            } else {
                self.refind.push(idx);
            }
        }
        self.u_track.clear();
        self.u_track.extend_from_slice(&result.unmatched_rows);
        self.u_det.clear();
        self.u_det.extend_from_slice(&result.unmatched_cols);
        self.matcher.result = result;

        // Step 3: second association, the still-unmatched tracked tracks with the low-score detections.
        self.r_tracked.clear();
        for &it in &self.u_track {
            if self.arena[pool[it]].state == State::Tracked {
                self.r_tracked.push(pool[it]);
            }
        }
        let r_tracked = std::mem::take(&mut self.r_tracked);
        let low = std::mem::take(&mut self.dets_low);
        self.track_det_cost(&r_tracked, &low, false);
        self.matcher.assign(SECOND_MATCH_THRESH);
        let result = std::mem::take(&mut self.matcher.result);
        for &(it, id) in &result.matches {
            let idx = r_tracked[it];
            let was_tracked = self.arena[idx].state == State::Tracked;
            self.update_track(idx, &low[id]);
            if was_tracked {
                self.activated.push(idx);
            } else {
                self.refind.push(idx);
            }
        }
        // Tracks unmatched twice are lost.
        for &it in &result.unmatched_rows {
            let idx = r_tracked[it];
            if self.arena[idx].state != State::Lost {
                self.arena[idx].state = State::Lost;
                self.lost_new.push(idx);
            }
        }
        self.matcher.result = result;

        // Step 3b: unconfirmed tracks with the high-score detections left over from step 2.
        self.remaining.clear();
        self.remaining.extend(self.u_det.iter().map(|&i| high[i]));
        let unconfirmed = std::mem::take(&mut self.unconfirmed);
        let remaining = std::mem::take(&mut self.remaining);
        self.track_det_cost(&unconfirmed, &remaining, !self.params.mot20);
        self.matcher.assign(UNCONFIRMED_MATCH_THRESH);
        let result = std::mem::take(&mut self.matcher.result);
        for &(it, id) in &result.matches {
            let idx = unconfirmed[it];
            self.update_track(idx, &remaining[id]);
            self.activated.push(idx);
        }
        for &it in &result.unmatched_rows {
            let idx = unconfirmed[it];
            self.arena[idx].state = State::Removed;
            self.removed_new.push(idx);
        }

        // Step 4: start new tracks from the remaining detections scoring above track_thresh + 0.1.
        for &id in &result.unmatched_cols {
            let det = remaining[id];
            if det.score < self.det_thresh {
                continue;
            }
            let idx = self.start_track(&det);
            self.activated.push(idx);
        }
        self.matcher.result = result;

        // Step 5: remove tracks lost for longer than the buffer, then update the track lists.
        for &i in &self.lost {
            let t = &mut self.arena[i];
            if self.frame_id - t.frame_id > self.max_time_lost {
                t.state = State::Removed;
                self.removed_new.push(i);
            }
        }
        self.update_lists();

        // Put the buffers back for the next frame.
        self.pool = pool;
        self.dets_high = high;
        self.dets_low = low;
        self.r_tracked = r_tracked;
        self.unconfirmed = unconfirmed;
        self.remaining = remaining;

        self.write_output();
        &self.output
    }

    fn reset(&mut self) {
        self.frame_id = 0;
        self.ids.reset();
        self.arena.clear();
        self.free.clear();
        self.tracked.clear();
        self.lost.clear();
        self.output.clear();
        self.configure();
    }
}
