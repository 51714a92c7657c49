//! The scene's occlusion options: occluders that hide what passes behind them (visibility exact, pixels
//! hidden), paths that turn, the generated pairs that meet behind occluders (hidden for the drawn number
//! of frames, coming out where a constant-velocity prediction expects the other one), detections made
//! from the visible ground truth, and `kestrel scene --occluders --det-visibility`.

use crate::common;

use kestrel::BBox;
use kestrel::scene::{HiddenMotion, ObjectSpec, Occluder, Pattern, Scene, SceneConfig, Turn};
use std::process::Command;

/// The scene tests' still, noise-free 160x120 camera, for `frames` frames.
fn still(frames: u32) -> SceneConfig {
    SceneConfig {
        frames,
        ..super::scene::still(160, 120)
    }
}

fn object(id: u64, x: f64, y: f64, w: f64, h: f64, velocity: (f64, f64)) -> ObjectSpec {
    ObjectSpec {
        id,
        size: (w, h),
        start: (x, y),
        velocity,
        sway: (0.0, 0.0, 0.0),
        first_frame: 0,
        last_frame: None,
        depth: 0.0,
        pattern: Pattern::Checker,
        texture_seed: id * 77,
        turns: Vec::new(),
    }
}

#[test]
fn without_occluders_the_new_options_change_nothing() {
    let base = SceneConfig {
        width: 192,
        height: 112,
        frames: 12,
        objects: 4,
        seed: 11,
        ..SceneConfig::default()
    };
    let other = SceneConfig {
        hidden_frames: (3, 5),
        hidden_motion: HiddenMotion::TurnBack,
        ..base.clone()
    };
    let (a, b) = (Scene::new(&base).unwrap(), Scene::new(&other).unwrap());
    assert_eq!(a.objects(), b.objects());
    assert!(a.occluders().is_empty());
    assert_eq!(a.gt_rows(), b.gt_rows());
    for k in [0, 5, 11] {
        assert_eq!(a.frame(k).as_raw(), b.frame(k).as_raw());
    }
    // With occluders, the random objects are the same ones and the pairs come after them.
    let with = Scene::new(&SceneConfig {
        occluders: 1,
        ..base.clone()
    })
    .unwrap();
    assert_eq!(&with.objects()[..4], a.objects());
    assert_eq!(
        with.objects()[4..].iter().map(|o| o.id).collect::<Vec<_>>(),
        [5, 6]
    );
    assert_eq!(with.occluders().len(), 1);
}

/// A 40x30 object moving right at 2 px per frame behind a 40x60 occluder at x 60..100: the covered
/// width is the overlap of [20 + 2k, 60 + 2k] with [60, 100], so the visibility is
/// 1 - overlap / 40 (the object's rows 40..70 lie inside the occluder's 30..90).
#[test]
fn an_occluder_hides_what_passes_behind_it_and_visibility_is_exact() {
    let cfg = still(45);
    let occ = Occluder {
        rect: BBox::new(60.0, 30.0, 100.0, 90.0),
        texture_seed: 9,
    };
    let mover = object(1, 20.0, 40.0, 40.0, 30.0, (2.0, 0.0));
    let with = Scene::with_parts(&cfg, vec![mover], vec![occ.clone()]).unwrap();
    let without = Scene::with_parts(&cfg, vec![], vec![occ]).unwrap();
    for k in 0..cfg.frames {
        let gt = with.gt(k);
        assert_eq!(gt.len(), 1, "the occluder is not an object");
        let x1 = 20.0 + 2.0 * k as f64;
        let covered = ((x1 + 40.0).min(100.0) - x1.max(60.0)).max(0.0);
        let clipped = (x1 + 40.0).min(160.0) - x1;
        let want = (clipped - covered) / 40.0;
        assert!(
            (gt[0].visibility - want).abs() < 1e-12,
            "frame {k}: visibility {} != {want}",
            gt[0].visibility
        );
        // Inside the occluder the pixels are the occluder's whether or not the object is behind it.
        let (a, b) = (with.frame(k), without.frame(k));
        for y in 30..90 {
            for x in 60..100 {
                assert_eq!(a.get_pixel(x, y), b.get_pixel(x, y), "frame {k} ({x}, {y})");
            }
        }
    }
    // Frames 10 to 20 have the object wholly behind (x1 = 40 + ... : 60 <= x1 and x1 + 40 <= 100 at k = 20).
    assert_eq!(with.gt(20)[0].visibility, 0.0);
    assert!(
        with.gt_rows()
            .iter()
            .any(|r| r.frame == 21 && r.conf == 0.0)
    );
}

