//! Image to tensor: resize (letterbox or plain), channel order, scaling, mean / std, NCHW layout.
//!
//! The resize is OpenCV's `cv::resize(..., INTER_LINEAR)` for 8-bit images reproduced bit for bit
//! (fixed-point coefficients with 11 fractional bits, half-pixel-centre sampling, the same rounding as
//! OpenCV's SIMD path), because the reference pipelines of the models were written with OpenCV and a
//! different bilinear filter moves boxes and embeddings measurably.
//!
//! ```
//! use kestrel::detect::preprocess::{letterbox_geometry, Placement};
//! // YOLOX on a 768x576 frame with a 416x416 input: r = 416/768, resized to 416x312, pasted top-left.
//! let g = letterbox_geometry(768, 576, 416, 416, Placement::TopLeft);
//! assert_eq!((g.resized_width, g.resized_height, g.pad_left, g.pad_top), (416, 312, 0, 0));
//! let (x, y) = g.to_original(208.0, 156.0);
//! assert!((x - 384.0).abs() < 1e-9 && (y - 288.0).abs() < 1e-9);
//! ```

use image::RgbImage;

/// Fractional bits of OpenCV's fixed-point resize coefficients (`INTER_RESIZE_COEF_BITS`).
const COEF_BITS: u32 = 11;
/// `INTER_RESIZE_COEF_SCALE`.
const COEF_SCALE: i32 = 1 << COEF_BITS;

/// Where a letterboxed image sits on its padded canvas.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Placement {
    /// At the top-left corner, padding right and bottom (YOLOX's `preproc`).
    TopLeft,
    /// Centred, padding split between both sides (YOLOv5 / YOLOv8 `letterbox`).
    Centered,
}

/// How the frame is brought to the network's input size.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ResizeMode {
    /// Keep the aspect ratio and pad with a constant grey.
    Letterbox {
        /// Where the resized image is pasted.
        placement: Placement,
        /// Value of every channel of the padding (114 in the YOLO repositories).
        pad_value: u8,
    },
    /// Stretch to the input size, ignoring the aspect ratio (FastestDet, re-id crops).
    Stretch,
}

/// Channel order of the network input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChannelOrder {
    /// Red, green, blue.
    Rgb,
    /// Blue, green, red (models trained on OpenCV-decoded images).
    Bgr,
}

/// Everything that turns an image into the network's input tensor.
#[derive(Debug, Clone, PartialEq)]
pub struct PreprocessConfig {
    /// Input width in pixels.
    pub width: u32,
    /// Input height in pixels.
    pub height: u32,
    /// Letterbox or stretch.
    pub resize: ResizeMode,
    /// Channel order of the tensor.
    pub order: ChannelOrder,
    /// Each 0-255 value is divided by this first (1 for raw values, 255 for 0-1).
    pub divisor: f32,
    /// Subtracted after the division, per tensor channel in `order`.
    pub mean: [f32; 3],
    /// Divides after the mean, per tensor channel in `order`.
    pub std: [f32; 3],
}

impl PreprocessConfig {
    /// YOLOX: letterbox top-left with 114, BGR, raw 0-255, no mean / std.
    pub fn yolox(width: u32, height: u32) -> Self {
        PreprocessConfig {
            width,
            height,
            resize: ResizeMode::Letterbox {
                placement: Placement::TopLeft,
                pad_value: 114,
            },
            order: ChannelOrder::Bgr,
            divisor: 1.0,
            mean: [0.0; 3],
            std: [1.0; 3],
        }
    }

    /// YOLOv5 / v7 / v8 / v11: centred letterbox with 114, RGB, 0-1.
    pub fn ultralytics(width: u32, height: u32) -> Self {
        PreprocessConfig {
            width,
            height,
            resize: ResizeMode::Letterbox {
                placement: Placement::Centered,
                pad_value: 114,
            },
            order: ChannelOrder::Rgb,
            divisor: 255.0,
            mean: [0.0; 3],
            std: [1.0; 3],
        }
    }

