//! Synthetic scenes with ground truth: textured background, moving and occluding objects, MOTChallenge output.
//!
//! A [`Scene`] is a small world: procedural terrain seen by a camera that may pan and zoom like a drone, and
//! objects with their own sizes, textures and speeds that enter the view, cross each other (the nearer one
//! hides the farther one) and leave. Everything is a pure function of the [`SceneConfig`] (a seed and a few
//! sizes), drawn with kestrel's own PRNG, so a scene is identical on every run and does not change with a
//! crate version.
//!
//! Frames are indexed from 0 in the API (`frame(0)` is the first image); the files written by
//! [`render_scene`] number them from 1 as MOTChallenge does (`img1/000001.jpg` and gt frame 1 are `frame(0)`).
//!
//! Ground-truth boxes are the objects' extents in the image, clipped to the image; `visibility` is the
//! fraction of the object's whole box that is seen: inside the image and not covered by nearer objects
//! (computed exactly on the rectangles), so that an object cut by the image border counts as partly
//! visible, as MOTChallenge's visibility ratio does.
//!
//! ```
//! use kestrel::scene::{Scene, SceneConfig};
//! let cfg = SceneConfig { width: 160, height: 96, frames: 5, objects: 2, ..SceneConfig::default() };
//! let scene = Scene::new(&cfg).unwrap();
//! let img = scene.frame(0);
//! assert_eq!((img.width(), img.height()), (160, 96));
//! for gt in scene.gt(0) {
//!     assert!(gt.bbox.x1 >= 0.0 && gt.bbox.x2 <= 160.0);
//!     assert!((0.0..=1.0).contains(&gt.visibility));
//! }
//! ```

mod rng;
mod texture;

pub use rng::SplitMix64;
pub use texture::Pattern;

use crate::error::{Error, Result};
use crate::geometry::BBox;
use crate::io::atomic::write_atomic;
use crate::io::mot::MotRow;
use crate::io::seqinfo::SeqInfo;
use image::RgbImage;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use texture::{Texture, overlap};

/// Image format of the rendered frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum FrameFormat {
    /// JPEG (smaller, faster to decode; what MOTChallenge ships).
    #[default]
    Jpeg,
    /// PNG (lossless).
    Png,
}

impl FrameFormat {
    /// File extension with the dot, as `seqinfo.ini` writes it.
    pub fn extension(self) -> &'static str {
        match self {
            FrameFormat::Jpeg => ".jpg",
            FrameFormat::Png => ".png",
        }
    }
}

/// Everything that defines a random scene. Equal configs give byte-identical scenes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneConfig {
    /// Sequence name written to `seqinfo.ini`.
    pub name: String,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Number of frames.
    pub frames: u32,
    /// Number of moving objects (ids 1..=objects). They come in pairs that cross each other.
    pub objects: u32,
    /// Seed of every random choice.
    pub seed: u64,
    /// Camera pans slowly across the terrain (drone-like drift with a gentle sway).
    pub camera_pan: bool,
    /// Camera zooms in and out once over the sequence (objects grow and shrink).
    pub camera_zoom: bool,
    /// Frame rate written to `seqinfo.ini` (and used by the look-back clock).
    pub fps: f64,
    /// Sensor noise: each channel gets uniform noise in `[-noise, noise]` grey levels per frame.
    pub noise: f64,
    /// Object speed range in world pixels per frame.
    pub speed: (f64, f64),
    /// Object height range as a fraction of the image height.
    pub size: (f64, f64),
    /// Object aspect ratio (width / height) range.
    pub aspect: (f64, f64),
    /// Format of the frame files.
    pub format: FrameFormat,
    /// JPEG quality (1..=100) when `format` is JPEG.
    pub jpeg_quality: u8,
}

impl Default for SceneConfig {
    fn default() -> Self {
        SceneConfig {
            name: "kestrel-scene".to_string(),
            width: 640,
            height: 360,
            frames: 150,
            objects: 8,
            seed: 1,
            camera_pan: true,
            camera_zoom: true,
            fps: 30.0,
            noise: 2.0,
            speed: (0.6, 3.5),
            size: (0.07, 0.2),
            aspect: (0.5, 1.8),
            format: FrameFormat::Jpeg,
            jpeg_quality: 92,
        }
    }
}

