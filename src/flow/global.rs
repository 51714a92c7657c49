//! Camera-motion compensation as BoT-SORT applies it: [`estimate_camera_motion`] finds the global motion
//! between two frames (corners away from the tracked objects, LK, then [`super::ransac`]'s robust fit), and
//! [`warp_box`], [`warp_xyah_state`] and [`warp_botsort_state`] move boxes and Kalman states by it.
//!
//! Typical use (what BoT-SORT's `GMC` does with sparse flow): detect corners in the previous frame away from
//! the tracked objects, track them with LK, estimate a similarity or affine [`Transform`] with
//! [`estimate_motion`](super::estimate_motion), and warp every track's predicted state with
//! [`warp_xyah_state`] (or [`warp_box`]) before association. [`estimate_camera_motion`] does the first three
//! steps on two pyramids.

use super::Point2;
use super::corners::{CornerParams, CornerWorkspace, corners_masked};
use super::lk::{LkParams, LkResult, LkWorkspace, track_points};
use super::pyramid::Pyramid;
use super::ransac::{MotionModel, MotionWorkspace, RansacParams, estimate_motion_into};
use super::transform::Transform;
use crate::geometry::BBox;

/// Maps a box through `t`: its centre goes through `t`, its width and height are scaled by the local scale of
/// `t` along x and y at the centre (the lengths of the Jacobian's columns). For a translation this is a shift,
/// for a similarity a shift and a uniform scale; the result stays axis-aligned.
///
/// ```
/// use kestrel::{BBox, flow::{Transform, warp_box}};
/// let t = Transform::affine([[2.0, 0.0, 1.0], [0.0, 2.0, 0.0]]);
/// let b = warp_box(&t, &BBox::new(0.0, 0.0, 10.0, 4.0));
/// assert_eq!((b.x1, b.y1, b.x2, b.y2), (1.0, 0.0, 21.0, 8.0));
/// ```
pub fn warp_box(t: &Transform, b: &BBox) -> BBox {
    let (cx, cy) = b.center();
    let (nx, ny) = t.apply(cx, cy);
    let j = t.jacobian(cx, cy);
    let sx = (j[0][0] * j[0][0] + j[1][0] * j[1][0]).sqrt();
    let sy = (j[0][1] * j[0][1] + j[1][1] * j[1][1]).sqrt();
    BBox::from_cxcywh(nx, ny, b.width() * sx, b.height() * sy)
}

/// Camera-motion compensation of an 8-dimensional `(x, y, a, h, vx, vy, va, vh)` Kalman state (SORT /
/// ByteTrack's xyah filter): the centre goes through `t`, velocities through its Jacobian `J` at the centre,
/// the height (and its velocity) is scaled by `sqrt(|det J|)`, the aspect ratio is kept; the covariance
/// becomes `M P M^T` with `M = diag(J, 1, s, J, 1, s)`. Works on plain arrays so any filter can use it.
///
/// ```
/// use kestrel::flow::{Transform, warp_xyah_state};
/// let mut mean = [10.0, 20.0, 0.5, 40.0, 1.0, 0.0, 0.0, 0.0];
/// let mut cov = [[0.0; 8]; 8];
/// for i in 0..8 { cov[i][i] = 1.0; }
/// warp_xyah_state(&Transform::affine([[2.0, 0.0, 5.0], [0.0, 2.0, 0.0]]), &mut mean, &mut cov);
/// assert_eq!(mean, [25.0, 40.0, 0.5, 80.0, 2.0, 0.0, 0.0, 0.0]);
/// assert_eq!((cov[0][0], cov[2][2], cov[3][3]), (4.0, 1.0, 4.0));
/// ```
pub fn warp_xyah_state(t: &Transform, mean: &mut [f64; 8], cov: &mut [[f64; 8]; 8]) {
    let (x, y) = (mean[0], mean[1]);
    let j = t.jacobian(x, y);
    let s = (j[0][0] * j[1][1] - j[0][1] * j[1][0]).abs().sqrt();
    let (nx, ny) = t.apply(x, y);
    let (vx, vy) = (mean[4], mean[5]);
    mean[0] = nx;
    mean[1] = ny;
    mean[3] *= s;
    mean[4] = j[0][0] * vx + j[0][1] * vy;
    mean[5] = j[1][0] * vx + j[1][1] * vy;
    mean[7] *= s;
    let mut m = [[0.0; 8]; 8];
    for base in [0, 4] {
        m[base][base] = j[0][0];
        m[base][base + 1] = j[0][1];
        m[base + 1][base] = j[1][0];
        m[base + 1][base + 1] = j[1][1];
        m[base + 2][base + 2] = 1.0;
        m[base + 3][base + 3] = s;
    }
    transform_cov(&m, cov);
}

