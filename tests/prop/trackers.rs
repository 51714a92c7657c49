//! Every tracker's `update`, on arbitrary finite detections, never panics and keeps its invariants:
//! ids unique within a frame, finite boxes, and no id given to a second track (a track's birth frame,
//! `frame - age`, is the same every time its id is reported).
//!
//! Detections: ordinary boxes, boxes on a coarse grid (overlaps and exact ties), zero-area boxes, huge
//! boxes (up to the readers' 1e7-pixel limit), tiny ones; scores anywhere in [0, 1] and exactly at the
//! trackers' thresholds; empty frames; moving objects that vanish and come back (so that tracks are
//! lost, re-found and deleted); and thousands of detections in one frame. Each tracker runs with its
//! defaults and with parameters at the ends of their ranges.

use kestrel::trackers::{
    ByteTrack, ByteTrackParams, OcSort, OcSortParams, Params, Sort, SortParams, Tracker,
};
use kestrel::{BBox, Detection, Track};
use proptest::prelude::*;
use std::collections::HashMap;

/// Scores at the thresholds of the defaults: ByteTrack's low 0.1, track_thresh 0.5 and new-track
/// 0.5 + 0.1, OC-SORT's det_thresh 0.6; and the ends of the range.
const SCORE_EDGES: [f64; 6] = [0.0, 0.1, 0.5, 0.5 + 0.1, 0.6, 1.0];

fn score() -> impl Strategy<Value = f64> {
    prop_oneof![3 => 0.0..=1.0f64, 2 => prop::sample::select(&SCORE_EDGES[..])]
}

fn any_bbox() -> impl Strategy<Value = BBox> {
    let tlwh = |(x, y, w, h): (f64, f64, f64, f64)| BBox::from_tlwh(x, y, w, h);
    prop_oneof![
        6 => (0.0..1920.0f64, 0.0..1080.0f64, 1.0..400.0f64, 1.0..600.0f64).prop_map(tlwh),
        // A coarse grid: many overlaps, identical boxes and IoU ties.
        3 => (0i32..8, 0i32..8, 1i32..6, 1i32..6)
            .prop_map(|(x, y, w, h)| BBox::from_tlwh(f64::from(x * 10), f64::from(y * 10), f64::from(w * 10), f64::from(h * 10))),
        // Zero width, zero height, or both.
        1 => (0.0..1000.0f64, 0.0..1000.0f64, prop_oneof![Just(0.0), 1.0..50.0f64], prop_oneof![Just(0.0), 1.0..50.0f64])
            .prop_map(|(x, y, w, h)| if w > 0.0 && h > 0.0 { BBox::from_tlwh(x, y, 0.0, h) } else { BBox::from_tlwh(x, y, w, h) }),
        // As far out and as large as the detection readers let a box be.
        1 => (-1.0e7..1.0e7f64, -1.0e7..1.0e7f64, 0.0..1.0e7f64, 0.0..1.0e7f64).prop_map(tlwh),
        1 => (0.0..100.0f64, 0.0..100.0f64, 1.0e-6..1.0e-3f64, 1.0e-6..1.0e-3f64).prop_map(tlwh),
    ]
}

fn detection() -> impl Strategy<Value = Detection> {
    (any_bbox(), score(), -1i32..3).prop_map(|(b, s, c)| Detection::with_class(b, s, c))
}

/// Frames of unrelated detections, empty frames often.
fn random_frames() -> impl Strategy<Value = Vec<Vec<Detection>>> {
    let frame = prop_oneof![1 => Just(Vec::new()), 4 => prop::collection::vec(detection(), 0..12)];
    prop::collection::vec(frame, 1..25)
}

