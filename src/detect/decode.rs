//! Raw network outputs to scored candidate boxes, in network-input pixels.
//!
//! Every decoder scores each allowed class of each anchor separately (`score = objectness x class`, or the
//! class score alone for YOLOv8) and keeps candidates whose score is **strictly** above the confidence
//! threshold, as the YOLOX ONNX demo's class-aware `multiclass_nms` and the reference pipeline do. One anchor
//! can therefore yield boxes of several classes; class-aware NMS then treats classes independently.
//!
//! | arch | output | layout per anchor |
//! |---|---|---|
//! | YOLOX | `[1, N, 5 + C]` | `dx, dy, dw, dh, obj, cls..`; grid offsets and strides 8/16/32 applied here |
//! | YOLOv5 / v7 | `[1, N, 5 + C]` | `cx, cy, w, h` (pixels, anchors baked in), `obj, cls..` |
//! | YOLOv8 / v11 | `[1, 4 + C, N]` | `cx, cy, w, h, cls..` (channel-major, no objectness) |
//! | FastestDet | `[1, 5 + C, H, W]` | `obj, tx, ty, tw, th, cls..` per cell; `tanh` offsets, `sigmoid` sizes |

use super::Candidate;
use crate::{Error, Result};

/// Which decoder to apply (and which preprocessing the model expects).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Arch {
    /// YOLOX (anchor-free, `[N, 85]`, raw grid offsets).
    Yolox,
    /// YOLOv5 / YOLOv7 (`[N, 85]`, boxes decoded in the graph).
    Yolov5,
    /// YOLOv8 / YOLO11 (`[84, N]`, no objectness).
    Yolov8,
    /// FastestDet (`[85, H, W]`).
    FastestDet,
}

impl Arch {
    /// Parses `yolox`, `yolov5` (or `yolov7`), `yolov8` (or `yolov11`, `yolo11`), `fastestdet`.
    pub fn parse(s: &str) -> Result<Arch> {
        match s.to_ascii_lowercase().as_str() {
            "yolox" => Ok(Arch::Yolox),
            "yolov5" | "yolov7" => Ok(Arch::Yolov5),
            "yolov8" | "yolov11" | "yolo11" => Ok(Arch::Yolov8),
            "fastestdet" => Ok(Arch::FastestDet),
            other => Err(Error::config(format!(
                "unknown detector architecture `{other}`: expected yolox, yolov5, yolov7, yolov8, yolov11 or fastestdet"
            ))),
        }
    }

    /// The name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Arch::Yolox => "yolox",
            Arch::Yolov5 => "yolov5",
            Arch::Yolov8 => "yolov8",
            Arch::FastestDet => "fastestdet",
        }
    }
}

impl std::str::FromStr for Arch {
    type Err = Error;
    fn from_str(s: &str) -> Result<Arch> {
        Arch::parse(s)
    }
}

/// Thresholds and the class filter shared by the decoders.
#[derive(Debug, Clone, Copy)]
pub struct DecodeParams<'a> {
    /// Keep candidates with score strictly above this.
    pub conf: f32,
    /// `allowed[c]` says whether class `c` is wanted; `None` = every class.
    pub allowed: Option<&'a [bool]>,
}

impl DecodeParams<'_> {
    #[inline]
    fn wants(&self, class: usize) -> bool {
        self.allowed
            .is_none_or(|a| a.get(class).copied().unwrap_or(false))
    }
}

fn shape_error(arch: Arch, shape: &[usize], expected: &str) -> Error {
    Error::Other(format!(
        "{} decoder: model output has shape {shape:?}, expected {expected}; is --arch right?",
        arch.name()
    ))
}

/// Strips leading batch dimensions of size 1.
fn squeeze_batch(shape: &[usize]) -> &[usize] {
    let mut s = shape;
    while s.len() > 2 && s[0] == 1 {
        s = &s[1..];
    }
    s
}

#[inline]
fn push_xywh(out: &mut Vec<Candidate>, cx: f32, cy: f32, w: f32, h: f32, score: f32, class: usize) {
    out.push(Candidate {
        bbox: [cx - w / 2.0, cy - h / 2.0, cx + w / 2.0, cy + h / 2.0],
        score,
        class: class as u32,
    });
}

