//! `Track::det_index`: every tracker by detection says which of the frame's detections updated (or started)
//! each track it reports, and `None` for a track it reports while coasting.
//!
//! - By construction: two objects whose detections come in a different order every frame, each followed by
//!   one track; the index must point at that object's detection whichever position it has.
//! - On real data: on the MOT17 val-half detections (ByteTrack, OC-SORT, CenterTrack) and SORT's MOT15
//!   detections, every index is in range and points at the detection the track's box came from: the same
//!   box (to 1e-3 px: OC-SORT's observation conversions, CenterTrack's float32) for OC-SORT and CenterTrack,
//!   which report the matched detection itself; for SORT and ByteTrack, whose boxes are the Kalman
//!   filter's after the update, a detection with the track's score (the matched detection's, exactly)
//!   that overlaps the reported box (IoU > 0.3; in a crowd a neighbour may overlap it more).
use crate::common;

use kestrel::geometry::PixelConvention;
use kestrel::io::mot::{DetOptions, read_detections};
use kestrel::trackers::{
    ByteTrack, ByteTrackParams, CenterTrack, CenterTrackParams, OcSort, OcSortParams, Sort,
    SortParams, Tracker,
};
use kestrel::{BBox, Detection, Track};

/// Object `o` (0 or 1) in frame `k`: 40 x 100 boxes 300 px apart, moving 3 px per frame.
fn object(o: usize, k: usize) -> Detection {
    let x = 100.0 + 300.0 * o as f64 + 3.0 * k as f64;
    Detection::with_class(BBox::from_tlwh(x, 50.0, 40.0, 100.0), 0.9, 0)
}

/// Frames of both objects in alternating order, object 1 missing in frame 6; returns, per frame, the
/// object at each position.
fn frames() -> Vec<(Vec<Detection>, Vec<usize>)> {
    (0..10)
        .map(|k| {
            let order: Vec<usize> = match (k, k % 2) {
                (6, _) => vec![0],
                (_, 0) => vec![0, 1],
                _ => vec![1, 0],
            };
            (order.iter().map(|&o| object(o, k)).collect(), order)
        })
        .collect()
}

/// Runs `tracker` over [`frames`]: the identity of each object is the one its track got in the first frame;
/// every reported track with an index must point at its own object, and a coasting one must have none.
/// Returns how many reported tracks had an index and how many had none.
fn check_by_construction(name: &str, tracker: &mut dyn Tracker) -> (usize, usize) {
    let mut id_of = [0u64; 2];
    let (mut with, mut without) = (0, 0);
    for (k, (dets, order)) in frames().iter().enumerate() {
        let tracks = tracker.update(dets).to_vec();
        if k == 0 {
            assert_eq!(tracks.len(), 2, "{name}: both objects start tracks");
            for t in &tracks {
                let i = t.det_index.expect("a new track has its detection") as usize;
                id_of[order[i]] = t.id;
            }
            continue;
        }
        for t in &tracks {
            let o = id_of.iter().position(|&id| id == t.id).unwrap_or_else(|| {
                panic!("{name}: frame {k}: unexpected track {t:?}");
            });
            match t.det_index {
                Some(i) => {
                    with += 1;
                    assert_eq!(order[i as usize], o, "{name}: frame {k}: {t:?}");
                }
                None => {
                    without += 1;
                    assert!(
                        !order.contains(&o),
                        "{name}: frame {k}: track {} of a detected object has no index",
                        t.id
                    );
                }
            }
        }
    }
    (with, without)
}

