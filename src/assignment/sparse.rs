//! [`super::LapSolver`]'s Jonker-Volgenant steps on a matrix that is one value almost everywhere (IoU costs in
//! a crowd: `1 - 0` for every pair of boxes that do not overlap), step for step the same as the dense loops,
//! without reading whole rows.
//!
//! Every row of the extended matrix is a few runs of one constant (the common value between the row's other
//! entries, the padding blocks) and those other entries. What the dense steps read from a row is a minimum of
//! `cost(i, k) - v[k]` over its columns, with the first column reaching it, or (`find_path` ending at once)
//! the last free column reaching it. Over a run of constant `p`, `p - v[k]` is smallest where `v[k]` is
//! largest: rounding is monotone, so the run's minimum is exactly `p - max v` as floating point computes it,
//! and the columns reaching it are those with `p - v[k] <= ` that minimum, found by descending a max-tree of
//! the column duals (and one of the free columns' duals). The values compared are the very values the dense
//! loops compute, so every comparison, tie included, goes the same way; where `find_path` needs more than its
//! first step (the minimum holds no free column), the dense search runs on rows materialised from the
//! matrix, and the trees take its dual updates. The result is the dense solver's, which the tests check on
//! thousands of tie-heavy matrices, and the reference trackers' tests row for row.

use super::{Costs, LARGE, State};

/// A max-tree over one value per column (`-inf` for none), for the runs' minima.
#[derive(Debug, Clone, Default)]
struct MaxTree {
    size: usize,
    t: Vec<f64>,
}

#[inline]
fn max(a: f64, b: f64) -> f64 {
    if a > b { a } else { b }
}

impl MaxTree {
    fn build(&mut self, n: usize, value: impl Fn(usize) -> f64) {
        self.size = n.next_power_of_two().max(1);
        self.t.clear();
        self.t.resize(2 * self.size, f64::NEG_INFINITY);
        for k in 0..n {
            self.t[self.size + k] = value(k);
        }
        for p in (1..self.size).rev() {
            self.t[p] = max(self.t[2 * p], self.t[2 * p + 1]);
        }
    }

    fn set(&mut self, k: usize, x: f64) {
        let mut p = self.size + k;
        self.t[p] = x;
        while p > 1 {
            p /= 2;
            let m = max(self.t[2 * p], self.t[2 * p + 1]);
            if m.to_bits() == self.t[p].to_bits() {
                // The ancestors' maxima are unchanged too.
                break;
            }
            self.t[p] = m;
        }
    }

    /// The largest value in `[a, b)` (`a < b`).
    fn range_max(&self, a: usize, b: usize) -> f64 {
        let (mut l, mut r) = (a + self.size, b + self.size);
        let mut m = f64::NEG_INFINITY;
        while l < r {
            if l & 1 == 1 {
                m = max(m, self.t[l]);
                l += 1;
            }
            if r & 1 == 1 {
                r -= 1;
                m = max(m, self.t[r]);
            }
            l /= 2;
            r /= 2;
        }
        m
    }

    /// The first (`last` false) or last column `k` of `[a, b)` with `pad - value(k) <= m`. A node whose
    /// largest value fails the test holds no such column (monotone rounding), one that passes holds one; the
    /// search climbs from the range's end and descends into the first node that passes (AtCoder's
    /// `max_right` / `min_left`).
    fn find(&self, a: usize, b: usize, pad: f64, m: f64, last: bool) -> Option<usize> {
        if a >= b {
            return None;
        }
        let ok = |p: usize| pad - self.t[p] <= m;
        let size = self.size;
        if !last {
            let mut l = a + size;
            loop {
                while l % 2 == 0 {
                    l /= 2;
                }
                if ok(l) {
                    while l < size {
                        l *= 2;
                        if !ok(l) {
                            l += 1;
                        }
                    }
                    let k = l - size;
                    return (k < b).then_some(k);
                }
                l += 1;
                if l & l.wrapping_neg() == l {
                    return None;
                }
            }
        } else {
            let mut r = b + size;
            loop {
                r -= 1;
                while r > 1 && r % 2 == 1 {
                    r /= 2;
                }
                if ok(r) {
                    while r < size {
                        r = 2 * r + 1;
                        if !ok(r) {
                            r -= 1;
                        }
                    }
                    let k = r - size;
                    return (k >= a).then_some(k);
                }
                if r & r.wrapping_neg() == r {
                    return None;
                }
            }
        }
    }
}

