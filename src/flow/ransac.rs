//! Motion models from point correspondences: RANSAC over minimal samples for translation, similarity, affine
//! or homography models, then a least-squares refinement on the inliers (Gauss-Newton on the reprojection
//! error for homographies). OpenCV's `estimateAffinePartial2D`, `estimateAffine2D` and `findHomography` are
//! the counterparts.

use super::Point2;
use super::transform::Transform;
use nalgebra::{SMatrix, SVector};

/// Which transform family to fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MotionModel {
    /// 2 degrees of freedom; 1 point per sample.
    Translation,
    /// Rotation + uniform scale + translation (OpenCV's `estimateAffinePartial2D`); 2 points per sample.
    Similarity,
    /// 6 degrees of freedom (`estimateAffine2D`); 3 points per sample.
    Affine,
    /// 8 degrees of freedom (`findHomography`); 4 points per sample.
    Homography,
}

impl MotionModel {
    /// Points in a minimal sample.
    pub fn sample_size(self) -> usize {
        match self {
            MotionModel::Translation => 1,
            MotionModel::Similarity => 2,
            MotionModel::Affine => 3,
            MotionModel::Homography => 4,
        }
    }
}

/// RANSAC settings. `Default`: 3 px threshold, at most 2000 iterations, confidence 0.995, refinement on,
/// fixed seed (results are reproducible).
#[derive(Debug, Clone, PartialEq)]
pub struct RansacParams {
    /// Inlier if the transformed source point is within this distance of its match (pixels).
    pub threshold: f64,
    /// Upper bound on iterations.
    pub max_iters: usize,
    /// Stop once a sample free of outliers has been drawn with this probability.
    pub confidence: f64,
    /// Refit on all inliers by least squares (Gauss-Newton on the reprojection error for homographies).
    pub refine: bool,
    /// Seed of the sampler.
    pub seed: u64,
}

impl Default for RansacParams {
    fn default() -> Self {
        RansacParams {
            threshold: 3.0,
            max_iters: 2000,
            confidence: 0.995,
            refine: true,
            seed: 0x6b65_7374_7265_6c21,
        }
    }
}

/// splitmix64: small, fast, good enough to draw RANSAC samples.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        ((self.next() >> 11) as f64 / (1u64 << 53) as f64 * n as f64) as usize % n
    }
}

/// Reusable buffers for [`estimate_motion_into`].
#[derive(Debug, Default, Clone)]
pub struct MotionWorkspace {
    inliers_tmp: Vec<bool>,
}

/// Estimates the transform mapping `src[i]` to `dst[i]` with RANSAC, then refines it on the inliers.
/// Returns the transform and the inlier flags, or `None` with fewer points than a sample needs or no
/// non-degenerate sample.
///
/// ```
/// use kestrel::flow::{Point2, estimate_motion, MotionModel, RansacParams};
/// let src: Vec<Point2> = (0..20).map(|i| Point2::new((i * 7 % 50) as f32, (i * 13 % 40) as f32)).collect();
/// let mut dst: Vec<Point2> = src.iter().map(|p| Point2::new(p.x + 3.0, p.y - 2.0)).collect();
/// dst[5] = Point2::new(0.0, 0.0); // an outlier
/// let (t, inliers) = estimate_motion(&src, &dst, MotionModel::Affine, &RansacParams::default()).unwrap();
/// assert!(!inliers[5] && inliers.iter().filter(|&&b| b).count() == 19);
/// let (x, y) = t.apply(10.0, 10.0);
/// assert!((x - 13.0).abs() < 1e-4 && (y - 8.0).abs() < 1e-4);
/// ```
pub fn estimate_motion(
    src: &[Point2],
    dst: &[Point2],
    model: MotionModel,
    ransac: &RansacParams,
) -> Option<(Transform, Vec<bool>)> {
    let mut inliers = Vec::new();
    let t = estimate_motion_into(
        src,
        dst,
        model,
        ransac,
        &mut MotionWorkspace::default(),
        &mut inliers,
    )?;
    Some((t, inliers))
}

