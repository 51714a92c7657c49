//! The DeepSORT / ByteTrack Kalman filter: state `[x, y, a, h, x', y', a', h']` (centre, aspect ratio w/h,
//! height and their velocities), measurement `[x, y, a, h]`, constant velocity with `dt = 1`.
//!
//! Process and measurement noise are scaled by the current height (`1/20` of it for positions, `1/160` for
//! velocities; fixed `1e-2` / `1e-5` / `1e-1` for the aspect ratio), as in `deep_sort/kalman_filter.py` and
//! ByteTrack's copy of it. The update solves with the Cholesky factor of the projected covariance
//! (`scipy.linalg.cho_factor` / `cho_solve`), like the reference.
//!
//! ```
//! use kestrel::motion::{XyahKalman, CHI2INV95};
//! let kf = XyahKalman::new();
//! let mut st = kf.initiate([100.0, 200.0, 0.5, 80.0]);
//! kf.predict(&mut st);
//! // a measurement near the prediction passes the 95 % gate on all four dimensions
//! let d2 = kf.gating_distance(&st, &[101.0, 201.0, 0.5, 81.0], false);
//! assert!(d2 < CHI2INV95[4]);
//! kf.update(&mut st, &[101.0, 201.0, 0.5, 81.0]);
//! assert!(st.mean[0] > 100.0 && st.mean[0] < 101.0);
//! ```
// Small fixed-size matrix algebra reads best as index loops that mirror the formulas.
#![allow(clippy::needless_range_loop)]

/// 0.95 quantile of the chi-square distribution with `N` degrees of freedom, `CHI2INV95[N]` for
/// `N = 1..=9` (index 0 unused): the Mahalanobis gate of DeepSORT (`chi2inv95` in its source).
pub const CHI2INV95: [f64; 10] = [
    f64::NAN,
    3.8415,
    5.9915,
    7.8147,
    9.4877,
    11.070,
    12.592,
    14.067,
    15.507,
    16.919,
];

/// Mean and covariance of one track's `[x, y, a, h, x', y', a', h']` state.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct XyahState {
    /// State mean.
    pub mean: [f64; 8],
    /// State covariance.
    pub cov: [[f64; 8]; 8],
}

impl XyahState {
    /// The state's box as `[left, top, width, height]` (ByteTrack's `STrack.tlwh`).
    #[inline]
    pub fn tlwh(&self) -> [f64; 4] {
        let w = self.mean[2] * self.mean[3];
        let h = self.mean[3];
        [self.mean[0] - w / 2.0, self.mean[1] - h / 2.0, w, h]
    }
}

/// The height-scaled constant-velocity filter (stateless: the state lives in [`XyahState`]).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct XyahKalman {
    /// Position noise as a fraction of the height (1/20).
    pub std_weight_position: f64,
    /// Velocity noise as a fraction of the height (1/160).
    pub std_weight_velocity: f64,
}

impl Default for XyahKalman {
    fn default() -> Self {
        Self::new()
    }
}

impl XyahKalman {
    /// The filter with DeepSORT's weights.
    pub fn new() -> Self {
        XyahKalman {
            std_weight_position: 1.0 / 20.0,
            std_weight_velocity: 1.0 / 160.0,
        }
    }

    /// A new track's state from its first measurement `[x, y, a, h]`: zero velocity, standard deviations
    /// `2 wp h, 2 wp h, 1e-2, 2 wp h` for positions and `10 wv h, 10 wv h, 1e-5, 10 wv h` for velocities.
    pub fn initiate(&self, z: [f64; 4]) -> XyahState {
        let h = z[3];
        let p = 2.0 * self.std_weight_position * h;
        let v = 10.0 * self.std_weight_velocity * h;
        let std = [p, p, 1e-2, p, v, v, 1e-5, v];
        let mut cov = [[0.0; 8]; 8];
        for i in 0..8 {
            cov[i][i] = std[i] * std[i];
        }
        let mut mean = [0.0; 8];
        mean[..4].copy_from_slice(&z);
        XyahState { mean, cov }
    }

    /// Time update: `mean = F mean`, `cov = F cov Fᵀ + Q(h)`.
    pub fn predict(&self, st: &mut XyahState) {
        let h = st.mean[3];
        let p = self.std_weight_position * h;
        let v = self.std_weight_velocity * h;
        let std = [p, p, 1e-2, p, v, v, 1e-5, v];
        for i in 0..4 {
            st.mean[i] += st.mean[i + 4];
        }
        // F = [[I, I], [0, I]]: F cov adds row i+4 to row i, (F cov) Fᵀ adds column j+4 to column j.
        let c = &mut st.cov;
        for i in 0..4 {
            for j in 0..8 {
                c[i][j] += c[i + 4][j];
            }
        }
        for row in c.iter_mut() {
            for j in 0..4 {
                row[j] += row[j + 4];
            }
        }
        for i in 0..8 {
            c[i][i] += std[i] * std[i];
        }
    }

