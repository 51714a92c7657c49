//! Round trips for every format: write, read back, compare; and real reference files re-written
//! byte for byte with the reference trackers' `%.2f` convention.

use crate::common;

use kestrel::geometry::BBox;
use kestrel::io::jsonl::{FrameRecord, JsonlWriter, read_jsonl};
use kestrel::io::kitti::{KittiRow, read_kitti, write_kitti};
use kestrel::io::mot::{
    DetOptions, MotRow, WriteOptions, read_detections, read_results, read_rows, write_detections,
    write_gt, write_results, write_results_with,
};
use kestrel::io::otb::{read_otb, write_otb};
use kestrel::io::seqinfo::SeqInfo;
use kestrel::{Track, TrackState};
use std::path::Path;

/// A small deterministic generator (no dependency needed for test data).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn close(a: [f64; 4], b: [f64; 4]) -> bool {
    a.iter()
        .zip(&b)
        .all(|(x, y)| (x - y).abs() <= 1e-9 * x.abs().max(1.0))
}

#[test]
fn mot_results_full_precision() {
    let dir = common::temp_dir("io_rt_results");
    let mut g = Lcg(7);
    let mut rows = Vec::new();
    for frame in (1..=50).rev() {
        for id in [5, 1, 3] {
            let b = BBox::from_tlwh(
                g.next() * 1920.0 - 100.0,
                g.next() * 1080.0,
                1.0 + g.next() * 300.0,
                1.0 + g.next() * 500.0,
            );
            rows.push(MotRow::result(frame, id, b, g.next()));
        }
    }
    let p = dir.join("r.txt");
    write_results(&p, &rows).unwrap();
    let back = read_results(&p).unwrap();
    assert_eq!(back.len(), rows.len());
    // Written sorted by frame then id.
    assert!(
        back.windows(2)
            .all(|w| (w[0].frame, w[0].id) < (w[1].frame, w[1].id))
    );
    let mut sorted = rows.clone();
    sorted.sort_by_key(|r| (r.frame, r.id));
    for (a, b) in sorted.iter().zip(&back) {
        assert_eq!(
            (a.frame, a.id, a.conf, a.class),
            (b.frame, b.id, b.conf, b.class)
        );
        // Left/top are exact; width/height are re-derived from the corners (ulp-level).
        assert_eq!((a.bbox.x1, a.bbox.y1), (b.bbox.x1, b.bbox.y1));
        assert!(close(a.bbox.tlwh(), b.bbox.tlwh()));
    }
    // A second round trip is byte-identical.
    let p2 = dir.join("r2.txt");
    write_results(&p2, &back).unwrap();
    assert_eq!(std::fs::read(&p).unwrap(), std::fs::read(&p2).unwrap());
}

#[test]
fn mot_gt_and_detections() {
    let dir = common::temp_dir("io_rt_gt");
    let gt = vec![
        MotRow {
            frame: 2,
            id: 1,
            bbox: BBox::from_tlwh(912.0, 484.0, 97.0, 109.0),
            conf: 0.0,
            class: 7,
            visibility: 1.0,
            world: [-1.0; 3],
        },
        MotRow {
            frame: 1,
            id: 2,
            bbox: BBox::from_tlwh(1.5, 2.25, 3.0, 4.0),
            conf: 1.0,
            class: 1,
            visibility: 0.25,
            world: [-1.0; 3],
        },
    ];
    let p = dir.join("gt.txt");
    write_gt(&p, &gt, &WriteOptions::default()).unwrap();
    assert_eq!(
        std::fs::read_to_string(&p).unwrap(),
        "1,2,1.5,2.25,3,4,1,1,0.25\n2,1,912,484,97,109,0,7,1\n"
    );
    assert_eq!(read_rows(&p).unwrap(), vec![gt[1], gt[0]]);

    let dets = vec![
        MotRow::result(3, -1, BBox::from_tlwh(10.0, 20.0, 30.0, 40.0), 0.5),
        MotRow::result(1, -1, BBox::from_tlwh(1.0, 2.0, 3.0, 4.0), 0.75),
        MotRow::result(3, -1, BBox::from_tlwh(0.0, 0.0, 1.0, 1.0), 0.25),
    ];
    let p = dir.join("det.txt");
    write_detections(&p, &dets, &WriteOptions::default()).unwrap();
    let fd = read_detections(&p, &DetOptions::default()).unwrap();
    assert_eq!(fd.frames(), 1..=3);
    let scores: Vec<f64> = fd.get(3).iter().map(|d| d.score).collect();
    assert_eq!(scores, [0.5, 0.25], "file order kept within a frame");
}

