//! Axis-aligned boxes, the conversions trackers use, and overlap measures.
//!
//! A [`BBox`] is stored as corners `(x1, y1, x2, y2)` in continuous pixel coordinates. Each tracker family
//! keeps its state in its own parameterisation, and they all convert exactly:
//!
//! | name | fields | used by |
//! |---|---|---|
//! | tlwh | left, top, width, height | MOTChallenge files |
//! | xyxy | x1, y1, x2, y2 | detectors, SORT's output |
//! | cxcywh | centre x, centre y, width, height | YOLO decoders |
//! | xyah | centre x, centre y, aspect w/h, height | DeepSORT / ByteTrack Kalman state |
//! | uvsr | centre x, centre y, area w*h, aspect w/h | SORT / OC-SORT Kalman state |
//!
//! IoU comes in two pixel conventions ([`PixelConvention`]): SORT and TrackEval treat boxes as continuous
//! (area = w * h), the original ByteTrack (through `cython_bbox`) counts pixels inclusively (area =
//! (w + 1) * (h + 1)).
//!
//! ```
//! use kestrel::geometry::{BBox, PixelConvention};
//! let a = BBox::from_tlwh(0.0, 0.0, 10.0, 10.0);
//! let b = BBox::from_tlwh(5.0, 0.0, 10.0, 10.0);
//! assert_eq!(a.iou(&b, PixelConvention::Continuous), 50.0 / 150.0);
//! ```

use serde::{Deserialize, Serialize};

/// How a box's pixels are counted when computing areas and intersections.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum PixelConvention {
    /// Area = (x2 - x1) * (y2 - y1). SORT, OC-SORT, TrackEval.
    #[default]
    Continuous,
    /// Area = (x2 - x1 + 1) * (y2 - y1 + 1), intersections likewise. The original ByteTrack (`cython_bbox`).
    Inclusive,
}

impl PixelConvention {
    #[inline]
    fn extra(self) -> f64 {
        match self {
            PixelConvention::Continuous => 0.0,
            PixelConvention::Inclusive => 1.0,
        }
    }
}

/// An axis-aligned box in pixel coordinates, stored as its corners.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct BBox {
    /// Left edge.
    pub x1: f64,
    /// Top edge.
    pub y1: f64,
    /// Right edge.
    pub x2: f64,
    /// Bottom edge.
    pub y2: f64,
}

impl BBox {
    /// A box from its corners.
    #[inline]
    pub const fn new(x1: f64, y1: f64, x2: f64, y2: f64) -> Self {
        BBox { x1, y1, x2, y2 }
    }

    /// From corners `[x1, y1, x2, y2]`.
    #[inline]
    pub fn from_xyxy(x1: f64, y1: f64, x2: f64, y2: f64) -> Self {
        BBox { x1, y1, x2, y2 }
    }

    /// From left, top, width, height (MOTChallenge).
    #[inline]
    pub fn from_tlwh(left: f64, top: f64, w: f64, h: f64) -> Self {
        BBox {
            x1: left,
            y1: top,
            x2: left + w,
            y2: top + h,
        }
    }

    /// From centre and size.
    #[inline]
    pub fn from_cxcywh(cx: f64, cy: f64, w: f64, h: f64) -> Self {
        BBox {
            x1: cx - w / 2.0,
            y1: cy - h / 2.0,
            x2: cx + w / 2.0,
            y2: cy + h / 2.0,
        }
    }

    /// From centre, aspect ratio w/h and height (DeepSORT / ByteTrack state).
    #[inline]
    pub fn from_xyah(cx: f64, cy: f64, a: f64, h: f64) -> Self {
        Self::from_cxcywh(cx, cy, a * h, h)
    }

    /// From centre, area and aspect ratio (SORT state). Width = sqrt(s * r), height = s / width, as SORT's
    /// `convert_x_to_bbox` computes them.
    #[inline]
    pub fn from_uvsr(u: f64, v: f64, s: f64, r: f64) -> Self {
        let w = (s * r).sqrt();
        let h = s / w;
        Self::from_cxcywh(u, v, w, h)
    }

