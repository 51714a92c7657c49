//! `best`: kestrel's own online tracker, assembled from the parts of the trackers on main and kept where
//! they measurably help (`docs/best.md` has every setting tried, `scripts/sweep_best.sh` reruns them).
//!
//! The parts: BoT-SORT's x, y, w, h Kalman filter and camera-motion compensation (`--gmc-dir`, or
//! `cmc=flow` on the frames); the height-modulated IoU of Hybrid-SORT; ByteTrack's second association of
//! low-score detections; OC-SORT's observation-centric re-update (ORU); BoT-SORT's appearance rule where
//! detections carry embeddings; StrongSORT's noise-scale-adaptive update (NSA) with a floor on its scale.
//! OC-SORT's recovery (OCR) and momentum (OCM) and the buffered IoU are options, off by default: measured,
//! they did not help on both benchmarks. One update:
//!
//! 1. **Bands.** Detections above `track_high_thresh` are high (with their features), those strictly
//!    between `track_low_thresh` and it low.
//! 2. **Predict.** Confirmed tracked and lost tracks form the pool; the pool is predicted, then pool and
//!    unconfirmed tracks are carried through the frame's camera motion, and so is each track's memory of
//!    its last observation and of its filter right after it (for ORU).
//! 3. **First association**, pool against high detections. The IoU (inclusive pixels) times the IoU of
//!    the two boxes' vertical extents (`height_modulated`), times the detection score (`fuse_score`); with
//!    appearance the cost is the smaller of `1 -` that and the gated, halved cosine distance (BoT-SORT's
//!    rule); with OCM (`inertia > 0`) the direction-consistency term is taken off. `lapjv` under
//!    `match_thresh`.
//! 4. **Second association** (BYTE), the still-unmatched tracked tracks against the low detections, the
//!    (height-modulated) IoU alone, under `second_match_thresh`.
//! 5. **OCR** (`ocr_thresh > 0`): pool tracks still unmatched against the high detections left over, by
//!    the IoU of the track's *last observation*. Tracked tracks unmatched now are lost.
//! 6. **Unconfirmed** tracks against the high detections left over, the costs of step 3 without OCM,
//!    under `unconfirmed_match_thresh`; unconfirmed tracks unmatched are removed.
//! 7. **New tracks** from the left-over high detections scoring at least `new_track_thresh`; lost tracks
//!    unmatched for more than `int(frame_rate / 30 * track_buffer)` frames are removed; lists merged and
//!    tracked/lost duplicates dropped (ByteTrack's bookkeeping, [`arena`](super::arena)).
//!
//! **ORU.** Whenever a track is matched after `g > 1` frames without a match (in any association), its
//! filter goes back to the state right after its last observation and is re-run over the `g` frames: a
//! prediction per frame, each followed by an update with the observation interpolated linearly (x, y, w, h)
//! between the last observation and the new one (the new one itself at the end). The error the filter built
//! up while coasting is so replaced by a constant-velocity bridge, as in OC-SORT.
//!
//! **NSA.** Every Kalman update scales the measurement noise by `max(1 - nsa * score, nsa_floor)`: a
//! confident detection is trusted more, as in StrongSORT, but never more than the floor allows, so a
//! detector whose scores all sit near 1 (SORT's Faster R-CNN on MOT15) does not take the filter's
//! measurement noise away and leave it following every jittery box.
//!
//! Reported: the confirmed tracked tracks (with `report_unconfirmed`, also those not yet confirmed, as
//! BoT-SORT does) with `w * h > min_box_area` and not `w / h > aspect_ratio_thresh`, box from the Kalman state,
//! score of the last matched detection.
//!
//! ```
//! use kestrel::trackers::{Best, BestParams, Tracker};
//! use kestrel::{BBox, Detection};
//! let mut t = Best::new(BestParams::default());
//! for f in 0..4 {
//!     let d = Detection::new(BBox::from_tlwh(100.0 + 3.0 * f as f64, 80.0, 40.0, 100.0), 0.9);
//!     let tracks = t.update(&[d]);
//!     assert_eq!((tracks.len(), tracks[0].id), (1, 1));
//! }
//! ```