/// Decodes a model output into candidates (appended to `out`, in input pixels).
///
/// `input_w x input_h` is the network input size (YOLOX's grids and FastestDet's normalised boxes use it).
pub fn decode(
    arch: Arch,
    data: &[f32],
    shape: &[usize],
    input_w: usize,
    input_h: usize,
    params: &DecodeParams,
    out: &mut Vec<Candidate>,
) -> Result<()> {
    match arch {
        Arch::Yolox => decode_yolox(data, shape, input_w, input_h, &[8, 16, 32], params, out),
        Arch::Yolov5 => decode_yolov5(data, shape, params, out),
        Arch::Yolov8 => decode_yolov8(data, shape, params, out),
        Arch::FastestDet => decode_fastestdet(data, shape, input_w, input_h, params, out),
    }
}

/// YOLOX: `cx = (dx + gx) * s`, `cy = (dy + gy) * s`, `w = exp(dw) * s`, `h = exp(dh) * s`, in f32 as the
/// reference computes them; anchors ordered stride by stride, each grid row-major.
pub fn decode_yolox(
    data: &[f32],
    shape: &[usize],
    input_w: usize,
    input_h: usize,
    strides: &[usize],
    params: &DecodeParams,
    out: &mut Vec<Candidate>,
) -> Result<()> {
    let s = squeeze_batch(shape);
    if s.len() != 2 || s[1] < 6 {
        return Err(shape_error(Arch::Yolox, shape, "[1, anchors, 5 + classes]"));
    }
    let (n, ch) = (s[0], s[1]);
    let expected: usize = strides
        .iter()
        .map(|st| (input_w / st) * (input_h / st))
        .sum();
    if n != expected {
        return Err(Error::Other(format!(
            "yolox decoder: model output has {n} anchors, but a {input_w}x{input_h} input with strides {strides:?} \
             gives {expected}; pass the model's --input-size"
        )));
    }
    let nc = ch - 5;
    let mut a = 0;
    for &st in strides {
        let (gw, gh) = (input_w / st, input_h / st);
        let sf = st as f32;
        for gy in 0..gh {
            for gx in 0..gw {
                let p = &data[a * ch..(a + 1) * ch];
                a += 1;
                let obj = p[4];
                // Cheap reject before the exp: scores are obj * cls <= obj.
                if obj <= params.conf {
                    continue;
                }
                let mut decoded = None;
                for c in 0..nc {
                    let score = obj * p[5 + c];
                    if score > params.conf && params.wants(c) {
                        let (cx, cy, w, h) = *decoded.get_or_insert_with(|| {
                            (
                                (p[0] + gx as f32) * sf,
                                (p[1] + gy as f32) * sf,
                                p[2].exp() * sf,
                                p[3].exp() * sf,
                            )
                        });
                        push_xywh(out, cx, cy, w, h, score, c);
                    }
                }
            }
        }
    }
    Ok(())
}

/// YOLOv5 / v7: rows of `cx, cy, w, h, obj, cls..` in input pixels.
pub fn decode_yolov5(
    data: &[f32],
    shape: &[usize],
    params: &DecodeParams,
    out: &mut Vec<Candidate>,
) -> Result<()> {
    let s = squeeze_batch(shape);
    if s.len() != 2 || s[1] < 6 {
        return Err(shape_error(
            Arch::Yolov5,
            shape,
            "[1, anchors, 5 + classes]",
        ));
    }
    let (n, ch) = (s[0], s[1]);
    for p in data[..n * ch].chunks_exact(ch) {
        let obj = p[4];
        if obj <= params.conf {
            continue;
        }
        for c in 0..ch - 5 {
            let score = obj * p[5 + c];
            if score > params.conf && params.wants(c) {
                push_xywh(out, p[0], p[1], p[2], p[3], score, c);
            }
        }
    }
    Ok(())
}