impl SceneConfig {
    /// Checks the sizes and ranges; errors say which field is wrong.
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &str, expected: &str, found: String| {
            Err(Error::config(format!(
                "scene config: `{field}` must be {expected}, found {found}"
            )))
        };
        if !(16..=8192).contains(&self.width) {
            return bad("width", "between 16 and 8192", self.width.to_string());
        }
        if !(16..=8192).contains(&self.height) {
            return bad("height", "between 16 and 8192", self.height.to_string());
        }
        if self.frames == 0 || self.frames > 999_999 {
            return bad("frames", "between 1 and 999999", self.frames.to_string());
        }
        if self.objects > 10_000 {
            return bad("objects", "at most 10000", self.objects.to_string());
        }
        if !(self.fps.is_finite() && self.fps > 0.0) {
            return bad("fps", "a positive number", self.fps.to_string());
        }
        if !(self.noise.is_finite() && (0.0..=64.0).contains(&self.noise)) {
            return bad("noise", "between 0 and 64", self.noise.to_string());
        }
        let range_ok = |(lo, hi): (f64, f64), min: f64| {
            lo.is_finite() && hi.is_finite() && lo >= min && hi >= lo
        };
        if !range_ok(self.speed, 0.0) {
            return bad(
                "speed",
                "a range 0 <= lo <= hi",
                format!("{:?}", self.speed),
            );
        }
        if !range_ok(self.size, 0.01) || self.size.1 > 0.9 {
            return bad(
                "size",
                "a range 0.01 <= lo <= hi <= 0.9",
                format!("{:?}", self.size),
            );
        }
        if !range_ok(self.aspect, 0.05) || self.aspect.1 > 20.0 {
            return bad(
                "aspect",
                "a range 0.05 <= lo <= hi <= 20",
                format!("{:?}", self.aspect),
            );
        }
        if !(1..=100).contains(&self.jpeg_quality) {
            return bad(
                "jpeg_quality",
                "between 1 and 100",
                self.jpeg_quality.to_string(),
            );
        }
        if self.name.is_empty() || self.name.contains(['/', '\\', '\n']) {
            return bad(
                "name",
                "a non-empty name without slashes or newlines",
                format!("{:?}", self.name),
            );
        }
        Ok(())
    }
}

/// One object of a scene: a textured rectangle moving in world coordinates.
///
/// World coordinates are image pixels of a static, unzoomed camera centred on the image (with
/// `camera_pan` and `camera_zoom` off, world and image coordinates are the same).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectSpec {
    /// Identity written to the ground truth (unique, >= 1).
    pub id: u64,
    /// Width and height in world pixels.
    pub size: (f64, f64),
    /// Top-left corner at frame `first_frame`.
    pub start: (f64, f64),
    /// Velocity in world pixels per frame.
    pub velocity: (f64, f64),
    /// Sideways sway: amplitude in pixels (perpendicular to the velocity), period in frames, phase in
    /// radians at frame 0 (the sway is a function of the frame number, not of the object's age).
    pub sway: (f64, f64, f64),
    /// First frame the object exists (may be negative: it was already moving before the video started).
    pub first_frame: i64,
    /// Last frame the object exists, if it vanishes before leaving the view.
    pub last_frame: Option<i64>,
    /// Drawing order: a larger depth is nearer the camera and hides objects with a smaller one.
    pub depth: f64,
    /// How it is painted.
    pub pattern: Pattern,
    /// Seed of its colours and pattern details.
    pub texture_seed: u64,
}

impl ObjectSpec {
    /// The world-space box at frame `k`, or `None` when the object does not exist then.
    pub fn world_box(&self, k: i64) -> Option<BBox> {
        if k < self.first_frame || self.last_frame.is_some_and(|l| k > l) {
            return None;
        }
        Some(self.position(k))
    }

    /// Where the object's path is at frame `k`, whether or not it exists then.
    fn position(&self, k: i64) -> BBox {
        let t = (k - self.first_frame) as f64;
        let (mut x, mut y) = (
            self.start.0 + self.velocity.0 * t,
            self.start.1 + self.velocity.1 * t,
        );
        let (amp, period, phase) = self.sway;
        if amp != 0.0 && period > 0.0 {
            let speed = self.velocity.0.hypot(self.velocity.1);
            // Perpendicular to the motion (or vertical for a standing object).
            let (px, py) = if speed > 0.0 {
                (-self.velocity.1 / speed, self.velocity.0 / speed)
            } else {
                (0.0, 1.0)
            };
            let s = amp * (std::f64::consts::TAU * k as f64 / period + phase).sin();
            x += px * s;
            y += py * s;
        }
        BBox::from_tlwh(x, y, self.size.0, self.size.1)
    }
}