use super::Tracker;
use super::arena::{State, Tracks};
use super::association::Matcher;
use super::botsort::{
    BotState, CostRule, Costs, Det, Frame, OutputRule, predict_pool, start_track,
    update_track_scaled, write_tracks,
};
use super::cmc::CmcMethod;
use super::params::{ParamDef, ParamValue, Params, known_names, tracker_params};
use crate::error::{Error, Result};
use crate::flow::{Transform, warp_botsort_state};
use crate::geometry::{BBox, PixelConvention};
use crate::motion::{XywhKalman, XywhState};
use crate::types::{Detection, Track};

tracker_params! {
    /// The settings of `--tracker best` (how they were chosen: `docs/best.md`, `scripts/sweep_best.sh`).
    pub struct BestParams for "best" {
        /// Detections scoring above this enter the first association (and carry appearance features).
        track_high_thresh: f64 = 0.6 in 0.0..=1.0,
        /// Detections scoring at most this are ignored; those between it and track_high_thresh enter the
        /// second association.
        track_low_thresh: f64 = 0.1 in 0.0..=1.0,
        /// Unmatched high detections scoring at least this start new tracks.
        new_track_thresh: f64 = 0.7 in 0.0..=1.0,
        /// Frames a lost track is kept (at 30 fps; scaled by frame_rate / 30).
        track_buffer: u32 = 30,
        /// Cost limit of the first association.
        match_thresh: f64 = 0.75 in 0.0..=1.0,
        /// Boxes widened by this fraction of their size on each side for the IoU of the first and
        /// unconfirmed associations (buffered IoU); 0 is the plain IoU.
        iou_buffer: f64 = 0.0 in 0.0..=2.0,
        /// Multiply the IoU by the IoU of the boxes' vertical extents (height-modulated IoU) in the first
        /// and unconfirmed associations.
        height_modulated: bool = true,
        /// Cost limit (1 - IoU) of the second association (low-score detections).
        second_match_thresh: f64 = 0.5 in 0.0..=1.0,
        /// Cost limit (1 - IoU of the last observation) of the recovery association (OCR); 0 turns it off.
        ocr_thresh: f64 = 0.0 in 0.0..=1.0,
        /// Cost limit of the association of unconfirmed tracks.
        unconfirmed_match_thresh: f64 = 0.7 in 0.0..=1.0,
        /// NSA (StrongSORT's noise-scale-adaptive update): the Kalman update's measurement noise scaled by
        /// max(1 - nsa * the detection's score, nsa_floor); 0 is the plain update, 1 StrongSORT's.
        nsa: f64 = 0.9 in 0.0..=1.0,
        /// The smallest NSA scale: a detection scoring near 1 still keeps this share of the measurement
        /// noise (0: StrongSORT's unbounded NSA).
        nsa_floor: f64 = 0.25 in 0.0..=1.0,
        /// OCM's weight: the direction-consistency term taken off the first association's costs (0: off).
        inertia: f64 = 0.0 in 0.0..=10.0,
        /// OCM: frames between the two observations that give a track's direction of motion.
        delta_t: u32 = 3 in 1..=1000,
        /// Re-run a re-found track's filter over a linear bridge from its last observation (ORU).
        oru: bool = true,
        /// Frame rate of the video; the lost-track buffer is int(frame_rate / 30 * track_buffer) frames.
        frame_rate: f64 = 30.0 in 0.001..=1000000.0,
        /// Multiply the IoU similarity by the detection score in the first and unconfirmed associations.
        fuse_score: bool = true,
        /// Pairs whose IoU distance exceeds this get no appearance match.
        proximity_thresh: f64 = 0.5 in 0.0..=1.0,
        /// Halved cosine distances above this count as no appearance match (1).
        appearance_thresh: f64 = 0.25 in 0.0..=1.0,
        /// Compare appearance where detections carry embeddings.
        with_reid: bool = true,
        /// Camera-motion compensation: none, file (BoT-SORT's GMC files, --gmc-dir) or flow.
        cmc: CmcMethod = "none",
        /// Also report tracks born on a later frame than the first and not yet matched again.
        report_unconfirmed: bool = false,
        /// Output filter: tracks with w * h <= min_box_area are not reported.
        min_box_area: f64 = 10.0,
        /// Output filter: tracks with w / h > aspect_ratio_thresh are not reported (MOT17 pedestrians).
        aspect_ratio_thresh: f64 = 1.6,
    }
}