#[test]
fn a_turn_changes_the_velocity_from_its_frame_on() {
    let cfg = still(12);
    let mut o = object(1, 10.0, 20.0, 12.0, 18.0, (3.0, 0.0));
    o.turns = vec![
        Turn {
            frame: 5,
            velocity: (-1.0, 2.0),
        },
        Turn {
            frame: 8,
            velocity: (0.0, 0.0),
        },
    ];
    let s = Scene::with_objects(&cfg, vec![o]).unwrap();
    for k in 0..cfg.frames {
        let t = k as f64;
        let (x, y) = match k {
            0..=5 => (10.0 + 3.0 * t, 20.0),
            6..=8 => (25.0 - (t - 5.0), 20.0 + 2.0 * (t - 5.0)),
            _ => (22.0, 26.0),
        };
        let b = s.gt(k)[0].bbox;
        assert!(
            (b.x1 - x).abs() < 1e-9 && (b.y1 - y).abs() < 1e-9,
            "frame {k}: {b:?}, want ({x}, {y})"
        );
    }
    // Turns out of order are refused.
    let mut bad = object(1, 0.0, 0.0, 5.0, 5.0, (1.0, 0.0));
    bad.turns = vec![
        Turn {
            frame: 4,
            velocity: (0.0, 1.0),
        },
        Turn {
            frame: 4,
            velocity: (1.0, 0.0),
        },
    ];
    let e = Scene::with_objects(&cfg, vec![bad])
        .unwrap_err()
        .to_string();
    assert!(e.contains("increasing frame order"), "{e}");
    let bad_occ = Occluder {
        rect: BBox::new(5.0, 5.0, 5.0, 9.0),
        texture_seed: 1,
    };
    let e = Scene::with_parts(&cfg, vec![], vec![bad_occ])
        .unwrap_err()
        .to_string();
    assert!(e.contains("occluder 1"), "{e}");
}

/// Centre of an object's ground-truth box at frame `k`, if it is in the image.
fn centre(s: &Scene, id: u64, k: u32) -> Option<((f64, f64), f64)> {
    s.gt(k)
        .into_iter()
        .find(|g| g.id == id)
        .map(|g| (g.bbox.center(), g.visibility))
}

/// For each generated pair: each member is less than half visible behind its occluder for `lo..=hi`
/// frames (one more or less
/// for the rounding of the path to frames), and a constant-velocity prediction from its last two frames
/// at least half visible, carried to its first such frame after the occluder, lands nearer the other
/// member (`fooled`) or nearer itself (the straight control).
fn check_pairs(motion: HiddenMotion, fooled: bool) {
    let cfg = SceneConfig {
        frames: 160,
        objects: 0,
        seed: 21,
        camera_pan: false,
        camera_zoom: false,
        speed: (0.8, 1.6),
        occluders: 3,
        hidden_frames: (12, 22),
        hidden_motion: motion,
        ..SceneConfig::default()
    };
    let s = Scene::new(&cfg).unwrap();
    assert_eq!(s.objects().len(), 6);
    assert_eq!(s.occluders().len(), 3);
    for pair in s.objects().chunks(2) {
        let (a, b) = (&pair[0], &pair[1]);
        // Similar sizes (5 % each way), people's patterns, different textures.
        assert!((a.size.1 / b.size.1 - 1.0).abs() < 0.11, "{a:?} {b:?}");
        assert!(!matches!(a.pattern, Pattern::Vehicle) && !matches!(b.pattern, Pattern::Vehicle));
        assert_ne!(a.texture_seed, b.texture_seed);
        for (me, other) in [(a, b), (b, a)] {
            // Hidden by the occluders alone (side by side, the farther one is also partly behind the
            // nearer one).
            let alone = Scene::with_parts(&cfg, vec![me.clone()], s.occluders().to_vec()).unwrap();
            let frames: Vec<(u32, (f64, f64), f64)> = (0..cfg.frames)
                .filter_map(|k| centre(&alone, me.id, k).map(|(c, v)| (k, c, v)))
                .collect();
            let hidden: Vec<u32> = frames.iter().filter(|f| f.2 < 0.5).map(|f| f.0).collect();
            assert!(
                (11..=23).contains(&hidden.len()),
                "object {}: {} frames less than half visible",
                me.id,
                hidden.len()
            );
            // One run of hidden frames.
            assert_eq!(
                hidden.last().unwrap() - hidden[0] + 1,
                hidden.len() as u32,
                "object {}",
                me.id
            );
            let before: Vec<_> = frames.iter().filter(|f| f.0 < hidden[0]).collect();
            let after = frames
                .iter()
                .find(|f| f.0 > *hidden.last().unwrap())
                .unwrap();
            let (p, q) = (before[before.len() - 2], before[before.len() - 1]);
            let steps = (after.0 - q.0) as f64;
            let pred = (
                q.1.0 + (q.1.0 - p.1.0) * steps,
                q.1.1 + (q.1.1 - p.1.1) * steps,
            );
            let dist = |c: (f64, f64)| (c.0 - pred.0).hypot(c.1 - pred.1);
            let (other_c, _) = centre(&s, other.id, after.0).unwrap();
            let (d_me, d_other) = (dist(after.1), dist(other_c));
            assert_eq!(
                d_other < d_me,
                fooled,
                "{motion:?}, object {}: prediction {pred:?} is {d_me:.1} px from itself, {d_other:.1} \
                 px from {}",
                me.id,
                other.id
            );
        }
    }
}

#[test]
fn turn_back_pairs_come_out_where_the_other_was_predicted() {
    check_pairs(HiddenMotion::TurnBack, true);
}

