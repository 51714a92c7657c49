//! Determinism (issue 18, item 5): every tracker by detection gives byte-identical result files across
//! runs and across rayon pools of 1 and 2 threads (`RAYON_NUM_THREADS`; `kestrel track` has no
//! `--threads` of its own), on a MOTChallenge split of three sequences of the seeded crowd.

use crate::common;

use kestrel::io::mot::{MotRow, WriteOptions, write_detections};
use kestrel::soak::Crowd;
use std::path::Path;
use std::process::Command;

/// A split of three sequences, `frames` frames each, of crowd detections (different seeds).
fn write_split(dir: &Path, frames: u32) {
    for s in 1..=3u64 {
        let seq = dir.join(format!("CROWD-0{s}"));
        std::fs::create_dir_all(seq.join("det")).unwrap();
        std::fs::write(
            seq.join("seqinfo.ini"),
            format!(
                "[Sequence]\nname=CROWD-0{s}\nimDir=img1\nframeRate=30\nseqLength={frames}\n\
                 imWidth=1920\nimHeight=1080\nimExt=.jpg\n"
            ),
        )
        .unwrap();
        let mut crowd = Crowd::new(25, 1920.0, 1080.0, s);
        let (mut dets, mut rows) = (Vec::new(), Vec::new());
        for f in 1..=frames {
            crowd.next_frame(&mut dets);
            rows.extend(dets.iter().map(|d| MotRow {
                frame: f,
                id: -1,
                bbox: d.bbox,
                conf: d.score,
                class: -1,
                visibility: -1.0,
                world: [-1.0; 3],
            }));
        }
        write_detections(&seq.join("det/det.txt"), &rows, &WriteOptions::default()).unwrap();
    }
}

fn track(tracker: &str, split: &Path, out: &Path, threads: &str) -> Vec<(String, Vec<u8>)> {
    let run = Command::new(env!("CARGO_BIN_EXE_kestrel"))
        .env("RAYON_NUM_THREADS", threads)
        .args(["track", "--tracker", tracker, "--mot-dir"])
        .arg(split)
        .arg("--out-dir")
        .arg(out)
        .output()
        .expect("running kestrel");
    assert!(
        run.status.success(),
        "{tracker}: {}",
        String::from_utf8_lossy(&run.stderr)
    );
    let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(out)
        .unwrap()
        .map(|e| {
            let p = e.unwrap().path();
            (
                p.file_name().unwrap().to_string_lossy().into_owned(),
                std::fs::read(&p).unwrap(),
            )
        })
        .collect();
    files.sort();
    files
}

#[test]
fn every_tracker_writes_byte_identical_results_across_runs_and_threads() {
    let dir = common::temp_dir("determinism-trackers");
    let split = dir.join("split");
    write_split(&split, 400);
    for tracker in ["sort", "bytetrack", "ocsort", "centertrack"] {
        let runs: Vec<_> = ["1", "2", "1"]
            .iter()
            .enumerate()
            .map(|(i, t)| track(tracker, &split, &dir.join(format!("{tracker}-{i}")), t))
            .collect();
        assert_eq!(runs[0].len(), 3, "{tracker}: one result file per sequence");
        assert!(runs[0].iter().all(|(_, b)| b.len() > 1000), "{tracker}");
        assert!(runs[0] == runs[1], "{tracker}: 1 vs 2 threads differ");
        assert!(runs[0] == runs[2], "{tracker}: two runs differ");
    }
}
