//! Linear assignment: Jonker-Volgenant with a cost limit (the semantics of
//! `lap.lapjv(cost, extend_cost=True, cost_limit=..)`) and greedy matching.
//!
//! The reference trackers (SORT, ByteTrack) solve their matching with the `lap` package (0.5.13). Which pairs
//! they match when several assignments cost exactly the same depends on the order in which `lap`'s
//! Jonker-Volgenant implementation visits rows and columns, so [`LapSolver`] follows that implementation step
//! for step (column reduction, two rounds of augmenting row reduction, then shortest augmenting paths), on the
//! same extended matrix:
//!
//! * with a finite `cost_limit`, an `(R + C) x (R + C)` matrix: the costs top-left, `cost_limit / 2`
//!   everywhere else except a zero bottom-right block, so leaving a row *and* a column unmatched costs
//!   `cost_limit`, and a pair is matched only when that is at least as cheap (`cost <= cost_limit`; at
//!   equality it depends on the rest of the matrix, as in `lap`);
//! * without a limit (`f64::INFINITY`), the matrix padded with zeros to `max(R, C)` square, so every row (or
//!   every column) is matched: SORT's `linear_assignment`.
//!
//! Non-finite costs (NaN, ±inf) mean "never match this pair": they are replaced by a finite cost above
//! anything that could be chosen and the pair is never reported as a match.
//!
//! The extended matrix is never materialised: its padding blocks are constant runs, and the dense loops take
//! what they read from a row (its least reduced costs and the first or last column reaching them) from the
//! real costs and from per-run values kept until a dual in the run changes, which are the values `lap`'s scan
//! computes and compares. The sparse loops (`assignment::sparse`, [`LapPath::Sparse`]) run the same steps on
//! the entries that differ from the matrix's largest value and on max-trees of the column duals: the same
//! comparisons on the same floating-point values, so the same assignment, ties included; they are kept as a
//! second implementation to check against, no longer the default, the dense loops being faster at every
//! crowd size measured (`tests/trackers/assignment_bruteforce.rs` compares the two on 20,000 tie-heavy
//! matrices and both against `lap` itself).
//!
//! ```
//! use kestrel::assignment::{Assignment, LapSolver};
//! use kestrel::geometry::Matrix;
//! // two tracks (rows) x three detections (columns), cost = 1 - IoU
//! let cost = Matrix::from_vec(2, 3, vec![0.1, 0.9, 0.8,
//!                                        0.7, 0.95, 0.2]);
//! let mut solver = LapSolver::new();
//! let mut out = Assignment::default();
//! solver.solve(&cost, 0.8, &mut out);
//! assert_eq!(out.matches, vec![(0, 0), (1, 2)]);
//! assert_eq!(out.unmatched_rows, Vec::<usize>::new());
//! assert_eq!(out.unmatched_cols, vec![1]);
//! ```
// Small fixed-size matrix algebra reads best as index loops that mirror the formulas.
#![allow(clippy::needless_range_loop)]

pub mod lsap;
pub mod munkres;
mod sparse;

use crate::geometry::Matrix;

/// `lap`'s "infinity" (`LARGE` in its C source): the initial column minimum and second-best row cost.
const LARGE: f64 = 1_000_000.0;

/// The result of an assignment: matched `(row, column)` pairs in increasing row order, and the rows and
/// columns left unmatched, each in increasing order.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Assignment {
    /// Matched `(row, column)` pairs, sorted by row.
    pub matches: Vec<(usize, usize)>,
    /// Rows without a match, increasing.
    pub unmatched_rows: Vec<usize>,
    /// Columns without a match, increasing.
    pub unmatched_cols: Vec<usize>,
}

impl Assignment {
    fn clear(&mut self) {
        self.matches.clear();
        self.unmatched_rows.clear();
        self.unmatched_cols.clear();
    }

    /// Total cost of the matched pairs.
    pub fn matched_cost(&self, cost: &Matrix) -> f64 {
        self.matches.iter().map(|&(r, c)| cost.get(r, c)).sum()
    }
}

/// The extended square matrix `lap` builds, kept implicit: the caller's `nr x nc` costs top-left, and
/// constant blocks elsewhere (`pad_rd` right of the real rows, `pad_dr` below the real columns, `pad_dd`
/// bottom-right). Every cost the algorithm reads is the value `lap` would read from its dense copy.
#[derive(Clone, Copy)]
struct Costs<'a> {
    c: &'a [f64],
    n: usize,
    nr: usize,
    nc: usize,
    pad_rd: f64,
    pad_dr: f64,
    pad_dd: f64,
}

