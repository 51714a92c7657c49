//! Identity with appearance: on a rendered scene where pairs of similar-size people meet behind pillars
//! and come out where a constant-velocity prediction expects the other one (`kestrel scene --occluders`),
//! embedded with OSNet through kestrel's own embedder, DeepSORT and StrongSORT keep identities that
//! ByteTrack and OC-SORT swap, and the same trackers with appearance taken away swap them again; BoT-SORT,
//! whose appearance only acts where the IoU with the prediction is already good, swaps them as ByteTrack.
//!
//! The detections are the scene's ground-truth boxes of the people at least 40 % visible
//! ([`Scene::detection_rows`], 2 % seeded edge jitter), so every tracker gets the same boxes and the only
//! difference between runs is how they associate; the ground truth is exact (visibility from the
//! rectangles), evaluated with kestrel's TrackEval-exact metrics (MOT17 rules).

use crate::common;

use kestrel::Detection;
use kestrel::detect::reid::{EmbedderOptions, OnnxEmbedder};
use kestrel::detect::{Backend, Embedder};
use kestrel::eval::{Benchmark, SequenceInput, evaluate_mot_sequence};
use kestrel::io::mot::FrameDets;
use kestrel::scene::{HiddenMotion, Scene, SceneConfig};
use kestrel::trackers::{OutputFilter, Sequence, TrackerKind, TrackerSetup, run_sequence};

/// The scene of the table in docs/trackers.md: `kestrel scene --frames 100 --objects 2 --occluders 4
/// --min-hidden 12 --max-hidden 22 --min-speed 0.8 --max-speed 1.6 --seed 5 --no-pan --no-zoom`: four
/// pillars, turn-back pairs behind the first and third, lane-swapping pairs behind the second and fourth,
/// one pair of random objects crossing in the open. Hidden 12-22 frames, so that every tracker's lost-track
/// buffer (30 frames) outlasts the gap and a switch is an association choice, not a timeout.
pub fn scene_config() -> SceneConfig {
    SceneConfig {
        name: "occluded".into(),
        frames: 100,
        objects: 2,
        seed: 5,
        camera_pan: false,
        camera_zoom: false,
        speed: (0.8, 1.6),
        occluders: 4,
        hidden_frames: (12, 22),
        hidden_motion: HiddenMotion::Mixed,
        ..SceneConfig::default()
    }
}

/// What the table reports for one run.
#[derive(Debug, Clone, Copy)]
struct Figures {
    idsw: i64,
    idf1: f64,
    hota: f64,
}

/// One tracker run on the scene's detections, evaluated against its ground truth.
fn run(scene: &Scene, dets: &FrameDets, kind: TrackerKind, set: &[&str]) -> Figures {
    let mut setup = TrackerSetup::new(kind);
    setup.set = set.iter().map(|s| s.to_string()).collect();
    let info = scene.seqinfo();
    let cfg = setup.config(Some(info.frame_rate)).unwrap();
    let seq = Sequence::new("occluded", dets.clone(), Some(&info));
    let out = run_sequence(&cfg, &seq, None, &OutputFilter::default(), &mut || {});
    let gt = scene.gt_rows();
    let m = evaluate_mot_sequence(
        &SequenceInput {
            gt: &gt,
            tracker: &out.rows,
            seq_length: info.seq_length,
        },
        Benchmark::Mot17,
    )
    .unwrap();
    Figures {
        idsw: m.clear.as_ref().unwrap().idsw as i64,
        idf1: m.idf1(),
        hota: m.hota(),
    }
}