/// Where the camera looks at one frame: the world point at the image centre and the zoom (image pixels per
/// world pixel, >= 1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CameraPose {
    /// World x at the image centre.
    pub cx: f64,
    /// World y at the image centre.
    pub cy: f64,
    /// Magnification.
    pub zoom: f64,
}

/// One ground-truth box of one frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GtBox {
    /// Object identity.
    pub id: u64,
    /// Extent in the image, clipped to the image.
    pub bbox: BBox,
    /// Fraction of the object's whole (unclipped) box that is seen: inside the image and not hidden by
    /// nearer objects, in `[0, 1]`.
    pub visibility: f64,
}

/// A rendered-on-demand synthetic video with ground truth.
#[derive(Debug, Clone)]
pub struct Scene {
    cfg: SceneConfig,
    objects: Vec<ObjectSpec>,
    /// Objects sorted far to near (drawing order), as indices into `objects`.
    order: Vec<usize>,
    textures: Vec<Texture>,
    background: Texture,
    /// World coordinates of the background texture's top-left corner.
    origin: (f64, f64),
    cameras: Vec<CameraPose>,
    noise_seed: u64,
}

impl Scene {
    /// A random scene from the config: terrain, camera path and `cfg.objects` objects in crossing pairs.
    pub fn new(cfg: &SceneConfig) -> Result<Scene> {
        cfg.validate()?;
        let mut rng = SplitMix64::new(cfg.seed);
        let mut cam_rng = rng.fork(1);
        let mut obj_rng = rng.fork(2);
        let cameras = camera_path(cfg, &mut cam_rng);
        let objects = random_objects(cfg, &cameras, &mut obj_rng);
        Self::build(cfg, objects, cameras, &mut rng)
    }

    /// A scene with hand-made objects (for tests with known overlaps). The camera follows the config
    /// (static with `camera_pan` and `camera_zoom` off, where world = image coordinates); `cfg.objects` is
    /// ignored.
    pub fn with_objects(cfg: &SceneConfig, objects: Vec<ObjectSpec>) -> Result<Scene> {
        cfg.validate()?;
        let mut ids = std::collections::HashSet::new();
        for o in &objects {
            if o.id == 0 || !ids.insert(o.id) {
                return Err(Error::config(format!(
                    "scene objects: id {} is zero or repeated",
                    o.id
                )));
            }
            let ok =
                o.size.0.is_finite() && o.size.1.is_finite() && o.size.0 > 0.0 && o.size.1 > 0.0;
            if !ok || o.size.0 > 4096.0 || o.size.1 > 4096.0 {
                return Err(Error::config(format!(
                    "scene object {}: size must be positive and at most 4096, found {:?}",
                    o.id, o.size
                )));
            }
            let finite = [
                o.start.0,
                o.start.1,
                o.velocity.0,
                o.velocity.1,
                o.sway.0,
                o.sway.1,
                o.sway.2,
                o.depth,
            ];
            if finite.iter().any(|v| !v.is_finite()) {
                return Err(Error::config(format!(
                    "scene object {}: every number must be finite",
                    o.id
                )));
            }
        }
        let mut rng = SplitMix64::new(cfg.seed);
        let mut cam_rng = rng.fork(1);
        let _ = rng.fork(2); // keep the background stream the same as in `new`
        let cameras = camera_path(cfg, &mut cam_rng);
        Self::build(cfg, objects, cameras, &mut rng)
    }