/// [`estimate_motion`] into reused buffers (no allocation once `inliers` has grown to the point count).
pub fn estimate_motion_into(
    src: &[Point2],
    dst: &[Point2],
    model: MotionModel,
    ransac: &RansacParams,
    ws: &mut MotionWorkspace,
    inliers: &mut Vec<bool>,
) -> Option<Transform> {
    let n = src.len().min(dst.len());
    inliers.clear();
    inliers.resize(n, false);
    let m = model.sample_size();
    if n < m {
        return None;
    }
    let thr2 = ransac.threshold * ransac.threshold;
    let mut rng = Rng(ransac.seed);
    let mut best: Option<Transform> = None;
    let mut best_count = 0usize;
    let mut best_cost = f64::INFINITY;
    let mut iters = ransac.max_iters.max(1);
    let mut it = 0;
    let tmp = &mut ws.inliers_tmp;
    tmp.clear();
    tmp.resize(n, false);
    while it < iters {
        it += 1;
        let mut idx = [0usize; 4];
        let mut ok = true;
        for k in 0..m {
            let mut tries = 0;
            loop {
                let c = rng.below(n);
                if !idx[..k].contains(&c) {
                    idx[k] = c;
                    break;
                }
                tries += 1;
                if tries > 100 {
                    ok = false;
                    break;
                }
            }
        }
        if !ok {
            continue;
        }
        let sample = &idx[..m];
        let Some(t) = fit(src, dst, model, Sel::Indices(sample), false) else {
            continue;
        };
        let (count, cost) = score(&t, src, dst, thr2, tmp);
        if count > best_count || (count == best_count && cost < best_cost) {
            best_count = count;
            best_cost = cost;
            best = Some(t);
            inliers.copy_from_slice(tmp);
            // Adaptive iteration count: draws needed for one all-inlier sample with `confidence`.
            let w = count as f64 / n as f64;
            let p_good = w.powi(m as i32);
            let needed = if p_good >= 1.0 {
                0.0
            } else if p_good <= 0.0 {
                f64::INFINITY
            } else {
                (1.0 - ransac.confidence).ln() / (1.0 - p_good).ln()
            };
            if needed.is_finite() {
                iters = iters.min((needed.ceil() as usize).max(1));
            }
        }
    }
    let mut t = best?;
    if ransac.refine {
        // Refit on inliers and re-select until the inlier set stops growing (at most a few rounds).
        for _ in 0..4 {
            if best_count < m {
                break;
            }
            let Some(t2) = fit(src, dst, model, Sel::Mask(inliers), true) else {
                break;
            };
            let (count, _) = score(&t2, src, dst, thr2, tmp);
            if count < best_count {
                break;
            }
            t = t2;
            let changed = tmp != inliers;
            inliers.copy_from_slice(tmp);
            best_count = count;
            if !changed {
                break;
            }
        }
    }
    Some(t)
}

fn score(
    t: &Transform,
    src: &[Point2],
    dst: &[Point2],
    thr2: f64,
    out: &mut [bool],
) -> (usize, f64) {
    let mut count = 0;
    let mut cost = 0.0;
    for ((s, d), o) in src.iter().zip(dst).zip(out.iter_mut()) {
        let (x, y) = t.apply(s.x as f64, s.y as f64);
        let e = (x - d.x as f64).powi(2) + (y - d.y as f64).powi(2);
        // NaN errors (a degenerate projective map) are outliers.
        *o = e <= thr2;
        if *o {
            count += 1;
            cost += e;
        } else {
            cost += thr2;
        }
    }
    (count, cost)
}

/// Which correspondences a fit uses.
#[derive(Clone, Copy)]
enum Sel<'a> {
    Indices(&'a [usize]),
    Mask(&'a [bool]),
}

impl Sel<'_> {
    fn for_each(&self, src: &[Point2], dst: &[Point2], mut f: impl FnMut(f64, f64, f64, f64)) {
        match self {
            Sel::Indices(ix) => {
                for &i in ix.iter() {
                    f(
                        src[i].x as f64,
                        src[i].y as f64,
                        dst[i].x as f64,
                        dst[i].y as f64,
                    );
                }
            }
            Sel::Mask(mask) => {
                for ((s, d), &b) in src.iter().zip(dst).zip(mask.iter()) {
                    if b {
                        f(s.x as f64, s.y as f64, d.x as f64, d.y as f64);
                    }
                }
            }
        }
    }
}

/// A similarity `p -> s (p - c)` that moves the centroid to 0 and the mean distance to sqrt(2) (Hartley).
#[derive(Clone, Copy)]
struct Norm {
    cx: f64,
    cy: f64,
    s: f64,
}

impl Norm {
    fn of(sel: Sel, src: &[Point2], dst: &[Point2], use_dst: bool) -> Option<Norm> {
        let (mut sx, mut sy, mut n) = (0.0, 0.0, 0.0);
        sel.for_each(src, dst, |x, y, u, v| {
            let (px, py) = if use_dst { (u, v) } else { (x, y) };
            sx += px;
            sy += py;
            n += 1.0;
        });
        if n == 0.0 {
            return None;
        }
        let (cx, cy) = (sx / n, sy / n);
        let mut d = 0.0;
        sel.for_each(src, dst, |x, y, u, v| {
            let (px, py) = if use_dst { (u, v) } else { (x, y) };
            d += ((px - cx).powi(2) + (py - cy).powi(2)).sqrt();
        });
        d /= n;
        if d <= 1e-12 {
            return None;
        }
        Some(Norm {
            cx,
            cy,
            s: std::f64::consts::SQRT_2 / d,
        })
    }
    fn apply(&self, x: f64, y: f64) -> (f64, f64) {
        ((x - self.cx) * self.s, (y - self.cy) * self.s)
    }
    fn matrix(&self) -> Transform {
        Transform {
            m: [
                [self.s, 0.0, -self.s * self.cx],
                [0.0, self.s, -self.s * self.cy],
                [0.0, 0.0, 1.0],
            ],
        }
    }
    fn inverse_matrix(&self) -> Transform {
        Transform {
            m: [
                [1.0 / self.s, 0.0, self.cx],
                [0.0, 1.0 / self.s, self.cy],
                [0.0, 0.0, 1.0],
            ],
        }
    }
}

