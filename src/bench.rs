//! Benchmark inputs and measurements for tracking at a chosen crowd density: `kestrel bench track
//! --density N` and `scripts/bench_density.py`.
//!
//! Two sources of crowds, both written out as MOTChallenge detection files so a peer tracker runs on exactly
//! the same input:
//!
//! - [`mot20_crowd`]: MOT20-01's ground truth made into detections: the visible pedestrian rows (flag 1, class
//!   1, visibility > 0), in each frame the `N` with the smallest identities, the visibility as the score (so
//!   ByteTrack's low-score round sees the occluded ones). MOT20-01 has 34 to 52 such rows per frame, so it
//!   gives densities up to 34 exactly.
//! - [`synthetic_crowd`]: a seeded crowd on a 1920 x 1080 frame with exactly `N` people alive in every frame,
//!   each walking at a constant velocity for a random lifetime and replaced by a newcomer when it ends or
//!   leaves the frame; detections jitter by a pixel or two, 5 % are missed, scores spread over 0.3-1.
//!
//! [`time_tracker`] runs a fresh tracker over the frames several times and keeps the fastest pass (the one
//! least disturbed by other work on the machine).
//!
//! The look-back frame loop reads pixels, so its benchmarks (`kestrel bench lookback-density`, `kestrel
//! bench streams` with a look-back mode) run on [`lookback_scene`]: a rendered scene with exactly `N`
//! objects in view in every frame, as grey frames, and a simulated detector's answer for every frame.
//!
//! ```
//! use kestrel::bench::{CrowdParams, synthetic_crowd, time_tracker};
//! use kestrel::trackers::{TrackerConfig, TrackerKind};
//! let crowd = synthetic_crowd(&CrowdParams { density: 20, frames: 30, ..CrowdParams::default() });
//! assert_eq!(crowd.frames().count(), 30);
//! let t = time_tracker(&TrackerConfig::defaults(TrackerKind::Sort), &crowd, 2);
//! assert_eq!(t.frames, 30);
//! assert!(t.detections > 500 && t.detections <= 600);
//! ```

use crate::error::{Error, Location, Result};
use crate::flow::{GrayImage, rgb_to_gray};
use crate::geometry::BBox;
use crate::io::mot::{FrameDets, read_rows};
use crate::lookback::{SimulatedDetector, SimulatedParams};
use crate::scene::{ObjectSpec, Pattern, Scene, SceneConfig, SplitMix64};
use crate::trackers::TrackerConfig;
use crate::types::Detection;
use rayon::prelude::*;
use std::path::Path;
use std::time::Instant;

/// MOT20-01's visible pedestrians, the `density` with the smallest identities in each frame, as
/// detections scored by their visibility. Frames with fewer visible pedestrians keep all of theirs; an
/// unreadable or malformed file is an error naming it.
pub fn mot20_crowd(gt: &Path, density: usize) -> Result<FrameDets> {
    let mut rows: Vec<_> = read_rows(gt)?
        .into_iter()
        .filter(|r| r.conf == 1.0 && r.class == 1 && r.visibility > 0.0)
        .collect();
    if rows.is_empty() {
        return Err(Error::invalid(
            Location::file(gt),
            "no visible pedestrian rows (conf 1, class 1, visibility > 0): not a MOT20 ground-truth file",
        ));
    }
    rows.sort_by_key(|r| (r.frame, r.id));
    let mut out = Vec::with_capacity(rows.len());
    let mut frame = 0;
    let mut in_frame = 0;
    for r in rows {
        if r.frame != frame {
            (frame, in_frame) = (r.frame, 0);
        }
        if in_frame < density {
            out.push((r.frame, Detection::new(r.bbox, r.visibility)));
            in_frame += 1;
        }
    }
    FrameDets::from_detections(out)
}

/// A synthetic crowd's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct CrowdParams {
    /// People alive in every frame.
    pub density: usize,
    /// Number of frames (numbered from 1).
    pub frames: u32,
    /// Frame size in pixels.
    pub size: (f64, f64),
    /// Seed of every random choice.
    pub seed: u64,
    /// Probability that a person is not detected in a frame.
    pub miss_rate: f64,
}

impl Default for CrowdParams {
    fn default() -> Self {
        CrowdParams {
            density: 100,
            frames: 500,
            size: (1920.0, 1080.0),
            seed: 20,
            miss_rate: 0.05,
        }
    }
}

/// One synthetic person.
struct Walker {
    x: f64,
    y: f64,
    w: f64,
    h: f64,
    vx: f64,
    vy: f64,
    score: f64,
    frames_left: u32,
}

impl Walker {
    fn spawn(rng: &mut SplitMix64, (fw, fh): (f64, f64)) -> Walker {
        let w = rng.range(14.0, 44.0);
        let h = w * rng.range(2.2, 2.8);
        Walker {
            x: rng.range(0.0, fw - w),
            y: rng.range(0.0, fh - h),
            w,
            h,
            vx: rng.range(-3.0, 3.0),
            vy: rng.range(-1.5, 1.5),
            score: rng.range(0.3, 1.0),
            frames_left: 30 + rng.below(270) as u32,
        }
    }

