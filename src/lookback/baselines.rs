//! The baselines of YOLBO section VI, on the same engine: the motion steps of `roi-every-frame`
//! (Glimpse-like), `full-frame-flow` and `interp-delayed`, and the state the last two keep; `motion-off`
//! and `every-frame` need no motion code at all (the engine shows the detector's boxes as they come).

use super::core::{Arrival, Ctx, Scratch, roi_corners};
use super::track::LbTrack;
use crate::flow::{CornerParams, LkParams, Point2, Pyramid, good_features_to_track, track_points};
use crate::geometry::BBox;
use crate::types::Detection;
use std::collections::VecDeque;

/// Point pairs of one frame step of `full-frame-flow` (`prev[i]` in frame `frame - 1` moved to `next[i]`).
#[derive(Debug, Clone, Default)]
pub(crate) struct FlowField {
    pub frame: usize,
    pub prev: Vec<Point2>,
    pub next: Vec<Point2>,
}

/// `full-frame-flow`'s state: the point pairs of recent frames, oldest first (for marching stale answers).
#[derive(Debug, Clone, Default)]
pub(crate) struct FlowFields(VecDeque<FlowField>);

/// `interp-delayed`'s state: the output waits for the detector.
#[derive(Debug, Clone, Default)]
pub(crate) struct Frontier {
    /// Frames handed to the detector whose answer has not been applied.
    pub sent: VecDeque<usize>,
    /// Answers waiting for the frontier to reach their frame.
    pub arrived: VecDeque<(usize, Vec<Detection>)>,
    /// The newest frame read.
    pub newest: Option<usize>,
}

impl Frontier {
    /// The answer for frame `j` came: it waits until the frontier reaches `j`. Offers before `j` that the
    /// detector never took (replaced by a newer one) will get no answer.
    pub fn answer(&mut self, j: usize, dets: &[Detection]) {
        while self.sent.front().is_some_and(|&f| f < j) {
            self.sent.pop_front();
        }
        if self.sent.front() == Some(&j) {
            self.sent.pop_front();
        }
        self.arrived.push_back((j, dets.to_vec()));
    }

    /// Whether frame `f` can be output: no frame at or before it is still waiting for its answer.
    pub fn ready(&self, f: usize) -> bool {
        self.sent.front().is_none_or(|&s| s > f)
    }
}

/// Mean motion of ROI corners (the box plus a margin) from `prev` to `next`; `None` when none was found
/// or followed.
fn roi_motion(
    s: &mut Scratch,
    corners: &CornerParams,
    lk: &LkParams,
    prev: &Pyramid,
    next: &Pyramid,
    b: &BBox,
    margin: f64,
) -> Option<(f64, f64)> {
    let roi = BBox::new(b.x1 - margin, b.y1 - margin, b.x2 + margin, b.y2 + margin);
    roi_corners(prev.base(), corners, &roi, s);
    if s.corners.is_empty() {
        return None;
    }
    track_points(prev, next, &s.corners, lk, &mut s.lk, &mut s.res);
    let (mut sx, mut sy, mut n) = (0.0, 0.0, 0usize);
    for (p, r) in s.corners.iter().zip(&s.res) {
        if r.found {
            sx += (r.point.x - p.x) as f64;
            sy += (r.point.y - p.y) as f64;
            n += 1;
        }
    }
    (n > 0).then(|| (sx / n as f64, sy / n as f64))
}

fn roi_params(ctx: &Ctx<'_>) -> CornerParams {
    CornerParams {
        max_corners: ctx.p.roi_points,
        ..ctx.p.corners.clone()
    }
}

/// `roi-every-frame` and `interp-delayed`: every track moves with the mean motion of many corners of its
/// ROI, detected afresh every frame.
pub(crate) fn roi_step(ctx: &mut Ctx<'_>, tracks: &mut [LbTrack], prev: &Pyramid, next: &Pyramid) {
    let corners = roi_params(ctx);
    let p = ctx.p;
    for tr in tracks {
        let d = roi_motion(
            ctx.s,
            &corners,
            &p.lk,
            prev,
            next,
            &tr.bbox,
            p.roi_margin_px,
        )
        .unwrap_or((0.0, 0.0));
        tr.moved(d);
    }
}

/// Glimpse's march: the stale box of frame `j` re-tracked frame by frame through the cached pyramids up
/// to frame `t` (stops early where the cache no longer holds a frame).
pub(crate) fn march_through_cache(ctx: &mut Ctx<'_>, b: BBox, at: Arrival<'_>) -> BBox {
    let Arrival { j, t, hist } = at;
    let corners = roi_params(ctx);
    let p = ctx.p;
    let mut b = b;
    for f in j..t {
        let (Some(prev), Some(next)) = (hist.get(f), hist.get(f + 1)) else {
            break;
        };
        if let Some(d) = roi_motion(ctx.s, &corners, &p.lk, prev, next, &b, p.roi_margin_px) {
            b = b.translated(d.0, d.1);
        }
    }
    b
}

/// `full-frame-flow`: corners over the whole previous frame followed to this one; each box moves with the
/// mean motion of the points that started inside it. The pairs are kept for marching stale answers.
pub(crate) fn full_frame_step(
    ctx: &mut Ctx<'_>,
    tracks: &mut [LbTrack],
    fields: &mut FlowFields,
    prev: &Pyramid,
    next: &Pyramid,
    k: usize,
) {
    let p = ctx.p;
    let corners = CornerParams {
        max_corners: p.full_frame_points,
        min_distance: p.corners.min_distance.max(8.0),
        ..p.corners.clone()
    };
    let s = &mut *ctx.s;
    good_features_to_track(prev.base(), &corners, None, &mut s.cw, &mut s.corners);
    track_points(prev, next, &s.corners, &p.lk, &mut s.lk, &mut s.res);
    let mut field = if fields.0.len() >= p.history.max(2) {
        fields.0.pop_front().expect("non-empty")
    } else {
        FlowField::default()
    };
    field.frame = k;
    field.prev.clear();
    field.next.clear();
    for (c, r) in s.corners.iter().zip(&s.res) {
        if r.found {
            field.prev.push(*c);
            field.next.push(r.point);
        }
    }
    for tr in tracks {
        let d = field_motion(&field, &tr.bbox).unwrap_or((0.0, 0.0));
        tr.moved(d);
    }
    fields.0.push_back(field);
}

fn field_motion(f: &FlowField, b: &BBox) -> Option<(f64, f64)> {
    let (mut sx, mut sy, mut n) = (0.0, 0.0, 0usize);
    for (p, q) in f.prev.iter().zip(&f.next) {
        if b.contains(p.x as f64, p.y as f64) {
            sx += (q.x - p.x) as f64;
            sy += (q.y - p.y) as f64;
            n += 1;
        }
    }
    (n > 0).then(|| (sx / n as f64, sy / n as f64))
}

/// The full-frame march: a box of frame `j` carried through the stored flow of frames `j+1 ..= t`.
pub(crate) fn march_fields(fields: &FlowFields, b: BBox, j: usize, t: usize) -> BBox {
    let mut b = b;
    for f in fields.0.iter().filter(|f| f.frame > j && f.frame <= t) {
        if let Some(d) = field_motion(f, &b) {
            b = b.translated(d.0, d.1);
        }
    }
    b
}