impl Costs<'_> {
    /// `min(LARGE, min over j2 != j of cost(i, j2) - v[j2])`, as `_ccrrt_dense`'s reduction transfer
    /// computes it (the order of a minimum does not change it; the sign of a zero cannot matter to the
    /// algorithm, which only compares).
    fn row_min_excluding(&self, i: usize, v: &[f64], j: usize) -> f64 {
        let (n, nc) = (self.n, self.nc);
        let mut m = LARGE;
        let real = |lo: usize, hi: usize, m: &mut f64| {
            if lo < hi {
                let row = &self.c[i * nc + lo..i * nc + hi];
                *m = min_of_differences(row, &v[lo..hi], *m);
            }
        };
        let pad_const = |lo: usize, hi: usize, pad: f64, m: &mut f64| {
            if lo < hi {
                *m = min_of_pad_differences(pad, &v[lo..hi], *m);
            }
        };
        if i < self.nr {
            if j < nc {
                real(0, j, &mut m);
                real(j + 1, nc, &mut m);
                pad_const(nc, n, self.pad_rd, &mut m);
            } else {
                real(0, nc, &mut m);
                pad_const(nc, j, self.pad_rd, &mut m);
                pad_const(j + 1, n, self.pad_rd, &mut m);
            }
        } else {
            let segs = [(0, nc, self.pad_dr), (nc, n, self.pad_dd)];
            for (lo, hi, pad) in segs {
                if j >= lo && j < hi {
                    pad_const(lo, j, pad, &mut m);
                    pad_const(j + 1, hi, pad, &mut m);
                } else {
                    pad_const(lo, hi, pad, &mut m);
                }
            }
        }
        m
    }

    /// [`Costs::row_min_excluding`] for a real row `i` and a real column `j`, given `init`, the minimum over
    /// the row's padding columns (and `LARGE`).
    #[inline]
    fn real_min_excluding(&self, i: usize, v: &[f64], j: usize, init: f64) -> f64 {
        let nc = self.nc;
        let row = &self.c[i * nc..(i + 1) * nc];
        let m = min_of_differences(&row[..j], &v[..j], init);
        min_of_differences(&row[j + 1..], &v[j + 1..nc], m)
    }

    /// Row `i` of the extended matrix written into `buf` (length `n`).
    #[inline]
    fn fill_row(&self, i: usize, buf: &mut [f64]) {
        let nc = self.nc;
        if i < self.nr {
            buf[..nc].copy_from_slice(&self.c[i * nc..(i + 1) * nc]);
            buf[nc..].fill(self.pad_rd);
        } else {
            buf[..nc].fill(self.pad_dr);
            buf[nc..].fill(self.pad_dd);
        }
    }
}

/// `min(init, all terms)` with four independent accumulators, one per position in the groups of four
/// (the dependency chain of a plain loop is what made this the solver's hot spot), then the remaining terms;
/// a minimum does not depend on the order it is taken in.
#[inline(always)]
fn min_by_lanes(
    groups: impl Iterator<Item = [f64; 4]>,
    rest: impl Iterator<Item = f64>,
    init: f64,
) -> f64 {
    let mut acc = [init; 4];
    for x in groups {
        for k in 0..4 {
            if x[k] < acc[k] {
                acc[k] = x[k];
            }
        }
    }
    let mut m = acc[0];
    for &a in &acc[1..] {
        if a < m {
            m = a;
        }
    }
    for x in rest {
        if x < m {
            m = x;
        }
    }
    m
}

/// `min(init, min_k c[k] - v[k])`.
#[inline]
fn min_of_differences(c: &[f64], v: &[f64], init: f64) -> f64 {
    let (cc, vc) = (c.chunks_exact(4), v.chunks_exact(4));
    let rest = cc
        .remainder()
        .iter()
        .zip(vc.remainder())
        .map(|(c, v)| c - v);
    let groups = cc
        .zip(vc)
        .map(|(c, v)| [c[0] - v[0], c[1] - v[1], c[2] - v[2], c[3] - v[3]]);
    min_by_lanes(groups, rest, init)
}

/// `min(init, min_k pad - v[k])`: the minimum over a constant block, term by term as `lap` computes it.
#[inline]
fn min_of_pad_differences(pad: f64, v: &[f64], init: f64) -> f64 {
    let vc = v.chunks_exact(4);
    let rest = vc.remainder().iter().map(|v| pad - v);
    let groups = vc.map(|v| [pad - v[0], pad - v[1], pad - v[2], pad - v[3]]);
    min_by_lanes(groups, rest, init)
}

/// The least and second-least `(reduced cost, column)` of a run of columns in lexicographic order (cost,
/// then column): what `_carr_dense`'s scan keeps, its strict `<` letting the first column reaching a value
/// win. Columns are pushed in increasing order; `usize::MAX` (cost `+inf`) for none.
#[derive(Debug, Clone, Copy)]
struct Top2 {
    v1: f64,
    j1: usize,
    v2: f64,
    j2: usize,
}

impl Top2 {
    const EMPTY: Top2 = Top2 {
        v1: f64::INFINITY,
        j1: usize::MAX,
        v2: f64::INFINITY,
        j2: usize::MAX,
    };

    #[inline(always)]
    fn push(&mut self, c: f64, j: usize) {
        if c < self.v2 {
            if c < self.v1 {
                self.v2 = self.v1;
                self.j2 = self.j1;
                self.v1 = c;
                self.j1 = j;
            } else {
                self.v2 = c;
                self.j2 = j;
            }
        }
    }

