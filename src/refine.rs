//! Offline refinement of finished tracking results: removal of short tracks, linear interpolation of
//! gaps (ByteTrack's `tools/interpolation.py`), and Gaussian-smoothed interpolation (StrongSORT's
//! `GSI.py`), on MOTChallenge and KITTI result files.
//!
//! A result file is split into tracks (by id; by type and id for KITTI), each a list of boxes with
//! increasing frames. Then, in this order:
//!
//! 1. [`RefineParams::min_len`]: tracks with fewer rows are removed.
//! 2. One of the interpolations ([`Interpolation`]):
//!    - `Linear { max_gap, min_rows }`, ByteTrack's `dti(n_min, n_dti)`: in every track with more than
//!      `min_rows` rows, each gap between consecutive rows with `1 < f_right - f_left < max_gap` is filled,
//!      frame by frame, with `(f - f_left) * (right - left) / (f_right - f_left) + left` on the box
//!      `(x, y, w, h)`;
//!    - `Gsi { interval, tau }`, StrongSORT's `GSInterpolation`: the same filling for every track with
//!      `1 < f_right - f_left < interval` (in GSI's operation order, `left + (right - left) / (f_right -
//!      f_left) * i`), then each box coordinate is replaced by the posterior mean, at the track's own frames,
//!      of a Gaussian-process regression over frame number with a fixed RBF kernel of length scale
//!      `clip(tau * ln(tau³ / n), 1 / tau, tau²)` (n = the track's rows after filling) and noise 1e-10
//!      (scikit-learn's `GaussianProcessRegressor` defaults, `normalize_y` off): `K (K + 1e-10 I)⁻¹ x`,
//!      solved with a Cholesky factorisation as scikit-learn does. Scores become 1, as GSI writes them.
//!
//! Interpolated rows take the score interpolated like the box; KITTI rows take the non-box fields (type,
//! truncation, occlusion, 3-D box) of the row before the gap.
//!
//! ```
//! use kestrel::io::mot::MotRow;
//! use kestrel::refine::{Interpolation, RefineParams, refine_mot};
//! use kestrel::BBox;
//! let row = |f: u32, x: f64| MotRow::result(f, 1, BBox::from_tlwh(x, 0.0, 10.0, 20.0), 0.9);
//! let rows: Vec<MotRow> = (1..=6).map(|f| row(f, f as f64)).chain([row(10, 10.0)]).collect();
//! let p = RefineParams { interpolation: Interpolation::Linear { max_gap: 20, min_rows: 5 }, min_len: 0 };
//! let out = refine_mot(&rows, &p);
//! assert_eq!(out.len(), 10); // frames 7, 8, 9 filled
//! assert_eq!(out[7].bbox.x1, 8.0);
//! ```

// Matrix algebra reads best as index loops that mirror the formulas.
#![allow(clippy::needless_range_loop)]

use crate::geometry::BBox;
use crate::io::kitti::KittiRow;
use crate::io::mot::MotRow;
use std::collections::BTreeMap;

/// Which interpolation [`refine_mot`] / [`refine_kitti`] apply.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Interpolation {
    /// No interpolation.
    None,
    /// ByteTrack's linear interpolation (`dti`): gaps with `1 < frame difference < max_gap` in tracks
    /// with more than `min_rows` rows. ByteTrack's script runs `n_dti = 20`, `n_min = 5`.
    Linear {
        /// Fill a gap when the frame difference of its ends is below this (ByteTrack's `n_dti`).
        max_gap: u32,
        /// Only tracks with more rows than this are filled (ByteTrack's `n_min`).
        min_rows: usize,
    },
    /// StrongSORT's Gaussian-smoothed interpolation (GSI): linear filling of gaps with `1 < frame
    /// difference < interval`, then Gaussian-process smoothing with `tau`. StrongSORT runs 20 and 10.
    Gsi {
        /// Fill a gap when the frame difference of its ends is below this.
        interval: u32,
        /// Smoothing strength: the kernel length scale is `clip(tau * ln(tau³ / n), 1 / tau, tau²)`.
        tau: f64,
    },
}

