//! The published look-back tracker (YOLBO IV.C-D): its per-frame motion and what it does with an answer.
//!
//! Track modes ([`Phase`]):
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
//! - **F**: no detection matched for more than keep-alive frames; the track ends (the engine's keep-alive).

use super::core::{Arrival, Ctx, speed_adaptive_roi};
use super::track::{LbTrack, Phase};
use crate::flow::{Point2, Pyramid, track_points};
use crate::geometry::BBox;

/// The per-frame motion: mean of the lock points in L, the centroid in T.
pub(crate) fn step(ctx: &mut Ctx<'_>, tracks: &mut [LbTrack], prev: &Pyramid, next: &Pyramid) {
    let s = &mut *ctx.s;
    let lk = &ctx.p.lk;
    for tr in tracks {
        let d = match tr.phase {
            Phase::Locking => {
                tr.live_points_into(&mut s.pts);
                track_points(prev, next, &s.pts, lk, &mut s.lk, &mut s.res);
                let (mut sx, mut sy, mut n) = (0.0, 0.0, 0usize);
                tr.follow(&s.res, |p, res| {
                    sx += (res.point.x - p.x) as f64;
                    sy += (res.point.y - p.y) as f64;
                    n += 1;
                });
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
                track_points(prev, next, &s.pts, lk, &mut s.lk, &mut s.res);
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

/// A matched answer `det` for frame `j` applied at frame `t`.
pub(crate) fn matched(ctx: &mut Ctx<'_>, tr: &mut LbTrack, det: BBox, at: Arrival<'_>) {
    let Arrival { j, t, hist } = at;
    // Motion pre-calculation: the centroid motion from j to t, one vector difference.
    let c_j = tr.cum_at(j, ctx.now);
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
    let speed = if ctx.p.speed_adaptive {
        tr.speed(ctx.frame_rate)
    } else {
        0.0
    };
    let roi = speed_adaptive_roi(
        &b,
        speed,
        ctx.frame_rate,
        t.saturating_sub(j),
        ctx.p.roi_growth,
    );
    tr.bbox = b;
    ctx.lock(tr, roi, t, hist, ctx.p.lock_points);
}

/// A new track for a detection first applied at frame `at.t`: the L phase, points in the grown stale box.
pub(crate) fn birth(ctx: &mut Ctx<'_>, tr: &mut LbTrack, det: BBox, at: Arrival<'_>) {
    let roi = det.scaled(ctx.p.roi_growth);
    ctx.lock(tr, roi, at.t, at.hist, ctx.p.lock_points);
}

/// Mean motion, from frame `j` to now, of the followed points that lay inside `fresh` in frame `j`
/// (the published point selection). `None` when no snapshot of `j` exists or no point qualifies.
fn select_motion(t: &LbTrack, fresh: &BBox, j: usize) -> Option<(f64, f64)> {
    let snap = t.snaps.find(j)?;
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
