//! `kestrel::assignment` against brute force on thousands of random small matrices (ties, infinities,
//! empty rows and columns), and — when the cross-check Python has `lap` — against `lap.lapjv` 0.5.13 itself,
//! assignment for assignment, which is what makes the trackers' tie-breaking identical to the originals.
use crate::common;

use kestrel::assignment::{Assignment, LapPath, LapSolver, greedy_assignment};
use kestrel::geometry::Matrix;
use std::fmt::Write as _;

/// xorshift64*: deterministic, dependency-free.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A random matrix: coarse values (many ties) or continuous ones, some entries forbidden (+inf).
fn random_matrix(rng: &mut Rng, with_inf: bool) -> Matrix {
    let (r, c) = (rng.below(6) as usize, rng.below(6) as usize);
    let coarse = rng.below(2) == 0;
    let mut m = Matrix::filled(r, c, 0.0);
    for v in m.as_mut_slice() {
        *v = if with_inf && rng.below(8) == 0 {
            f64::INFINITY
        } else if coarse {
            rng.below(5) as f64 * 0.25
        } else {
            rng.unit()
        };
    }
    m
}

/// A partial matching with its cost and number of pairs.
type Candidate = (f64, usize, Vec<(usize, usize)>);

/// Brute force: every partial matching over finite entries. With a finite limit the objective is the
/// extended problem's: matched costs + limit/2 per unmatched row and per unmatched column. Without a limit:
/// as many pairs as possible, then the least cost. Returns (best objective, number of pairs, all optimal
/// matchings).
fn brute_force(m: &Matrix, limit: f64) -> (f64, usize, Vec<Vec<(usize, usize)>>) {
    let (nr, nc) = (m.rows(), m.cols());
    let mut all: Vec<Candidate> = Vec::new();
    fn rec(
        m: &Matrix,
        r: usize,
        used: &mut Vec<bool>,
        cur: &mut Vec<(usize, usize)>,
        cost: f64,
        out: &mut Vec<Candidate>,
    ) {
        if r == m.rows() {
            out.push((cost, cur.len(), cur.clone()));
            return;
        }
        rec(m, r + 1, used, cur, cost, out);
        for c in 0..m.cols() {
            let v = m.get(r, c);
            if !used[c] && v.is_finite() {
                used[c] = true;
                cur.push((r, c));
                rec(m, r + 1, used, cur, cost + v, out);
                cur.pop();
                used[c] = false;
            }
        }
    }
    rec(m, 0, &mut vec![false; nc], &mut Vec::new(), 0.0, &mut all);
    let objective = |cost: f64, k: usize| -> (f64, f64) {
        if limit.is_finite() {
            (0.0, cost + limit / 2.0 * ((nr - k) + (nc - k)) as f64)
        } else {
            (-(k as f64), cost)
        }
    };
    let best = all.iter().map(|(c, k, _)| objective(*c, *k)).fold(
        (f64::INFINITY, f64::INFINITY),
        |a, b| if b < a { b } else { a },
    );
    let eq = |a: (f64, f64)| a.0 == best.0 && (a.1 - best.1).abs() < 1e-9;
    let optimal: Vec<_> = all
        .iter()
        .filter(|(c, k, _)| eq(objective(*c, *k)))
        .map(|(_, _, v)| v.clone())
        .collect();
    (best.1, (-best.0) as usize, optimal)
}

fn check_consistent(m: &Matrix, a: &Assignment) {
    let mut row_seen = vec![false; m.rows()];
    let mut col_seen = vec![false; m.cols()];
    for &(r, c) in &a.matches {
        assert!(
            !row_seen[r] && !col_seen[c],
            "row or column matched twice: {a:?}"
        );
        assert!(m.get(r, c).is_finite(), "forbidden pair matched: {a:?}");
        row_seen[r] = true;
        col_seen[c] = true;
    }
    assert!(
        a.matches.windows(2).all(|w| w[0].0 < w[1].0),
        "matches sorted by row"
    );
    let ur: Vec<usize> = (0..m.rows()).filter(|&r| !row_seen[r]).collect();
    let uc: Vec<usize> = (0..m.cols()).filter(|&c| !col_seen[c]).collect();
    assert_eq!(a.unmatched_rows, ur);
    assert_eq!(a.unmatched_cols, uc);
}