    fn inside(&self, (fw, fh): (f64, f64)) -> bool {
        self.x >= 0.0 && self.y >= 0.0 && self.x + self.w <= fw && self.y + self.h <= fh
    }
}

/// A seeded crowd of exactly `density` people per frame (see the module docs); equal parameters give
/// identical detections.
pub fn synthetic_crowd(p: &CrowdParams) -> FrameDets {
    let mut rng = SplitMix64::new(p.seed);
    let mut people: Vec<Walker> = (0..p.density)
        .map(|_| Walker::spawn(&mut rng, p.size))
        .collect();
    let mut out = Vec::with_capacity(p.density * p.frames as usize);
    for frame in 1..=p.frames {
        for w in &mut people {
            if w.frames_left == 0 || !w.inside(p.size) {
                *w = Walker::spawn(&mut rng, p.size);
            }
            if rng.next_f64() >= p.miss_rate {
                let j = |rng: &mut SplitMix64| rng.range(-1.5, 1.5);
                let (x, y) = (w.x + j(&mut rng), w.y + j(&mut rng));
                let (bw, bh) = (w.w + j(&mut rng), w.h + j(&mut rng));
                let score = (w.score + rng.range(-0.1, 0.1)).clamp(0.05, 1.0);
                out.push((frame, Detection::new(BBox::from_tlwh(x, y, bw, bh), score)));
            }
            w.x += w.vx;
            w.y += w.vy;
            w.frames_left -= 1;
        }
    }
    FrameDets::from_detections(out).expect("frames start at 1 and boxes are finite")
}

/// The fastest of several passes of a tracker over a sequence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackTiming {
    /// Frames per pass.
    pub frames: u64,
    /// Detections per pass.
    pub detections: u64,
    /// Tracks reported per pass (summed over frames), the same every pass.
    pub reported: u64,
    /// Wall-clock seconds of the fastest pass (tracker updates only).
    pub best_seconds: f64,
    /// Median wall-clock seconds over the passes.
    pub median_seconds: f64,
}

impl TrackTiming {
    /// Frames per second of the fastest pass.
    pub fn fps(&self) -> f64 {
        self.frames as f64 / self.best_seconds
    }

    /// Microseconds per detection of the fastest pass.
    pub fn us_per_object(&self) -> f64 {
        1e6 * self.best_seconds / self.detections.max(1) as f64
    }
}

/// Runs `passes` (at least 1) fresh trackers over every frame of `dets`, frame numbers without detections
/// included, and times the updates alone.
pub fn time_tracker(cfg: &TrackerConfig, dets: &FrameDets, passes: usize) -> TrackTiming {
    let frames: Vec<&[Detection]> = dets.frames().map(|f| dets.get(f)).collect();
    let mut seconds = Vec::with_capacity(passes.max(1));
    let mut reported = 0;
    for _ in 0..passes.max(1) {
        let mut tracker = cfg.build();
        reported = 0;
        let start = Instant::now();
        for d in &frames {
            reported += std::hint::black_box(tracker.update(d)).len() as u64;
        }
        seconds.push(start.elapsed().as_secs_f64());
    }
    seconds.sort_by(f64::total_cmp);
    TrackTiming {
        frames: frames.len() as u64,
        detections: frames.iter().map(|d| d.len() as u64).sum(),
        reported,
        best_seconds: seconds[0],
        median_seconds: seconds[seconds.len() / 2],
    }
}

/// A rendered scene for the look-back loop's benchmarks: grey frames and a detector answer per frame.
#[derive(Debug, Clone)]
pub struct LookbackScene {
    /// The frames, grey (what a camera's luma plane gives).
    pub frames: Vec<GrayImage>,
    /// The simulated detector's boxes for every frame (seeded noise, 5 % misses, a few false positives).
    pub detections: Vec<Vec<Detection>>,
}

