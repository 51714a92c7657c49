//! Rectangular linear sum assignment with exactly the results of `scipy.optimize.linear_sum_assignment`.
//!
//! TrackEval calls scipy's solver for every frame (preprocessing, CLEAR, HOTA) and once per sequence
//! (Identity). When several assignments are optimal (ties are common: zero scores, identical boxes), *which*
//! one scipy returns changes TrackEval's counts, so kestrel cannot use just any optimal solver: this is the
//! same shortest-augmenting-path algorithm (Crouse 2016, as implemented in scipy's `rectangular_lsap.cpp`)
//! with the same column scan order, the same tie rule and the same floating-point operations, so it picks
//! the same assignment bit for bit. (`crate::assignment::LapSolver` solves a different problem — lapjv with a cost
//! limit, as SORT and ByteTrack use it — and breaks ties differently.)
//!
//! ```
//! use kestrel::assignment::lsap::Lsap;
//! let mut lsap = Lsap::new();
//! // Minimise; rows 0 and 1, columns 0..3.
//! let cost = [4.0, 1.0, 3.0,
//!             2.0, 0.0, 5.0];
//! let pairs = lsap.solve(2, 3, &cost).unwrap();
//! assert_eq!(pairs, &[(0, 1), (1, 0)]);
//! ```

/// Reusable buffers of the solver (the evaluation solves one problem per frame).
#[derive(Debug, Default, Clone)]
pub struct Lsap {
    cost: Vec<f64>,
    u: Vec<f64>,
    v: Vec<f64>,
    shortest: Vec<f64>,
    path: Vec<usize>,
    col4row: Vec<usize>,
    row4col: Vec<usize>,
    /// The rows and columns an augmenting path scanned (scipy's `SR` and `SC` as lists: the dual update
    /// touches only them, and nothing has to be cleared for the next path).
    visited_rows: Vec<usize>,
    visited_cols: Vec<usize>,
    remaining: Vec<usize>,
    order: Vec<usize>,
    out: Vec<(usize, usize)>,
}

const NONE: usize = usize::MAX;

impl Lsap {
    /// An empty solver.
    pub fn new() -> Self {
        Self::default()
    }

    /// Minimises the sum of `cost` (row-major, `rows x cols`) over assignments of `min(rows, cols)` pairs.
    ///
    /// Returns the `(row, col)` pairs sorted by row, as scipy does, or `None` when the matrix holds NaN or
    /// -inf or no finite assignment exists (scipy raises `ValueError` there).
    pub fn solve(&mut self, rows: usize, cols: usize, cost: &[f64]) -> Option<&[(usize, usize)]> {
        assert_eq!(cost.len(), rows * cols, "cost matrix size");
        self.out.clear();
        if rows == 0 || cols == 0 {
            return Some(&self.out);
        }
        // A tall matrix is transposed so that every row is assigned.
        let transpose = cols < rows;
        let (nr, nc) = if transpose {
            (cols, rows)
        } else {
            (rows, cols)
        };
        self.cost.clear();
        if transpose {
            self.cost.reserve(nr * nc);
            let t = &mut self.cost.spare_capacity_mut()[..nr * nc];
            for (i, row) in cost.chunks_exact(cols).enumerate() {
                for (j, &c) in row.iter().enumerate() {
                    t[j * rows + i].write(c);
                }
            }
            // SAFETY: the loops wrote every one of the nr * nc = rows * cols entries (each (i, j) once).
            unsafe { self.cost.set_len(nr * nc) };
        } else {
            self.cost.extend_from_slice(cost);
        }
        if self
            .cost
            .iter()
            .any(|&c| c.is_nan() || c == f64::NEG_INFINITY)
        {
            return None;
        }
        self.u.clear();
        self.u.resize(nr, 0.0);
        self.v.clear();
        self.v.resize(nc, 0.0);
        self.shortest.clear();
        self.shortest.resize(nc, f64::INFINITY);
        self.path.clear();
        self.path.resize(nc, NONE);
        self.col4row.clear();
        self.col4row.resize(nr, NONE);
        self.row4col.clear();
        self.row4col.resize(nc, NONE);

        // The smallest unassigned column (columns, once assigned, stay assigned).
        let mut first_free = 0;
        for cur_row in 0..nr {
            // A row of zeros, while no column's dual is positive, is solved without the search: what the
            // search would do, step by step. The row is unprocessed, so u = 0, and its first scan gives
            // every column `((0 + 0) - 0) - v = -v >= 0`. An unassigned column has never been on a path
            // (only the last column of a path is unassigned, and it is assigned at once), so its v is
            // still 0: the minimum is 0, reached by every unassigned column, and the scan (columns in
            // decreasing order, an equal distance taking over only at an unassigned column) ends at the
            // smallest unassigned column, which ends the path with min_val = 0. The dual update then adds
            // 0 to u of this row and subtracts 0 - 0 from v of that column: no value changes, and the
            // augmentation assigns the column to the row. What the search leaves in `shortest` and `path`
            // is never read by a later path (its first scan overwrites `shortest`, and `path` is read
            // only at columns a path reached, where it was written).
            if self.cost[cur_row * nc..(cur_row + 1) * nc]
                .iter()
                .all(|&c| c == 0.0)
                && self.v.iter().all(|&v| v <= 0.0)
            {
                while self.row4col[first_free] != NONE {
                    first_free += 1;
                }
                self.row4col[first_free] = cur_row;
                self.col4row[cur_row] = first_free;
                continue;
            }
            let (sink, min_val) = self.augmenting_path(nc, cur_row)?;
            // Dual update, scipy's operations on each entry (each entry is updated once, so the order of
            // the entries does not matter).
            self.u[cur_row] += min_val;
            for &i in &self.visited_rows {
                if i != cur_row {
                    self.u[i] += min_val - self.shortest[self.col4row[i]];
                }
            }
            for &j in &self.visited_cols {
                self.v[j] -= min_val - self.shortest[j];
            }
            // Augment along the path.
            let mut j = sink;
            loop {
                let i = self.path[j];
                self.row4col[j] = i;
                std::mem::swap(&mut self.col4row[i], &mut j);
                if i == cur_row {
                    break;
                }
            }
        }

        if transpose {
            // Original rows are our columns: report sorted by original row (std::sort on distinct keys).
            self.order.clear();
            self.order.extend(0..nr);
            let col4row = &self.col4row;
            self.order.sort_unstable_by_key(|&k| col4row[k]);
            for &k in &self.order {
                self.out.push((self.col4row[k], k));
            }
        } else {
            for i in 0..nr {
                self.out.push((i, self.col4row[i]));
            }
        }
        Some(&self.out)
    }

