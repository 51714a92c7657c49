//! BoT-SORT: Robust Associations Multi-Pedestrian Tracking (Aharon, Orfaig and Bobrovsky, 2022).
//!
//! Reproduces the original tracker (`NirAharon/BoT-SORT` `tracker/bot_sort.py`, with its
//! `kalman_filter.py`, `matching.py` and `gmc.py`) row for row. One update:
//!
//! 1. Detections scoring above `track_low_thresh` are kept; those above `track_high_thresh` are the high
//!    ones (with their appearance features), those strictly between the two thresholds the low ones.
//! 2. The confirmed tracked tracks and the lost ones form the pool; each is predicted by the x, y, w, h
//!    Kalman filter ([`XywhKalman`]; a lost track's width and height velocities are zeroed first). The
//!    camera motion of the frame ([`cmc`](super::cmc)) warps the pool and the unconfirmed tracks
//!    (`multi_gmc`: the affine's linear part on every (x, y), (w, h) and velocity pair of the state, its
//!    translation on the centre, `R P Rᵀ` on the covariance).
//! 3. First association, pool against high detections: the IoU distance (inclusive pixels) fused with the
//!    detection score (`1 - IoU * score`) unless `mot20`; with appearance, the cosine distance of the
//!    track's smoothed feature and the detection's, halved, set to 1 above `appearance_thresh` or where the
//!    IoU distance exceeds `proximity_thresh`; the cost is the smaller of the two. `lapjv` under
//!    `match_thresh`.
//! 4. Second association, the pool's still-unmatched tracked tracks against the low detections, IoU only,
//!    under 0.5; tracks unmatched again are lost.
//! 5. The unconfirmed tracks against the high detections left over, with the costs of step 3, under 0.7;
//!    unmatched unconfirmed tracks are removed.
//! 6. Left-over high detections scoring at least `new_track_thresh` start tracks (confirmed at once only on
//!    the first frame); lost tracks older than `max_time_lost = int(frame_rate / 30 * track_buffer)` frames
//!    are removed; the lists are merged and tracked/lost duplicates dropped as ByteTrack does
//!    ([`arena`](super::arena)).
//!
//! The output is **every** tracked track, confirmed or not (BoT-SORT returns all of `tracked_stracks`), with
//! `w * h > min_box_area` and not `w / h > aspect_ratio_thresh` (its MOT17 driver's filter), boxes from the
//! Kalman state, score of the last matched detection.
//!
//! **Appearance.** Features come from [`Detection::embedding`] (a `.npy` detection file or a
//! re-identification model). A high detection's feature is normalised as the original's chain does it
//! (the encoder's L2 normalisation, then `STrack.update_features` normalising it and, through the shared
//! array, normalising it once more); a track's feature is the exponential moving average (`alpha` 0.9) of
//! the features of its matches, renormalised after each update. Low detections get none (the second
//! association is IoU only). Appearance is used when `with_reid` is on and the pair has both features; a
//! detection without an embedding (or a track without a feature) compares by IoU alone, as with appearance
//! off. Without embeddings in the input, `with_reid` changes nothing, so the motion-only reference needs no
//! setting.
//!
//! ```
//! use kestrel::trackers::{BotSort, BotSortParams, Tracker};
//! use kestrel::{BBox, Detection};
//! let mut bot = BotSort::new(BotSortParams::default());
//! let tracks = bot.update(&[Detection::new(BBox::from_tlwh(100.0, 100.0, 40.0, 100.0), 0.95)]);
//! assert_eq!((tracks.len(), tracks[0].id), (1, 1));
//! // Born after the first frame: reported at once, but unconfirmed until matched again.
//! let tracks = bot.update(&[
//!     Detection::new(BBox::from_tlwh(101.0, 100.0, 40.0, 100.0), 0.95),
//!     Detection::new(BBox::from_tlwh(400.0, 100.0, 40.0, 100.0), 0.9),
//! ]);
//! assert_eq!(tracks.len(), 2);
//! assert_eq!(tracks[1].state, kestrel::TrackState::Tentative);
//! ```

