//! Mode transitions of the look-back engine on hand-made sequences: a textured box moving at a constant
//! speed over a flat background, detections given by hand, the clock replayed by hand (skip 2: the answer
//! for frame j is applied at frame j + 3, the detector takes frames 0, 3, 6, ...).

// Frame-indexed loops mirror the frame numbers the assertions talk about.
#![allow(clippy::needless_range_loop, clippy::type_complexity)]

use kestrel::BBox;
use kestrel::flow::{GrayImage, Pyramid};
use kestrel::lookback::{Engine, LookbackParams, Mode, Phase, PyramidHistory};
use kestrel::types::{Detection, Track};

const W: usize = 240;
const H: usize = 160;

/// The object's box in frame k: 40 x 30 at (40 + 3k, 50 + k).
fn gt(k: usize) -> BBox {
    BBox::from_tlwh(40.0 + 3.0 * k as f64, 50.0 + k as f64, 40.0, 30.0)
}

/// A second object moving left: 30 x 30 at (180 - 2k, 120).
fn gt2(k: usize) -> BBox {
    BBox::from_tlwh(180.0 - 2.0 * k as f64, 120.0, 30.0, 30.0)
}

/// Deterministic texture: 4x4 blocks of hashed intensities (strong, unambiguous corners).
fn texture(u: usize, v: usize, salt: u32) -> u8 {
    let mut h =
        (u as u32 / 4).wrapping_mul(73_856_093) ^ (v as u32 / 4).wrapping_mul(19_349_663) ^ salt;
    h ^= h >> 13;
    h = h.wrapping_mul(0x5bd1_e995);
    h ^= h >> 15;
    40 + (h % 180) as u8
}

fn render(k: usize, objects: &[(BBox, u32)], flat: bool) -> GrayImage {
    let mut img = GrayImage::filled(W, H, 20);
    if flat {
        return img;
    }
    for (b, salt) in objects {
        let (x0, y0) = (b.x1 as usize, b.y1 as usize);
        for v in 0..b.height() as usize {
            for u in 0..b.width() as usize {
                let (x, y) = (x0 + u, y0 + v);
                if x < W && y < H {
                    img.data[y * W + x] = texture(u, v, *salt);
                }
            }
        }
    }
    let _ = k;
    img
}

struct Frames(Vec<Pyramid>);

impl PyramidHistory for Frames {
    fn get(&self, k: usize) -> Option<&Pyramid> {
        self.0.get(k)
    }
}

fn frames(n: usize, two: bool, flat: bool) -> Frames {
    Frames(
        (0..n)
            .map(|k| {
                let mut objs = vec![(gt(k), 1u32)];
                if two {
                    objs.push((gt2(k), 2u32));
                }
                let mut p = Pyramid::new();
                p.build(&render(k, &objs, flat), 3);
                p
            })
            .collect(),
    )
}

/// Replays skip `skip` by hand: the detector takes frames 0, s+1, ...; frame j's answer (from `dets`) is
/// applied at frame j + s + 1. Returns the output of every frame and the phases after each frame.
fn replay(
    mode: Mode,
    skip: usize,
    fr: &Frames,
    dets: &dyn Fn(usize) -> Vec<Detection>,
) -> (Vec<Vec<Track>>, Vec<Vec<(u64, Phase)>>) {
    replay_with(mode, skip, fr, dets, LookbackParams::default())
}

/// [`replay`] with other parameters.
fn replay_with(
    mode: Mode,
    skip: usize,
    fr: &Frames,
    dets: &dyn Fn(usize) -> Vec<Detection>,
    params: LookbackParams,
) -> (Vec<Vec<Track>>, Vec<Vec<(u64, Phase)>>) {
    replay_ordered(mode, skip, fr, dets, params, false)
}