    fn build(
        cfg: &SceneConfig,
        objects: Vec<ObjectSpec>,
        cameras: Vec<CameraPose>,
        rng: &mut SplitMix64,
    ) -> Result<Scene> {
        let (w, h) = (cfg.width as f64, cfg.height as f64);
        // The terrain must cover every view of the camera path, plus a margin for bilinear sampling.
        let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        for c in &cameras {
            x0 = x0.min(c.cx - w / 2.0 / c.zoom);
            x1 = x1.max(c.cx + w / 2.0 / c.zoom);
            y0 = y0.min(c.cy - h / 2.0 / c.zoom);
            y1 = y1.max(c.cy + h / 2.0 / c.zoom);
        }
        let origin = (x0.floor() - 4.0, y0.floor() - 4.0);
        let bw = (x1.ceil() + 4.0 - origin.0) as usize;
        let bh = (y1.ceil() + 4.0 - origin.1) as usize;
        let mut bg_rng = rng.fork(3);
        let background = texture::background(&mut bg_rng, bw, bh);
        let noise_seed = rng.fork(4).next_u64();
        let textures = objects
            .iter()
            .map(|o| {
                let tw = o.size.0.ceil().max(1.0) as usize;
                let th = o.size.1.ceil().max(1.0) as usize;
                texture::object_texture(o.texture_seed, o.pattern, tw, th)
            })
            .collect();
        let mut order: Vec<usize> = (0..objects.len()).collect();
        // Far to near; ties by id so the order never depends on the input order.
        order.sort_by(|&a, &b| {
            objects[a]
                .depth
                .total_cmp(&objects[b].depth)
                .then(objects[a].id.cmp(&objects[b].id))
        });
        Ok(Scene {
            cfg: cfg.clone(),
            objects,
            order,
            textures,
            background,
            origin,
            cameras,
            noise_seed,
        })
    }

    /// The config the scene was made from.
    pub fn config(&self) -> &SceneConfig {
        &self.cfg
    }

    /// Number of frames.
    pub fn len(&self) -> u32 {
        self.cfg.frames
    }

    /// Whether the scene has no frames (never true for a validated config).
    pub fn is_empty(&self) -> bool {
        self.cfg.frames == 0
    }

    /// The objects, in id order as generated.
    pub fn objects(&self) -> &[ObjectSpec] {
        &self.objects
    }

    /// The camera at frame `k` (0-based).
    pub fn camera(&self, k: u32) -> CameraPose {
        self.cameras[k as usize]
    }

    /// Maps a world point to image coordinates at frame `k`.
    pub fn world_to_image(&self, k: u32, x: f64, y: f64) -> (f64, f64) {
        let c = self.camera(k);
        (
            (x - c.cx) * c.zoom + self.cfg.width as f64 / 2.0,
            (y - c.cy) * c.zoom + self.cfg.height as f64 / 2.0,
        )
    }

    /// Maps an image point at frame `k` to world coordinates.
    pub fn image_to_world(&self, k: u32, u: f64, v: f64) -> (f64, f64) {
        let c = self.camera(k);
        (
            (u - self.cfg.width as f64 / 2.0) / c.zoom + c.cx,
            (v - self.cfg.height as f64 / 2.0) / c.zoom + c.cy,
        )
    }

    /// The background's image motion from frame `a` to frame `b` as `(scale, tx, ty)`:
    /// a terrain point at `(u, v)` in frame `a` is at `(scale * u + tx, scale * v + ty)` in frame `b`
    /// (the known global motion for testing camera-motion estimation).
    pub fn camera_motion(&self, a: u32, b: u32) -> (f64, f64, f64) {
        let (ca, cb) = (self.camera(a), self.camera(b));
        let s = cb.zoom / ca.zoom;
        let (hw, hh) = (self.cfg.width as f64 / 2.0, self.cfg.height as f64 / 2.0);
        // u_b = (u_a - hw) / za * zb + (ca.cx - cb.cx) * zb + hw
        (
            s,
            hw - s * hw + (ca.cx - cb.cx) * cb.zoom,
            hh - s * hh + (ca.cy - cb.cy) * cb.zoom,
        )
    }

    /// Unclipped image box of object `i` at frame `k`.
    fn image_box(&self, i: usize, k: u32) -> Option<BBox> {
        let b = self.objects[i].world_box(k as i64)?;
        let (x1, y1) = self.world_to_image(k, b.x1, b.y1);
        let (x2, y2) = self.world_to_image(k, b.x2, b.y2);
        Some(BBox::new(x1, y1, x2, y2))
    }

    fn clip(&self, b: &BBox) -> Option<BBox> {
        let c = BBox::new(
            b.x1.max(0.0),
            b.y1.max(0.0),
            b.x2.min(self.cfg.width as f64),
            b.y2.min(self.cfg.height as f64),
        );
        // Slivers under one pixel are not visible objects.
        (c.x2 - c.x1 >= 1.0 && c.y2 - c.y1 >= 1.0).then_some(c)
    }