/// Sorted lines of a result file by (frame, id) — the reference trackers write a frame's tracks in
/// their internal order, kestrel sorts by id.
fn sorted_lines(text: &str) -> Vec<String> {
    let mut v: Vec<(u64, u64, String)> = text
        .lines()
        .map(|l| {
            let mut it = l.split(',');
            let f = it.next().unwrap().parse().unwrap();
            let i = it.next().unwrap().parse().unwrap();
            (f, i, l.to_string())
        })
        .collect();
    v.sort();
    v.into_iter().map(|x| x.2).collect()
}

fn rewrite_dir_byte_identical(dir: &Path, opts: &WriteOptions, tmp: &Path) -> usize {
    let mut n = 0;
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    for f in files {
        let rows = read_results(&f).unwrap();
        let out = tmp.join(f.file_name().unwrap());
        write_results_with(&out, &rows, opts).unwrap();
        let a = sorted_lines(&std::fs::read_to_string(&f).unwrap());
        let b: Vec<String> = std::fs::read_to_string(&out)
            .unwrap()
            .lines()
            .map(String::from)
            .collect();
        assert_eq!(a, b, "{}", f.display());
        n += rows.len();
    }
    n
}

#[test]
fn reference_outputs_rewritten_byte_for_byte() {
    let Some(root) = common::data("reference/trackers") else {
        return;
    };
    let tmp = common::temp_dir("io_rt_reference");
    // ByteTrack's driver writes boxes and scores %.2f; SORT's and OC-SORT's write conf as 1.
    let bytetrack = WriteOptions {
        decimals: Some(2),
        conf_decimals: Some(2),
    };
    let sort = WriteOptions {
        decimals: Some(2),
        conf_decimals: None,
    };
    assert_eq!(
        rewrite_dir_byte_identical(
            &root.join("MOT17-val_half/bytetrack_original"),
            &bytetrack,
            &tmp
        ),
        45_830
    );
    assert_eq!(
        rewrite_dir_byte_identical(&root.join("MOT15-train/sort_original"), &sort, &tmp),
        28_203
    );
    assert_eq!(
        rewrite_dir_byte_identical(&root.join("MOT17-val_half/ocsort_original"), &sort, &tmp),
        43_547
    );
}

#[test]
fn lif_t_full_precision_values() {
    let Some(p) = common::data("reference/trackers/MOT17-train/Lif_T/MOT17-04-SDP.txt") else {
        return;
    };
    let tmp = common::temp_dir("io_rt_lift");
    let rows = read_results(&p).unwrap();
    let out = tmp.join("MOT17-04-SDP.txt");
    write_results(&out, &rows).unwrap();
    let mut a = rows.clone();
    a.sort_by_key(|r| (r.frame, r.id));
    let b = read_results(&out).unwrap();
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(
            (x.frame, x.id, x.conf, x.bbox.x1, x.bbox.y1),
            (y.frame, y.id, y.conf, y.bbox.x1, y.bbox.y1)
        );
        assert!(close(x.bbox.tlwh(), y.bbox.tlwh()));
    }
}

#[test]
fn seqinfo_round_trip_real_files() {
    let Some(data) = common::data_dir() else {
        return;
    };
    let tmp = common::temp_dir("io_rt_seqinfo");
    for p in [
        "MOT17/train/MOT17-02-FRCNN/seqinfo.ini",
        "MOT15/train/PETS09-S2L1/seqinfo.ini",
        "MOT20/train/MOT20-01/seqinfo.ini",
    ] {
        let src = data.join(p);
        let info = SeqInfo::read(&src).unwrap();
        let out = tmp.join("seqinfo.ini");
        info.write(&out).unwrap();
        assert_eq!(SeqInfo::read(&out).unwrap(), info);
        // Same keys and values as the official file (which may end with a blank line).
        assert_eq!(
            std::fs::read_to_string(&src).unwrap().trim_end(),
            std::fs::read_to_string(&out).unwrap().trim_end(),
            "{p}"
        );
    }
}