/// What a track remembers of its last observation, carried through the camera motion while it coasts.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
struct Memory {
    /// The filter right after the last update (where ORU starts again).
    after_update: XywhState,
    /// The last observation `[x, y, w, h]` as the state's first four entries (so that the camera motion
    /// moves it as it moves a state).
    observation: XywhState,
    /// Frame and centre of the observations of the last `delta_t` frames (OCM), oldest first.
    recent: Vec<(u32, [f64; 2])>,
    /// OCM: the unit direction of motion between two observations about `delta_t` frames apart.
    direction: Option<[f64; 2]>,
}

/// `v / |v|` (`+ 1e-6` in the norm, as OC-SORT's `speed_direction`).
#[inline]
fn unit(dx: f64, dy: f64) -> [f64; 2] {
    let n = (dx * dx + dy * dy).sqrt() + 1e-6;
    [dx / n, dy / n]
}

impl Memory {
    fn warp(&mut self, warp: &Transform) {
        warp_botsort_state(
            warp,
            &mut self.after_update.mean,
            &mut self.after_update.cov,
        );
        warp_botsort_state(warp, &mut self.observation.mean, &mut self.observation.cov);
        for (_, c) in &mut self.recent {
            let (x, y) = warp.apply(c[0], c[1]);
            *c = [x, y];
        }
    }

    /// OC-SORT's `k_previous_obs`: the centre of the oldest observation made at most `delta_t` frames
    /// before `frame`, else that of the last observation.
    fn previous_centre(&self, frame: u32, delta_t: u32) -> [f64; 2] {
        self.recent
            .iter()
            .find(|(f, _)| frame - f <= delta_t)
            .map_or_else(
                || {
                    let [x, y, _, _] = self.observation();
                    [x, y]
                },
                |(_, c)| *c,
            )
    }

    fn observation(&self) -> [f64; 4] {
        let m = &self.observation.mean;
        [m[0], m[1], m[2], m[3]]
    }

    fn observation_box(&self) -> BBox {
        let [x, y, w, h] = self.observation();
        let (l, t) = (x - w / 2.0, y - h / 2.0);
        BBox::new(l, t, l + w, t + h)
    }
}

/// The `best` tracker.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Best {
    params: BestParams,
    kf: XywhKalman,
    max_time_lost: u32,
    tracks: Tracks<BotState>,
    /// Per arena slot, the memory of that slot's track.
    memory: Vec<Memory>,
    // Per-frame scratch: rebuilt every frame, so a restored tracker starts them empty.
    #[serde(skip)]
    frame: Frame,
    #[serde(skip)]
    costs: Costs,
    #[serde(skip)]
    ocr: Matcher,
    #[serde(skip)]
    ocr_tracks: Vec<usize>,
    #[serde(skip)]
    ocr_boxes: Vec<BBox>,
    #[serde(skip)]
    det_boxes: Vec<BBox>,
    #[serde(skip)]
    output: Vec<Track>,
}

impl Best {
    /// A tracker with these parameters.
    pub fn new(params: BestParams) -> Self {
        let max_time_lost = (params.frame_rate / 30.0 * params.track_buffer as f64).max(0.0) as u32;
        Best {
            params,
            kf: XywhKalman::new(),
            max_time_lost,
            tracks: Tracks::default(),
            memory: Vec::new(),
            frame: Frame::default(),
            costs: Costs::default(),
            ocr: Matcher::new(),
            ocr_tracks: Vec::new(),
            ocr_boxes: Vec::new(),
            det_boxes: Vec::new(),
            output: Vec::new(),
        }
    }

    /// The parameters.
    pub fn params(&self) -> &BestParams {
        &self.params
    }