    /// Projection to measurement space: `(H mean, H cov Hᵀ + R(h))`, `R` with standard deviations
    /// `wp h, wp h, 1e-1, wp h`.
    pub fn project(&self, st: &XyahState) -> ([f64; 4], [[f64; 4]; 4]) {
        self.project_scaled(st, 1.0)
    }

    /// [`XyahKalman::project`] with the measurement standard deviations multiplied by `scale`
    /// (StrongSORT's noise-scale-adaptive filter passes `1 - confidence`; 1 is the plain projection).
    pub fn project_scaled(&self, st: &XyahState, scale: f64) -> ([f64; 4], [[f64; 4]; 4]) {
        let h = st.mean[3];
        let p = self.std_weight_position * h;
        let std = [scale * p, scale * p, scale * 1e-1, scale * p];
        let mut mean = [0.0; 4];
        mean.copy_from_slice(&st.mean[..4]);
        let mut cov = [[0.0; 4]; 4];
        for i in 0..4 {
            cov[i].copy_from_slice(&st.cov[i][..4]);
            cov[i][i] += std[i] * std[i];
        }
        (mean, cov)
    }

    /// Measurement update with `z = [x, y, a, h]`.
    pub fn update(&self, st: &mut XyahState, z: &[f64; 4]) {
        self.update_scaled(st, z, 1.0);
    }

    /// Measurement update with the measurement noise scaled as in [`XyahKalman::project_scaled`]:
    /// StrongSORT's NSA Kalman update is `update_scaled(st, z, 1 - confidence)`.
    pub fn update_scaled(&self, st: &mut XyahState, z: &[f64; 4], scale: f64) {
        let (pmean, pcov) = self.project_scaled(st, scale);
        let l = cholesky4(&pcov);
        // Kalman gain K = cov Hᵀ S⁻¹, solved as S Kᵀ = (cov Hᵀ)ᵀ column by column of the 4 x 8 right side.
        let mut kt = [[0.0; 8]; 4];
        for i in 0..8 {
            let b = [st.cov[i][0], st.cov[i][1], st.cov[i][2], st.cov[i][3]];
            let xcol = cho_solve4(&l, &b);
            for k in 0..4 {
                kt[k][i] = xcol[k];
            }
        }
        let mut innov = [0.0; 4];
        for k in 0..4 {
            innov[k] = z[k] - pmean[k];
        }
        for i in 0..8 {
            let mut acc = 0.0;
            for k in 0..4 {
                acc += innov[k] * kt[k][i];
            }
            st.mean[i] += acc;
        }
        // cov -= K (S Kᵀ)  (numpy's multi_dot order for these shapes)
        let mut skt = [[0.0; 8]; 4];
        for a in 0..4 {
            for j in 0..8 {
                let mut acc = 0.0;
                for b in 0..4 {
                    acc += pcov[a][b] * kt[b][j];
                }
                skt[a][j] = acc;
            }
        }
        for i in 0..8 {
            for j in 0..8 {
                let mut acc = 0.0;
                for a in 0..4 {
                    acc += kt[a][i] * skt[a][j];
                }
                st.cov[i][j] -= acc;
            }
        }
    }

    /// Squared Mahalanobis distance between the state's projection and a measurement `[x, y, a, h]`; with
    /// `only_position`, on `(x, y)` alone. Compare with [`CHI2INV95`]`[4]` (or `[2]`).
    pub fn gating_distance(&self, st: &XyahState, z: &[f64; 4], only_position: bool) -> f64 {
        let (mean, cov) = self.project(st);
        if only_position {
            // 2x2 Cholesky.
            let l00 = cov[0][0].sqrt();
            let l10 = cov[1][0] / l00;
            let l11 = (cov[1][1] - l10 * l10).sqrt();
            let d0 = z[0] - mean[0];
            let d1 = z[1] - mean[1];
            let y0 = d0 / l00;
            let y1 = (d1 - l10 * y0) / l11;
            return y0 * y0 + y1 * y1;
        }
        XyahGate {
            mean,
            l: cholesky4(&cov),
        }
        .distance(z)
    }