    /// The two least of `self`'s columns and `later`'s, all of `later`'s columns coming after `self`'s.
    /// Only a run's two least can be among the union's two least; pushing them in this order is exact
    /// (`later.v2 == later.v1` only with `later.j2 > later.j1`).
    #[inline]
    fn then(mut self, later: &Top2) -> Top2 {
        if later.j1 != usize::MAX {
            self.push(later.v1, later.j1);
        }
        if later.j2 != usize::MAX {
            self.push(later.v2, later.j2);
        }
        self
    }

    /// Over `c[k] - v[k]`, the columns numbered from `base`.
    #[inline]
    fn of_differences(c: &[f64], v: &[f64], base: usize) -> Top2 {
        let mut t = Top2::EMPTY;
        for (k, (&c, &vk)) in c.iter().zip(v).enumerate() {
            t.push(c - vk, base + k);
        }
        t
    }

    /// Over `pad - v[k]`, the columns numbered from `base`.
    #[inline]
    fn of_pad(pad: f64, v: &[f64], base: usize) -> Top2 {
        let mut t = Top2::EMPTY;
        for (k, &vk) in v.iter().enumerate() {
            t.push(pad - vk, base + k);
        }
        t
    }
}

/// The augmenting row reduction's [`Top2`] of the constant runs of the extended matrix (the padding rows'
/// left and right parts, the real rows' right part), each kept until a dual in it changes.
#[derive(Debug, Default)]
struct RunTops {
    left_dr: Option<Top2>,
    right_dd: Option<Top2>,
    right_rd: Option<Top2>,
}

impl RunTops {
    /// Column `j`'s dual changed.
    #[inline]
    fn changed(&mut self, j: usize, nc: usize) {
        if j < nc {
            self.left_dr = None;
        } else {
            self.right_dd = None;
            self.right_rd = None;
        }
    }
}

/// `find_umins` of `_carr_dense` on row `i` of the extended matrix: the least reduced cost `v1` and the first
/// column `j1` reaching it, the second least `v2` (over the other columns, at most `LARGE`) and the first
/// other column `j2` reaching it (`-1` when none is below `LARGE`).
///
/// lap scans the whole row from `(row[0] - v[0], 0)` and `(LARGE, -1)`; when `row[0] - v[0] < LARGE` (every
/// cost a tracker makes) that scan keeps exactly the lexicographic two least of the row, the second only
/// below `LARGE`, which are taken here from the real costs and the runs' [`Top2`] without materialising the
/// row. Otherwise the row is materialised in `row` and scanned as lap does.
#[inline]
fn row_umins(
    costs: &Costs,
    i: usize,
    v: &[f64],
    runs: &mut RunTops,
    row: &mut [f64],
) -> (f64, usize, f64, isize) {
    let (nr, nc) = (costs.nr, costs.nc);
    let first = if i < nr {
        costs.c[i * nc]
    } else {
        costs.pad_dr
    } - v[0];
    if first >= LARGE || first.is_nan() {
        costs.fill_row(i, row);
        return scan_umins(row, v);
    }
    let t = if i < nr {
        let right = runs
            .right_rd
            .get_or_insert_with(|| Top2::of_pad(costs.pad_rd, &v[nc..], nc));
        Top2::of_differences(&costs.c[i * nc..(i + 1) * nc], &v[..nc], 0).then(right)
    } else {
        let left = *runs
            .left_dr
            .get_or_insert_with(|| Top2::of_pad(costs.pad_dr, &v[..nc], 0));
        let right = runs
            .right_dd
            .get_or_insert_with(|| Top2::of_pad(costs.pad_dd, &v[nc..], nc));
        left.then(right)
    };
    if t.v2 < LARGE {
        (t.v1, t.j1, t.v2, t.j2 as isize)
    } else {
        (t.v1, t.j1, LARGE, -1)
    }
}

/// lap's own scan of a materialised row for [`row_umins`].
fn scan_umins(row: &[f64], v: &[f64]) -> (f64, usize, f64, isize) {
    let mut j1 = 0usize;
    let mut v1 = row[0] - v[0];
    let mut j2: isize = -1;
    let mut v2 = LARGE;
    for (j, (&r, &vj)) in row.iter().zip(v.iter()).enumerate().skip(1) {
        let c = r - vj;
        if c < v2 {
            if c >= v1 {
                v2 = c;
                j2 = j as isize;
            } else {
                v2 = v1;
                v1 = c;
                j2 = j1 as isize;
                j1 = j;
            }
        }
    }
    (v1, j1, v2, j2)
}

/// The augmentation's least reduced costs over the constant runs (`+inf` for an empty run), kept while no
/// dual changes, and for the padding rows (all the same row) the columns from `pad_row_above` up, known not
/// to be free at their least.
#[derive(Debug)]
struct RunMins {
    left_dr: Option<f64>,
    right_dd: Option<f64>,
    right_rd: Option<f64>,
    pad_row_above: usize,
}

impl RunMins {
    fn new(n: usize) -> Self {
        RunMins {
            left_dr: None,
            right_dd: None,
            right_rd: None,
            pad_row_above: n,
        }
    }
}