/// [`replay_with`]; with `offer_first`, each frame is handed to the detector before that frame's answer
/// is applied (the real-time loop's order) instead of after it (the virtual clock's).
fn replay_ordered(
    mode: Mode,
    skip: usize,
    fr: &Frames,
    dets: &dyn Fn(usize) -> Vec<Detection>,
    params: LookbackParams,
    offer_first: bool,
) -> (Vec<Vec<Track>>, Vec<Vec<(u64, Phase)>>) {
    let stride = skip + 1;
    drive(mode, params, fr, &mut |e, k| {
        let offer = k % stride == 0;
        if offer && offer_first {
            e.detector_frame(k);
        }
        if k >= stride && (k - stride) % stride == 0 {
            let j = k - stride;
            e.apply_detections(j, &dets(j), fr);
        }
        if offer && !offer_first {
            e.detector_frame(k);
        }
    })
}

/// Runs an engine over `fr`: per frame the motion step, then `clock` (which hands frames to the detector
/// and applies its answers), then the frame's end. Returns the output and the phases after every frame.
fn drive(
    mode: Mode,
    params: LookbackParams,
    fr: &Frames,
    clock: &mut dyn FnMut(&mut Engine, usize),
) -> (Vec<Vec<Track>>, Vec<Vec<(u64, Phase)>>) {
    let n = fr.0.len();
    let mut e = Engine::new(mode, params, 30.0);
    let mut outs = vec![Vec::new(); n];
    let mut phases = Vec::new();
    let mut emitted = Vec::new();
    for k in 0..n {
        e.begin_frame(k, fr);
        clock(&mut e, k);
        e.end_frame(k, fr, &mut emitted);
        for (f, t) in emitted.drain(..) {
            outs[f] = t;
        }
        phases.push(e.phases());
    }
    (outs, phases)
}

fn det(b: BBox) -> Detection {
    Detection::new(b, 0.9)
}

fn assert_close(a: &BBox, b: &BBox, tol: f64, what: &str) {
    let d = [a.x1 - b.x1, a.y1 - b.y1, a.x2 - b.x2, a.y2 - b.y2];
    assert!(
        d.iter().all(|v| v.abs() <= tol),
        "{what}: {a:?} vs {b:?} (tolerance {tol})"
    );
}

/// From frame `from` on, the two objects of `frames(_, true, _)` (ids 1 and 2) are where they are.
fn assert_both_marched(outs: &[Vec<Track>], from: usize, mode: Mode) {
    for (k, out) in outs.iter().enumerate().skip(from) {
        assert_eq!(out.len(), 2, "{} frame {k}", mode.name());
        for t in out {
            let want = if t.id == 1 { gt(k) } else { gt2(k) };
            assert_close(&t.bbox, &want, 0.05, &format!("{} frame {k}", mode.name()));
        }
    }
}

#[test]
fn lookback_u_l_t_and_constant_speed_marched_exactly() {
    let fr = frames(30, false, false);
    let (outs, phases) = replay(Mode::Lookback, 2, &fr, &|j| vec![det(gt(j))]);
    // U: frames 0..2 were sent to the detector but nothing is known yet.
    for k in 0..3 {
        assert!(
            outs[k].is_empty(),
            "frame {k}: no track before the first answer"
        );
    }
    // L: the stale box of frame 0 arrives at frame 3, shown where it was.
    assert_eq!(phases[3], vec![(1, Phase::Locking)]);
    assert_eq!(outs[3][0].bbox, gt(0));
    // The answer for frame 3 arrives at 6: points inside the fresh box in frame 3 march it to frame 6 -> T.
    assert_eq!(phases[6], vec![(1, Phase::Tracking)]);
    assert_close(&outs[6][0].bbox, &gt(6), 0.05, "frame 6 (L -> T hand-over)");
    // T: the centroid carries the box between answers, and each answer is marched by the
    // pre-calculated motion (one vector addition): exact at every frame for constant motion.
    for k in 6..30 {
        assert_eq!(outs[k].len(), 1);
        assert_eq!(outs[k][0].id, 1, "frame {k}: one identity");
        assert_close(&outs[k][0].bbox, &gt(k), 0.05, &format!("frame {k}"));
    }
    assert!(phases[29].iter().all(|(_, p)| *p == Phase::Tracking));
}

