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
//! **How the tracks are stored.** The original keeps track objects in Python lists (`tracked_stracks`,
//! `lost_stracks`, `removed_stracks`) and moves references between them with `joint_stracks` /
//! `sub_stracks`, which test membership by track id. Here every track lives in one arena (`Vec<STrack>`),
//! the lists hold arena indices, and a deleted track's slot goes on a free list for the next new track, so
//! that a frame moves indices, not tracks, and allocates nothing once the arena has reached the largest
//! number of tracks held at once. Membership tests use stamps instead of sets: each list operation takes a
//! fresh number from a counter, marks the tracks of one list with it (`mark = stamp`), and a track is "in"
//! that list when its mark equals the stamp, so no set is built or cleared per operation and an older mark
//! can never be mistaken for a current one. The removed list, which the original lets grow for the whole
//! run and reads only to filter the lost list, is a flag (`in_removed`); a track in neither the tracked nor
//! the lost list after a frame's bookkeeping is dead and its slot is freed.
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
use crate::assignment::Assignment;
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

#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
enum State {
    Tracked,
    Lost,
    Removed,
}

/// One track (the original's `STrack`).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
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
    /// The detection (index in the input of frame `frame_id`) that last started or updated the track.
    det_index: u32,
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

/// A detection as the original sees it: `tlwh` from `x2 - x1`, and `tlbr` back from it; `index` is its
/// position in the frame's input.
#[derive(Debug, Clone, Copy)]
struct Det {
    tlwh: [f64; 4],
    score: f64,
    class: i32,
    index: u32,
}

