//! Drawing on frames: boxes, ids in stable per-id colours, short trails and a text overlay.
//!
//! Everything draws into an [`image::RgbImage`] in place and clips at the image border, so boxes that
//! leave the frame are fine. Text uses the embedded font through plotters' bitmap backend.
//!
//! ```
//! use kestrel::viz::draw::{Annotator, id_colour};
//! use kestrel::{BBox, Track, TrackState};
//! let mut img = image::RgbImage::new(120, 80);
//! let track = Track { id: 3, bbox: BBox::new(10.0, 10.0, 50.0, 60.0), score: 0.9, class: 0,
//!                     state: TrackState::Tracked, age: 1, hits: 1, time_since_update: 0, det_index: None };
//! let mut ann = Annotator::new(12);
//! ann.annotate(&mut img, &[track], &["frame 1".to_string()]);
//! assert_eq!(*img.get_pixel(10, 30), id_colour(3));   // the box's left edge
//! ```

use crate::geometry::BBox;
use crate::types::Track;
use image::{Rgb, RgbImage};
use plotters::prelude::*;
use std::collections::{HashMap, VecDeque};

/// The colour of warning labels (a track's time to collision below `kestrel track --ttc-warn`): the
/// palette's pure red, [`hsv_to_rgb`]`(0, 1, 1)`, which [`id_colour`] never gives (its saturation is at
/// most 0.85).
pub const WARNING: Rgb<u8> = Rgb([255, 0, 0]);

/// A colour for an id that never changes between frames or runs: hues step by the golden angle so
/// consecutive ids are far apart, and saturation/brightness alternate to separate ids of similar hue.
pub fn id_colour(id: u64) -> Rgb<u8> {
    let hue = (id as f64 * 0.618_033_988_749_895 + 0.12).fract();
    let sat = if (id / 3) % 2 == 0 { 0.85 } else { 0.6 };
    let val = if (id / 6) % 2 == 0 { 1.0 } else { 0.85 };
    hsv_to_rgb(hue, sat, val)
}

/// HSV (all in `[0, 1]`) to 8-bit RGB.
pub fn hsv_to_rgb(h: f64, s: f64, v: f64) -> Rgb<u8> {
    let h6 = (h.rem_euclid(1.0)) * 6.0;
    let i = h6.floor() as i32 % 6;
    let f = h6 - h6.floor();
    let (p, q, t) = (v * (1.0 - s), v * (1.0 - s * f), v * (1.0 - s * (1.0 - f)));
    let (r, g, b) = match i {
        0 => (v, t, p),
        1 => (q, v, p),
        2 => (p, v, t),
        3 => (p, q, v),
        4 => (t, p, v),
        _ => (v, p, q),
    };
    let c = |x: f64| (x * 255.0).round().clamp(0.0, 255.0) as u8;
    Rgb([c(r), c(g), c(b)])
}

/// Fills the pixel rectangle `[x0, x1) x [y0, y1)` (clipped), blending `colour` with weight `alpha`.
pub fn fill_rect(
    img: &mut RgbImage,
    x0: i64,
    y0: i64,
    x1: i64,
    y1: i64,
    colour: Rgb<u8>,
    alpha: f32,
) {
    let (w, h) = (img.width() as i64, img.height() as i64);
    let (xa, xb) = (x0.clamp(0, w), x1.clamp(0, w));
    let (ya, yb) = (y0.clamp(0, h), y1.clamp(0, h));
    let alpha = alpha.clamp(0.0, 1.0);
    for y in ya..yb {
        for x in xa..xb {
            let p = img.get_pixel_mut(x as u32, y as u32);
            for c in 0..3 {
                p.0[c] =
                    (p.0[c] as f32 + (colour.0[c] as f32 - p.0[c] as f32) * alpha).round() as u8;
            }
        }
    }
}

