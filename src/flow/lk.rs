//! Pyramidal iterative Lucas-Kanade with the semantics and the fixed-point arithmetic of OpenCV's
//! `calcOpticalFlowPyrLK` (flags = 0).
//!
//! Per point and per level, coarsest first:
//! 1. The window (`win_size` x `win_size`, top-left at `p - (win - 1) / 2`) is cut from the previous level with
//!    bilinear weights rounded to 14 bits; intensities are kept with 5 fractional bits (`i16`), Scharr
//!    derivatives as integers. The 2x2 gradient matrix `G` is summed from them and scaled by 2^-20.
//! 2. If the window's top-left corner lies outside `[-win, size)` the point is skipped on this level (lost
//!    when this is the base level). If the smaller eigenvalue of `G` divided by the window area is below
//!    `min_eig_threshold` (or `det G < FLT_EPSILON`) the point is skipped (lost on the base level).
//! 3. Up to `max_iters` Newton steps: the mismatch `b` between the shifted window of the next level and the
//!    stored window gives `delta = G^-1 b`; stop when `|delta|^2 <= epsilon^2`, or when a step undoes the
//!    previous one (then go back half a step); a window leaving `[-win, size)` loses the point (base level).
//! 4. On the base level the error is the mean absolute difference of the final window, in intensity units.
//!
//! The position found on a level, doubled, starts the next finer level. With the same images, points and
//! parameters the results agree with OpenCV's to float rounding (the sums here are exact integers where
//! OpenCV accumulates in `f32`); `tests/flow_opencv.rs` checks it against OpenCV 5.1 output.

use super::Point2;
use super::pyramid::{Level, Pyramid};

/// Lucas-Kanade parameters. `Default` is OpenCV's: 21x21 window, 3 levels above the base, 30 iterations,
/// epsilon 0.01, minimum eigenvalue 1e-4, no forward-backward check.
#[derive(Debug, Clone, PartialEq)]
pub struct LkParams {
    /// Window side in pixels (odd sizes centre the window on the point; must be at least 3).
    pub win_size: usize,
    /// Pyramid levels above the base (0 = no pyramid). Capped by the pyramids built and, as in OpenCV, by
    /// the first level whose side would not exceed `win_size`.
    pub max_level: usize,
    /// Newton iterations per level (OpenCV clamps to 0..=100).
    pub max_iters: u32,
    /// Stop when the step length is at most this (pixels; OpenCV clamps to 0..=10).
    pub epsilon: f64,
    /// Minimum eigenvalue of the gradient matrix divided by the window area; points below are lost.
    pub min_eig_threshold: f64,
    /// Forward-backward check: track the result back and mark the point lost when it returns farther than this
    /// (pixels) from where it started. `None` = off.
    pub fb_threshold: Option<f32>,
}

impl Default for LkParams {
    fn default() -> Self {
        LkParams {
            win_size: 21,
            max_level: 3,
            max_iters: 30,
            epsilon: 0.01,
            min_eig_threshold: 1e-4,
            fb_threshold: None,
        }
    }
}

/// The outcome for one point.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LkResult {
    /// Position in the next frame (OpenCV reports its last estimate even for lost points).
    pub point: Point2,
    /// OpenCV's status: tracked, stayed inside the image, well-conditioned (and passed the forward-backward
    /// check when enabled).
    pub found: bool,
    /// Mean absolute intensity difference between the two windows (0 for points lost at the start).
    pub err: f32,
}

/// Reusable buffers for [`track_points`]; after the first call with a given window size nothing is allocated.
#[derive(Debug, Default, Clone)]
pub struct LkWorkspace {
    /// Window intensities of the previous frame (5 fractional bits), `wstride` per row.
    iwin: Vec<i16>,
    /// Window x derivatives, zero beyond the window width.
    ixwin: Vec<i16>,
    /// Window y derivatives, zero beyond the window width.
    iywin: Vec<i16>,
    back_pts: Vec<Point2>,
}

const W_BITS: i32 = 14;
const FLT_SCALE: f32 = 1.0 / (1u32 << 20) as f32;