#[test]
fn the_index_follows_each_object_whatever_its_position() {
    let sort = SortParams {
        min_hits: 1,
        ..SortParams::default()
    };
    assert_eq!(
        check_by_construction("sort", &mut Sort::new(sort)).1,
        0,
        "SORT reports matched tracks only"
    );
    check_by_construction("ocsort", &mut OcSort::new(OcSortParams::default()));
    check_by_construction("bytetrack", &mut ByteTrack::new(ByteTrackParams::default()));
    // CenterTrack keeps an unmatched track (max_age 3) and reports it: object 1 coasts in frame 6.
    let ct = CenterTrackParams {
        max_age: 3,
        ..CenterTrackParams::default()
    };
    let (with, without) = check_by_construction("centertrack", &mut CenterTrack::new(ct));
    assert_eq!((with, without), (17, 1));
}

/// What a reported track's index must satisfy against the frame's detections.
#[derive(Clone, Copy)]
enum BoxFrom {
    /// The reported box is the detection's own (to 1e-3 px).
    Detection,
    /// The reported box is a Kalman update with the detection, and the score the detection's.
    Kalman,
}

fn check_real(name: &str, tracker: &mut dyn Tracker, det_file: &str, rule: BoxFrom) -> usize {
    let Some(path) = common::data(det_file) else {
        return 0;
    };
    let dets = read_detections(&path, &DetOptions::default()).unwrap();
    let mut checked = 0;
    for frame in dets.frames() {
        let d = dets.get(frame);
        let tracks: Vec<Track> = tracker.update(d).to_vec();
        for t in &tracks {
            let Some(i) = t.det_index else {
                panic!(
                    "{name} {det_file} frame {frame}: reported track {} has no index",
                    t.id
                );
            };
            let i = i as usize;
            assert!(
                i < d.len(),
                "{name} frame {frame}: index {i} of {}",
                d.len()
            );
            match rule {
                BoxFrom::Detection => {
                    let (a, b) = (t.bbox.tlwh(), d[i].bbox.tlwh());
                    assert!(
                        a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-3),
                        "{name} frame {frame}: track {} box {a:?}, its detection {i} {b:?}",
                        t.id
                    );
                }
                BoxFrom::Kalman => {
                    // The Kalman update pulls the box part way to its detection, which in a crowd may
                    // leave it overlapping a neighbour more; the score is the detection's own, exactly.
                    let own = t.bbox.iou(&d[i].bbox, PixelConvention::Continuous);
                    assert!(
                        t.score == d[i].score && own > 0.3,
                        "{name} {det_file} frame {frame}: track {} score {} IoU {own} with its \
                         detection {i} (score {})",
                        t.id,
                        t.score,
                        d[i].score
                    );
                }
            }
            checked += 1;
        }
    }
    checked
}

#[test]
fn the_index_points_at_the_detection_the_box_came_from_on_real_data() {
    let val = |seq: &str| format!("MOT17/val_half/{seq}/det/det.txt");
    let mut checked = 0;
    for seq in ["MOT17-02-FRCNN", "MOT17-09-FRCNN"] {
        let bt = ByteTrackParams {
            track_thresh: 0.6,
            match_thresh: 0.9,
            min_box_area: 100.0,
            ..ByteTrackParams::default()
        };
        checked += check_real(
            "bytetrack",
            &mut ByteTrack::new(bt),
            &val(seq),
            BoxFrom::Kalman,
        );
        let oc = OcSortParams {
            use_byte: true,
            ..OcSortParams::default()
        };
        checked += check_real(
            "ocsort",
            &mut OcSort::new(oc),
            &val(seq),
            BoxFrom::Detection,
        );
        let ct = CenterTrackParams {
            track_thresh: 0.5,
            new_thresh: 0.6,
            ..CenterTrackParams::default()
        };
        checked += check_real(
            "centertrack",
            &mut CenterTrack::new(ct),
            &val(seq),
            BoxFrom::Detection,
        );
    }
    checked += check_real(
        "sort",
        &mut Sort::new(SortParams::default()),
        "MOT15/train/ADL-Rundle-6/det/sort_frcnn_det.txt",
        BoxFrom::Kalman,
    );
    if common::data_dir().is_some() {
        assert!(checked > 20_000, "only {checked} tracks checked");
    }
}