#[test]
fn lap_with_limit_is_optimal_on_random_matrices() {
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let mut solver = LapSolver::new();
    let mut out = Assignment::default();
    let mut unique_checked = 0;
    for case in 0..6000 {
        let m = random_matrix(&mut rng, case % 3 == 0);
        let limit = [0.5, 0.75, 0.8, 1.0, 2.0][rng.below(5) as usize];
        solver.solve(&m, limit, &mut out);
        check_consistent(&m, &out);
        let (best, _, optimal) = brute_force(&m, limit);
        let k = out.matches.len();
        let got = out.matched_cost(&m) + limit / 2.0 * ((m.rows() - k) + (m.cols() - k)) as f64;
        assert!(
            (got - best).abs() < 1e-9,
            "case {case}: cost {got} vs optimum {best}\n{m:?}\n{out:?}"
        );
        // The pairs actually under the limit are the same whenever the optimum is unique.
        if optimal.len() == 1 {
            assert_eq!(out.matches, optimal[0], "case {case}: {m:?}");
            unique_checked += 1;
        }
    }
    assert!(unique_checked > 1000, "{unique_checked}");
}

#[test]
fn lap_without_limit_is_optimal_on_random_matrices() {
    let mut rng = Rng(0xD1B5_4A32_D192_ED03);
    let mut solver = LapSolver::new();
    let mut out = Assignment::default();
    for case in 0..6000 {
        let m = random_matrix(&mut rng, case % 3 == 0);
        solver.solve(&m, f64::INFINITY, &mut out);
        check_consistent(&m, &out);
        let (best, pairs, optimal) = brute_force(&m, f64::INFINITY);
        assert_eq!(
            out.matches.len(),
            pairs,
            "case {case}: as many pairs as possible\n{m:?}\n{out:?}"
        );
        let got = out.matched_cost(&m);
        assert!(
            (got - best).abs() < 1e-9,
            "case {case}: cost {got} vs optimum {best}\n{m:?}"
        );
        if optimal.len() == 1 {
            assert_eq!(out.matches, optimal[0], "case {case}");
        }
    }
}

#[test]
fn greedy_is_consistent_and_under_the_limit() {
    let mut rng = Rng(42);
    let mut out = Assignment::default();
    let mut buf = Vec::new();
    for _ in 0..3000 {
        let m = random_matrix(&mut rng, true);
        let limit = 0.6;
        greedy_assignment(&m, limit, &mut buf, &mut out);
        check_consistent(&m, &out);
        assert!(out.matches.iter().all(|&(r, c)| m.get(r, c) < limit));
        // Maximal: no unmatched row/column pair is still under the limit.
        for &r in &out.unmatched_rows {
            for &c in &out.unmatched_cols {
                assert!(
                    m.get(r, c) >= limit || m.get(r, c).is_nan(),
                    "greedy left ({r},{c}) = {} unmatched",
                    m.get(r, c)
                );
            }
        }
    }
}

/// Assignment for assignment equal to `lap.lapjv(cost, extend_cost=True, cost_limit=..)` (lap 0.5.13),
/// ties included, on matrices shaped like the trackers' (1 - IoU costs with many exact ties at 1.0).
#[test]
fn lap_equals_python_lap_exactly() {
    let Some(py) = common::python() else { return };
    let probe = std::process::Command::new(&py)
        .args([
            "-c",
            "import lap, numpy; assert lap.__version__ == '0.5.13', lap.__version__",
        ])
        .output()
        .expect("run python");
    if !probe.status.success() {
        common::skip(&format!(
            "the cross-check Python lacks lap 0.5.13 (pip install lap==0.5.13): {}",
            String::from_utf8_lossy(&probe.stderr).trim()
        ));
        return;
    }
    let mut rng = Rng(7);
    let mut cases = Vec::new();
    let mut text = String::new();
    for case in 0..3300 {
        // 3000 small matrices, then 300 crowd-sized ones, mostly the common 1 - 0 (the sparse loops' case).
        let m = if case < 3000 {
            let (r, c) = (rng.below(9) as usize, rng.below(9) as usize);
            let mut m = Matrix::filled(r, c, 0.0);
            for v in m.as_mut_slice() {
                *v = match rng.below(4) {
                    0 => 1.0,
                    1 => rng.below(4) as f64 * 0.25,
                    _ => rng.unit(),
                };
            }
            m
        } else {
            let n = 20 + rng.below(100) as usize;
            crowd_matrix(&mut rng, n)
        };
        let (r, c) = (m.rows(), m.cols());
        let limit = if case % 4 == 0 {
            f64::INFINITY
        } else {
            [0.5, 0.7, 0.8, 0.9][rng.below(4) as usize]
        };
        let _ = write!(text, "{r} {c} {limit:?}");
        for v in m.as_slice() {
            let _ = write!(text, " {v:?}");
        }
        text.push('\n');
        cases.push((m, limit));
    }
    let dir = common::temp_dir("assignment_lap");
    let input = dir.join("cases.txt");
    std::fs::write(&input, text).unwrap();
    let script = r#"
import sys, lap, numpy as np
for line in open(sys.argv[1]):
    t = line.split()
    r, c, limit = int(t[0]), int(t[1]), float(t[2])
    m = np.array([float(v) for v in t[3:]], dtype=np.float64).reshape(r, c)
    if m.size == 0:
        print(' '.join(['-1'] * r)); continue
    if limit == float('inf'):
        _, x, y = lap.lapjv(m, extend_cost=True)
    else:
        _, x, y = lap.lapjv(m, extend_cost=True, cost_limit=limit)
    print(' '.join(str(v) for v in x))
"#;
    let out = std::process::Command::new(&py)
        .arg("-c")
        .arg(script)
        .arg(&input)
        .output()
        .expect("run python lap");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8(out.stdout).unwrap();
    let mut solvers = [LapPath::Auto, LapPath::Dense, LapPath::Sparse].map(LapSolver::with_path);
    let mut got = Assignment::default();
    let mut mismatches = 0;
    for (k, ((m, limit), line)) in cases.iter().zip(stdout.lines()).enumerate() {
        let want: Vec<i64> = line
            .split_whitespace()
            .map(|v| v.parse().unwrap())
            .collect();
        for solver in &mut solvers {
            solver.solve(m, *limit, &mut got);
            let mut x = vec![-1i64; m.rows()];
            for &(r, c) in &got.matches {
                x[r] = c as i64;
            }
            if x != want {
                mismatches += 1;
                if mismatches < 5 {
                    eprintln!("case {k}: kestrel {x:?} lap {want:?} limit {limit}\n{m:?}");
                }
            }
        }
    }
    assert_eq!(stdout.lines().count(), cases.len());
    assert_eq!(
        mismatches,
        0,
        "{mismatches} of {} assignments (three loops each) differ from lap",
        cases.len()
    );
}