/// YOLOv8 / v11: channel-major `[4 + C, N]`, class scores without objectness.
pub fn decode_yolov8(
    data: &[f32],
    shape: &[usize],
    params: &DecodeParams,
    out: &mut Vec<Candidate>,
) -> Result<()> {
    let s = squeeze_batch(shape);
    if s.len() != 2 || s[0] < 5 || s[0] > s[1] {
        return Err(shape_error(
            Arch::Yolov8,
            shape,
            "[1, 4 + classes, anchors]",
        ));
    }
    let (ch, n) = (s[0], s[1]);
    let at = |c: usize, i: usize| data[c * n + i];
    for i in 0..n {
        for c in 0..ch - 4 {
            let score = at(4 + c, i);
            if score > params.conf && params.wants(c) {
                push_xywh(out, at(0, i), at(1, i), at(2, i), at(3, i), score, c);
            }
        }
    }
    Ok(())
}

#[inline]
fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

/// FastestDet: per cell `(gx, gy)` of an `H x W` map, `cx = (gx + tanh(tx)) / W`, `cy = (gy + tanh(ty)) / H`,
/// `w = sigmoid(tw)`, `h = sigmoid(th)` as fractions of the input; score `obj^0.6 * cls^0.4` (FastestDet's
/// demo).
pub fn decode_fastestdet(
    data: &[f32],
    shape: &[usize],
    input_w: usize,
    input_h: usize,
    params: &DecodeParams,
    out: &mut Vec<Candidate>,
) -> Result<()> {
    let mut s = shape;
    while s.len() > 3 && s[0] == 1 {
        s = &s[1..];
    }
    if s.len() != 3 || s[0] < 6 {
        return Err(shape_error(
            Arch::FastestDet,
            shape,
            "[1, 5 + classes, H, W]",
        ));
    }
    let (ch, gh, gw) = (s[0], s[1], s[2]);
    let plane = gh * gw;
    let (iw, ih) = (input_w as f32, input_h as f32);
    for gy in 0..gh {
        for gx in 0..gw {
            let at = |c: usize| data[c * plane + gy * gw + gx];
            let obj = at(0);
            let mut decoded = None;
            for c in 0..ch - 5 {
                let score = obj.powf(0.6) * at(5 + c).powf(0.4);
                if score > params.conf && params.wants(c) {
                    let (cx, cy, w, h) = *decoded.get_or_insert_with(|| {
                        (
                            (gx as f32 + at(1).tanh()) / gw as f32 * iw,
                            (gy as f32 + at(2).tanh()) / gh as f32 * ih,
                            sigmoid(at(3)) * iw,
                            sigmoid(at(4)) * ih,
                        )
                    });
                    push_xywh(out, cx, cy, w, h, score, c);
                }
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const ALL: DecodeParams = DecodeParams {
        conf: 0.3,
        allowed: None,
    };

    #[test]
    fn yolox_grid_by_hand() {
        // Input 32x16, strides [8, 16]: grids 4x2 and 2x1 -> 10 anchors, 2 classes (7 channels).
        let ch = 7;
        let mut t = vec![0f32; 10 * ch];
        // Anchor 5 = stride 8, gy 1, gx 1: dx 0.5, dy 0.25, dw = dh = ln 2 -> w = h = 16.
        let a = 5;
        t[a * ch..(a + 1) * ch].copy_from_slice(&[0.5, 0.25, 2f32.ln(), 2f32.ln(), 0.8, 0.5, 0.9]);
        // Anchor 9 = stride 16, gy 0, gx 1: below the threshold (0.5 * 0.5 = 0.25).
        t[9 * ch..10 * ch].copy_from_slice(&[0.0, 0.0, 0.0, 0.0, 0.5, 0.5, 0.5]);
        let mut out = Vec::new();
        decode_yolox(&t, &[1, 10, ch], 32, 16, &[8, 16], &ALL, &mut out).unwrap();
        // cx = (0.5 + 1) * 8 = 12, cy = (0.25 + 1) * 8 = 10, w = h = 16.
        assert_eq!(out.len(), 2);
        assert_eq!(out[0].class, 0);
        assert!((out[0].score - 0.4).abs() < 1e-7);
        let b = out[0].bbox;
        for (got, want) in b.iter().zip([4.0, 2.0, 20.0, 18.0]) {
            assert!((got - want).abs() < 1e-5, "{b:?}");
        }
        assert_eq!(out[1].class, 1);
        assert!((out[1].score - 0.72).abs() < 1e-6);
        // Class filter: only class 1.
        out.clear();
        let allowed = [false, true];
        let p = DecodeParams {
            conf: 0.3,
            allowed: Some(&allowed),
        };
        decode_yolox(&t, &[1, 10, ch], 32, 16, &[8, 16], &p, &mut out).unwrap();
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].class, 1);
        // Wrong anchor count is an error naming the input size.
        let e = decode_yolox(&t, &[1, 10, ch], 64, 16, &[8, 16], &ALL, &mut out).unwrap_err();
        assert!(e.to_string().contains("--input-size"));
    }

    #[test]
    fn yolov5_rows_by_hand() {
        // 2 anchors, 1 class: cx, cy, w, h, obj, cls.
        let t = [
            100.0, 50.0, 20.0, 10.0, 0.9, 0.5, 1.0, 1.0, 1.0, 1.0, 0.2, 1.0,
        ];
        let mut out = Vec::new();
        decode_yolov5(&t, &[1, 2, 6], &ALL, &mut out).unwrap();
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].bbox, [90.0, 45.0, 110.0, 55.0]);
        assert!((out[0].score - 0.45).abs() < 1e-7);
    }

    #[test]
    fn yolov8_channel_major_by_hand() {
        // 6 anchors (the last 3 empty), 2 classes: channels cx, cy, w, h, c0, c1, each a row of 6.
        #[rustfmt::skip]
        let t = [
            10.0, 20.0, 30.0, 0.0, 0.0, 0.0,   // cx
            5.0, 5.0, 5.0, 0.0, 0.0, 0.0,      // cy
            4.0, 4.0, 4.0, 0.0, 0.0, 0.0,      // w
            2.0, 2.0, 2.0, 0.0, 0.0, 0.0,      // h
            0.1, 0.9, 0.2, 0.0, 0.0, 0.0,      // class 0
            0.5, 0.1, 0.31, 0.0, 0.0, 0.0,     // class 1
        ];
        let mut out = Vec::new();
        decode_yolov8(&t, &[1, 6, 6], &ALL, &mut out).unwrap();
        let got: Vec<(u32, f32, f32)> = out.iter().map(|c| (c.class, c.score, c.bbox[0])).collect();
        assert_eq!(got, vec![(1, 0.5, 8.0), (0, 0.9, 18.0), (1, 0.31, 28.0)]);
        // A [N, 84] tensor by mistake is rejected.
        assert!(decode_yolov8(&t[..18], &[1, 6, 3], &ALL, &mut out).is_err());
    }

    #[test]
    fn fastestdet_cell_by_hand() {
        // 2x2 map, 1 class, input 100x100. Cell (gx 1, gy 0): obj 0.8, tx = ty = 0 (tanh 0 = 0),
        // tw = th = 0 (sigmoid 0.5), class 0.9: cx = (1 + 0) / 2 * 100 = 50, cy = 0, w = h = 50,
        // score = 0.8^0.6 * 0.9^0.4.
        let (ch, plane) = (6, 4);
        let mut t = vec![0f32; ch * plane];
        let cell = 1; // gy 0, gx 1
        t[cell] = 0.8;
        t[5 * plane + cell] = 0.9;
        let mut out = Vec::new();
        decode_fastestdet(&t, &[1, 6, 2, 2], 100, 100, &ALL, &mut out).unwrap();
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].bbox, [25.0, -25.0, 75.0, 25.0]);
        let want = 0.8f32.powf(0.6) * 0.9f32.powf(0.4);
        assert!((out[0].score - want).abs() < 1e-7);
    }

    #[test]
    fn arch_names() {
        assert_eq!(Arch::parse("YOLOX").unwrap(), Arch::Yolox);
        assert_eq!(Arch::parse("yolov7").unwrap(), Arch::Yolov5);
        assert_eq!(Arch::parse("yolo11").unwrap(), Arch::Yolov8);
        assert!(
            Arch::parse("ssd")
                .unwrap_err()
                .to_string()
                .contains("fastestdet")
        );
    }
}