#[test]
fn lookback_plus_marches_constant_speed_exactly() {
    let fr = frames(30, false, false);
    let (outs, _) = replay(Mode::LookbackPlus, 2, &fr, &|j| vec![det(gt(j))]);
    for k in 6..30 {
        assert_close(&outs[k][0].bbox, &gt(k), 0.05, &format!("frame {k}"));
    }
}

#[test]
fn offering_a_frame_before_or_after_its_answer_gives_the_same_tracks() {
    // Real time hands frame k to the detector before it polls the answers that came in, the virtual
    // clock after; the tracks an answer starts or re-locks at frame k must still be snapshotted at k,
    // so that the next answer (for frame k) selects their points against its fresh boxes.
    let fr = frames(30, true, false);
    let dets = |j: usize| vec![det(gt(j)), det(gt2(j))];
    for mode in [Mode::Lookback, Mode::LookbackPlus] {
        let p = LookbackParams::default();
        let after = replay_ordered(mode, 2, &fr, &dets, p.clone(), false);
        let before = replay_ordered(mode, 2, &fr, &dets, p, true);
        assert_eq!(before, after, "{}", mode.name());
        // Both objects are marched exactly from the hand-over on, under either order.
        assert_both_marched(&after.0, 6, mode);
    }
}

#[test]
fn offers_the_detector_never_took_do_not_change_the_tracks() {
    // A detector five frames slow, offered every frame (real time at skip 0): it takes frames 0, 5,
    // 10, ...; each offer in between waits in its one-frame mailbox until the next one replaces it. The
    // replaced offers must not crowd out the snapshot of the frame it did take: the tracks equal those of
    // a detector offered only the frames it takes.
    let fr = frames(40, true, false);
    let dets = |j: usize| vec![det(gt(j)), det(gt2(j))];
    for mode in [Mode::Lookback, Mode::LookbackPlus] {
        let p = LookbackParams::default();
        let (only_taken, _) = replay_ordered(mode, 4, &fr, &dets, p.clone(), true);
        let (outs, _) = drive(mode, p, &fr, &mut |e, k| {
            e.detector_frame(k);
            if k >= 1 && (k - 1) % 5 != 0 {
                e.offer_withdrawn(k - 1); // replaced by frame k while it waited
            }
            if k >= 5 && k % 5 == 0 {
                e.apply_detections(k - 5, &dets(k - 5), &fr);
            }
        });
        assert_eq!(outs, only_taken, "{}", mode.name());
    }
}

#[test]
fn answers_overtaken_by_the_next_offer_still_march_exactly() {
    // Offered every 4th frame, five frames per inference: the detector takes 0, then 4 (waiting since
    // frame 4) when 0's answer arrives at frame 5, then 8 at 10, 12 at 15. Each answer is applied after the
    // next offer was handed over, so the points it re-locks or starts must keep their positions in that
    // frame for the answer after it.
    let fr = frames(20, true, false);
    let dets = |j: usize| vec![det(gt(j)), det(gt2(j))];
    for mode in [Mode::Lookback, Mode::LookbackPlus] {
        let (outs, _) = drive(mode, LookbackParams::default(), &fr, &mut |e, k| {
            if k % 4 == 0 {
                e.detector_frame(k);
            }
            if k >= 5 && k % 5 == 0 {
                let j = (k / 5 - 1) * 4;
                e.apply_detections(j, &dets(j), &fr);
            }
        });
        // The published tracker's L points are picked at frame 5, after frame 4 went to the detector, so
        // the answer for 4 finds no snapshot and is marched by the motion logged from 5: one frame short
        // until the answer for 8 (T, the centroid log) comes at 15. lookback-plus's birth catch-up passes
        // frame 4 on its way from 0 to 5 and keeps the points' positions there.
        assert_both_marched(&outs, if mode == Mode::Lookback { 15 } else { 5 }, mode);
    }
}

