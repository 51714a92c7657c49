//! BoT-SORT's Kalman filter: state `[x, y, w, h, x', y', w', h']` (centre, width, height and their
//! velocities), measurement `[x, y, w, h]`, constant velocity with `dt = 1`.
//!
//! The same filter as [`super::XyahKalman`] except that the box is measured by its width instead of its
//! aspect ratio, so every noise term of a horizontal quantity is scaled by the width and every vertical one
//! by the height (`1/20` of it for positions, `1/160` for velocities), as `NirAharon/BoT-SORT`'s
//! `tracker/kalman_filter.py` does. Operation order follows that file and NumPy's evaluation of it (the
//! vectorised `multi_predict`, the Cholesky solve of `update`), so that BoT-SORT's outputs are reproduced.
//!
//! ```
//! use kestrel::motion::XywhKalman;
//! let kf = XywhKalman::new();
//! let mut st = kf.initiate([100.0, 200.0, 40.0, 80.0]);
//! // standard deviation of x: 2 * 40 / 20 = 4; of y: 2 * 80 / 20 = 8
//! assert_eq!((st.cov[0][0], st.cov[1][1]), (16.0, 64.0));
//! kf.predict(&mut st);
//! kf.update(&mut st, &[104.0, 200.0, 40.0, 80.0]);
//! assert!(st.mean[0] > 100.0 && st.mean[0] < 104.0);
//! assert_eq!(st.tlwh(), [st.mean[0] - 20.0, st.mean[1] - 40.0, st.mean[2], st.mean[3]]);
//! ```
// Small fixed-size matrix algebra reads best as index loops that mirror the formulas.
#![allow(clippy::needless_range_loop)]

use super::kalman_xyah::{cho_solve4, cholesky4};

/// Mean and covariance of one track's `[x, y, w, h, x', y', w', h']` state.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct XywhState {
    /// State mean.
    pub mean: [f64; 8],
    /// State covariance.
    pub cov: [[f64; 8]; 8],
}

impl XywhState {
    /// The state's box as `[left, top, width, height]` (BoT-SORT's `STrack.tlwh`).
    #[inline]
    pub fn tlwh(&self) -> [f64; 4] {
        let [x, y, w, h] = [self.mean[0], self.mean[1], self.mean[2], self.mean[3]];
        [x - w / 2.0, y - h / 2.0, w, h]
    }
}

/// The size-scaled constant-velocity filter (stateless: the state lives in [`XywhState`]).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct XywhKalman {
    /// Position noise as a fraction of the width / height (1/20).
    pub std_weight_position: f64,
    /// Velocity noise as a fraction of the width / height (1/160).
    pub std_weight_velocity: f64,
}

impl Default for XywhKalman {
    fn default() -> Self {
        Self::new()
    }
}

impl XywhKalman {
    /// The filter with BoT-SORT's weights.
    pub fn new() -> Self {
        XywhKalman {
            std_weight_position: 1.0 / 20.0,
            std_weight_velocity: 1.0 / 160.0,
        }
    }

    /// `[wp w, wp h, wp w, wp h]` for weight `wp` and the size `(w, h)`.
    #[inline]
    fn scaled(weight: f64, w: f64, h: f64) -> [f64; 4] {
        [weight * w, weight * h, weight * w, weight * h]
    }

    /// A new track's state from its first measurement `[x, y, w, h]`: zero velocity, standard deviations
    /// `2 wp (w, h, w, h)` for the positions and `10 wv (w, h, w, h)` for the velocities.
    pub fn initiate(&self, z: [f64; 4]) -> XywhState {
        let p = Self::scaled(2.0 * self.std_weight_position, z[2], z[3]);
        let v = Self::scaled(10.0 * self.std_weight_velocity, z[2], z[3]);
        let mut cov = [[0.0; 8]; 8];
        for i in 0..4 {
            cov[i][i] = p[i] * p[i];
            cov[i + 4][i + 4] = v[i] * v[i];
        }
        let mut mean = [0.0; 8];
        mean[..4].copy_from_slice(&z);
        XywhState { mean, cov }
    }

    /// Time update: `mean = F mean`, `cov = F cov Fᵀ + Q(w, h)` with `Q`'s standard deviations
    /// `wp (w, h, w, h)`, `wv (w, h, w, h)` of the state before the step.
    pub fn predict(&self, st: &mut XywhState) {
        let (w, h) = (st.mean[2], st.mean[3]);
        let p = Self::scaled(self.std_weight_position, w, h);
        let v = Self::scaled(self.std_weight_velocity, w, h);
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
        for i in 0..4 {
            c[i][i] += p[i] * p[i];
            c[i + 4][i + 4] += v[i] * v[i];
        }
    }

    /// Projection to measurement space: `(H mean, H cov Hᵀ + R(w, h))`, `R` with standard deviations
    /// `wp (w, h, w, h)`.
    pub fn project(&self, st: &XywhState) -> ([f64; 4], [[f64; 4]; 4]) {
        self.project_scaled(st, 1.0)
    }

