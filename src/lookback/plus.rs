//! `lookback-plus`: kestrel's improved look-back tracker.
//!
//! It keeps look-back's latency (no re-tracking through cached frames: every answer is still marched by
//! motion summed while the detector worked) and changes what the motion is made of:
//!
//! - **Re-lock at every answer** ([`PlusParams::relock_every_answer`]): the published tracker selects
//!   points against a fresh box only once (L -> T) and then trusts a single centroid point. Here every
//!   track keeps a set of points, snapshotted at every frame handed to the detector; when that frame's
//!   answer arrives, the points that lay inside the fresh box in that frame carry it to the present. The
//!   set is then refilled with corners inside the new box.
//! - **Robust motion** ([`PlusParams::median`]): the component-wise median of the point displacements
//!   instead of the mean, so background points caught in the ROI and points that slipped do not drag the
//!   box.
//! - **Birth catch-up** ([`PlusParams::birth_catch_up`]): a new object's stale box is carried once from
//!   its detector frame to the present through the cached pyramids, with points picked inside the fresh
//!   box itself, instead of being shown stale through an L phase (the published tracker's largest loss on
//!   a shaking camera).
//! - **Size smoothing** ([`PlusParams::size_smoothing`]): the box size blends the track's previous size
//!   with the detector's, damping single blurred, oversized detections.
//! - **Position fusion** ([`PlusParams::position_fusion`], [`PlusParams::position_gate`]): the marched
//!   detection's centre is blended with the flow-followed one, with the weight a Kalman update would give
//!   a position whose flow error grows every frame since the track's last answer; detector box noise is
//!   damped right after an answer and hardly at all after a long skip. A difference larger than the gate
//!   means the flow went wrong, and the detection is taken as it is.
//! - **Exclusive points** ([`PlusParams::exclusive_points`]): points are picked, and selected against a
//!   fresh box, only where no other box of the same answer (or no other track) lies, so that a crossing
//!   object's points do not carry the box they overlap.
//! - **Error filter** ([`PlusParams::error_filter`]): each frame's displacement is the median over the
//!   points whose Lucas-Kanade residual is at most the frame's median residual (MedianFlow's filter, with
//!   the window's mean intensity difference standing in for NCC): points being covered by an occluder
//!   match badly and drop out of the estimate.
//! - **Keep-alive in answers** ([`PlusParams::keep_alive_answers`]): a track survives that many detector
//!   answers without a match, and never fewer than the keep-alive frames; at high skips a single missed
//!   answer no longer ends a track (keep-alive frames alone are one answer at skip 9).
//! - **Identities as ByteTrack keeps them** (issue 21): the answer for frame `j` is associated with the
//!   tracks' boxes at `j` in ByteTrack's two stages ([`PlusParams::high_score`]: low-score detections
//!   only continue tracks, through the trackers' `Matcher`), then by centre in the search region
//!   ([`PlusParams::centre_association`]); only a detection scoring at least [`PlusParams::birth_score`]
//!   starts a track, which is output once the next answer matches it ([`PlusParams::confirm`]); a track
//!   unmatched beyond keep-alive is kept, not output, for [`PlusParams::lost_answers`] more answers, to be
//!   found again under its id (ByteTrack's lost-track buffer). On vtest's staged detections these took
//!   lookback-plus from 37 ids to ByteTrack's level (`docs/lookback-identity.md`).
//! - A forward-backward check ([`PlusParams::fb_threshold`]) is available but off: it dropped correct
//!   points on blurred frames and lowered accuracy.
//!
//! Each of these can be switched off to measure it (`docs/lookback.md` lists what helped and what did not).

use super::core::{Arrival, Ctx, roi_corners};
use super::params::{LookbackParams, PlusParams};
use super::track::{LbTrack, Phase};
use crate::flow::{
    CmcParams, CmcWorkspace, CornerParams, GrayImage, LkParams, MotionModel, Point2, Pyramid,
    RansacParams, estimate_camera_motion, track_points,
};
use crate::geometry::BBox;
use std::collections::VecDeque;

/// The detector's pace, which keep-alive in answers counts in ([`PlusParams::keep_alive_answers`]).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Pace {
    /// Frame at which the latest answer was applied.
    last_answer: Option<usize>,
    /// Frames between the latest two answers.
    interval: usize,
}

impl Pace {
    /// An answer for frame `j` is applied at frame `t`.
    pub fn answer(&mut self, j: usize, t: usize) {
        if let Some(prev) = self.last_answer.filter(|&a| a < t) {
            self.interval = t - prev;
        } else if self.interval == 0 {
            // Until a second answer comes, the first one's age is the best guess of the detector's pace.
            self.interval = t.saturating_sub(j);
        }
        self.last_answer = Some(t);
    }