/// Objects moving at constant speed, each seen in the frames its bit mask says (so tracks are lost and
/// found again), plus unrelated detections.
fn moving_objects() -> impl Strategy<Value = Vec<Vec<Detection>>> {
    let object = (
        (
            0.0..1500.0f64,
            0.0..800.0f64,
            10.0..200.0f64,
            20.0..300.0f64,
        ),
        (-15.0..15.0f64, -10.0..10.0f64),
        score(),
    );
    (
        prop::collection::vec(object, 0..8),
        prop::collection::vec(
            (any::<u8>(), prop::collection::vec(detection(), 0..3)),
            1..40,
        ),
    )
        .prop_map(|(objects, frames)| {
            frames
                .into_iter()
                .enumerate()
                .map(|(f, (mask, clutter))| {
                    let mut dets: Vec<Detection> = objects
                        .iter()
                        .enumerate()
                        .filter(|(k, _)| mask & (1 << k) != 0)
                        .map(|(_, &((x, y, w, h), (vx, vy), s))| {
                            let t = f as f64;
                            Detection::new(BBox::from_tlwh(x + vx * t, y + vy * t, w, h), s)
                        })
                        .collect();
                    dets.extend(clutter);
                    dets
                })
                .collect()
        })
}

/// Parameter sets, by name (`Params::set`, as `--set` gives them): the defaults and the ends of ranges.
const SORT_SETS: &[&[(&str, &str)]] = &[
    &[],
    &[("max_age", "0"), ("min_hits", "0"), ("iou_threshold", "0")],
    &[
        ("max_age", "4294967295"),
        ("min_hits", "4294967295"),
        ("iou_threshold", "1"),
    ],
];
const BYTETRACK_SETS: &[&[(&str, &str)]] = &[
    &[],
    &[
        ("track_thresh", "0"),
        ("match_thresh", "0"),
        ("track_buffer", "0"),
        ("frame_rate", "0.001"),
        ("min_box_area", "0"),
        ("mot20", "true"),
    ],
    &[
        ("track_thresh", "1"),
        ("match_thresh", "1"),
        ("track_buffer", "4294967295"),
        ("frame_rate", "1000000"),
        ("min_box_area", "-1"),
        ("aspect_ratio_thresh", "1e300"),
    ],
];
const OCSORT_SETS: &[&[(&str, &str)]] = &[
    &[],
    &[
        ("det_thresh", "0"),
        ("max_age", "0"),
        ("min_hits", "0"),
        ("iou_threshold", "0"),
        ("delta_t", "0"),
        ("inertia", "0"),
        ("use_byte", "true"),
    ],
    &[
        ("det_thresh", "1"),
        ("max_age", "4294967295"),
        ("min_hits", "4294967295"),
        ("iou_threshold", "1"),
        ("delta_t", "1000"),
        ("inertia", "100"),
        ("use_byte", "true"),
    ],
];

fn params<P: Params>(set: &[(&str, &str)]) -> P {
    let mut p = P::default();
    for (k, v) in set {
        p.set(k, v).unwrap_or_else(|e| panic!("{k}={v}: {e}"));
    }
    p
}

/// Every tracker with every parameter set, named for failure messages.
fn all_trackers() -> Vec<(String, Box<dyn Tracker>)> {
    let mut out: Vec<(String, Box<dyn Tracker>)> = Vec::new();
    for (i, s) in SORT_SETS.iter().enumerate() {
        out.push((
            format!("sort #{i}"),
            Box::new(Sort::new(params::<SortParams>(s))),
        ));
    }
    for (i, s) in BYTETRACK_SETS.iter().enumerate() {
        out.push((
            format!("bytetrack #{i}"),
            Box::new(ByteTrack::new(params::<ByteTrackParams>(s))),
        ));
    }
    for (i, s) in OCSORT_SETS.iter().enumerate() {
        out.push((
            format!("ocsort #{i}"),
            Box::new(OcSort::new(params::<OcSortParams>(s))),
        ));
    }
    out
}

/// The invariants of one frame's output; `births` maps each id reported so far to its birth frame.
fn check_frame(
    name: &str,
    frame: u32,
    tracks: &[Track],
    births: &mut HashMap<u64, i64>,
) -> Result<(), TestCaseError> {
    let mut ids: Vec<u64> = tracks.iter().map(|t| t.id).collect();
    ids.sort_unstable();
    prop_assert!(
        ids.windows(2).all(|w| w[0] != w[1]),
        "{}: frame {}: repeated id {:?}",
        name,
        frame,
        ids
    );
    for t in tracks {
        prop_assert!(t.id >= 1, "{}: id 0", name);
        prop_assert!(
            t.bbox.xyxy().iter().all(|v| v.is_finite()),
            "{}: frame {}: track {} has a non-finite box {:?}",
            name,
            frame,
            t.id,
            t.bbox
        );
        prop_assert!(
            t.score.is_finite(),
            "{}: frame {}: score {}",
            name,
            frame,
            t.score
        );
        let birth = i64::from(frame) - i64::from(t.age);
        let first = *births.entry(t.id).or_insert(birth);
        prop_assert_eq!(
            first,
            birth,
            "{}: frame {}: id {} reported for a track born in frame {}, first for one born in frame {}",
            name,
            frame,
            t.id,
            birth,
            first
        );
    }
    Ok(())
}

