//! Pixels: terrain, objects far to near with exact edge coverage, sensor noise; and frame encoding.

use super::texture::overlap;
use super::{FrameFormat, Scene};
use crate::error::{Error, Result};
use image::RgbImage;

impl Scene {
    /// Renders frame `k` (0-based).
    pub fn frame(&self, k: u32) -> RgbImage {
        let mut img = RgbImage::new(self.cfg.width, self.cfg.height);
        self.frame_into(k, &mut img);
        img
    }

    /// Renders frame `k` into `img` (resized if needed; reuses its buffer).
    ///
    /// # Panics
    /// When `k >= self.len()`.
    pub fn frame_into(&self, k: u32, img: &mut RgbImage) {
        assert!(
            k < self.cfg.frames,
            "frame {k} out of range 0..{}",
            self.cfg.frames
        );
        let (w, h) = (self.cfg.width as usize, self.cfg.height as usize);
        if img.width() as usize != w || img.height() as usize != h {
            *img = RgbImage::new(w as u32, h as u32);
        }
        let cam = self.camera(k);
        let mut acc = vec![[0.0f32; 3]; w * h];
        // Terrain.
        for v in 0..h {
            for u in 0..w {
                let (x, y) = self.image_to_world(k, u as f64 + 0.5, v as f64 + 0.5);
                acc[v * w + u] = self.background.sample(x - self.origin.0, y - self.origin.1);
            }
        }
        // Objects far to near, with exact area coverage at their edges (anti-aliased, so sub-pixel motion
        // moves the edges too).
        for &i in &self.order {
            let Some(b) = self.image_box(i, k) else {
                continue;
            };
            let o = &self.objects[i];
            let tex = &self.textures[i];
            let wb = o.world_box(k as i64).expect("image_box implies existence");
            let (sx, sy) = (tex.w as f64 / o.size.0, tex.h as f64 / o.size.1);
            paint_box(&mut acc, (w, h), &b, |u, v| {
                let wx = (u as f64 + 0.5 - w as f64 / 2.0) / cam.zoom + cam.cx;
                let wy = (v as f64 + 0.5 - h as f64 / 2.0) / cam.zoom + cam.cy;
                tex.sample((wx - wb.x1) * sx, (wy - wb.y1) * sy)
            });
        }
        // Occluders in front of everything, with the same edge coverage.
        for (j, tex) in self.occluder_textures.iter().enumerate() {
            let b = self.occluder_box(j, k);
            let r = self.occluders[j].rect;
            let (sx, sy) = (tex.w as f64 / r.width(), tex.h as f64 / r.height());
            paint_box(&mut acc, (w, h), &b, |u, v| {
                let wx = (u as f64 + 0.5 - w as f64 / 2.0) / cam.zoom + cam.cx;
                let wy = (v as f64 + 0.5 - h as f64 / 2.0) / cam.zoom + cam.cy;
                tex.sample((wx - r.x1) * sx, (wy - r.y1) * sy)
            });
        }
        // Sensor noise (a new draw every frame) and quantisation.
        let noise = self.cfg.noise as f32;
        let seed = self.noise_seed ^ crate::rng::mix(k as u64 + 1);
        let buf: &mut [u8] = img;
        for (idx, p) in acc.iter().enumerate() {
            let bits = crate::rng::mix(seed ^ idx as u64);
            for ch in 0..3 {
                let r = ((bits >> (ch * 21)) & 0x1F_FFFF) as f32 / 0x1F_FFFF as f32;
                let val = p[ch] + noise * (2.0 * r - 1.0);
                buf[idx * 3 + ch] = val.round().clamp(0.0, 255.0) as u8;
            }
        }
    }

    /// The encoded bytes of frame `k` in the configured format.
    pub fn encode_frame(&self, k: u32) -> Result<Vec<u8>> {
        encode(&self.frame(k), self.cfg.format, self.cfg.jpeg_quality)
    }
}

/// Blends the colour `colour(u, v)` into the pixels of image box `b` by each pixel's exact coverage (objects
/// and occluders alike).
fn paint_box(
    acc: &mut [[f32; 3]],
    (w, h): (usize, usize),
    b: &crate::BBox,
    colour: impl Fn(usize, usize) -> [f32; 3],
) {
    let u0 = b.x1.max(0.0).floor() as usize;
    let v0 = b.y1.max(0.0).floor() as usize;
    let u1 = (b.x2.min(w as f64).ceil().max(0.0) as usize).min(w);
    let v1 = (b.y2.min(h as f64).ceil().max(0.0) as usize).min(h);
    for v in v0..v1 {
        let cy = overlap(v as f64, v as f64 + 1.0, b.y1, b.y2);
        for u in u0..u1 {
            let a = (cy * overlap(u as f64, u as f64 + 1.0, b.x1, b.x2)) as f32;
            if a <= 0.0 {
                continue;
            }
            let c = colour(u, v);
            let p = &mut acc[v * w + u];
            for ch in 0..3 {
                p[ch] += (c[ch] - p[ch]) * a;
            }
        }
    }
}

/// Encodes an image as JPEG or PNG.
pub fn encode(img: &RgbImage, format: FrameFormat, jpeg_quality: u8) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    let res = match format {
        FrameFormat::Jpeg => {
            image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, jpeg_quality)
                .encode_image(img)
        }
        FrameFormat::Png => img.write_with_encoder(image::codecs::png::PngEncoder::new(&mut out)),
    };
    res.map_err(|e| Error::caused("encoding a frame", e))?;
    Ok(out)
}