    /// `[x1, y1, x2, y2]`.
    #[inline]
    pub fn xyxy(&self) -> [f64; 4] {
        [self.x1, self.y1, self.x2, self.y2]
    }

    /// `[left, top, width, height]`.
    #[inline]
    pub fn tlwh(&self) -> [f64; 4] {
        [self.x1, self.y1, self.width(), self.height()]
    }

    /// `[cx, cy, w, h]`.
    #[inline]
    pub fn cxcywh(&self) -> [f64; 4] {
        let (cx, cy) = self.center();
        [cx, cy, self.width(), self.height()]
    }

    /// `[cx, cy, w / h, h]`.
    #[inline]
    pub fn xyah(&self) -> [f64; 4] {
        let (cx, cy) = self.center();
        [cx, cy, self.width() / self.height(), self.height()]
    }

    /// `[cx, cy, w * h, w / h]`.
    #[inline]
    pub fn uvsr(&self) -> [f64; 4] {
        let (cx, cy) = self.center();
        let (w, h) = (self.width(), self.height());
        [cx, cy, w * h, w / h]
    }

    /// Width `x2 - x1`.
    #[inline]
    pub fn width(&self) -> f64 {
        self.x2 - self.x1
    }

    /// Height `y2 - y1`.
    #[inline]
    pub fn height(&self) -> f64 {
        self.y2 - self.y1
    }

    /// Centre `(cx, cy)`.
    #[inline]
    pub fn center(&self) -> (f64, f64) {
        ((self.x1 + self.x2) / 2.0, (self.y1 + self.y2) / 2.0)
    }

    /// Area under a pixel convention.
    #[inline]
    pub fn area(&self, conv: PixelConvention) -> f64 {
        let e = conv.extra();
        (self.width() + e) * (self.height() + e)
    }

    /// True when every coordinate is finite and width and height are positive.
    #[inline]
    pub fn is_valid(&self) -> bool {
        self.x1.is_finite()
            && self.y1.is_finite()
            && self.x2.is_finite()
            && self.y2.is_finite()
            && self.width() > 0.0
            && self.height() > 0.0
    }

    /// The box moved by `(dx, dy)`.
    #[inline]
    pub fn translated(&self, dx: f64, dy: f64) -> Self {
        BBox {
            x1: self.x1 + dx,
            y1: self.y1 + dy,
            x2: self.x2 + dx,
            y2: self.y2 + dy,
        }
    }

    /// The box scaled about its centre by `factor` in both directions.
    #[inline]
    pub fn scaled(&self, factor: f64) -> Self {
        let [cx, cy, w, h] = self.cxcywh();
        Self::from_cxcywh(cx, cy, w * factor, h * factor)
    }

    /// The box clipped to `[0, width] x [0, height]`.
    #[inline]
    pub fn clipped(&self, width: f64, height: f64) -> Self {
        BBox {
            x1: self.x1.clamp(0.0, width),
            y1: self.y1.clamp(0.0, height),
            x2: self.x2.clamp(0.0, width),
            y2: self.y2.clamp(0.0, height),
        }
    }

    /// Whether the point lies inside the box (edges included).
    #[inline]
    pub fn contains(&self, x: f64, y: f64) -> bool {
        x >= self.x1 && x <= self.x2 && y >= self.y1 && y <= self.y2
    }

    /// Intersection area under a pixel convention (0 when the boxes do not overlap).
    #[inline]
    pub fn intersection(&self, other: &BBox, conv: PixelConvention) -> f64 {
        let e = conv.extra();
        let iw = self.x2.min(other.x2) - self.x1.max(other.x1) + e;
        let ih = self.y2.min(other.y2) - self.y1.max(other.y1) + e;
        if iw > 0.0 && ih > 0.0 { iw * ih } else { 0.0 }
    }

    /// Intersection over union. Returns 0 when the union is not positive.
    #[inline]
    pub fn iou(&self, other: &BBox, conv: PixelConvention) -> f64 {
        let inter = self.intersection(other, conv);
        if inter <= 0.0 {
            return 0.0;
        }
        let union = self.area(conv) + other.area(conv) - inter;
        if union > 0.0 { inter / union } else { 0.0 }
    }

