//! Helpers of the eval integration tests: building sequence jobs from the shared data and comparing
//! kestrel's JSON with TrackEval's value for value.
#![allow(dead_code)]

use kestrel::eval::{MotFiles, MotJob};
use kestrel::io::seqinfo::SeqInfo;
use serde_json::Value;
use std::path::{Path, PathBuf};

/// The gt folder of a sequence in a split folder; MOT17 -DPM/-SDP names use the -FRCNN folder (the gt is
/// byte-identical for the three detectors and only -FRCNN is staged).
pub fn gt_dir(split: &Path, seq: &str) -> PathBuf {
    let d = split.join(seq);
    if d.is_dir() {
        return d;
    }
    for det in ["-DPM", "-SDP"] {
        if let Some(base) = seq.strip_suffix(det) {
            return split.join(format!("{base}-FRCNN"));
        }
    }
    d
}

/// One job per sequence name.
pub fn jobs(split: &Path, results: &Path, seqs: &[String]) -> Vec<MotJob> {
    seqs.iter()
        .map(|s| {
            let dir = gt_dir(split, s);
            let info = SeqInfo::read(&dir.join("seqinfo.ini")).unwrap();
            MotJob {
                files: MotFiles {
                    name: s.clone(),
                    gt: dir.join("gt/gt.txt"),
                    tracker: results.join(format!("{s}.txt")),
                },
                seq_length: info.seq_length,
            }
        })
        .collect()
}

/// Compares `ours` with `reference` (TrackEval): same keys, integers exact, floats within `tol`, null = NaN.
/// Returns the number of numbers compared; panics naming the first difference.
pub fn compare(path: &str, ours: &Value, reference: &Value, tol: f64) -> usize {
    match (ours, reference) {
        (Value::Object(a), Value::Object(b)) => {
            let mut ka: Vec<&String> = a.keys().collect();
            let mut kb: Vec<&String> = b.keys().collect();
            ka.sort();
            kb.sort();
            assert_eq!(ka, kb, "{path}: different fields");
            b.iter()
                .map(|(k, v)| compare(&format!("{path}.{k}"), &a[k], v, tol))
                .sum()
        }
        (Value::Array(a), Value::Array(b)) => {
            assert_eq!(a.len(), b.len(), "{path}: different lengths");
            a.iter()
                .zip(b)
                .enumerate()
                .map(|(i, (x, y))| compare(&format!("{path}[{i}]"), x, y, tol))
                .sum()
        }
        (Value::Number(x), Value::Number(y)) => {
            if y.is_i64() || y.is_u64() {
                assert_eq!(
                    x.as_f64().unwrap(),
                    y.as_f64().unwrap(),
                    "{path}: count differs"
                );
                assert!(
                    x.is_i64() || x.is_u64() || x.as_f64().unwrap().fract() == 0.0,
                    "{path}: not an integer"
                );
            } else {
                let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
                assert!(
                    (x - y).abs() <= tol,
                    "{path}: {x} vs TrackEval {y} (diff {:e})",
                    (x - y).abs()
                );
            }
            1
        }
        (Value::Null, Value::Null) => 1,
        (Value::Number(x), Value::Null) => {
            assert!(x.as_f64().unwrap().is_nan(), "{path}: {x} vs TrackEval NaN");
            1
        }
        (a, b) => panic!("{path}: {a} vs TrackEval {b}"),
    }
}

/// The sequence names of a reference JSON, in its order.
pub fn sequences(reference: &Value) -> Vec<String> {
    reference["sequences"]
        .as_object()
        .unwrap()
        .keys()
        .cloned()
        .collect()
}