    /// Advances one frame with its detections and the camera motion `warp` from the previous frame to this
    /// one, and returns the tracks to report.
    pub fn update_warped(&mut self, detections: &[Detection], warp: &Transform) -> &[Track] {
        let p = &self.params;
        let kf = &self.kf;
        let tracks = &mut self.tracks;
        let f = &mut self.frame;
        let memory = &mut self.memory;
        tracks.frame_id += 1;
        f.changes.clear();

        // 1. Bands.
        f.split(
            detections,
            p.track_high_thresh,
            p.track_low_thresh,
            p.with_reid,
        );

        // 2. Predict the pool, carry everything through the camera motion.
        predict_pool(tracks, kf, f, warp);
        if *warp != Transform::identity() {
            for &i in f.pool.iter().chain(&f.unconfirmed) {
                memory[i].warp(warp);
            }
        }

        // 3. First association: the pool with the high detections.
        let rule = CostRule {
            fuse_score: p.fuse_score,
            reid: p.with_reid && !f.feats.is_empty(),
            proximity_thresh: p.proximity_thresh,
            appearance_thresh: p.appearance_thresh,
            buffer: p.iou_buffer,
            height_modulated: p.height_modulated,
        };
        self.costs.fill(&tracks.arena, &f.pool, &f.high, f, rule);
        if p.inertia > 0.0 {
            let cost = &mut self.costs.matcher.cost;
            add_momentum(cost, &f.pool, &f.high, memory, tracks.frame_id, p);
        }
        let result = self.costs.matcher.assign(p.match_thresh);
        for &(it, id) in &result.matches {
            let det = f.high[id];
            matched(tracks, memory, kf, f.pool[it], &det, f, p);
        }
        // Unmatched tracked tracks go on to the low detections, all unmatched ones to OCR.
        f.r_tracked.clear();
        self.ocr_tracks.clear();
        for &it in &result.unmatched_rows {
            let idx = f.pool[it];
            if tracks.arena[idx].state == State::Tracked {
                f.r_tracked.push(idx);
            } else {
                self.ocr_tracks.push(idx);
            }
        }
        f.remaining.clear();
        f.remaining
            .extend(result.unmatched_cols.iter().map(|&i| f.high[i]));

        // 4. Second association (BYTE): those tracked tracks with the low detections, IoU only.
        let iou_only = CostRule {
            fuse_score: false,
            reid: false,
            buffer: 0.0,
            ..rule
        };
        self.costs
            .fill(&tracks.arena, &f.r_tracked, &f.low, f, iou_only);
        let result = self.costs.matcher.assign(p.second_match_thresh);
        for &(it, id) in &result.matches {
            let det = f.low[id];
            matched(tracks, memory, kf, f.r_tracked[it], &det, f, p);
        }
        let tracked_left = self.ocr_tracks.len();
        self.ocr_tracks
            .extend(result.unmatched_rows.iter().map(|&it| f.r_tracked[it]));

        // 5. OCR: the tracks left against the high detections left, by their last observations.
        if p.ocr_thresh > 0.0 && !self.ocr_tracks.is_empty() && !f.remaining.is_empty() {
            self.ocr_boxes.clear();
            self.ocr_boxes
                .extend(self.ocr_tracks.iter().map(|&i| memory[i].observation_box()));
            self.det_boxes.clear();
            self.det_boxes.extend(f.remaining.iter().map(Det::tlbr));
            self.ocr.iou_cost(
                &self.ocr_boxes,
                &self.det_boxes,
                PixelConvention::Inclusive,
                None,
            );
            let result = self.ocr.assign(p.ocr_thresh);
            let mut taken = vec![false; f.remaining.len()];
            for &(it, id) in &result.matches {
                let idx = self.ocr_tracks[it];
                let det = f.remaining[id];
                matched(tracks, memory, kf, idx, &det, f, p);
                taken[id] = true;
            }
            let mut k = 0;
            f.remaining.retain(|_| {
                k += 1;
                !taken[k - 1]
            });
        }
        // Tracked tracks still unmatched are lost.
        for &idx in &self.ocr_tracks[tracked_left..] {
            if tracks.arena[idx].state == State::Tracked
                && tracks.arena[idx].frame_id != tracks.frame_id
            {
                tracks.arena[idx].state = State::Lost;
                f.changes.lost_new.push(idx);
            }
        }

        // 6. Unconfirmed tracks with the high detections left.
        self.costs
            .fill(&tracks.arena, &f.unconfirmed, &f.remaining, f, rule);
        let result = self.costs.matcher.assign(p.unconfirmed_match_thresh);
        for &(it, id) in &result.matches {
            let det = f.remaining[id];
            matched(tracks, memory, kf, f.unconfirmed[it], &det, f, p);
        }
        for &it in &result.unmatched_rows {
            let idx = f.unconfirmed[it];
            tracks.arena[idx].state = State::Removed;
            f.changes.removed_new.push(idx);
        }

        // 7. New tracks, expiry, the lists.
        for &id in &result.unmatched_cols {
            let det = f.remaining[id];
            if det.score >= p.new_track_thresh {
                let idx = start_track(tracks, kf, &det, f);
                if memory.len() <= idx {
                    memory.resize_with(idx + 1, Memory::default);
                }
                remember(
                    &mut memory[idx],
                    &tracks.arena[idx].kf.kf,
                    &det,
                    tracks.frame_id,
                    p.delta_t,
                    true,
                );
            }
        }
        tracks.remove_expired(self.max_time_lost, &mut f.changes);
        tracks.update_lists(&f.changes);

        let rule = OutputRule {
            min_box_area: p.min_box_area,
            aspect_ratio_thresh: p.aspect_ratio_thresh,
            unconfirmed: p.report_unconfirmed,
        };
        write_tracks(&self.tracks, rule, &mut self.output);
        &self.output
    }
}