    /// Ground truth of frame `k` (0-based): every object whose clipped box is at least one pixel wide and
    /// high, in id order, with its visibility.
    pub fn gt(&self, k: u32) -> Vec<GtBox> {
        // Clipped boxes in drawing order (far to near).
        let drawn: Vec<(usize, BBox, f64)> = self
            .order
            .iter()
            .filter_map(|&i| {
                let whole = self.image_box(i, k)?;
                Some((i, self.clip(&whole)?, whole.width() * whole.height()))
            })
            .collect();
        let mut out: Vec<GtBox> = drawn
            .iter()
            .enumerate()
            .map(|(pos, (i, b, whole_area))| {
                let front: Vec<BBox> = drawn[pos + 1..]
                    .iter()
                    .filter_map(|(_, f, _)| intersect(b, f))
                    .collect();
                let hidden = union_area(&front);
                let seen = b.width() * b.height() - hidden;
                GtBox {
                    id: self.objects[*i].id,
                    bbox: *b,
                    visibility: (seen / whole_area).clamp(0.0, 1.0),
                }
            })
            .collect();
        out.sort_by_key(|g| g.id);
        out
    }

    /// All ground truth as MOTChallenge rows (frames 1-based; conf 1, or 0 for a fully hidden object so
    /// evaluation ignores it; class 1; visibility).
    pub fn gt_rows(&self) -> Vec<MotRow> {
        let mut rows = Vec::new();
        for k in 0..self.cfg.frames {
            for g in self.gt(k) {
                rows.push(MotRow {
                    frame: k + 1,
                    id: g.id as i64,
                    bbox: g.bbox,
                    conf: if g.visibility > 0.0 { 1.0 } else { 0.0 },
                    class: 1,
                    visibility: g.visibility,
                    world: [-1.0; 3],
                });
            }
        }
        rows
    }

    /// The `seqinfo.ini` of the rendered sequence.
    pub fn seqinfo(&self) -> SeqInfo {
        SeqInfo {
            name: self.cfg.name.clone(),
            im_dir: "img1".to_string(),
            frame_rate: self.cfg.fps,
            seq_length: self.cfg.frames,
            im_width: self.cfg.width,
            im_height: self.cfg.height,
            im_ext: self.cfg.format.extension().to_string(),
        }
    }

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
            let u0 = b.x1.max(0.0).floor() as usize;
            let v0 = b.y1.max(0.0).floor() as usize;
            let u1 = (b.x2.min(w as f64).ceil().max(0.0) as usize).min(w);
            let v1 = (b.y2.min(h as f64).ceil().max(0.0) as usize).min(h);
            for v in v0..v1 {
                let cy = overlap(v as f64, v as f64 + 1.0, b.y1, b.y2);
                let wy = (v as f64 + 0.5 - h as f64 / 2.0) / cam.zoom + cam.cy;
                for u in u0..u1 {
                    let a = (cy * overlap(u as f64, u as f64 + 1.0, b.x1, b.x2)) as f32;
                    if a <= 0.0 {
                        continue;
                    }
                    let wx = (u as f64 + 0.5 - w as f64 / 2.0) / cam.zoom + cam.cx;
                    let c = tex.sample((wx - wb.x1) * sx, (wy - wb.y1) * sy);
                    let p = &mut acc[v * w + u];
                    for ch in 0..3 {
                        p[ch] += (c[ch] - p[ch]) * a;
                    }
                }
            }
        }
        // Sensor noise (a new draw every frame) and quantisation.
        let noise = self.cfg.noise as f32;
        let seed = self.noise_seed ^ rng::mix(k as u64 + 1);
        let buf: &mut [u8] = img;
        for (idx, p) in acc.iter().enumerate() {
            let bits = rng::mix(seed ^ idx as u64);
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
    res.map_err(|e| Error::Other(format!("encoding a frame: {e}")))?;
    Ok(out)
}

fn intersect(a: &BBox, b: &BBox) -> Option<BBox> {
    let c = BBox::new(
        a.x1.max(b.x1),
        a.y1.max(b.y1),
        a.x2.min(b.x2),
        a.y2.min(b.y2),
    );
    (c.x2 > c.x1 && c.y2 > c.y1).then_some(c)
}