/// What to refine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefineParams {
    /// Tracks with fewer rows than this are removed first (0: none).
    pub min_len: usize,
    /// The interpolation applied to the remaining tracks.
    pub interpolation: Interpolation,
}

impl Default for RefineParams {
    fn default() -> Self {
        RefineParams {
            min_len: 0,
            interpolation: Interpolation::None,
        }
    }
}

/// One row of a track: frame, box `(x, y, w, h)`, score, and the input row it came from (for the fields
/// refinement does not touch), or the row before the gap it fills.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Point {
    frame: u32,
    tlwh: [f64; 4],
    score: f64,
    source: usize,
}

/// Splits rows into tracks (by `key`), each sorted by frame.
fn tracks_of<K: Ord + Clone>(
    n: usize,
    key: impl Fn(usize) -> K,
    point: impl Fn(usize) -> Point,
) -> BTreeMap<K, Vec<Point>> {
    let mut tracks: BTreeMap<K, Vec<Point>> = BTreeMap::new();
    for i in 0..n {
        tracks.entry(key(i)).or_default().push(point(i));
    }
    for t in tracks.values_mut() {
        t.sort_by_key(|p| p.frame);
    }
    tracks
}

/// Applies `params` to one track's points.
fn refine_track(points: &mut Vec<Point>, params: &RefineParams) {
    match params.interpolation {
        Interpolation::None => {}
        Interpolation::Linear { max_gap, min_rows } => {
            if points.len() > min_rows {
                fill_gaps(points, max_gap, |l, r, k, d| (k * (r - l)) / d + l);
            }
        }
        Interpolation::Gsi { interval, tau } => {
            fill_gaps(points, interval, |l, r, k, d| l + (r - l) / d * k);
            gaussian_smooth(points, tau);
        }
    }
}

/// Inserts a point at every frame strictly inside each gap whose ends differ by more than 1 and less than
/// `limit` frames; `lerp(left, right, k, d)` is one interpolated value, `k` frames after the left end of a
/// gap of `d` frames.
fn fill_gaps(points: &mut Vec<Point>, limit: u32, lerp: impl Fn(f64, f64, f64, f64) -> f64) {
    let n = points.len();
    for i in 1..n {
        let (l, r) = (points[i - 1], points[i]);
        let d = r.frame - l.frame;
        if d > 1 && d < limit {
            for k in 1..d {
                let (kf, df) = (k as f64, d as f64);
                let mut tlwh = [0.0; 4];
                for c in 0..4 {
                    tlwh[c] = lerp(l.tlwh[c], r.tlwh[c], kf, df);
                }
                points.push(Point {
                    frame: l.frame + k,
                    tlwh,
                    score: lerp(l.score, r.score, kf, df),
                    source: l.source,
                });
            }
        }
    }
    points.sort_by_key(|p| p.frame);
}

/// GSI's `GaussianSmooth` on one track: each box coordinate replaced by the GP posterior mean at the
/// track's frames; scores 1.
fn gaussian_smooth(points: &mut [Point], tau: f64) {
    let n = points.len();
    let len_scale = (tau * (tau.powi(3) / n as f64).ln()).clamp(1.0 / tau, tau * tau);
    let t: Vec<f64> = points.iter().map(|p| p.frame as f64).collect();
    let smoother = GpSmoother::new(&t, len_scale, 1e-10);
    let mut y = vec![0.0; n];
    let mut out = vec![0.0; n];
    for c in 0..4 {
        for (v, p) in y.iter_mut().zip(points.iter()) {
            *v = p.tlwh[c];
        }
        smoother.mean(&y, &mut out);
        for (p, &v) in points.iter_mut().zip(&out) {
            p.tlwh[c] = v;
        }
    }
    for p in points.iter_mut() {
        p.score = 1.0;
    }
}