#[test]
fn swap_lane_pairs_come_out_in_each_others_lane() {
    check_pairs(HiddenMotion::SwapLanes, true);
}

#[test]
fn straight_pairs_come_out_where_they_were_predicted() {
    check_pairs(HiddenMotion::Straight, false);
}

#[test]
fn detections_are_the_visible_truth_with_bounded_jitter() {
    let cfg = SceneConfig {
        frames: 40,
        objects: 4,
        occluders: 2,
        seed: 3,
        ..SceneConfig::default()
    };
    let s = Scene::new(&cfg).unwrap();
    let exact = s.detection_rows(0.4, 0.0).unwrap();
    let jittered = s.detection_rows(0.4, 0.05).unwrap();
    assert_eq!(jittered, s.detection_rows(0.4, 0.05).unwrap(), "seeded");
    let mut want = 0;
    for k in 0..cfg.frames {
        let visible: Vec<_> = s
            .gt(k)
            .into_iter()
            .filter(|g| g.visibility >= 0.4)
            .collect();
        want += visible.len();
        let ex: Vec<_> = exact.iter().filter(|r| r.frame == k + 1).collect();
        let ji: Vec<_> = jittered.iter().filter(|r| r.frame == k + 1).collect();
        assert_eq!((ex.len(), ji.len()), (visible.len(), visible.len()));
        for ((g, e), j) in visible.iter().zip(ex).zip(ji) {
            assert_eq!(e.bbox, g.bbox);
            assert_eq!(e.conf, 0.6 + 0.4 * g.visibility);
            assert_eq!(e.id, -1);
            let (w, h) = (g.bbox.width(), g.bbox.height());
            let d = [
                (j.bbox.x1 - g.bbox.x1) / w,
                (j.bbox.y1 - g.bbox.y1) / h,
                (j.bbox.x2 - g.bbox.x2) / w,
                (j.bbox.y2 - g.bbox.y2) / h,
            ];
            assert!(d.iter().all(|v| v.abs() <= 0.05 + 1e-12), "{d:?}");
        }
    }
    assert_eq!(exact.len(), want);
    assert!(jittered.iter().zip(&exact).any(|(j, e)| j.bbox != e.bbox));
    assert!(s.detection_rows(1.5, 0.0).is_err());
    assert!(s.detection_rows(0.5, 0.3).is_err());
}

#[test]
fn cli_writes_the_occluded_scene_and_its_detections() {
    let dir = common::temp_dir("scene-occluders-cli");
    let out = dir.join("seq");
    let args = [
        "scene",
        "--width",
        "320",
        "--height",
        "180",
        "--frames",
        "30",
        "--objects",
        "2",
        "--occluders",
        "2",
        "--min-hidden",
        "8",
        "--max-hidden",
        "12",
        "--hidden-motion",
        "swap-lanes",
        "--seed",
        "4",
        "--det-visibility",
        "0.5",
        "--det-jitter",
        "0.02",
        "--out",
    ];
    let run = Command::new(env!("CARGO_BIN_EXE_kestrel"))
        .args(args)
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let cfg = SceneConfig {
        width: 320,
        height: 180,
        frames: 30,
        objects: 2,
        occluders: 2,
        hidden_frames: (8, 12),
        hidden_motion: HiddenMotion::SwapLanes,
        seed: 4,
        ..SceneConfig::default()
    };
    let s = Scene::new(&cfg).unwrap();
    let want = s.detection_rows(0.5, 0.02).unwrap();
    let got = kestrel::io::mot::read_detections(
        &out.join("det/det.txt"),
        &kestrel::io::mot::DetOptions::default(),
    )
    .unwrap();
    assert_eq!(got.len(), want.len());
    for r in &want {
        assert!(
            got.get(r.frame).iter().any(|d| {
                d.score == r.conf
                    && d.bbox
                        .xyxy()
                        .iter()
                        .zip(r.bbox.xyxy())
                        .all(|(a, b)| (a - b).abs() < 1e-9)
            }),
            "{r:?} not read back"
        );
    }
    let gt = std::fs::read_to_string(out.join("gt/gt.txt")).unwrap();
    assert_eq!(gt.lines().count(), s.gt_rows().len());
    // A bad value is refused before anything is written.
    let bad = dir.join("bad");
    let run = Command::new(env!("CARGO_BIN_EXE_kestrel"))
        .args(["scene", "--frames", "3", "--det-visibility", "1.5", "--out"])
        .arg(&bad)
        .output()
        .unwrap();
    assert!(!run.status.success());
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(err.contains("minimum visibility"), "{err}");
    assert!(!bad.exists());
    let run = Command::new(env!("CARGO_BIN_EXE_kestrel"))
        .args([
            "scene",
            "--frames",
            "3",
            "--occluders",
            "2",
            "--min-hidden",
            "9",
        ])
        .args(["--max-hidden", "4", "--out"])
        .arg(&bad)
        .output()
        .unwrap();
    assert!(!run.status.success());
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(err.contains("hidden_frames"), "{err}");
    assert!(!bad.exists());
}