/// A piece of a row: a run of columns `[a, b)` all costing `pad`, or one column `k` costing `c`.
#[derive(Debug, Clone, Copy)]
enum Piece {
    Run { a: usize, b: usize, pad: f64 },
    One { k: usize, c: f64 },
}

/// The matrix's entries that differ from its common value, by row, and the trees over the column duals.
#[derive(Debug, Clone, Default)]
pub(super) struct Sparse {
    common: f64,
    start: Vec<usize>,
    col: Vec<usize>,
    val: Vec<f64>,
    /// Max-tree of `v`.
    all: MaxTree,
    /// Max-tree of `v` over the free columns (`y < 0`), `-inf` elsewhere.
    free: MaxTree,
    pieces: Vec<Piece>,
    /// Column reduction: the first row whose entry in the column is the common value.
    first_common: Vec<usize>,
}

impl Sparse {
    /// Indexes the real block of `costs`; false (use the dense loops) when it is empty. `largest` is the
    /// largest entry of the caller's matrix, which is `costs`' block unless `sanitized` (then it is found
    /// again).
    pub(super) fn prepare(&mut self, costs: &Costs, largest: f64, sanitized: bool) -> bool {
        let (nr, nc) = (costs.nr, costs.nc);
        if nr == 0 || nc == 0 {
            return false;
        }
        let c = &costs.c[..nr * nc];
        // The common value of IoU costs in a crowd is their largest, 1 - 0.
        let common = if sanitized {
            c.iter().copied().fold(f64::NEG_INFINITY, max)
        } else {
            largest
        };
        let bits = common.to_bits();
        self.common = common;
        self.start.clear();
        self.col.clear();
        self.val.clear();
        self.start.push(0);
        for row in c.chunks_exact(nc) {
            for (k, &x) in row.iter().enumerate() {
                if x.to_bits() != bits {
                    self.col.push(k);
                    self.val.push(x);
                }
            }
            self.start.push(self.col.len());
        }
        true
    }

    /// Row `i`'s pieces in increasing column order, column `skip` left out, into `self.pieces`.
    fn collect(&mut self, costs: &Costs, i: usize, skip: usize) {
        let (n, nc) = (costs.n, costs.nc);
        let pieces = &mut self.pieces;
        pieces.clear();
        let run = |a: usize, b: usize, pad: f64, pieces: &mut Vec<Piece>| {
            if skip >= a && skip < b {
                if a < skip {
                    pieces.push(Piece::Run { a, b: skip, pad });
                }
                if skip + 1 < b {
                    pieces.push(Piece::Run {
                        a: skip + 1,
                        b,
                        pad,
                    });
                }
            } else if a < b {
                pieces.push(Piece::Run { a, b, pad });
            }
        };
        if i < costs.nr {
            let mut a = 0;
            for e in self.start[i]..self.start[i + 1] {
                let k = self.col[e];
                run(a, k, self.common, pieces);
                if k != skip {
                    pieces.push(Piece::One { k, c: self.val[e] });
                }
                a = k + 1;
            }
            run(a, nc, self.common, pieces);
            run(nc, n, costs.pad_rd, pieces);
        } else {
            run(0, nc, costs.pad_dr, pieces);
            run(nc, n, costs.pad_dd, pieces);
        }
    }

    /// `min_k cost(i, k) - v[k]` over the columns but `skip` (`usize::MAX`: none), and the first column
    /// reaching it; `None` when no column is left.
    fn row_min(&mut self, costs: &Costs, v: &[f64], i: usize, skip: usize) -> Option<(f64, usize)> {
        self.collect(costs, i, skip);
        let mut best: Option<(f64, Piece)> = None;
        for &p in &self.pieces {
            let m = match p {
                Piece::Run { a, b, pad } => pad - self.all.range_max(a, b),
                Piece::One { k, c } => c - v[k],
            };
            if best.is_none_or(|(bm, _)| m < bm) {
                best = Some((m, p));
            }
        }
        let (m, p) = best?;
        let k = match p {
            Piece::Run { a, b, pad } => self.all.find(a, b, pad, m, false).unwrap_or(a),
            Piece::One { k, .. } => k,
        };
        Some((m, k))
    }