/// BoT-SORT's `GMC` application to its `(x, y, w, h, vx, vy, vw, vh)` state, exactly as its `multi_gmc`
/// does: with `R` the 2x2 linear part of the (affine) transform and `tr` its translation,
/// `mean = kron(I4, R) mean`, `mean[0..2] += tr`, `cov = kron(I4, R) cov kron(I4, R)^T`. The projective row of a
/// homography is ignored, as BoT-SORT only produces affine transforms.
pub fn warp_botsort_state(t: &Transform, mean: &mut [f64; 8], cov: &mut [[f64; 8]; 8]) {
    let r = [[t.m[0][0], t.m[0][1]], [t.m[1][0], t.m[1][1]]];
    let mut m = [[0.0; 8]; 8];
    for k in 0..4 {
        let b = 2 * k;
        m[b][b] = r[0][0];
        m[b][b + 1] = r[0][1];
        m[b + 1][b] = r[1][0];
        m[b + 1][b + 1] = r[1][1];
    }
    let old = *mean;
    for i in 0..8 {
        mean[i] = (0..8).map(|k| m[i][k] * old[k]).sum();
    }
    mean[0] += t.m[0][2];
    mean[1] += t.m[1][2];
    transform_cov(&m, cov);
}

fn transform_cov(m: &[[f64; 8]; 8], cov: &mut [[f64; 8]; 8]) {
    let mut tmp = [[0.0; 8]; 8];
    for i in 0..8 {
        for j in 0..8 {
            tmp[i][j] = (0..8).map(|k| m[i][k] * cov[k][j]).sum();
        }
    }
    for i in 0..8 {
        for j in 0..8 {
            cov[i][j] = (0..8).map(|k| tmp[i][k] * m[j][k]).sum();
        }
    }
}

/// Settings of [`estimate_camera_motion`]. `Default` follows BoT-SORT's sparse-flow GMC: up to 1000 corners,
/// quality 0.01, distance 1, block 3, OpenCV's LK defaults, a similarity model.
#[derive(Debug, Clone, PartialEq)]
pub struct CmcParams {
    /// Corner detection in the previous frame.
    pub corners: CornerParams,
    /// Tracking into the next frame.
    pub lk: LkParams,
    /// The transform family.
    pub model: MotionModel,
    /// Robust fitting.
    pub ransac: RansacParams,
    /// Corners are not taken within this fraction of the image size from the edges.
    pub border_fraction: f64,
}

impl Default for CmcParams {
    fn default() -> Self {
        CmcParams {
            corners: CornerParams {
                max_corners: 1000,
                quality_level: 0.01,
                min_distance: 1.0,
                block_size: 3,
                use_harris: false,
                harris_k: 0.04,
            },
            lk: LkParams::default(),
            model: MotionModel::Similarity,
            ransac: RansacParams::default(),
            border_fraction: 0.0,
        }
    }
}