/// Least-squares fit of `model` to the selected correspondences (exact for a minimal sample).
fn fit(
    src: &[Point2],
    dst: &[Point2],
    model: MotionModel,
    sel: Sel,
    refine: bool,
) -> Option<Transform> {
    if model == MotionModel::Translation {
        let (mut dx, mut dy, mut n) = (0.0, 0.0, 0.0);
        sel.for_each(src, dst, |x, y, u, v| {
            dx += u - x;
            dy += v - y;
            n += 1.0;
        });
        return (n > 0.0).then(|| Transform::translation(dx / n, dy / n));
    }
    let ns = Norm::of(sel, src, dst, false)?;
    let nd = Norm::of(sel, src, dst, true).unwrap_or(ns);
    // Fit in normalised coordinates for conditioning, then undo: T = Nd^-1 * Tn * Ns.
    let tn = match model {
        MotionModel::Translation => unreachable!("handled above"),
        MotionModel::Similarity => {
            // x' = a x - b y + tx, y' = b x + a y + ty
            let mut ata = SMatrix::<f64, 4, 4>::zeros();
            let mut atb = SVector::<f64, 4>::zeros();
            sel.for_each(src, dst, |x, y, u, v| {
                let (x, y) = ns.apply(x, y);
                let (u, v) = nd.apply(u, v);
                let r1 = SVector::<f64, 4>::new(x, -y, 1.0, 0.0);
                let r2 = SVector::<f64, 4>::new(y, x, 0.0, 1.0);
                ata += r1 * r1.transpose() + r2 * r2.transpose();
                atb += r1 * u + r2 * v;
            });
            let p = ata.lu().solve(&atb)?;
            Transform {
                m: [[p[0], -p[1], p[2]], [p[1], p[0], p[3]], [0.0, 0.0, 1.0]],
            }
        }
        MotionModel::Affine => {
            let mut ata = SMatrix::<f64, 3, 3>::zeros();
            let mut atu = SVector::<f64, 3>::zeros();
            let mut atv = SVector::<f64, 3>::zeros();
            sel.for_each(src, dst, |x, y, u, v| {
                let (x, y) = ns.apply(x, y);
                let (u, v) = nd.apply(u, v);
                let r = SVector::<f64, 3>::new(x, y, 1.0);
                ata += r * r.transpose();
                atu += r * u;
                atv += r * v;
            });
            if ata.determinant().abs() < 1e-10 {
                return None;
            }
            let lu = ata.lu();
            let a = lu.solve(&atu)?;
            let b = lu.solve(&atv)?;
            Transform {
                m: [[a[0], a[1], a[2]], [b[0], b[1], b[2]], [0.0, 0.0, 1.0]],
            }
        }
        MotionModel::Homography => {
            // DLT: the null vector of sum A_i^T A_i (9x9), each point giving two rows.
            let mut ata = SMatrix::<f64, 9, 9>::zeros();
            sel.for_each(src, dst, |x, y, u, v| {
                let (x, y) = ns.apply(x, y);
                let (u, v) = nd.apply(u, v);
                let r1 = SVector::<f64, 9>::from_column_slice(&[
                    -x,
                    -y,
                    -1.0,
                    0.0,
                    0.0,
                    0.0,
                    u * x,
                    u * y,
                    u,
                ]);
                let r2 = SVector::<f64, 9>::from_column_slice(&[
                    0.0,
                    0.0,
                    0.0,
                    -x,
                    -y,
                    -1.0,
                    v * x,
                    v * y,
                    v,
                ]);
                ata += r1 * r1.transpose() + r2 * r2.transpose();
            });
            let eig = ata.symmetric_eigen();
            let (mut k, mut best) = (0, f64::INFINITY);
            for i in 0..9 {
                if eig.eigenvalues[i] < best {
                    best = eig.eigenvalues[i];
                    k = i;
                }
            }
            let h = eig.eigenvectors.column(k);
            if h[8].abs() < 1e-12 {
                return None;
            }
            let mut t = Transform {
                m: [
                    [h[0] / h[8], h[1] / h[8], h[2] / h[8]],
                    [h[3] / h[8], h[4] / h[8], h[5] / h[8]],
                    [h[6] / h[8], h[7] / h[8], 1.0],
                ],
            };
            if refine {
                t = refine_homography(t, ns, nd, sel, src, dst);
            }
            t
        }
    };
    let t = nd.inverse_matrix().compose(&tn).compose(&ns.matrix());
    if t.m.iter().flatten().all(|v| v.is_finite()) {
        Some(t)
    } else {
        None
    }
}