    /// Generalised IoU: IoU - (C - U) / C, with C the smallest enclosing box (Rezatofighi et al. 2019).
    pub fn giou(&self, other: &BBox, conv: PixelConvention) -> f64 {
        let inter = self.intersection(other, conv);
        let union = self.area(conv) + other.area(conv) - inter;
        let e = conv.extra();
        let cw = self.x2.max(other.x2) - self.x1.min(other.x1) + e;
        let ch = self.y2.max(other.y2) - self.y1.min(other.y1) + e;
        let c = cw * ch;
        let iou = if union > 0.0 { inter / union } else { 0.0 };
        if c > 0.0 { iou - (c - union) / c } else { iou }
    }

    /// Distance IoU: IoU - d^2 / c^2, with d the centre distance and c the enclosing box diagonal
    /// (Zheng et al. 2020).
    pub fn diou(&self, other: &BBox, conv: PixelConvention) -> f64 {
        let iou = self.iou(other, conv);
        let (ax, ay) = self.center();
        let (bx, by) = other.center();
        let d2 = (ax - bx).powi(2) + (ay - by).powi(2);
        let e = conv.extra();
        let cw = self.x2.max(other.x2) - self.x1.min(other.x1) + e;
        let ch = self.y2.max(other.y2) - self.y1.min(other.y1) + e;
        let c2 = cw * cw + ch * ch;
        if c2 > 0.0 { iou - d2 / c2 } else { iou }
    }
}

/// A dense row-major matrix of f64, the currency of cost and similarity matrices.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Matrix {
    rows: usize,
    cols: usize,
    data: Vec<f64>,
}

impl Matrix {
    /// A `rows x cols` matrix filled with `value`.
    pub fn filled(rows: usize, cols: usize, value: f64) -> Self {
        Matrix {
            rows,
            cols,
            data: vec![value; rows * cols],
        }
    }

    /// A matrix from row-major data. Panics if `data.len() != rows * cols` (a programming error).
    pub fn from_vec(rows: usize, cols: usize, data: Vec<f64>) -> Self {
        assert_eq!(data.len(), rows * cols, "matrix data length");
        Matrix { rows, cols, data }
    }

    /// Resizes in place to `rows x cols` filled with `value`, reusing the allocation.
    pub fn reset(&mut self, rows: usize, cols: usize, value: f64) {
        self.rows = rows;
        self.cols = cols;
        self.data.clear();
        self.data.resize(rows * cols, value);
    }

    /// Number of rows.
    #[inline]
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of columns.
    #[inline]
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// Element `(r, c)`.
    #[inline]
    pub fn get(&self, r: usize, c: usize) -> f64 {
        self.data[r * self.cols + c]
    }

    /// Sets element `(r, c)`.
    #[inline]
    pub fn set(&mut self, r: usize, c: usize, v: f64) {
        self.data[r * self.cols + c] = v;
    }

    /// Row `r` as a slice.
    #[inline]
    pub fn row(&self, r: usize) -> &[f64] {
        &self.data[r * self.cols..(r + 1) * self.cols]
    }

    /// Mutable row `r`.
    #[inline]
    pub fn row_mut(&mut self, r: usize) -> &mut [f64] {
        &mut self.data[r * self.cols..(r + 1) * self.cols]
    }

    /// All elements, row-major.
    #[inline]
    pub fn as_slice(&self) -> &[f64] {
        &self.data
    }

    /// All elements, row-major, mutable.
    #[inline]
    pub fn as_mut_slice(&mut self) -> &mut [f64] {
        &mut self.data
    }
}

/// Pairwise IoU between `a` (rows) and `b` (columns), written into `out` (resized, allocation reused).
pub fn iou_matrix_into(a: &[BBox], b: &[BBox], conv: PixelConvention, out: &mut Matrix) {
    out.reset(a.len(), b.len(), 0.0);
    for (i, ba) in a.iter().enumerate() {
        let row = out.row_mut(i);
        for (j, bb) in b.iter().enumerate() {
            row[j] = ba.iou(bb, conv);
        }
    }
}

