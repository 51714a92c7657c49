//! 3x3 image derivatives: Scharr (as `calcOpticalFlowPyrLK` computes them) and Sobel (as `cornerMinEigenVal`
//! does), both with reflect-101 borders and exact integer arithmetic.
//!
//! Both kernels are separable: a vertical pass gives, per column, the smoothed sum `side*(a + c) + center*b` and
//! the difference `c - a` of the rows above (`a`), at (`b`) and below (`c`); a horizontal pass turns them into
//! `dI/dx = s[x+1] - s[x-1]` and `dI/dy = side*(d[x-1] + d[x+1]) + center*d[x]`. Scharr is (3, 10, 3), Sobel
//! (1, 2, 1). Results are unscaled integers (OpenCV's LK keeps Scharr unscaled in `i16` too; the corner code
//! applies its scale factor later).

use super::gray::GrayImage;

/// Reflect-101 index (`gfedcb|abcdefgh|gfedcba`), OpenCV's `BORDER_REFLECT_101` / `BORDER_DEFAULT`, for any
/// offset (it reflects repeatedly when the offset is more than one image away).
#[inline]
pub fn reflect101(mut p: isize, len: usize) -> usize {
    let n = len as isize;
    if n == 1 {
        return 0;
    }
    loop {
        if p < 0 {
            p = -p;
        } else if p >= n {
            p = 2 * n - 2 - p;
        } else {
            return p as usize;
        }
    }
}

/// Scratch rows for [`derivs_by_row`]; reused so derivative passes do not allocate.
#[derive(Debug, Default, Clone)]
pub struct DerivScratch {
    smooth: Vec<i16>,
    diff: Vec<i16>,
    dx: Vec<i16>,
    dy: Vec<i16>,
}

/// Computes 3x3 derivatives row by row and hands each row `(y, dx, dy)` to `sink`.
///
/// `src` holds `h` rows of `w` pixels, row `y` starting at `y * stride`. `side`/`center` are the smoothing
/// weights: (3, 10) for Scharr, (1, 2) for Sobel.
#[allow(clippy::too_many_arguments)]
pub fn derivs_by_row(
    src: &[u8],
    stride: usize,
    w: usize,
    h: usize,
    side: i16,
    center: i16,
    scratch: &mut DerivScratch,
    sink: impl FnMut(usize, &[i16], &[i16]),
) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: AVX2 was detected at run time.
        unsafe { derivs_by_row_avx2(src, stride, w, h, side, center, scratch, sink) };
        return;
    }
    derivs_by_row_impl(src, stride, w, h, side, center, scratch, sink);
}

/// [`derivs_by_row`] compiled with AVX2 enabled: the same loops, vectorised 16 lanes wide.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
fn derivs_by_row_avx2(
    src: &[u8],
    stride: usize,
    w: usize,
    h: usize,
    side: i16,
    center: i16,
    scratch: &mut DerivScratch,
    sink: impl FnMut(usize, &[i16], &[i16]),
) {
    derivs_by_row_impl(src, stride, w, h, side, center, scratch, sink);
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn derivs_by_row_impl(
    src: &[u8],
    stride: usize,
    w: usize,
    h: usize,
    side: i16,
    center: i16,
    scratch: &mut DerivScratch,
    mut sink: impl FnMut(usize, &[i16], &[i16]),
) {
    if w == 0 || h == 0 {
        return;
    }
    let DerivScratch {
        smooth,
        diff,
        dx,
        dy,
    } = scratch;
    // One column of padding each side, filled by reflect-101.
    smooth.resize(w + 2, 0);
    diff.resize(w + 2, 0);
    dx.resize(w, 0);
    dy.resize(w, 0);
    for y in 0..h {
        let ya = reflect101(y as isize - 1, h);
        let yc = reflect101(y as isize + 1, h);
        let ra = &src[ya * stride..ya * stride + w];
        let rb = &src[y * stride..y * stride + w];
        let rc = &src[yc * stride..yc * stride + w];
        // Vertical pass (vectorises: i16 lanes, values stay within +-16*255).
        for ((((s, d), &a), &b), &c) in smooth[1..w + 1]
            .iter_mut()
            .zip(diff[1..w + 1].iter_mut())
            .zip(ra)
            .zip(rb)
            .zip(rc)
        {
            let (a, b, c) = (a as i16, b as i16, c as i16);
            *s = side * (a + c) + center * b;
            *d = c - a;
        }
        let l = reflect101(-1, w) + 1;
        let r = reflect101(w as isize, w) + 1;
        smooth[0] = smooth[l];
        diff[0] = diff[l];
        smooth[w + 1] = smooth[r];
        diff[w + 1] = diff[r];
        // Horizontal pass, as zipped slices so it vectorises without bounds checks.
        for (g, (l, r)) in dx.iter_mut().zip(smooth[..w].iter().zip(&smooth[2..w + 2])) {
            *g = r - l;
        }
        for (g, ((l, c), r)) in dy
            .iter_mut()
            .zip(diff[..w].iter().zip(&diff[1..w + 1]).zip(&diff[2..w + 2]))
        {
            *g = side * (l + r) + center * c;
        }
        sink(y, dx, dy);
    }
}

/// Interleaves `dx` and `dy` into `out` as `(dx[i], dy[i])` pairs (`out.len() >= 2 * dx.len()`).
pub fn interleave(dx: &[i16], dy: &[i16], out: &mut [i16]) {
    let n = dx.len().min(dy.len());
    assert!(out.len() >= 2 * n, "interleave: output too short");
    let mut i = 0;
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::*;
        while i + 8 <= n {
            // SAFETY: i + 8 <= n elements of dx / dy and 2 * (i + 8) <= out.len() (asserted above);
            // unaligned loads and stores; SSE2 is part of the x86-64 baseline.
            unsafe {
                let a = _mm_loadu_si128(dx.as_ptr().add(i) as *const __m128i);
                let b = _mm_loadu_si128(dy.as_ptr().add(i) as *const __m128i);
                let o = out.as_mut_ptr().add(2 * i) as *mut __m128i;
                _mm_storeu_si128(o, _mm_unpacklo_epi16(a, b));
                _mm_storeu_si128(o.add(1), _mm_unpackhi_epi16(a, b));
            }
            i += 8;
        }
    }
    for k in i..n {
        out[2 * k] = dx[k];
        out[2 * k + 1] = dy[k];
    }
}