use super::Tracker;
use super::appearance::{cosine_distance_with_norms, dot, ema_update_scaled, normalize};
use super::arena::{Changes, STrack, State, TrackBox, Tracks};
use super::association::Matcher;
use super::cmc::CmcMethod;
use super::params::{ParamDef, ParamValue, Params, known_names, tracker_params};
use crate::error::{Error, Result};
use crate::flow::{Transform, warp_botsort_state};
use crate::geometry::{BBox, PixelConvention};
use crate::motion::{XywhKalman, XywhState};
use crate::types::{Detection, Track, TrackState};

tracker_params! {
    /// BoT-SORT's parameters under the names of its `tools/track.py`, with the values it uses on the MOT17
    /// val half (its argparse defaults, equal to its `--default-parameters` for the MOT17 ablation), the
    /// motion-only configuration `cmc none` (its own default, `file`, reads precomputed GMC files:
    /// `kestrel track --gmc-dir`).
    pub struct BotSortParams for "botsort" {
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
        match_thresh: f64 = 0.8 in 0.0..=1.0,
        /// Frame rate of the video; the lost-track buffer is int(frame_rate / 30 * track_buffer) frames.
        frame_rate: f64 = 30.0 in 0.001..=1000000.0,
        /// MOT20 mode: no fusion of the IoU with the detection score (fuse_score is on otherwise).
        mot20: bool = false,
        /// Pairs whose IoU distance exceeds this get no appearance match.
        proximity_thresh: f64 = 0.5 in 0.0..=1.0,
        /// Halved cosine distances above this count as no appearance match (1).
        appearance_thresh: f64 = 0.25 in 0.0..=1.0,
        /// Compare appearance where detections carry embeddings (the original's with_reid); without
        /// embeddings in the input it changes nothing.
        with_reid: bool = true,
        /// Camera-motion compensation: none, file (BoT-SORT's GMC files, --gmc-dir) or flow (kestrel's
        /// sparse optical flow on the frames, BoT-SORT's sparseOptFlow).
        cmc: CmcMethod = "none",
        /// Output filter: tracks with w * h <= min_box_area are not reported.
        min_box_area: f64 = 10.0,
        /// Output filter: tracks with w / h > aspect_ratio_thresh are not reported (MOT17 pedestrians).
        aspect_ratio_thresh: f64 = 1.6,
    }
}

/// Cost limit of the second association (low-score detections, IoU only).
const SECOND_MATCH_THRESH: f64 = 0.5;
/// Cost limit of the association of unconfirmed tracks.
const UNCONFIRMED_MATCH_THRESH: f64 = 0.7;
/// Weight of a track's previous feature in its moving average (`STrack.alpha`).
const FEATURE_ALPHA: f64 = 0.9;

/// What BoT-SORT keeps per track besides the bookkeeping: the Kalman state and the smoothed feature.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub(crate) struct BotState {
    pub kf: XywhState,
    /// `smooth_feat` (unit length); empty when the track has none.
    pub feat: Vec<f64>,
    /// Position in the frame's detection slice of the detection that last updated the track.
    pub det_index: u32,
}

impl TrackBox for BotState {
    #[inline]
    fn tlbr(&self) -> BBox {
        let [x, y, w, h] = self.kf.tlwh();
        BBox::new(x, y, x + w, y + h)
    }
}

/// A detection as the original sees it (`tlwh` from `x2 - x1`, `tlbr` back from it), with the place of its
/// feature in the frame's feature buffer.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Det {
    pub tlwh: [f64; 4],
    pub score: f64,
    pub class: i32,
    /// Row of its feature in [`Frame::feats`], if it has one.
    pub feat: Option<usize>,
    /// Its position in the frame's detection slice (`Track::det_index`).
    pub index: u32,
}

