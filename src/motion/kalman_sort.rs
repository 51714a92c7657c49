//! SORT's Kalman filter: state `[u, v, s, r, u', v', s']` (centre, area, aspect ratio, and the velocities of
//! the first three), measurement `[u, v, s, r]`.
//!
//! Configured exactly as `abewley/sort`'s `KalmanBoxTracker` configures `filterpy.kalman.KalmanFilter(dim_x=7,
//! dim_z=4)`: `F` constant velocity with `dt = 1`, `R = diag(1, 1, 10, 10)`,
//! `P0 = diag(10, 10, 10, 10, 1e4, 1e4, 1e4)`, `Q = diag(1, 1, 1, 1, 0.01, 0.01, 1e-4)`; filterpy's
//! `predict` (`P = F P Fᵀ + Q`) and Joseph-form `update` (`P = (I - KH) P (I - KH)ᵀ + K R Kᵀ`).
//!
//! ```
//! use kestrel::geometry::BBox;
//! use kestrel::motion::SortKalman;
//! let mut kf = SortKalman::new(&BBox::from_xyxy(10.0, 20.0, 30.0, 60.0));
//! kf.predict();
//! kf.update(&BBox::from_xyxy(12.0, 20.0, 32.0, 60.0));
//! let b = kf.bbox();
//! assert!(b.x1 > 10.0 && b.x1 < 12.0);
//! ```
// Small fixed-size matrix algebra reads best as index loops that mirror the formulas.
#![allow(clippy::needless_range_loop)]

use crate::geometry::BBox;

const NX: usize = 7;
const NZ: usize = 4;
const Q_DIAG: [f64; NX] = [1.0, 1.0, 1.0, 1.0, 0.01, 0.01, 1e-4];
const R_DIAG: [f64; NZ] = [1.0, 1.0, 10.0, 10.0];
const P0_DIAG: [f64; NX] = [10.0, 10.0, 10.0, 10.0, 1e4, 1e4, 1e4];

/// SORT's 7-state constant-velocity Kalman filter over `[u, v, s, r]`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SortKalman {
    /// State `[u, v, s, r, u', v', s']`.
    pub x: [f64; NX],
    /// State covariance.
    pub p: [[f64; NX]; NX],
}

/// `[u, v, s, r]` of a box as SORT's `convert_bbox_to_z` computes it (`u = x1 + w / 2`, ...).
#[inline]
pub fn bbox_to_z(b: &BBox) -> [f64; NZ] {
    let w = b.x2 - b.x1;
    let h = b.y2 - b.y1;
    [b.x1 + w / 2.0, b.y1 + h / 2.0, w * h, w / h]
}

impl SortKalman {
    /// A filter initialised on a detection: position from the box, zero velocities, SORT's `P0`.
    pub fn new(bbox: &BBox) -> Self {
        let z = bbox_to_z(bbox);
        let mut x = [0.0; NX];
        x[..NZ].copy_from_slice(&z);
        let mut p = [[0.0; NX]; NX];
        for (i, row) in p.iter_mut().enumerate() {
            row[i] = P0_DIAG[i];
        }
        SortKalman { x, p }
    }

    /// The state's box (`convert_x_to_bbox`: `w = sqrt(s r)`, `h = s / w`); NaN when `s r < 0`.
    #[inline]
    pub fn bbox(&self) -> BBox {
        BBox::from_uvsr(self.x[0], self.x[1], self.x[2], self.x[3])
    }

    /// Time update: `x = F x`, `P = F P Fᵀ + Q`.
    pub fn predict(&mut self) {
        // F adds each of u', v', s' to u, v, s.
        for i in 0..3 {
            self.x[i] += self.x[i + 4];
        }
        let p = &self.p;
        let mut fp = *p;
        for i in 0..3 {
            for j in 0..NX {
                fp[i][j] = p[i][j] + p[i + 4][j];
            }
        }
        let mut fpf = fp;
        for row in fpf.iter_mut() {
            for j in 0..3 {
                row[j] += row[j + 4];
            }
        }
        for (i, row) in fpf.iter_mut().enumerate() {
            row[i] += Q_DIAG[i];
        }
        self.p = fpf;
    }

