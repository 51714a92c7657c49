//! How things move: the camera path and the objects' paths, drawn from the scene's seed. Objects come in
//! pairs that meet at one point of the view, so every pair crosses and one hides the other.

use super::texture::Pattern;
use super::{HiddenMotion, SceneConfig};
use crate::geometry::BBox;
use crate::rng::SplitMix64;
use serde::{Deserialize, Serialize};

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
    /// Changes of direction: from each turn's frame on, the object moves with that turn's velocity (in
    /// increasing frame order; empty: a straight path). The sway stays perpendicular to `velocity`.
    #[serde(default)]
    pub turns: Vec<Turn>,
}

/// A change of an object's velocity: the step from frame `frame` to `frame + 1` and every later one
/// (until the next turn) moves by `velocity`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Turn {
    /// The frame where the new velocity starts.
    pub frame: i64,
    /// World pixels per frame from then on.
    pub velocity: (f64, f64),
}

/// A static foreground object (a pillar, a wall) in world coordinates: drawn in front of every object,
/// not an object itself (no identity, no ground truth), but it hides what passes behind it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Occluder {
    /// Its extent in world pixels.
    pub rect: BBox,
    /// Seed of its surface texture.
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
        // Each turn replaces the velocity of the steps after its frame (a straight path has none, and its
        // arithmetic above is unchanged by them).
        let mut prev = self.velocity;
        for turn in &self.turns {
            if k <= turn.frame {
                break;
            }
            let steps = (k - turn.frame.max(self.first_frame)) as f64;
            x += (turn.velocity.0 - prev.0) * steps;
            y += (turn.velocity.1 - prev.1) * steps;
            prev = turn.velocity;
        }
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