/// Scharr derivatives of a whole image as OpenCV's LK computes them: interleaved `(dI/dx, dI/dy)` pairs, `i16`,
/// unscaled (the kernel sums to 32 in magnitude), reflect-101 borders. `out` is resized to `2 * w * h`.
pub fn scharr_deriv(img: &GrayImage, out: &mut Vec<i16>, scratch: &mut DerivScratch) {
    let w = img.width;
    out.resize(2 * w * img.height, 0);
    derivs_by_row(&img.data, w, w, img.height, 3, 10, scratch, |y, dx, dy| {
        interleave(dx, dy, &mut out[2 * w * y..2 * w * (y + 1)]);
    });
}

/// 3x3 Sobel derivatives (unscaled integers), reflect-101 borders, into two planes of `w * h`.
pub fn sobel3(img: &GrayImage, dx: &mut Vec<i16>, dy: &mut Vec<i16>, scratch: &mut DerivScratch) {
    let w = img.width;
    dx.resize(w * img.height, 0);
    dy.resize(w * img.height, 0);
    derivs_by_row(&img.data, w, w, img.height, 1, 2, scratch, |y, gx, gy| {
        dx[w * y..w * (y + 1)].copy_from_slice(gx);
        dy[w * y..w * (y + 1)].copy_from_slice(gy);
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reflect101_matches_opencv_border_interpolate() {
        // OpenCV: borderInterpolate(-1, 5, BORDER_REFLECT_101) == 1, (5, 5) == 3, (-2, 5) == 2.
        assert_eq!(reflect101(-1, 5), 1);
        assert_eq!(reflect101(-2, 5), 2);
        assert_eq!(reflect101(5, 5), 3);
        assert_eq!(reflect101(6, 5), 2);
        assert_eq!(reflect101(-7, 3), 1);
        assert_eq!(reflect101(3, 1), 0);
    }

    #[test]
    fn ramp_has_constant_gradient() {
        // I(x, y) = 2x + 5y. Scharr: the vertical smoothing gives s = 16 I, so dI/dx = s[x+1] - s[x-1] = 64;
        // the row difference is 10, so dI/dy = 3 * (10 + 10) + 10 * 10 = 160. Sobel: 16 and 40.
        let (w, h) = (8, 6);
        let data = (0..h)
            .flat_map(|y| (0..w).map(move |x| (2 * x + 5 * y) as u8))
            .collect();
        let img = GrayImage::from_vec(w, h, data).unwrap();
        let mut out = Vec::new();
        let mut s = DerivScratch::default();
        scharr_deriv(&img, &mut out, &mut s);
        let at = |x: usize, y: usize| (out[2 * (y * w + x)], out[2 * (y * w + x) + 1]);
        assert_eq!(at(3, 2), (64, 160));
        // Reflect-101 makes the border derivative zero across the edge.
        assert_eq!(at(0, 2).0, 0);
        assert_eq!(at(3, 0).1, 0);
        let (mut dx, mut dy) = (Vec::new(), Vec::new());
        sobel3(&img, &mut dx, &mut dy, &mut s);
        assert_eq!((dx[2 * w + 3], dy[2 * w + 3]), (16, 40));
    }
}