/// Jonker-Volgenant solver with reusable buffers (no allocation once warmed up to the largest size seen).
#[derive(Debug, Clone, Default)]
pub struct LapSolver {
    sanitized: Vec<f64>,
    forbidden: Vec<bool>,
    st: State,
    sparse: sparse::Sparse,
    path: LapPath,
}

/// Which loops [`LapSolver::solve`] runs. Both give the same assignment, bit for bit, ties included (the
/// tests compare them); they differ in speed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum LapPath {
    /// The dense loops: since they read the padding blocks as runs they run fewer instructions than the
    /// sparse ones, and take less time, at every crowd size measured (ByteTrack on the synthetic crowd, 50
    /// to 2,000 objects; docs/trackers.md).
    #[default]
    Auto,
    /// Always the dense loops, which read whole rows as `lap` does.
    Dense,
    /// The sparse loops on every non-empty matrix, whatever its size.
    Sparse,
}

/// The algorithm's working arrays.
#[derive(Debug, Clone, Default)]
struct State {
    x: Vec<isize>,
    y: Vec<isize>,
    v: Vec<f64>,
    free_rows: Vec<usize>,
    unique: Vec<bool>,
    cols: Vec<usize>,
    d: Vec<f64>,
    pred: Vec<usize>,
    row: Vec<f64>,
}

impl LapSolver {
    /// A solver with empty buffers.
    pub fn new() -> Self {
        Self::default()
    }

    /// A solver that runs `path`'s loops.
    pub fn with_path(path: LapPath) -> Self {
        LapSolver {
            path,
            ..Self::default()
        }
    }

    /// Solves `cost` (rows x columns) like `lap.lapjv(cost, extend_cost=True, cost_limit=cost_limit)`.
    ///
    /// `cost_limit = f64::INFINITY` gives the plain rectangular problem (every row or every column matched,
    /// pairs with non-finite costs excepted). An empty matrix leaves every row and column unmatched, as the
    /// reference trackers' `linear_assignment` does.
    pub fn solve(&mut self, cost: &Matrix, cost_limit: f64, out: &mut Assignment) {
        out.clear();
        let (nr, nc) = (cost.rows(), cost.cols());
        if nr == 0 || nc == 0 {
            out.unmatched_rows.extend(0..nr);
            out.unmatched_cols.extend(0..nc);
            return;
        }
        let limited = cost_limit < f64::INFINITY;
        let n = if limited { nr + nc } else { nr.max(nc) };
        let try_sparse = self.path == LapPath::Sparse;
        // One pass for both: whether some pair is forbidden, and the largest cost (the sparse loops' common
        // value when the matrix is used as it is).
        let (any_forbidden, largest) = if try_sparse {
            cost.as_slice()
                .iter()
                .fold((false, f64::NEG_INFINITY), |(bad, m), &c| {
                    (bad | !c.is_finite(), if c > m { c } else { m })
                })
        } else {
            (any_non_finite(cost.as_slice()), f64::NAN)
        };
        let data: &[f64] = if any_forbidden {
            self.sanitize(cost, cost_limit, limited, n);
            &self.sanitized
        } else {
            cost.as_slice()
        };
        // lap pads with cost_limit / 2 (and 0 bottom-right) under a limit, with zeros without one.
        let half = if limited { cost_limit / 2.0 } else { 0.0 };
        let costs = Costs {
            c: data,
            n,
            nr,
            nc,
            pad_rd: half,
            pad_dr: half,
            pad_dd: 0.0,
        };
        let sparse = try_sparse && self.sparse.prepare(&costs, largest, any_forbidden);
        if sparse {
            self.st.run_sparse(&costs, &mut self.sparse);
        } else {
            self.st.run(&costs);
        }
        let x = &self.st.x;
        for r in 0..nr {
            let c = x[r];
            if c >= 0
                && (c as usize) < nc
                && !(any_forbidden && self.forbidden[r * nc + c as usize])
            {
                out.matches.push((r, c as usize));
            } else {
                out.unmatched_rows.push(r);
            }
        }
        let matched_col = &mut self.st.unique;
        matched_col.clear();
        matched_col.resize(nc, false);
        for &(_, c) in &out.matches {
            matched_col[c] = true;
        }
        out.unmatched_cols
            .extend((0..nc).filter(|&c| !matched_col[c]));
    }

    /// Solves a square `n x n` problem given row-major, exactly as `lap`'s `lapjv_internal`; returns `x`
    /// (column of each row) and `y` (row of each column). Costs must be finite.
    pub fn solve_square(&mut self, n: usize, cost: &[f64]) -> (&[isize], &[isize]) {
        assert_eq!(cost.len(), n * n, "square cost matrix");
        if n > 0 {
            let costs = Costs {
                c: cost,
                n,
                nr: n,
                nc: n,
                pad_rd: 0.0,
                pad_dr: 0.0,
                pad_dd: 0.0,
            };
            self.st.run(&costs);
        } else {
            self.st.x.clear();
            self.st.y.clear();
        }
        (&self.st.x[..n], &self.st.y[..n])
    }