#[test]
fn appearance_trackers_keep_identities_behind_occluders() {
    let Some(model) = common::data("models/osnet_x0_25_msmt17.onnx") else {
        return;
    };
    let scene = Scene::new(&scene_config()).unwrap();
    let rows = scene.detection_rows(0.4, 0.02).unwrap();
    // onnxruntime where it is found (CI), tract otherwise: they agree within the embedder's tolerance.
    let mut embedder = OnnxEmbedder::new(
        &model,
        &EmbedderOptions {
            backend: Backend::Auto,
            ..EmbedderOptions::default()
        },
    )
    .unwrap();
    let mut dets = Vec::with_capacity(rows.len());
    for k in 0..scene.len() {
        let frame: Vec<_> = rows.iter().filter(|r| r.frame == k + 1).collect();
        let boxes: Vec<_> = frame.iter().map(|r| r.bbox).collect();
        let emb = embedder.embed(&scene.frame(k), &boxes).unwrap();
        for (r, e) in frame.iter().zip(emb) {
            let mut d = Detection::new(r.bbox, r.conf);
            d.embedding = Some(e);
            dets.push((r.frame, d));
        }
    }
    assert_eq!(dets.len(), rows.len());
    let with_features = FrameDets::from_detections(dets.clone()).unwrap();
    // Appearance taken away without touching the tracker: every detection gets the same feature, so
    // every cosine distance is 0 and only the motion terms decide.
    let same: Vec<(u32, Detection)> = dets
        .iter()
        .map(|(f, d)| {
            let mut d = d.clone();
            let dim = d.embedding.as_ref().unwrap().len();
            d.embedding = Some(vec![1.0 / (dim as f32).sqrt(); dim]);
            (*f, d)
        })
        .collect();
    let without_features = FrameDets::from_detections(same).unwrap();

    use TrackerKind::*;
    let runs: Vec<(&str, Figures)> = vec![
        ("bytetrack", run(&scene, &with_features, ByteTrack, &[])),
        ("ocsort", run(&scene, &with_features, OcSort, &[])),
        ("deepsort", run(&scene, &with_features, DeepSort, &[])),
        ("strongsort", run(&scene, &with_features, StrongSort, &[])),
        ("botsort", run(&scene, &with_features, BotSort, &[])),
        (
            "deepsort, Mahalanobis only",
            run(
                &scene,
                &with_features,
                DeepSort,
                &["lambda=1", "max_cosine_distance=2"],
            ),
        ),
        (
            "deepsort, equal features",
            run(&scene, &without_features, DeepSort, &[]),
        ),
        (
            "strongsort, equal features",
            run(&scene, &without_features, StrongSort, &[]),
        ),
        (
            "botsort, with_reid=false",
            run(&scene, &with_features, BotSort, &["with_reid=false"]),
        ),
    ];
    println!(
        "{:<28} {:>4} {:>6} {:>6}",
        "tracker", "IDSW", "IDF1", "HOTA"
    );
    for (name, f) in &runs {
        println!("{name:<28} {:>4} {:>6.3} {:>6.3}", f.idsw, f.idf1, f.hota);
    }
    let get = |name: &str| runs.iter().find(|(n, _)| *n == name).unwrap().1;
    // The measured figures (release build, onnxruntime 1.32 through ORT_DYLIB_PATH; the table in
    // docs/trackers.md), with room for near-ties that onnxruntime and tract may break differently: one
    // switch, 0.03 of IDF1 and HOTA.
    let expected: [(&str, i64, f64, f64); 9] = [
        ("bytetrack", 8, 0.592, 0.625),
        ("ocsort", 8, 0.581, 0.609),
        ("deepsort", 1, 0.873, 0.818),
        ("strongsort", 0, 0.929, 0.851),
        ("botsort", 8, 0.593, 0.632),
        ("deepsort, Mahalanobis only", 4, 0.773, 0.753),
        ("deepsort, equal features", 2, 0.856, 0.806),
        ("strongsort, equal features", 8, 0.588, 0.621),
        ("botsort, with_reid=false", 8, 0.593, 0.632),
    ];
    for (name, idsw, idf1, hota) in expected {
        let f = get(name);
        assert!(
            (f.idsw - idsw).abs() <= 1
                && (f.idf1 - idf1).abs() <= 0.03
                && (f.hota - hota).abs() <= 0.03,
            "{name}: measured {f:?}, expected IDSW {idsw}, IDF1 {idf1}, HOTA {hota}"
        );
    }
    // The ordering of issue 16: DeepSORT and StrongSORT switch less than ByteTrack and OC-SORT on the
    // same detections...
    let motion_best = get("bytetrack").idsw.min(get("ocsort").idsw);
    for name in ["deepsort", "strongsort"] {
        assert!(
            get(name).idsw + 4 <= motion_best,
            "{name} {:?} does not switch clearly less than bytetrack / ocsort ({motion_best})",
            get(name)
        );
    }
    // ... because of appearance: without it the same trackers switch more.
    assert!(get("deepsort, Mahalanobis only").idsw >= get("deepsort").idsw + 2);
    assert!(get("strongsort, equal features").idsw >= get("strongsort").idsw + 4);
    // The control: the same scene with pairs that pass straight behind the pillars (the same draws: places,
    // sizes, speeds, hidden frames). There the motion trackers keep every identity (no embeddings needed),
    // so their switches above come from the turns behind the pillars, not from the occlusions' length.
    let straight = Scene::new(&SceneConfig {
        hidden_motion: HiddenMotion::Straight,
        ..scene_config()
    })
    .unwrap();
    let plain: Vec<(u32, Detection)> = straight
        .detection_rows(0.4, 0.02)
        .unwrap()
        .iter()
        .map(|r| (r.frame, Detection::new(r.bbox, r.conf)))
        .collect();
    let plain = FrameDets::from_detections(plain).unwrap();
    for kind in [ByteTrack, OcSort] {
        let f = run(&straight, &plain, kind, &[]);
        println!(
            "{:<28} {:>4} {:>6.3} {:>6.3}",
            format!("{kind:?}, straight"),
            f.idsw,
            f.idf1,
            f.hota
        );
        assert!(
            f.idsw == 0 && f.idf1 > 0.9,
            "{kind:?} on the straight control: {f:?}"
        );
    }
    // BoT-SORT cannot do it here, by its design (as the original): its cost is min(IoU distance,
    // appearance distance / 2), the appearance counted only where the IoU with the prediction is at least
    // 0.5 (`proximity_thresh`), so a person coming out away from its prediction is never compared and the
    // other one, standing on the prediction, has an IoU distance near 0 that no appearance undercuts; with
    // and without re-identification it makes the same switches.
    assert_eq!(get("botsort").idsw, get("botsort, with_reid=false").idsw);
}
