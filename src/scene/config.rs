//! What defines a scene: [`SceneConfig`] (sizes, seed, ranges) and the frame file format.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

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
    /// Static occluders (pillars drawn in front of everything, not objects themselves), each with a pair
    /// of similar-size objects of distinct colours that meet behind it (ids after the `objects` random
    /// ones). 0 (the default) adds nothing and leaves the scene as it was.
    #[serde(default)]
    pub occluders: u32,
    /// Range of frames each object of an occluded pair is mostly hidden (less than half visible: its centre
    /// is behind the occluder), drawn per occluder; the occluder is as wide as the pair walks in that time.
    #[serde(default = "default_hidden_frames")]
    pub hidden_frames: (u32, u32),
    /// What the occluded pairs do while hidden.
    #[serde(default)]
    pub hidden_motion: HiddenMotion,
}

fn default_hidden_frames() -> (u32, u32) {
    (10, 40)
}

/// What a pair of objects does while hidden behind an occluder ([`SceneConfig::occluders`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum HiddenMotion {
    /// They walk towards each other from both sides and keep going: each comes out on the other's side,
    /// where a constant-velocity prediction expects it (the control case).
    Straight,
    /// They walk towards each other, meet at the occluder's centre and turn back: each comes out where
    /// it went in, and where a constant-velocity prediction expects the other.
    TurnBack,
    /// They walk side by side the same way and swap lanes while hidden: each comes out in the other's lane.
    SwapLanes,
    /// `TurnBack` behind the first, third, ... occluder, `SwapLanes` behind the others.
    #[default]
    Mixed,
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
            occluders: 0,
            hidden_frames: default_hidden_frames(),
            hidden_motion: HiddenMotion::Mixed,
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
        if self.occluders > 64 {
            return bad("occluders", "at most 64", self.occluders.to_string());
        }
        let (lo, hi) = self.hidden_frames;
        if lo == 0 || hi < lo || hi > 10_000 {
            return bad(
                "hidden_frames",
                "a range 1 <= lo <= hi <= 10000",
                format!("{:?}", self.hidden_frames),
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