/// Exact area of a union of rectangles by coordinate compression (the lists here are a few boxes long).
fn union_area(rects: &[BBox]) -> f64 {
    if rects.is_empty() {
        return 0.0;
    }
    let mut xs: Vec<f64> = rects.iter().flat_map(|r| [r.x1, r.x2]).collect();
    let mut ys: Vec<f64> = rects.iter().flat_map(|r| [r.y1, r.y2]).collect();
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    ys.sort_by(f64::total_cmp);
    ys.dedup();
    let mut area = 0.0;
    for xw in xs.windows(2) {
        for yw in ys.windows(2) {
            let (mx, my) = ((xw[0] + xw[1]) / 2.0, (yw[0] + yw[1]) / 2.0);
            if rects
                .iter()
                .any(|r| r.x1 <= mx && mx <= r.x2 && r.y1 <= my && my <= r.y2)
            {
                area += (xw[1] - xw[0]) * (yw[1] - yw[0]);
            }
        }
    }
    area
}

/// The camera path: a slow drift with a sway when `camera_pan`, one zoom in and out when `camera_zoom`.
fn camera_path(cfg: &SceneConfig, rng: &mut SplitMix64) -> Vec<CameraPose> {
    let (w, h) = (cfg.width as f64, cfg.height as f64);
    let angle = rng.range(0.0, std::f64::consts::TAU);
    let drift = rng.range(0.4, 0.9) * w / 640.0; // world pixels per frame
    let sway_amp = rng.range(0.02, 0.05) * h;
    let sway_period = rng.range(80.0, 160.0);
    let zoom_amp = rng.range(0.2, 0.35);
    let n = cfg.frames as f64;
    (0..cfg.frames)
        .map(|k| {
            let t = k as f64;
            let (mut cx, mut cy) = (w / 2.0, h / 2.0);
            if cfg.camera_pan {
                let s = sway_amp * (std::f64::consts::TAU * t / sway_period).sin();
                cx += drift * t * angle.cos() - s * angle.sin();
                cy += drift * t * angle.sin() + s * angle.cos();
            }
            let zoom = if cfg.camera_zoom {
                1.0 + zoom_amp * 0.5 * (1.0 - (std::f64::consts::TAU * t / n.max(2.0)).cos())
            } else {
                1.0
            };
            CameraPose { cx, cy, zoom }
        })
        .collect()
}

/// Objects in pairs: both members of a pair reach the same point of the view at the same frame from
/// different directions, so every pair crosses and the nearer one hides the other; each starts outside the
/// view (or was already moving before frame 0) and leaves on the far side.
fn random_objects(
    cfg: &SceneConfig,
    cameras: &[CameraPose],
    rng: &mut SplitMix64,
) -> Vec<ObjectSpec> {
    let (w, h) = (cfg.width as f64, cfg.height as f64);
    let n = cfg.frames as f64;
    let mut objects = Vec::with_capacity(cfg.objects as usize);
    let mut depths: Vec<f64> = (0..cfg.objects).map(|i| i as f64).collect();
    // Shuffle depths so drawing order is unrelated to ids.
    for i in (1..depths.len()).rev() {
        let j = rng.below(i as u64 + 1) as usize;
        depths.swap(i, j);
    }
    let mut id = 1u64;
    let pairs = cfg.objects.div_ceil(2).max(1) as f64;
    while id <= cfg.objects as u64 {
        // Meeting frames spread over the sequence (pair j in the j-th slice): early pairs leave the view
        // before the end, late ones enter after the start.
        let slice = ((id - 1) / 2) as f64;
        let meet = ((0.08 + 0.84 * (slice + rng.next_f64()) / pairs) * (n - 1.0).max(0.0)).round();
        let cam = cameras[(meet as usize).min(cameras.len() - 1)];
        let (tu, tv) = (rng.range(0.15, 0.85) * w, rng.range(0.15, 0.85) * h);
        let target = (
            (tu - w / 2.0) / cam.zoom + cam.cx,
            (tv - h / 2.0) / cam.zoom + cam.cy,
        );
        let heading = rng.range(0.0, std::f64::consts::TAU);
        for member in 0..2 {
            if id > cfg.objects as u64 {
                break;
            }
            let oh = rng.range(cfg.size.0, cfg.size.1) * h;
            let ow = oh * rng.range(cfg.aspect.0, cfg.aspect.1);
            let speed = rng.range(cfg.speed.0, cfg.speed.1);
            let dir = if member == 0 {
                heading
            } else {
                heading
                    + rng.range(0.35, 0.65)
                        * std::f64::consts::PI
                        * if rng.next_f64() < 0.5 { 1.0 } else { -1.0 }
            };
            let (dx, dy) = (dir.cos(), dir.sin());
            let pattern = Pattern::ALL[rng.below(Pattern::ALL.len() as u64) as usize];
            let sway_amp = rng.range(0.0, 0.08) * oh;
            let sway = (
                sway_amp,
                rng.range(40.0, 120.0),
                rng.range(0.0, std::f64::consts::TAU),
            );
            let meet_k = meet as i64;
            let mut spec = ObjectSpec {
                id,
                size: (ow, oh),
                start: (0.0, 0.0),
                velocity: (dx * speed, dy * speed),
                sway,
                first_frame: meet_k,
                last_frame: None,
                depth: depths[(id - 1) as usize],
                pattern,
                texture_seed: rng.next_u64(),
            };
            spec = place(spec, target, meet_k, cameras, (w, h));
            // The first pair meets earliest; its first object is sped up if needed so that at least one
            // object leaves the view before the end.
            if id == 1 {
                for _ in 0..8 {
                    if leaves(&spec, meet_k, cameras, (w, h)) {
                        break;
                    }
                    spec.velocity = (spec.velocity.0 * 1.5, spec.velocity.1 * 1.5);
                    spec = place(spec, target, meet_k, cameras, (w, h));
                }
            }
            objects.push(spec);
            id += 1;
        }
    }
    objects
}