impl Det {
    fn new(d: &Detection, index: usize) -> Self {
        let b = &d.bbox;
        Det {
            tlwh: [b.x1, b.y1, b.x2 - b.x1, b.y2 - b.y1],
            score: d.score,
            class: d.class,
            feat: None,
            index: index as u32,
        }
    }

    #[inline]
    pub fn tlbr(&self) -> BBox {
        let [x, y, w, h] = self.tlwh;
        BBox::new(x, y, x + w, y + h)
    }

    /// `tlwh_to_xywh`: the Kalman measurement.
    #[inline]
    pub fn xywh(&self) -> [f64; 4] {
        let [x, y, w, h] = self.tlwh;
        [x + w / 2.0, y + h / 2.0, w, h]
    }
}

/// One frame's detection bands, their features and the track lists of the association (the locals of the
/// original's `update`), kept between frames only for their buffers.
#[derive(Debug, Clone, Default)]
pub(crate) struct Frame {
    pub high: Vec<Det>,
    pub low: Vec<Det>,
    /// The high detections left unmatched by the first association.
    pub remaining: Vec<Det>,
    /// Normalised features of the high detections, `dim` values per row.
    pub feats: Vec<f64>,
    pub dim: usize,
    pub unconfirmed: Vec<usize>,
    /// `strack_pool`: confirmed tracked tracks, then the lost ones.
    pub pool: Vec<usize>,
    pub r_tracked: Vec<usize>,
    pub changes: Changes,
}

impl Frame {
    /// Splits `detections` into the high and low bands and normalises the high ones' features when
    /// `reid`.
    pub(crate) fn split(
        &mut self,
        detections: &[Detection],
        high_thr: f64,
        low_thr: f64,
        reid: bool,
    ) {
        self.high.clear();
        self.low.clear();
        self.feats.clear();
        for (i, d) in detections.iter().enumerate() {
            if d.score > high_thr {
                let mut det = Det::new(d, i);
                if reid && let Some(e) = d.embedding.as_deref() {
                    if self.feats.is_empty() && self.high.iter().all(|h| h.feat.is_none()) {
                        self.dim = e.len();
                    }
                    if e.len() == self.dim && self.dim > 0 {
                        let row = self.feats.len() / self.dim;
                        let start = self.feats.len();
                        self.feats.extend(e.iter().map(|&x| x as f64));
                        let f = &mut self.feats[start..];
                        // The encoder's normalisation, update_features', and smooth_feat's (the same array).
                        for _ in 0..3 {
                            normalize(f);
                        }
                        det.feat = Some(row);
                    }
                }
                self.high.push(det);
            } else if d.score > low_thr && d.score < high_thr {
                self.low.push(Det::new(d, i));
            }
        }
    }

    /// The normalised feature of a detection.
    #[inline]
    pub fn feat(&self, det: &Det) -> Option<&[f64]> {
        det.feat
            .map(|r| &self.feats[r * self.dim..(r + 1) * self.dim])
    }
}

/// The cost matrix of an association, its assignment, and the buffers they are computed from.
#[derive(Debug, Clone, Default)]
pub(crate) struct Costs {
    pub matcher: Matcher,
    boxes_a: Vec<BBox>,
    boxes_b: Vec<BBox>,
    track_nn: Vec<f64>,
    det_nn: Vec<f64>,
}

/// How an association weighs a pair.
#[derive(Debug, Clone, Copy)]
pub(crate) struct CostRule {
    /// Multiply the IoU similarity by the detection score.
    pub fuse_score: bool,
    /// Compare appearance.
    pub reid: bool,
    pub proximity_thresh: f64,
    pub appearance_thresh: f64,
    /// Both boxes of a pair widened by this fraction of their width and height on each side before the
    /// IoU (C-BIoU's buffered IoU); 0 for BoT-SORT.
    pub buffer: f64,
    /// Multiply the IoU by the overlap of the two boxes' vertical extents (Hybrid-SORT's height-modulated
    /// IoU); off for BoT-SORT.
    pub height_modulated: bool,
}