    /// A copy of `cost` with the non-finite entries replaced by a finite cost no optimal assignment uses:
    /// above the limit (the two unmatched halves are cheaper), or, without a limit, more than any full
    /// assignment of allowed pairs. The pairs are remembered in `forbidden` and never reported.
    fn sanitize(&mut self, cost: &Matrix, cost_limit: f64, limited: bool, n: usize) {
        self.forbidden.clear();
        self.forbidden
            .extend(cost.as_slice().iter().map(|c| !c.is_finite()));
        let forbid = if limited {
            cost_limit + cost_limit.abs() + 1.0
        } else {
            let max_abs = cost
                .as_slice()
                .iter()
                .filter(|c| c.is_finite())
                .fold(0.0f64, |m, c| m.max(c.abs()));
            (max_abs + 1.0) * (n as f64 + 1.0) * 2.0
        };
        self.sanitized.clear();
        self.sanitized.extend(
            cost.as_slice()
                .iter()
                .map(|&c| if c.is_finite() { c } else { forbid }),
        );
    }
}

impl State {
    /// `lapjv_internal`: column reduction and reduction transfer, up to two rounds of augmenting row
    /// reduction, then augmentation along shortest paths for the rows still free.
    fn run(&mut self, costs: &Costs) {
        self.init(costs.n);
        let mut n_free = self.column_reduction(costs);
        let mut rounds = 0;
        // The padding runs' least reduced costs, kept from row to row and round to round until a dual in
        // them changes.
        let mut runs = RunTops::default();
        while n_free > 0 && rounds < 2 {
            n_free = self.augmenting_row_reduction(costs, n_free, &mut runs);
            rounds += 1;
        }
        if n_free > 0 {
            self.augment(costs, n_free);
        }
    }

    /// The arrays for an `n x n` problem: nothing assigned, column duals at `LARGE`.
    fn init(&mut self, n: usize) {
        self.x.clear();
        self.x.resize(n, -1);
        self.y.clear();
        self.y.resize(n, 0);
        self.v.clear();
        self.v.resize(n, LARGE);
        self.free_rows.clear();
        self.free_rows.resize(n, 0);
        self.row.clear();
        self.row.resize(n, 0.0);
    }

    /// `_ccrrt_dense`. The column minima are taken row by row with a strict `<`, so the first row holding
    /// a column's minimum wins; over a constant block only the block's first row can win, which lets the
    /// padding be handled once instead of row by row.
    fn column_reduction(&mut self, costs: &Costs) -> usize {
        let Costs { c, n, nr, nc, .. } = *costs;
        // Slices, not Vecs: keeps the pointers in registers in the hot loops.
        let (y, v) = (&mut self.y[..n], &mut self.v[..n]);
        for (i, row) in c.chunks_exact(nc).take(nr).enumerate() {
            for ((&cij, vj), yj) in row.iter().zip(v[..nc].iter_mut()).zip(y[..nc].iter_mut()) {
                if cij < *vj {
                    *vj = cij;
                    *yj = i as isize;
                }
            }
        }
        Self::pad_reduction(costs, y, v);
        let n_free = self.assign_unique(n);
        // The reduction transfer, row by row in increasing order (each row sees the duals the earlier ones
        // left). A real row matched to a real column takes the minimum over its padding columns from
        // `right`, kept until one of their duals changes.
        let (x, v) = (&self.x[..n], &mut self.v[..n]);
        let mut right: Option<f64> = None;
        for i in 0..n {
            if x[i] >= 0 && self.unique[i] {
                let j = x[i] as usize;
                let min = if i < nr && j < nc {
                    let r = *right.get_or_insert_with(|| {
                        min_of_pad_differences(costs.pad_rd, &v[nc..], LARGE)
                    });
                    costs.real_min_excluding(i, v, j, r)
                } else {
                    costs.row_min_excluding(i, v, j)
                };
                v[j] -= min;
                if j >= nc {
                    right = None;
                }
            }
        }
        n_free
    }

    /// The column minima over the padding: the columns right of the real ones and the dummy rows.
    fn pad_reduction(costs: &Costs, y: &mut [isize], v: &mut [f64]) {
        let Costs { n, nr, nc, .. } = *costs;
        for j in nc..n {
            // Real rows (first: row 0), then dummy rows (first: row nr).
            if nr > 0 && costs.pad_rd < v[j] {
                v[j] = costs.pad_rd;
                y[j] = 0;
            }
            if n > nr && costs.pad_dd < v[j] {
                v[j] = costs.pad_dd;
                y[j] = nr as isize;
            }
        }
        if n > nr {
            for j in 0..nc {
                if costs.pad_dr < v[j] {
                    v[j] = costs.pad_dr;
                    y[j] = nr as isize;
                }
            }
        }
    }