/// Reusable buffers for [`estimate_camera_motion`].
#[derive(Debug, Default, Clone)]
pub struct CmcWorkspace {
    mask: Vec<u8>,
    corners: CornerWorkspace,
    lk: LkWorkspace,
    motion: MotionWorkspace,
    /// Corners found in the previous frame.
    pub src: Vec<Point2>,
    /// Their tracked positions (only the tracked ones, aligned with `src` after the call).
    pub dst: Vec<Point2>,
    results: Vec<LkResult>,
    /// Inlier flags of the last estimate, aligned with `src` / `dst`.
    pub inliers: Vec<bool>,
}

/// Camera motion between two frames: corners of `prev`'s base image outside the `exclude` boxes (the tracked
/// objects, which move on their own), LK into `next`, then [`estimate_motion_into`]. `None` when too few
/// points survive. The pyramids are the ones the tracker built for the frames anyway.
pub fn estimate_camera_motion(
    prev: &Pyramid,
    next: &Pyramid,
    exclude: &[BBox],
    params: &CmcParams,
    ws: &mut CmcWorkspace,
) -> Option<Transform> {
    let img = prev.base();
    let (w, h) = (img.width, img.height);
    ws.mask.clear();
    ws.mask.resize(w * h, 1);
    let bx = (params.border_fraction * w as f64).round() as usize;
    let by = (params.border_fraction * h as f64).round() as usize;
    for y in 0..h {
        let row = &mut ws.mask[y * w..(y + 1) * w];
        if y < by || y + by >= h {
            row.fill(0);
        } else {
            row[..bx.min(w)].fill(0);
            row[w.saturating_sub(bx)..].fill(0);
        }
    }
    for b in exclude {
        let x0 = b.x1.floor().clamp(0.0, w as f64) as usize;
        let x1 = b.x2.ceil().clamp(0.0, w as f64) as usize;
        let y0 = b.y1.floor().clamp(0.0, h as f64) as usize;
        let y1 = b.y2.ceil().clamp(0.0, h as f64) as usize;
        for y in y0..y1 {
            if x0 < x1 {
                ws.mask[y * w + x0..y * w + x1].fill(0);
            }
        }
    }
    corners_masked(
        img,
        &params.corners,
        Some(&ws.mask),
        &mut ws.corners,
        &mut ws.src,
    );
    track_points(prev, next, &ws.src, &params.lk, &mut ws.lk, &mut ws.results);
    ws.dst.clear();
    let mut k = 0;
    for i in 0..ws.src.len() {
        let r = ws.results[i];
        if r.found {
            ws.src[k] = ws.src[i];
            ws.dst.push(r.point);
            k += 1;
        }
    }
    ws.src.truncate(k);
    estimate_motion_into(
        &ws.src,
        &ws.dst,
        params.model,
        &params.ransac,
        &mut ws.motion,
        &mut ws.inliers,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn warp_state_matches_box_warp() {
        let t = Transform::affine([[1.1, 0.0, 3.0], [0.0, 1.1, -2.0]]);
        let b = BBox::from_xyah(50.0, 60.0, 0.5, 80.0);
        let xyah = b.xyah();
        let mut mean = [xyah[0], xyah[1], xyah[2], xyah[3], 0.0, 0.0, 0.0, 0.0];
        let mut cov = [[0.0; 8]; 8];
        warp_xyah_state(&t, &mut mean, &mut cov);
        let wb = warp_box(&t, &b).xyah();
        for k in 0..4 {
            assert!((mean[k] - wb[k]).abs() < 1e-9);
        }
    }

    #[test]
    fn botsort_state_update() {
        let t = Transform::affine([[0.0, -1.0, 10.0], [1.0, 0.0, 0.0]]);
        let mut mean = [1.0, 2.0, 3.0, 4.0, 0.0, 0.0, 0.0, 0.0];
        let mut cov = [[0.0; 8]; 8];
        cov[0][0] = 1.0;
        warp_botsort_state(&t, &mut mean, &mut cov);
        assert_eq!(&mean[..4], &[8.0, 1.0, -4.0, 3.0]);
        assert_eq!((cov[0][0], cov[1][1]), (0.0, 1.0));
    }
}