    /// Frames a track survives unmatched: keep-alive frames, or as many answers at this pace.
    pub fn keep(&self, p: &LookbackParams) -> usize {
        (p.keep_alive as usize).max(p.plus.keep_alive_answers as usize * self.interval)
    }

    /// Frames a lost track is kept beyond [`Pace::keep`], not output, to be found again
    /// ([`PlusParams::lost_answers`] answers at this pace, never fewer than keep-alive frames; 0 when off).
    pub fn lost(&self, p: &LookbackParams) -> usize {
        match p.plus.lost_answers {
            0 => 0,
            n => (p.keep_alive as usize).max(n as usize * self.interval),
        }
    }

    /// No answer has been applied yet.
    pub fn first(&self) -> bool {
        self.last_answer.is_none()
    }
}

/// The camera's translation summed frame by frame, for the velocity tests relative to the camera
/// ([`PlusParams::camera_relative`]): each frame's is the flow module's camera-motion estimate
/// ([`estimate_camera_motion`]) on corners outside every track's box, made at half resolution (the
/// frames' first pyramid level) and taken at the image centre.
#[derive(Debug, Default)]
pub(crate) struct Camera {
    ws: CmcWorkspace,
    /// The tracks' boxes at the estimate's resolution, kept out of it (they move on their own).
    exclude: Vec<BBox>,
    /// The previous and the current frame at the estimate's resolution, and the frame the previous is.
    prev: Pyramid,
    next: Pyramid,
    prev_frame: Option<usize>,
    gray: GrayImage,
    /// `(frame, summed translation up to it)`, newest last, at most `history` entries.
    log: VecDeque<(usize, (f64, f64))>,
    /// The summed translation before the log's oldest frame.
    floor: (f64, f64),
}

impl Camera {
    /// Forgets every frame (a new sequence), keeping the buffers.
    pub fn clear(&mut self) {
        self.log.clear();
        self.floor = (0.0, 0.0);
        self.prev_frame = None;
    }

    /// The camera's translation from `prev` to `next` (frame `k`), added to the log; boxes of `tracks`
    /// (at the previous frame) are kept out.
    fn step(
        &mut self,
        p: &LookbackParams,
        tracks: &[LbTrack],
        prev: &Pyramid,
        next: &Pyramid,
        k: usize,
    ) {
        // A translation is all the tests need: a hundred spread corners at half resolution, a small LK
        // window, a short RANSAC (BoT-SORT's GMC takes up to 1000 corners on a half-size frame and fits a
        // similarity). At full resolution with 300 corners and the trackers' 31 px window the estimate
        // cost more than the rest of lookback-plus together.
        let l = usize::from(prev.levels() > 1 && next.levels() > 1);
        let scale = (1 << l) as f64;
        let lk = LkParams {
            win_size: 15,
            max_level: 2,
            fb_threshold: None,
            ..p.lk.clone()
        };
        if self.prev_frame.is_none_or(|f| f + 1 != k) {
            prev.level(l).to_gray(&mut self.gray);
            self.prev.build(&self.gray, lk.max_level);
        }
        next.level(l).to_gray(&mut self.gray);
        self.next.build(&self.gray, lk.max_level);
        self.exclude.clear();
        self.exclude.extend(tracks.iter().map(|t| {
            let b = t.bbox;
            BBox::new(b.x1 / scale, b.y1 / scale, b.x2 / scale, b.y2 / scale)
        }));
        let params = CmcParams {
            corners: CornerParams {
                max_corners: 100,
                min_distance: 10.0,
                ..p.corners.clone()
            },
            lk,
            model: MotionModel::Translation,
            ransac: RansacParams {
                threshold: 0.5,
                max_iters: 100,
                ..RansacParams::default()
            },
            border_fraction: 0.02,
        };
        let est =
            estimate_camera_motion(&self.prev, &self.next, &self.exclude, &params, &mut self.ws);
        let d = est.map_or((0.0, 0.0), |m| {
            let img = self.prev.base();
            let (cx, cy) = (img.width as f64 / 2.0, img.height as f64 / 2.0);
            let (x, y) = m.apply(cx, cy);
            ((x - cx) * scale, (y - cy) * scale)
        });
        std::mem::swap(&mut self.prev, &mut self.next);
        self.prev_frame = Some(k);
        let history = p.history.max(2);
        // Room for the whole log at the first frame, so that no later frame allocates for it.
        self.log.reserve(history.saturating_sub(self.log.len()));
        let base = self.log.back().map_or(self.floor, |e| e.1);
        if self.log.len() >= history {
            self.floor = self.log.pop_front().expect("non-empty").1;
        }
        self.log.push_back((k, (base.0 + d.0, base.1 + d.1)));
    }

