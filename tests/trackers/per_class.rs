//! `--per-class`: [`PerClass`] over any tracker gives each class exactly the tracks an independent run of
//! that class alone gives (the KITTI driver's per-class runs, `kitti::track_sequence`), with one identity
//! space over all classes; and `kestrel track --per-class` writes the class into column 8.

use crate::common;

use kestrel::io::kitti::read_kitti_seqmap;
use kestrel::io::kitti_dets::{read_seqmap_detections, type_name};
use kestrel::io::mot::read_rows;
use kestrel::trackers::kitti::{kitti_defaults, track_sequence};
use kestrel::trackers::{PerClass, Tracker, TrackerKind};
use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::PathBuf;
use std::process::Command;

/// A box as exact bits, so equal means equal.
type Key = (String, u32, [u64; 4]);

/// On the KITTI val detections of all three classes (PointRCNN Car, Pedestrian, Cyclist: several classes
/// in most frames), every tracker run per class reproduces the independent per-class runs row for row, its
/// ids a one-to-one relabelling of theirs, unique over the classes and numbered from 1 without gaps.
#[test]
fn per_class_equals_independent_class_runs_on_kitti() {
    let Some(data) = common::data_dir() else {
        return;
    };
    let kitti = data.join("KITTI/tracking");
    let seqmap = kitti.join("evaluate_tracking.seqmap.val");
    let dirs: Vec<PathBuf> = ["Car", "Pedestrian", "Cyclist"]
        .iter()
        .map(|c| kitti.join(format!("detections/pointrcnn_{c}_val")))
        .collect();
    let entries = read_kitti_seqmap(&seqmap).unwrap();
    // The first sequences are enough to cross classes often (every class appears in them).
    let seqs = read_seqmap_detections(&dirs, &entries[..4], &seqmap).unwrap();
    for kind in [
        TrackerKind::Sort,
        TrackerKind::ByteTrack,
        TrackerKind::OcSort,
        TrackerKind::CenterTrack,
        TrackerKind::BotSort,
    ] {
        let cfg = kitti_defaults(kind);
        let mut multi_class_frames = 0;
        let mut total = 0;
        for seq in &seqs {
            let (want, _) = track_sequence(&cfg, seq);
            let want: HashMap<Key, i64> = want
                .iter()
                .map(|r| ((r.class.clone(), r.frame, bits(r.bbox)), r.id))
                .collect();
            let mut tracker = PerClass::new(cfg.clone());
            let mut got: HashMap<Key, i64> = HashMap::new();
            for frame in 0..seq.n_frames {
                let dets = seq.get(frame);
                let classes: HashSet<i32> = dets.iter().map(|d| d.class).collect();
                multi_class_frames += usize::from(classes.len() > 1);
                for t in tracker.update(dets) {
                    let key = (type_name(t.class).unwrap().to_string(), frame, bits(t.bbox));
                    assert!(
                        got.insert(key, t.id as i64).is_none(),
                        "{kind:?} {}",
                        seq.name
                    );
                }
            }
            assert_eq!(got.len(), want.len(), "{kind:?} {}: rows", seq.name);
            // One-to-one relabelling, and ids never shared by two classes.
            let mut map: BTreeMap<i64, (i64, String)> = BTreeMap::new();
            for (key, id) in &got {
                let w = *want.get(key).unwrap_or_else(|| {
                    panic!("{kind:?} {}: {key:?} not in the class run", seq.name)
                });
                let prev = map.insert(*id, (w, key.0.clone()));
                assert!(
                    prev.is_none_or(|p| p == (w, key.0.clone())),
                    "{kind:?} {}: id {id}",
                    seq.name
                );
            }
            let targets: HashSet<&(i64, String)> = map.values().collect();
            assert_eq!(
                targets.len(),
                map.len(),
                "{kind:?} {}: two ids for one track",
                seq.name
            );
            assert_eq!(
                map.keys().copied().collect::<Vec<_>>(),
                (1..=map.len() as i64).collect::<Vec<_>>(),
                "{kind:?} {}: ids 1..=N",
                seq.name
            );
            total += got.len();
        }
        eprintln!(
            "{kind:?}: {total} rows equal to the class runs, {multi_class_frames} frames with several classes"
        );
        assert!(multi_class_frames > 100, "the input mixes classes");
        assert!(total > 1000, "{kind:?}: {total} rows");
    }
}

fn bits(b: kestrel::BBox) -> [u64; 4] {
    [b.x1, b.y1, b.x2, b.y2].map(f64::to_bits)
}

/// `kestrel track --per-class`: a car (class 3, listed first) and a person (class 1) on the same spot for
/// 4 frames. Without the flag column 8 is -1; with it each class keeps its own track, ids handed out in
/// class order (the person 1, the car 2), and column 8 holds the class.
#[test]
fn cli_per_class_writes_the_class() {
    let tmp = common::temp_dir("trackers_per_class_cli");
    let dets = tmp.join("det.txt");
    let mut text = String::new();
    for f in 1..=4 {
        let x = 100 + f;
        text += &format!("{f},-1,{x},50,40,100,0.9,3,-1,-1\n{f},-1,{x},50,40,100,0.95,1,-1,-1\n");
    }
    std::fs::write(&dets, text).unwrap();
    let run = |per_class: bool| {
        let out = tmp.join(format!("out_{per_class}.txt"));
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_kestrel"));
        cmd.args(["track", "--tracker", "bytetrack", "--dets"])
            .arg(&dets)
            .arg("--out")
            .arg(&out);
        if per_class {
            cmd.arg("--per-class");
        }
        let o = cmd.output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        read_rows(&out)
            .unwrap()
            .iter()
            .map(|r| (r.frame, r.id, r.class))
            .collect::<Vec<_>>()
    };
    let joint = run(false);
    assert_eq!(joint.len(), 8);
    assert!(joint.iter().all(|r| r.2 == -1), "{joint:?}");
    let apart = run(true);
    let want: Vec<(u32, i64, i32)> = (1..=4).flat_map(|f| [(f, 1, 1), (f, 2, 3)]).collect();
    assert_eq!(apart, want);
}