/// Draws the outline of a box, `thickness` pixels wide, inside the box's pixel extent (the outer edge is
/// at the pixels holding `x1`, `y1`, `x2 - 1`, `y2 - 1` after rounding).
pub fn draw_box(img: &mut RgbImage, bbox: &BBox, colour: Rgb<u8>, thickness: u32) {
    if !(bbox.x1.is_finite() && bbox.y1.is_finite() && bbox.x2.is_finite() && bbox.y2.is_finite()) {
        return;
    }
    let t = thickness.max(1) as i64;
    let x0 = bbox.x1.round() as i64;
    let y0 = bbox.y1.round() as i64;
    let x1 = (bbox.x2.round() as i64).max(x0 + 1);
    let y1 = (bbox.y2.round() as i64).max(y0 + 1);
    fill_rect(img, x0, y0, x1, (y0 + t).min(y1), colour, 1.0);
    fill_rect(img, x0, (y1 - t).max(y0), x1, y1, colour, 1.0);
    fill_rect(img, x0, y0, (x0 + t).min(x1), y1, colour, 1.0);
    fill_rect(img, (x1 - t).max(x0), y0, x1, y1, colour, 1.0);
}

/// Draws a dashed box outline one pixel wide (ground truth in the demo preview).
pub fn draw_dashed_box(img: &mut RgbImage, bbox: &BBox, colour: Rgb<u8>) {
    let x0 = bbox.x1.round() as i64;
    let y0 = bbox.y1.round() as i64;
    let x1 = (bbox.x2.round() as i64 - 1).max(x0);
    let y1 = (bbox.y2.round() as i64 - 1).max(y0);
    let mut put = |x: i64, y: i64| {
        if x >= 0 && y >= 0 && x < img.width() as i64 && y < img.height() as i64 {
            img.put_pixel(x as u32, y as u32, colour);
        }
    };
    for x in x0..=x1 {
        if (x - x0) % 6 < 3 {
            put(x, y0);
            put(x, y1);
        }
    }
    for y in y0..=y1 {
        if (y - y0) % 6 < 3 {
            put(x0, y);
            put(x1, y);
        }
    }
}

/// Draws a line of `thickness` pixels from `a` to `b` (square brush stepped along the segment).
pub fn draw_line(
    img: &mut RgbImage,
    a: (f64, f64),
    b: (f64, f64),
    colour: Rgb<u8>,
    thickness: u32,
) {
    if ![a.0, a.1, b.0, b.1].iter().all(|v| v.is_finite()) {
        return;
    }
    let steps = ((b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil() as i64).clamp(1, 100_000);
    let r = thickness.max(1) as i64;
    for s in 0..=steps {
        let t = s as f64 / steps as f64;
        let x = (a.0 + (b.0 - a.0) * t).round() as i64 - r / 2;
        let y = (a.1 + (b.1 - a.1) * t).round() as i64 - r / 2;
        fill_rect(img, x, y, x + r, y + r, colour, 1.0);
    }
}

/// The size in pixels of `text` at font size `size_px`.
pub fn text_size(text: &str, size_px: f64) -> (u32, u32) {
    super::register_font();
    let font = FontDesc::new(
        FontFamily::Name(super::FONT_FAMILY),
        size_px,
        FontStyle::Normal,
    );
    match font.box_size(text) {
        Ok((w, h)) => (w, h),
        // Estimation only fails for an unregistered family, which register_font rules out.
        Err(_) => ((text.len() as f64 * size_px * 0.6) as u32, size_px as u32),
    }
}

/// Draws `text` with its top-left corner at `(x, y)`, `size_px` high, in `colour`.
pub fn draw_text(img: &mut RgbImage, x: i32, y: i32, text: &str, size_px: f64, colour: Rgb<u8>) {
    super::register_font();
    let (w, h) = img.dimensions();
    let backend = BitMapBackend::with_buffer(img.as_mut(), (w, h));
    let root = backend.into_drawing_area();
    let c = RGBColor(colour.0[0], colour.0[1], colour.0[2]);
    let style = TextStyle::from((super::FONT_FAMILY, size_px).into_font()).color(&c);
    // Drawing clips at the border; an error can only come from the font, which is embedded.
    let _ = root.draw_text(text, &style, (x, y));
    let _ = root.present();
}

/// How a label looks: font size, text colour, background colour and its opacity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LabelStyle {
    /// Font size in pixels.
    pub size_px: f64,
    /// Text colour.
    pub fg: Rgb<u8>,
    /// Background colour.
    pub bg: Rgb<u8>,
    /// Background opacity in `[0, 1]`.
    pub bg_alpha: f32,
}