    /// FastestDet: plain resize, BGR, 0-1.
    pub fn fastestdet(width: u32, height: u32) -> Self {
        PreprocessConfig {
            width,
            height,
            resize: ResizeMode::Stretch,
            order: ChannelOrder::Bgr,
            divisor: 255.0,
            mean: [0.0; 3],
            std: [1.0; 3],
        }
    }

    /// Re-identification crops (OSNet and the torchreid family): plain resize, RGB, 0-1, ImageNet mean / std.
    pub fn imagenet(width: u32, height: u32) -> Self {
        PreprocessConfig {
            width,
            height,
            resize: ResizeMode::Stretch,
            order: ChannelOrder::Rgb,
            divisor: 255.0,
            mean: [0.485, 0.456, 0.406],
            std: [0.229, 0.224, 0.225],
        }
    }

    /// Number of f32 values of one image in the tensor (3 x height x width).
    pub fn tensor_len(&self) -> usize {
        3 * self.width as usize * self.height as usize
    }
}

/// Where the original image landed in the network input, to map boxes back.
///
/// An input pixel coordinate `u` corresponds to `(u - pad_left) / scale_x` in the original image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geometry {
    /// Horizontal scale, input pixels per original pixel.
    pub scale_x: f64,
    /// Vertical scale.
    pub scale_y: f64,
    /// Columns of padding left of the image.
    pub pad_left: u32,
    /// Rows of padding above the image.
    pub pad_top: u32,
    /// Width of the resized image inside the input.
    pub resized_width: u32,
    /// Height of the resized image inside the input.
    pub resized_height: u32,
}

impl Geometry {
    /// Maps a point of the network input back to the original image.
    #[inline]
    pub fn to_original(&self, u: f64, v: f64) -> (f64, f64) {
        (
            (u - self.pad_left as f64) / self.scale_x,
            (v - self.pad_top as f64) / self.scale_y,
        )
    }
}

/// Letterbox geometry of a `src_w x src_h` image in a `dst_w x dst_h` input, as the YOLO repositories compute
/// it.
///
/// - [`Placement::TopLeft`] (YOLOX `preproc`): `r = min(dst_h / h, dst_w / w)`, resized size
///   `int(w * r) x int(h * r)` (truncated), no padding before the image, boxes divided by `r`.
/// - [`Placement::Centered`] (ultralytics `letterbox`): the same `r`, resized size `round(w * r)`,
///   `round(h * r)`, padding `round(d / 2 - 0.1)` before the image where `d` is the leftover, boxes mapped
///   back by subtracting the padding and dividing by `r` (`scale_boxes`).
pub fn letterbox_geometry(
    src_w: u32,
    src_h: u32,
    dst_w: u32,
    dst_h: u32,
    placement: Placement,
) -> Geometry {
    let r = (dst_h as f64 / src_h as f64).min(dst_w as f64 / src_w as f64);
    match placement {
        Placement::TopLeft => {
            let rw = ((src_w as f64 * r) as u32).clamp(1, dst_w);
            let rh = ((src_h as f64 * r) as u32).clamp(1, dst_h);
            Geometry {
                scale_x: r,
                scale_y: r,
                pad_left: 0,
                pad_top: 0,
                resized_width: rw,
                resized_height: rh,
            }
        }
        Placement::Centered => {
            // Python's round() is half-to-even.
            let rw = ((src_w as f64 * r).round_ties_even() as u32).clamp(1, dst_w);
            let rh = ((src_h as f64 * r).round_ties_even() as u32).clamp(1, dst_h);
            let dw = (dst_w - rw) as f64 / 2.0;
            let dh = (dst_h - rh) as f64 / 2.0;
            Geometry {
                scale_x: r,
                scale_y: r,
                pad_left: (dw - 0.1).round_ties_even().max(0.0) as u32,
                pad_top: (dh - 0.1).round_ties_even().max(0.0) as u32,
                resized_width: rw,
                resized_height: rh,
            }
        }
    }
}