impl Det {
    fn new(index: usize, d: &Detection) -> Self {
        let b = &d.bbox;
        Det {
            tlwh: [b.x1, b.y1, b.x2 - b.x1, b.y2 - b.y1],
            score: d.score,
            class: d.class,
            index: index as u32,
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

/// The tracks: the arena that holds them, the original's two track lists as indices into it, and the frame
/// and identity counters (see the module documentation).
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
struct Tracks {
    frame_id: u32,
    ids: IdCounter,
    arena: Vec<STrack>,
    /// Arena slots of deleted tracks, for reuse.
    free: Vec<usize>,
    /// The last stamp handed out.
    stamp: u64,
    /// `tracked_stracks`: tracked tracks, confirmed or not.
    tracked: Vec<usize>,
    /// `lost_stracks`.
    lost: Vec<usize>,
}

impl Tracks {
    fn next_stamp(&mut self) -> u64 {
        self.stamp += 1;
        self.stamp
    }

    /// `STrack.activate`: a new track from a detection, in a free slot.
    fn start(&mut self, kf: &XyahKalman, det: &Det) -> usize {
        let t = STrack {
            id: self.ids.next_id(),
            kf: kf.initiate(det.xyah()),
            state: State::Tracked,
            // Only tracks born on the first frame are confirmed without a second match.
            is_activated: self.frame_id == 1,
            score: det.score,
            class: det.class,
            frame_id: self.frame_id,
            start_frame: self.frame_id,
            hits: 1,
            det_index: det.index,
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
    fn update(&mut self, kf: &XyahKalman, idx: usize, det: &Det) {
        let frame_id = self.frame_id;
        let t = &mut self.arena[idx];
        kf.update(&mut t.kf, &det.xyah());
        t.frame_id = frame_id;
        t.state = State::Tracked;
        t.is_activated = true;
        t.score = det.score;
        t.class = det.class;
        t.hits += 1;
        t.det_index = det.index;
    }

    /// Step 5's list bookkeeping, exactly in the original's order.
    fn update_lists(&mut self, f: &FrameLists, cost: &mut CostBuffers) {
        // tracked = [t for t in tracked if Tracked] + activated + refind (joint: no duplicates)
        let arena = &mut self.arena;
        self.tracked.retain(|&i| arena[i].state == State::Tracked);
        let s = self.next_stamp();
        joint_into(&mut self.arena, s, &mut self.tracked, &f.activated);
        joint_into(&mut self.arena, s, &mut self.tracked, &f.refind);
        // lost = sub(lost, tracked) + lost_new, then sub(lost, removed) with the removed list as it was
        // before this frame's removals are added to it.
        let arena = &self.arena;
        self.lost.retain(|&i| arena[i].mark != s);
        self.lost.extend_from_slice(&f.lost_new);
        self.lost.retain(|&i| !arena[i].in_removed);
        for &i in &f.removed_new {
            self.arena[i].in_removed = true;
        }
        self.remove_duplicates(cost);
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
    fn remove_duplicates(&mut self, cost: &mut CostBuffers) {
        let (na, nb) = (self.tracked.len(), self.lost.len());
        if na == 0 || nb == 0 {
            return;
        }
        cost.fill(
            &self.arena,
            &self.tracked,
            self.lost.iter().map(|&i| self.arena[i].tlbr()),
        );
        cost.matcher.iou_cost(
            &cost.boxes_a,
            &cost.boxes_b,
            PixelConvention::Inclusive,
            None,
        );
        cost.dup_a.clear();
        cost.dup_a.resize(na, false);
        cost.dup_b.clear();
        cost.dup_b.resize(nb, false);
        for p in 0..na {
            let row = cost.matcher.cost.row(p);
            for (q, &dist) in row.iter().enumerate() {
                if dist < DUPLICATE_DIST {
                    let tp = &self.arena[self.tracked[p]];
                    let tq = &self.arena[self.lost[q]];
                    let timep = tp.frame_id as i64 - tp.start_frame as i64;
                    let timeq = tq.frame_id as i64 - tq.start_frame as i64;
                    if timep > timeq {
                        cost.dup_b[q] = true;
                    } else {
                        cost.dup_a[p] = true;
                    }
                }
            }
        }
        let mut dup = cost.dup_a.iter();
        self.tracked.retain(|_| !dup.next().unwrap());
        let mut dup = cost.dup_b.iter();
        self.lost.retain(|_| !dup.next().unwrap());
    }
}

/// `joint_stracks(a, b)` into `a`: appends the tracks of `b` not already in `a` (membership by `stamp`).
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

/// One frame's detection bands and track lists (the locals of the original's `update`), kept between
/// frames only for their buffers.
#[derive(Debug, Clone, Default)]
struct FrameLists {
    high: Vec<Det>,
    low: Vec<Det>,
    /// The high-score detections left unmatched by the first association.
    remaining: Vec<Det>,
    unconfirmed: Vec<usize>,
    /// `strack_pool`: confirmed tracked tracks, then the lost ones.
    pool: Vec<usize>,
    r_tracked: Vec<usize>,
    activated: Vec<usize>,
    refind: Vec<usize>,
    lost_new: Vec<usize>,
    removed_new: Vec<usize>,
}

/// The cost matrix, the assignment and the box buffers they are computed from.
#[derive(Debug, Clone, Default)]
struct CostBuffers {
    matcher: Matcher,
    boxes_a: Vec<BBox>,
    boxes_b: Vec<BBox>,
    scores: Vec<f64>,
    dup_a: Vec<bool>,
    dup_b: Vec<bool>,
}

impl CostBuffers {
    /// The boxes of the tracks `rows` (from the Kalman state) and the boxes `cols`.
    fn fill(&mut self, arena: &[STrack], rows: &[usize], cols: impl Iterator<Item = BBox>) {
        self.boxes_a.clear();
        self.boxes_a.extend(rows.iter().map(|&i| arena[i].tlbr()));
        self.boxes_b.clear();
        self.boxes_b.extend(cols);
    }

    /// `1 - IoU(track, detection)` (inclusive pixels), fused with the detection scores when asked, then
    /// `lapjv` with the cost limit `limit`.
    fn associate(
        &mut self,
        arena: &[STrack],
        tracks: &[usize],
        dets: &[Det],
        fuse: bool,
        limit: f64,
    ) -> &Assignment {
        self.fill(arena, tracks, dets.iter().map(Det::tlbr));
        self.scores.clear();
        self.scores.extend(dets.iter().map(|d| d.score));
        let scores = fuse.then_some(self.scores.as_slice());
        self.matcher.iou_cost(
            &self.boxes_a,
            &self.boxes_b,
            PixelConvention::Inclusive,
            scores,
        );
        self.matcher.assign(limit)
    }
}

/// The ByteTrack tracker.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct ByteTrack {
    params: ByteTrackParams,
    kf: XyahKalman,
    det_thresh: f64,
    max_time_lost: u32,
    tracks: Tracks,
    #[serde(skip)]
    frame: FrameLists,
    #[serde(skip)]
    cost: CostBuffers,
    #[serde(skip)]
    output: Vec<Track>,
}

impl ByteTrack {
    /// A tracker with these parameters.
    pub fn new(params: ByteTrackParams) -> Self {
        let mut t = ByteTrack {
            params,
            kf: XyahKalman::new(),
            det_thresh: 0.0,
            max_time_lost: 0,
            tracks: Tracks::default(),
            frame: FrameLists::default(),
            cost: CostBuffers::default(),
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
        self.tracks.tracked.len() + self.tracks.lost.len()
    }

    fn write_output(&mut self) {
        self.output.clear();
        let p = &self.params;
        let tracks = &self.tracks;
        for &i in &tracks.tracked {
            let t = &tracks.arena[i];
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
                age: tracks.frame_id - t.start_frame,
                hits: t.hits,
                time_since_update: 0,
                // Every reported track was matched or started in this frame.
                det_index: (t.frame_id == tracks.frame_id).then_some(t.det_index),
            });
        }
    }
}

impl Tracker for ByteTrack {
    fn update(&mut self, detections: &[Detection]) -> &[Track] {
        // Borrowed field by field: the track store, this frame's lists and the cost buffers are used
        // side by side below.
        let ByteTrack {
            params: p,
            kf,
            det_thresh,
            max_time_lost,
            tracks,
            frame: f,
            cost,
            output: _,
        } = self;
        tracks.frame_id += 1;
        for v in [
            &mut f.activated,
            &mut f.refind,
            &mut f.lost_new,
            &mut f.removed_new,
        ] {
            v.clear();
        }

        // Step 1: split the detections by score: high (> track_thresh) and low (0.1 < score < track_thresh).
        let thr = p.track_thresh;
        f.high.clear();
        f.low.clear();
        for (i, d) in detections.iter().enumerate() {
            if d.score > thr {
                f.high.push(Det::new(i, d));
            } else if d.score > LOW_SCORE && d.score < thr {
                f.low.push(Det::new(i, d));
            }
        }

        // Confirmed tracks go to the pool; unconfirmed ones (one detection so far) wait for step 3b.
        f.unconfirmed.clear();
        f.pool.clear();
        for &i in &tracks.tracked {
            if tracks.arena[i].is_activated {
                f.pool.push(i);
            } else {
                f.unconfirmed.push(i);
            }
        }

        // Step 2: first association, tracked + lost tracks with the high-score detections.
        let s = tracks.next_stamp();
        joint_into(&mut tracks.arena, s, &mut f.pool, &tracks.lost);
        for &i in &f.pool {
            let t = &mut tracks.arena[i];
            if t.state != State::Tracked {
                t.kf.mean[7] = 0.0;
            }
            kf.predict(&mut t.kf);
        }
        let result = cost.associate(&tracks.arena, &f.pool, &f.high, !p.mot20, p.match_thresh);
        for &(it, id) in &result.matches {
            let idx = f.pool[it];
            let was_tracked = tracks.arena[idx].state == State::Tracked;
            tracks.update(kf, idx, &f.high[id]);
            if was_tracked {
                f.activated.push(idx);
            } else {
                f.refind.push(idx);
            }
        }
        // The still-unmatched tracked tracks go on to step 3, the unmatched detections to step 3b.
        f.r_tracked.clear();
        for &it in &result.unmatched_rows {
            if tracks.arena[f.pool[it]].state == State::Tracked {
                f.r_tracked.push(f.pool[it]);
            }
        }
        f.remaining.clear();
        f.remaining
            .extend(result.unmatched_cols.iter().map(|&i| f.high[i]));

        // Step 3: second association, those tracks with the low-score detections (IoU only).
        let result = cost.associate(
            &tracks.arena,
            &f.r_tracked,
            &f.low,
            false,
            SECOND_MATCH_THRESH,
        );
        for &(it, id) in &result.matches {
            let idx = f.r_tracked[it];
            let was_tracked = tracks.arena[idx].state == State::Tracked;
            tracks.update(kf, idx, &f.low[id]);
            if was_tracked {
                f.activated.push(idx);
            } else {
                f.refind.push(idx);
            }
        }
        // Tracks unmatched twice are lost.
        for &it in &result.unmatched_rows {
            let idx = f.r_tracked[it];
            if tracks.arena[idx].state != State::Lost {
                tracks.arena[idx].state = State::Lost;
                f.lost_new.push(idx);
            }
        }

        // Step 3b: unconfirmed tracks with the high-score detections left over from step 2.
        let result = cost.associate(
            &tracks.arena,
            &f.unconfirmed,
            &f.remaining,
            !p.mot20,
            UNCONFIRMED_MATCH_THRESH,
        );
        for &(it, id) in &result.matches {
            let idx = f.unconfirmed[it];
            tracks.update(kf, idx, &f.remaining[id]);
            f.activated.push(idx);
        }
        for &it in &result.unmatched_rows {
            let idx = f.unconfirmed[it];
            tracks.arena[idx].state = State::Removed;
            f.removed_new.push(idx);
        }

        // Step 4: start new tracks from the remaining detections scoring above track_thresh + 0.1.
        for &id in &result.unmatched_cols {
            let det = f.remaining[id];
            if det.score < *det_thresh {
                continue;
            }
            let idx = tracks.start(kf, &det);
            f.activated.push(idx);
        }

        // Step 5: remove tracks lost for longer than the buffer, then update the track lists.
        for &i in &tracks.lost {
            let t = &mut tracks.arena[i];
            if tracks.frame_id - t.frame_id > *max_time_lost {
                t.state = State::Removed;
                f.removed_new.push(i);
            }
        }
        tracks.update_lists(f, cost);

        self.write_output();
        &self.output
    }

    fn reset(&mut self) {
        self.tracks.frame_id = 0;
        self.tracks.ids.reset();
        self.tracks.arena.clear();
        self.tracks.free.clear();
        self.tracks.tracked.clear();
        self.tracks.lost.clear();
        self.output.clear();
        self.configure();
    }
}