/// Draws `text` on a filled label background with a small padding, top-left at `(x, y)`; returns the
/// label's size.
pub fn draw_label(
    img: &mut RgbImage,
    x: i32,
    y: i32,
    text: &str,
    style: &LabelStyle,
) -> (u32, u32) {
    let (tw, th) = text_size(text, style.size_px);
    let pad = (style.size_px / 5.0).ceil() as i32;
    let (lw, lh) = (tw as i32 + 2 * pad, th as i32 + 2 * pad);
    fill_rect(
        img,
        x as i64,
        y as i64,
        (x + lw) as i64,
        (y + lh) as i64,
        style.bg,
        style.bg_alpha,
    );
    draw_text(img, x + pad, y + pad, text, style.size_px, style.fg);
    (lw as u32, lh as u32)
}

/// Black or white, whichever reads better on `bg`.
pub fn contrast_text(bg: Rgb<u8>) -> Rgb<u8> {
    let l = 0.299 * bg.0[0] as f64 + 0.587 * bg.0[1] as f64 + 0.114 * bg.0[2] as f64;
    if l > 140.0 {
        Rgb([0, 0, 0])
    } else {
        Rgb([255, 255, 255])
    }
}

/// Short trails: the last few box centres of every id.
#[derive(Debug, Clone)]
pub struct Trails {
    len: usize,
    points: HashMap<u64, VecDeque<(f64, f64)>>,
    last_seen: HashMap<u64, u64>,
    frame: u64,
}

impl Trails {
    /// Trails of at most `len` points.
    pub fn new(len: usize) -> Self {
        Trails {
            len: len.max(2),
            points: HashMap::new(),
            last_seen: HashMap::new(),
            frame: 0,
        }
    }

    /// Adds this frame's tracks; ids unseen for `len` frames are forgotten.
    pub fn update(&mut self, tracks: &[Track]) {
        self.frame += 1;
        for t in tracks {
            let q = self.points.entry(t.id).or_default();
            q.push_back(t.bbox.center());
            while q.len() > self.len {
                q.pop_front();
            }
            self.last_seen.insert(t.id, self.frame);
        }
        let (frame, len) = (self.frame, self.len as u64);
        let stale: Vec<u64> = self
            .last_seen
            .iter()
            .filter(|&(_, &seen)| frame - seen > len)
            .map(|(&id, _)| id)
            .collect();
        for id in stale {
            self.last_seen.remove(&id);
            self.points.remove(&id);
        }
    }

    /// The stored centres of `id`, oldest first.
    pub fn points(&self, id: u64) -> Option<&VecDeque<(f64, f64)>> {
        self.points.get(&id)
    }

    /// Draws every trail in its id's colour.
    pub fn draw(&self, img: &mut RgbImage) {
        let mut ids: Vec<&u64> = self.points.keys().collect();
        ids.sort();
        for id in ids {
            let pts = &self.points[id];
            let colour = id_colour(*id);
            for pair in pts.iter().collect::<Vec<_>>().windows(2) {
                draw_line(img, *pair[0], *pair[1], colour, 2);
            }
        }
    }
}

/// Draws tracks the same way on every frame: box and id label in the id's colour, a trail, and an overlay
/// panel of text lines in the top-left corner (frame number, latency, FPS, ...).
#[derive(Debug, Clone)]
pub struct Annotator {
    trails: Trails,
    /// Font size of labels and overlay, in pixels.
    pub font_px: f64,
    /// Box outline thickness in pixels.
    pub thickness: u32,
}