    /// The summed translation at frame `f` (that of the newest logged frame at or before it).
    fn at(&self, f: usize) -> (f64, f64) {
        self.log
            .iter()
            .rev()
            .find(|e| e.0 <= f)
            .map_or(self.floor, |e| e.1)
    }

    /// The camera's translation from frame `a` to frame `b`.
    fn between(&self, a: usize, b: usize) -> (f64, f64) {
        let (x, y) = (self.at(a), self.at(b));
        (y.0 - x.0, y.1 - x.1)
    }
}

/// Whether the tracks keep their fresh boxes' velocity (one of the tests that read it is on).
fn keeps_velocity(pp: &PlusParams) -> bool {
    pp.velocity_gate > 0.0 || pp.transfer_test > 0.0
}

/// The camera's summed translation at frame `f` where the velocity tests are relative to it, else 0.
fn camera_at(cam: &Camera, pp: &PlusParams, f: usize) -> (f64, f64) {
    if pp.camera_relative {
        cam.at(f)
    } else {
        (0.0, 0.0)
    }
}

fn lk_params(p: &LookbackParams) -> LkParams {
    LkParams {
        fb_threshold: p.plus.fb_threshold,
        ..p.lk.clone()
    }
}

/// Middle value of `v` (reorders it); mean of the two middle values for an even count.
fn median(v: &mut [f64]) -> f64 {
    v.sort_unstable_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

fn central(v: &mut [f64], use_median: bool) -> f64 {
    if use_median {
        median(v)
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// Per-frame motion: every track's followed points from `prev` to `next`, robust displacement.
pub(crate) fn step(
    ctx: &mut Ctx<'_>,
    cam: &mut Camera,
    tracks: &mut [LbTrack],
    prev: &Pyramid,
    next: &Pyramid,
) {
    let p = ctx.p;
    let (lk, pp) = (lk_params(p), &p.plus);
    if pp.camera_relative && keeps_velocity(pp) {
        if let Some(k) = ctx.now {
            cam.step(p, tracks, prev, next, k);
        }
    }
    let s = &mut *ctx.s;
    for tr in tracks.iter_mut() {
        tr.live_points_into(&mut s.pts);
        if s.pts.is_empty() {
            tr.moved((0.0, 0.0));
            continue;
        }
        track_points(prev, next, &s.pts, &lk, &mut s.lk, &mut s.res);
        s.dx.clear();
        s.dy.clear();
        let err_cut = if pp.error_filter {
            // The residuals go through `dx` once to find their median (it is refilled below).
            s.dx.extend(s.res.iter().filter(|r| r.found).map(|r| r.err as f64));
            let cut = if s.dx.len() >= 4 {
                median(&mut s.dx)
            } else {
                f64::INFINITY
            };
            s.dx.clear();
            cut
        } else {
            f64::INFINITY
        };
        let (dx, dy) = (&mut s.dx, &mut s.dy);
        tr.follow(&s.res, |p, res| {
            if res.err as f64 <= err_cut {
                dx.push((res.point.x - p.x) as f64);
                dy.push((res.point.y - p.y) as f64);
            }
        });
        let d = if s.dx.len() >= pp.min_points.min(tr.points.len()).max(1) {
            (central(&mut s.dx, pp.median), central(&mut s.dy, pp.median))
        } else {
            (0.0, 0.0)
        };
        tr.moved(d);
    }
    if pp.refill_fraction > 0.0 {
        for i in 0..tracks.len() {
            let alive = tracks[i].ok.iter().filter(|o| **o).count();
            if (alive as f64) < pp.refill_fraction * pp.points as f64
                && tracks[i].phase == Phase::Tracking
            {
                let mut tr = std::mem::replace(&mut tracks[i], LbTrack::placeholder());
                refill(ctx, &mut tr, tracks, next);
                tracks[i] = tr;
            }
        }
    }
}

/// Adds corners inside the track's box (shrunk by `seed_shrink`) in `pyr` until it has `points` points;
/// with exclusive points, none inside `others` (the other tracks; `tr` itself is out of the list while it
/// is updated, a placeholder with id 0 standing in for it).
fn refill(ctx: &mut Ctx<'_>, tr: &mut LbTrack, others: &[LbTrack], pyr: &Pyramid) {
    let p = ctx.p;
    let pp = &p.plus;
    let want = pp.points.saturating_sub(tr.points.len());
    if want == 0 {
        return;
    }
    let roi = tr.bbox.scaled(pp.seed_shrink);
    let params = CornerParams {
        max_corners: want,
        ..p.corners.clone()
    };
    roi_corners(pyr.base(), &params, &roi, ctx.s);
    if pp.exclusive_points {
        tr.points.extend(ctx.s.corners.iter().copied().filter(|p| {
            !others
                .iter()
                .any(|o| o.id != 0 && o.id != tr.id && o.bbox.contains(p.x as f64, p.y as f64))
        }));
    } else {
        tr.points.extend_from_slice(&ctx.s.corners);
    }
    tr.ok.resize(tr.points.len(), true);
}

/// A matched answer for frame `j` applied at frame `t` to track `ti`.
pub(crate) fn matched(
    ctx: &mut Ctx<'_>,
    cam: &Camera,
    tracks: &mut [LbTrack],
    ti: usize,
    det: BBox,
    at: Arrival<'_>,
) {
    let Arrival { j, t, hist } = at;
    let pp = ctx.p.plus.clone();
    let mut tr = std::mem::replace(&mut tracks[ti], LbTrack::placeholder());
    if keeps_velocity(&pp) {
        let (cx, cy) = det.center();
        let o = camera_at(cam, &pp, j);
        tr.fresh_centre(cx - o.0, cy - o.1, j, pp.velocity_span.max(1));
    }
    let c_j = tr.cum_at(j, ctx.now);
    let precalc = (tr.cum.0 - c_j.0, tr.cum.1 - c_j.1);
    let relock = pp.relock_every_answer || tr.phase != Phase::Tracking;
    let fresh = det;
    let prev_size = (tr.bbox.width(), tr.bbox.height());
    let a = pp.size_smoothing;
    let det = if a > 0.0 && tr.phase == Phase::Tracking {
        let [cx, cy, w, h] = det.cxcywh();
        BBox::from_cxcywh(
            cx,
            cy,
            a * prev_size.0 + (1.0 - a) * w,
            a * prev_size.1 + (1.0 - a) * h,
        )
    } else {
        det
    };
    if !relock {
        tr.bbox = det.translated(precalc.0, precalc.1);
        tracks[ti] = tr;
        return;
    }
    // Points that lay inside the fresh box in frame j, and where they are now.
    let s = &mut *ctx.s;
    s.dx.clear();
    s.dy.clear();
    // Indices (into the track's points) of the points that carry the fresh box (a reused buffer).
    let mut sel = std::mem::take(&mut s.sel);
    sel.clear();
    if let Some(snap) = tr.snaps.find(j) {
        // The other boxes of this answer (`det_boxes` holds them all while the answer is applied).
        let others = &s.det_boxes;
        let exclusive = |x: f64, y: f64| {
            !pp.exclusive_points || !others.iter().any(|o| *o != fresh && o.contains(x, y))
        };
        for (i, ((p0, p), ok)) in snap.points.iter().zip(&tr.points).zip(&tr.ok).enumerate() {
            let (x0, y0) = (p0.x as f64, p0.y as f64);
            if *ok && det.contains(x0, y0) && exclusive(x0, y0) {
                s.dx.push((p.x - p0.x) as f64);
                s.dy.push((p.y - p0.y) as f64);
                sel.push(i);
            }
        }
    }
    let mut transferred = false;
    let d = if s.dx.len() >= pp.min_points {
        let d = (central(&mut s.dx, pp.median), central(&mut s.dy, pp.median));
        if pp.transfer_test > 0.0 {
            if let Some(snap) = tr.snaps.find(j) {
                transferred = moved_with_other(
                    &tr,
                    tracks,
                    &snap.points,
                    &sel,
                    d,
                    j,
                    ctx.now,
                    pp.transfer_test,
                );
            }
        }
        d
    } else {
        // Too few points carried the fresh box: catch it up through the cache, else the motion log.
        if pp.birth_catch_up {
            if let Some(b) = catch_up(ctx, &mut tr, det, at) {
                tr.bbox = b;
                tracks[ti] = tr;
                ctx.s.sel = sel;
                return;
            }
        }
        sel.clear();
        precalc
    };
    let d = gate_motion_of(
        &tr,
        tracks,
        ti,
        fresh,
        d,
        t.saturating_sub(j),
        &pp,
        (transferred, cam_between(cam, &pp, j, t)),
    );
    let marched = det.translated(d.0, d.1);
    tr.bbox = if tr.phase == Phase::Tracking {
        fuse_position(&tr.bbox, &marched, t.saturating_sub(tr.last_match), &pp)
    } else {
        marched
    };
    tr.phase = Phase::Tracking;
    // The new point set: the selected points still inside the new box, topped up with fresh corners.
    sel.retain(|&i| {
        let p = tr.points[i];
        tr.bbox.contains(p.x as f64, p.y as f64)
    });
    let s = &mut *ctx.s;
    s.pts.clear();
    s.pts.extend(sel.iter().map(|&i| tr.points[i]));
    std::mem::swap(&mut tr.points, &mut s.pts);
    tr.ok.clear();
    tr.ok.resize(tr.points.len(), true);
    if let Some(pyr) = hist.get(t) {
        refill(ctx, &mut tr, tracks, pyr);
    }
    carry_snapshots(&mut tr, j, t, &sel, &mut ctx.s.old);
    tracks[ti] = tr;
    ctx.s.sel = sel;
}

/// The camera's translation from frame `a` to `b` where the velocity tests are relative to it, else 0.
fn cam_between(cam: &Camera, pp: &PlusParams, a: usize, b: usize) -> (f64, f64) {
    if pp.camera_relative {
        cam.between(a, b)
    } else {
        (0.0, 0.0)
    }
}

/// Whether most of the points `sel` of `tr` that carry a fresh box (positions at frame `j` in `snap`,
/// median motion since `d`) lay inside another track's box at `j` and moved with it: `d` within `tol`
/// times `tr`'s shorter side of that track's own summed motion since `j` ([`PlusParams::transfer_test`]).
/// `tr` is out of `tracks` (a placeholder, id 0, stands in for it).
#[allow(clippy::too_many_arguments)]
fn moved_with_other(
    tr: &LbTrack,
    tracks: &[LbTrack],
    snap: &[Point2],
    sel: &[usize],
    d: (f64, f64),
    j: usize,
    now: Option<usize>,
    tol: f64,
) -> bool {
    let side = tr.bbox.width().min(tr.bbox.height()).max(1.0);
    tracks
        .iter()
        .filter(|o| o.id != 0 && o.id != tr.id)
        .any(|o| {
            let ob = o.box_at(j, now);
            let inside = sel
                .iter()
                .filter(|&&i| {
                    snap.get(i)
                        .is_some_and(|p| ob.contains(p.x as f64, p.y as f64))
                })
                .count();
            if 2 * inside <= sel.len() {
                return false;
            }
            let c_j = o.cum_at(j, now);
            let od = (o.cum.0 - c_j.0, o.cum.1 - c_j.1);
            (d.0 - od.0).hypot(d.1 - od.1) <= tol * side
        })
}

/// The flow motion `d` of track `tr` (box `b`) over `n` frames, or its fresh boxes' velocity times `n`
/// ([`LbTrack::gated`]) where the points followed another object. `test` is whether the transfer test
/// found them on another track ([`moved_with_other`]) and the camera's translation over the `n` frames
/// (0 unless the tests are relative to the camera, [`PlusParams::camera_relative`]), which is taken off
/// the flow before it is compared with the velocities (themselves relative to the camera then) and put
/// back on the velocity's motion. With the transfer test on, it decides (and, with the velocity gate on as
/// well, only where the flow also left the track's velocity by more than the gate); else with the gate on,
/// the flow must have left the velocity by more than the gate and come nearer to the fresh boxes'
/// velocity of a track whose box overlaps `b`, itself distinct: the flow followed that object's texture.
/// `i` is `tr`'s index in `tracks` (a placeholder, id 0, may stand there).
#[allow(clippy::too_many_arguments)]
fn gate_motion_of(
    tr: &LbTrack,
    tracks: &[LbTrack],
    i: usize,
    b: BBox,
    d: (f64, f64),
    n: usize,
    pp: &PlusParams,
    test: (bool, (f64, f64)),
) -> (f64, f64) {
    let (transferred, c) = test;
    let gate = pp.velocity_gate;
    let Some(v) = tr.det_v.filter(|_| keeps_velocity(pp)) else {
        return d;
    };
    let rel = (d.0 - c.0, d.1 - c.1);
    let nf = n.max(1) as f64;
    let by_velocity = (v.0 * nf + c.0, v.1 * nf + c.1);
    let leaves = gate > 0.0 && tr.gated(rel, n, gate) != rel;
    if pp.transfer_test > 0.0 {
        return if transferred && (gate == 0.0 || leaves) {
            by_velocity
        } else {
            d
        };
    }
    if !leaves {
        return d;
    }
    let own = (rel.0 - v.0 * nf).hypot(rel.1 - v.1 * nf);
    let side = tr.bbox.width().min(tr.bbox.height()).max(1.0);
    let follows_other = tracks.iter().enumerate().any(|(k, o)| {
        k != i
            && o.id != 0
            && o.bbox
                .intersection(&b, crate::geometry::PixelConvention::Continuous)
                > 0.0
            && o.det_v.is_some_and(|ov| {
                (rel.0 - ov.0 * nf).hypot(rel.1 - ov.1 * nf) < own
                    && (v.0 - ov.0).hypot(v.1 - ov.1) > gate * side
            })
    });
    if follows_other { by_velocity } else { d }
}

/// Position fusion: the marched detection `marched` and the flow-followed box `followed`, carried `n`
/// frames since the track's last answer, weighed as a Kalman update would weigh them if the flow's error
/// grew by the same variance every frame and the last fix were exact: the followed position keeps the
/// weight `b / (b + n (1 - b))` (`b` = [`PlusParams::position_fusion`], its weight after one frame). An
/// innovation beyond [`PlusParams::position_gate`] times the box's shorter side means the flow went wrong
/// (an occluder's texture, a lost object), and the detection is taken as it is. Sizes are the marched box's.
fn fuse_position(followed: &BBox, marched: &BBox, n: usize, pp: &PlusParams) -> BBox {
    let b = pp.position_fusion;
    if b <= 0.0 {
        return *marched;
    }
    let (fx, fy) = followed.center();
    let (mx, my) = marched.center();
    let side = marched.width().min(marched.height()).max(1.0);
    if (fx - mx).hypot(fy - my) > pp.position_gate * side {
        return *marched;
    }
    let n = n.max(1) as f64;
    let w = b / (b + n * (1.0 - b));
    marched.translated(w * (fx - mx), w * (fy - my))
}

/// A position not known in a snapshot (NaN: inside no box, so never selected).
const UNKNOWN: Point2 = Point2 {
    x: f32::NAN,
    y: f32::NAN,
};

/// Re-indexes a re-locked track's snapshots to its new point set, where new point `i` is old point
/// `kept[i]` and the rest were just picked at frame `t`. Snapshots up to `j` are done with; those of
/// later frames were handed to the detector while this answer was on its way (real time, a detector slower
/// than the frames it is offered), and keep the kept points' positions there, so that their answers can
/// still select against a fresh box instead of falling back to a catch-up. `old` is a scratch buffer.
fn carry_snapshots(tr: &mut LbTrack, j: usize, t: usize, kept: &[usize], old: &mut Vec<Point2>) {
    tr.snaps.retain(|s| s.frame > j);
    for s in tr.snaps.iter_mut() {
        if s.frame == t {
            s.points.clone_from(&tr.points);
            continue;
        }
        std::mem::swap(&mut s.points, old);
        s.points.clear();
        s.points
            .extend(kept.iter().map(|&i| old.get(i).copied().unwrap_or(UNKNOWN)));
        s.points.resize(tr.points.len(), UNKNOWN);
    }
}

/// Carries `det` (a box of frame `j`) to frame `t` through the cached pyramids with points picked inside
/// it in frame `j`; on success the track holds those points (positions at `t`) and is in T. `None` when
/// the cache no longer holds the frames or too few points survive. Points are not made exclusive here:
/// dropping the points under the answer's other boxes lost the front object of a crossing pair and
/// lowered the demo's IoU TP at skip 4 from 86.5 % to 82.5 %.
pub(crate) fn catch_up(
    ctx: &mut Ctx<'_>,
    tr: &mut LbTrack,
    det: BBox,
    at: Arrival<'_>,
) -> Option<BBox> {
    let Arrival { j, t, hist } = at;
    let p = ctx.p;
    let pp = &p.plus;
    if (j..=t).any(|f| hist.get(f).is_none()) {
        return None;
    }
    let params = CornerParams {
        max_corners: pp.points,
        ..p.corners.clone()
    };
    let s = &mut *ctx.s;
    roi_corners(hist.get(j)?.base(), &params, &det.scaled(pp.seed_shrink), s);
    if s.corners.len() < pp.min_points {
        return None;
    }
    let lk = lk_params(p);
    let mut pts = std::mem::take(&mut s.corners);
    let n = pts.len();
    // Each live point's index among the corners picked in frame j.
    s.idx.clear();
    s.idx.extend(0..n);
    // Frames between j and t already handed to the detector: where the points pass through them becomes
    // a snapshot, for those frames' answers to select against (one row of `at` per frame).
    s.pending.clear();
    s.pending
        .extend(ctx.offers.iter().copied().filter(|&f| f > j && f < t));
    s.at.clear();
    s.at.resize(s.pending.len() * n, UNKNOWN);
    let mut b = det;
    for f in j..t {
        let (Some(prev), Some(next)) = (hist.get(f), hist.get(f + 1)) else {
            s.corners = pts;
            return None;
        };
        track_points(prev, next, &pts, &lk, &mut s.lk, &mut s.res);
        s.dx.clear();
        s.dy.clear();
        let mut kept = 0;
        for i in 0..pts.len() {
            let r = s.res[i];
            if r.found {
                s.dx.push((r.point.x - pts[i].x) as f64);
                s.dy.push((r.point.y - pts[i].y) as f64);
                pts[kept] = r.point;
                s.idx[kept] = s.idx[i];
                kept += 1;
            }
        }
        pts.truncate(kept);
        s.idx.truncate(kept);
        if pts.len() < pp.min_points {
            s.corners = pts;
            return None;
        }
        let d = (central(&mut s.dx, pp.median), central(&mut s.dy, pp.median));
        b = b.translated(d.0, d.1);
        if let Some(pi) = s.pending.iter().position(|&p| p == f + 1) {
            for (p, &i) in pts.iter().zip(&s.idx) {
                s.at[pi * n + i] = *p;
            }
        }
    }
    tr.points.clear();
    tr.snaps.clear();
    s.kept.clear();
    for (p, &i) in pts.iter().zip(&s.idx) {
        if b.contains(p.x as f64, p.y as f64) {
            tr.points.push(*p);
            s.kept.push(i);
        }
    }
    for (pi, &frame) in s.pending.iter().enumerate() {
        let row = &s.at[pi * n..(pi + 1) * n];
        tr.snaps.push(frame, s.kept.iter().map(|&i| row[i]));
    }
    tr.ok.clear();
    tr.ok.resize(tr.points.len(), true);
    tr.phase = Phase::Tracking;
    s.corners = pts;
    Some(b)
}

/// A new track for a detection of frame `at.j` first applied at frame `at.t`: caught up through the cache
/// when enabled and possible, else the published L phase (points in the grown stale box).
pub(crate) fn birth(ctx: &mut Ctx<'_>, cam: &Camera, tr: &mut LbTrack, det: BBox, at: Arrival<'_>) {
    if keeps_velocity(&ctx.p.plus) {
        let (cx, cy) = det.center();
        let o = camera_at(cam, &ctx.p.plus, at.j);
        tr.fresh_centre(cx - o.0, cy - o.1, at.j, ctx.p.plus.velocity_span.max(1));
    }
    if ctx.p.plus.birth_catch_up {
        if let Some(b) = catch_up(ctx, tr, det, at) {
            tr.bbox = b;
            return;
        }
    }
    let roi = det.scaled(ctx.p.roi_growth);
    let n = ctx.p.plus.points;
    ctx.lock(tr, roi, at.t, at.hist, n);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::flow::GrayImage;
    use crate::lookback::core::Core;
    use crate::lookback::frames::PyramidHistory;
    use crate::lookback::mode::Mode;

    fn p(x: f32, y: f32) -> Point2 {
        Point2 { x, y }
    }

    #[test]
    fn position_fusion_weighs_the_followed_box_by_the_frames_since_the_answer() {
        let pp = PlusParams::default(); // weight 0.5 one frame on, gate 0.3
        // A 100 x 50 box: the gate is 15 px. The followed box is 10 px right of the marched one.
        let marched = BBox::from_tlwh(0.0, 0.0, 100.0, 50.0);
        let followed = marched.translated(10.0, 0.0);
        // n = 1: 0.5 / (0.5 + 0.5) = 1/2 of the way; n = 3: 0.5 / (0.5 + 1.5) = 1/4; n = 0 counts as 1.
        assert_eq!(
            fuse_position(&followed, &marched, 1, &pp),
            marched.translated(5.0, 0.0)
        );
        assert_eq!(
            fuse_position(&followed, &marched, 3, &pp),
            marched.translated(2.5, 0.0)
        );
        assert_eq!(
            fuse_position(&followed, &marched, 0, &pp),
            marched.translated(5.0, 0.0)
        );
        // Beyond the gate (16 px > 15 px) the detection is taken as it is; so it is with fusion off.
        let far = marched.translated(0.0, 16.0);
        assert_eq!(fuse_position(&far, &marched, 1, &pp), marched);
        let off = PlusParams {
            position_fusion: 0.0,
            ..PlusParams::default()
        };
        assert_eq!(fuse_position(&followed, &marched, 1, &off), marched);
        // The size is always the marched box's.
        let small = BBox::from_cxcywh(54.0, 25.0, 60.0, 30.0);
        let fused = fuse_position(&small, &marched, 1, &pp);
        assert_eq!((fused.width(), fused.height()), (100.0, 50.0));
        assert_eq!(fused.center(), (52.0, 25.0));
    }

    #[test]
    fn carried_snapshots_follow_the_kept_points() {
        let mut tr = LbTrack::placeholder();
        // Four old points, snapshotted at frame 3 (this answer's frame), 6 (handed to the detector
        // before old point 3 was added) and 8 (the current frame).
        for (frame, pts) in [
            (3, vec![p(0.0, 0.0); 4]),
            (6, vec![p(1.0, 1.0), p(2.0, 2.0), p(3.0, 3.0)]),
            (8, vec![p(9.0, 9.0); 4]),
        ] {
            tr.snaps.push(frame, pts);
        }
        // The new set: old points 2 and 3, then a corner just picked.
        tr.points = vec![p(20.0, 20.0), p(30.0, 30.0), p(40.0, 40.0)];
        carry_snapshots(&mut tr, 3, 8, &[2, 3], &mut Vec::new());
        let frames: Vec<usize> = tr.snaps.iter().map(|s| s.frame).collect();
        assert_eq!(frames, [6, 8]);
        let at6 = &tr.snaps.find(6).unwrap().points;
        assert_eq!(at6.len(), 3);
        assert_eq!(at6[0], p(3.0, 3.0));
        assert!(at6[1].x.is_nan() && at6[2].x.is_nan(), "unknown at frame 6");
        assert_eq!(tr.snaps.find(8).unwrap().points, tr.points);
    }

    /// A 40 x 30 block of hashed 4x4 texture at (20 + 3k, 30 + k) on a flat 160 x 120 frame.
    fn frame(k: usize) -> Pyramid {
        let (w, h) = (160, 120);
        let mut img = GrayImage::filled(w, h, 20);
        let (x0, y0) = (20 + 3 * k, 30 + k);
        for v in 0..30 {
            for u in 0..40 {
                let mut c = (u as u32 / 4).wrapping_mul(73_856_093)
                    ^ (v as u32 / 4).wrapping_mul(19_349_663);
                c ^= c >> 13;
                c = c.wrapping_mul(0x5bd1_e995);
                c ^= c >> 15;
                img.data[(y0 + v) * w + x0 + u] = 40 + (c % 180) as u8;
            }
        }
        let mut pyr = Pyramid::new();
        pyr.build(&img, 3);
        pyr
    }

    struct Frames(Vec<Pyramid>);

    impl PyramidHistory for Frames {
        fn get(&self, k: usize) -> Option<&Pyramid> {
            self.0.get(k)
        }
    }

    #[test]
    fn catch_up_keeps_the_points_where_they_passed_a_waiting_offer() {
        // The detector took frame 0; frame 4 was handed to it while that answer was on its way, and the
        // answer is applied at frame 6. The caught-up points must be snapshotted where they were in
        // frame 4, two frames of motion (3, 1) before where they are now.
        let hist = Frames((0..7).map(frame).collect());
        let mut core = Core::new(Mode::LookbackPlus, LookbackParams::default(), 30.0);
        core.offer(0);
        core.offer(4);
        let mut tr = LbTrack::placeholder();
        let det = BBox::from_tlwh(20.0, 30.0, 40.0, 30.0);
        let (mut ctx, _) = core.split();
        let at = Arrival {
            j: 0,
            t: 6,
            hist: &hist,
        };
        let b = catch_up(&mut ctx, &mut tr, det, at).expect("caught up");
        assert!(
            (b.x1 - 38.0).abs() < 0.05 && (b.y1 - 36.0).abs() < 0.05,
            "{b:?}"
        );
        assert_eq!(tr.snaps.len(), 1);
        let snap = tr.snaps.find(4).expect("a snapshot of frame 4");
        assert_eq!(snap.frame, 4);
        assert!(tr.points.len() >= 3);
        assert_eq!(snap.points.len(), tr.points.len());
        for (p4, p6) in snap.points.iter().zip(&tr.points) {
            assert!(
                (p6.x - p4.x - 6.0).abs() < 0.05 && (p6.y - p4.y - 2.0).abs() < 0.05,
                "{p4:?} -> {p6:?}"
            );
        }
    }
}
