//! Per-class tracking for any tracker (`kestrel track --per-class`): association only within a class, one
//! identity space, the class on every track.
//!
//! [`PerClass`] wraps a tracker kind: each class gets its own tracker, fed that class's detections every
//! frame (an empty list when the class has none, so its tracks age as they would in a joint tracker). That
//! is what per-class association means for these trackers: every step of SORT, ByteTrack, OC-SORT,
//! BoT-SORT and CenterTrack (assignment, recovery rounds, duplicate removal, track birth and death) then
//! only ever compares tracks and detections of one class, and a joint tracker whose costs forbade
//! cross-class pairs would make the same choices (its assignment splits into one problem per class). Two
//! details keep the equivalence exact:
//!
//! - A class first seen at frame `k` gets a tracker that is first advanced through `k - 1` empty frames, so
//!   its frame counter agrees with the run's (ByteTrack and BoT-SORT confirm tracks born on their first
//!   frame at once; SORT and OC-SORT report young tracks during their first `min_hits` frames).
//! - Identities come from one counter over all classes, handed out the first time a class tracker reports
//!   a track, in class order within a frame (classes ascending), so ids are unique in the run and
//!   numbered in order of first appearance.
//!
//! The output lists the classes' tracks in ascending class order, each with its class.
//!
//! ```
//! use kestrel::trackers::{PerClass, Tracker, TrackerConfig, TrackerKind};
//! use kestrel::{BBox, Detection};
//! let mut t = PerClass::new(TrackerConfig::defaults(TrackerKind::ByteTrack));
//! // A person and a car on the same spot: a joint tracker would make them compete for one track.
//! let b = BBox::from_tlwh(100.0, 100.0, 40.0, 100.0);
//! for _ in 0..3 {
//!     let tracks = t.update(&[Detection::with_class(b, 0.9, 0), Detection::with_class(b, 0.9, 2)]);
//!     assert_eq!(tracks.len(), 2);
//!     assert_eq!((tracks[0].id, tracks[0].class, tracks[1].id, tracks[1].class), (1, 0, 2, 2));
//! }
//! ```

use super::{Tracker, TrackerConfig};
use crate::flow::Transform;
use crate::types::{Detection, Track};
use std::collections::HashMap;

/// One class's tracker, its identity map and its detection buffer.
struct ClassTracker {
    class: i32,
    tracker: Box<dyn Tracker + Send>,
    /// The class tracker's ids -> the run's ids.
    ids: HashMap<u64, u64>,
    dets: Vec<Detection>,
}

/// Any tracker, run class by class (see the module documentation).
pub struct PerClass {
    cfg: TrackerConfig,
    /// Ascending by class.
    classes: Vec<ClassTracker>,
    frames: u32,
    last_id: u64,
    output: Vec<Track>,
}

impl std::fmt::Debug for PerClass {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PerClass")
            .field("cfg", &self.cfg)
            .field(
                "classes",
                &self.classes.iter().map(|c| c.class).collect::<Vec<_>>(),
            )
            .field("frames", &self.frames)
            .finish()
    }
}

/// Copies `src` into `dst`, reusing `dst`'s embedding buffer.
fn copy_detection(dst: &mut Detection, src: &Detection) {
    dst.bbox = src.bbox;
    dst.score = src.score;
    dst.class = src.class;
    match (&mut dst.embedding, &src.embedding) {
        (Some(d), Some(s)) => {
            d.clear();
            d.extend_from_slice(s);
        }
        (d, s) => d.clone_from(s),
    }
}

impl PerClass {
    /// Per-class tracking with trackers of `cfg`.
    pub fn new(cfg: TrackerConfig) -> Self {
        PerClass {
            cfg,
            classes: Vec::new(),
            frames: 0,
            last_id: 0,
            output: Vec::new(),
        }
    }

