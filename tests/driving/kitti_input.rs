//! KITTI detection folders as tracker input: the malformed fixtures (`tests/fixtures/malformed/kitti_dets_*`)
//! give their exact `file:line` errors from the library and from `kestrel track --kitti-dets`, which
//! exits 1 and writes nothing.
use crate::common;

use kestrel::io::kitti_dets::read_sequence_detections;
use std::path::{Path, PathBuf};
use std::process::Command;

fn fixture(name: &str) -> PathBuf {
    common::repo_dir()
        .join("tests/fixtures/malformed")
        .join(name)
}

const CASES: [(&str, &str); 3] = [
    (
        "kitti_dets_wrong_column_count.txt",
        ":2: expected 15 fields (frame, type, x1, y1, x2, y2, score, h, w, l, x, y, z, rot_y, alpha), found 14",
    ),
    (
        "kitti_dets_unknown_type.txt",
        ":3: field `type`: expected a type code 1 (Pedestrian), 2 (Car) or 3 (Cyclist), found \"7\"",
    ),
    (
        "kitti_dets_frame_outside.txt",
        ":4: field `frame`: expected a frame of sequence 0001: 0..446 (447 frames in SEQMAP), found \"447\"",
    ),
];

#[test]
fn malformed_detections_name_file_and_line() {
    let seqmap = fixture("kitti_dets_seqmap.txt");
    for (name, rest) in CASES {
        let path = fixture(name);
        let e = read_sequence_detections(&path, "0001", 447, &seqmap)
            .expect_err(name)
            .to_string();
        let rest = rest.replace("SEQMAP", &seqmap.display().to_string());
        assert_eq!(e, format!("{}{rest}", path.display()), "{name}");
    }
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn cli_refuses_them_with_exit_1_and_no_output() {
    let seqmap = fixture("kitti_dets_seqmap.txt");
    for (name, rest) in CASES {
        let tmp = common::temp_dir(&format!("driving_kitti_input_{name}"));
        let dets = tmp.join("dets");
        std::fs::create_dir_all(&dets).unwrap();
        let det_file = dets.join("0001.txt");
        std::fs::copy(fixture(name), &det_file).unwrap();
        let out = tmp.join("out");
        for tracker in ["centertrack", "sort"] {
            let o = Command::new(env!("CARGO_BIN_EXE_kestrel"))
                .args(["track", "--tracker", tracker, "--kitti-dets", s(&dets)])
                .args(["--seqmap", s(&seqmap), "--out-dir", s(&out)])
                .output()
                .unwrap();
            assert_eq!(o.status.code(), Some(1), "{name} {tracker}");
            let err = String::from_utf8_lossy(&o.stderr);
            let rest = rest.replace("SEQMAP", &seqmap.display().to_string());
            assert_eq!(
                err.trim_end(),
                format!("error: {}{rest}", det_file.display()),
                "{name} {tracker}"
            );
            assert!(!out.exists(), "{name}: nothing is written");
        }
    }
    // A sequence of the seqmap without a file in the folder.
    let tmp = common::temp_dir("driving_kitti_input_missing");
    let o = Command::new(env!("CARGO_BIN_EXE_kestrel"))
        .args(["track", "--tracker", "bytetrack", "--kitti-dets", s(&tmp)])
        .args(["--seqmap", s(&seqmap), "--out-dir", s(&tmp.join("out"))])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("0001.txt: no detection file for sequence 0001"),
        "{err}"
    );
}