/// Pairwise IoU between `a` (rows) and `b` (columns).
pub fn iou_matrix(a: &[BBox], b: &[BBox], conv: PixelConvention) -> Matrix {
    let mut m = Matrix::default();
    iou_matrix_into(a, b, conv, &mut m);
    m
}

/// Pairwise GIoU between `a` (rows) and `b` (columns).
pub fn giou_matrix(a: &[BBox], b: &[BBox], conv: PixelConvention) -> Matrix {
    let mut m = Matrix::filled(a.len(), b.len(), 0.0);
    for (i, ba) in a.iter().enumerate() {
        for (j, bb) in b.iter().enumerate() {
            m.set(i, j, ba.giou(bb, conv));
        }
    }
    m
}

/// Pairwise DIoU between `a` (rows) and `b` (columns).
pub fn diou_matrix(a: &[BBox], b: &[BBox], conv: PixelConvention) -> Matrix {
    let mut m = Matrix::filled(a.len(), b.len(), 0.0);
    for (i, ba) in a.iter().enumerate() {
        for (j, bb) in b.iter().enumerate() {
            m.set(i, j, ba.diou(bb, conv));
        }
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conversions_round_trip_exactly() {
        let b = BBox::from_tlwh(10.0, 20.0, 30.0, 60.0);
        assert_eq!(b.xyxy(), [10.0, 20.0, 40.0, 80.0]);
        assert_eq!(b.cxcywh(), [25.0, 50.0, 30.0, 60.0]);
        assert_eq!(b.xyah(), [25.0, 50.0, 0.5, 60.0]);
        assert_eq!(b.uvsr(), [25.0, 50.0, 1800.0, 0.5]);
        assert_eq!(BBox::from_xyah(25.0, 50.0, 0.5, 60.0), b);
        assert_eq!(BBox::from_uvsr(25.0, 50.0, 1800.0, 0.5), b);
        assert_eq!(BBox::from_cxcywh(25.0, 50.0, 30.0, 60.0), b);
    }

    #[test]
    fn iou_by_hand() {
        let a = BBox::from_xyxy(0.0, 0.0, 10.0, 10.0);
        let b = BBox::from_xyxy(5.0, 5.0, 15.0, 15.0);
        // continuous: inter 25, union 175
        assert_eq!(a.iou(&b, PixelConvention::Continuous), 25.0 / 175.0);
        // inclusive: inter 6*6 = 36, areas 121 each, union 206
        assert_eq!(a.iou(&b, PixelConvention::Inclusive), 36.0 / 206.0);
        // touching edges: 0 continuous, a 1-pixel-wide overlap inclusive
        let c = BBox::from_xyxy(10.0, 0.0, 20.0, 10.0);
        assert_eq!(a.iou(&c, PixelConvention::Continuous), 0.0);
        assert_eq!(
            a.iou(&c, PixelConvention::Inclusive),
            11.0 / (121.0 * 2.0 - 11.0)
        );
    }

    #[test]
    fn giou_diou_by_hand() {
        let a = BBox::from_xyxy(0.0, 0.0, 10.0, 10.0);
        let b = BBox::from_xyxy(20.0, 0.0, 30.0, 10.0);
        // disjoint: IoU 0, C = 300, U = 200 -> GIoU = -1/3
        assert!((a.giou(&b, PixelConvention::Continuous) + 1.0 / 3.0).abs() < 1e-15);
        // DIoU: d^2 = 400, c^2 = 900 + 100
        assert!((a.diou(&b, PixelConvention::Continuous) + 0.4).abs() < 1e-15);
        assert_eq!(a.giou(&a, PixelConvention::Continuous), 1.0);
        assert_eq!(a.diou(&a, PixelConvention::Continuous), 1.0);
    }

    #[test]
    fn iou_matrix_shape() {
        let a = [BBox::from_tlwh(0.0, 0.0, 1.0, 1.0); 3];
        let m = iou_matrix(&a, &a[..2], PixelConvention::Continuous);
        assert_eq!((m.rows(), m.cols()), (3, 2));
        assert!(m.as_slice().iter().all(|&v| v == 1.0));
        let empty = iou_matrix(&[], &a, PixelConvention::Continuous);
        assert_eq!((empty.rows(), empty.cols()), (0, 3));
    }
}
