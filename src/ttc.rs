//! Time to collision (TTC) from the scale change of a track's boxes, and its evaluation against KITTI's
//! camera-frame depth.
//!
//! An object at depth `z` with a fixed size shows a box whose scale `s` is proportional to `1 / z`, so the
//! scale ratio of two consecutive frames `n = s_t / s_{t-1}` estimates the depth ratio `z_{t-1} / z_t`,
//! and the time to collision at constant closing speed is `TTC = dt / (n - 1)` (`dt` = the frame interval):
//! positive while the object approaches (`n > 1`), infinite when its scale holds, negative when it recedes.
//!
//! The raw ratio of two boxes is noisy (a box edge moves by a pixel or two from frame to frame), so
//! [`ttc_series`] smooths it: the log-scale `ln s` of the last `window + 1` frames of the track is fitted
//! by a straight line over the frame number (least squares; frames missing from the track are skipped),
//! and `n = exp(slope)`. The window looks back only, so the estimate of a frame uses nothing after it (it
//! can run online), and `window = 1` is the raw ratio. The scale is the box height by default: KITTI's
//! objects are cut by the image's left and right edges far more often than by its top and bottom, which
//! changes widths (and the area) but not heights.
//!
//! Scored as the efficient-tracking thesis scores its learned depth-ratio head (Table 7.1): the motion in
//! depth error `MiD = |ln n - ln n_gt| x 10⁴` with `n_gt = z_{t-1} / z_t` from the labels, averaged over
//! all objects and over approaching ones (`n_gt > 1`) ([`evaluate_ttc`]).
//!
//! ```
//! use kestrel::ttc::{TtcParams, ttc_series};
//! use kestrel::BBox;
//! // A box whose height grows 10 % per frame at 10 fps: n = 1.1, TTC = 0.1 s / 0.1 = 1 s.
//! let history: Vec<(u32, BBox)> =
//!     (0..6).map(|f| (f, BBox::from_tlwh(0.0, 0.0, 10.0, 20.0 * 1.1f64.powi(f as i32)))).collect();
//! let est = ttc_series(&history, &TtcParams::default());
//! let last = est.last().unwrap();
//! assert!((last.ratio - 1.1).abs() < 1e-12 && (last.ttc - 1.0).abs() < 1e-9);
//! ```

use crate::eval::box_iou;
use crate::eval::lsap::Lsap;
use crate::geometry::BBox;
use crate::io::kitti::KittiRow;
use std::collections::BTreeMap;

/// Which box measure is the object's scale.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scale {
    /// The box height (default).
    Height,
    /// `sqrt(width * height)`.
    SqrtArea,
}

impl Scale {
    /// The scale of a box (`None` when it is not positive and finite).
    pub fn of(self, b: &BBox) -> Option<f64> {
        let s = match self {
            Scale::Height => b.height(),
            Scale::SqrtArea => (b.width() * b.height()).sqrt(),
        };
        (s.is_finite() && s > 0.0).then_some(s)
    }
}

/// TTC settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TtcParams {
    /// The scale measure.
    pub scale: Scale,
    /// Frame pairs the log-scale line is fitted over (the last `window + 1` frames); 1 = the raw ratio.
    pub window: usize,
    /// Frames per second (KITTI: 10).
    pub fps: f64,
}

impl Default for TtcParams {
    /// Height, a window of 5 frame pairs (the best on KITTI val with ground-truth boxes, see
    /// `docs/driving.md`), 10 fps.
    fn default() -> Self {
        TtcParams {
            scale: Scale::Height,
            window: 5,
            fps: 10.0,
        }
    }
}

/// One estimate: the smoothed scale ratio and the time to collision it gives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TtcEstimate {
    /// Frame of the estimate.
    pub frame: u32,
    /// `n = s_t / s_{t-1}` (smoothed): above 1 while approaching.
    pub ratio: f64,
    /// `dt / (n - 1)` in seconds: positive approaching, infinite at a constant scale, negative receding.
    pub ttc: f64,
}

/// The time to collision of a scale ratio `n` at `fps`.
pub fn ttc_of_ratio(n: f64, fps: f64) -> f64 {
    let d = n - 1.0;
    if d == 0.0 {
        f64::INFINITY
    } else {
        1.0 / fps / d
    }
}