impl Annotator {
    /// An annotator keeping trails of `trail_len` frames; sizes suit a 640-pixel-wide frame.
    pub fn new(trail_len: usize) -> Self {
        Annotator {
            trails: Trails::new(trail_len),
            font_px: 13.0,
            thickness: 2,
        }
    }

    /// Sizes the text and lines for a frame `width` pixels wide.
    pub fn for_width(trail_len: usize, width: u32) -> Self {
        let s = (width as f64 / 640.0).clamp(0.5, 4.0);
        Annotator {
            trails: Trails::new(trail_len),
            font_px: (13.0 * s).round().max(11.0),
            thickness: (2.0 * s).round().max(1.0) as u32,
        }
    }

    /// Draws `tracks` (and their trails) and the `overlay` lines on `img`.
    pub fn annotate(&mut self, img: &mut RgbImage, tracks: &[Track], overlay: &[String]) {
        self.annotate_with_notes(img, tracks, &[], overlay);
    }

    /// [`annotate`](Self::annotate), and `notes[i]` (when given; `notes` may be shorter than `tracks`) as a
    /// label in [`WARNING`] just under `tracks[i]`'s box, left-aligned with it (`kestrel track --ttc`'s
    /// `TTC 1.4 s` on tracks closing in fast).
    ///
    /// ```
    /// use kestrel::viz::draw::{Annotator, WARNING};
    /// use kestrel::{BBox, Track, TrackState};
    /// let mut img = image::RgbImage::new(160, 120);
    /// let track = Track { id: 3, bbox: BBox::new(10.0, 10.0, 50.0, 60.0), score: 0.9, class: 0,
    ///                     state: TrackState::Tracked, age: 1, hits: 1, time_since_update: 0, det_index: None };
    /// Annotator::new(12).annotate_with_notes(&mut img, &[track], &[Some("TTC 1.4 s".into())], &[]);
    /// assert_eq!(*img.get_pixel(11, 63), WARNING); // the label's background under the box
    /// ```
    pub fn annotate_with_notes(
        &mut self,
        img: &mut RgbImage,
        tracks: &[Track],
        notes: &[Option<String>],
        overlay: &[String],
    ) {
        self.trails.update(tracks);
        self.trails.draw(img);
        for t in tracks {
            let colour = id_colour(t.id);
            draw_box(img, &t.bbox, colour, self.thickness);
            let label = t.id.to_string();
            let (_, lh) = text_size(&label, self.font_px);
            let y = (t.bbox.y1.round() as i32 - lh as i32 - 4).max(0);
            let style = LabelStyle {
                size_px: self.font_px,
                fg: contrast_text(colour),
                bg: colour,
                bg_alpha: 1.0,
            };
            draw_label(img, t.bbox.x1.round() as i32, y, &label, &style);
        }
        // After every box, so that no box is drawn over a warning.
        for (t, note) in tracks.iter().zip(notes) {
            let Some(note) = note else { continue };
            let style = LabelStyle {
                size_px: self.font_px,
                fg: contrast_text(WARNING),
                bg: WARNING,
                bg_alpha: 1.0,
            };
            let y = t.bbox.y2.round() as i32 + self.thickness as i32;
            draw_label(img, t.bbox.x1.round() as i32, y, note, &style);
        }
        self.overlay(img, overlay);
    }

