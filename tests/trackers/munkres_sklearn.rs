//! `assignment::munkres` returns exactly what scikit-learn 0.19.2's `linear_assignment` returns (the
//! solver StrongSORT pins), run in the same test on the same matrices: random small matrices full of ties
//! (few distinct values, StrongSORT's `max_distance + 1e-5` caps), tall and wide. The file is 0.19.2's own
//! `sklearn/utils/linear_assignment_.py` (sha256 checked), which `.ci/run` installs from the PyPI wheel into
//! `<venv>/sklearn-0.19.2`; it needs only NumPy (with the `np.int` / `np.bool` aliases it uses restored).
//! Also: `deepsort::py_set_difference` against CPython's own `list(set(a) - set(b))`.

use crate::common;

use kestrel::assignment::munkres::Munkres;
use kestrel::trackers::deepsort::py_set_difference;
use std::io::Write;
use std::process::{Command, Stdio};

const SKLEARN_SHA256: &str = "4e7647e82099e8c42880657ecdc23d56eff22db835c291b8c759e2f351a91a2b";

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
}

/// Runs `script` with `input` on stdin, returns stdout.
fn run_python(py: &std::path::Path, script: &str, input: &str) -> String {
    let mut child = Command::new(py)
        .args(["-c", script])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(input.as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "python failed");
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn munkres_matches_sklearn_0_19_2_on_tied_matrices() {
    let Some(py) = common::python() else {
        return;
    };
    let venv = py.parent().and_then(|b| b.parent()).unwrap().to_path_buf();
    let file = venv.join("sklearn-0.19.2/sklearn/utils/linear_assignment_.py");
    if !file.is_file() {
        common::skip(&format!(
            "{} is missing (.ci/run installs scikit-learn 0.19.2's wheel there)",
            file.display()
        ));
        return;
    }
    let script = format!(
        r#"
import hashlib, importlib.util, sys
import numpy as np
np.int = int
np.bool = bool
path = {path:?}
assert hashlib.sha256(open(path, 'rb').read()).hexdigest() == {sha:?}, 'not 0.19.2'
spec = importlib.util.spec_from_file_location('la', path)
la = importlib.util.module_from_spec(spec)
spec.loader.exec_module(la)
for line in sys.stdin:
    r, c, *v = line.split()
    m = np.array([float(x) for x in v]).reshape(int(r), int(c))
    idx = la.linear_assignment(m)
    print(' '.join(f'{{a}},{{b}}' for a, b in idx))
"#,
        path = file.display().to_string(),
        sha = SKLEARN_SHA256
    );
    let mut rng = Rng(0x0005_eed0_0192);
    let mut cases = Vec::new();
    let mut input = String::new();
    let values = [0.1, 0.35001, 0.2, 0.70001, 0.3, 0.05];
    for k in 0..600 {
        let rows = 1 + (rng.next() % 6) as usize;
        let cols = 1 + (rng.next() % 6) as usize;
        let distinct = 2 + (k % 4);
        let cost: Vec<f64> = (0..rows * cols)
            .map(|_| {
                if k % 3 == 0 {
                    // Continuous costs with occasional exact ties.
                    if rng.next() % 4 == 0 {
                        0.35001
                    } else {
                        (rng.next() % 1000) as f64 / 997.0
                    }
                } else {
                    values[(rng.next() % distinct as u64) as usize]
                }
            })
            .collect();
        input += &format!("{rows} {cols}");
        for c in &cost {
            input += &format!(" {c:?}");
        }
        input.push('\n');
        cases.push((rows, cols, cost));
    }
    let out = run_python(&py, &script, &input);
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), cases.len());
    let mut m = Munkres::new();
    for ((rows, cols, cost), line) in cases.iter().zip(lines) {
        let want: Vec<(usize, usize)> = line
            .split_whitespace()
            .map(|p| {
                let (a, b) = p.split_once(',').unwrap();
                (a.parse().unwrap(), b.parse().unwrap())
            })
            .collect();
        let ours = m.solve(*rows, *cols, cost).unwrap();
        assert_eq!(ours, want.as_slice(), "{rows}x{cols} {cost:?}");
    }
}

#[test]
fn set_difference_order_matches_cpython() {
    let Some(py) = common::python() else {
        return;
    };
    let mut rng = Rng(77);
    let mut cases = Vec::new();
    let mut input = String::new();
    for _ in 0..400 {
        let n = (rng.next() % 40) as usize;
        let mut a: Vec<usize> = Vec::new();
        // Ascending distinct track indices (as the cascade's confirmed list is), some sparse.
        let mut x = 0;
        for _ in 0..n {
            x += 1 + (rng.next() % 3) as usize;
            a.push(x);
        }
        let b: Vec<usize> = a.iter().copied().filter(|_| rng.next() % 3 == 0).collect();
        input += &format!(
            "{}|{}\n",
            a.iter()
                .map(|v| v.to_string())
                .collect::<Vec<_>>()
                .join(" "),
            b.iter()
                .map(|v| v.to_string())
                .collect::<Vec<_>>()
                .join(" ")
        );
        cases.push((a, b));
    }
    let script = r#"
import sys
for line in sys.stdin:
    a, b = line.rstrip('\n').split('|')
    a = [int(x) for x in a.split()]
    b = [int(x) for x in b.split()]
    print(' '.join(str(k) for k in list(set(a) - set(k for k in b))))
"#;
    let out = run_python(&py, script, &input);
    for ((a, b), line) in cases.iter().zip(out.lines()) {
        let want: Vec<usize> = line
            .split_whitespace()
            .map(|v| v.parse().unwrap())
            .collect();
        assert_eq!(py_set_difference(a, b), want, "a={a:?} b={b:?}");
    }
}