/// The estimate at the last entry of `history` (frames increasing), from its last `window + 1` frames;
/// `None` when fewer than two of them have a valid box. The call a live tracker makes each frame with a
/// track's recent boxes.
pub fn ttc_at_end(history: &[(u32, BBox)], params: &TtcParams) -> Option<TtcEstimate> {
    let &(now, _) = history.last()?;
    let first = now.saturating_sub(params.window.max(1) as u32);
    // Least squares of ln s on the frame number, centred for accuracy.
    let pts = history
        .iter()
        .rev()
        .take_while(|(f, _)| *f >= first)
        .filter_map(|(f, b)| params.scale.of(b).map(|s| (*f as f64, s.ln())));
    let (mut n, mut st, mut sy) = (0.0, 0.0, 0.0);
    for (t, y) in pts.clone() {
        n += 1.0;
        st += t;
        sy += y;
    }
    if n < 2.0 {
        return None;
    }
    let (mt, my) = (st / n, sy / n);
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (t, y) in pts {
        sxy += (t - mt) * (y - my);
        sxx += (t - mt) * (t - mt);
    }
    let ratio = (sxy / sxx).exp();
    Some(TtcEstimate {
        frame: now,
        ratio,
        ttc: ttc_of_ratio(ratio, params.fps),
    })
}

/// One estimate per frame of a track's history (frames increasing) that has an earlier frame within the
/// window: [`ttc_at_end`] on every prefix.
pub fn ttc_series(history: &[(u32, BBox)], params: &TtcParams) -> Vec<TtcEstimate> {
    (1..=history.len())
        .filter_map(|k| ttc_at_end(&history[..k], params))
        .collect()
}

/// [`ttc_at_end`] for a live tracker's output, frame by frame: a bounded ring of each track's last
/// `window + 1` boxes, keyed by track id.
///
/// A history is dropped as soon as its track has not been seen for `window` frames: its boxes are then
/// all older than the window and can no longer contribute to an estimate, so memory follows the tracks
/// alive within the window, whatever the length of the run. The estimates are the same as
/// [`ttc_series`] over each track's whole history.
///
/// ```
/// use kestrel::ttc::{OnlineTtc, TtcParams};
/// use kestrel::BBox;
/// let mut ttc = OnlineTtc::new(TtcParams::default());
/// assert!(ttc.observe(1, 7, &BBox::from_tlwh(0.0, 0.0, 10.0, 20.0)).is_none()); // one box: no estimate
/// let e = ttc.observe(2, 7, &BBox::from_tlwh(0.0, 0.0, 10.0, 22.0)).unwrap();
/// assert!((e.ratio - 1.1).abs() < 1e-12 && (e.ttc - 1.0).abs() < 1e-9); // 10 % per frame at 10 fps
/// ttc.end_frame(2);
/// assert_eq!(ttc.live(), 1);
/// ```
#[derive(Debug, Clone)]
pub struct OnlineTtc {
    params: TtcParams,
    histories: std::collections::HashMap<u64, std::collections::VecDeque<(u32, BBox)>>,
}

impl OnlineTtc {
    /// Estimates with `params` (its window and frame rate).
    pub fn new(params: TtcParams) -> Self {
        OnlineTtc {
            params,
            histories: std::collections::HashMap::new(),
        }
    }

    /// The settings.
    pub fn params(&self) -> &TtcParams {
        &self.params
    }

    /// Adds track `id`'s box at `frame` (frames increasing per track) and returns its estimate there
    /// (`None` until the track has two valid boxes within the window).
    pub fn observe(&mut self, frame: u32, id: u64, bbox: &BBox) -> Option<TtcEstimate> {
        let keep = self.params.window.max(1) + 1;
        let ring = self
            .histories
            .entry(id)
            .or_insert_with(|| std::collections::VecDeque::with_capacity(keep));
        if ring.back().is_some_and(|(f, _)| *f >= frame) {
            // A track seen again at the same or an earlier frame starts over (a new run of frames).
            ring.clear();
        }
        if ring.len() == keep {
            ring.pop_front();
        }
        ring.push_back((frame, *bbox));
        ttc_at_end(ring.make_contiguous(), &self.params)
    }

