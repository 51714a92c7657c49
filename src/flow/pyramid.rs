//! Gaussian image pyramids as `calcOpticalFlowPyrLK` builds them: `pyrDown` (5-tap [1 4 6 4 1]/16 in both
//! directions, reflect-101 borders, `(sum + 128) >> 8` rounding, size `((w + 1) / 2, (h + 1) / 2)`), every level
//! stored with a reflect-101 border around it, plus the level's Scharr derivatives with a zero border.
//!
//! The borders are what OpenCV's `buildOpticalFlowPyramid` adds (`winSize` pixels, image reflect-101,
//! derivatives zero), so a Lucas-Kanade window that hangs over the image edge reads the same values as
//! OpenCV's. A pyramid is built once per frame and shared by every consumer (corners use the base level, LK the
//! whole stack, and the frame's pyramid serves as "next" in one pair and "prev" in the following one).

use super::gradient::{DerivScratch, derivs_by_row, interleave, reflect101};
use super::gray::GrayImage;

/// Border (pixels) kept around each level by [`Pyramid::build`]; LK windows up to this size read exactly
/// OpenCV's values near edges.
pub const DEFAULT_BORDER: usize = 32;

/// Extra bytes after the last padded row of a level's image.
pub(crate) const LOAD_SLACK: usize = 32;

/// One pyramid level: the image and its Scharr derivatives, each with a border of `border` pixels.
#[derive(Debug, Default, Clone)]
pub struct Level {
    /// Columns of the level (without border).
    pub width: usize,
    /// Rows of the level (without border).
    pub height: usize,
    /// Border width on each side.
    pub border: usize,
    /// Elements per padded row of `img` (`width + 2 * border`); `deriv` has `2 * stride` per row.
    pub stride: usize,
    /// Padded pixels; pixel (x, y) is at `(y + border) * stride + x + border`.
    pub img: Vec<u8>,
    /// Padded interleaved Scharr derivatives `(dI/dx, dI/dy)`, unscaled `i16`; zero in the border.
    pub deriv: Vec<i16>,
}

impl Level {
    /// Index of pixel (x, y) in `img` (x, y may be negative down to `-border`).
    #[inline]
    pub fn index(&self, x: isize, y: isize) -> usize {
        ((y + self.border as isize) as usize) * self.stride + (x + self.border as isize) as usize
    }

    /// The pixel at (x, y), reading the reflect-101 border for coordinates just outside.
    #[inline]
    pub fn pixel(&self, x: isize, y: isize) -> u8 {
        self.img[self.index(x, y)]
    }

    /// Copies the level (without border) into a plain image.
    pub fn to_gray(&self, out: &mut GrayImage) {
        out.resize(self.width, self.height);
        for y in 0..self.height {
            let s = self.index(0, y as isize);
            out.data[y * self.width..(y + 1) * self.width]
                .copy_from_slice(&self.img[s..s + self.width]);
        }
    }

    fn resize(&mut self, width: usize, height: usize, border: usize) {
        let changed = self.width != width || self.height != height || self.border != border;
        self.width = width;
        self.height = height;
        self.border = border;
        self.stride = width + 2 * border;
        let rows = height + 2 * border;
        // SIMD readers of an LK window may load a few bytes past its last pixel: keep slack at the end.
        self.img.resize(self.stride * rows + LOAD_SLACK, 0);
        if changed {
            // The derivative border must be zero; the interior is overwritten on every build.
            self.deriv.clear();
        }
        self.deriv.resize(2 * (self.stride * rows + LOAD_SLACK), 0);
    }

