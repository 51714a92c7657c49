//! Determinism (issue 18, item 5): `kestrel eval` prints and writes byte-identical figures across runs
//! and with `--threads 1` and `--threads 2`, on a split of three sequences (ground truth: ByteTrack's
//! tracks of the seeded crowd; results: SORT's, so that every metric has work to do).

use crate::common;

use kestrel::io::mot::{MotRow, write_results};
use kestrel::soak::Crowd;
use kestrel::trackers::{TrackerConfig, TrackerKind};
use std::path::Path;
use std::process::Command;

fn tracks(kind: TrackerKind, seed: u64, frames: u32, gt: bool) -> Vec<MotRow> {
    let mut crowd = Crowd::new(20, 1280.0, 720.0, seed);
    let mut tracker = TrackerConfig::defaults(kind).build();
    let (mut dets, mut rows) = (Vec::new(), Vec::new());
    for f in 1..=frames {
        crowd.next_frame(&mut dets);
        for t in tracker.update(&dets) {
            let mut r = MotRow::result(f, t.id as i64, t.bbox, 1.0);
            if gt {
                r.class = 1;
                r.visibility = 1.0;
            }
            rows.push(r);
        }
    }
    rows
}

fn write_split(dir: &Path, frames: u32) {
    for s in 1..=3u64 {
        let name = format!("CROWD-0{s}");
        let seq = dir.join("gt").join(&name);
        std::fs::create_dir_all(seq.join("gt")).unwrap();
        std::fs::write(
            seq.join("seqinfo.ini"),
            format!(
                "[Sequence]\nname={name}\nimDir=img1\nframeRate=30\nseqLength={frames}\n\
                 imWidth=1280\nimHeight=720\nimExt=.jpg\n"
            ),
        )
        .unwrap();
        write_results(
            &seq.join("gt/gt.txt"),
            &tracks(TrackerKind::ByteTrack, s, frames, true),
        )
        .unwrap();
        std::fs::create_dir_all(dir.join("res")).unwrap();
        write_results(
            &dir.join("res").join(format!("{name}.txt")),
            &tracks(TrackerKind::Sort, s, frames, false),
        )
        .unwrap();
    }
}

fn eval(dir: &Path, threads: &str, json: &Path) -> (Vec<u8>, Vec<u8>) {
    let out = Command::new(env!("CARGO_BIN_EXE_kestrel"))
        .args(["eval", "--benchmark", "MOT15", "--gt"])
        .arg(dir.join("gt"))
        .arg("--results")
        .arg(dir.join("res"))
        .args(["--threads", threads, "--json"])
        .arg(json)
        .output()
        .expect("running kestrel");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    (out.stdout, std::fs::read(json).unwrap())
}

#[test]
fn eval_is_byte_identical_across_runs_and_threads() {
    let dir = common::temp_dir("determinism-eval");
    write_split(&dir, 300);
    let a = eval(&dir, "1", &dir.join("a.json"));
    let b = eval(&dir, "2", &dir.join("b.json"));
    let c = eval(&dir, "1", &dir.join("c.json"));
    let v: serde_json::Value = serde_json::from_slice(&a.1).unwrap();
    let hota = v["COMBINED"]["HOTA"]["HOTA"][0].as_f64().unwrap();
    assert!(hota > 0.1 && hota < 1.0, "HOTA {hota}");
    assert!(a == b, "--threads 1 and 2 differ");
    assert!(a == c, "two runs differ");
}