#[test]
fn motion_off_shows_stale_boxes() {
    let fr = frames(20, false, false);
    let (outs, _) = replay(Mode::MotionOff, 2, &fr, &|j| vec![det(gt(j))]);
    for k in 3..20 {
        let j = (k / 3 - 1) * 3; // the last answer applied
        assert_eq!(outs[k][0].bbox, gt(j), "frame {k}");
    }
}

#[test]
fn every_frame_shows_each_frames_detection() {
    let fr = frames(10, false, false);
    let mut e = Engine::new(Mode::EveryFrame, LookbackParams::default(), 30.0);
    let mut out = Vec::new();
    for k in 0..10 {
        e.begin_frame(k, &fr);
        e.detector_frame(k);
        e.apply_detections(k, &[det(gt(k))], &fr);
        e.end_frame(k, &fr, &mut out);
    }
    for (k, (f, t)) in out.iter().enumerate() {
        assert_eq!(*f, k);
        assert_eq!(t[0].bbox, gt(k));
        assert_eq!(t[0].id, 1);
    }
}

#[test]
fn miss_keeps_track_alive_for_keep_alive_frames_then_ends_it() {
    let fr = frames(40, false, false);
    // Answers for frames 0, 3, 6 hold the object; from frame 9 on the detector misses it.
    let (outs, _) = replay(Mode::Lookback, 2, &fr, &|j| {
        if j <= 6 { vec![det(gt(j))] } else { vec![] }
    });
    // Last match: the answer for frame 6, applied at frame 9. Alive while frames since <= 10.
    for k in 9..=19 {
        assert_eq!(outs[k].len(), 1, "frame {k}: kept alive");
        assert_eq!(outs[k][0].time_since_update as usize, k - 9);
        // Coasting on motion, still on the object.
        assert_close(
            &outs[k][0].bbox,
            &gt(k),
            0.25,
            &format!("coasting frame {k}"),
        );
    }
    for k in 20..40 {
        assert!(outs[k].is_empty(), "frame {k}: ended (F)");
    }
}

#[test]
fn lookback_plus_keeps_a_track_through_one_missed_answer_at_high_skip() {
    // Skip 5: answers every 6 frames, so the published keep-alive of 10 frames is less than two answers.
    // The answer for frame 18 (applied at 24) misses the object; the one for frame 24 (at 30) has it.
    let fr = frames(40, false, false);
    let dets = |j: usize| {
        if j == 18 { vec![] } else { vec![det(gt(j))] }
    };
    let (lb, _) = replay(Mode::Lookback, 5, &fr, &dets);
    let first = lb[10][0].id;
    // Published: last match at 18, ended after frame 28; frame 24's answer starts a new track.
    assert_eq!(lb[28].len(), 1);
    assert!(lb[29].is_empty(), "lookback frame 29: ended by keep-alive");
    assert_eq!(lb[30].len(), 1);
    assert_ne!(lb[30][0].id, first, "lookback: a new id after the gap");

    // lookback-plus survives two answers (12 frames here): the same track takes frame 24's answer.
    let (plus, _) = replay(Mode::LookbackPlus, 5, &fr, &dets);
    let id = plus[10][0].id;
    for k in 24..40 {
        assert_eq!(plus[k].len(), 1, "lookback-plus frame {k}");
        assert_eq!(plus[k][0].id, id, "lookback-plus frame {k}: same id");
    }
    assert_eq!(plus[29][0].time_since_update, 11);
    assert_eq!(plus[30][0].time_since_update, 0);
    assert_close(&plus[30][0].bbox, &gt(30), 0.25, "lookback-plus frame 30");
}