/// Levenberg-Marquardt on the (normalised) reprojection error, `h33 = 1`.
fn refine_homography(
    mut t: Transform,
    ns: Norm,
    nd: Norm,
    sel: Sel,
    src: &[Point2],
    dst: &[Point2],
) -> Transform {
    let cost_of = |t: &Transform| {
        let mut c = 0.0;
        sel.for_each(src, dst, |x, y, u, v| {
            let (x, y) = ns.apply(x, y);
            let (u, v) = nd.apply(u, v);
            let (px, py) = t.apply(x, y);
            c += (px - u).powi(2) + (py - v).powi(2);
        });
        c
    };
    let mut cost = cost_of(&t);
    let mut lambda = 1e-3;
    for _ in 0..20 {
        let mut jtj = SMatrix::<f64, 8, 8>::zeros();
        let mut jtr = SVector::<f64, 8>::zeros();
        let m = t.m;
        sel.for_each(src, dst, |x, y, u, v| {
            let (x, y) = ns.apply(x, y);
            let (u, v) = nd.apply(u, v);
            let w = m[2][0] * x + m[2][1] * y + 1.0;
            let px = (m[0][0] * x + m[0][1] * y + m[0][2]) / w;
            let py = (m[1][0] * x + m[1][1] * y + m[1][2]) / w;
            let jx = SVector::<f64, 8>::from_column_slice(&[
                x / w,
                y / w,
                1.0 / w,
                0.0,
                0.0,
                0.0,
                -x * px / w,
                -y * px / w,
            ]);
            let jy = SVector::<f64, 8>::from_column_slice(&[
                0.0,
                0.0,
                0.0,
                x / w,
                y / w,
                1.0 / w,
                -x * py / w,
                -y * py / w,
            ]);
            jtj += jx * jx.transpose() + jy * jy.transpose();
            jtr += jx * (px - u) + jy * (py - v);
        });
        let mut improved = false;
        for _ in 0..5 {
            let mut a = jtj;
            for i in 0..8 {
                a[(i, i)] *= 1.0 + lambda;
            }
            let Some(step) = a.cholesky().map(|c| c.solve(&jtr)) else {
                lambda *= 10.0;
                continue;
            };
            let mut cand = t;
            for (i, s) in step.iter().enumerate() {
                cand.m[i / 3][i % 3] -= s;
            }
            let c = cost_of(&cand);
            if c < cost {
                let rel = (cost - c) / cost.max(1e-300);
                t = cand;
                cost = c;
                lambda = (lambda * 0.1).max(1e-12);
                improved = rel > 1e-12;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid() -> Vec<Point2> {
        (0..100)
            .map(|i| Point2::new((i % 10) as f32 * 30.0 + 5.0, (i / 10) as f32 * 25.0 + 3.0))
            .collect()
    }

    #[test]
    fn recovers_exact_models_with_outliers() {
        let truth = [
            (MotionModel::Translation, Transform::translation(4.5, -3.25)),
            (
                MotionModel::Similarity,
                Transform::affine([[0.98, -0.05, 3.0], [0.05, 0.98, -2.0]]),
            ),
            (
                MotionModel::Affine,
                Transform::affine([[1.02, 0.03, -5.0], [-0.01, 0.97, 7.0]]),
            ),
            (
                MotionModel::Homography,
                Transform {
                    m: [[1.01, 0.02, 3.0], [-0.015, 0.99, -4.0], [2e-5, -1e-5, 1.0]],
                },
            ),
        ];
        for (model, t) in truth {
            let src = grid();
            let mut dst: Vec<Point2> = src
                .iter()
                .map(|p| {
                    let (x, y) = t.apply(p.x as f64, p.y as f64);
                    Point2::new(x as f32, y as f32)
                })
                .collect();
            for i in (0..100).step_by(7) {
                dst[i].x += 40.0;
            }
            let (est, inl) = estimate_motion(&src, &dst, model, &RansacParams::default()).unwrap();
            assert_eq!(inl.iter().filter(|&&b| !b).count(), 15, "{model:?}");
            let e = est.corner_error(&t, 300.0, 250.0);
            assert!(e < 1e-3, "{model:?}: corner error {e}");
        }
    }
}