/// Whether box `b` (world) is entirely outside the `size` view of camera `c`.
fn outside_view(c: &CameraPose, b: &BBox, (w, h): (f64, f64)) -> bool {
    let (x1, y1) = (
        (b.x1 - c.cx) * c.zoom + w / 2.0,
        (b.y1 - c.cy) * c.zoom + h / 2.0,
    );
    let (x2, y2) = (
        (b.x2 - c.cx) * c.zoom + w / 2.0,
        (b.y2 - c.cy) * c.zoom + h / 2.0,
    );
    x2 <= 0.0 || y2 <= 0.0 || x1 >= w || y1 >= h
}

/// Puts `spec` (size, velocity, sway set) on the line through `target` at frame `meet`, existing from the
/// last frame before `meet` at which it is entirely outside the view (so it enters across the border; one
/// still in view at frame 0 was moving before the video started).
fn place(
    mut spec: ObjectSpec,
    target: (f64, f64),
    meet: i64,
    cameras: &[CameraPose],
    size: (f64, f64),
) -> ObjectSpec {
    spec.first_frame = meet;
    spec.start = (target.0 - spec.size.0 / 2.0, target.1 - spec.size.1 / 2.0);
    // The sway shifts the object at the meeting frame; shift the start so the crossing still happens.
    let (cx, cy) = spec.position(meet).center();
    spec.start.0 += target.0 - cx;
    spec.start.1 += target.1 - cy;
    let mut first = meet;
    loop {
        if first <= 0 {
            first = -(4 * cameras.len() as i64) - 1000;
            break;
        }
        first -= 1;
        if outside_view(&cameras[first as usize], &spec.position(first), size) {
            break;
        }
    }
    spec.start.0 += spec.velocity.0 * (first - meet) as f64;
    spec.start.1 += spec.velocity.1 * (first - meet) as f64;
    spec.first_frame = first;
    spec
}

/// Whether the object is out of view again at some frame after `meet` (it left).
fn leaves(spec: &ObjectSpec, meet: i64, cameras: &[CameraPose], size: (f64, f64)) -> bool {
    (meet.max(0) as usize..cameras.len())
        .any(|k| outside_view(&cameras[k], &spec.position(k as i64), size))
}

/// What [`render_scene`] wrote.
#[derive(Debug, Clone)]
pub struct SceneSummary {
    /// The sequence folder.
    pub dir: PathBuf,
    /// Its `seqinfo.ini`.
    pub info: SeqInfo,
    /// Number of objects.
    pub objects: usize,
    /// Number of ground-truth boxes.
    pub gt_boxes: usize,
    /// Boxes partly hidden by a nearer object (visibility < 1).
    pub occluded_boxes: usize,
    /// Boxes fully hidden (visibility 0, written with conf 0).
    pub hidden_boxes: usize,
}

/// Renders the scene of `cfg` into `out_dir` in MOTChallenge layout: `img1/000001.jpg...`, `gt/gt.txt`
/// (9 columns: frame, id, left, top, width, height, conf, class, visibility) and `seqinfo.ini`.
pub fn render_scene(cfg: &SceneConfig, out_dir: &Path) -> Result<SceneSummary> {
    render_scene_with_progress(cfg, out_dir, &|| {})
}