    /// Called after the last [`observe`](Self::observe) of `frame`: forgets the tracks whose last box
    /// is `window` or more frames old (they have ended, or their boxes are too old to count).
    pub fn end_frame(&mut self, frame: u32) {
        let window = self.params.window.max(1) as u32;
        self.histories.retain(|_, ring| {
            ring.back()
                .is_some_and(|(f, _)| frame.saturating_sub(*f) < window)
        });
    }

    /// Tracks with a history kept.
    pub fn live(&self) -> usize {
        self.histories.len()
    }

    /// Forgets every history (a new sequence).
    pub fn reset(&mut self) {
        self.histories.clear();
    }
}

/// One estimate compared with the ground truth.
#[derive(Debug, Clone, PartialEq)]
pub struct TtcSample {
    /// Sequence name.
    pub seq: String,
    /// Frame.
    pub frame: u32,
    /// The estimating track's id (the ground-truth id for estimates from labels).
    pub track_id: i64,
    /// Object type.
    pub class: String,
    /// The estimate.
    pub estimate: TtcEstimate,
    /// `n_gt = z_{t-1} / z_t` of the matched object, when it is labelled in both frames.
    pub ratio_gt: Option<f64>,
    /// `z_t / ((z_{t-1} - z_t) * fps)`.
    pub ttc_gt: Option<f64>,
}

/// Figures over a set of samples (those with a ground truth).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TtcScores {
    /// Mean MiD over all samples.
    pub mid_all: f64,
    /// Samples with a ground truth.
    pub n_all: usize,
    /// Mean MiD over approaching objects (`n_gt > 1`).
    pub mid_approaching: f64,
    /// Approaching samples.
    pub n_approaching: usize,
    /// Median of `|TTC - TTC_gt| / TTC_gt` over samples with `0 < TTC_gt < 10` s.
    pub median_rel_ttc_error: f64,
    /// Samples with `0 < TTC_gt < 10` s.
    pub n_ttc: usize,
}

/// `|ln n - ln n_gt| x 10⁴`.
pub fn mid(n: f64, n_gt: f64) -> f64 {
    (n.ln() - n_gt.ln()).abs() * 1e4
}

/// MiD means and the median relative TTC error of `samples` (those without a ground truth are skipped).
pub fn score(samples: &[TtcSample]) -> TtcScores {
    let (mut all, mut n_all, mut app, mut n_app) = (0.0, 0, 0.0, 0);
    let mut rel = Vec::new();
    for s in samples {
        let Some(n_gt) = s.ratio_gt else { continue };
        let m = mid(s.estimate.ratio, n_gt);
        all += m;
        n_all += 1;
        if n_gt > 1.0 {
            app += m;
            n_app += 1;
        }
        if let Some(t) = s.ttc_gt {
            if t > 0.0 && t < 10.0 {
                rel.push((s.estimate.ttc - t).abs() / t);
            }
        }
    }
    rel.sort_by(f64::total_cmp);
    let median = match rel.len() {
        0 => f64::NAN,
        k if k % 2 == 1 => rel[k / 2],
        k => (rel[k / 2 - 1] + rel[k / 2]) / 2.0,
    };
    TtcScores {
        mid_all: all / n_all as f64,
        n_all,
        mid_approaching: app / n_app as f64,
        n_approaching: n_app,
        median_rel_ttc_error: median,
        n_ttc: rel.len(),
    }
}

/// A labelled object's rows (frames increasing): box and depth `z`.
type Objects = BTreeMap<(String, i64), Vec<(u32, BBox, f64)>>;

fn objects(labels: &[KittiRow]) -> Objects {
    let mut o: Objects = BTreeMap::new();
    for r in labels.iter().filter(|r| !r.is_dont_care() && r.id >= 0) {
        o.entry((r.class.clone(), r.id))
            .or_default()
            .push((r.frame, r.bbox, r.location[2]));
    }
    for v in o.values_mut() {
        v.sort_by_key(|x| x.0);
    }
    o
}

/// The ground truth of an object between frames `t - 1` and `t`: `(n_gt, TTC_gt)`, when both depths are
/// positive.
fn truth(z_prev: f64, z: f64, fps: f64) -> Option<(f64, f64)> {
    (z_prev > 0.0 && z > 0.0).then(|| (z_prev / z, z / ((z_prev - z) * fps)))
}