#[test]
fn kitti_round_trip_and_real_labels() {
    let tmp = common::temp_dir("io_rt_kitti");
    let rows = vec![
        KittiRow {
            frame: 1,
            id: 0,
            class: "Car".into(),
            truncated: 0.0,
            occluded: 1,
            alpha: -1.5,
            bbox: BBox::new(10.5, 20.0, 110.25, 80.0),
            dims: [1.5, 1.6, 3.9],
            location: [1.0, 1.7, 20.125],
            rotation_y: 0.3,
            score: Some(0.875),
        },
        KittiRow {
            frame: 0,
            id: -1,
            class: "DontCare".into(),
            truncated: -1.0,
            occluded: -1,
            alpha: -10.0,
            bbox: BBox::new(1.0, 2.0, 3.0, 4.0),
            dims: [-1000.0; 3],
            location: [-10.0, -1.0, -1.0],
            rotation_y: -1.0,
            score: None,
        },
    ];
    let p = tmp.join("0000.txt");
    write_kitti(&p, &rows).unwrap();
    assert_eq!(
        std::fs::read_to_string(&p).unwrap(),
        "0 -1 DontCare -1 -1 -10 1 2 3 4 -1000 -1000 -1000 -10 -1 -1 -1\n\
         1 0 Car 0 1 -1.5 10.5 20 110.25 80 1.5 1.6 3.9 1 1.7 20.125 0.3 0.875\n"
    );
    assert_eq!(
        read_kitti(&p).unwrap(),
        vec![rows[1].clone(), rows[0].clone()]
    );

    let Some(label_dir) = common::data("KITTI/tracking/training/label_02") else {
        return;
    };
    let counts = [
        1089, 4271, 2098, 861, 2012, 2148, 1446, 3722, 2088, 5301, 1323, 4359, 354, 2410, 798,
        3495, 4145, 1499, 1794, 11192, 8896,
    ];
    let mut total = 0;
    for (seq, n) in counts.iter().enumerate() {
        let src = label_dir.join(format!("{seq:04}.txt"));
        let labels = read_kitti(&src).unwrap();
        assert_eq!(labels.len(), *n, "{seq:04}");
        assert!(
            labels
                .iter()
                .all(|r| r.score.is_none() && (r.id == -1) == r.is_dont_care())
        );
        // Re-written with 6 decimals (the labels' `%f`), the file reads back to the same rows.
        let out = tmp.join("l.txt");
        kestrel::io::kitti::write_kitti_with(
            &out,
            &labels,
            &WriteOptions {
                decimals: Some(6),
                conf_decimals: None,
            },
        )
        .unwrap();
        let orig = std::fs::read_to_string(&src).unwrap();
        let ours = std::fs::read_to_string(&out).unwrap();
        if seq == 0 {
            assert_eq!(
                orig.lines().next().unwrap(),
                "0 -1 DontCare -1 -1 -10.000000 219.310000 188.490000 245.500000 218.560000 -1000.000000 -1000.000000 -1000.000000 -10.000000 -1.000000 -1.000000 -1.000000"
            );
        }
        assert_eq!(read_kitti(&out).unwrap(), labels, "{seq:04}");
        assert_eq!(orig.lines().count(), ours.lines().count());
        total += labels.len();
    }
    assert_eq!(total, 65_301);
}

#[test]
fn kitti_pointrcnn_detections_and_seqmap() {
    let Some(det_root) = common::data("KITTI/tracking/detections") else {
        return;
    };
    for (class, code, n) in [
        ("Car", 2, 48_553),
        ("Pedestrian", 1, 23_462),
        ("Cyclist", 3, 8_456),
    ] {
        let mut total = 0;
        for seq in 0..21 {
            let p = det_root.join(format!("pointrcnn_{class}_val/{seq:04}.txt"));
            let d = kestrel::io::kitti::read_kitti_detections(&p).unwrap();
            assert!(
                d.iter()
                    .all(|x| x.class == code && x.class_name() == Some(class))
            );
            total += d.len();
        }
        assert_eq!(total, n, "{class}");
    }
    let map =
        kestrel::io::kitti::read_kitti_seqmap(&det_root.join("../evaluate_tracking.seqmap.val"))
            .unwrap();
    let names: Vec<_> = map.iter().map(|e| e.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "0001", "0006", "0008", "0010", "0012", "0013", "0014", "0015", "0016", "0018", "0019"
        ]
    );
    assert_eq!((map[0].first_frame, map[0].last_frame), (0, 447));
}