    /// Fills the image border by reflect-101 from the interior.
    fn fill_border(&mut self) {
        let (w, h, b, stride) = (self.width, self.height, self.border, self.stride);
        if b == 0 {
            return;
        }
        for y in 0..h {
            let row = (y + b) * stride;
            for k in 1..=b {
                let l = reflect101(-(k as isize), w);
                let r = reflect101((w - 1 + k) as isize, w);
                self.img[row + b - k] = self.img[row + b + l];
                self.img[row + b + w - 1 + k] = self.img[row + b + r];
            }
        }
        for k in 1..=b {
            let top = reflect101(-(k as isize), h);
            let bottom = reflect101((h - 1 + k) as isize, h);
            let (dst, src) = ((b - k) * stride, (top + b) * stride);
            self.img.copy_within(src..src + stride, dst);
            let (dst, src) = ((b + h - 1 + k) * stride, (bottom + b) * stride);
            self.img.copy_within(src..src + stride, dst);
        }
    }

    fn compute_deriv(&mut self, scratch: &mut DerivScratch) {
        let (w, h, b, stride) = (self.width, self.height, self.border, self.stride);
        let start = b * stride + b;
        let img = &self.img[start..];
        let deriv = &mut self.deriv;
        derivs_by_row(img, stride, w, h, 3, 10, scratch, |y, dx, dy| {
            let o = 2 * ((y + b) * stride + b);
            interleave(dx, dy, &mut deriv[o..o + 2 * w]);
        });
    }
}

/// An image pyramid with derivatives, reused from frame to frame (building into an existing pyramid of the
/// same size does not allocate).
///
/// ```
/// use kestrel::flow::{GrayImage, Pyramid};
/// let img = GrayImage::filled(64, 48, 100);
/// let mut pyr = Pyramid::new();
/// pyr.build(&img, 3);
/// assert_eq!(pyr.levels(), 4);
/// assert_eq!((pyr.level(3).width, pyr.level(3).height), (8, 6));
/// assert_eq!(pyr.level(2).pixel(-1, 0), 100);
/// ```
#[derive(Debug, Default, Clone)]
pub struct Pyramid {
    levels: Vec<Level>,
    count: usize,
    base: GrayImage,
    row_buf: Vec<u16>,
    scratch: DerivScratch,
}

impl Pyramid {
    /// An empty pyramid.
    pub fn new() -> Self {
        Self::default()
    }

    /// Builds levels 0..=`max_level` of `img` with [`DEFAULT_BORDER`].
    pub fn build(&mut self, img: &GrayImage, max_level: usize) {
        self.build_with_border(img, max_level, DEFAULT_BORDER);
    }

    /// Builds levels 0..=`max_level` with a border of `border` pixels (LK windows wider than the border are
    /// still safe: points whose window would leave the border are reported lost). Levels stop early when a
    /// side would shrink below one pixel.
    pub fn build_with_border(&mut self, img: &GrayImage, max_level: usize, border: usize) {
        self.base.resize(img.width, img.height);
        self.base.data.copy_from_slice(&img.data);
        let n = max_level + 1;
        if self.levels.len() < n {
            self.levels.resize_with(n, Level::default);
        }
        self.count = 0;
        if img.width == 0 || img.height == 0 {
            return;
        }
        // Level 0: copy into the padded buffer.
        {
            let l0 = &mut self.levels[0];
            l0.resize(img.width, img.height, border);
            for y in 0..img.height {
                let o = l0.index(0, y as isize);
                l0.img[o..o + img.width].copy_from_slice(img.row(y));
            }
            l0.fill_border();
            l0.compute_deriv(&mut self.scratch);
        }
        self.count = 1;
        for lv in 1..n {
            let (pw, ph) = (self.levels[lv - 1].width, self.levels[lv - 1].height);
            if pw < 2 && ph < 2 {
                break;
            }
            let (w, h) = (pw.div_ceil(2), ph.div_ceil(2));
            let (lower, upper) = self.levels.split_at_mut(lv);
            let src = &lower[lv - 1];
            let dst = &mut upper[0];
            dst.resize(w, h, border);
            let so = src.index(0, 0);
            let doff = dst.index(0, 0);
            let dstride = dst.stride;
            pyr_down_raw(
                &src.img[so..],
                src.stride,
                pw,
                ph,
                &mut dst.img[doff..],
                dstride,
                w,
                h,
                &mut self.row_buf,
            );
            dst.fill_border();
            dst.compute_deriv(&mut self.scratch);
            self.count += 1;
        }
    }