    /// The classes seen so far, ascending.
    pub fn classes(&self) -> impl Iterator<Item = i32> + '_ {
        self.classes.iter().map(|c| c.class)
    }

    fn run(&mut self, detections: &[Detection], warp: Option<&Transform>) -> &[Track] {
        self.frames += 1;
        // Trackers for new classes, caught up to this frame.
        for d in detections {
            if let Err(at) = self.classes.binary_search_by_key(&d.class, |c| c.class) {
                let mut tracker = self.cfg.build();
                for _ in 1..self.frames {
                    tracker.update(&[]);
                }
                self.classes.insert(
                    at,
                    ClassTracker {
                        class: d.class,
                        tracker,
                        ids: HashMap::new(),
                        dets: Vec::new(),
                    },
                );
            }
        }
        // Each class's detections, in input order.
        let mut used = vec![0usize; self.classes.len()];
        for d in detections {
            let Ok(k) = self.classes.binary_search_by_key(&d.class, |c| c.class) else {
                continue;
            };
            let buf = &mut self.classes[k].dets;
            if used[k] < buf.len() {
                copy_detection(&mut buf[used[k]], d);
            } else {
                buf.push(d.clone());
            }
            used[k] += 1;
        }
        self.output.clear();
        for (c, n) in self.classes.iter_mut().zip(used) {
            c.dets.truncate(n);
            let tracks = match warp {
                Some(w) => c.tracker.update_with_motion(&c.dets, w),
                None => c.tracker.update(&c.dets),
            };
            for t in tracks {
                let id = *c.ids.entry(t.id).or_insert_with(|| {
                    self.last_id += 1;
                    self.last_id
                });
                let mut t = t.clone();
                t.id = id;
                t.class = c.class;
                self.output.push(t);
            }
        }
        &self.output
    }
}

impl Tracker for PerClass {
    fn update(&mut self, detections: &[Detection]) -> &[Track] {
        self.run(detections, None)
    }

    fn update_with_motion(&mut self, detections: &[Detection], warp: &Transform) -> &[Track] {
        self.run(detections, Some(warp))
    }

    fn compensates_camera_motion(&self) -> bool {
        self.cfg.build().compensates_camera_motion()
    }

    fn reset(&mut self) {
        self.classes.clear();
        self.frames = 0;
        self.last_id = 0;
        self.output.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::BBox;
    use crate::trackers::TrackerKind;

    fn d(x: f64, class: i32) -> Detection {
        Detection::with_class(BBox::from_tlwh(x, 50.0, 40.0, 100.0), 0.9, class)
    }

    /// A class that appears late gets a tracker whose frame counter is the run's: with SORT (min_hits 3),
    /// a track born at frame 5 is not reported at once, as it would be on a fresh tracker's first frames.
    #[test]
    fn late_classes_are_caught_up() {
        let mut t = PerClass::new(TrackerConfig::defaults(TrackerKind::Sort));
        for f in 0..4 {
            let out = t.update(&[d(10.0 + f as f64, 0)]);
            assert_eq!(
                out.len(),
                1,
                "frame {}: min_hits frames report at once",
                f + 1
            );
        }
        // Frame 5: class 3 appears; a fresh SORT would report it (frame_count <= min_hits).
        let out = t.update(&[d(14.0, 0), d(300.0, 3)]).to_vec();
        assert_eq!(out.iter().map(|t| t.class).collect::<Vec<_>>(), [0]);
        assert_eq!(t.classes().collect::<Vec<_>>(), [0, 3]);
        // SORT's hit streak counts the matches after the birth: 1 on frame 6, 2 on frame 7, 3 on frame 8,
        // when the class-3 track is reported and gets the next run id, 2.
        for f in 6..=7 {
            let out = t
                .update(&[d(10.0 + f as f64, 0), d(295.0 + f as f64, 3)])
                .to_vec();
            assert_eq!(
                out.iter().map(|t| t.class).collect::<Vec<_>>(),
                [0],
                "frame {f}"
            );
        }
        let out = t.update(&[d(18.0, 0), d(303.0, 3)]).to_vec();
        assert_eq!(
            out.iter().map(|t| (t.id, t.class)).collect::<Vec<_>>(),
            [(1, 0), (2, 3)]
        );
    }

    /// Association only within a class: a car detection on a person's track does not continue it.
    #[test]
    fn classes_do_not_match_each_other() {
        let mut t = PerClass::new(TrackerConfig::defaults(TrackerKind::ByteTrack));
        t.update(&[d(100.0, 1)]);
        t.update(&[d(101.0, 1)]);
        let out = t.update(&[d(102.0, 2)]).to_vec();
        // The person's track is lost (not reported); the car is a new, unconfirmed track (not reported).
        assert!(out.is_empty(), "{out:?}");
        let out = t.update(&[d(102.0, 2)]).to_vec();
        assert_eq!(
            out.iter().map(|t| (t.id, t.class)).collect::<Vec<_>>(),
            [(2, 2)]
        );
        t.reset();
        assert_eq!(t.update(&[d(0.0, 5)])[0].id, 1);
    }
}