/// The highest level both pyramids have and that OpenCV's `buildOpticalFlowPyramid` would have built: it stops
/// at the first level whose half-size side would be `<= win_size`.
pub fn effective_max_level(prev: &Pyramid, next: &Pyramid, params: &LkParams) -> usize {
    let mut l = 0;
    while l < params.max_level && l + 1 < prev.levels() && l + 1 < next.levels() {
        let lv = prev.level(l + 1);
        if lv.width <= params.win_size || lv.height <= params.win_size {
            break;
        }
        l += 1;
    }
    l
}

/// Tracks `points` (coordinates in `prev`'s base image) into `next`, one [`LkResult`] per point in `out`
/// (cleared first).
///
/// Both pyramids must be built from images of the same size; otherwise every point is reported lost. With
/// `fb_threshold` set, points are tracked back from `next` to `prev` as well.
///
/// ```
/// use kestrel::flow::{GrayImage, Pyramid, Point2, LkParams, LkWorkspace, track_points};
/// // A bright blob moved by (+2, +1) pixels.
/// let blob = |cx: f32, cy: f32| {
///     let data = (0..64 * 64)
///         .map(|i| {
///             let (x, y) = ((i % 64) as f32, (i / 64) as f32);
///             (200.0 * (-((x - cx).powi(2) + (y - cy).powi(2)) / 30.0).exp()) as u8
///         })
///         .collect();
///     GrayImage::from_vec(64, 64, data).unwrap()
/// };
/// let (mut p0, mut p1) = (Pyramid::new(), Pyramid::new());
/// p0.build(&blob(30.0, 30.0), 3);
/// p1.build(&blob(32.0, 31.0), 3);
/// let mut out = Vec::new();
/// track_points(&p0, &p1, &[Point2::new(30.0, 30.0)], &LkParams::default(), &mut LkWorkspace::default(), &mut out);
/// assert!(out[0].found);
/// assert!((out[0].point.x - 32.0).abs() < 0.1 && (out[0].point.y - 31.0).abs() < 0.1);
/// ```
pub fn track_points(
    prev: &Pyramid,
    next: &Pyramid,
    points: &[Point2],
    params: &LkParams,
    ws: &mut LkWorkspace,
    out: &mut Vec<LkResult>,
) {
    out.clear();
    let same_size = prev.levels() > 0
        && next.levels() > 0
        && prev.base().width == next.base().width
        && prev.base().height == next.base().height;
    if !same_size || params.win_size < 3 {
        out.extend(points.iter().map(|&p| LkResult {
            point: p,
            found: false,
            err: 0.0,
        }));
        return;
    }
    let max_level = effective_max_level(prev, next, params);
    out.resize(points.len(), LkResult::default());
    track_slice(prev, next, points, params, max_level, ws, out);
}

/// [`track_points`] spread over the current rayon pool in chunks of points (one workspace per chunk, so this
/// allocates; results are identical to the single-threaded call).
pub fn track_points_par(
    prev: &Pyramid,
    next: &Pyramid,
    points: &[Point2],
    params: &LkParams,
    out: &mut Vec<LkResult>,
) {
    use rayon::prelude::*;
    let threads = rayon::current_num_threads().max(1);
    if threads == 1 || points.len() < 16 {
        track_points(prev, next, points, params, &mut LkWorkspace::default(), out);
        return;
    }
    out.clear();
    let same_size = prev.levels() > 0
        && next.levels() > 0
        && prev.base().width == next.base().width
        && prev.base().height == next.base().height;
    if !same_size || params.win_size < 3 {
        track_points(prev, next, points, params, &mut LkWorkspace::default(), out);
        return;
    }
    let max_level = effective_max_level(prev, next, params);
    out.resize(points.len(), LkResult::default());
    let chunk = points.len().div_ceil(threads * 4).max(8);
    out.par_chunks_mut(chunk)
        .zip(points.par_chunks(chunk))
        .for_each_init(LkWorkspace::default, |ws, (o, p)| {
            track_slice(prev, next, p, params, max_level, ws, o)
        });
}