/// `b` widened by `r` of its width and height on each side.
#[inline]
fn buffered(b: BBox, r: f64) -> BBox {
    let (w, h) = (b.x2 - b.x1, b.y2 - b.y1);
    BBox::new(b.x1 - r * w, b.y1 - r * h, b.x2 + r * w, b.y2 + r * h)
}

/// The IoU of the vertical extents of `a` and `b` (inclusive pixels, as the box IoU).
#[inline]
fn height_iou(a: &BBox, b: &BBox) -> f64 {
    let inter = a.y2.min(b.y2) - a.y1.max(b.y1) + 1.0;
    let union = a.y2.max(b.y2) - a.y1.min(b.y1) + 1.0;
    if inter > 0.0 && union > 0.0 {
        inter / union
    } else {
        0.0
    }
}

impl Costs {
    /// Fills the cost matrix of `tracks` (arena indices) against `dets`: `1 - IoU` (inclusive pixels),
    /// fused with the scores when asked, and with appearance the smaller of that and the gated, halved
    /// cosine distance (see the module documentation).
    pub fn fill(
        &mut self,
        arena: &[STrack<BotState>],
        tracks: &[usize],
        dets: &[Det],
        frame: &Frame,
        rule: CostRule,
    ) {
        self.boxes_a.clear();
        self.boxes_a
            .extend(tracks.iter().map(|&i| arena[i].kf.tlbr()));
        self.boxes_b.clear();
        self.boxes_b.extend(dets.iter().map(Det::tlbr));
        if rule.buffer != 0.0 {
            for b in self.boxes_a.iter_mut().chain(self.boxes_b.iter_mut()) {
                *b = buffered(*b, rule.buffer);
            }
        }
        self.matcher.iou_cost(
            &self.boxes_a,
            &self.boxes_b,
            PixelConvention::Inclusive,
            None,
        );
        if rule.reid {
            self.track_nn.clear();
            self.track_nn.extend(
                tracks
                    .iter()
                    .map(|&i| dot(&arena[i].kf.feat, &arena[i].kf.feat)),
            );
            self.det_nn.clear();
            self.det_nn.extend(
                dets.iter()
                    .map(|d| frame.feat(d).map_or(0.0, |f| dot(f, f))),
            );
        }
        for (r, &ti) in tracks.iter().enumerate() {
            let tfeat = &arena[ti].kf.feat;
            let row = self.matcher.cost.row_mut(r);
            for (c, (cost, det)) in row.iter_mut().zip(dets).enumerate() {
                let mut iou_dist = *cost;
                if rule.height_modulated {
                    iou_dist =
                        1.0 - (1.0 - iou_dist) * height_iou(&self.boxes_a[r], &self.boxes_b[c]);
                }
                let fused = if rule.fuse_score {
                    1.0 - (1.0 - iou_dist) * det.score
                } else {
                    iou_dist
                };
                *cost = fused;
                if !rule.reid {
                    continue;
                }
                // A pair without both features compares as with appearance off.
                let Some(dfeat) = frame.feat(det).filter(|_| !tfeat.is_empty()) else {
                    continue;
                };
                let mut emb =
                    cosine_distance_with_norms(tfeat, self.track_nn[r], dfeat, self.det_nn[c])
                        / 2.0;
                if emb > rule.appearance_thresh || iou_dist > rule.proximity_thresh {
                    emb = 1.0;
                }
                *cost = fused.min(emb);
            }
        }
    }
}

/// The BoT-SORT tracker.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct BotSort {
    params: BotSortParams,
    kf: XywhKalman,
    max_time_lost: u32,
    tracks: Tracks<BotState>,
    #[serde(skip)]
    frame: Frame,
    #[serde(skip)]
    costs: Costs,
    #[serde(skip)]
    output: Vec<Track>,
}