/// The posterior mean of a zero-mean Gaussian process with an RBF kernel (fixed length scale) and
/// observation noise `alpha`, at its own training inputs: `K (K + alpha I)⁻¹ y`, computed as
/// scikit-learn's `GaussianProcessRegressor.fit` / `predict` do (lower Cholesky factor of
/// `K + alpha I`, two triangular solves, then `K` times the weights).
#[derive(Debug, Clone)]
pub struct GpSmoother {
    n: usize,
    /// The kernel at the training inputs, row-major.
    k: Vec<f64>,
    /// Lower Cholesky factor of `K + alpha I`, row-major.
    l: Vec<f64>,
}

impl GpSmoother {
    /// The smoother for inputs `t`, RBF length scale `len_scale`, noise `alpha`.
    pub fn new(t: &[f64], len_scale: f64, alpha: f64) -> GpSmoother {
        let n = t.len();
        // scikit-learn scales the inputs first, then takes squared distances: exp(-0.5 * d²).
        let s: Vec<f64> = t.iter().map(|v| v / len_scale).collect();
        let mut k = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                let d = s[i] - s[j];
                k[i * n + j] = if i == j { 1.0 } else { (-0.5 * (d * d)).exp() };
            }
        }
        let mut l = k.clone();
        for i in 0..n {
            l[i * n + i] += alpha;
        }
        cholesky_lower(&mut l, n);
        GpSmoother { n, k, l }
    }

    /// `out = K (K + alpha I)⁻¹ y`.
    pub fn mean(&self, y: &[f64], out: &mut [f64]) {
        let n = self.n;
        // Forward then backward substitution: L z = y, Lᵀ w = z.
        let mut w = y.to_vec();
        for i in 0..n {
            let mut v = w[i];
            for j in 0..i {
                v -= self.l[i * n + j] * w[j];
            }
            w[i] = v / self.l[i * n + i];
        }
        for i in (0..n).rev() {
            let mut v = w[i];
            for j in i + 1..n {
                v -= self.l[j * n + i] * w[j];
            }
            w[i] = v / self.l[i * n + i];
        }
        for (i, o) in out.iter_mut().enumerate().take(n) {
            *o = self.k[i * n..(i + 1) * n]
                .iter()
                .zip(&w)
                .map(|(a, b)| a * b)
                .sum();
        }
    }
}

/// In-place lower Cholesky factorisation of a symmetric positive-definite `n x n` row-major matrix (the
/// upper triangle is zeroed). A non-positive pivot (a matrix that is not numerically positive definite)
/// is clamped to the smallest positive normal number, so the solve stays finite.
fn cholesky_lower(a: &mut [f64], n: usize) {
    for j in 0..n {
        let mut d = a[j * n + j];
        for k in 0..j {
            d -= a[j * n + k] * a[j * n + k];
        }
        let d = d.max(f64::MIN_POSITIVE).sqrt();
        a[j * n + j] = d;
        for i in j + 1..n {
            let mut v = a[i * n + j];
            for k in 0..j {
                v -= a[i * n + k] * a[j * n + k];
            }
            a[i * n + j] = v / d;
        }
        for k in j + 1..n {
            a[j * n + k] = 0.0;
        }
    }
}

/// Refines MOTChallenge result rows (tracks by id). The result is sorted by frame, then id; rows keep
/// their other columns, interpolated rows take those of the row before the gap.
pub fn refine_mot(rows: &[MotRow], params: &RefineParams) -> Vec<MotRow> {
    let tracks = tracks_of(
        rows.len(),
        |i| rows[i].id,
        |i| Point {
            frame: rows[i].frame,
            tlwh: rows[i].bbox.tlwh(),
            score: rows[i].conf,
            source: i,
        },
    );
    let mut out = Vec::with_capacity(rows.len());
    for (_, mut points) in tracks {
        if points.len() < params.min_len {
            continue;
        }
        refine_track(&mut points, params);
        for p in points {
            let mut r = rows[p.source];
            r.frame = p.frame;
            let [x, y, w, h] = p.tlwh;
            r.bbox = BBox::from_tlwh(x, y, w, h);
            r.conf = p.score;
            out.push(r);
        }
    }
    out.sort_by_key(|r| (r.frame, r.id));
    out
}

