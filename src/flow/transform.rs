//! Planar transforms between two frames (translation, similarity, affine, homography): the [`Transform`] that
//! [`super::ransac`] estimates and [`super::global`] applies to boxes and Kalman states, and [`warp_gray`],
//! which applies one to an image (known camera motions for tests and synthetic data).

use super::gray::GrayImage;
use nalgebra::SMatrix;

/// A planar projective transform `(x', y', w')^T = m (x, y, 1)^T`, point = `(x'/w', y'/w')`.
/// Translation, similarity and affine transforms have `m[2] = [0, 0, 1]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transform {
    /// Row-major 3x3 matrix.
    pub m: [[f64; 3]; 3],
}

impl Default for Transform {
    fn default() -> Self {
        Self::identity()
    }
}

impl Transform {
    /// The identity.
    pub fn identity() -> Self {
        Transform {
            m: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        }
    }

    /// A translation by (dx, dy).
    pub fn translation(dx: f64, dy: f64) -> Self {
        Transform {
            m: [[1.0, 0.0, dx], [0.0, 1.0, dy], [0.0, 0.0, 1.0]],
        }
    }

    /// An affine transform from OpenCV's 2x3 layout `[[a, b, tx], [c, d, ty]]`.
    pub fn affine(m: [[f64; 3]; 2]) -> Self {
        Transform {
            m: [m[0], m[1], [0.0, 0.0, 1.0]],
        }
    }

    /// Maps a point.
    ///
    /// ```
    /// use kestrel::flow::Transform;
    /// let t = Transform::translation(2.0, -1.0);
    /// assert_eq!(t.apply(1.0, 1.0), (3.0, 0.0));
    /// ```
    pub fn apply(&self, x: f64, y: f64) -> (f64, f64) {
        let m = &self.m;
        let w = m[2][0] * x + m[2][1] * y + m[2][2];
        (
            (m[0][0] * x + m[0][1] * y + m[0][2]) / w,
            (m[1][0] * x + m[1][1] * y + m[1][2]) / w,
        )
    }

    /// The derivative of [`Transform::apply`] at (x, y): `[[dx'/dx, dx'/dy], [dy'/dx, dy'/dy]]`.
    pub fn jacobian(&self, x: f64, y: f64) -> [[f64; 2]; 2] {
        let m = &self.m;
        let w = m[2][0] * x + m[2][1] * y + m[2][2];
        let (px, py) = self.apply(x, y);
        [
            [(m[0][0] - px * m[2][0]) / w, (m[0][1] - px * m[2][1]) / w],
            [(m[1][0] - py * m[2][0]) / w, (m[1][1] - py * m[2][1]) / w],
        ]
    }

    /// `self` after `first` (maps p to `self(first(p))`).
    pub fn compose(&self, first: &Transform) -> Transform {
        let mut m = [[0.0; 3]; 3];
        for (i, row) in m.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = (0..3).map(|k| self.m[i][k] * first.m[k][j]).sum();
            }
        }
        Transform { m }
    }

    /// The inverse, or `None` when singular.
    pub fn inverse(&self) -> Option<Transform> {
        let a = SMatrix::<f64, 3, 3>::from_fn(|i, j| self.m[i][j]);
        let inv = a.try_inverse()?;
        Some(Transform {
            m: std::array::from_fn(|i| std::array::from_fn(|j| inv[(i, j)])),
        })
    }

    /// Largest distance between where `self` and `other` map the four corners of a `width` x `height` image
    /// (pixel centres 0 and width-1 / height-1): the "corner reprojection error" of an estimate.
    pub fn corner_error(&self, other: &Transform, width: f64, height: f64) -> f64 {
        let corners = [
            (0.0, 0.0),
            (width - 1.0, 0.0),
            (0.0, height - 1.0),
            (width - 1.0, height - 1.0),
        ];
        corners
            .iter()
            .map(|&(x, y)| {
                let (a, b) = self.apply(x, y);
                let (c, d) = other.apply(x, y);
                ((a - c).powi(2) + (b - d).powi(2)).sqrt()
            })
            .fold(0.0, f64::max)
    }
}

/// Warps `src` by `t` into `out` (same size): `out(p) = src(t^-1(p))`, bilinear, 0 outside `src`. For tests
/// and synthetic data (a known camera motion applied to a real frame).
pub fn warp_gray(src: &GrayImage, t: &Transform, out: &mut GrayImage) {
    out.resize(src.width, src.height);
    let Some(inv) = t.inverse() else {
        out.data.fill(0);
        return;
    };
    let (w, h) = (src.width, src.height);
    for y in 0..h {
        for x in 0..w {
            let (sx, sy) = inv.apply(x as f64, y as f64);
            let v = if sx >= 0.0 && sy >= 0.0 && sx <= (w - 1) as f64 && sy <= (h - 1) as f64 {
                let (x0, y0) = (sx.floor() as usize, sy.floor() as usize);
                let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
                let (a, b) = (sx - x0 as f64, sy - y0 as f64);
                let p = |xx: usize, yy: usize| src.data[yy * w + xx] as f64;
                (1.0 - b) * ((1.0 - a) * p(x0, y0) + a * p(x1, y0))
                    + b * ((1.0 - a) * p(x0, y1) + a * p(x1, y1))
            } else {
                0.0
            };
            out.data[y * w + x] = v.round().clamp(0.0, 255.0) as u8;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compose_inverse_and_warp_by_hand() {
        let t = Transform::affine([[2.0, 0.0, 1.0], [0.0, 2.0, -3.0]]);
        let inv = t.inverse().unwrap();
        // t(4, 5) = (9, 7); the inverse maps it back.
        assert_eq!(t.apply(4.0, 5.0), (9.0, 7.0));
        assert_eq!(inv.apply(9.0, 7.0), (4.0, 5.0));
        assert_eq!(t.compose(&inv), Transform::identity());
        // A one-pixel shift to the right: out(x, y) = src(x - 1, y), 0 where that falls outside.
        let src = GrayImage::from_vec(3, 1, vec![10, 20, 30]).unwrap();
        let mut out = GrayImage::new();
        warp_gray(&src, &Transform::translation(1.0, 0.0), &mut out);
        assert_eq!(out.data, vec![0, 10, 20]);
    }
}