    /// ARR's two minima of row `i`: [`Sparse::row_min`] over all columns, `(u1, j1)`, and over the others,
    /// `(u2, j2)` (`None` for a single column), from one pass over the row's pieces.
    fn row_two_min(
        &mut self,
        costs: &Costs,
        v: &[f64],
        i: usize,
    ) -> ((f64, usize), Option<(f64, usize)>) {
        self.collect(costs, i, usize::MAX);
        let piece_min = |p: &Piece| match *p {
            Piece::Run { a, b, pad } => pad - self.all.range_max(a, b),
            Piece::One { k, c } => c - v[k],
        };
        let mut best: Option<(f64, usize)> = None;
        for (q, p) in self.pieces.iter().enumerate() {
            let m = piece_min(p);
            if best.is_none_or(|(bm, _)| m < bm) {
                best = Some((m, q));
            }
        }
        let (m1, q1) = best.expect("a row of a non-empty matrix");
        let j1 = match self.pieces[q1] {
            Piece::Run { a, b, pad } => self.all.find(a, b, pad, m1, false).unwrap_or(a),
            Piece::One { k, .. } => k,
        };
        // The other columns in increasing order: the pieces before q1, q1's run left and right of j1, the
        // pieces after; each candidate's minimum, the first of the least.
        let mut second: Option<(f64, Piece)> = None;
        let offer = |m: f64, p: Piece, second: &mut Option<(f64, Piece)>| {
            if second.is_none_or(|(sm, _)| m < sm) {
                *second = Some((m, p));
            }
        };
        for (q, p) in self.pieces.iter().enumerate() {
            if q != q1 {
                offer(piece_min(p), *p, &mut second);
            } else if let Piece::Run { a, b, pad } = *p {
                for (lo, hi) in [(a, j1), (j1 + 1, b)] {
                    if lo < hi {
                        let r = Piece::Run { a: lo, b: hi, pad };
                        offer(piece_min(&r), r, &mut second);
                    }
                }
            }
        }
        let second = second.map(|(m, p)| {
            let k = match p {
                Piece::Run { a, b, pad } => self.all.find(a, b, pad, m, false).unwrap_or(a),
                Piece::One { k, .. } => k,
            };
            (m, k)
        });
        ((m1, j1), second)
    }

    /// The last free column of row `i` with `cost(i, k) - v[k] <= m`.
    fn last_free_at_most(
        &mut self,
        costs: &Costs,
        v: &[f64],
        y: &[isize],
        i: usize,
        m: f64,
    ) -> Option<usize> {
        self.collect(costs, i, usize::MAX);
        for &p in self.pieces.iter().rev() {
            let found = match p {
                Piece::Run { a, b, pad } => self.free.find(a, b, pad, m, true),
                Piece::One { k, c } => (y[k] < 0 && c - v[k] <= m).then_some(k),
            };
            if found.is_some() {
                return found;
            }
        }
        None
    }

    fn build_trees(&mut self, v: &[f64], y: &[isize]) {
        let n = v.len();
        self.all.build(n, |k| v[k]);
        self.free
            .build(n, |k| if y[k] < 0 { v[k] } else { f64::NEG_INFINITY });
    }

    /// `v[k] = x`, in the trees too.
    fn set_v(&mut self, v: &mut [f64], y: &[isize], k: usize, x: f64) {
        v[k] = x;
        self.sync(y, k, x);
    }

    /// The trees after `v[k]` became `x`.
    fn sync(&mut self, y: &[isize], k: usize, x: f64) {
        self.all.set(k, x);
        if y[k] < 0 {
            self.free.set(k, x);
        }
    }

    /// Column `k` is no longer free.
    fn taken(&mut self, k: usize) {
        self.free.set(k, f64::NEG_INFINITY);
    }
}

impl State {
    /// [`State::run`] through `sp` (prepared on `costs`).
    pub(super) fn run_sparse(&mut self, costs: &Costs, sp: &mut Sparse) {
        self.init(costs.n);
        let mut n_free = self.column_reduction_sparse(costs, sp);
        let mut rounds = 0;
        while n_free > 0 && rounds < 2 {
            n_free = self.augmenting_row_reduction_sparse(costs, sp, n_free);
            rounds += 1;
        }
        if n_free > 0 {
            self.augment_sparse(costs, sp, n_free);
        }
    }