/// Forward tracking (and the optional backward check) of `points` into `out` (same length).
fn track_slice(
    prev: &Pyramid,
    next: &Pyramid,
    points: &[Point2],
    params: &LkParams,
    max_level: usize,
    ws: &mut LkWorkspace,
    out: &mut [LkResult],
) {
    ws.prepare(params.win_size);
    for (o, &p) in out.iter_mut().zip(points) {
        *o = track_one(prev, next, p, params, max_level, ws);
    }
    if let Some(threshold) = params.fb_threshold {
        let mut back_pts = std::mem::take(&mut ws.back_pts);
        back_pts.clear();
        back_pts.extend(out.iter().map(|r| r.point));
        for ((r, &bp), p) in out.iter_mut().zip(&back_pts).zip(points) {
            if !r.found {
                continue;
            }
            let b = track_one(next, prev, bp, params, max_level, ws);
            let (dx, dy) = (b.point.x - p.x, b.point.y - p.y);
            if !b.found || dx * dx + dy * dy > threshold * threshold {
                r.found = false;
            }
        }
        ws.back_pts = back_pts;
    }
}

impl LkWorkspace {
    /// Row stride of the window buffers: the window width rounded up to 8 lanes.
    fn wstride(win: usize) -> usize {
        win.div_ceil(8) * 8
    }

    fn prepare(&mut self, win: usize) {
        let n = Self::wstride(win) * win;
        if self.iwin.len() != n {
            self.iwin.clear();
            self.iwin.resize(n, 0);
            self.ixwin.clear();
            self.ixwin.resize(n, 0);
            self.iywin.clear();
            self.iywin.resize(n, 0);
        }
    }
}

/// Bilinear weights with 14 fractional bits, as OpenCV rounds them (`cvRound` = ties to even, in `f32`).
#[inline]
fn weights(a: f32, b: f32) -> (i32, i32, i32, i32) {
    let scale = (1 << W_BITS) as f32;
    let w00 = ((1.0 - a) * (1.0 - b) * scale).round_ties_even() as i32;
    let w01 = (a * (1.0 - b) * scale).round_ties_even() as i32;
    let w10 = ((1.0 - a) * b * scale).round_ties_even() as i32;
    let w11 = (1 << W_BITS) - w00 - w01 - w10;
    (w00, w01, w10, w11)
}

/// Whether a window with top-left pixel (ix, iy) may be used on `lv`: OpenCV's rule (`[-win, size)`) plus the
/// guarantee that every pixel read (up to `ix + win`) lies inside the stored border.
#[inline]
fn window_ok(lv: &Level, ix: isize, iy: isize, win: usize) -> bool {
    let (w, h, b, win_i) = (
        lv.width as isize,
        lv.height as isize,
        lv.border as isize,
        win as isize,
    );
    ix >= -win_i
        && ix < w
        && iy >= -win_i
        && iy < h
        && ix >= -b
        && iy >= -b
        && ix + win_i < w + b
        && iy + win_i < h + b
}

#[inline]
fn floor_i(v: f32) -> Option<isize> {
    if v.is_finite() && v.abs() < 1e9 {
        Some(v.floor() as isize)
    } else {
        None
    }
}