    /// Each row gets the last column whose minimum it holds (columns from the right); the others of its
    /// columns are left unassigned, and it is unique when it held one. Lists the rows without a column in
    /// `free_rows`, increasing, and returns their number.
    fn assign_unique(&mut self, n: usize) -> usize {
        let (x, y) = (&mut self.x[..n], &mut self.y[..n]);
        self.unique.clear();
        self.unique.resize(n, true);
        for j in (0..n).rev() {
            let i = y[j] as usize;
            if x[i] < 0 {
                x[i] = j as isize;
            } else {
                self.unique[i] = false;
                y[j] = -1;
            }
        }
        let mut n_free = 0;
        for i in 0..n {
            if x[i] < 0 {
                self.free_rows[n_free] = i;
                n_free += 1;
            }
        }
        n_free
    }

    /// `_carr_dense`.
    fn augmenting_row_reduction(
        &mut self,
        costs: &Costs,
        n_free: usize,
        runs: &mut RunTops,
    ) -> usize {
        let n = costs.n;
        let (x, y, v) = (&mut self.x[..n], &mut self.y[..n], &mut self.v[..n]);
        let (free_rows, row) = (&mut self.free_rows[..n], &mut self.row[..n]);
        let mut current = 0usize;
        let mut new_free = 0usize;
        let mut rr_cnt = 0usize;
        while current < n_free {
            rr_cnt += 1;
            let free_i = free_rows[current];
            current += 1;
            let (v1, j1_found, v2, j2) = row_umins(costs, free_i, v, runs, row);
            let mut j1 = j1_found;
            let mut i0 = y[j1];
            let v1_new = v[j1] - (v2 - v1);
            let v1_lowers = v1_new < v[j1];
            if rr_cnt < current * n {
                if v1_lowers {
                    v[j1] = v1_new;
                    runs.changed(j1, costs.nc);
                } else if i0 >= 0 && j2 >= 0 {
                    j1 = j2 as usize;
                    i0 = y[j1];
                }
                if i0 >= 0 {
                    if v1_lowers {
                        current -= 1;
                        free_rows[current] = i0 as usize;
                    } else {
                        free_rows[new_free] = i0 as usize;
                        new_free += 1;
                    }
                }
            } else if i0 >= 0 {
                free_rows[new_free] = i0 as usize;
                new_free += 1;
            }
            x[free_i] = j1 as isize;
            y[j1] = free_i as isize;
        }
        new_free
    }

    /// `_ca_dense`: for each free row, find the shortest augmenting path and flip it.
    ///
    /// A search whose first step finds a free column at the row's least reduced cost ends there, at the last
    /// such column (the dense search lists the columns at the minimum in increasing order from its identity
    /// start and takes the last free one), without changing a dual; that step is taken from the padding runs'
    /// minima, kept while no dual changes, and any other search runs `find_path`.
    fn augment(&mut self, costs: &Costs, n_free: usize) {
        self.augment_buffers(costs.n);
        let mut mins = RunMins::new(costs.n);
        for f in 0..n_free {
            let free_i = self.free_rows[f];
            let j = match self.first_step_free(costs, free_i, &mut mins) {
                Some(j) => {
                    self.pred[j] = free_i;
                    j
                }
                None => {
                    let (j, n_ready) = self.find_path(costs, free_i);
                    if n_ready > 0 {
                        // Duals changed.
                        mins = RunMins::new(costs.n);
                    }
                    j
                }
            };
            self.flip_path(free_i, j);
        }
    }

    /// The free column `find_path` from row `i` ends at when its first step finds one: the last free column
    /// whose reduced cost equals the row's least; `None` when no free column is at the least.
    fn first_step_free(&self, costs: &Costs, i: usize, mins: &mut RunMins) -> Option<usize> {
        let Costs { n, nr, nc, .. } = *costs;
        let (y, v) = (&self.y[..n], &self.v[..n]);
        if i >= nr {
            // Every padding row is the same row: its least reduced cost and, searching down from the top,
            // the columns known not to be free at it (none becomes free, and it holds until a dual changes).
            let m_left = *mins.left_dr.get_or_insert_with(|| {
                min_of_pad_differences(costs.pad_dr, &v[..nc], f64::INFINITY)
            });
            let m_right = *mins.right_dd.get_or_insert_with(|| {
                min_of_pad_differences(costs.pad_dd, &v[nc..], f64::INFINITY)
            });
            let mind = if m_right < m_left { m_right } else { m_left };
            let mut k = mins.pad_row_above;
            while k > 0 {
                let j = k - 1;
                let pad = if j < nc { costs.pad_dr } else { costs.pad_dd };
                if y[j] < 0 && pad - v[j] == mind {
                    // j is taken by this row's flip: nothing from j up is free at the least any more.
                    mins.pad_row_above = j;
                    return Some(j);
                }
                k = j;
            }
            mins.pad_row_above = 0;
            return None;
        }
        let real = &costs.c[i * nc..(i + 1) * nc];
        let m_real = min_of_differences(real, &v[..nc], f64::INFINITY);
        let m_right = *mins
            .right_rd
            .get_or_insert_with(|| min_of_pad_differences(costs.pad_rd, &v[nc..], f64::INFINITY));
        let mind = if m_right < m_real { m_right } else { m_real };
        if m_right == mind {
            for j in (nc..n).rev() {
                if y[j] < 0 && costs.pad_rd - v[j] == mind {
                    return Some(j);
                }
            }
        }
        if m_real == mind {
            for j in (0..nc).rev() {
                if y[j] < 0 && real[j] - v[j] == mind {
                    return Some(j);
                }
            }
        }
        None
    }

