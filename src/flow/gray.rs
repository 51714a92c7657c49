//! 8-bit grayscale buffers and the BT.601 conversion OpenCV uses.

use crate::error::{Error, Result};

/// A tightly packed, row-major 8-bit grayscale image (`data.len() == width * height`).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct GrayImage {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Pixels, row after row, no padding.
    pub data: Vec<u8>,
}

impl GrayImage {
    /// An empty (0 x 0) image; grow it with [`GrayImage::resize`] or by passing it to [`rgb_to_gray`].
    pub fn new() -> Self {
        Self::default()
    }

    /// A `width` x `height` image filled with `value`.
    pub fn filled(width: usize, height: usize, value: u8) -> Self {
        GrayImage {
            width,
            height,
            data: vec![value; width * height],
        }
    }

    /// Wraps a pixel buffer, checking its length.
    pub fn from_vec(width: usize, height: usize, data: Vec<u8>) -> Result<Self> {
        if data.len() != width * height {
            return Err(Error::config(format!(
                "gray image buffer holds {} bytes, expected {width} x {height} = {}",
                data.len(),
                width * height
            )));
        }
        Ok(GrayImage {
            width,
            height,
            data,
        })
    }

    /// Copies an `image::GrayImage` (for example from `io::frames::load_gray`).
    pub fn from_image(img: &image::GrayImage) -> Self {
        GrayImage {
            width: img.width() as usize,
            height: img.height() as usize,
            data: img.as_raw().clone(),
        }
    }

    /// Copies into an `image::GrayImage` (for saving).
    pub fn to_image(&self) -> image::GrayImage {
        image::GrayImage::from_raw(self.width as u32, self.height as u32, self.data.clone())
            .expect("length checked by construction")
    }

    /// Sets the size, reusing the allocation when it is large enough. Pixel values are unspecified.
    pub fn resize(&mut self, width: usize, height: usize) {
        self.width = width;
        self.height = height;
        self.data.resize(width * height, 0);
    }

    /// The pixel at column `x`, row `y` (panics when outside).
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> u8 {
        self.data[y * self.width + x]
    }

    /// Row `y` as a slice.
    #[inline]
    pub fn row(&self, y: usize) -> &[u8] {
        &self.data[y * self.width..(y + 1) * self.width]
    }
}

/// OpenCV's fixed-point BT.601 luma weights for 8-bit input (`cvtColor(..., COLOR_RGB2GRAY)`):
/// 0.299, 0.587, 0.114 scaled by 2^14 and rounded so they sum to exactly 2^14.
const R2Y: u32 = 4899;
const G2Y: u32 = 9617;
const B2Y: u32 = 1868;
const SHIFT: u32 = 14;

/// Converts one RGB pixel to luma exactly as OpenCV does for 8-bit images.
#[inline]
pub fn luma(r: u8, g: u8, b: u8) -> u8 {
    ((r as u32 * R2Y + g as u32 * G2Y + b as u32 * B2Y + (1 << (SHIFT - 1))) >> SHIFT) as u8
}

/// BT.601 grayscale conversion with OpenCV's rounding (`(4899 R + 9617 G + 1868 B + 8192) >> 14`), into a
/// reused buffer.
///
/// ```
/// use kestrel::flow::{GrayImage, rgb_to_gray};
/// let rgb = image::RgbImage::from_raw(2, 1, vec![255, 255, 255, 255, 0, 0]).unwrap();
/// let mut gray = GrayImage::new();
/// rgb_to_gray(&rgb, &mut gray);
/// assert_eq!(gray.data, vec![255, 76]);
/// ```
pub fn rgb_to_gray(rgb: &image::RgbImage, out: &mut GrayImage) {
    out.resize(rgb.width() as usize, rgb.height() as usize);
    for (dst, px) in out.data.iter_mut().zip(rgb.as_raw().chunks_exact(3)) {
        *dst = luma(px[0], px[1], px[2]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_sum_to_one() {
        assert_eq!(R2Y + G2Y + B2Y, 1 << SHIFT);
        assert_eq!(luma(255, 255, 255), 255);
        assert_eq!(luma(0, 0, 0), 0);
        // 0.299 * 100 + 0.587 * 150 + 0.114 * 200 = 140.75 -> 141
        assert_eq!(luma(100, 150, 200), 141);
    }
}