/// Geometry of a plain resize of `src_w x src_h` to `dst_w x dst_h`.
pub fn stretch_geometry(src_w: u32, src_h: u32, dst_w: u32, dst_h: u32) -> Geometry {
    Geometry {
        scale_x: dst_w as f64 / src_w as f64,
        scale_y: dst_h as f64 / src_h as f64,
        pad_left: 0,
        pad_top: 0,
        resized_width: dst_w,
        resized_height: dst_h,
    }
}

/// Source index and fixed-point weights of one output column or row.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Tap {
    src: isize,
    w0: i32,
    w1: i32,
}

/// OpenCV's INTER_LINEAR taps for resizing `src` samples to `dst` (`cv::hal::resize`, `resizeGeneric_`).
///
/// Columns (`clamp = true`) outside the image are moved onto the edge sample with weight 1; rows are not:
/// OpenCV keeps the fractional weights and clips the row index instead, so a row above the image blends row
/// 0 with itself (which rounds differently in fixed point).
fn linear_taps(src: usize, dst: usize, clamp: bool, out: &mut Vec<Tap>) {
    out.clear();
    // OpenCV stores the inverse scale and inverts it again; keep the same double rounding.
    let inv_scale = dst as f64 / src as f64;
    let scale = 1.0 / inv_scale;
    for d in 0..dst {
        let mut f = ((d as f64 + 0.5) * scale - 0.5) as f32;
        let mut s = f.floor() as isize;
        f -= s as f32;
        if clamp && s < 0 {
            s = 0;
            f = 0.0;
        }
        if clamp && s >= src as isize - 1 {
            s = src as isize - 1;
            f = 0.0;
        }
        // saturate_cast<short>(float) rounds half to even (lrintf).
        let w0 = ((1.0f32 - f) * COEF_SCALE as f32).round_ties_even() as i32;
        let w1 = (f * COEF_SCALE as f32).round_ties_even() as i32;
        out.push(Tap { src: s, w0, w1 });
    }
}

/// Reusable buffers of [`resize_linear`].
#[derive(Debug, Default, Clone)]
pub struct ResizeWorkspace {
    xtaps: Vec<Tap>,
    ytaps: Vec<Tap>,
    /// Horizontally filtered rows (fixed point), two of them, and the source row each holds.
    rows: [Vec<i32>; 2],
    row_src: [usize; 2],
}