/// A crowd's cost matrix: `n` tracks by about as many detections, each track overlapping a few detections
/// (costs on a coarse grid, so ties with each other and with half the limit are common), `1 - 0` elsewhere.
fn crowd_matrix(rng: &mut Rng, n: usize) -> Matrix {
    let (r, c) = (
        n,
        (n as u64 + rng.below(n as u64 / 4 + 2)).saturating_sub(n as u64 / 8) as usize,
    );
    let mut m = Matrix::filled(r, c, 1.0);
    for i in 0..r {
        for _ in 0..rng.below(5) {
            let j = rng.below(c.max(1) as u64) as usize;
            if c > 0 {
                m.set(i, j, rng.below(20) as f64 * 0.05);
            }
        }
    }
    m
}

/// The sparse loops give the dense loops' assignment, ties included, on 20,000 tie-heavy matrices: crowd-like
/// ones (mostly `1 - 0`) and dense ones, with and without a limit, some entries forbidden; and so do the
/// automatic choice's on crowds big enough for it to take the sparse loops.
#[test]
fn sparse_loops_equal_the_dense_ones() {
    let mut rng = Rng(11);
    let mut dense = LapSolver::with_path(LapPath::Dense);
    let mut sparse = LapSolver::with_path(LapPath::Sparse);
    let mut auto = LapSolver::new();
    let (mut a, mut b, mut c) = (
        Assignment::default(),
        Assignment::default(),
        Assignment::default(),
    );
    for case in 0..20_000 {
        let kind = case % 4;
        let mut m = if kind == 3 {
            random_matrix(&mut rng, case % 8 == 3)
        } else {
            let n = 1 + rng.below(if kind == 0 { 80 } else { 12 }) as usize;
            crowd_matrix(&mut rng, n)
        };
        if kind == 2 {
            // SORT / OC-SORT style: -IoU, so the common value is -0.
            for v in m.as_mut_slice() {
                *v = -(1.0 - *v);
            }
        }
        if case % 16 == 5 && m.rows() * m.cols() > 0 {
            let (i, j) = (
                rng.below(m.rows() as u64) as usize,
                rng.below(m.cols() as u64) as usize,
            );
            m.set(
                i,
                j,
                if case % 32 == 5 {
                    f64::INFINITY
                } else {
                    f64::NAN
                },
            );
        }
        let limit = [f64::INFINITY, 0.5, 0.7, 0.8, 0.9, 1.0, 2.0][rng.below(7) as usize];
        dense.solve(&m, limit, &mut a);
        sparse.solve(&m, limit, &mut b);
        auto.solve(&m, limit, &mut c);
        assert_eq!(a, b, "case {case}, limit {limit}:\n{m:?}");
        assert_eq!(a, c, "case {case} (auto), limit {limit}:\n{m:?}");
    }
}