    /// `KalmanBoxTracker.predict`'s time update (SORT and OC-SORT): an area about to become negative stops
    /// shrinking (its velocity is zeroed), then [`SortKalman::predict`].
    pub fn predict_track(&mut self) {
        if self.x[6] + self.x[2] <= 0.0 {
            self.x[6] *= 0.0;
        }
        self.predict();
    }

    /// Measurement update with a detection box.
    pub fn update(&mut self, bbox: &BBox) {
        self.update_z(&bbox_to_z(bbox));
    }

    /// Measurement update with `z = [u, v, s, r]` (filterpy's `update`, Joseph form).
    pub fn update_z(&mut self, z: &[f64; NZ]) {
        // H selects the first four state components, so P Hᵀ is P's first four columns and H P Hᵀ its
        // top-left block.
        let mut y = [0.0; NZ];
        for k in 0..NZ {
            y[k] = z[k] - self.x[k];
        }
        let mut s = [[0.0; NZ]; NZ];
        for a in 0..NZ {
            for b in 0..NZ {
                s[a][b] = self.p[a][b];
            }
            s[a][a] += R_DIAG[a];
        }
        let si = inverse4(&s);
        // K = P Hᵀ S⁻¹ (7x4)
        let mut k = [[0.0; NZ]; NX];
        for i in 0..NX {
            for b in 0..NZ {
                let mut acc = 0.0;
                for a in 0..NZ {
                    acc += self.p[i][a] * si[a][b];
                }
                k[i][b] = acc;
            }
        }
        for i in 0..NX {
            let mut acc = 0.0;
            for a in 0..NZ {
                acc += k[i][a] * y[a];
            }
            self.x[i] += acc;
        }
        // I - K H: identity minus K in the first four columns.
        let mut ikh = [[0.0; NX]; NX];
        for i in 0..NX {
            ikh[i][i] = 1.0;
            for a in 0..NZ {
                ikh[i][a] -= k[i][a];
            }
        }
        let a = matmul7(&ikh, &self.p);
        let mut p = [[0.0; NX]; NX];
        for i in 0..NX {
            for j in 0..NX {
                let mut acc = 0.0;
                for m in 0..NX {
                    acc += a[i][m] * ikh[j][m];
                }
                // + K R Kᵀ
                let mut krk = 0.0;
                for b in 0..NZ {
                    krk += k[i][b] * R_DIAG[b] * k[j][b];
                }
                p[i][j] = acc + krk;
            }
        }
        self.p = p;
    }
}

fn matmul7(a: &[[f64; NX]; NX], b: &[[f64; NX]; NX]) -> [[f64; NX]; NX] {
    let mut out = [[0.0; NX]; NX];
    for i in 0..NX {
        for j in 0..NX {
            let mut acc = 0.0;
            for m in 0..NX {
                acc += a[i][m] * b[m][j];
            }
            out[i][j] = acc;
        }
    }
    out
}