#[test]
fn iou_association_keeps_ids_and_starts_new_ones() {
    let fr = frames(30, true, false);
    // The second object is only detected from frame 9 on.
    let (outs, _) = replay(Mode::Lookback, 2, &fr, &|j| {
        let mut v = vec![det(gt(j))];
        if j >= 9 {
            v.push(det(gt2(j)));
        }
        v
    });
    assert_eq!(outs[11].len(), 1);
    assert_eq!(
        outs[12].len(),
        2,
        "second object born when its first answer arrives"
    );
    for k in 12..30 {
        let a = outs[k].iter().find(|t| t.id == 1).expect("id 1 kept");
        let b = outs[k].iter().find(|t| t.id == 2).expect("new id 2");
        assert!(a.bbox.iou(&gt(k), Default::default()) > 0.9, "frame {k}");
        if k >= 15 {
            assert_close(&b.bbox, &gt2(k), 0.05, &format!("second object frame {k}"));
        }
    }
}

#[test]
fn no_corners_leaves_track_untracked_with_its_box() {
    let fr = frames(12, false, true);
    let (outs, phases) = replay(Mode::Lookback, 2, &fr, &|j| vec![det(gt(j))]);
    assert_eq!(phases[3], vec![(1, Phase::Untracked)]);
    assert_eq!(outs[4][0].bbox, gt(0), "U: the stale box is shown unmoved");
    // The next answer re-locks (still no corners on a flat image): the fresh box, unmoved.
    assert_eq!(phases[6], vec![(1, Phase::Untracked)]);
    assert_eq!(outs[7][0].bbox, gt(3));
}

/// A fast object: 40 x 30 moving (16, 12) px per answer interval at skip 2, so that a stale box and the
/// next answer overlap by IoU 0.22 (< 0.3) while the answer's centre lies well inside the stale box grown
/// 1.2x: the IoU association starts a new id, the centre association keeps the track.
#[test]
fn centre_association_keeps_a_fast_object_that_iou_loses() {
    let fast = |k: usize| {
        BBox::from_tlwh(
            40.0 + 16.0 / 3.0 * k as f64,
            20.0 + 4.0 * k as f64,
            40.0,
            30.0,
        )
    };
    let n = 20;
    let fr = Frames(
        (0..n)
            .map(|k| {
                let mut p = Pyramid::new();
                p.build(&render(k, &[(fast(k), 1)], false), 3);
                p
            })
            .collect(),
    );
    assert!(fast(0).iou(&fast(3), Default::default()) < 0.3);
    let dets = |j: usize| vec![det(fast(j))];
    let ids = |outs: &[Vec<Track>]| -> Vec<Vec<u64>> {
        outs.iter()
            .map(|o| o.iter().map(|t| t.id).collect())
            .collect()
    };
    // The papers' IoU association: the answer for frame 3 (applied at frame 6) starts id 2.
    let (outs, _) = replay(Mode::Lookback, 2, &fr, &dets);
    assert_eq!(ids(&outs)[5], vec![1]);
    assert!(ids(&outs)[6].contains(&2), "{:?}", ids(&outs)[6]);
    // With the centre association the track keeps id 1 throughout, alone.
    let params = LookbackParams {
        centre_association: true,
        ..LookbackParams::default()
    };
    let (outs, _) = replay_with(Mode::Lookback, 2, &fr, &dets, params);
    for k in 3..n {
        assert_eq!(ids(&outs)[k], vec![1], "frame {k}");
    }
    // lookback-plus's birth catch-up already carries the box to the present: one id either way.
    for centre_association in [false, true] {
        let params = LookbackParams {
            centre_association,
            ..LookbackParams::default()
        };
        let (outs, _) = replay_with(Mode::LookbackPlus, 2, &fr, &dets, params);
        for k in 3..n {
            assert_eq!(ids(&outs)[k], vec![1], "lookback-plus frame {k}");
        }
    }
}