/// Resizes a packed 3-channel 8-bit image (`src_w x src_h`, row stride `src_stride` bytes) into `dst`
/// (`dst_w x dst_h`, row stride `dst_stride`), exactly as OpenCV 4/5 `cv::resize(INTER_LINEAR)` does on x86.
///
/// Channel order does not matter (each channel is filtered alone).
#[allow(clippy::too_many_arguments)]
pub fn resize_linear(
    src: &[u8],
    src_w: usize,
    src_h: usize,
    src_stride: usize,
    dst: &mut [u8],
    dst_w: usize,
    dst_h: usize,
    dst_stride: usize,
    ws: &mut ResizeWorkspace,
) {
    const CN: usize = 3;
    if src_w == dst_w && src_h == dst_h {
        for y in 0..src_h {
            dst[y * dst_stride..y * dst_stride + dst_w * CN]
                .copy_from_slice(&src[y * src_stride..y * src_stride + src_w * CN]);
        }
        return;
    }
    // OpenCV switches an exact 2x downscale to INTER_AREA, i.e. the rounded mean of 2x2 blocks.
    if src_w == 2 * dst_w && src_h == 2 * dst_h {
        for y in 0..dst_h {
            let r0 = &src[2 * y * src_stride..];
            let r1 = &src[(2 * y + 1) * src_stride..];
            let d = &mut dst[y * dst_stride..];
            for x in 0..dst_w {
                for c in 0..CN {
                    let i = 2 * x * CN + c;
                    let s = r0[i] as u32 + r0[i + CN] as u32 + r1[i] as u32 + r1[i + CN] as u32;
                    d[x * CN + c] = ((s + 2) >> 2) as u8;
                }
            }
        }
        return;
    }
    linear_taps(src_w, dst_w, true, &mut ws.xtaps);
    linear_taps(src_h, dst_h, false, &mut ws.ytaps);
    let width = dst_w * CN;
    for r in ws.rows.iter_mut() {
        r.clear();
        r.resize(width, 0);
    }
    ws.row_src = [usize::MAX; 2];
    let hfilter = |row: &[u8], out: &mut [i32], xtaps: &[Tap]| {
        for (x, t) in xtaps.iter().enumerate() {
            let s0 = t.src as usize * CN;
            let o = &mut out[x * CN..x * CN + CN];
            if t.w1 != 0 {
                for c in 0..CN {
                    o[c] = row[s0 + c] as i32 * t.w0 + row[s0 + CN + c] as i32 * t.w1;
                }
            } else {
                for c in 0..CN {
                    o[c] = row[s0 + c] as i32 * t.w0;
                }
            }
        }
    };
    for y in 0..dst_h {
        let t = ws.ytaps[y];
        let last = src_h as isize - 1;
        let srows = [
            t.src.clamp(0, last) as usize,
            (t.src + 1).clamp(0, last) as usize,
        ];
        // Slot 0 must hold source row srows[0] and slot 1 srows[1]; moving down the image, the previous
        // slot 1 usually becomes the new slot 0.
        if ws.row_src[0] != srows[0] {
            if ws.row_src[1] == srows[0] {
                ws.rows.swap(0, 1);
                ws.row_src.swap(0, 1);
            } else {
                let r = srows[0];
                hfilter(
                    &src[r * src_stride..r * src_stride + src_w * CN],
                    &mut ws.rows[0],
                    &ws.xtaps,
                );
                ws.row_src[0] = r;
            }
        }
        if ws.row_src[1] != srows[1] {
            if ws.row_src[0] == srows[1] {
                let (a, b) = ws.rows.split_at_mut(1);
                b[0].copy_from_slice(&a[0]);
            } else {
                let r = srows[1];
                hfilter(
                    &src[r * src_stride..r * src_stride + src_w * CN],
                    &mut ws.rows[1],
                    &ws.xtaps,
                );
            }
            ws.row_src[1] = srows[1];
        }
        let (b0, b1) = (t.w0, t.w1);
        let d = &mut dst[y * dst_stride..y * dst_stride + width];
        let (s0, s1) = (&ws.rows[0], &ws.rows[1]);
        // OpenCV's VResizeLinearVec_32s8u: drop 4 bits, 16-bit multiply-high, add, round by 2 bits.
        for x in 0..width {
            let a = ((s0[x] >> 4) * b0) >> 16;
            let b = ((s1[x] >> 4) * b1) >> 16;
            d[x] = ((a + b + 2) >> 2).clamp(0, 255) as u8;
        }
    }
}

/// Turns images into network input tensors with one configuration, reusing its buffers.
#[derive(Debug, Clone)]
pub struct Preprocessor {
    config: PreprocessConfig,
    /// The input-sized 8-bit RGB canvas (padding + resized image).
    canvas: Vec<u8>,
    resize_ws: ResizeWorkspace,
    /// Per tensor channel, the source RGB channel and the lookup table from 8-bit value to f32.
    lut: [[f32; 256]; 3],
    src_channel: [usize; 3],
}