fn track_one(
    prev: &Pyramid,
    next: &Pyramid,
    p: Point2,
    params: &LkParams,
    max_level: usize,
    ws: &mut LkWorkspace,
) -> LkResult {
    let win = params.win_size;
    let wstride = LkWorkspace::wstride(win);
    let half = (win - 1) as f32 * 0.5;
    let max_iters = params.max_iters.min(100);
    let eps = params.epsilon.clamp(0.0, 10.0);
    let eps2 = eps * eps;
    let min_eig = params.min_eig_threshold as f32;
    let area = (win * win) as f32;

    let mut status = true;
    let mut err = 0.0f32;
    let mut next_pt = Point2::new(0.0, 0.0);

    for level in (0..=max_level).rev() {
        let scale = (1.0 / (1u64 << level) as f64) as f32;
        let prev_pt = Point2::new(p.x * scale, p.y * scale);
        next_pt = if level == max_level {
            prev_pt
        } else {
            Point2::new(next_pt.x * 2.0, next_pt.y * 2.0)
        };
        let li = prev.level(level);
        let lj = next.level(level);

        let (px, py) = (prev_pt.x - half, prev_pt.y - half);
        let (Some(ipx), Some(ipy)) = (floor_i(px), floor_i(py)) else {
            if level == 0 {
                status = false;
                err = 0.0;
            }
            continue;
        };
        if !window_ok(li, ipx, ipy, win) {
            if level == 0 {
                status = false;
                err = 0.0;
            }
            continue;
        }
        let (w00, w01, w10, w11) = weights(px - ipx as f32, py - ipy as f32);

        // Step 1: the previous window and its gradient matrix.
        let (mut a11, mut a12, mut a22) = (0i64, 0i64, 0i64);
        for y in 0..win {
            let o = li.index(ipx, ipy + y as isize);
            let s0 = &li.img[o..o + win + 1];
            let s1 = &li.img[o + li.stride..o + li.stride + win + 1];
            let d0 = &li.deriv[2 * o..2 * o + 2 * (win + 1)];
            let d1 = &li.deriv[2 * (o + li.stride)..2 * (o + li.stride) + 2 * (win + 1)];
            let irow = &mut ws.iwin[y * wstride..y * wstride + win];
            let xrow = &mut ws.ixwin[y * wstride..y * wstride + win];
            let yrow = &mut ws.iywin[y * wstride..y * wstride + win];
            let (mut r11, mut r12, mut r22) = (0i32, 0i32, 0i32);
            for x in 0..win {
                let ival = (s0[x] as i32 * w00
                    + s0[x + 1] as i32 * w01
                    + s1[x] as i32 * w10
                    + s1[x + 1] as i32 * w11
                    + (1 << (W_BITS - 5 - 1)))
                    >> (W_BITS - 5);
                let ixv = (d0[2 * x] as i32 * w00
                    + d0[2 * x + 2] as i32 * w01
                    + d1[2 * x] as i32 * w10
                    + d1[2 * x + 2] as i32 * w11
                    + (1 << (W_BITS - 1)))
                    >> W_BITS;
                let iyv = (d0[2 * x + 1] as i32 * w00
                    + d0[2 * x + 3] as i32 * w01
                    + d1[2 * x + 1] as i32 * w10
                    + d1[2 * x + 3] as i32 * w11
                    + (1 << (W_BITS - 1)))
                    >> W_BITS;
                irow[x] = ival as i16;
                xrow[x] = ixv as i16;
                yrow[x] = iyv as i16;
                r11 += ixv * ixv;
                r12 += ixv * iyv;
                r22 += iyv * iyv;
            }
            a11 += r11 as i64;
            a12 += r12 as i64;
            a22 += r22 as i64;
        }
        let a11 = a11 as f32 * FLT_SCALE;
        let a12 = a12 as f32 * FLT_SCALE;
        let a22 = a22 as f32 * FLT_SCALE;
        let det = a11 * a22 - a12 * a12;
        let min_eig_val =
            (a22 + a11 - ((a11 - a22) * (a11 - a22) + 4.0 * a12 * a12).sqrt()) / (2.0 * area);
        if min_eig_val.is_nan() || min_eig_val < min_eig || det < f32::EPSILON {
            if level == 0 {
                status = false;
            }
            continue;
        }
        let inv_det = 1.0 / det;

        // Step 3: Newton iterations on the next level.
        let mut npt = Point2::new(next_pt.x - half, next_pt.y - half);
        let mut prev_delta = Point2::new(0.0, 0.0);
        for j in 0..max_iters {
            let (Some(inx), Some(iny)) = (floor_i(npt.x), floor_i(npt.y)) else {
                if level == 0 {
                    status = false;
                }
                break;
            };
            if !window_ok(lj, inx, iny, win) {
                if level == 0 {
                    status = false;
                }
                break;
            }
            let (w00, w01, w10, w11) = weights(npt.x - inx as f32, npt.y - iny as f32);
            let (b1, b2) = mismatch(lj, inx, iny, win, wstride, (w00, w01, w10, w11), ws);
            let b1 = b1 as f32 * FLT_SCALE;
            let b2 = b2 as f32 * FLT_SCALE;
            let delta = Point2::new(
                (a12 * b2 - a22 * b1) * inv_det,
                (a12 * b1 - a11 * b2) * inv_det,
            );
            npt = Point2::new(npt.x + delta.x, npt.y + delta.y);
            next_pt = Point2::new(npt.x + half, npt.y + half);
            let d2 = delta.x as f64 * delta.x as f64 + delta.y as f64 * delta.y as f64;
            if d2 <= eps2 {
                break;
            }
            if j > 0
                && ((delta.x + prev_delta.x).abs() as f64) < 0.01
                && ((delta.y + prev_delta.y).abs() as f64) < 0.01
            {
                next_pt = Point2::new(next_pt.x - delta.x * 0.5, next_pt.y - delta.y * 0.5);
                break;
            }
            prev_delta = delta;
        }

        // Step 4: the error of the final window on the base level.
        if status && level == 0 {
            let fx = next_pt.x - half;
            let fy = next_pt.y - half;
            let ok = match (floor_i(fx), floor_i(fy)) {
                (Some(ix), Some(iy)) if window_ok(lj, ix, iy, win) => {
                    let w = weights(fx - ix as f32, fy - iy as f32);
                    let sum = abs_diff_sum(lj, ix, iy, win, wstride, w, ws);
                    err = sum as f32 / (32 * win * win) as f32;
                    true
                }
                _ => false,
            };
            if !ok {
                status = false;
            }
        }
    }
    LkResult {
        point: next_pt,
        found: status,
        err,
    }
}