    /// Number of levels built (base included).
    pub fn levels(&self) -> usize {
        self.count
    }

    /// The image the pyramid was built from.
    pub fn base(&self) -> &GrayImage {
        &self.base
    }

    /// Level `l` (0 = base); panics when `l >= levels()`.
    pub fn level(&self, l: usize) -> &Level {
        assert!(
            l < self.count,
            "pyramid has {} levels, asked for {l}",
            self.count
        );
        &self.levels[l]
    }
}

/// OpenCV's `pyrDown` of a plain image into `dst` (resized to `((w + 1) / 2, (h + 1) / 2)`).
///
/// ```
/// use kestrel::flow::{GrayImage, pyr_down};
/// let img = GrayImage::filled(5, 3, 7);
/// let mut half = GrayImage::new();
/// pyr_down(&img, &mut half);
/// assert_eq!((half.width, half.height, half.data[0]), (3, 2, 7));
/// ```
pub fn pyr_down(src: &GrayImage, dst: &mut GrayImage) {
    let (w, h) = (src.width.div_ceil(2), src.height.div_ceil(2));
    dst.resize(w, h);
    if w == 0 || h == 0 {
        return;
    }
    let mut buf = Vec::new();
    pyr_down_raw(
        &src.data,
        src.width,
        src.width,
        src.height,
        &mut dst.data,
        w,
        w,
        h,
        &mut buf,
    );
}

/// `pyrDown` on strided buffers: `src` is `sw` x `sh` with row stride `ss`, `dst` is `dw` x `dh` with stride `ds`.
/// Integer-exact: each output is `(sum of the 25 weighted inputs + 128) >> 8`.
#[allow(clippy::too_many_arguments)]
fn pyr_down_raw(
    src: &[u8],
    ss: usize,
    sw: usize,
    sh: usize,
    dst: &mut [u8],
    ds: usize,
    dw: usize,
    dh: usize,
    col: &mut Vec<u16>,
) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: AVX2 was detected at run time.
        unsafe { pyr_down_avx2(src, ss, sw, sh, dst, ds, dw, dh, col) };
        return;
    }
    pyr_down_impl(src, ss, sw, sh, dst, ds, dw, dh, col);
}