#[test]
fn otb_round_trip_and_blurcar2() {
    let tmp = common::temp_dir("io_rt_otb");
    let boxes = vec![
        BBox::from_tlwh(227.0, 207.0, 122.0, 99.0),
        BBox::from_tlwh(0.5, 1.25, 10.0, 0.0),
    ];
    let p = tmp.join("groundtruth_rect.txt");
    write_otb(&p, &boxes).unwrap();
    assert_eq!(
        std::fs::read_to_string(&p).unwrap(),
        "227,207,122,99\n0.5,1.25,10,0\n"
    );
    assert_eq!(read_otb(&p).unwrap(), boxes);
    let Some(gt) = common::data("OTB/BlurCar2/groundtruth_rect.txt") else {
        return;
    };
    let b = read_otb(&gt).unwrap();
    assert_eq!(b.len(), 585);
    assert_eq!(b[0].tlwh(), [227.0, 207.0, 122.0, 99.0]);
}

#[test]
fn jsonl_file_round_trip() {
    let tmp = common::temp_dir("io_rt_jsonl");
    let p = tmp.join("tracks.jsonl");
    let track = |id, x: f64| Track {
        id,
        bbox: BBox::from_tlwh(x, 2.0, 3.0, 4.0),
        score: 0.5,
        class: -1,
        state: TrackState::Tracked,
        age: 1,
        hits: 1,
        time_since_update: 0,
        det_index: None,
    };
    let recs: Vec<FrameRecord> = (1..=20)
        .map(|f| FrameRecord {
            frame: f,
            tracks: vec![track(1, f as f64 * 0.1), track(2, 7.0)],
            capture_ms: Some(f as f64 * 33.3),
            emit_ms: Some(f as f64 * 33.3 + 1.5),
            latency_ms: Some(1.5),
            ttc: None,
        })
        .collect();
    let mut w = JsonlWriter::create(&p).unwrap();
    for r in &recs {
        w.write(r).unwrap();
    }
    assert!(!p.exists(), "the file appears only when finished");
    w.finish().unwrap();
    // serde_json's default float parser (the `float_roundtrip` feature is off: turning it on would
    // rebuild tract) may be 1 ulp off, so compare numbers with a relative tolerance.
    let back = read_jsonl(&p).unwrap();
    assert_eq!(back.len(), recs.len());
    let ulp = |a: f64, b: f64| (a - b).abs() <= 4.0 * f64::EPSILON * a.abs().max(1.0);
    for (a, b) in recs.iter().zip(&back) {
        assert_eq!((a.frame, a.tracks.len()), (b.frame, b.tracks.len()));
        for (x, y) in [
            (a.capture_ms, b.capture_ms),
            (a.emit_ms, b.emit_ms),
            (a.latency_ms, b.latency_ms),
        ] {
            assert!(ulp(x.unwrap(), y.unwrap()));
        }
        for (s, t) in a.tracks.iter().zip(&b.tracks) {
            assert_eq!(
                (s.id, s.class, s.state, s.age, s.hits, s.time_since_update),
                (t.id, t.class, t.state, t.age, t.hits, t.time_since_update)
            );
            assert!(
                s.bbox
                    .xyxy()
                    .iter()
                    .zip(t.bbox.xyxy())
                    .all(|(u, v)| ulp(*u, v))
                    && ulp(s.score, t.score)
            );
        }
    }
    // A writer dropped without finish leaves nothing.
    let q = tmp.join("dropped.jsonl");
    let mut w = JsonlWriter::create(&q).unwrap();
    w.write(&recs[0]).unwrap();
    drop(w);
    assert_eq!(std::fs::read_dir(&tmp).unwrap().count(), 1);
}