impl Preprocessor {
    /// A preprocessor for `config`.
    pub fn new(config: PreprocessConfig) -> Self {
        let src_channel = match config.order {
            ChannelOrder::Rgb => [0, 1, 2],
            ChannelOrder::Bgr => [2, 1, 0],
        };
        let mut lut = [[0f32; 256]; 3];
        for (c, table) in lut.iter_mut().enumerate() {
            for (v, out) in table.iter_mut().enumerate() {
                // Same f32 operations, in the same order, as `(u8 / divisor - mean) / std` in numpy.
                *out = (v as f32 / config.divisor - config.mean[c]) / config.std[c];
            }
        }
        Preprocessor {
            canvas: vec![0; config.tensor_len()],
            config,
            resize_ws: ResizeWorkspace::default(),
            lut,
            src_channel,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &PreprocessConfig {
        &self.config
    }

    /// The geometry an image of `w x h` gets.
    pub fn geometry(&self, w: u32, h: u32) -> Geometry {
        let c = &self.config;
        match c.resize {
            ResizeMode::Letterbox { placement, .. } => {
                letterbox_geometry(w, h, c.width, c.height, placement)
            }
            ResizeMode::Stretch => stretch_geometry(w, h, c.width, c.height),
        }
    }

    /// The 8-bit RGB input-sized canvas of the last call (for inspection and tests).
    pub fn canvas(&self) -> &[u8] {
        &self.canvas
    }

    /// Writes `image` as one CHW image into `out` (length [`PreprocessConfig::tensor_len`]) and returns its
    /// geometry.
    pub fn run(&mut self, image: &RgbImage, out: &mut [f32]) -> Geometry {
        let (w, h) = image.dimensions();
        self.run_region(image.as_raw(), w as usize * 3, 0, 0, w, h, out)
    }

    /// Like [`run`](Self::run) on the `w x h` region at `(x0, y0)` of a packed RGB buffer with row stride
    /// `stride` bytes (used for re-identification crops without copying them out first).
    #[allow(clippy::too_many_arguments)]
    pub fn run_region(
        &mut self,
        rgb: &[u8],
        stride: usize,
        x0: u32,
        y0: u32,
        w: u32,
        h: u32,
        out: &mut [f32],
    ) -> Geometry {
        let geom = self.geometry(w, h);
        let (iw, ih) = (self.config.width as usize, self.config.height as usize);
        assert_eq!(out.len(), 3 * iw * ih, "tensor slice length");
        if let ResizeMode::Letterbox { pad_value, .. } = self.config.resize {
            self.canvas.fill(pad_value);
        }
        let offset = (geom.pad_top as usize * iw + geom.pad_left as usize) * 3;
        let start = y0 as usize * stride + x0 as usize * 3;
        resize_linear(
            &rgb[start..],
            w as usize,
            h as usize,
            stride,
            &mut self.canvas[offset..],
            geom.resized_width as usize,
            geom.resized_height as usize,
            iw * 3,
            &mut self.resize_ws,
        );
        let plane = iw * ih;
        for c in 0..3 {
            let sc = self.src_channel[c];
            let lut = &self.lut[c];
            let dst = &mut out[c * plane..(c + 1) * plane];
            for (o, px) in dst.iter_mut().zip(self.canvas.chunks_exact(3)) {
                *o = lut[px[sc] as usize];
            }
        }
        geom
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn letterbox_top_left_by_hand() {
        // 768x576 into 416x416: r = 0.541666.., 768r = 416, 576r = 312 exactly.
        let g = letterbox_geometry(768, 576, 416, 416, Placement::TopLeft);
        assert_eq!(g.resized_width, 416);
        assert_eq!(g.resized_height, 312);
        assert_eq!((g.pad_left, g.pad_top), (0, 0));
        assert!((g.scale_x - 416.0 / 768.0).abs() < 1e-15);
        // 1920x1080: r = 416/1920 = 0.21666.., 1080r = 234.0 exactly -> 234 (int() truncates).
        let g = letterbox_geometry(1920, 1080, 416, 416, Placement::TopLeft);
        assert_eq!((g.resized_width, g.resized_height), (416, 234));
        // 640x481: r = 416/640 = 0.65, 481*0.65 = 312.65 -> truncated to 312 (YOLOX), rounded to 313 (v5).
        let g = letterbox_geometry(640, 481, 416, 416, Placement::TopLeft);
        assert_eq!(g.resized_height, 312);
        let (x, y) = g.to_original(65.0, 130.0);
        assert!((x - 100.0).abs() < 1e-9 && (y - 200.0).abs() < 1e-9);
    }

    #[test]
    fn letterbox_centered_by_hand() {
        // 1920x1080 into 640x640: r = 1/3, 1080/3 = 360, leftover 280 -> 140 above, 140 below.
        let g = letterbox_geometry(1920, 1080, 640, 640, Placement::Centered);
        assert_eq!((g.resized_width, g.resized_height), (640, 360));
        assert_eq!((g.pad_left, g.pad_top), (0, 140));
        let (x, y) = g.to_original(320.0, 320.0);
        assert!((x - 960.0).abs() < 1e-9 && (y - 540.0).abs() < 1e-9);
        // 640x481 into 416: 481*0.65 = 312.65 -> 313, leftover 103, 51.5 - 0.1 = 51.4 -> 51 above.
        let g = letterbox_geometry(640, 481, 416, 416, Placement::Centered);
        assert_eq!(g.resized_height, 313);
        assert_eq!(g.pad_top, 51);
        // Odd leftover of 1: 0.5 - 0.1 = 0.4 -> 0 before (the extra row goes after).
        let g = letterbox_geometry(100, 99, 100, 100, Placement::Centered);
        assert_eq!((g.resized_height, g.pad_top), (99, 0));
    }

    #[test]
    fn stretch_maps_back() {
        let g = stretch_geometry(768, 576, 352, 352);
        let (x, y) = g.to_original(352.0, 176.0);
        assert!((x - 768.0).abs() < 1e-9 && (y - 288.0).abs() < 1e-9);
    }

    #[test]
    fn taps_match_opencv_by_hand() {
        // 4 -> 2: scale 2, fx = (d + 0.5) * 2 - 0.5 = 0.5, 2.5 -> weights 1024/1024.
        let mut t = Vec::new();
        linear_taps(4, 2, true, &mut t);
        assert_eq!(
            t,
            vec![
                Tap {
                    src: 0,
                    w0: 1024,
                    w1: 1024
                },
                Tap {
                    src: 2,
                    w0: 1024,
                    w1: 1024
                }
            ]
        );
        // 2 -> 4 (upscale): fx = (d + 0.5) / 2 - 0.5 = -0.25, 0.25, 0.75, 1.25:
        // clamped to (0, 0), then 0.25, 0.75, then src 1 clamped to the last sample.
        linear_taps(2, 4, true, &mut t);
        assert_eq!(
            t[0],
            Tap {
                src: 0,
                w0: 2048,
                w1: 0
            }
        );
        assert_eq!(
            t[1],
            Tap {
                src: 0,
                w0: 1536,
                w1: 512
            }
        );
        assert_eq!(
            t[2],
            Tap {
                src: 0,
                w0: 512,
                w1: 1536
            }
        );
        assert_eq!(
            t[3],
            Tap {
                src: 1,
                w0: 2048,
                w1: 0
            }
        );
        // Rows keep their weights: row -1 / row 0 at 0.25 / 0.75 (OpenCV clips the row index instead).
        linear_taps(2, 4, false, &mut t);
        let t0 = Tap {
            src: -1,
            w0: 512,
            w1: 1536,
        };
        let t3 = Tap {
            src: 1,
            w0: 1536,
            w1: 512,
        };
        assert_eq!((t[0], t[3]), (t0, t3));
    }

    #[test]
    fn rows_outside_the_image_blend_with_themselves() {
        // A 3x2 image (one value per row, 3 channels equal) upscaled to 3x3: row 0 of the output has
        // fy = 0.5 * 2/3 - 0.5 = -1/6, so OpenCV blends source row "-1" (= row 0) with row 0 at weights
        // 341 / 1707 instead of taking row 0 at 2048. Columns 3 -> 3: weight 2048 on each column.
        // Source value 7 -> S = 7 * 2048 = 14336, S >> 4 = 896; 896 * 341 >> 16 = 4, 896 * 1707 >> 16 = 23,
        // (4 + 23 + 2) >> 2 = 7 (the same as 2048 would give: 896 * 2048 >> 16 = 28, (28 + 2) >> 2 = 7).
        let src = [[7u8; 9], [9u8; 9]].concat();
        let mut dst = [0u8; 27];
        resize_linear(
            &src,
            3,
            2,
            9,
            &mut dst,
            3,
            3,
            9,
            &mut ResizeWorkspace::default(),
        );
        assert_eq!(&dst[..9], &[7; 9]);
        // Middle row: fy = 1.5 * 2/3 - 0.5 = 0.5 -> rows 0 and 1 at 1024 / 1024:
        // (896 * 1024 >> 16) + (1152 * 1024 >> 16) = 14 + 18 = 32, (32 + 2) >> 2 = 8.
        assert_eq!(&dst[9..18], &[8; 9]);
        // Last row: fy = 2.5 * 2/3 - 0.5 = 1.1667 -> row 1 with row "2" (= row 1): 9.
        assert_eq!(&dst[18..], &[9; 9]);
    }

    #[test]
    fn resize_by_hand() {
        // One row of 2 pixels upscaled to 4x1: values 0 and 200 in every channel.
        // Column weights (2048,0), (1536,512), (512,1536), (2048,0) -> 0, 50, 150, 200.
        let src = [0u8, 0, 0, 200, 200, 200];
        let mut dst = [0u8; 12];
        let mut ws = ResizeWorkspace::default();
        resize_linear(&src, 2, 1, 6, &mut dst, 4, 1, 12, &mut ws);
        assert_eq!(dst, [0, 0, 0, 50, 50, 50, 150, 150, 150, 200, 200, 200]);
        // 3 -> 2 columns: scale 1.5, fx = 0.25 (w 1536/512) and 1.75 (src 1, w 512/1536).
        // Values 10, 20, 40: 10*.75 + 20*.25 = 12.5 and 20*.25 + 40*.75 = 35.
        // Fixed point: (10*1536 + 20*512) = 25600 -> >>4 = 1600, *2048 >> 16 = 50, (50 + 0 + 2) >> 2 = 13.
        let src = [10u8, 10, 10, 20, 20, 20, 40, 40, 40];
        let mut dst = [0u8; 6];
        resize_linear(&src, 3, 1, 9, &mut dst, 2, 1, 6, &mut ws);
        assert_eq!(dst, [13, 13, 13, 35, 35, 35]);
    }

    #[test]
    fn exact_half_is_area_mean() {
        // 2x2 block of 1, 2, 3, 5 (sum 11) -> (11 + 2) >> 2 = 3.
        let src = [1u8, 1, 1, 2, 2, 2, 3, 3, 3, 5, 5, 5];
        let mut dst = [0u8; 3];
        resize_linear(
            &src,
            2,
            2,
            6,
            &mut dst,
            1,
            1,
            3,
            &mut ResizeWorkspace::default(),
        );
        assert_eq!(dst, [3, 3, 3]);
    }

    #[test]
    fn tensor_layout_order_and_scaling() {
        // A 2x1 image into a 2x2 letterbox (top-left): the image fills row 0, row 1 is padding.
        let img = RgbImage::from_raw(2, 1, vec![10, 20, 30, 40, 50, 60]).unwrap();
        let mut p = Preprocessor::new(PreprocessConfig {
            width: 2,
            height: 2,
            resize: ResizeMode::Letterbox {
                placement: Placement::TopLeft,
                pad_value: 114,
            },
            order: ChannelOrder::Bgr,
            divisor: 1.0,
            mean: [0.0; 3],
            std: [1.0; 3],
        });
        let mut t = vec![0f32; 12];
        let g = p.run(&img, &mut t);
        assert_eq!((g.resized_width, g.resized_height), (2, 1));
        // Channel 0 = blue.
        assert_eq!(&t[0..4], &[30.0, 60.0, 114.0, 114.0]);
        assert_eq!(&t[4..8], &[20.0, 50.0, 114.0, 114.0]);
        assert_eq!(&t[8..12], &[10.0, 40.0, 114.0, 114.0]);
        // ImageNet normalisation of 255 in the red channel: (1 - 0.485) / 0.229.
        let img = RgbImage::from_raw(1, 1, vec![255, 0, 0]).unwrap();
        let mut p = Preprocessor::new(PreprocessConfig::imagenet(1, 1));
        let mut t = vec![0f32; 3];
        p.run(&img, &mut t);
        assert_eq!(t[0], (1.0f32 - 0.485) / 0.229);
        assert_eq!(t[1], (0.0f32 - 0.456) / 0.224);
    }
}
