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
//!
//! The module reads in the order a scene is made: [`config`] (what defines it), [`motion`] (the camera path
//! and the objects' paths), this file (the [`Scene`] and its camera geometry), [`gt`] (ground-truth boxes and
//! their visibility), [`render`] (pixels), [`output`] (the MOTChallenge folder).

mod config;
mod gt;
mod motion;
mod output;
mod render;
mod texture;

pub use crate::rng::SplitMix64;
pub use config::{FrameFormat, HiddenMotion, SceneConfig};
pub use gt::GtBox;
pub use motion::{CameraPose, ObjectSpec, Occluder, Turn};
pub use output::{SceneSummary, render_scene, render_scene_with_progress, write_scene};
pub use render::encode;
pub use texture::Pattern;

use crate::error::{Error, Result};
use motion::{camera_path, occluded_pairs, random_objects};
use texture::Texture;

/// A rendered-on-demand synthetic video with ground truth.
#[derive(Debug, Clone)]
pub struct Scene {
    cfg: SceneConfig,
    objects: Vec<ObjectSpec>,
    /// Objects sorted far to near (drawing order), as indices into `objects`.
    order: Vec<usize>,
    textures: Vec<Texture>,
    /// Static foreground occluders, drawn after (in front of) every object.
    occluders: Vec<Occluder>,
    occluder_textures: Vec<Texture>,
    background: Texture,
    /// World coordinates of the background texture's top-left corner.
    origin: (f64, f64),
    cameras: Vec<CameraPose>,
    noise_seed: u64,
}

impl Scene {
    /// A random scene from the config: terrain, camera path, `cfg.objects` objects in crossing pairs, and
    /// `cfg.occluders` occluders with a pair of objects meeting behind each.
    pub fn new(cfg: &SceneConfig) -> Result<Scene> {
        cfg.validate()?;
        let mut rng = SplitMix64::new(cfg.seed);
        let mut cam_rng = rng.fork(1);
        let mut obj_rng = rng.fork(2);
        let cameras = camera_path(cfg, &mut cam_rng);
        let mut objects = random_objects(cfg, &cameras, &mut obj_rng);
        let mut occluders = Vec::new();
        if cfg.occluders > 0 {
            // A stream of its own, drawn after the random objects': a scene without occluders is unchanged.
            let mut occ_rng = obj_rng.fork(3);
            let (pairs, occ) = occluded_pairs(
                cfg,
                &cameras,
                &mut occ_rng,
                cfg.objects as u64 + 1,
                cfg.objects as f64,
            );
            objects.extend(pairs);
            occluders = occ;
        }
        Self::build(cfg, objects, occluders, cameras, &mut rng)
    }

    /// A scene with hand-made objects (for tests with known overlaps). The camera follows the config
    /// (static with `camera_pan` and `camera_zoom` off, where world = image coordinates); `cfg.objects` is
    /// ignored.
    pub fn with_objects(cfg: &SceneConfig, objects: Vec<ObjectSpec>) -> Result<Scene> {
        Self::with_parts(cfg, objects, Vec::new())
    }

    /// [`Scene::with_objects`] with hand-made occluders as well (`cfg.occluders` is ignored too).
    pub fn with_parts(
        cfg: &SceneConfig,
        objects: Vec<ObjectSpec>,
        occluders: Vec<Occluder>,
    ) -> Result<Scene> {
        cfg.validate()?;
        for (i, o) in occluders.iter().enumerate() {
            let r = &o.rect;
            let finite = [r.x1, r.y1, r.x2, r.y2].iter().all(|v| v.is_finite());
            if !finite || r.x2 <= r.x1 || r.y2 <= r.y1 || r.width() > 8192.0 || r.height() > 8192.0
            {
                return Err(Error::config(format!(
                    "scene occluder {}: its rectangle must be finite, non-empty and at most 8192 \
                     pixels wide and high, found {r:?}",
                    i + 1
                )));
            }
        }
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
            let turns_finite = o
                .turns
                .iter()
                .all(|t| t.velocity.0.is_finite() && t.velocity.1.is_finite());
            if finite.iter().any(|v| !v.is_finite()) || !turns_finite {
                return Err(Error::config(format!(
                    "scene object {}: every number must be finite",
                    o.id
                )));
            }
            if o.turns.windows(2).any(|w| w[1].frame <= w[0].frame) {
                return Err(Error::config(format!(
                    "scene object {}: turns must be in increasing frame order",
                    o.id
                )));
            }
        }
        let mut rng = SplitMix64::new(cfg.seed);
        let mut cam_rng = rng.fork(1);
        let _ = rng.fork(2); // keep the background stream the same as in `new`
        let cameras = camera_path(cfg, &mut cam_rng);
        Self::build(cfg, objects, occluders, cameras, &mut rng)
    }

    fn build(
        cfg: &SceneConfig,
        objects: Vec<ObjectSpec>,
        occluders: Vec<Occluder>,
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
        let occluder_textures = occluders
            .iter()
            .map(|o| {
                let tw = o.rect.width().ceil().max(1.0) as usize;
                let th = o.rect.height().ceil().max(1.0) as usize;
                texture::occluder_texture(o.texture_seed, tw, th)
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
            occluders,
            occluder_textures,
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

    /// The static occluders, drawn in front of every object.
    pub fn occluders(&self) -> &[Occluder] {
        &self.occluders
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
}

#[cfg(test)]
mod tests {
    use super::*;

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
