//! `assignment::LapSolver` finds an optimal assignment, equal in cost to brute force over every partial
//! matching (small matrices, with ties, forbidden pairs and cost limits), and its result is consistent.
//! The same idea as `tests/trackers/assignment_bruteforce.rs`, with proptest's generation and shrinking.

use kestrel::assignment::{Assignment, LapSolver};
use kestrel::geometry::Matrix;
use proptest::prelude::*;

/// Matrices up to 5 x 5: coarse values (many ties, as 1 - IoU costs have at 1.0), continuous values,
/// and forbidden pairs (+inf).
fn any_matrix() -> impl Strategy<Value = Matrix> {
    (0usize..=5, 0usize..=5).prop_flat_map(|(r, c)| {
        let entry = prop_oneof![
            4 => (0u8..=4).prop_map(|k| f64::from(k) * 0.25),
            4 => 0.0..2.0f64,
            1 => Just(f64::INFINITY),
        ];
        prop::collection::vec(entry, r * c).prop_map(move |v| Matrix::from_vec(r, c, v))
    })
}

/// The best objective over every partial matching of finite entries: with a finite limit, matched costs
/// plus `limit / 2` per unmatched row and per unmatched column (the extended problem `lap` solves);
/// without one, the most pairs, then the least cost. Returns (pairs, objective) of the optimum: the
/// objective is the extended cost with a limit, the matched cost without.
fn brute_force(m: &Matrix, limit: f64) -> (usize, f64) {
    fn rec(
        m: &Matrix,
        r: usize,
        used: &mut [bool],
        k: usize,
        cost: f64,
        out: &mut Vec<(usize, f64)>,
    ) {
        if r == m.rows() {
            out.push((k, cost));
            return;
        }
        rec(m, r + 1, used, k, cost, out);
        for c in 0..m.cols() {
            let v = m.get(r, c);
            if !used[c] && v.is_finite() {
                used[c] = true;
                rec(m, r + 1, used, k + 1, cost + v, out);
                used[c] = false;
            }
        }
    }
    let mut all = Vec::new();
    rec(m, 0, &mut vec![false; m.cols()], 0, 0.0, &mut all);
    let (nr, nc) = (m.rows(), m.cols());
    let key = |&(k, cost): &(usize, f64)| -> (f64, f64) {
        if limit.is_finite() {
            (0.0, cost + limit / 2.0 * ((nr - k) + (nc - k)) as f64)
        } else {
            (-(k as f64), cost)
        }
    };
    let best = all
        .iter()
        .min_by(|a, b| key(a).partial_cmp(&key(b)).unwrap())
        .expect("the empty matching is always there");
    (best.0, key(best).1)
}

fn check_consistent(m: &Matrix, a: &Assignment) -> Result<(), TestCaseError> {
    let mut row_seen = vec![false; m.rows()];
    let mut col_seen = vec![false; m.cols()];
    for &(r, c) in &a.matches {
        prop_assert!(!row_seen[r] && !col_seen[c], "matched twice: {:?}", a);
        prop_assert!(m.get(r, c).is_finite(), "forbidden pair matched: {:?}", a);
        row_seen[r] = true;
        col_seen[c] = true;
    }
    prop_assert!(
        a.matches.windows(2).all(|w| w[0].0 < w[1].0),
        "matches sorted by row"
    );
    let ur: Vec<usize> = (0..m.rows()).filter(|&r| !row_seen[r]).collect();
    let uc: Vec<usize> = (0..m.cols()).filter(|&c| !col_seen[c]).collect();
    prop_assert_eq!(&a.unmatched_rows, &ur);
    prop_assert_eq!(&a.unmatched_cols, &uc);
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1024))]

    #[test]
    fn lap_with_a_limit_is_optimal(m in any_matrix(), limit in prop_oneof![
        Just(0.5), Just(0.75), Just(0.8), Just(1.0), Just(2.0), 0.01..3.0f64
    ]) {
        let mut out = Assignment::default();
        LapSolver::new().solve(&m, limit, &mut out);
        check_consistent(&m, &out)?;
        let k = out.matches.len();
        let got = out.matched_cost(&m) + limit / 2.0 * ((m.rows() - k) + (m.cols() - k)) as f64;
        let (_, best) = brute_force(&m, limit);
        prop_assert!((got - best).abs() < 1e-9, "cost {} vs optimum {}\n{:?}\n{:?}", got, best, m, out);
    }

    #[test]
    fn lap_without_a_limit_is_optimal(m in any_matrix()) {
        let mut out = Assignment::default();
        LapSolver::new().solve(&m, f64::INFINITY, &mut out);
        check_consistent(&m, &out)?;
        let (pairs, best) = brute_force(&m, f64::INFINITY);
        prop_assert_eq!(out.matches.len(), pairs, "as many pairs as possible\n{:?}\n{:?}", m, out);
        let got = out.matched_cost(&m);
        prop_assert!((got - best).abs() < 1e-9, "cost {} vs optimum {}\n{:?}", got, best, m);
    }

    /// One solver reused across problems of every shape answers as a fresh one does (its buffers carry
    /// nothing over).
    #[test]
    fn a_reused_solver_answers_as_a_fresh_one(ms in prop::collection::vec(any_matrix(), 1..6), limit in 0.1..2.0f64) {
        let mut reused = LapSolver::new();
        for m in &ms {
            let (mut a, mut b) = (Assignment::default(), Assignment::default());
            reused.solve(m, limit, &mut a);
            LapSolver::new().solve(m, limit, &mut b);
            prop_assert_eq!(a, b);
        }
    }
}