    fn augment_buffers(&mut self, n: usize) {
        self.cols.clear();
        self.cols.resize(n, 0);
        self.d.clear();
        self.d.resize(n, 0.0);
        self.pred.clear();
        self.pred.resize(n, 0);
    }

    /// Flips the path found from `free_i` to the free column `j` (through `pred`).
    fn flip_path(&mut self, free_i: usize, mut j: usize) {
        let mut i = usize::MAX;
        let mut steps = 0;
        while i != free_i {
            i = self.pred[j];
            self.y[j] = i as isize;
            let prev = self.x[i];
            self.x[i] = j as isize;
            j = prev as usize;
            steps += 1;
            debug_assert!(steps <= self.x.len(), "augmenting path longer than n");
        }
    }

    /// `find_path_dense`: one Dijkstra-like search from `start_i`; returns the free column reached and the
    /// number of columns made ready (`cols[..n_ready]`), whose duals it updates.
    // The C loops move `hi` inside `for (k = hi; k < n; k++)`; the range is meant to be fixed at entry.
    #[allow(clippy::mut_range_bound)]
    #[inline(never)]
    fn find_path(&mut self, costs: &Costs, start_i: usize) -> (usize, usize) {
        let n = costs.n;
        let (y, v) = (&self.y[..n], &mut self.v[..n]);
        let (cols, d) = (&mut self.cols[..n], &mut self.d[..n]);
        let (pred, row) = (&mut self.pred[..n], &mut self.row[..n]);
        costs.fill_row(start_i, row);
        for k in 0..n {
            cols[k] = k;
            pred[k] = start_i;
            d[k] = row[k] - v[k];
        }
        let (mut lo, mut hi) = (0usize, 0usize);
        let mut n_ready = 0usize;
        let mut final_j: Option<usize> = None;
        while final_j.is_none() {
            if lo == hi {
                // No columns left on the SCAN list: move the columns at the minimum distance to it
                // (`_find_dense`).
                n_ready = lo;
                hi = lo + 1;
                let mut mind = d[cols[lo]];
                for k in hi..n {
                    let j = cols[k];
                    if d[j] <= mind {
                        if d[j] < mind {
                            hi = lo;
                            mind = d[j];
                        }
                        cols[k] = cols[hi];
                        cols[hi] = j;
                        hi += 1;
                    }
                }
                // The last free one of them (the C loop keeps overwriting its pick).
                if let Some(&j) = cols[lo..hi].iter().rev().find(|&&j| y[j] < 0) {
                    final_j = Some(j);
                }
            }
            if final_j.is_none() {
                // `_scan_dense`: relax the TODO columns through the rows of the SCAN columns. It works on
                // copies of lo/hi and writes them back only when it returns without a free column.
                let (mut slo, mut shi) = (lo, hi);
                'scan: while slo != shi {
                    let j = cols[slo];
                    slo += 1;
                    let i = y[j] as usize;
                    let mind = d[j];
                    costs.fill_row(i, row);
                    let h = row[j] - v[j] - mind;
                    for k in shi..n {
                        let j = cols[k];
                        let cred = row[j] - v[j] - h;
                        if cred < d[j] {
                            d[j] = cred;
                            pred[j] = i;
                            if cred == mind {
                                if y[j] < 0 {
                                    final_j = Some(j);
                                    break 'scan;
                                }
                                cols[k] = cols[shi];
                                cols[shi] = j;
                                shi += 1;
                            }
                        }
                    }
                }
                if final_j.is_none() {
                    lo = slo;
                    hi = shi;
                }
            }
        }
        let mind = d[cols[lo]];
        for &j in &cols[..n_ready] {
            v[j] += d[j] - mind;
        }
        (final_j.unwrap_or(0), n_ready)
    }
}

/// Whether some entry is NaN or infinite: eight entries at a time without an early exit inside a group, so
/// that the test is vectorised.
fn any_non_finite(c: &[f64]) -> bool {
    let groups = c.chunks_exact(8);
    let rest = groups.remainder();
    for g in groups {
        if g.iter().fold(false, |bad, x| bad | !x.is_finite()) {
            return true;
        }
    }
    rest.iter().any(|x| !x.is_finite())
}

/// One-shot [`LapSolver::solve`] (allocates; trackers keep a solver instead).
pub fn linear_assignment(cost: &Matrix, cost_limit: f64) -> Assignment {
    let mut out = Assignment::default();
    LapSolver::new().solve(cost, cost_limit, &mut out);
    out
}

