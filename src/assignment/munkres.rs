//! The Hungarian (Munkres) algorithm with exactly the choices of scikit-learn 0.19.2's
//! `sklearn.utils.linear_assignment_.linear_assignment`, the solver StrongSORT pins.
//!
//! When several assignments are optimal, which one a solver returns decides which detection a track gets
//! and, through the order of the unmatched detections, which new track receives which id. StrongSORT's
//! reference outputs depend on it (`reference/README.md`, `strongsort_original`: with SciPy's solver two ids
//! of vtest795 swap), so this is the same algorithm as that file, state for state:
//!
//! * a matrix with more rows than columns is transposed first, so that every row is assigned;
//! * step 1 subtracts each row's minimum and stars zeros in row-major order where neither the row nor the
//!   column holds a star yet;
//! * step 4 primes the first uncovered zero in row-major order (`np.argmax` of the uncovered-zero mask),
//!   step 5 walks the alternating path from it (the first star of a column, the first prime of a row),
//!   step 6 adds the smallest uncovered value to the covered rows and then subtracts it from the uncovered
//!   columns, in that order (so a covered row's uncovered entry becomes `(c + m) - m`, as in NumPy);
//! * the result is the starred cells, as `(row, col)` of the input, sorted (`indices.sort()`).
//!
//! Zeros are tested exactly (`== 0`), as there. It minimises; every pair of the smaller side is matched
//! (no cost limit: StrongSORT applies its threshold afterwards). It is O(n^2 m) per augmentation, meant
//! for a tracker's few rows and columns per frame.
//!
//! ```
//! use kestrel::assignment::munkres::Munkres;
//! let mut m = Munkres::new();
//! // Two optimal assignments cost 2: {(0,0),(1,1)} and {(0,1),(1,0)}; scikit-learn 0.19.2 stars (0,0)
//! // first (row-major) and keeps it.
//! assert_eq!(m.solve(2, 2, &[1.0, 1.0, 1.0, 1.0]).unwrap(), &[(0, 0), (1, 1)]);
//! assert_eq!(m.solve(3, 2, &[5.0, 1.0, 1.0, 5.0, 0.0, 0.0]).unwrap(), &[(0, 1), (2, 0)]);
//! ```

/// Reusable buffers of the solver.
#[derive(Debug, Default, Clone)]
pub struct Munkres {
    c: Vec<f64>,
    marked: Vec<u8>,
    row_uncovered: Vec<bool>,
    col_uncovered: Vec<bool>,
    path: Vec<(usize, usize)>,
    out: Vec<(usize, usize)>,
}

const STAR: u8 = 1;
const PRIME: u8 = 2;

enum Step {
    Three,
    Four,
    Five(usize, usize),
    Six,
    Done,
}

impl Munkres {
    /// An empty solver.
    pub fn new() -> Self {
        Self::default()
    }

    /// Minimises the sum of `cost` (row-major, `rows x cols`) over assignments of `min(rows, cols)`
    /// pairs; returns the `(row, col)` pairs sorted, or `None` when a cost is not finite (the Python
    /// original does not terminate or returns garbage there).
    pub fn solve(&mut self, rows: usize, cols: usize, cost: &[f64]) -> Option<&[(usize, usize)]> {
        assert_eq!(cost.len(), rows * cols, "cost matrix size");
        self.out.clear();
        if rows == 0 || cols == 0 {
            return Some(&self.out);
        }
        if cost.iter().any(|c| !c.is_finite()) {
            return None;
        }
        let transposed = cols < rows;
        let (n, m) = if transposed {
            (cols, rows)
        } else {
            (rows, cols)
        };
        self.c.clear();
        if transposed {
            for j in 0..cols {
                self.c.extend((0..rows).map(|i| cost[i * cols + j]));
            }
        } else {
            self.c.extend_from_slice(cost);
        }
        self.marked.clear();
        self.marked.resize(n * m, 0);
        self.row_uncovered.clear();
        self.row_uncovered.resize(n, true);
        self.col_uncovered.clear();
        self.col_uncovered.resize(m, true);

        self.step1(n, m);
        let mut step = Step::Three;
        loop {
            step = match step {
                Step::Three => self.step3(n, m),
                Step::Four => self.step4(n, m),
                Step::Five(r, c) => self.step5(n, m, r, c),
                Step::Six => self.step6(n, m),
                Step::Done => break,
            };
        }
        for i in 0..n {
            for j in 0..m {
                if self.marked[i * m + j] == STAR {
                    self.out.push(if transposed { (j, i) } else { (i, j) });
                }
            }
        }
        self.out.sort_unstable();
        Some(&self.out)
    }

    fn clear_covers(&mut self) {
        self.row_uncovered.fill(true);
        self.col_uncovered.fill(true);
    }

    /// Row reduction, then a star on each zero whose row and column have none yet (row-major).
    fn step1(&mut self, n: usize, m: usize) {
        for i in 0..n {
            let row = &mut self.c[i * m..(i + 1) * m];
            let min = row.iter().copied().fold(f64::INFINITY, f64::min);
            for v in row.iter_mut() {
                *v -= min;
            }
        }
        for i in 0..n {
            for j in 0..m {
                if self.c[i * m + j] == 0.0 && self.col_uncovered[j] && self.row_uncovered[i] {
                    self.marked[i * m + j] = STAR;
                    self.col_uncovered[j] = false;
                    self.row_uncovered[i] = false;
                }
            }
        }
        self.clear_covers();
    }

