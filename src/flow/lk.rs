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
//! OpenCV accumulates in `f32`); `tests/flow/opencv.rs` checks it against OpenCV 5.1 output.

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
    back: Vec<LkResult>,
    order: Vec<u32>,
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
    track_many(prev, next, points, params, max_level, ws, out);
    if let Some(threshold) = params.fb_threshold {
        let mut back_pts = std::mem::take(&mut ws.back_pts);
        let mut back = std::mem::take(&mut ws.back);
        back_pts.clear();
        back_pts.extend(out.iter().map(|r| r.point));
        back.clear();
        back.resize(points.len(), LkResult::default());
        track_many(next, prev, &back_pts, params, max_level, ws, &mut back);
        for ((r, b), p) in out.iter_mut().zip(&back).zip(points) {
            let (dx, dy) = (b.point.x - p.x, b.point.y - p.y);
            if !b.found || dx * dx + dy * dy > threshold * threshold {
                r.found = false;
            }
        }
        ws.back_pts = back_pts;
        ws.back = back;
    }
}

/// Tracks every point level by level (coarsest first), visiting points in row-major order of their start
/// positions: neighbouring windows share cache lines and each level's images are walked roughly once, top to
/// bottom. Every point's arithmetic is independent of the order, so results do not depend on it.
fn track_many(
    prev: &Pyramid,
    next: &Pyramid,
    points: &[Point2],
    params: &LkParams,
    max_level: usize,
    ws: &mut LkWorkspace,
    out: &mut [LkResult],
) {
    let mut order = std::mem::take(&mut ws.order);
    order.clear();
    order.extend(0..points.len() as u32);
    order.sort_unstable_by(|&a, &b| {
        let (pa, pb) = (points[a as usize], points[b as usize]);
        pa.y.total_cmp(&pb.y).then(pa.x.total_cmp(&pb.x))
    });
    for o in out.iter_mut() {
        *o = LkResult {
            point: Point2::new(0.0, 0.0),
            found: true,
            err: 0.0,
        };
    }
    for level in (0..=max_level).rev() {
        let (li, lj) = (prev.level(level), next.level(level));
        for (k, &i) in order.iter().enumerate() {
            // Fetch the next point's previous-frame window while this one is computed: its rows are a
            // stride apart, which the hardware prefetchers do not follow.
            if let Some(&nx) = order.get(k + 1) {
                let nx = nx as usize;
                prefetch_window(li, points[nx], level, params.win_size, true);
                // ... and its next-frame window at the current estimate (the previous level's, doubled).
                let guess = if level == max_level {
                    points[nx]
                } else {
                    Point2::new(out[nx].point.x * 2.0, out[nx].point.y * 2.0)
                };
                let at_level = if level == max_level { level } else { 0 };
                prefetch_window(lj, guess, at_level, params.win_size, false);
            }
            let i = i as usize;
            track_level(li, lj, points[i], level, max_level, params, ws, &mut out[i]);
        }
    }
    ws.order = order;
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

/// Hints the cache to load the window of `p` (given at base-level scale, scaled to `level`) on `lv`: image
/// rows, and derivative rows when `deriv`.
#[inline]
fn prefetch_window(lv: &Level, p: Point2, level: usize, win: usize, deriv: bool) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        let scale = (1.0 / (1u64 << level) as f64) as f32;
        let half = (win - 1) as f32 * 0.5;
        let (Some(ix), Some(iy)) = (floor_i(p.x * scale - half), floor_i(p.y * scale - half))
        else {
            return;
        };
        if !window_ok(lv, ix, iy, win) {
            return;
        }
        for y in 0..=win {
            let o = lv.index(ix, iy + y as isize);
            // SAFETY: prefetching is a hint and never faults; the addresses lie inside the buffers anyway
            // (`window_ok`).
            unsafe {
                _mm_prefetch::<_MM_HINT_T0>(lv.img.as_ptr().add(o) as *const i8);
                if deriv {
                    let d = lv.deriv.as_ptr().add(2 * o) as *const i8;
                    _mm_prefetch::<_MM_HINT_T0>(d);
                    _mm_prefetch::<_MM_HINT_T0>(d.add(64));
                    _mm_prefetch::<_MM_HINT_T0>(d.add(4 * win));
                }
            }
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (lv, p, level, win, deriv);
}

/// One pyramid level of one point. `st` carries the point's state between levels: `point` = the estimate
/// (on entry: the previous level's, at that level's scale), `found` = OpenCV's status, `err`.
#[allow(clippy::too_many_arguments)]
fn track_level(
    li: &Level,
    lj: &Level,
    p: Point2,
    level: usize,
    max_level: usize,
    params: &LkParams,
    ws: &mut LkWorkspace,
    st: &mut LkResult,
) {
    let win = params.win_size;
    let wstride = LkWorkspace::wstride(win);
    let half = (win - 1) as f32 * 0.5;
    let max_iters = params.max_iters.min(100);
    let eps = params.epsilon.clamp(0.0, 10.0);
    let eps2 = eps * eps;
    let min_eig = params.min_eig_threshold as f32;
    let area = (win * win) as f32;

    let mut status = st.found;
    let mut err = st.err;
    let mut next_pt = st.point;

    // A labelled block: `break 'level` leaves this level early, as OpenCV's `continue` does.
    'level: {
        let scale = (1.0 / (1u64 << level) as f64) as f32;
        let prev_pt = Point2::new(p.x * scale, p.y * scale);
        next_pt = if level == max_level {
            prev_pt
        } else {
            Point2::new(next_pt.x * 2.0, next_pt.y * 2.0)
        };

        let (px, py) = (prev_pt.x - half, prev_pt.y - half);
        let (Some(ipx), Some(ipy)) = (floor_i(px), floor_i(py)) else {
            if level == 0 {
                status = false;
                err = 0.0;
            }
            break 'level;
        };
        if !window_ok(li, ipx, ipy, win) {
            if level == 0 {
                status = false;
                err = 0.0;
            }
            break 'level;
        }
        let (w00, w01, w10, w11) = weights(px - ipx as f32, py - ipy as f32);

        // Step 1: the previous window and its gradient matrix.
        let (a11, a12, a22) = extract_window(li, ipx, ipy, win, wstride, (w00, w01, w10, w11), ws);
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
            break 'level;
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
    *st = LkResult {
        point: next_pt,
        found: status,
        err,
    };
}

/// Defines a kernel `$name` that runs `$sse2` recompiled with AVX2 (`$avx2`, the same 128-bit algorithm with
/// VEX encoding: three-operand instructions, unaligned memory operands) when the CPU has AVX2, `$sse2`
/// otherwise on x86-64, and `$scalar` elsewhere. All three compute the same integers.
macro_rules! simd_kernel {
    ($(#[$doc:meta])* fn $name:ident: $avx2:ident | $sse2:ident | $scalar:ident, ws: $ws:ty => $ret:ty) => {
        $(#[$doc])*
        #[inline]
        fn $name(
            lv: &Level,
            ix: isize,
            iy: isize,
            win: usize,
            wstride: usize,
            w: (i32, i32, i32, i32),
            ws: $ws,
        ) -> $ret {
            #[cfg(target_arch = "x86_64")]
            {
                if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: AVX2 was detected at run time.
                    return unsafe { $avx2(lv, ix, iy, win, wstride, w, ws) };
                }
                // SAFETY: SSE2 is part of the x86-64 baseline, so the target feature is always present.
                unsafe { $sse2(lv, ix, iy, win, wstride, w, ws) }
            }
            #[cfg(not(target_arch = "x86_64"))]
            {
                $scalar(lv, ix, iy, win, wstride, w, ws)
            }
        }

        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2")]
        fn $avx2(
            lv: &Level,
            ix: isize,
            iy: isize,
            win: usize,
            wstride: usize,
            w: (i32, i32, i32, i32),
            ws: $ws,
        ) -> $ret {
            $sse2(lv, ix, iy, win, wstride, w, ws)
        }
    };
}

simd_kernel! {
    /// Cuts the previous-frame window (intensities with 5 fractional bits, interpolated derivatives) into
    /// the workspace and returns the exact gradient-matrix sums `(sum Ix^2, sum Ix Iy, sum Iy^2)`.
    fn extract_window: extract_window_avx2 | extract_window_sse2 | extract_window_scalar,
        ws: &mut LkWorkspace => (i64, i64, i64)
}

#[cfg_attr(target_arch = "x86_64", allow(dead_code))]
fn extract_window_scalar(
    li: &Level,
    ix: isize,
    iy: isize,
    win: usize,
    wstride: usize,
    w: (i32, i32, i32, i32),
    ws: &mut LkWorkspace,
) -> (i64, i64, i64) {
    let (w00, w01, w10, w11) = w;
    let (mut a11, mut a12, mut a22) = (0i64, 0i64, 0i64);
    for y in 0..win {
        let o = li.index(ix, iy + y as isize);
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
    (a11, a12, a22)
}

/// SSE2 version of [`extract_window_scalar`]: the same integer formulas, 8 pixels per step; derivative lanes
/// past the window width are zeroed so the iteration kernel can run whole 8-lane steps.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "sse2")]
#[inline]
fn extract_window_sse2(
    li: &Level,
    ix: isize,
    iy: isize,
    win: usize,
    wstride: usize,
    w: (i32, i32, i32, i32),
    ws: &mut LkWorkspace,
) -> (i64, i64, i64) {
    use std::arch::x86_64::*;
    let pair = |a: i32, b: i32| ((b as u32) << 16 | (a as u32 & 0xffff)) as i32;
    let qw0 = _mm_set1_epi32(pair(w.0, w.1));
    let qw1 = _mm_set1_epi32(pair(w.2, w.3));
    let delta_i = _mm_set1_epi32(1 << (W_BITS - 5 - 1));
    let delta_d = _mm_set1_epi32(1 << (W_BITS - 1));
    let zero = _mm_setzero_si128();
    let lanes = _mm_setr_epi16(0, 1, 2, 3, 4, 5, 6, 7);
    let (mut a11, mut a12, mut a22) = (0i64, 0i64, 0i64);
    // Interpolates 4 pixels of interleaved (Ix, Iy) starting at element `e` of rows d0 / d1 and returns
    // [ix0, ix1, ix2, ix3] and [iy0, iy1, iy2, iy3] as i32.
    #[target_feature(enable = "sse2")]
    #[inline]
    fn deriv4(
        d0: &[i16],
        d1: &[i16],
        e: usize,
        qw0: __m128i,
        qw1: __m128i,
        delta: __m128i,
    ) -> (__m128i, __m128i) {
        // SAFETY: callers pass slices holding at least e + 10 elements; unaligned loads.
        let (a0, b0, a1, b1) = unsafe {
            (
                _mm_loadu_si128(d0.as_ptr().add(e) as *const __m128i),
                _mm_loadu_si128(d0.as_ptr().add(e + 2) as *const __m128i),
                _mm_loadu_si128(d1.as_ptr().add(e) as *const __m128i),
                _mm_loadu_si128(d1.as_ptr().add(e + 2) as *const __m128i),
            )
        };
        // (Ix0 Ix1 Iy0 Iy1 Ix1 Ix2 Iy1 Iy2) . (w00 w01 ...) -> [ix0 iy0 ix1 iy1]
        let lo = _mm_add_epi32(
            _mm_madd_epi16(_mm_unpacklo_epi16(a0, b0), qw0),
            _mm_madd_epi16(_mm_unpacklo_epi16(a1, b1), qw1),
        );
        let hi = _mm_add_epi32(
            _mm_madd_epi16(_mm_unpackhi_epi16(a0, b0), qw0),
            _mm_madd_epi16(_mm_unpackhi_epi16(a1, b1), qw1),
        );
        let lo = _mm_srai_epi32::<W_BITS>(_mm_add_epi32(lo, delta));
        let hi = _mm_srai_epi32::<W_BITS>(_mm_add_epi32(hi, delta));
        // [ix0 ix1 iy0 iy1], [ix2 ix3 iy2 iy3]
        let lo = _mm_shuffle_epi32::<0b11_01_10_00>(lo);
        let hi = _mm_shuffle_epi32::<0b11_01_10_00>(hi);
        (_mm_unpacklo_epi64(lo, hi), _mm_unpackhi_epi64(lo, hi))
    }
    for y in 0..win {
        let o = li.index(ix, iy + y as isize);
        let o1 = o + li.stride;
        let s0 = &li.img[o..o + wstride + 8];
        let s1 = &li.img[o1..o1 + wstride + 8];
        let d0 = &li.deriv[2 * o..2 * o + 2 * wstride + 16];
        let d1 = &li.deriv[2 * o1..2 * o1 + 2 * wstride + 16];
        let row = y * wstride;
        let (mut q11, mut q12, mut q22) = (zero, zero, zero);
        let mut x = 0;
        while x < wstride {
            // Intensities, as in the iteration kernel (s0 / s1 hold at least x + 9 bytes).
            let ival = interp8_sse2(s0, s1, x, qw0, qw1, delta_i);
            // Derivatives of pixels x..x+3 and x+4..x+7.
            let (ix_a, iy_a) = deriv4(d0, d1, 2 * x, qw0, qw1, delta_d);
            let (ix_b, iy_b) = deriv4(d0, d1, 2 * x + 8, qw0, qw1, delta_d);
            let mut gx = _mm_packs_epi32(ix_a, ix_b);
            let mut gy = _mm_packs_epi32(iy_a, iy_b);
            if x + 8 > win {
                let keep = _mm_cmpgt_epi16(_mm_set1_epi16((win - x) as i16), lanes);
                gx = _mm_and_si128(gx, keep);
                gy = _mm_and_si128(gy, keep);
            }
            // SAFETY: the window rows hold wstride elements and x + 8 <= wstride.
            unsafe {
                _mm_storeu_si128(ws.iwin.as_mut_ptr().add(row + x) as *mut __m128i, ival);
                _mm_storeu_si128(ws.ixwin.as_mut_ptr().add(row + x) as *mut __m128i, gx);
                _mm_storeu_si128(ws.iywin.as_mut_ptr().add(row + x) as *mut __m128i, gy);
            }
            q11 = _mm_add_epi32(q11, _mm_madd_epi16(gx, gx));
            q12 = _mm_add_epi32(q12, _mm_madd_epi16(gx, gy));
            q22 = _mm_add_epi32(q22, _mm_madd_epi16(gy, gy));
            x += 8;
        }
        a11 += hsum_epi32(q11) as i64;
        a12 += hsum_epi32(q12) as i64;
        a22 += hsum_epi32(q22) as i64;
    }
    (a11, a12, a22)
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

simd_kernel! {
    /// `b = sum (J(shifted) - I) * (Ix, Iy)` over the window, exact.
    fn mismatch: mismatch_avx2 | mismatch_sse2 | mismatch_scalar, ws: &LkWorkspace => (i64, i64)
}

#[cfg_attr(target_arch = "x86_64", allow(dead_code))]
fn mismatch_scalar(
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

/// SSE2 version of [`mismatch_scalar`] (SSE2 is part of x86-64): 8 window pixels per step, the bilinear
/// interpolation as two `pmaddwd` per row pair exactly as the scalar formula, the window rows padded to a
/// multiple of 8 with zero derivatives so no scalar tail is needed.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "sse2")]
#[inline]
fn mismatch_sse2(
    lj: &Level,
    ix: isize,
    iy: isize,
    win: usize,
    wstride: usize,
    w: (i32, i32, i32, i32),
    ws: &LkWorkspace,
) -> (i64, i64) {
    use std::arch::x86_64::*;
    let pair = |a: i32, b: i32| ((b as u32) << 16 | (a as u32 & 0xffff)) as i32;
    let qw0 = _mm_set1_epi32(pair(w.0, w.1));
    let qw1 = _mm_set1_epi32(pair(w.2, w.3));
    let delta = _mm_set1_epi32(1 << (W_BITS - 5 - 1));
    let (mut b1, mut b2) = (0i64, 0i64);
    for y in 0..win {
        let o = lj.index(ix, iy + y as isize);
        // Each 8-pixel step reads 9 bytes per source row; the last step ends at `wstride + 1`, inside the
        // row's border or the level's end slack.
        let j0 = &lj.img[o..o + wstride + 8];
        let j1 = &lj.img[o + lj.stride..o + lj.stride + wstride + 8];
        let irow = &ws.iwin[y * wstride..(y + 1) * wstride];
        let xrow = &ws.ixwin[y * wstride..(y + 1) * wstride];
        let yrow = &ws.iywin[y * wstride..(y + 1) * wstride];
        let mut acc1 = _mm_setzero_si128();
        let mut acc2 = _mm_setzero_si128();
        let mut x = 0;
        while x < wstride {
            // SAFETY: the window rows hold at least x + 8 i16; unaligned loads.
            let (iv, gx, gy) = unsafe {
                (
                    _mm_loadu_si128(irow.as_ptr().add(x) as *const __m128i),
                    _mm_loadu_si128(xrow.as_ptr().add(x) as *const __m128i),
                    _mm_loadu_si128(yrow.as_ptr().add(x) as *const __m128i),
                )
            };
            let diff = _mm_sub_epi16(interp8_sse2(j0, j1, x, qw0, qw1, delta), iv);
            acc1 = _mm_add_epi32(acc1, _mm_madd_epi16(diff, gx));
            acc2 = _mm_add_epi32(acc2, _mm_madd_epi16(diff, gy));
            x += 8;
        }
        b1 += hsum_epi32(acc1) as i64;
        b2 += hsum_epi32(acc2) as i64;
    }
    (b1, b2)
}

/// Eight window intensities (pixels `x..x + 8`) bilinear from source rows `r0` / `r1`: the weight pairs
/// `qw0` = (w00, w01), `qw1` = (w10, w11) applied to (p[x], p[x + 1]) by `pmaddwd`, rounded to 5 fractional
/// bits (`delta` is half the divisor), packed to i16. The step every SSE2 kernel starts with.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "sse2")]
#[inline]
fn interp8_sse2(
    r0: &[u8],
    r1: &[u8],
    x: usize,
    qw0: std::arch::x86_64::__m128i,
    qw1: std::arch::x86_64::__m128i,
    delta: std::arch::x86_64::__m128i,
) -> std::arch::x86_64::__m128i {
    use std::arch::x86_64::*;
    // The loads at x + 1 read bytes x + 1 ..= x + 8.
    assert!(r0.len() > x + 8 && r1.len() > x + 8);
    // SAFETY: both rows hold at least x + 9 bytes (checked above); unaligned 8-byte loads.
    let (v00, v01, v10, v11) = unsafe {
        (
            _mm_loadl_epi64(r0.as_ptr().add(x) as *const __m128i),
            _mm_loadl_epi64(r0.as_ptr().add(x + 1) as *const __m128i),
            _mm_loadl_epi64(r1.as_ptr().add(x) as *const __m128i),
            _mm_loadl_epi64(r1.as_ptr().add(x + 1) as *const __m128i),
        )
    };
    let zero = _mm_setzero_si128();
    let p0 = _mm_unpacklo_epi8(v00, v01);
    let p1 = _mm_unpacklo_epi8(v10, v11);
    let lo = _mm_add_epi32(
        _mm_madd_epi16(_mm_unpacklo_epi8(p0, zero), qw0),
        _mm_madd_epi16(_mm_unpacklo_epi8(p1, zero), qw1),
    );
    let hi = _mm_add_epi32(
        _mm_madd_epi16(_mm_unpackhi_epi8(p0, zero), qw0),
        _mm_madd_epi16(_mm_unpackhi_epi8(p1, zero), qw1),
    );
    let lo = _mm_srai_epi32::<{ W_BITS - 5 }>(_mm_add_epi32(lo, delta));
    let hi = _mm_srai_epi32::<{ W_BITS - 5 }>(_mm_add_epi32(hi, delta));
    _mm_packs_epi32(lo, hi)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "sse2")]
#[inline]
fn hsum_epi32(v: std::arch::x86_64::__m128i) -> i32 {
    use std::arch::x86_64::*;
    let s = _mm_add_epi32(v, _mm_shuffle_epi32::<0b01_00_11_10>(v));
    let s = _mm_add_epi32(s, _mm_shuffle_epi32::<0b10_11_00_01>(s));
    _mm_cvtsi128_si32(s)
}

simd_kernel! {
    /// `sum |J(shifted) - I|` over the window (5 fractional bits); divided by `32 win^2` it is the error
    /// LK reports.
    fn abs_diff_sum: abs_diff_sum_avx2 | abs_diff_sum_sse2 | abs_diff_sum_scalar, ws: &LkWorkspace => i64
}

#[cfg_attr(target_arch = "x86_64", allow(dead_code))]
fn abs_diff_sum_scalar(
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

/// SSE2 version of [`abs_diff_sum_scalar`]; lanes past the window width are masked out.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "sse2")]
#[inline]
fn abs_diff_sum_sse2(
    lj: &Level,
    ix: isize,
    iy: isize,
    win: usize,
    wstride: usize,
    w: (i32, i32, i32, i32),
    ws: &LkWorkspace,
) -> i64 {
    use std::arch::x86_64::*;
    let pair = |a: i32, b: i32| ((b as u32) << 16 | (a as u32 & 0xffff)) as i32;
    let qw0 = _mm_set1_epi32(pair(w.0, w.1));
    let qw1 = _mm_set1_epi32(pair(w.2, w.3));
    let delta = _mm_set1_epi32(1 << (W_BITS - 5 - 1));
    let zero = _mm_setzero_si128();
    let ones = _mm_set1_epi16(1);
    let lanes = _mm_setr_epi16(0, 1, 2, 3, 4, 5, 6, 7);
    let mut sum = 0i64;
    for y in 0..win {
        let o = lj.index(ix, iy + y as isize);
        let j0 = &lj.img[o..o + wstride + 8];
        let j1 = &lj.img[o + lj.stride..o + lj.stride + wstride + 8];
        let irow = &ws.iwin[y * wstride..(y + 1) * wstride];
        let mut acc = zero;
        let mut x = 0;
        while x < wstride {
            // SAFETY: irow holds at least x + 8 elements; unaligned load.
            let iv = unsafe { _mm_loadu_si128(irow.as_ptr().add(x) as *const __m128i) };
            let d = _mm_sub_epi16(interp8_sse2(j0, j1, x, qw0, qw1, delta), iv);
            let mut a = _mm_max_epi16(d, _mm_sub_epi16(zero, d));
            if x + 8 > win {
                let keep = _mm_cmpgt_epi16(_mm_set1_epi16((win - x) as i16), lanes);
                a = _mm_and_si128(a, keep);
            }
            acc = _mm_add_epi32(acc, _mm_madd_epi16(a, ones));
            x += 8;
        }
        sum += hsum_epi32(acc) as i64;
    }
    sum
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every kernel (scalar and SSE2) must produce the same integers.
    #[test]
    fn simd_kernels_match_scalar() {
        let (w, h) = (97, 71);
        let mut seed = 12345u32;
        let data = (0..w * h)
            .map(|_| {
                seed = seed.wrapping_mul(1664525).wrapping_add(1013904223);
                (seed >> 24) as u8
            })
            .collect();
        let img = crate::flow::GrayImage::from_vec(w, h, data).unwrap();
        let mut pyr = Pyramid::new();
        pyr.build(&img, 0);
        let lv = pyr.level(0);
        for win in [3usize, 7, 13, 21, 31] {
            let wstride = LkWorkspace::wstride(win);
            let (mut a, mut b) = (LkWorkspace::default(), LkWorkspace::default());
            a.prepare(win);
            b.prepare(win);
            for (k, &(ix, iy)) in [
                (0isize, 0isize),
                (5, 7),
                (-3, 2),
                (40, 30),
                (97 - win as isize - 1, 3),
            ]
            .iter()
            .enumerate()
            {
                let wts = weights(0.13 * k as f32, 0.71 - 0.1 * k as f32);
                let sa = extract_window_scalar(lv, ix, iy, win, wstride, wts, &mut a);
                let sb = extract_window(lv, ix, iy, win, wstride, wts, &mut b);
                assert_eq!(sa, sb, "win {win} at ({ix}, {iy})");
                for y in 0..win {
                    let r = y * wstride..y * wstride + win;
                    assert_eq!(a.iwin[r.clone()], b.iwin[r.clone()]);
                    assert_eq!(a.ixwin[r.clone()], b.ixwin[r.clone()]);
                    assert_eq!(a.iywin[r.clone()], b.iywin[r]);
                }
                let m = weights(0.4, 0.25);
                assert_eq!(
                    mismatch_scalar(lv, ix + 1, iy, win, wstride, m, &b),
                    mismatch(lv, ix + 1, iy, win, wstride, m, &b)
                );
                assert_eq!(
                    abs_diff_sum_scalar(lv, ix + 1, iy, win, wstride, m, &b),
                    abs_diff_sum(lv, ix + 1, iy, win, wstride, m, &b)
                );
            }
        }
    }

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
