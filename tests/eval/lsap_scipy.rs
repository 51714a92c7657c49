//! `eval::lsap` returns exactly scipy's `linear_sum_assignment` answer (not just an optimal one) on
//! tie-heavy matrices: integer costs, many zeros, repeated values, wide and tall, and larger mostly-zero
//! matrices with rows of zeros (the solver's shortcut for those rows is checked here). scipy is run in the test
//! through `$KESTREL_PYTHON` (skipped politely when unset).

use crate::common;

use kestrel::eval::lsap::Lsap;
use std::process::Command;

const SCRIPT: &str = r#"
import json, sys
import numpy as np
from scipy.optimize import linear_sum_assignment
cases = json.load(open(sys.argv[1]))
out = []
for c in cases:
    m = np.array(c["cost"], dtype=float).reshape(c["rows"], c["cols"])
    r, k = linear_sum_assignment(m)
    out.append([[int(a), int(b)] for a, b in zip(r, k)])
json.dump(out, open(sys.argv[2], "w"))
"#;

#[test]
fn same_assignment_as_scipy() {
    let Some(python) = common::python() else {
        return;
    };
    let dir = common::temp_dir("eval_lsap_scipy");
    let mut seed = 2024u64;
    let mut next = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 33) as f64 / (1u64 << 31) as f64
    };
    let mut cases = Vec::new();
    for k in 0..2500 {
        // The last thousand: larger and mostly zero, as the evaluation's frames are, so that many rows
        // (and transposed columns) hold no score at all, with scores from a few values (ties).
        let big = k >= 1500;
        let side = if big { 30.0 } else { 9.0 };
        let rows = 1 + (next() * side) as usize;
        let cols = 1 + (next() * side) as usize;
        let density = 0.02 + 0.2 * next();
        let cost: Vec<f64> = (0..rows * cols)
            .map(|_| match k % 3 {
                _ if big => {
                    if next() < density {
                        -((1.0 + (next() * 4.0).floor()) / 4.0)
                    } else if k % 2 == 0 {
                        -0.0
                    } else {
                        0.0
                    }
                }
                0 => -((next() * 3.0).floor()), // integers with many ties
                1 => {
                    if next() < 0.5 {
                        -0.0
                    } else {
                        -(next() * next())
                    }
                } // sparse scores like the evaluation's
                _ => -((next() * 10.0).round() / 10.0), // one decimal: repeated values
            })
            .collect();
        cases.push(serde_json::json!({"rows": rows, "cols": cols, "cost": cost}));
    }
    let input = dir.join("cases.json");
    let output = dir.join("scipy.json");
    std::fs::write(&input, serde_json::to_string(&cases).unwrap()).unwrap();
    let st = Command::new(&python)
        .arg("-c")
        .arg(SCRIPT)
        .arg(&input)
        .arg(&output)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "scipy failed: {}",
        String::from_utf8_lossy(&st.stderr)
    );
    let expected: Vec<Vec<(usize, usize)>> =
        serde_json::from_str(&std::fs::read_to_string(&output).unwrap()).unwrap();
    let mut lsap = Lsap::new();
    for (k, (c, want)) in cases.iter().zip(&expected).enumerate() {
        let (rows, cols) = (
            c["rows"].as_u64().unwrap() as usize,
            c["cols"].as_u64().unwrap() as usize,
        );
        let cost: Vec<f64> = c["cost"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let got = lsap.solve(rows, cols, &cost).unwrap();
        assert_eq!(got, &want[..], "case {k}: {rows}x{cols} {cost:?}");
    }
}