    /// The full (4-d) [`XyahKalman::gating_distance`] of one state to many measurements: the projection
    /// and its Cholesky factor made once (DeepSORT gates every detection against each track).
    pub fn gate(&self, st: &XyahState) -> XyahGate {
        let (mean, cov) = self.project(st);
        XyahGate {
            mean,
            l: cholesky4(&cov),
        }
    }
}

/// A state's projection and the Cholesky factor of its covariance ([`XyahKalman::gate`]).
#[derive(Debug, Clone, Copy)]
pub struct XyahGate {
    mean: [f64; 4],
    l: [[f64; 4]; 4],
}

impl XyahGate {
    /// The squared Mahalanobis distance of `z`: the same value as `gating_distance(st, z, false)`.
    #[inline]
    pub fn distance(&self, z: &[f64; 4]) -> f64 {
        let mut d = [0.0; 4];
        for k in 0..4 {
            d[k] = z[k] - self.mean[k];
        }
        let y = forward4(&self.l, &d);
        y.iter().map(|v| v * v).sum()
    }
}

/// Lower Cholesky factor of a symmetric positive definite 4x4 matrix.
pub(super) fn cholesky4(a: &[[f64; 4]; 4]) -> [[f64; 4]; 4] {
    let mut l = [[0.0; 4]; 4];
    for j in 0..4 {
        let mut s = a[j][j];
        for k in 0..j {
            s -= l[j][k] * l[j][k];
        }
        let d = s.sqrt();
        l[j][j] = d;
        for i in j + 1..4 {
            let mut s = a[i][j];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            l[i][j] = s / d;
        }
    }
    l
}

fn forward4(l: &[[f64; 4]; 4], b: &[f64; 4]) -> [f64; 4] {
    let mut y = [0.0; 4];
    for i in 0..4 {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i][k] * y[k];
        }
        y[i] = s / l[i][i];
    }
    y
}

/// Solves `L Lᵀ x = b`.
pub(super) fn cho_solve4(l: &[[f64; 4]; 4], b: &[f64; 4]) -> [f64; 4] {
    let y = forward4(l, b);
    let mut x = [0.0; 4];
    for i in (0..4).rev() {
        let mut s = y[i];
        for k in i + 1..4 {
            s -= l[k][i] * x[k];
        }
        x[i] = s / l[i][i];
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn initiate_and_predict_by_hand() {
        let kf = XyahKalman::new();
        let mut st = kf.initiate([100.0, 200.0, 0.5, 80.0]);
        // std position = 2 * 80 / 20 = 8 -> 64; velocity = 10 * 80 / 160 = 5 -> 25.
        assert_eq!(st.cov[0][0], 64.0);
        assert_eq!(st.cov[2][2], 1e-4);
        assert_eq!(st.cov[4][4], 25.0);
        assert!((st.cov[6][6] - 1e-10).abs() < 1e-24);
        st.mean[4] = 3.0;
        kf.predict(&mut st);
        assert_eq!(st.mean[0], 103.0);
        // x: 64 + 25 + (80/20)^2 = 105; cov(x, x') = 25; x': 25 + (80/160)^2 = 25.25.
        assert_eq!(st.cov[0][0], 105.0);
        assert_eq!(st.cov[0][4], 25.0);
        assert_eq!(st.cov[4][4], 25.25);
        assert_eq!(st.cov[0][1], 0.0);
    }

    #[test]
    fn update_by_hand() {
        let kf = XyahKalman::new();
        let mut st = kf.initiate([100.0, 200.0, 0.5, 80.0]);
        // Projected x variance 64 + (80/20)^2 = 80: gain 64/80 = 0.8 on x, and x' uncorrelated.
        kf.update(&mut st, &[110.0, 200.0, 0.5, 80.0]);
        assert!((st.mean[0] - 108.0).abs() < 1e-12);
        assert_eq!(st.mean[4], 0.0);
        // Posterior variance 64 - 0.8 * 80 * 0.8 = 12.8.
        assert!((st.cov[0][0] - 12.8).abs() < 1e-12);
    }

    #[test]
    fn gating_by_hand() {
        let kf = XyahKalman::new();
        let st = kf.initiate([100.0, 200.0, 0.5, 80.0]);
        // Projected variance of x and y is 80 and they are independent: d2 = (dx^2 + dy^2) / 80.
        let d2 = kf.gating_distance(&st, &[104.0, 208.0, 0.5, 80.0], true);
        assert!((d2 - 80.0 / 80.0).abs() < 1e-12);
        let d4 = kf.gating_distance(&st, &[104.0, 208.0, 0.5, 80.0], false);
        assert!((d4 - 1.0).abs() < 1e-12);
        assert_eq!(CHI2INV95[4], 9.4877);
    }
}
