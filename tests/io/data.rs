//! Every real MOTChallenge file under the shared data parses, with the row counts of
//! `shared/data/MANIFEST.md` / `reference/README.md` (per-file counts not listed there were counted
//! with `grep -c .`).

use crate::common;

use kestrel::io::layout::{read_seqmap, read_split};
use kestrel::io::mot::{DetOptions, read_detections, read_rows};
use kestrel::io::seqinfo::SeqInfo;
use std::path::Path;

fn rows_in_dir(dir: &Path) -> (usize, usize) {
    let mut files = 0;
    let mut rows = 0;
    let mut paths: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            p.extension().is_some_and(|e| e == "txt") && !p.ends_with("pedestrian_summary.txt")
        })
        .collect();
    paths.sort();
    for p in paths {
        let r = read_rows(&p).unwrap_or_else(|e| panic!("{e}"));
        assert!(
            r.iter().all(|r| r.frame >= 1 && r.id >= 0),
            "{}",
            p.display()
        );
        rows += r.len();
        files += 1;
    }
    (files, rows)
}

#[test]
fn reference_tracker_outputs_row_counts() {
    let Some(root) = common::data("reference/trackers") else {
        return;
    };
    for (dir, files, rows) in [
        ("MOT17-train/Lif_T", 21, 231_757),
        ("MOT17-train/linker", 7, 107_639),
        ("MOT15-train/motmetrics_test", 2, 971),
        ("MOT15-train/sort_original", 11, 28_203),
        ("MOT17-val_half/bytetrack_original", 7, 45_830),
        ("MOT17-val_half/ocsort_original", 7, 43_547),
    ] {
        assert_eq!(rows_in_dir(&root.join(dir)), (files, rows), "{dir}");
    }
}

#[test]
fn ground_truth_row_counts() {
    let Some(data) = common::data_dir() else {
        return;
    };
    let mot17 = [
        ("02", 30003),
        ("04", 108005),
        ("05", 8013),
        ("09", 10411),
        ("10", 17450),
        ("11", 10617),
        ("13", 20202),
    ];
    let mut pedestrians = 0;
    for (seq, n) in mot17 {
        let rows =
            read_rows(&data.join(format!("MOT17/train/MOT17-{seq}-FRCNN/gt/gt.txt"))).unwrap();
        assert_eq!(rows.len(), n, "MOT17-{seq}");
        assert!(rows.iter().all(|r| (0.0..=1.0).contains(&r.visibility)));
        pedestrians += rows
            .iter()
            .filter(|r| r.class == 1 && r.conf == 1.0)
            .count();
    }
    // MANIFEST: "MOT17 totals (one copy of each seq): 112,297 rows with class 1 & conf 1".
    assert_eq!(pedestrians, 112_297);
    let mot16 = [29193, 108005, 7671, 8830, 16929, 10076, 19263];
    for (seq, n) in ["02", "04", "05", "09", "10", "11", "13"].iter().zip(mot16) {
        let rows = read_rows(&data.join(format!("MOT16/train/MOT16-{seq}/gt/gt.txt"))).unwrap();
        assert_eq!(rows.len(), n, "MOT16-{seq}");
    }
    assert_eq!(
        read_rows(&data.join("MOT20/train/MOT20-01/gt/gt.txt"))
            .unwrap()
            .len(),
        26647
    );
    let val_half = [15430, 54149, 3387, 5761, 8153, 4706, 5907];
    for (seq, n) in ["02", "04", "05", "09", "10", "11", "13"]
        .iter()
        .zip(val_half)
    {
        let p = data.join(format!("MOT17/val_half/MOT17-{seq}-FRCNN/gt/gt.txt"));
        assert_eq!(read_rows(&p).unwrap().len(), n, "val_half {seq}");
    }
    // MOT15 gt: 10 columns with world coordinates.
    let pets = read_rows(&data.join("MOT15/train/PETS09-S2L1/gt/gt.txt")).unwrap();
    assert_eq!(pets.len(), 4650);
    assert_eq!(pets[0].world, [-4.1554, -7.3591, 0.0]);
    // Stored as corners: x2 = left + width in f64, exactly as TrackEval computes it.
    assert_eq!(
        pets[0].bbox.xyxy(),
        [499.0, 158.0, 499.0 + 31.03, 158.0 + 75.17]
    );
}