/// [`pyr_down_raw`] compiled with AVX2 enabled.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
fn pyr_down_avx2(
    src: &[u8],
    ss: usize,
    sw: usize,
    sh: usize,
    dst: &mut [u8],
    ds: usize,
    dw: usize,
    dh: usize,
    col: &mut Vec<u16>,
) {
    pyr_down_impl(src, ss, sw, sh, dst, ds, dw, dh, col);
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn pyr_down_impl(
    src: &[u8],
    ss: usize,
    sw: usize,
    sh: usize,
    dst: &mut [u8],
    ds: usize,
    dw: usize,
    dh: usize,
    col: &mut Vec<u16>,
) {
    // `col` holds the vertical sums of the five source rows for every source column, with two reflected
    // columns each side, so the horizontal pass has no edge cases.
    col.resize(sw + 4, 0);
    for y in 0..dh {
        let sy = 2 * y as isize;
        let rows = [
            reflect101(sy - 2, sh),
            reflect101(sy - 1, sh),
            reflect101(sy, sh),
            reflect101(sy + 1, sh),
            reflect101(sy + 2, sh),
        ];
        let r0 = &src[rows[0] * ss..rows[0] * ss + sw];
        let r1 = &src[rows[1] * ss..rows[1] * ss + sw];
        let r2 = &src[rows[2] * ss..rows[2] * ss + sw];
        let r3 = &src[rows[3] * ss..rows[3] * ss + sw];
        let r4 = &src[rows[4] * ss..rows[4] * ss + sw];
        for (i, c) in col[2..sw + 2].iter_mut().enumerate() {
            *c = r0[i] as u16 + r4[i] as u16 + 4 * (r1[i] as u16 + r3[i] as u16) + 6 * r2[i] as u16;
        }
        for k in 1..=2isize {
            col[(2 - k) as usize] = col[reflect101(-k, sw) + 2];
            col[(sw as isize + 1 + k) as usize] = col[reflect101(sw as isize - 1 + k, sw) + 2];
        }
        let drow = &mut dst[y * ds..y * ds + dw];
        for (x, d) in drow.iter_mut().enumerate() {
            let c = &col[2 * x..2 * x + 5];
            // Max 16 * 16 * 255 = 65280; u32 keeps the + 128 safe.
            let s = c[0] as u32 + c[4] as u32 + 4 * (c[1] as u32 + c[3] as u32) + 6 * c[2] as u32;
            *d = ((s + 128) >> 8) as u8;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Direct 2-D evaluation of the 5x5 kernel with reflect-101, the definition pyrDown implements.
    fn pyr_down_naive(src: &GrayImage) -> GrayImage {
        let k = [1u32, 4, 6, 4, 1];
        let (w, h) = (src.width.div_ceil(2), src.height.div_ceil(2));
        let mut out = GrayImage::filled(w, h, 0);
        for y in 0..h {
            for x in 0..w {
                let mut s = 0;
                for (j, kj) in k.iter().enumerate() {
                    for (i, ki) in k.iter().enumerate() {
                        let sx = reflect101(2 * x as isize + i as isize - 2, src.width);
                        let sy = reflect101(2 * y as isize + j as isize - 2, src.height);
                        s += kj * ki * src.get(sx, sy) as u32;
                    }
                }
                out.data[y * w + x] = ((s + 128) >> 8) as u8;
            }
        }
        out
    }

    fn noise(w: usize, h: usize, seed: u32) -> GrayImage {
        let mut s = seed;
        let data = (0..w * h)
            .map(|_| {
                s = s.wrapping_mul(1664525).wrapping_add(1013904223);
                (s >> 24) as u8
            })
            .collect();
        GrayImage::from_vec(w, h, data).unwrap()
    }

    #[test]
    fn pyr_down_matches_definition_on_odd_and_even_sizes() {
        for (w, h) in [(17, 9), (16, 10), (3, 3), (2, 5), (1, 4)] {
            let img = noise(w, h, (w * 31 + h) as u32);
            let mut fast = GrayImage::new();
            pyr_down(&img, &mut fast);
            assert_eq!(fast, pyr_down_naive(&img), "{w}x{h}");
        }
    }

    #[test]
    fn pyramid_levels_and_borders() {
        let img = noise(40, 30, 7);
        let mut pyr = Pyramid::new();
        pyr.build_with_border(&img, 2, 5);
        assert_eq!(pyr.levels(), 3);
        let l1 = pyr.level(1);
        let mut expect = GrayImage::new();
        pyr_down(&img, &mut expect);
        let mut got = GrayImage::new();
        l1.to_gray(&mut got);
        assert_eq!(got, expect);
        // reflect-101: pixel -2 equals pixel 2, pixel w+1 equals pixel w-3
        let l0 = pyr.level(0);
        assert_eq!(l0.pixel(-2, 3), img.get(2, 3));
        assert_eq!(l0.pixel(41, -5), img.get(37, 5));
        // derivative border is zero
        assert_eq!(l0.deriv[0], 0);
        // rebuilding does not change anything
        let before = pyr.level(2).img.clone();
        pyr.build_with_border(&img, 2, 5);
        assert_eq!(pyr.level(2).img, before);
    }
}