    /// Draws the overlay panel only.
    pub fn overlay(&self, img: &mut RgbImage, lines: &[String]) {
        let style = LabelStyle {
            size_px: self.font_px,
            fg: Rgb([255, 255, 255]),
            bg: Rgb([0, 0, 0]),
            bg_alpha: 0.6,
        };
        let mut y = 4;
        for line in lines {
            let (_, h) = draw_label(img, 4, y, line, &style);
            y += h as i32;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hsv_primaries() {
        assert_eq!(hsv_to_rgb(0.0, 1.0, 1.0), Rgb([255, 0, 0]));
        assert_eq!(hsv_to_rgb(1.0 / 3.0, 1.0, 1.0), Rgb([0, 255, 0]));
        assert_eq!(hsv_to_rgb(2.0 / 3.0, 1.0, 1.0), Rgb([0, 0, 255]));
        assert_eq!(hsv_to_rgb(0.5, 0.0, 0.5), Rgb([128, 128, 128]));
    }

    #[test]
    fn box_outline_pixels() {
        let mut img = RgbImage::new(20, 20);
        let red = Rgb([255, 0, 0]);
        draw_box(&mut img, &BBox::new(2.0, 3.0, 12.0, 9.0), red, 1);
        // Corners of the outline and an untouched interior pixel.
        assert_eq!(*img.get_pixel(2, 3), red);
        assert_eq!(*img.get_pixel(11, 8), red);
        assert_eq!(*img.get_pixel(11, 3), red);
        assert_eq!(*img.get_pixel(5, 5), Rgb([0, 0, 0]));
        assert_eq!(*img.get_pixel(12, 5), Rgb([0, 0, 0]));
        let count = img.pixels().filter(|p| **p == red).count();
        assert_eq!(count, 2 * 10 + 2 * 6 - 4);
    }

    #[test]
    fn drawing_outside_the_image_is_clipped() {
        let mut img = RgbImage::new(10, 10);
        draw_box(
            &mut img,
            &BBox::new(-50.0, -50.0, 500.0, 5.0),
            Rgb([1, 2, 3]),
            3,
        );
        draw_line(
            &mut img,
            (-100.0, -100.0),
            (200.0, 200.0),
            Rgb([9, 9, 9]),
            2,
        );
        draw_text(&mut img, 8, 8, "clipped text", 20.0, Rgb([255, 255, 255]));
        draw_box(
            &mut img,
            &BBox::new(f64::NAN, 0.0, 1.0, 1.0),
            Rgb([1, 2, 3]),
            1,
        );
    }

    #[test]
    fn text_leaves_ink_inside_its_measured_box() {
        let mut img = RgbImage::new(120, 40);
        let (w, h) = text_size("ID 42", 16.0);
        assert!(w > 20 && w < 80 && (10..=24).contains(&h), "{w}x{h}");
        draw_text(&mut img, 10, 10, "ID 42", 16.0, Rgb([255, 255, 255]));
        let mut inked = 0;
        for (x, y, p) in img.enumerate_pixels() {
            if p.0[0] > 0 {
                inked += 1;
                assert!(
                    x >= 9 && x <= 10 + w + 2 && y >= 6 && y <= 10 + h + 4,
                    "ink at {x},{y}"
                );
            }
        }
        assert!(inked > 30, "only {inked} inked pixels");
    }

    #[test]
    fn id_colours_are_stable_and_distinct() {
        assert_eq!(id_colour(7), id_colour(7));
        let cols: Vec<Rgb<u8>> = (1..=12).map(id_colour).collect();
        for i in 0..cols.len() {
            for j in i + 1..cols.len() {
                let d: i32 = (0..3)
                    .map(|c| (cols[i].0[c] as i32 - cols[j].0[c] as i32).abs())
                    .sum();
                assert!(d > 40, "ids {} and {} look alike", i + 1, j + 1);
            }
        }
    }

    #[test]
    fn trails_forget_old_ids() {
        let t = |id, x| Track {
            id,
            bbox: BBox::new(x, 0.0, x + 2.0, 2.0),
            score: 1.0,
            class: 0,
            state: crate::types::TrackState::Tracked,
            age: 0,
            hits: 0,
            time_since_update: 0,
            det_index: None,
        };
        let mut trails = Trails::new(3);
        for k in 0..5 {
            trails.update(&[t(1, k as f64)]);
        }
        assert_eq!(trails.points(1).unwrap().len(), 3);
        assert_eq!(trails.points(1).unwrap().back(), Some(&(5.0, 1.0)));
        for _ in 0..4 {
            trails.update(&[]);
        }
        assert!(trails.points(1).is_none());
    }
}