/// The camera path: a slow drift with a sway when `camera_pan`, one zoom in and out when `camera_zoom`.
pub(super) fn camera_path(cfg: &SceneConfig, rng: &mut SplitMix64) -> Vec<CameraPose> {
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
pub(super) fn random_objects(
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
                turns: Vec::new(),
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

/// The occluded encounters of [`SceneConfig::occluders`]: one static occluder per encounter, spread
/// across the view, and behind each a pair of similar-size objects of distinct colours (ids from
/// `first_id`, drawn nearer than every random object: depths from `first_depth`) that meet behind it
/// while fully hidden for a drawn number of frames in [`SceneConfig::hidden_frames`], doing what
/// [`SceneConfig::hidden_motion`] says.
///
/// The occluder's width is chosen so that a constant-velocity prediction of one object, carried through
/// the hidden frames, lands where the other one comes out: with speed `v` and `T` frames less than half
/// visible (centre behind the occluder), the occluder is `v * T` wide, and the objects turn at its centre.
pub(super) fn occluded_pairs(
    cfg: &SceneConfig,
    cameras: &[CameraPose],
    rng: &mut SplitMix64,
    first_id: u64,
    first_depth: f64,
) -> (Vec<ObjectSpec>, Vec<Occluder>) {
    let (w, h) = (cfg.width as f64, cfg.height as f64);
    let n = cfg.occluders as usize;
    let mut objects = Vec::with_capacity(2 * n);
    let mut occluders = Vec::with_capacity(n);
    // People are painted, not vehicles; their first paint differs within a pair.
    const PEOPLE: [Pattern; 3] = [Pattern::Checker, Pattern::Stripes, Pattern::Blobs];
    for j in 0..n {
        let motion = match cfg.hidden_motion {
            HiddenMotion::Mixed if j % 2 == 0 => HiddenMotion::TurnBack,
            HiddenMotion::Mixed => HiddenMotion::SwapLanes,
            m => m,
        };
        let oh = rng.range(cfg.size.0, cfg.size.1) * h;
        // People: upright, narrower than tall (not `cfg.aspect`, which holds vehicles too).
        let aspect = rng.range(0.35, 0.55);
        let sizes: [(f64, f64); 2] = std::array::from_fn(|_| {
            let hh = oh * rng.range(0.95, 1.05);
            (hh * aspect * rng.range(0.95, 1.05), hh)
        });
        let (lo, hi) = cfg.hidden_frames;
        let hidden = lo as i64 + rng.below((hi - lo) as u64 + 1) as i64;
        let ww = sizes[0].0.max(sizes[1].0);
        let hh = sizes[0].1.max(sizes[1].1);
        // An object is less than half visible while its centre is behind the occluder, so an occluder
        // `v * hidden` wide hides each for `hidden` frames; it must be wider than the objects to hide them
        // wholly, which sets the slowest speed.
        let v = rng
            .range(cfg.speed.0, cfg.speed.1)
            .max(0.25)
            .max(1.2 * ww / hidden as f64);
        let occ_w = v * hidden as f64;
        // Frames each object walks in full sight before it is hidden, and again after.
        let approach = (rng.range(1.5, 3.0) * ww / v).ceil().max(4.0) as i64;
        // The pair exists from `meet - half` to `meet + half`; meeting frames are spread over the sequence.
        let half = hidden.div_euclid(2) + (ww / 2.0 / v).ceil() as i64 + approach;
        let span = (cfg.frames as i64 - 1 - 2 * half).max(0) as f64;
        let meet = half + (span * rng.next_f64()).round() as i64;
        let cam = cameras[(meet.clamp(0, cameras.len() as i64 - 1)) as usize];
        let tu = ((j as f64 + rng.range(0.35, 0.65)) / n as f64) * w;
        let tv = rng.range(0.35, 0.65) * h;
        let centre = (
            (tu - w / 2.0) / cam.zoom + cam.cx,
            (tv - h / 2.0) / cam.zoom + cam.cy,
        );
        let lane_gap = if motion == HiddenMotion::SwapLanes {
            // Side by side, the farther one 70 % visible behind the nearer one.
            0.7 * hh
        } else {
            0.0
        };
        let occ_h = 1.3 * hh + lane_gap;
        occluders.push(Occluder {
            rect: BBox::from_tlwh(centre.0 - occ_w / 2.0, centre.1 - occ_h / 2.0, occ_w, occ_h),
            texture_seed: rng.next_u64(),
        });
        let dir = if rng.next_f64() < 0.5 { 1.0 } else { -1.0 };
        let mut seeds = [rng.next_u64(), 0];
        loop {
            seeds[1] = rng.next_u64();
            if super::texture::first_paint(seeds[1]) != super::texture::first_paint(seeds[0]) {
                break;
            }
        }
        // Small vertical offsets so that neither height nor lane tells the two apart.
        let dy = [rng.range(-0.04, 0.04) * hh, rng.range(-0.04, 0.04) * hh];
        let first = meet - half;
        let last = meet + half;
        for m in 0..2 {
            let (ow, oh) = sizes[m];
            // Centre path relative to the occluder's centre at the meeting frame.
            let (vel, turns, y0) = match motion {
                HiddenMotion::TurnBack => {
                    // Member 0 comes from one side, member 1 from the other; both turn back at the centre.
                    let s = if m == 0 { dir } else { -dir };
                    let v0 = (s * v, 0.0);
                    (
                        v0,
                        vec![Turn {
                            frame: meet,
                            velocity: (-v0.0, 0.0),
                        }],
                        dy[m],
                    )
                }
                HiddenMotion::SwapLanes => {
                    // Side by side in two lanes, the same way; they change lanes while hidden.
                    let lane = if m == 0 { -0.5 } else { 0.5 } * lane_gap;
                    // While wholly hidden.
                    let t_change = (hidden - (ww / v).ceil() as i64).max(1);
                    let vy = -2.0 * lane / t_change as f64;
                    let start_change = meet - t_change / 2;
                    (
                        (dir * v, 0.0),
                        vec![
                            Turn {
                                frame: start_change,
                                velocity: (dir * v, vy),
                            },
                            Turn {
                                frame: start_change + t_change,
                                velocity: (dir * v, 0.0),
                            },
                        ],
                        lane + dy[m],
                    )
                }
                HiddenMotion::Straight | HiddenMotion::Mixed => {
                    let s = if m == 0 { dir } else { -dir };
                    ((s * v, 0.0), Vec::new(), dy[m])
                }
            };
            let mut spec = ObjectSpec {
                id: first_id + (2 * j + m) as u64,
                size: (ow, oh),
                start: (0.0, 0.0),
                velocity: vel,
                sway: (0.0, 0.0, 0.0),
                first_frame: first,
                last_frame: Some(last),
                depth: first_depth + (2 * j + m) as f64,
                pattern: PEOPLE[rng.below(PEOPLE.len() as u64) as usize],
                texture_seed: seeds[m],
                turns,
            };
            // Centre x at the occluder's centre at the meeting frame, centre y on its lane at the first frame
            // (the path is linear in `start`).
            let cx = spec.position(meet).center().0;
            let cy = spec.position(first).center().1;
            spec.start = (centre.0 - cx, centre.1 + y0 - cy);
            objects.push(spec);
        }
    }
    (objects, occluders)
}