/// Greedy matching: repeatedly takes the cheapest remaining pair with `cost < cost_limit` (ties: the first
/// in row-major order), until none is left. Non-finite costs are never matched. Matches are reported sorted
/// by row, like [`LapSolver::solve`]. `order` is a reusable buffer.
pub fn greedy_assignment(
    cost: &Matrix,
    cost_limit: f64,
    order: &mut Vec<(f64, usize)>,
    out: &mut Assignment,
) {
    out.clear();
    let (nr, nc) = (cost.rows(), cost.cols());
    order.clear();
    order.extend(
        cost.as_slice()
            .iter()
            .enumerate()
            .filter(|(_, c)| c.is_finite() && **c < cost_limit)
            .map(|(k, &c)| (c, k)),
    );
    // Stable by index among equal costs: the sort key includes the index.
    order.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let mut row_of_col = vec![usize::MAX; nc];
    let mut col_of_row = vec![usize::MAX; nr];
    for &(_, k) in order.iter() {
        let (r, c) = (k / nc, k % nc);
        if col_of_row[r] == usize::MAX && row_of_col[c] == usize::MAX {
            col_of_row[r] = c;
            row_of_col[c] = r;
        }
    }
    for (r, &c) in col_of_row.iter().enumerate() {
        if c == usize::MAX {
            out.unmatched_rows.push(r);
        } else {
            out.matches.push((r, c));
        }
    }
    out.unmatched_cols
        .extend((0..nc).filter(|&c| row_of_col[c] == usize::MAX));
}

#[cfg(test)]
mod tests {
    use super::*;

    fn solve(rows: usize, cols: usize, data: &[f64], limit: f64) -> Assignment {
        linear_assignment(&Matrix::from_vec(rows, cols, data.to_vec()), limit)
    }

    #[test]
    fn square_by_hand() {
        // The optimum 1 + 2 + 1 = 4 uses (0,1), (1,0), (2,2).
        let a = solve(
            3,
            3,
            &[4.0, 1.0, 3.0, 2.0, 0.0, 5.0, 3.0, 2.0, 1.0],
            f64::INFINITY,
        );
        assert_eq!(a.matches, vec![(0, 1), (1, 0), (2, 2)]);
        assert!(a.unmatched_rows.is_empty() && a.unmatched_cols.is_empty());
    }

    #[test]
    fn rectangular_without_limit_matches_every_row() {
        let a = solve(2, 3, &[5.0, 1.0, 9.0, 1.0, 2.0, 9.0], f64::INFINITY);
        assert_eq!(a.matches, vec![(0, 1), (1, 0)]);
        assert_eq!(a.unmatched_cols, vec![2]);
        let b = solve(3, 1, &[3.0, 1.0, 2.0], f64::INFINITY);
        assert_eq!(b.matches, vec![(1, 0)]);
        assert_eq!(b.unmatched_rows, vec![0, 2]);
    }

    #[test]
    fn limit_leaves_expensive_pairs_unmatched() {
        // 0.95 > 0.9: unmatched; 0.2 < 0.9 matched.
        let a = solve(2, 2, &[0.95, 1.0, 1.0, 0.2], 0.9);
        assert_eq!(a.matches, vec![(1, 1)]);
        assert_eq!(a.unmatched_rows, vec![0]);
        assert_eq!(a.unmatched_cols, vec![0]);
        // The limit is on the total: (0,0) + (1,1) = 1.0 beats (0,1) + unmatched pair = 0.5 + 0.9.
        let b = solve(2, 2, &[0.5, 0.5, 0.85, 0.5], 0.9);
        assert_eq!(
            b.matched_cost(&Matrix::from_vec(2, 2, vec![0.5, 0.5, 0.85, 0.5])),
            1.0
        );
    }

    #[test]
    fn empty_and_forbidden() {
        let a = solve(0, 3, &[], 0.5);
        assert_eq!(a.unmatched_cols, vec![0, 1, 2]);
        let b = solve(2, 0, &[], f64::INFINITY);
        assert_eq!(b.unmatched_rows, vec![0, 1]);
        let inf = f64::INFINITY;
        let c = solve(2, 2, &[inf, 1.0, inf, inf], f64::INFINITY);
        assert_eq!(c.matches, vec![(0, 1)]);
        assert_eq!(c.unmatched_rows, vec![1]);
        assert_eq!(c.unmatched_cols, vec![0]);
        let d = solve(1, 1, &[f64::NAN], 10.0);
        assert!(d.matches.is_empty());
    }

    #[test]
    fn greedy_by_hand() {
        // Greedy takes 0.1 at (0,0) first, then (1,1) = 0.5; the optimum would be (0,1)+(1,0) = 0.4.
        let m = Matrix::from_vec(2, 2, vec![0.1, 0.2, 0.2, 0.5]);
        let mut out = Assignment::default();
        greedy_assignment(&m, 1.0, &mut Vec::new(), &mut out);
        assert_eq!(out.matches, vec![(0, 0), (1, 1)]);
        greedy_assignment(&m, 0.3, &mut Vec::new(), &mut out);
        assert_eq!(out.matches, vec![(0, 0)]);
        assert_eq!(out.unmatched_rows, vec![1]);
        assert_eq!(out.unmatched_cols, vec![1]);
    }
}