    /// [`State::column_reduction`]: the real columns' minima from the entries that differ from the common
    /// value and, where a column has one, the first row holding the common value (rows in order, strict `<`:
    /// the first row reaching the minimum wins); then the same padding, uniqueness and reduction transfer.
    #[inline(never)]
    fn column_reduction_sparse(&mut self, costs: &Costs, sp: &mut Sparse) -> usize {
        let Costs { n, nr, nc, .. } = *costs;
        let (y, v) = (&mut self.y[..n], &mut self.v[..n]);
        sp.first_common.clear();
        sp.first_common.resize(nc, 0);
        for i in 0..nr {
            for e in sp.start[i]..sp.start[i + 1] {
                let (j, c) = (sp.col[e], sp.val[e]);
                if c < v[j] {
                    v[j] = c;
                    y[j] = i as isize;
                }
                if sp.first_common[j] == i {
                    sp.first_common[j] = i + 1;
                }
            }
        }
        for j in 0..nc {
            let r0 = sp.first_common[j];
            if r0 < nr && (sp.common < v[j] || (sp.common == v[j] && (r0 as isize) < y[j])) {
                v[j] = sp.common;
                y[j] = r0 as isize;
            }
        }
        Self::pad_reduction(costs, y, v);
        let n_free = self.assign_unique(n);
        let (x, y, v) = (&self.x[..n], &self.y[..n], &mut self.v[..n]);
        sp.build_trees(v, y);
        for i in 0..n {
            if x[i] >= 0 && self.unique[i] {
                let j = x[i] as usize;
                let min = match sp.row_min(costs, v, i, j) {
                    Some((m, _)) if m < LARGE => m,
                    _ => LARGE,
                };
                sp.set_v(v, y, j, v[j] - min);
            }
        }
        n_free
    }

    /// [`State::augmenting_row_reduction`] with each row's two smallest reduced costs from `sp`.
    #[inline(never)]
    fn augmenting_row_reduction_sparse(
        &mut self,
        costs: &Costs,
        sp: &mut Sparse,
        n_free: usize,
    ) -> usize {
        let n = costs.n;
        let (x, y, v) = (&mut self.x[..n], &mut self.y[..n], &mut self.v[..n]);
        let free_rows = &mut self.free_rows[..n];
        let mut current = 0usize;
        let mut new_free = 0usize;
        let mut rr_cnt = 0usize;
        while current < n_free {
            rr_cnt += 1;
            let free_i = free_rows[current];
            current += 1;
            // The dense scan: j1 the first column of the least reduced cost u1; u2 the least over the other
            // columns, j2 the first reaching it, except that from column 0 on, a u2 that never drops below
            // LARGE leaves j2 unset (the scan's running u2 starts at LARGE and is replaced only by less,
            // unless the minimum moves, which hands it the old minimum whatever it is).
            let ((v1, mut j1), other) = sp.row_two_min(costs, v, free_i);
            let (v2, j2) = match other {
                Some((m, k)) if j1 > 0 || m < LARGE => (m, k as isize),
                _ => (LARGE, -1),
            };
            let mut i0 = y[j1];
            let v1_new = v[j1] - (v2 - v1);
            let v1_lowers = v1_new < v[j1];
            if rr_cnt < current * n {
                if v1_lowers {
                    sp.set_v(v, y, j1, v1_new);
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
            sp.taken(j1);
        }
        new_free
    }

    /// [`State::augment`]: a path whose first step finds a free column at the least reduced cost is that
    /// column (the dense search takes the last free one among the columns at the minimum, which it lists in
    /// increasing order from an identity start); any other runs the dense search.
    #[inline(never)]
    fn augment_sparse(&mut self, costs: &Costs, sp: &mut Sparse, n_free: usize) {
        let n = costs.n;
        self.augment_buffers(n);
        for f in 0..n_free {
            let free_i = self.free_rows[f];
            let (v, y) = (&self.v[..n], &self.y[..n]);
            let quick = sp
                .row_min(costs, v, free_i, usize::MAX)
                .and_then(|(m, _)| sp.last_free_at_most(costs, v, y, free_i, m));
            let end = match quick {
                Some(j) => {
                    self.pred[j] = free_i;
                    j
                }
                None => {
                    let (j, n_ready) = self.find_path(costs, free_i);
                    for &k in &self.cols[..n_ready] {
                        sp.sync(&self.y, k, self.v[k]);
                    }
                    j
                }
            };
            self.flip_path(free_i, end);
            sp.taken(end);
        }
    }
}