/// Inverse of a 4x4 matrix by Gauss-Jordan elimination with partial pivoting (what LAPACK's LU-based
/// `numpy.linalg.inv` does, up to rounding). The innovation covariance is symmetric positive definite.
pub(crate) fn inverse4(m: &[[f64; 4]; 4]) -> [[f64; 4]; 4] {
    let mut a = *m;
    let mut inv = [[0.0; 4]; 4];
    for (i, row) in inv.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    for col in 0..4 {
        let mut piv = col;
        for r in col + 1..4 {
            if a[r][col].abs() > a[piv][col].abs() {
                piv = r;
            }
        }
        a.swap(col, piv);
        inv.swap(col, piv);
        let d = a[col][col];
        for c in 0..4 {
            a[col][c] /= d;
            inv[col][c] /= d;
        }
        for r in 0..4 {
            if r != col {
                let f = a[r][col];
                if f != 0.0 {
                    for c in 0..4 {
                        a[r][c] -= f * a[col][c];
                        inv[r][c] -= f * inv[col][c];
                    }
                }
            }
        }
    }
    inv
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn predict_by_hand() {
        // Box 20 x 40 at (10, 20): z = [20, 40, 800, 0.5].
        let mut kf = SortKalman::new(&BBox::from_xyxy(10.0, 20.0, 30.0, 60.0));
        assert_eq!(kf.x, [20.0, 40.0, 800.0, 0.5, 0.0, 0.0, 0.0]);
        kf.x[4] = 2.0;
        kf.x[6] = -10.0;
        kf.predict();
        assert_eq!(kf.x, [22.0, 40.0, 790.0, 0.5, 2.0, 0.0, -10.0]);
        // P = F P0 Fᵀ + Q: position variance 10 + 1e4 + 1, cross term 1e4, velocity 1e4 + 0.01.
        assert_eq!(kf.p[0][0], 10.0 + 1e4 + 1.0);
        assert_eq!(kf.p[0][4], 1e4);
        assert_eq!(kf.p[4][0], 1e4);
        assert_eq!(kf.p[4][4], 1e4 + 0.01);
        assert_eq!(kf.p[3][3], 11.0); // r has no velocity
        assert_eq!(kf.p[6][6], 1e4 + 1e-4);
        assert_eq!(kf.p[0][1], 0.0);
    }

    #[test]
    fn update_by_hand() {
        // From P0 (no predict), u has variance 10, R_u = 1: gain 10/11 on u, and u' is uncorrelated.
        let mut kf = SortKalman::new(&BBox::from_xyxy(10.0, 20.0, 30.0, 60.0));
        kf.update_z(&[31.0, 40.0, 800.0, 0.5]);
        assert!((kf.x[0] - (20.0 + 11.0 * 10.0 / 11.0)).abs() < 1e-12);
        assert_eq!(kf.x[4], 0.0);
        // Joseph form: (1 - K)^2 P + K^2 R = (1/11)^2 * 10 + (10/11)^2 = 10/11.
        assert!((kf.p[0][0] - 10.0 / 11.0).abs() < 1e-12);
        // s: prior variance 10, R = 10 -> gain 1/2 on the first update (residual 0), posterior 5; the
        // second update's gain is 5 / (5 + 10) = 1/3.
        kf.update_z(&[kf.x[0], 40.0, 810.0, 0.5]);
        assert!((kf.x[2] - (800.0 + 10.0 / 3.0)).abs() < 1e-9);
    }

    #[test]
    fn update_after_predict_by_hand() {
        // After one predict, u's variance is 10011 and cov(u, u') = 1e4; the measurement residual 11
        // moves u by 11 * 10011 / 10012 and u' by 11 * 1e4 / 10012.
        let mut kf = SortKalman::new(&BBox::from_xyxy(10.0, 20.0, 30.0, 60.0));
        kf.predict();
        kf.update_z(&[31.0, 40.0, 800.0, 0.5]);
        assert!((kf.x[0] - (20.0 + 11.0 * 10011.0 / 10012.0)).abs() < 1e-9);
        assert!((kf.x[4] - 11.0 * 1e4 / 10012.0).abs() < 1e-9);
    }

    #[test]
    fn inverse_is_inverse() {
        let m = [
            [4.0, 1.0, 0.5, 0.0],
            [1.0, 3.0, 0.0, 0.2],
            [0.5, 0.0, 2.0, 0.1],
            [0.0, 0.2, 0.1, 1.0],
        ];
        let inv = inverse4(&m);
        for i in 0..4 {
            for j in 0..4 {
                let v: f64 = (0..4).map(|k| m[i][k] * inv[k][j]).sum();
                assert!((v - if i == j { 1.0 } else { 0.0 }).abs() < 1e-14);
            }
        }
    }
}