#[test]
fn mot15_split_and_detections() {
    let Some(root) = common::data("MOT15/train") else {
        return;
    };
    let seqs = read_split(&root).unwrap();
    let names: Vec<_> = seqs.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "ADL-Rundle-6",
            "ADL-Rundle-8",
            "ETH-Bahnhof",
            "ETH-Pedcross2",
            "ETH-Sunnyday",
            "KITTI-13",
            "KITTI-17",
            "PETS09-S2L1",
            "TUD-Campus",
            "TUD-Stadtmitte",
            "Venice-2"
        ]
    );
    let gt = [
        5009, 6783, 7670, 6758, 1901, 929, 782, 4650, 359, 1156, 7141,
    ];
    let sort_det = [4325, 5203, 6209, 4600, 2176, 945, 592, 4359, 321, 951, 5466];
    let mut total = 0;
    for ((seq, g), d) in seqs.iter().zip(gt).zip(sort_det) {
        assert_eq!(read_rows(&seq.gt_path()).unwrap().len(), g, "{}", seq.name);
        let dets =
            read_detections(&seq.det_path("sort_frcnn_det.txt"), &DetOptions::default()).unwrap();
        assert_eq!(dets.len(), d, "{}", seq.name);
        assert!(*dets.frames().end() <= seq.info.seq_length);
        total += dets.len();
    }
    assert_eq!(total, 35_147);
    let official: usize = seqs
        .iter()
        .filter(|s| s.det_path("det.txt").is_file())
        .map(|s| {
            read_detections(&s.det_path("det.txt"), &DetOptions::default())
                .unwrap()
                .len()
        })
        .sum();
    assert_eq!(official, 1123 + 1040 + 552 + 5578 + 322 + 1129 + 7313);
}

#[test]
fn mot17_val_half_and_mini() {
    let Some(data) = common::data_dir() else {
        return;
    };
    let seqs = read_split(&data.join("MOT17/val_half")).unwrap();
    assert_eq!(seqs.len(), 7);
    let counts = [6902, 23507, 2835, 2345, 4596, 4104, 2661];
    for (s, n) in seqs.iter().zip(counts) {
        let d = read_detections(&s.det_path("det.txt"), &DetOptions::default()).unwrap();
        assert_eq!(d.len(), n, "{}", s.name);
        assert_eq!(*d.frames().end(), s.info.seq_length, "{}", s.name);
    }
    // MOT17-02 val half starts at frame 302 (MOT17/val_half/README.md).
    let d02 = read_detections(&seqs[0].det_path("det.txt"), &DetOptions::default()).unwrap();
    assert_eq!(d02.frames(), 302..=600);
    assert_eq!(d02.get(302)[0].bbox.tlwh()[..2], [889.65, 422.55]);
    assert_eq!(d02.get(302)[0].score, 0.93756);
    let mini = read_split(&data.join("MOT17/mini")).unwrap();
    let counts = [8186, 28406, 3848, 3049, 9701, 6007, 8442];
    for (s, n) in mini.iter().zip(counts) {
        let d = read_detections(&s.det_path("det.txt"), &DetOptions::default()).unwrap();
        assert_eq!(d.len(), n, "{}", s.name);
    }
    let info = SeqInfo::read(&data.join("MOT17/train/MOT17-05-FRCNN/seqinfo.ini")).unwrap();
    assert_eq!(
        (
            info.name.as_str(),
            info.frame_rate,
            info.seq_length,
            info.im_width,
            info.im_height
        ),
        ("MOT17-05-FRCNN", 14.0, 837, 640, 480)
    );
    let mot20 = SeqInfo::read(&data.join("MOT20/train/MOT20-01/seqinfo.ini")).unwrap();
    assert_eq!(mot20.frame_rate, 25.0);
}

#[test]
fn yolox_vtest_detections() {
    let Some(p) = common::data("reference/yolox_vtest/vtest_dets.txt") else {
        return;
    };
    let d = read_detections(&p, &DetOptions::default()).unwrap();
    assert_eq!(d.len(), read_rows(&p).unwrap().len());
    assert!(!d.is_empty());
}

#[test]
fn seqmap_header_required() {
    let dir = common::temp_dir("io_data_seqmap");
    let p = dir.join("seqmap.txt");
    std::fs::write(&p, "name\nMOT17-02-FRCNN\n\nMOT17-04-FRCNN\n").unwrap();
    assert_eq!(
        read_seqmap(&p).unwrap(),
        ["MOT17-02-FRCNN", "MOT17-04-FRCNN"]
    );
    std::fs::write(&p, "MOT17-02-FRCNN\nMOT17-04-FRCNN\n").unwrap();
    let e = read_seqmap(&p).unwrap_err().to_string();
    assert!(e.ends_with(":1: field `header`: expected the header line `name` (TrackEval skips the first line), found \"MOT17-02-FRCNN\""), "{e}");
}