/// Refines KITTI tracking rows (tracks by type and id; `DontCare` rows are kept as they are). The result
/// is sorted by frame, then type and id.
pub fn refine_kitti(rows: &[KittiRow], params: &RefineParams) -> Vec<KittiRow> {
    let keep: Vec<usize> = (0..rows.len())
        .filter(|&i| !rows[i].is_dont_care())
        .collect();
    let tracks = tracks_of(
        keep.len(),
        |k| (rows[keep[k]].class.clone(), rows[keep[k]].id),
        |k| {
            let r = &rows[keep[k]];
            Point {
                frame: r.frame,
                tlwh: r.bbox.tlwh(),
                score: r.score.unwrap_or(1.0),
                source: keep[k],
            }
        },
    );
    let mut out: Vec<KittiRow> = rows.iter().filter(|r| r.is_dont_care()).cloned().collect();
    for (_, mut points) in tracks {
        if points.len() < params.min_len {
            continue;
        }
        refine_track(&mut points, params);
        for p in points {
            let mut r = rows[p.source].clone();
            r.frame = p.frame;
            let [x, y, w, h] = p.tlwh;
            r.bbox = BBox::from_tlwh(x, y, w, h);
            r.score = Some(p.score);
            out.push(r);
        }
    }
    out.sort_by(|a, b| (a.frame, &a.class, a.id).cmp(&(b.frame, &b.class, b.id)));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mot(f: u32, id: i64, x: f64) -> MotRow {
        MotRow::result(f, id, BBox::from_tlwh(x, 2.0 * x, 10.0 + x, 20.0), 0.5)
    }

    #[test]
    fn linear_fills_gaps_below_the_limit_in_long_enough_tracks() {
        // Track 1: rows at 1..=6 and 8 and 30 (a gap of 2 filled, one of 22 not); track 2: 3 rows only.
        let mut rows: Vec<MotRow> = (1..=6).map(|f| mot(f, 1, f as f64)).collect();
        rows.push(mot(8, 1, 10.0));
        rows.push(mot(30, 1, 50.0));
        rows.extend([mot(1, 2, 0.0), mot(5, 2, 4.0), mot(6, 2, 4.0)]);
        let p = RefineParams {
            min_len: 0,
            interpolation: Interpolation::Linear {
                max_gap: 20,
                min_rows: 5,
            },
        };
        let out = refine_mot(&rows, &p);
        let f7: Vec<&MotRow> = out.iter().filter(|r| r.frame == 7).collect();
        assert_eq!(f7.len(), 1);
        // Halfway between x = 6 and x = 10.
        assert_eq!(f7[0].bbox.tlwh(), [8.0, 16.0, 18.0, 20.0]);
        assert_eq!(out.len(), rows.len() + 1);
        // min_rows 2: track 2's gap 1 -> 5 is filled too.
        let p2 = RefineParams {
            interpolation: Interpolation::Linear {
                max_gap: 20,
                min_rows: 2,
            },
            ..p
        };
        assert_eq!(refine_mot(&rows, &p2).len(), rows.len() + 4);
        // min_len 4 drops track 2 first.
        let p3 = RefineParams { min_len: 4, ..p2 };
        assert!(refine_mot(&rows, &p3).iter().all(|r| r.id == 1));
    }

    #[test]
    fn gp_mean_against_a_direct_solve() {
        // K (K + a I)^-1 y for 3 points, computed by hand with the inverse of a 3x3 matrix.
        let t = [0.0, 1.0, 3.0];
        let ls = 2.0;
        let a = 0.5;
        let k = |x: f64, y: f64| (-0.5 * ((x - y) / ls).powi(2)).exp();
        let m: Vec<Vec<f64>> = (0..3)
            .map(|i| {
                (0..3)
                    .map(|j| k(t[i], t[j]) + if i == j { a } else { 0.0 })
                    .collect()
            })
            .collect();
        let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
        let cof = |i: usize, j: usize| {
            let r: Vec<usize> = (0..3).filter(|&x| x != j).collect();
            let c: Vec<usize> = (0..3).filter(|&x| x != i).collect();
            let s = if (i + j) % 2 == 0 { 1.0 } else { -1.0 };
            s * (m[r[0]][c[0]] * m[r[1]][c[1]] - m[r[0]][c[1]] * m[r[1]][c[0]])
        };
        let y = [1.0, 4.0, -2.0];
        let w: Vec<f64> = (0..3)
            .map(|i| (0..3).map(|j| cof(i, j) / det * y[j]).sum())
            .collect();
        let expect: Vec<f64> = (0..3)
            .map(|i| (0..3).map(|j| k(t[i], t[j]) * w[j]).sum())
            .collect();
        let mut out = [0.0; 3];
        GpSmoother::new(&t, ls, a).mean(&y, &mut out);
        for i in 0..3 {
            assert!((out[i] - expect[i]).abs() < 1e-12, "{out:?} vs {expect:?}");
        }
    }

    #[test]
    fn gsi_keeps_a_straight_line_and_smooths_a_zigzag() {
        // A box moving 2 px per frame with a 3-frame gap: the GP mean of a line with tiny noise is the
        // line itself (to far below a pixel), and the gap is filled on it.
        let mut rows: Vec<MotRow> = (1..=30)
            .filter(|f| !(10..13).contains(f))
            .map(|f| mot(f, 4, 2.0 * f as f64))
            .collect();
        let p = RefineParams {
            min_len: 0,
            interpolation: Interpolation::Gsi {
                interval: 20,
                tau: 10.0,
            },
        };
        let out = refine_mot(&rows, &p);
        assert_eq!(out.len(), 30);
        for r in &out {
            assert!((r.bbox.x1 - 2.0 * r.frame as f64).abs() < 0.05, "{r:?}");
            assert_eq!(r.conf, 1.0);
        }
        // A +-1 px zigzag of the top edge: pulled towards the line everywhere.
        for r in &mut rows {
            r.bbox.y1 += if r.frame % 2 == 0 { 1.0 } else { -1.0 };
        }
        let out = refine_mot(&rows, &p);
        let dev: Vec<f64> = out
            .iter()
            .map(|r| (r.bbox.y1 - 4.0 * r.frame as f64).abs())
            .collect();
        let mean = dev.iter().sum::<f64>() / dev.len() as f64;
        let worst = dev.iter().fold(0.0, |a: f64, &b| a.max(b));
        assert!(worst < 0.9 && mean < 0.5, "{worst} {mean}");
    }

    #[test]
    fn kitti_tracks_are_keyed_by_type_and_id() {
        let row = |f: u32, id: i64, class: &str, x: f64| {
            KittiRow::from_2d(f, id, class, BBox::new(x, 0.0, x + 10.0, 10.0), 0.8)
        };
        let rows = vec![
            row(0, 1, "Car", 0.0),
            row(2, 1, "Car", 2.0),
            row(0, 1, "Pedestrian", 50.0),
            row(4, 1, "Pedestrian", 54.0),
        ];
        let p = RefineParams {
            min_len: 0,
            interpolation: Interpolation::Linear {
                max_gap: 20,
                min_rows: 1,
            },
        };
        let out = refine_kitti(&rows, &p);
        let got: Vec<(u32, &str, f64)> = out
            .iter()
            .map(|r| (r.frame, r.class.as_str(), r.bbox.x1))
            .collect();
        assert_eq!(
            got,
            vec![
                (0, "Car", 0.0),
                (0, "Pedestrian", 50.0),
                (1, "Car", 1.0),
                (1, "Pedestrian", 51.0),
                (2, "Car", 2.0),
                (2, "Pedestrian", 52.0),
                (3, "Pedestrian", 53.0),
                (4, "Pedestrian", 54.0),
            ]
        );
    }
}