/// The state right after an update and the observation, for a later ORU, and (OCM) the direction of
/// motion from the observation about `delta_t` frames back to this one; `fresh` for a new track.
fn remember(m: &mut Memory, st: &XywhState, det: &Det, frame: u32, delta_t: u32, fresh: bool) {
    let [x, y, _, _] = det.xywh();
    if fresh {
        m.recent.clear();
        m.direction = None;
    } else {
        let [px, py] = m.previous_centre(frame, delta_t);
        m.direction = Some(unit(x - px, y - py));
    }
    m.recent.push((frame, [x, y]));
    m.recent.retain(|(f, _)| frame - f < delta_t);
    m.after_update = st.clone();
    m.observation = XywhState::default();
    m.observation.mean[..4].copy_from_slice(&det.xywh());
}

/// OCM: lowers the cost of each overlapping pair (track `tracks[r]`, detection `dets[c]`) by how well the
/// direction from the track's observation about `delta_t` frames back to the detection agrees with the
/// track's own direction of motion, `inertia * score * (pi/2 - angle) / pi` (OC-SORT's `angle_diff_cost`).
fn add_momentum(
    cost: &mut crate::geometry::Matrix,
    tracks: &[usize],
    dets: &[Det],
    memory: &[Memory],
    frame: u32,
    p: &BestParams,
) {
    use std::f64::consts::PI;
    for (r, &ti) in tracks.iter().enumerate() {
        let m = &memory[ti];
        let Some([vx, vy]) = m.direction else {
            continue;
        };
        let [px, py] = m.previous_centre(frame, p.delta_t);
        for (c, det) in cost.row_mut(r).iter_mut().zip(dets) {
            if *c >= 1.0 {
                continue;
            }
            let [x, y, _, _] = det.xywh();
            let [dx, dy] = unit(x - px, y - py);
            let cos = (vx * dx + vy * dy).clamp(-1.0, 1.0);
            *c -= p.inertia * det.score * (PI / 2.0 - cos.acos()) / PI;
        }
    }
}

/// Track `idx` matched with `det`: ORU first when it missed frames, then the update (filter, feature,
/// bookkeeping), in the list its state says (tracked: activated, lost: re-found).
fn matched(
    tracks: &mut Tracks<BotState>,
    memory: &mut [Memory],
    kf: &XywhKalman,
    idx: usize,
    det: &Det,
    f: &mut Frame,
    p: &BestParams,
) {
    let gap = tracks.frame_id - tracks.arena[idx].frame_id;
    if p.oru && gap > 1 {
        re_update(
            kf,
            &mut tracks.arena[idx].kf.kf,
            &memory[idx],
            det.xywh(),
            gap,
        );
    }
    let was_tracked = tracks.arena[idx].state == State::Tracked;
    update_track_scaled(tracks, kf, idx, det, f, nsa_scale(p, det.score));
    remember(
        &mut memory[idx],
        &tracks.arena[idx].kf.kf,
        det,
        tracks.frame_id,
        p.delta_t,
        false,
    );
    if was_tracked {
        f.changes.activated.push(idx);
    } else {
        f.changes.refind.push(idx);
    }
}