    /// Covers every column holding a star; done when every row has one.
    fn step3(&mut self, n: usize, m: usize) -> Step {
        let mut stars = 0;
        for i in 0..n {
            for j in 0..m {
                if self.marked[i * m + j] == STAR {
                    self.col_uncovered[j] = false;
                    stars += 1;
                }
            }
        }
        if stars < n { Step::Four } else { Step::Done }
    }

    /// Primes uncovered zeros (the first in row-major order each time) until one has no star in its
    /// row (go to step 5 from it) or none is left (step 6).
    fn step4(&mut self, n: usize, m: usize) -> Step {
        loop {
            let mut found = None;
            'scan: for i in 0..n {
                if !self.row_uncovered[i] {
                    continue;
                }
                for j in 0..m {
                    if self.col_uncovered[j] && self.c[i * m + j] == 0.0 {
                        found = Some((i, j));
                        break 'scan;
                    }
                }
            }
            let Some((row, col)) = found else {
                return Step::Six;
            };
            self.marked[row * m + col] = PRIME;
            match (0..m).find(|&j| self.marked[row * m + j] == STAR) {
                None => return Step::Five(row, col),
                Some(star_col) => {
                    self.row_uncovered[row] = false;
                    self.col_uncovered[star_col] = true;
                }
            }
        }
    }

    /// Flips the stars and primes along the alternating path from the prime at `(r0, c0)`.
    fn step5(&mut self, n: usize, m: usize, r0: usize, c0: usize) -> Step {
        self.path.clear();
        self.path.push((r0, c0));
        loop {
            let col = self.path[self.path.len() - 1].1;
            let Some(row) = (0..n).find(|&i| self.marked[i * m + col] == STAR) else {
                break;
            };
            self.path.push((row, col));
            // Every starred zero on the path has a prime in its row (step 4 covered the row for it).
            let prime_col = (0..m)
                .find(|&j| self.marked[row * m + j] == PRIME)
                .expect("a primed zero in the row of a starred zero on the path");
            self.path.push((row, prime_col));
        }
        for &(i, j) in &self.path {
            let cell = &mut self.marked[i * m + j];
            *cell = if *cell == STAR { 0 } else { STAR };
        }
        self.clear_covers();
        for cell in &mut self.marked {
            if *cell == PRIME {
                *cell = 0;
            }
        }
        Step::Three
    }

    /// Adds the smallest uncovered value to every covered row, then subtracts it from every uncovered
    /// column.
    fn step6(&mut self, n: usize, m: usize) -> Step {
        if self.row_uncovered.iter().any(|&u| u) && self.col_uncovered.iter().any(|&u| u) {
            let mut minval = f64::INFINITY;
            for i in (0..n).filter(|&i| self.row_uncovered[i]) {
                for j in (0..m).filter(|&j| self.col_uncovered[j]) {
                    minval = minval.min(self.c[i * m + j]);
                }
            }
            for i in (0..n).filter(|&i| !self.row_uncovered[i]) {
                for v in &mut self.c[i * m..(i + 1) * m] {
                    *v += minval;
                }
            }
            for i in 0..n {
                for j in (0..m).filter(|&j| self.col_uncovered[j]) {
                    self.c[i * m + j] -= minval;
                }
            }
        }
        Step::Four
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every permutation's cost, for the minimum.
    fn brute_min(rows: usize, cols: usize, cost: &[f64]) -> f64 {
        fn rec(r: usize, rows: usize, cols: usize, cost: &[f64], used: &mut Vec<bool>) -> f64 {
            if r == rows {
                return 0.0;
            }
            let mut best = f64::INFINITY;
            for j in 0..cols {
                if !used[j] {
                    used[j] = true;
                    best = best.min(cost[r * cols + j] + rec(r + 1, rows, cols, cost, used));
                    used[j] = false;
                }
            }
            best
        }
        if rows <= cols {
            rec(0, rows, cols, cost, &mut vec![false; cols])
        } else {
            let t: Vec<f64> = (0..cols)
                .flat_map(|j| (0..rows).map(move |i| cost[i * cols + j]))
                .collect();
            rec(0, cols, rows, &t, &mut vec![false; rows])
        }
    }

    #[test]
    fn optimal_on_small_integer_matrices_with_ties() {
        let mut seed = 7u64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        let mut m = Munkres::new();
        for _ in 0..2000 {
            let rows = 1 + (next() % 5) as usize;
            let cols = 1 + (next() % 5) as usize;
            let cost: Vec<f64> = (0..rows * cols).map(|_| (next() % 4) as f64).collect();
            let pairs = m.solve(rows, cols, &cost).unwrap().to_vec();
            assert_eq!(pairs.len(), rows.min(cols));
            let total: f64 = pairs.iter().map(|&(i, j)| cost[i * cols + j]).sum();
            assert_eq!(
                total,
                brute_min(rows, cols, &cost),
                "{rows}x{cols} {cost:?}"
            );
            let mut rs: Vec<_> = pairs.iter().map(|p| p.0).collect();
            let mut cs: Vec<_> = pairs.iter().map(|p| p.1).collect();
            rs.dedup();
            cs.sort_unstable();
            cs.dedup();
            assert_eq!((rs.len(), cs.len()), (pairs.len(), pairs.len()));
        }
        assert!(m.solve(1, 2, &[0.0, f64::NAN]).is_none());
        assert_eq!(m.solve(0, 3, &[]).unwrap(), &[]);
    }
}