/// Interpolated next-frame intensity (5 fractional bits) at window pixel (x, y) given the two source rows.
#[inline(always)]
fn interp(j0: &[u8], j1: &[u8], x: usize, w: (i32, i32, i32, i32)) -> i32 {
    (j0[x] as i32 * w.0
        + j0[x + 1] as i32 * w.1
        + j1[x] as i32 * w.2
        + j1[x + 1] as i32 * w.3
        + (1 << (W_BITS - 5 - 1)))
        >> (W_BITS - 5)
}

/// `b = sum (J(shifted) - I) * (Ix, Iy)` over the window, exact.
fn mismatch(
    lj: &Level,
    ix: isize,
    iy: isize,
    win: usize,
    wstride: usize,
    w: (i32, i32, i32, i32),
    ws: &LkWorkspace,
) -> (i64, i64) {
    let (mut b1, mut b2) = (0i64, 0i64);
    for y in 0..win {
        let o = lj.index(ix, iy + y as isize);
        let j0 = &lj.img[o..o + win + 1];
        let j1 = &lj.img[o + lj.stride..o + lj.stride + win + 1];
        let irow = &ws.iwin[y * wstride..y * wstride + win];
        let xrow = &ws.ixwin[y * wstride..y * wstride + win];
        let yrow = &ws.iywin[y * wstride..y * wstride + win];
        let (mut r1, mut r2) = (0i32, 0i32);
        for x in 0..win {
            let diff = interp(j0, j1, x, w) - irow[x] as i32;
            r1 += diff * xrow[x] as i32;
            r2 += diff * yrow[x] as i32;
        }
        b1 += r1 as i64;
        b2 += r2 as i64;
    }
    (b1, b2)
}

fn abs_diff_sum(
    lj: &Level,
    ix: isize,
    iy: isize,
    win: usize,
    wstride: usize,
    w: (i32, i32, i32, i32),
    ws: &LkWorkspace,
) -> i64 {
    let mut sum = 0i64;
    for y in 0..win {
        let o = lj.index(ix, iy + y as isize);
        let j0 = &lj.img[o..o + win + 1];
        let j1 = &lj.img[o + lj.stride..o + lj.stride + win + 1];
        let irow = &ws.iwin[y * wstride..y * wstride + win];
        for (x, &iv) in irow.iter().enumerate() {
            sum += (interp(j0, j1, x, w) - iv as i32).unsigned_abs() as i64;
        }
    }
    sum
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_sum_to_one_and_round_like_opencv() {
        assert_eq!(weights(0.0, 0.0), (16384, 0, 0, 0));
        assert_eq!(weights(0.5, 0.5), (4096, 4096, 4096, 4096));
        let (a, b, c, d) = weights(0.3, 0.7);
        assert_eq!(a + b + c + d, 16384);
        // (1 - 0.3) * (1 - 0.7) * 16384 = 3440.64 -> 3441
        assert_eq!(a, 3441);
    }
}