/// A `width x height` scene of `frames` frames with `objects` textured objects in view from the first frame
/// to the last (a static camera, over the scene renderer's terrain): each walks in a straight line from one
/// point of the view to another, with a little sway, so none leaves; heights shrink as `1 / sqrt(objects)`
/// so that a hundred fit. Equal arguments give identical frames and detections.
pub fn lookback_scene(
    objects: usize,
    frames: u32,
    (width, height): (u32, u32),
    seed: u64,
) -> Result<LookbackScene> {
    let cfg = SceneConfig {
        name: "bench".into(),
        width,
        height,
        frames,
        seed,
        camera_pan: false,
        camera_zoom: false,
        ..SceneConfig::default()
    };
    let (w, h) = (width as f64, height as f64);
    let mut rng = SplitMix64::new(seed ^ 0x6c6f_6f6b_6261_636b);
    let top = (0.6 / (objects.max(1) as f64).sqrt()).min(0.2);
    let specs = (0..objects)
        .map(|i| {
            let oh = rng.range(0.6, 1.0) * top * h;
            let ow = oh * rng.range(0.4, 0.9);
            let point = |rng: &mut SplitMix64| {
                (
                    rng.range(0.02 * w, 0.98 * w - ow),
                    rng.range(0.02 * h, 0.98 * h - oh),
                )
            };
            let (a, b) = (point(&mut rng), point(&mut rng));
            let n = frames.max(2) as f64 - 1.0;
            ObjectSpec {
                id: i as u64 + 1,
                size: (ow, oh),
                start: a,
                velocity: ((b.0 - a.0) / n, (b.1 - a.1) / n),
                sway: (0.0, 60.0, 0.0),
                first_frame: 0,
                last_frame: None,
                depth: rng.next_f64(),
                pattern: Pattern::ALL[rng.below(Pattern::ALL.len() as u64) as usize],
                texture_seed: rng.next_u64(),
                turns: Vec::new(),
            }
        })
        .collect();
    let scene = Scene::with_objects(&cfg, specs)?;
    let gray: Vec<GrayImage> = (0..frames)
        .into_par_iter()
        .map(|k| {
            let mut g = GrayImage::new();
            rgb_to_gray(&scene.frame(k), &mut g);
            g
        })
        .collect();
    let gt = (0..frames)
        .map(|k| scene.gt(k).into_iter().map(|g| g.bbox).collect())
        .collect();
    let det = SimulatedDetector::new(
        gt,
        w,
        h,
        SimulatedParams {
            seed,
            ..SimulatedParams::default()
        },
    )?;
    Ok(LookbackScene {
        detections: (0..frames as usize).map(|k| det.frame(k)).collect(),
        frames: gray,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn synthetic_crowd_has_the_density_and_is_reproducible() {
        let p = CrowdParams {
            density: 50,
            frames: 200,
            ..CrowdParams::default()
        };
        let a = synthetic_crowd(&p);
        // 50 x 200 people, 5 % missed: 9,500 expected, binomial sd ~31.
        assert!((9_350..=9_650).contains(&a.len()), "{}", a.len());
        assert_eq!(a.frames(), 1..=200);
        let b = synthetic_crowd(&p);
        assert!(a.iter().zip(b.iter()).all(|(x, y)| x == y));
        for (_, d) in a.iter() {
            assert!(d.len() <= 50);
            for det in d {
                let bx = det.bbox;
                assert!(bx.x1 > -2.0 && bx.y1 > -2.0 && bx.x2 < 1922.0 && bx.y2 < 1082.0);
                assert!((0.05..=1.0).contains(&det.score));
            }
        }
    }

    #[test]
    fn mot20_crowd_keeps_the_smallest_visible_ids() {
        let dir = std::env::temp_dir().join(format!("kestrel-bench-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let gt = dir.join("gt.txt");
        // Frame 1: ids 3, 1 (visible), 2 (visibility 0), 4 (class 7), 5 (flag 0). Frame 2: id 6 only.
        std::fs::write(
            &gt,
            "1,3,30,0,10,20,1,1,0.5\n1,1,10,0,10,20,1,1,0.25\n1,2,20,0,10,20,1,1,0\n\
             1,4,40,0,10,20,1,7,1\n1,5,50,0,10,20,0,1,1\n2,6,60,0,10,20,1,1,1\n",
        )
        .unwrap();
        let c = mot20_crowd(&gt, 1).unwrap();
        assert_eq!(c.get(1).len(), 1);
        assert_eq!(
            (c.get(1)[0].bbox, c.get(1)[0].score),
            (BBox::from_tlwh(10.0, 0.0, 10.0, 20.0), 0.25)
        );
        let c = mot20_crowd(&gt, 5).unwrap();
        let xs: Vec<f64> = c.get(1).iter().map(|d| d.bbox.x1).collect();
        assert_eq!(xs, [10.0, 30.0]);
        assert_eq!(c.get(2).len(), 1);
        std::fs::write(&gt, "1,1,10,0,10,20,0,1,1\n").unwrap();
        let e = mot20_crowd(&gt, 5).unwrap_err().to_string();
        assert!(
            e.contains("gt.txt") && e.contains("no visible pedestrian"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_lookback_scene_keeps_its_objects_in_view() {
        let s = lookback_scene(20, 30, (320, 240), 5).unwrap();
        assert_eq!(s.frames.len(), 30);
        assert!(s.frames.iter().all(|f| (f.width, f.height) == (320, 240)));
        // 20 objects, 5 % missed, up to 2 false positives: 17 to 22 boxes in each frame.
        for d in &s.detections {
            assert!((15..=22).contains(&d.len()), "{}", d.len());
        }
        let n: usize = s.detections.iter().map(Vec::len).sum();
        assert!((540..=640).contains(&n), "{n}");
        let again = lookback_scene(20, 30, (320, 240), 5).unwrap();
        assert_eq!(again.frames, s.frames);
        assert_eq!(again.detections, s.detections);
        assert_ne!(
            lookback_scene(20, 30, (320, 240), 6).unwrap().frames,
            s.frames
        );
    }
}