/// Estimates from the labels' own 2-D boxes, each object's depth `z` as the ground truth: one sample per
/// object and frame with an estimate (objects: every labelled type but `DontCare`).
pub fn samples_from_labels(seq: &str, labels: &[KittiRow], params: &TtcParams) -> Vec<TtcSample> {
    let mut out = Vec::new();
    for ((class, id), rows) in objects(labels) {
        let history: Vec<(u32, BBox)> = rows.iter().map(|r| (r.0, r.1)).collect();
        let z: BTreeMap<u32, f64> = rows.iter().map(|r| (r.0, r.2)).collect();
        for e in ttc_series(&history, params) {
            let gt = e
                .frame
                .checked_sub(1)
                .and_then(|p| z.get(&p))
                .and_then(|zp| truth(*zp, z[&e.frame], params.fps));
            out.push(TtcSample {
                seq: seq.to_string(),
                frame: e.frame,
                track_id: id,
                class: class.clone(),
                estimate: e,
                ratio_gt: gt.map(|g| g.0),
                ttc_gt: gt.map(|g| g.1),
            });
        }
    }
    out
}

/// Estimates from tracker results (KITTI rows), each matched to the labelled objects frame by frame as
/// CLEAR MOT matches them (same type, IoU >= 0.5, an optimal assignment that keeps the previous frame's
/// pairs first: SciPy's solver on TrackEval's scores): a sample's ground truth is the object its track was
/// matched to in both frames `t - 1` and `t`.
pub fn samples_from_results(
    seq: &str,
    labels: &[KittiRow],
    results: &[KittiRow],
    params: &TtcParams,
) -> Vec<TtcSample> {
    let matched = clear_matches(labels, results);
    let gt_z: BTreeMap<(u32, &str, i64), f64> = labels
        .iter()
        .filter(|r| !r.is_dont_care())
        .map(|r| ((r.frame, r.class.as_str(), r.id), r.location[2]))
        .collect();
    let mut tracks: BTreeMap<(String, i64), Vec<(u32, BBox)>> = BTreeMap::new();
    for r in results.iter().filter(|r| !r.is_dont_care()) {
        tracks
            .entry((r.class.clone(), r.id))
            .or_default()
            .push((r.frame, r.bbox));
    }
    let mut out = Vec::new();
    for ((class, id), mut history) in tracks {
        history.sort_by_key(|h| h.0);
        for e in ttc_series(&history, params) {
            let key = |f: u32| matched.get(&(f, class.clone(), id)).copied();
            let gt = match (e.frame.checked_sub(1).and_then(key), key(e.frame)) {
                (Some(a), Some(b)) if a == b => {
                    let zp = gt_z.get(&(e.frame - 1, class.as_str(), a));
                    let z = gt_z.get(&(e.frame, class.as_str(), a));
                    zp.zip(z).and_then(|(zp, z)| truth(*zp, *z, params.fps))
                }
                _ => None,
            };
            out.push(TtcSample {
                seq: seq.to_string(),
                frame: e.frame,
                track_id: id,
                class: class.clone(),
                estimate: e,
                ratio_gt: gt.map(|g| g.0),
                ttc_gt: gt.map(|g| g.1),
            });
        }
    }
    out
}