    /// [`XywhKalman::project`] with the measurement noise `R` multiplied by `scale` (1 leaves every value
    /// as it is).
    pub fn project_scaled(&self, st: &XywhState, scale: f64) -> ([f64; 4], [[f64; 4]; 4]) {
        let std = Self::scaled(self.std_weight_position, st.mean[2], st.mean[3]);
        let mut mean = [0.0; 4];
        mean.copy_from_slice(&st.mean[..4]);
        let mut cov = [[0.0; 4]; 4];
        for i in 0..4 {
            cov[i].copy_from_slice(&st.cov[i][..4]);
            cov[i][i] += scale * (std[i] * std[i]);
        }
        (mean, cov)
    }

    /// Measurement update with `z = [x, y, w, h]`.
    pub fn update(&self, st: &mut XywhState, z: &[f64; 4]) {
        self.update_scaled(st, z, 1.0);
    }

    /// Measurement update with the measurement noise scaled by `scale` (StrongSORT's NSA update is
    /// `scale = 1 - confidence`).
    pub fn update_scaled(&self, st: &mut XywhState, z: &[f64; 4], scale: f64) {
        let (pmean, pcov) = self.project_scaled(st, scale);
        correct(&mut st.mean, &mut st.cov, &pmean, &pcov, z);
    }
}

/// The Kalman correction of an 8-state filter measuring its first four components, given the projection
/// `(pmean, pcov)` of the state and the measurement `z`: the gain `K = cov Hᵀ S⁻¹` from the Cholesky factor
/// of `S = pcov` (`scipy.linalg.cho_solve`), `mean += K (z - pmean)`, `cov -= K S Kᵀ` (NumPy's `multi_dot`
/// order for these shapes).
pub(crate) fn correct(
    mean: &mut [f64; 8],
    cov: &mut [[f64; 8]; 8],
    pmean: &[f64; 4],
    pcov: &[[f64; 4]; 4],
    z: &[f64; 4],
) {
    let l = cholesky4(pcov);
    // Kᵀ solved column by column of the 4 x 8 right side (cov Hᵀ)ᵀ.
    let mut kt = [[0.0; 8]; 4];
    for i in 0..8 {
        let b = [cov[i][0], cov[i][1], cov[i][2], cov[i][3]];
        let x = cho_solve4(&l, &b);
        for k in 0..4 {
            kt[k][i] = x[k];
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
        mean[i] += acc;
    }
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
            cov[i][j] -= acc;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::XyahKalman;

    #[test]
    fn initiate_and_predict_by_hand() {
        let kf = XywhKalman::new();
        let mut st = kf.initiate([100.0, 200.0, 40.0, 80.0]);
        // Positions: 2 / 20 of (40, 80, 40, 80) = (4, 8, 4, 8); velocities 10 / 160 of them = (2.5, 5, ...).
        assert_eq!(
            [st.cov[0][0], st.cov[1][1], st.cov[2][2], st.cov[3][3]],
            [16.0, 64.0, 16.0, 64.0]
        );
        assert_eq!(
            [st.cov[4][4], st.cov[5][5], st.cov[6][6], st.cov[7][7]],
            [6.25, 25.0, 6.25, 25.0]
        );
        st.mean[4] = 3.0;
        st.mean[7] = -1.0;
        kf.predict(&mut st);
        assert_eq!((st.mean[0], st.mean[3]), (103.0, 79.0));
        // x: 16 + 6.25 + (40 / 20)^2 = 26.25; h: 64 + 25 + 4^2 = 105; cov(x, x') = 6.25;
        // x': 6.25 + (40 / 160)^2 = 6.3125 (noise from the state before the step).
        assert_eq!((st.cov[0][0], st.cov[3][3]), (26.25, 105.0));
        assert_eq!((st.cov[0][4], st.cov[4][4]), (6.25, 6.3125));
        assert_eq!(st.cov[0][1], 0.0);
    }

    #[test]
    fn update_by_hand() {
        let kf = XywhKalman::new();
        let mut st = kf.initiate([100.0, 200.0, 40.0, 80.0]);
        // Projected x variance 16 + (40 / 20)^2 = 20: gain 16 / 20 = 0.8.
        kf.update(&mut st, &[110.0, 200.0, 40.0, 80.0]);
        assert!((st.mean[0] - 108.0).abs() < 1e-12);
        // Posterior 16 - 0.8 * 20 * 0.8 = 3.2.
        assert!((st.cov[0][0] - 3.2).abs() < 1e-12);
        assert_eq!(st.mean[4], 0.0);
    }

    /// The correction is the one the xyah filter applies: on a state and projection they share, both give
    /// the same bits.
    #[test]
    fn correction_equals_the_xyah_filters() {
        let xyah = XyahKalman::new();
        let mut a = xyah.initiate([100.0, 200.0, 0.5, 80.0]);
        xyah.predict(&mut a);
        let (pm, pc) = xyah.project(&a);
        let (mut mean, mut cov) = (a.mean, a.cov);
        let z = [103.0, 198.0, 0.52, 83.0];
        correct(&mut mean, &mut cov, &pm, &pc, &z);
        xyah.update(&mut a, &z);
        assert_eq!((mean, cov), (a.mean, a.cov));
    }
}