/// [`render_scene`], calling `tick` once per frame written (from worker threads).
pub fn render_scene_with_progress(
    cfg: &SceneConfig,
    out_dir: &Path,
    tick: &(dyn Fn() + Sync),
) -> Result<SceneSummary> {
    let scene = Scene::new(cfg)?;
    write_scene(&scene, out_dir, tick)
}

/// Removes the frames an earlier scene left in `img_dir` (files named like ours, `NNNNNN.jpg` or `.png`,
/// that this scene of `frames` frames in format `ext` did not write), so that a re-run into the same
/// folder leaves exactly its own frames: a folder listing must agree with `seqLength`. Other files are
/// left alone.
fn remove_stale_frames(img_dir: &Path, frames: u32, ext: &str) -> Result<()> {
    let entries = std::fs::read_dir(img_dir).map_err(|e| Error::io(img_dir, e))?;
    for entry in entries {
        let path = entry.map_err(|e| Error::io(img_dir, e))?.path();
        let (Some(stem), Some(e)) = (
            path.file_stem().and_then(|s| s.to_str()),
            path.extension().and_then(|s| s.to_str()),
        ) else {
            continue;
        };
        if stem.len() != 6 || !stem.bytes().all(|b| b.is_ascii_digit()) {
            continue;
        }
        let ours = matches!(e, "jpg" | "png");
        let n: u32 = stem.parse().unwrap_or(0);
        let current = format!(".{e}") == ext && (1..=frames).contains(&n);
        if ours && !current && path.is_file() {
            std::fs::remove_file(&path).map_err(|err| Error::io(&path, err))?;
        }
    }
    Ok(())
}

/// Writes an existing scene (random or hand-made) into `out_dir` in MOTChallenge layout; frames an earlier
/// scene left in `out_dir/img1` are removed.
pub fn write_scene(
    scene: &Scene,
    out_dir: &Path,
    tick: &(dyn Fn() + Sync),
) -> Result<SceneSummary> {
    let cfg = scene.config();
    let img_dir = out_dir.join("img1");
    let gt_dir = out_dir.join("gt");
    for d in [&img_dir, &gt_dir] {
        crate::io::atomic::create_output_dir(d)?;
    }
    let ext = cfg.format.extension();
    (0..cfg.frames).into_par_iter().try_for_each(|k| {
        let bytes = scene.encode_frame(k)?;
        let path = img_dir.join(format!("{:06}{ext}", k + 1));
        write_atomic(&path, |w| {
            w.write_all(&bytes).map_err(|e| Error::io(&path, e))
        })?;
        tick();
        Ok::<(), Error>(())
    })?;
    remove_stale_frames(&img_dir, cfg.frames, ext)?;
    let rows = scene.gt_rows();
    // Full precision: the file holds exactly the boxes `Scene::gt` returns.
    crate::io::mot::write_gt(
        &gt_dir.join("gt.txt"),
        &rows,
        &crate::io::mot::WriteOptions::default(),
    )?;
    let info = scene.seqinfo();
    info.write(&out_dir.join("seqinfo.ini"))?;
    Ok(SceneSummary {
        dir: out_dir.to_path_buf(),
        info,
        objects: scene.objects().len(),
        gt_boxes: rows.len(),
        occluded_boxes: rows.iter().filter(|r| r.visibility < 1.0).count(),
        hidden_boxes: rows.iter().filter(|r| r.visibility <= 0.0).count(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn union_area_of_overlapping_rectangles() {
        let a = BBox::new(0.0, 0.0, 2.0, 2.0);
        let b = BBox::new(1.0, 1.0, 3.0, 3.0);
        assert_eq!(union_area(&[a, b]), 7.0);
        assert_eq!(union_area(&[a, a]), 4.0);
        assert_eq!(union_area(&[]), 0.0);
    }

    #[test]
    fn camera_motion_maps_world_points() {
        let cfg = SceneConfig {
            width: 200,
            height: 100,
            frames: 40,
            objects: 0,
            ..SceneConfig::default()
        };
        let s = Scene::new(&cfg).unwrap();
        let (a, b) = (3, 31);
        let (sc, tx, ty) = s.camera_motion(a, b);
        let (u, v) = s.world_to_image(a, 150.0, 40.0);
        let (u2, v2) = s.world_to_image(b, 150.0, 40.0);
        assert!((sc * u + tx - u2).abs() < 1e-9 && (sc * v + ty - v2).abs() < 1e-9);
    }
}