/// `(frame, type, tracker id) -> ground-truth id`: per frame and type, CLEAR's matching (scores IoU, plus
/// 1000 for the pair matched in the previous frame; pairs below IoU 0.5 never match).
fn clear_matches(labels: &[KittiRow], results: &[KittiRow]) -> BTreeMap<(u32, String, i64), i64> {
    type Frame<'a> = BTreeMap<(u32, &'a str), Vec<&'a KittiRow>>;
    let mut gt: Frame = BTreeMap::new();
    for r in labels.iter().filter(|r| !r.is_dont_care() && r.id >= 0) {
        gt.entry((r.frame, r.class.as_str())).or_default().push(r);
    }
    let mut tr: Frame = BTreeMap::new();
    for r in results.iter().filter(|r| !r.is_dont_care()) {
        tr.entry((r.frame, r.class.as_str())).or_default().push(r);
    }
    let mut out: BTreeMap<(u32, String, i64), i64> = BTreeMap::new();
    let mut lsap = Lsap::new();
    let mut cost = Vec::new();
    for (&(frame, class), t) in &tr {
        let Some(g) = gt.get(&(frame, class)) else {
            continue;
        };
        cost.clear();
        for gr in g {
            for trr in t {
                let iou = box_iou(&gr.bbox, &trr.bbox);
                let cont = frame
                    .checked_sub(1)
                    .and_then(|p| out.get(&(p, class.to_string(), trr.id)))
                    == Some(&gr.id);
                cost.push(if iou < 0.5 - f64::EPSILON {
                    0.0
                } else {
                    -(iou + if cont { 1000.0 } else { 0.0 })
                });
            }
        }
        let pairs: Vec<(usize, usize)> = lsap
            .solve(g.len(), t.len(), &cost)
            .expect("finite scores")
            .to_vec();
        for (i, j) in pairs {
            if -cost[i * t.len() + j] > f64::EPSILON {
                out.insert((frame, class.to_string(), t[j].id), g[i].id);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grow(rate: f64, frames: u32) -> Vec<(u32, BBox)> {
        (0..frames)
            .map(|f| {
                (
                    f,
                    BBox::from_tlwh(0.0, 0.0, 10.0, 20.0 * rate.powi(f as i32)),
                )
            })
            .collect()
    }

    #[test]
    fn ten_percent_per_frame_at_10_fps_is_one_second() {
        for window in [1, 3, 5] {
            let p = TtcParams {
                window,
                ..Default::default()
            };
            let est = ttc_series(&grow(1.1, 8), &p);
            assert_eq!(est.len(), 7);
            for e in &est {
                assert!((e.ratio - 1.1).abs() < 1e-12, "{e:?}");
                assert!((e.ttc - 1.0).abs() < 1e-9, "{e:?}");
            }
        }
    }

    #[test]
    fn constant_and_receding() {
        let e = ttc_series(&grow(1.0, 3), &TtcParams::default());
        assert!(e.iter().all(|e| e.ratio == 1.0 && e.ttc == f64::INFINITY));
        let e = ttc_at_end(&grow(1.0 / 1.25, 4), &TtcParams::default()).unwrap();
        // n = 0.8: TTC = 0.1 / -0.2 = -0.5 s.
        assert!((e.ttc + 0.5).abs() < 1e-9, "{e:?}");
    }

    #[test]
    fn smoothing_window_and_gaps() {
        // Height 100, 110, 100, 110 ... (a 10 % flicker): the raw ratio swings, the 4-pair fit stays near 1.
        let h: Vec<(u32, BBox)> = (0..9)
            .map(|f| {
                (
                    f,
                    BBox::from_tlwh(0.0, 0.0, 5.0, if f % 2 == 0 { 100.0 } else { 110.0 }),
                )
            })
            .collect();
        let raw = ttc_at_end(
            &h,
            &TtcParams {
                window: 1,
                ..Default::default()
            },
        )
        .unwrap();
        assert!((raw.ratio - 100.0 / 110.0).abs() < 1e-12);
        let smooth = ttc_at_end(
            &h,
            &TtcParams {
                window: 4,
                ..Default::default()
            },
        )
        .unwrap();
        assert!((smooth.ratio - 1.0).abs() < 0.03, "{smooth:?}");
        // A missing frame is skipped, not treated as a jump: frames 0, 1, 3 on the same exponential.
        let mut g = grow(1.1, 4);
        g.remove(2);
        let e = ttc_at_end(&g, &TtcParams::default()).unwrap();
        assert!((e.ratio - 1.1).abs() < 1e-12);
        // Alone in its window: no estimate.
        assert!(
            ttc_at_end(
                &[(7, BBox::from_tlwh(0.0, 0.0, 5.0, 5.0))],
                &TtcParams::default()
            )
            .is_none()
        );
    }

    #[test]
    fn mid_and_scores() {
        assert!((mid(1.01, 1.0) - 99.503_308_531_68).abs() < 1e-6);
        let s = |n: f64, n_gt: f64, ttc: f64, ttc_gt: f64| TtcSample {
            seq: "0".into(),
            frame: 1,
            track_id: 1,
            class: "Car".into(),
            estimate: TtcEstimate {
                frame: 1,
                ratio: n,
                ttc,
            },
            ratio_gt: Some(n_gt),
            ttc_gt: Some(ttc_gt),
        };
        let r = score(&[
            s(1.0, 1.0, 5.0, 4.0),
            s(1.0, 1.0, 12.0, 15.0),
            s(1.0, 0.9, 2.0, 1.0),
        ]);
        assert_eq!((r.n_all, r.n_approaching, r.n_ttc), (3, 0, 2));
        assert!((r.mid_all - mid(1.0, 0.9) / 3.0).abs() < 1e-9);
        // Relative errors 0.25 and 1.0: median 0.625.
        assert!((r.median_rel_ttc_error - 0.625).abs() < 1e-12);
    }

    #[test]
    fn labels_give_their_depth_ratio() {
        // An object approaching from 20 m at 1 m per frame, its box height f / z.
        let rows: Vec<KittiRow> = (0..5)
            .map(|f| {
                let z = 20.0 - f as f64;
                let mut r = KittiRow::from_2d(
                    f,
                    3,
                    "Car",
                    BBox::from_tlwh(10.0, 10.0, 30.0, 700.0 / z),
                    1.0,
                );
                r.location = [0.0, 1.5, z];
                r
            })
            .collect();
        let p = TtcParams {
            window: 1,
            ..Default::default()
        };
        let s = samples_from_labels("0001", &rows, &p);
        assert_eq!(s.len(), 4);
        for x in &s {
            assert!((x.estimate.ratio - x.ratio_gt.unwrap()).abs() < 1e-12);
            // z_t / ((z_{t-1} - z_t) * 10): 1 m per frame at 10 Hz = 10 m/s.
            let z = 20.0 - x.frame as f64;
            assert!((x.ttc_gt.unwrap() - z / 10.0).abs() < 1e-12);
        }
        // The same boxes as tracker results (another id) are matched to the object.
        let mut res = rows.clone();
        for r in &mut res {
            r.id = 42;
        }
        let s2 = samples_from_results("0001", &rows, &res, &p);
        assert_eq!(s2.len(), 4);
        assert!(s2.iter().all(|x| x.track_id == 42 && x.ratio_gt.is_some()));
    }

    /// The online estimates equal [`ttc_series`] over each track's whole history (gaps included), and a
    /// churning track set (a track born every frame, alive for 3) keeps exactly the histories that can
    /// still count: those seen within the window.
    #[test]
    fn online_equals_offline_and_stays_bounded() {
        let p = TtcParams {
            window: 5,
            ..Default::default()
        };
        let mut online = OnlineTtc::new(p);
        let mut full: std::collections::BTreeMap<u64, Vec<(u32, BBox)>> = Default::default();
        let mut got: std::collections::BTreeMap<u64, Vec<TtcEstimate>> = Default::default();
        for frame in 0..2000u32 {
            for id in 0..3u64 {
                // Track `id` is seen on frames where (frame + id) % 7 != 0 (gaps of one frame), its
                // height a wobbly exponential.
                if (frame + id as u32) % 7 == 0 {
                    continue;
                }
                let h =
                    30.0 * (1.0 + 0.01 * id as f64).powi(frame as i32 % 300) + (frame % 3) as f64;
                let b = BBox::from_tlwh(0.0, 0.0, 10.0, h);
                // A new identity every 300 frames (ids 0..3, 3..6, ...).
                let key = id + 3 * (frame / 300) as u64;
                full.entry(key).or_default().push((frame, b));
                if let Some(e) = online.observe(frame, key, &b) {
                    got.entry(key).or_default().push(e);
                }
            }
            online.end_frame(frame);
            // Three live tracks, and for `window` frames after an identity change the three ended ones.
            assert!(online.live() <= 6, "frame {frame}: {}", online.live());
        }
        for (key, history) in &full {
            assert_eq!(got.get(key), Some(&ttc_series(history, &p)), "track {key}");
        }
        // Churn: 1,000 frames, track b alive on frames b..=b+2.
        let mut churn = OnlineTtc::new(p);
        for frame in 0..1000u32 {
            for b in frame.saturating_sub(2)..=frame {
                churn.observe(
                    frame,
                    b as u64,
                    &BBox::from_tlwh(0.0, 0.0, 5.0, 10.0 + b as f64),
                );
            }
            churn.end_frame(frame);
            // Kept: last seen after frame - window, i.e. born after frame - window - 2.
            let want = (frame + 1).min(p.window as u32 + 2) as usize;
            assert_eq!(churn.live(), want, "frame {frame}");
        }
    }
}
