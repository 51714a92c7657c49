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
//! The tracks live in the arena of the ByteTrack family ([`super::arena`]: the original's track lists as
//! indices into one store, membership by stamps, slots reused), with the Kalman state and the index of the
//! last matched detection as each track's payload, so that a frame allocates nothing once the arena has
//! reached the largest number of tracks held at once.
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

use super::arena::{Changes, State, TrackBox, Tracks};
use super::{Matcher, Tracker};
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

/// What ByteTrack keeps per track besides the arena's bookkeeping (the rest of the original's `STrack`).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
struct ByteState {
    kf: XyahState,
    /// The detection (index in the input of the track's last frame) that last started or updated it.
    det_index: u32,
}

impl Default for ByteState {
    fn default() -> Self {
        ByteState {
            kf: XyahState {
                mean: [0.0; 8],
                cov: [[0.0; 8]; 8],
            },
            det_index: 0,
        }
    }
}

impl TrackBox for ByteState {
    /// `STrack.tlbr`.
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

/// `STrack.activate`: a new track from a detection.
fn start_track(tracks: &mut Tracks<ByteState>, kf: &XyahKalman, det: &Det) -> usize {
    tracks.start(det.score, det.class, |st| {
        st.kf = kf.initiate(det.xyah());
        st.det_index = det.index;
    })
}

/// `STrack.update` / `STrack.re_activate` (same effect on the state we keep).
fn update_track(tracks: &mut Tracks<ByteState>, kf: &XyahKalman, idx: usize, det: &Det) {
    tracks.matched(idx, det.score, det.class);
    let st = &mut tracks.arena[idx].kf;
    kf.update(&mut st.kf, &det.xyah());
    st.det_index = det.index;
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
    changes: Changes,
}

/// The cost matrix, the assignment and the box buffers they are computed from.
#[derive(Debug, Clone, Default)]
struct CostBuffers {
    matcher: Matcher,
    boxes_a: Vec<BBox>,
    boxes_b: Vec<BBox>,
    scores: Vec<f64>,
}

impl CostBuffers {
    /// `1 - IoU(track, detection)` (inclusive pixels, track boxes from the Kalman state), fused with the
    /// detection scores when asked, then `lapjv` with the cost limit `limit`.
    fn associate(
        &mut self,
        tracks: &Tracks<ByteState>,
        rows: &[usize],
        dets: &[Det],
        fuse: bool,
        limit: f64,
    ) -> &Assignment {
        self.boxes_a.clear();
        self.boxes_a
            .extend(rows.iter().map(|&i| tracks.arena[i].kf.tlbr()));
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
    tracks: Tracks<ByteState>,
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
        self.tracks.live()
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
            let [x, y, w, h] = t.kf.kf.tlwh();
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
                det_index: (t.frame_id == tracks.frame_id).then_some(t.kf.det_index),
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
        f.changes.clear();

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

        // Step 2: first association, confirmed tracked + lost tracks with the high-score detections;
        // unconfirmed ones (one detection so far) wait for step 3b.
        tracks.split_pool(&mut f.pool, &mut f.unconfirmed);
        for &i in &f.pool {
            let t = &mut tracks.arena[i];
            if t.state != State::Tracked {
                t.kf.kf.mean[7] = 0.0;
            }
            kf.predict(&mut t.kf.kf);
        }
        let ch = &mut f.changes;
        let result = cost.associate(tracks, &f.pool, &f.high, !p.mot20, p.match_thresh);
        for &(it, id) in &result.matches {
            let idx = f.pool[it];
            let was_tracked = tracks.arena[idx].state == State::Tracked;
            update_track(tracks, kf, idx, &f.high[id]);
            if was_tracked {
                ch.activated.push(idx);
            } else {
                ch.refind.push(idx);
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
        let result = cost.associate(tracks, &f.r_tracked, &f.low, false, SECOND_MATCH_THRESH);
        for &(it, id) in &result.matches {
            let idx = f.r_tracked[it];
            let was_tracked = tracks.arena[idx].state == State::Tracked;
            update_track(tracks, kf, idx, &f.low[id]);
            if was_tracked {
                ch.activated.push(idx);
            } else {
                ch.refind.push(idx);
            }
        }
        // Tracks unmatched twice are lost.
        for &it in &result.unmatched_rows {
            let idx = f.r_tracked[it];
            if tracks.arena[idx].state != State::Lost {
                tracks.arena[idx].state = State::Lost;
                ch.lost_new.push(idx);
            }
        }

        // Step 3b: unconfirmed tracks with the high-score detections left over from step 2.
        let result = cost.associate(
            tracks,
            &f.unconfirmed,
            &f.remaining,
            !p.mot20,
            UNCONFIRMED_MATCH_THRESH,
        );
        for &(it, id) in &result.matches {
            let idx = f.unconfirmed[it];
            update_track(tracks, kf, idx, &f.remaining[id]);
            ch.activated.push(idx);
        }
        for &it in &result.unmatched_rows {
            let idx = f.unconfirmed[it];
            tracks.arena[idx].state = State::Removed;
            ch.removed_new.push(idx);
        }

        // Step 4: start new tracks from the remaining detections scoring above track_thresh + 0.1.
        for &id in &result.unmatched_cols {
            let det = f.remaining[id];
            if det.score < *det_thresh {
                continue;
            }
            let idx = start_track(tracks, kf, &det);
            ch.activated.push(idx);
        }

        // Step 5: remove tracks lost for longer than the buffer, then update the track lists.
        tracks.remove_expired(*max_time_lost, ch);
        tracks.update_lists(ch);

        self.write_output();
        &self.output
    }

    fn reset(&mut self) {
        self.tracks.reset();
        self.output.clear();
        self.configure();
    }
}
