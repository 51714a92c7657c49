//! Determinism (issue 18, item 5): `kestrel demo --small` twice, in rayon pools of 1 and 2 threads
//! (`RAYON_NUM_THREADS`; the demo renders the scene and runs its modes in parallel), gives a
//! byte-identical scene (frames, ground truth, seqinfo) and byte-identical results apart from what the
//! demo measures on the machine: the tracker's compute time per frame (and the latencies it is added
//! to), the stage timings and the output paths.

use crate::common;

use std::path::Path;
use std::process::Command;

fn demo(out: &Path, threads: &str) {
    let run = Command::new(env!("CARGO_BIN_EXE_kestrel"))
        .env("RAYON_NUM_THREADS", threads)
        .args(["demo", "--small", "--quiet", "--no-video", "--out"])
        .arg(out)
        .output()
        .expect("running kestrel");
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
}

/// Every file under `dir`, by relative path, with its bytes.
fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(dir).unwrap().to_string_lossy().into_owned();
                out.push((rel, std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

/// results.json without what is measured: timings, output paths, compute time and the latencies that
/// include it.
fn deterministic_results(dir: &Path) -> serde_json::Value {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("results.json")).unwrap()).unwrap();
    let o = v.as_object_mut().unwrap();
    o.remove("timings");
    o.remove("outputs");
    o["scene"].as_object_mut().unwrap().remove("dir");
    for r in o["runs"].as_array_mut().unwrap() {
        let r = r.as_object_mut().unwrap();
        for k in ["compute_ms_per_frame", "latency_ms_mean", "latency_ms_p99"] {
            assert!(r.remove(k).is_some(), "{k}");
        }
    }
    v
}

#[test]
fn small_demo_is_byte_identical_across_runs_and_threads() {
    let root = common::temp_dir("determinism-demo");
    let (a, b) = (root.join("one-thread"), root.join("two-threads"));
    demo(&a, "1");
    demo(&b, "2");
    let (sa, sb) = (files(&a.join("sequence")), files(&b.join("sequence")));
    assert!(sa.len() > 30, "{} files", sa.len());
    assert!(sa == sb, "the scenes differ");
    let (ra, rb) = (deterministic_results(&a), deterministic_results(&b));
    assert_eq!(ra["runs"].as_array().unwrap().len(), 5);
    assert_eq!(ra, rb);
}