    /// Like [`Lsap::solve`] for the matrices of the evaluation, whose costs are `<= 0` (negated scores, 0 =
    /// cannot match): when the negative entries form a matching already (no row and no column has two),
    /// every optimal assignment contains exactly those pairs plus zero-cost ones, so the negative pairs
    /// (in row order) are returned without solving. Otherwise the full solution, as scipy's.
    ///
    /// Callers must only act on pairs with a negative cost (as TrackEval does: "actually matched" means a
    /// score above eps), which makes both answers equivalent.
    pub fn solve_sparse(
        &mut self,
        rows: usize,
        cols: usize,
        cost: &[f64],
    ) -> Option<&[(usize, usize)]> {
        assert_eq!(cost.len(), rows * cols, "cost matrix size");
        self.out.clear();
        self.order.clear();
        self.order.resize(cols, 0);
        let mut disjoint = true;
        'rows: for i in 0..rows {
            let row = &cost[i * cols..(i + 1) * cols];
            let mut found = None;
            for (j, &c) in row.iter().enumerate() {
                if c < 0.0 {
                    if found.is_some() || self.order[j] != 0 {
                        disjoint = false;
                        break 'rows;
                    }
                    found = Some(j);
                    self.order[j] = 1;
                } else if !(c == 0.0) {
                    // Positive, NaN or infinite: not the evaluation's kind of matrix.
                    disjoint = false;
                    break 'rows;
                }
            }
            if let Some(j) = found {
                self.out.push((i, j));
            }
        }
        if disjoint {
            return Some(&self.out);
        }
        self.solve(rows, cols, cost)
    }

    fn augmenting_path(&mut self, nc: usize, start_row: usize) -> Option<(usize, f64)> {
        let mut min_val = 0.0f64;
        // Filled in reverse so that a constant matrix gives the identity (scipy #11602).
        self.remaining.clear();
        self.remaining.extend((0..nc).rev());
        self.visited_rows.clear();
        self.visited_cols.clear();
        let mut i = start_row;
        // Every column is remaining in the first scan, which therefore stores each column's distance
        // outright: what the minimum with scipy's initial infinity would store, without resetting first.
        let mut first = true;
        loop {
            let mut index = NONE;
            let mut lowest = f64::INFINITY;
            // A row is scanned at most once per path: the start row is unassigned, the others are the
            // distinct rows of distinct assigned columns.
            self.visited_rows.push(i);
            let row = &self.cost[i * nc..(i + 1) * nc];
            let ui = self.u[i];
            let (v, shortest, path, row4col) = (
                &self.v[..nc],
                &mut self.shortest[..nc],
                &mut self.path[..nc],
                &self.row4col[..nc],
            );
            if first {
                first = false;
                for (it, &j) in self.remaining.iter().enumerate() {
                    // SAFETY: as below.
                    unsafe {
                        let r = min_val + *row.get_unchecked(j) - ui - *v.get_unchecked(j);
                        let s = if r < f64::INFINITY {
                            *path.get_unchecked_mut(j) = i;
                            r
                        } else {
                            f64::INFINITY
                        };
                        *shortest.get_unchecked_mut(j) = s;
                        if s < lowest || (s == lowest && *row4col.get_unchecked(j) == NONE) {
                            lowest = s;
                            index = it;
                        }
                    }
                }
            } else {
                for (it, &j) in self.remaining.iter().enumerate() {
                    // SAFETY: `remaining` only ever holds column indices `< nc`, and every slice here has length nc.
                    unsafe {
                        let r = min_val + *row.get_unchecked(j) - ui - *v.get_unchecked(j);
                        let sp = shortest.get_unchecked_mut(j);
                        if r < *sp {
                            *path.get_unchecked_mut(j) = i;
                            *sp = r;
                        }
                        let s = *sp;
                        if s < lowest || (s == lowest && *row4col.get_unchecked(j) == NONE) {
                            lowest = s;
                            index = it;
                        }
                    }
                }
            }
            min_val = lowest;
            if min_val == f64::INFINITY {
                return None;
            }
            let j = self.remaining[index];
            self.visited_cols.push(j);
            self.remaining.swap_remove(index);
            if self.row4col[j] == NONE {
                return Some((j, min_val));
            }
            i = self.row4col[j];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute(rows: usize, cols: usize, cost: &[f64]) -> f64 {
        // Minimum over all injective maps of the smaller side.
        fn rec(
            r: usize,
            rows: usize,
            cols: usize,
            used: &mut Vec<bool>,
            cost: &[f64],
            t: bool,
        ) -> f64 {
            let (n, m) = if t { (cols, rows) } else { (rows, cols) };
            if r == n {
                return 0.0;
            }
            let mut best = f64::INFINITY;
            for c in 0..m {
                if !used[c] {
                    used[c] = true;
                    let v = if t {
                        cost[c * cols + r]
                    } else {
                        cost[r * cols + c]
                    };
                    best = best.min(v + rec(r + 1, rows, cols, used, cost, t));
                    used[c] = false;
                }
            }
            best
        }
        let t = cols < rows;
        let m = if t { rows } else { cols };
        rec(0, rows, cols, &mut vec![false; m], cost, t)
    }

    #[test]
    fn optimal_on_small_random_matrices() {
        let mut lsap = Lsap::new();
        let mut seed = 12345u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 33) as f64 / (1u64 << 31) as f64
        };
        for _ in 0..300 {
            let rows = 1 + (next() * 5.0) as usize;
            let cols = 1 + (next() * 5.0) as usize;
            let cost: Vec<f64> = (0..rows * cols).map(|_| (next() * 4.0).floor()).collect();
            let pairs = lsap.solve(rows, cols, &cost).unwrap().to_vec();
            assert_eq!(pairs.len(), rows.min(cols));
            let total: f64 = pairs.iter().map(|&(r, c)| cost[r * cols + c]).sum();
            assert_eq!(total, brute(rows, cols, &cost));
            assert!(pairs.windows(2).all(|w| w[0].0 < w[1].0));
        }
    }

    #[test]
    fn sparse_fast_path_agrees_on_the_negative_pairs() {
        let mut lsap = Lsap::new();
        let mut seed = 99u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 33) as f64 / (1u64 << 31) as f64
        };
        for _ in 0..500 {
            let rows = 1 + (next() * 6.0) as usize;
            let cols = 1 + (next() * 6.0) as usize;
            let cost: Vec<f64> = (0..rows * cols)
                .map(|_| if next() < 0.25 { -(next() + 0.1) } else { -0.0 })
                .collect();
            let full: Vec<(usize, usize)> = lsap
                .solve(rows, cols, &cost)
                .unwrap()
                .iter()
                .copied()
                .filter(|&(r, c)| cost[r * cols + c] < 0.0)
                .collect();
            let sparse: Vec<(usize, usize)> = lsap
                .solve_sparse(rows, cols, &cost)
                .unwrap()
                .iter()
                .copied()
                .filter(|&(r, c)| cost[r * cols + c] < 0.0)
                .collect();
            assert_eq!(full, sparse);
        }
    }

    #[test]
    fn scipy_tie_breaking() {
        // Values printed by scipy 1.17.1 `linear_sum_assignment`.
        let mut lsap = Lsap::new();
        // Constant matrix -> identity.
        assert_eq!(
            lsap.solve(3, 3, &[0.0; 9]).unwrap(),
            &[(0, 0), (1, 1), (2, 2)]
        );
        // Wide constant matrix.
        assert_eq!(lsap.solve(2, 4, &[1.0; 8]).unwrap(), &[(0, 0), (1, 1)]);
        // Tall constant matrix (transposed internally).
        assert_eq!(lsap.solve(4, 2, &[1.0; 8]).unwrap(), &[(0, 0), (1, 1)]);
        assert!(lsap.solve(1, 2, &[f64::NAN, 0.0]).is_none());
        assert!(lsap.solve(1, 1, &[f64::INFINITY]).is_none());
    }
}