/// NSA's factor on the measurement noise for a detection of this score (see the module documentation).
fn nsa_scale(p: &BestParams, score: f64) -> f64 {
    (1.0 - p.nsa * score).max(p.nsa_floor)
}

/// ORU: the filter back at `memory.after_update`, then predict / update along the linear bridge from the
/// last observation to `z` over `gap` frames, ending with a prediction to this frame (the update with `z`
/// itself is the caller's).
fn re_update(kf: &XywhKalman, st: &mut XywhState, memory: &Memory, z: [f64; 4], gap: u32) {
    *st = memory.after_update.clone();
    let from = memory.observation();
    let t = gap as f64;
    for k in 1..gap {
        kf.predict(st);
        let a = k as f64 / t;
        let v: [f64; 4] = std::array::from_fn(|j| from[j] + a * (z[j] - from[j]));
        kf.update(st, &v);
    }
    kf.predict(st);
}

impl Tracker for Best {
    fn update(&mut self, detections: &[Detection]) -> &[Track] {
        self.update_warped(detections, &Transform::identity())
    }

    fn update_with_motion(&mut self, detections: &[Detection], warp: &Transform) -> &[Track] {
        self.update_warped(detections, warp)
    }

    fn compensates_camera_motion(&self) -> bool {
        true
    }

    fn reset(&mut self) {
        *self = Best::new(self.params.clone());
    }
}