impl BotSort {
    /// A tracker with these parameters.
    pub fn new(params: BotSortParams) -> Self {
        let mut t = BotSort {
            params,
            kf: XywhKalman::new(),
            max_time_lost: 0,
            tracks: Tracks::default(),
            frame: Frame::default(),
            costs: Costs::default(),
            output: Vec::new(),
        };
        t.configure();
        t
    }

    fn configure(&mut self) {
        let p = &self.params;
        // int(frame_rate / 30.0 * track_buffer)
        self.max_time_lost = (p.frame_rate / 30.0 * p.track_buffer as f64).max(0.0) as u32;
    }

    /// The parameters.
    pub fn params(&self) -> &BotSortParams {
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

    /// Advances one frame with its detections and the camera motion `warp` from the previous frame to this
    /// one (the identity for none), and returns the tracks to report.
    pub fn update_warped(&mut self, detections: &[Detection], warp: &Transform) -> &[Track] {
        let BotSort {
            params: p,
            kf,
            max_time_lost,
            tracks,
            frame: f,
            costs,
            output: _,
        } = self;
        tracks.frame_id += 1;
        f.changes.clear();
        f.split(
            detections,
            p.track_high_thresh,
            p.track_low_thresh,
            p.with_reid,
        );

        // Step 2: the pool, predicted and carried through the camera motion.
        predict_pool(tracks, kf, f, warp);

        // Step 3: first association, the pool with the high-score detections.
        let rule = CostRule {
            fuse_score: !p.mot20,
            reid: p.with_reid && !f.feats.is_empty(),
            proximity_thresh: p.proximity_thresh,
            appearance_thresh: p.appearance_thresh,
            buffer: 0.0,
            height_modulated: false,
        };
        costs.fill(&tracks.arena, &f.pool, &f.high, f, rule);
        let result = costs.matcher.assign(p.match_thresh);
        for &(it, id) in &result.matches {
            let idx = f.pool[it];
            let was_tracked = tracks.arena[idx].state == State::Tracked;
            update_track(tracks, kf, idx, &f.high[id], f);
            if was_tracked {
                f.changes.activated.push(idx);
            } else {
                f.changes.refind.push(idx);
            }
        }
        f.r_tracked.clear();
        for &it in &result.unmatched_rows {
            if tracks.arena[f.pool[it]].state == State::Tracked {
                f.r_tracked.push(f.pool[it]);
            }
        }
        f.remaining.clear();
        f.remaining
            .extend(result.unmatched_cols.iter().map(|&i| f.high[i]));

        // Step 4: second association, those tracks with the low-score detections (IoU only).
        let iou_only = CostRule {
            fuse_score: false,
            reid: false,
            ..rule
        };
        costs.fill(&tracks.arena, &f.r_tracked, &f.low, f, iou_only);
        let result = costs.matcher.assign(SECOND_MATCH_THRESH);
        for &(it, id) in &result.matches {
            let idx = f.r_tracked[it];
            // r_tracked holds tracked tracks only: every match is an update.
            update_track(tracks, kf, idx, &f.low[id], f);
            f.changes.activated.push(idx);
        }
        for &it in &result.unmatched_rows {
            let idx = f.r_tracked[it];
            if tracks.arena[idx].state != State::Lost {
                tracks.arena[idx].state = State::Lost;
                f.changes.lost_new.push(idx);
            }
        }

        // Step 5: unconfirmed tracks with the high-score detections left over from step 3.
        costs.fill(&tracks.arena, &f.unconfirmed, &f.remaining, f, rule);
        let result = costs.matcher.assign(UNCONFIRMED_MATCH_THRESH);
        for &(it, id) in &result.matches {
            let idx = f.unconfirmed[it];
            update_track(tracks, kf, idx, &f.remaining[id], f);
            f.changes.activated.push(idx);
        }
        for &it in &result.unmatched_rows {
            let idx = f.unconfirmed[it];
            tracks.arena[idx].state = State::Removed;
            f.changes.removed_new.push(idx);
        }

        // Step 6: new tracks from the remaining detections scoring at least new_track_thresh.
        for &id in &result.unmatched_cols {
            let det = f.remaining[id];
            if det.score >= p.new_track_thresh {
                start_track(tracks, kf, &det, f);
            }
        }

        tracks.remove_expired(*max_time_lost, &mut f.changes);
        tracks.update_lists(&f.changes);

        self.write_output();
        &self.output
    }

    fn write_output(&mut self) {
        let p = &self.params;
        let filter = OutputRule {
            min_box_area: p.min_box_area,
            aspect_ratio_thresh: p.aspect_ratio_thresh,
            unconfirmed: true,
        };
        write_tracks(&self.tracks, filter, &mut self.output);
    }
}

/// Step 2: the confirmed tracked tracks and the lost ones form the pool, unconfirmed tracks wait apart;
/// the pool is predicted (a lost track's width and height velocities zeroed first), then the pool and the
/// unconfirmed tracks are carried through the camera motion `warp`.
pub(crate) fn predict_pool(
    tracks: &mut Tracks<BotState>,
    kf: &XywhKalman,
    f: &mut Frame,
    warp: &Transform,
) {
    tracks.split_pool(&mut f.pool, &mut f.unconfirmed);
    for &i in &f.pool {
        let t = &mut tracks.arena[i];
        if t.state != State::Tracked {
            t.kf.kf.mean[6] = 0.0;
            t.kf.kf.mean[7] = 0.0;
        }
        kf.predict(&mut t.kf.kf);
    }
    if *warp != Transform::identity() {
        for &i in f.pool.iter().chain(&f.unconfirmed) {
            let st = &mut tracks.arena[i].kf.kf;
            warp_botsort_state(warp, &mut st.mean, &mut st.cov);
        }
    }
}

/// `STrack.activate` for a left-over detection: a new track from its box and feature, in the activated
/// list. Returns its arena index.
pub(crate) fn start_track(
    tracks: &mut Tracks<BotState>,
    kf: &XywhKalman,
    det: &Det,
    f: &mut Frame,
) -> usize {
    let feat = f.feat(det);
    let idx = tracks.start(det.score, det.class, |st| {
        st.kf = kf.initiate(det.xywh());
        st.det_index = det.index;
        st.feat.clear();
        if let Some(feat) = feat {
            st.feat.extend_from_slice(feat);
        }
    });
    f.changes.activated.push(idx);
    idx
}

/// Which tracked tracks are reported.
#[derive(Debug, Clone, Copy)]
pub(crate) struct OutputRule {
    /// Tracks with `w * h <= min_box_area` are not reported.
    pub min_box_area: f64,
    /// Tracks with `w / h > aspect_ratio_thresh` are not reported.
    pub aspect_ratio_thresh: f64,
    /// Report tracks not yet confirmed (BoT-SORT returns every tracked track).
    pub unconfirmed: bool,
}

/// The tracked tracks as [`Track`]s (boxes from the Kalman state, score of the last matched detection),
/// filtered by `rule` (the MOT17 driver's filter).
pub(crate) fn write_tracks(tracks: &Tracks<BotState>, rule: OutputRule, out: &mut Vec<Track>) {
    out.clear();
    for &i in &tracks.tracked {
        let t = &tracks.arena[i];
        if !t.is_activated && !rule.unconfirmed {
            continue;
        }
        let [x, y, w, h] = t.kf.kf.tlwh();
        // `w * h > min_box_area and not vertical`: a NaN area is not kept either.
        let big_enough = w * h > rule.min_box_area;
        if !big_enough || w / h > rule.aspect_ratio_thresh {
            continue;
        }
        out.push(Track {
            id: t.id,
            bbox: BBox::from_tlwh(x, y, w, h),
            score: t.score,
            class: t.class,
            state: if t.is_activated {
                TrackState::Tracked
            } else {
                TrackState::Tentative
            },
            age: tracks.frame_id - t.start_frame,
            hits: t.hits,
            time_since_update: 0,
            det_index: (t.frame_id == tracks.frame_id).then_some(t.kf.det_index),
        });
    }
}

/// `STrack.update` / `re_activate` with detection `det`: the Kalman update, the feature's moving average
/// (when the detection has a feature), the bookkeeping.
pub(crate) fn update_track(
    tracks: &mut Tracks<BotState>,
    kf: &XywhKalman,
    idx: usize,
    det: &Det,
    frame: &Frame,
) {
    update_track_scaled(tracks, kf, idx, det, frame, 1.0);
}

/// [`update_track`] with the Kalman update's measurement noise scaled by `noise_scale`.
pub(crate) fn update_track_scaled(
    tracks: &mut Tracks<BotState>,
    kf: &XywhKalman,
    idx: usize,
    det: &Det,
    frame: &Frame,
    noise_scale: f64,
) {
    let st = &mut tracks.arena[idx].kf;
    kf.update_scaled(&mut st.kf, &det.xywh(), noise_scale);
    st.det_index = det.index;
    if let Some(feat) = frame.feat(det) {
        update_feature(&mut st.feat, feat);
    }
    tracks.matched(idx, det.score, det.class);
}

/// `STrack.update_features`: the detection's feature normalised once more, then `smooth = alpha smooth +
/// (1 - alpha) feat`, renormalised; a track without a feature takes the detection's.
pub(crate) fn update_feature(smooth: &mut Vec<f64>, det_feat: &[f64]) {
    if smooth.len() != det_feat.len() {
        smooth.clear();
        smooth.extend_from_slice(det_feat);
        normalize(smooth);
        return;
    }
    let n = dot(det_feat, det_feat).sqrt();
    ema_update_scaled(
        smooth,
        det_feat,
        if n > 0.0 { n } else { 1.0 },
        FEATURE_ALPHA,
    );
}

impl Tracker for BotSort {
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
        self.tracks.reset();
        self.output.clear();
        self.configure();
    }
}