fn run_all(frames: &[Vec<Detection>]) -> Result<(), TestCaseError> {
    run(frames, all_trackers(), true)
}

/// Runs `trackers` on `frames`, checking every frame; with `reset`, also that a reset tracker answers
/// as a fresh one.
fn run(
    frames: &[Vec<Detection>],
    trackers: Vec<(String, Box<dyn Tracker>)>,
    reset: bool,
) -> Result<(), TestCaseError> {
    for (name, mut tracker) in trackers {
        let mut births = HashMap::new();
        for (f, dets) in frames.iter().enumerate() {
            let tracks = tracker.update(dets);
            check_frame(&name, f as u32 + 1, tracks, &mut births)?;
        }
        if !reset {
            continue;
        }
        // A reset tracker is a fresh one: same output on the same input.
        tracker.reset();
        let mut fresh = all_trackers()
            .into_iter()
            .find(|(n, _)| *n == name)
            .unwrap()
            .1;
        for dets in frames {
            let a = tracker.update(dets).to_vec();
            let b = fresh.update(dets).to_vec();
            prop_assert_eq!(a, b, "{}: reset differs from fresh", name);
        }
    }
    Ok(())
}

proptest! {
    #[test]
    fn trackers_keep_their_invariants_on_random_frames(frames in random_frames()) {
        run_all(&frames)?;
    }

    #[test]
    fn trackers_keep_their_invariants_on_moving_objects(frames in moving_objects()) {
        run_all(&frames)?;
    }
}

proptest! {
    // A case is two frames of over a thousand detections each (a thousand-square assignment in the
    // second) through each tracker with its defaults: about a second in a debug build, so two cases.
    #![proptest_config(ProptestConfig::with_cases(2))]

    #[test]
    fn trackers_survive_thousands_of_detections_per_frame(
        frames in prop::collection::vec(prop::collection::vec(detection(), 1000..1200), 2)
    ) {
        let defaults: Vec<(String, Box<dyn Tracker>)> = vec![
            ("sort".into(), Box::new(Sort::new(SortParams::default()))),
            ("bytetrack".into(), Box::new(ByteTrack::new(ByteTrackParams::default()))),
            ("ocsort".into(), Box::new(OcSort::new(OcSortParams::default()))),
        ];
        run(&frames, defaults, false)?;
    }
}

/// Found by these properties: SORT and OC-SORT started a track on a detection without area, reported
/// with a NaN box (their state, centre / area / aspect, cannot hold it; the originals do the same). Such
/// a detection now takes no part, and the identities go to the real detections.
#[test]
fn detections_without_area_start_no_track() {
    let real = BBox::from_tlwh(100.0, 50.0, 40.0, 80.0);
    let frame = [
        Detection::new(BBox::from_tlwh(10.0, 10.0, 0.0, 20.0), 0.9),
        Detection::new(real, 0.9),
        Detection::new(BBox::from_tlwh(10.0, 10.0, 20.0, 0.0), 0.9),
    ];
    let trackers: [(&str, Box<dyn Tracker>); 2] = [
        ("sort", Box::new(Sort::new(SortParams::default()))),
        (
            "ocsort",
            Box::new(OcSort::new(params::<OcSortParams>(&[("min_hits", "0")]))),
        ),
    ];
    for (name, mut t) in trackers {
        let out = t.update(&frame);
        assert_eq!(out.len(), 1, "{name}: {out:?}");
        assert_eq!(out[0].id, 1, "{name}");
        for (a, b) in out[0].bbox.xyxy().iter().zip(real.xyxy()) {
            // OC-SORT reports the last observation as it stores it (single precision).
            assert!((a - b).abs() < 1e-5, "{name}: {:?}", out[0].bbox);
        }
    }
}