/// Refuses settings the tracker cannot run with (for the CLI, before reading any input).
pub fn check_params(p: &BestParams) -> Result<()> {
    if p.track_low_thresh > p.track_high_thresh {
        return Err(Error::config(format!(
            "best: track_low_thresh {} is above track_high_thresh {}: no detection would be low",
            p.track_low_thresh, p.track_high_thresh
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trackers::{BotSort, BotSortParams};

    fn det(x: f64, y: f64, score: f64) -> Detection {
        Detection::new(BBox::from_tlwh(x, y, 40.0, 100.0), score)
    }

    /// With ORU, OCR, NSA and the height modulation off, BoT-SORT's match_thresh and its reporting of
    /// unconfirmed tracks, `best` is BoT-SORT: the same tracks every frame on a scene of crossing, vanishing and low-score detections.
    #[test]
    fn botsort_settings_give_botsort() {
        let mut best = Best::new(BestParams {
            oru: false,
            ocr_thresh: 0.0,
            height_modulated: false,
            match_thresh: 0.8,
            nsa: 0.0,
            report_unconfirmed: true,
            ..Default::default()
        });
        let mut bot = BotSort::new(BotSortParams::default());
        let mut seed = 7u64;
        let mut rnd = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut total = 0;
        for f in 0..120 {
            let mut dets = Vec::new();
            for k in 0..6 {
                if rnd() < 0.15 {
                    continue; // missed this frame
                }
                let x = 50.0 + 60.0 * k as f64 + (3.0 - k as f64) * f as f64 + 2.0 * rnd();
                dets.push(det(x, 100.0 + 10.0 * k as f64, 0.3 + 0.7 * rnd()));
            }
            let a = best.update(&dets).to_vec();
            let b = bot.update(&dets).to_vec();
            assert_eq!(a, b, "frame {f}");
            total += a.len();
        }
        assert!(total > 300, "{total} tracks reported");
    }

    /// ORU: a track seen on frames 1-5 moving 5 px a frame, missed on 6 and 7, found again on 8 jumped
    /// 12 px ahead, ends exactly where a filter fed the observations of frames 1-5, the two interpolated
    /// ones, and frame 8's ends; without ORU it does not.
    #[test]
    fn oru_is_the_filter_run_over_the_bridge() {
        let x_at = |f: u32| 100.0 + 5.0 * f as f64;
        let run = |oru: bool| {
            // Plain Kalman updates (no NSA), so that the bridge below can be computed by hand.
            let mut t = Best::new(BestParams {
                oru,
                nsa: 0.0,
                ..Default::default()
            });
            for f in 1..=5 {
                t.update(&[det(x_at(f), 100.0, 0.9)]);
            }
            assert!(t.update(&[]).is_empty() && t.update(&[]).is_empty());
            let out = t.update(&[det(x_at(8) + 12.0, 100.0, 0.9)]).to_vec();
            assert_eq!((out.len(), out[0].id), (1, 1));
            out[0].bbox
        };
        let kf = XywhKalman::new();
        let z = |x: f64| [x + 20.0, 150.0, 40.0, 100.0];
        let mut st = kf.initiate(z(x_at(1)));
        for f in 2..=5 {
            kf.predict(&mut st);
            kf.update(&mut st, &z(x_at(f)));
        }
        let (from, to) = (x_at(5), x_at(8) + 12.0);
        for k in 1..=2 {
            kf.predict(&mut st);
            kf.update(&mut st, &z(from + k as f64 / 3.0 * (to - from)));
        }
        kf.predict(&mut st);
        kf.update(&mut st, &z(to));
        let [l, t, w, h] = st.tlwh();
        let want = BBox::from_tlwh(l, t, w, h);
        assert_eq!(run(true), want);
        assert!((run(false).x1 - want.x1).abs() > 0.1, "{:?}", run(false));
    }

    /// OCR: a track lost behind an occluder whose prediction has run on past the spot where it reappears
    /// is matched by its last observation.
    #[test]
    fn ocr_matches_by_the_last_observation() {
        let run = |ocr_thresh: f64| {
            // A track born this frame is reported, so that a new id shows.
            let mut t = Best::new(BestParams {
                ocr_thresh,
                report_unconfirmed: true,
                ..Default::default()
            });
            for f in 0..10 {
                t.update(&[det(100.0 + 8.0 * f as f64, 100.0, 0.9)]);
            }
            // Stopped behind the occluder: by frame 14 the prediction is 40 px on, past any overlap.
            for _ in 0..4 {
                t.update(&[]);
            }
            t.update(&[det(172.0 + 4.0, 100.0, 0.9)])[0].id
        };
        assert_eq!(run(0.7), 1);
        assert_eq!(run(0.0), 2);
    }

    /// NSA's scale by hand: 1 - 0.9 * score down to the floor of 0.25, which a score of 5/6 reaches.
    #[test]
    fn nsa_scale_is_floored() {
        let p = BestParams::default();
        for (score, want) in [
            (0.0, 1.0),
            (0.5, 0.55),
            (0.8, 0.28),
            (0.9, 0.25),
            (1.0, 0.25),
        ] {
            assert!((nsa_scale(&p, score) - want).abs() < 1e-12, "score {score}");
        }
        let strong = BestParams {
            nsa_floor: 0.0,
            nsa: 1.0,
            ..Default::default()
        };
        assert_eq!(nsa_scale(&strong, 1.0), 0.0);
        let off = BestParams {
            nsa: 0.0,
            ..Default::default()
        };
        assert_eq!(nsa_scale(&off, 0.99), 1.0);
    }

    #[test]
    fn params_and_checks() {
        let p = BestParams::default();
        assert_eq!(
            (p.match_thresh, p.height_modulated, p.oru),
            (0.75, true, true)
        );
        assert_eq!((p.ocr_thresh, p.inertia, p.iou_buffer), (0.0, 0.0, 0.0));
        assert_eq!(
            (p.nsa, p.nsa_floor, p.report_unconfirmed),
            (0.9, 0.25, false)
        );
        let mut q = p.clone();
        q.set("cmc", "file").unwrap();
        assert_eq!(q.cmc, CmcMethod::File);
        q.track_low_thresh = 0.7;
        assert!(check_params(&q).is_err());
        assert!(check_params(&p).is_ok());
    }
}