/// Refuses settings the tracker cannot run with (for the CLI, before reading any input).
pub fn check_params(p: &BotSortParams) -> Result<()> {
    if p.track_low_thresh > p.track_high_thresh {
        return Err(Error::config(format!(
            "botsort: track_low_thresh {} is above track_high_thresh {}: no detection would be low",
            p.track_low_thresh, p.track_high_thresh
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn det(x: f64, score: f64) -> Detection {
        Detection::new(BBox::from_tlwh(x, 100.0, 40.0, 100.0), score)
    }

    fn with_emb(mut d: Detection, e: &[f32]) -> Detection {
        d.embedding = Some(e.to_vec());
        d
    }

    #[test]
    fn params_are_the_mot17_settings() {
        let p = BotSortParams::default();
        assert_eq!(
            (p.track_high_thresh, p.track_low_thresh, p.new_track_thresh),
            (0.6, 0.1, 0.7)
        );
        assert_eq!((p.track_buffer, p.match_thresh, p.mot20), (30, 0.8, false));
        assert_eq!((p.proximity_thresh, p.appearance_thresh), (0.5, 0.25));
        assert_eq!(
            (p.cmc, p.min_box_area, p.aspect_ratio_thresh),
            (CmcMethod::None, 10.0, 1.6)
        );
        let cmc = BotSortParams::DEFS
            .iter()
            .find(|d| d.name == "cmc")
            .unwrap();
        assert_eq!((cmc.default, cmc.kind), ("none", "none|file|flow"));
        let mut q = p.clone();
        q.set("cmc", "flow").unwrap();
        assert_eq!(q.cmc, CmcMethod::Flow);
        assert!(q.set("cmc", "orb").is_err());
        assert!(!super::super::params::describe(&p).contains("(set:"));
        q.track_low_thresh = 0.7;
        assert!(check_params(&q).is_err());
        for (fps, want) in [(30.0, 30), (14.0, 14), (25.0, 25), (10.0, 10)] {
            let b = BotSort::new(BotSortParams {
                frame_rate: fps,
                ..p.clone()
            });
            assert_eq!(b.max_time_lost(), want);
        }
    }

    /// Scores exactly at track_high_thresh are in neither band (the original's `>` and `<`); a detection
    /// below new_track_thresh starts nothing.
    #[test]
    fn bands_and_new_tracks() {
        let mut b = BotSort::new(BotSortParams::default());
        assert!(b.update(&[det(0.0, 0.6), det(200.0, 0.65)]).is_empty());
        assert_eq!(b.live_tracks(), 0);
        let t = b.update(&[det(0.0, 0.7)]);
        assert_eq!(
            (t.len(), t[0].id, t[0].state),
            (1, 1, TrackState::Tentative)
        );
        // The unconfirmed track is removed when unmatched.
        assert!(b.update(&[]).is_empty());
        assert_eq!(b.live_tracks(), 0);
    }

    /// Two tracks 10 px apart and two detections between them whose features say the tracks crossed:
    /// by IoU the nearer detection wins (track 1 at x 100 takes the detection at 103), by appearance each
    /// track takes its own feature's detection (track 1 the one at 107), as the pairs' IoU distances (0.14,
    /// 0.29) lie inside proximity_thresh 0.5. The Kalman gain on x is 26.25 / 30.25 (variance 16 + 6.25 + 4
    /// after the prediction, measurement noise 4), so track 1's box moves 0.868 of the way to its match.
    #[test]
    fn appearance_decides_between_overlaps() {
        let ea = [1.0f32, 0.0, 0.0];
        let eb = [0.0f32, 1.0, 0.0];
        let run = |reid: bool| {
            let mut b = BotSort::new(BotSortParams {
                with_reid: reid,
                ..Default::default()
            });
            b.update(&[
                with_emb(det(100.0, 0.9), &ea),
                with_emb(det(110.0, 0.9), &eb),
            ]);
            let t = b.update(&[
                with_emb(det(103.0, 0.9), &eb),
                with_emb(det(107.0, 0.9), &ea),
            ]);
            t.iter().find(|t| t.id == 1).unwrap().bbox.x1
        };
        let gain = 26.25 / 30.25;
        assert!(
            (run(true) - (100.0 + gain * 7.0)).abs() < 1e-9,
            "{}",
            run(true)
        );
        assert!(
            (run(false) - (100.0 + gain * 3.0)).abs() < 1e-9,
            "{}",
            run(false)
        );
    }

    #[test]
    fn feature_average_by_hand() {
        let mut s = vec![1.0, 0.0];
        update_feature(&mut s, &[0.0, 1.0]);
        // 0.9 (1, 0) + 0.1 (0, 1), normalised.
        let n = (0.81f64 + 0.01).sqrt();
        assert!((s[0] - 0.9 / n).abs() < 1e-15 && (s[1] - 0.1 / n).abs() < 1e-15);
    }

    /// A known warp moves a track's predicted box: a pure translation shifts the centre and keeps the size.
    #[test]
    fn camera_motion_moves_the_state() {
        let mut b = BotSort::new(BotSortParams::default());
        b.update(&[det(100.0, 0.9)]);
        let t = b
            .update_warped(&[], &Transform::translation(7.0, -3.0))
            .to_vec();
        assert!(t.is_empty(), "unmatched: lost, not reported");
        // Matched the next frame at the shifted place: x1 = 107 + the update's pull, exactly 107 when the
        // detection sits there.
        let t = b.update(&[Detection::new(
            BBox::from_tlwh(107.0, 97.0, 40.0, 100.0),
            0.9,
        )]);
        assert_eq!(t.len(), 1);
        assert_eq!(t[0].id, 1);
        assert!((t[0].bbox.x1 - 107.0).abs() < 1e-9 && (t[0].bbox.y1 - 97.0).abs() < 1e-9);
    }
}
