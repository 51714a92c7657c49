//! Appearance pieces shared by the trackers that compare re-identification features: L2 normalisation,
//! cosine distances (one pair, or a matrix of track features against detection embeddings), the
//! per-track nearest-neighbour [`Gallery`] with its budget, and the exponential moving average of a track's
//! feature ([`ema_update`]). DeepSORT, StrongSORT and BoT-SORT all take them from here; BoT-SORT's SciPy
//! cosine of vectors that are not quite unit is [`cosine_distance_with_norms`].
//!
//! The originals compute these with NumPy, DeepSORT on float32 arrays (its `Detection` casts features to
//! float32) and StrongSORT / BoT-SORT on float64 ones. [`Precision`] names which: with
//! [`Precision::F32`] a vector is normalised as NumPy normalises a float32 row (squares rounded to f32,
//! NumPy's pairwise sum in f32, the square root and the division in f32) and a distance is `1 - dot`
//! rounded to f32; with [`Precision::F64`] everything is f64. Dot products are accumulated in f64 in both
//! cases (a BLAS `sgemm` sums in an order that depends on the CPU; the f64 sum rounded once is the closest
//! value to any of them). Normalised vectors are held as `f64` either way (an f32-normalised vector's values
//! are f32 values, held exactly).
//!
//! Speed without giving that up: [`Gallery::nearest_each`] (DeepSORT's nearest-neighbour search, most of
//! its time) first computes every sample's dot products in f32 with fused multiply-adds, with a proven
//! bound on their error (`fast_error_bound`, proved where it is defined), and computes the f64 dot only for the samples that the
//! bound cannot rule out as the nearest: the same distances, bit for bit, for a fraction of the work.
//!
//! ```
//! use kestrel::trackers::appearance::{Gallery, Precision, cosine_distance, normalized};
//! let a = normalized(&[3.0, 4.0], Precision::F64);
//! assert_eq!(a, [0.6, 0.8]);
//! let b = normalized(&[4.0, 3.0], Precision::F64);
//! assert!((cosine_distance(&a, &b, Precision::F64) - (1.0 - 0.96)).abs() < 1e-15);
//! // A gallery of at most two samples: the oldest is dropped, the nearest sample decides.
//! let mut g = Gallery::new(Some(2));
//! g.push(a.clone());
//! g.push(b.clone());
//! g.push(normalized(&[0.0, 1.0], Precision::F64));
//! assert_eq!(g.len(), 2);
//! assert!((g.nearest(&b, Precision::F64)).abs() < 1e-15);
//! assert!((g.nearest(&a, Precision::F64) - 0.04).abs() < 1e-15);
//! ```

use crate::geometry::Matrix;
use std::collections::VecDeque;

/// The floating-point type the original does its appearance arithmetic in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Precision {
    /// NumPy float32 (DeepSORT).
    F32,
    /// NumPy float64 (StrongSORT, BoT-SORT).
    F64,
}

/// `v / ||v||` in `precision` (see the module documentation). A zero vector stays zero (NumPy would give
/// NaN; no detector output is exactly zero, and a NaN distance would poison the assignment).
pub fn normalized(v: &[f32], precision: Precision) -> Vec<f64> {
    match precision {
        Precision::F32 => normalized_f32(v).iter().map(|&x| f64::from(x)).collect(),
        Precision::F64 => normalized_f64(&v.iter().map(|&x| x as f64).collect::<Vec<_>>()),
    }
}

/// [`normalized`] as a [`Query`]; with [`Precision::F32`] the f32 values are the query's f32 values as
/// they are (no rounding back and no check needed).
pub fn normalized_query(v: &[f32], precision: Precision) -> Query {
    match precision {
        Precision::F32 => {
            let narrow = normalized_f32(v);
            let values: Vec<f64> = narrow.iter().map(|&x| f64::from(x)).collect();
            let norm = norm_bound(&values);
            Query {
                values,
                narrow,
                narrow_exact: true,
                norm,
            }
        }
        Precision::F64 => Query::new(normalized(v, precision)),
    }
}

/// NumPy's float32 `v / np.linalg.norm(v)`: squares rounded to f32, NumPy's pairwise sum in f32, the square
/// root and the division in f32; a zero vector stays zero.
fn normalized_f32(v: &[f32]) -> Vec<f32> {
    // (A zeroed stack buffer for the squares costs more than this allocation.)
    let squares: Vec<f32> = v.iter().map(|&x| x * x).collect();
    let norm = crate::numeric::pairwise_sum(&squares).sqrt();
    if norm > 0.0 {
        v.iter().map(|&x| x / norm).collect()
    } else {
        vec![0.0; v.len()]
    }
}

/// `v / ||v||` in f64; a zero vector stays zero.
pub fn normalized_f64(v: &[f64]) -> Vec<f64> {
    let mut u = v.to_vec();
    normalize(&mut u);
    u
}

/// `v /= ||v||` in place, in f64 (NumPy's `feat /= np.linalg.norm(feat)`); a zero vector stays zero.
#[inline]
pub fn normalize(v: &mut [f64]) {
    let norm = dot(v, v).sqrt();
    if norm > 0.0 {
        for x in v.iter_mut() {
            *x /= norm;
        }
    }
}

/// The dot product, accumulated in f64.
#[inline]
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    dot_lanes(a, b)
}

/// `$name(s, q)`: the dot products of `s` (elements `$t`, loaded four at a time as f64 by `$load`) with
/// four f64 vectors of its length at once, each exactly as [`dot_lanes`] computes it: four independent
/// accumulators keep the adder busy where one would wait on its own latency, and each 4-value chunk of `s`
/// is loaded once for the four.
macro_rules! dot4_avx {
    ($name:ident, $t:ty, |$p:ident| $load:expr) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx")]
        unsafe fn $name(s: &[$t], q: [&[f64]; 4]) -> [f64; 4] {
            use std::arch::x86_64::*;
            let n = s.len();
            assert!(q.iter().all(|v| v.len() == n), "dot4: lengths differ");
            let body = n - n % 4;
            let mut acc = [_mm256_setzero_pd(); 4];
            let mut i = 0;
            while i < body {
                // SAFETY: i + 4 <= body <= n, and every slice holds n values (asserted above); unaligned
                // loads.
                unsafe {
                    let $p = s.as_ptr().add(i);
                    let x = $load;
                    for k in 0..4 {
                        let y = _mm256_loadu_pd(q[k].as_ptr().add(i));
                        acc[k] = _mm256_add_pd(acc[k], _mm256_mul_pd(x, y));
                    }
                }
                i += 4;
            }
            let mut out = [0.0; 4];
            for k in 0..4 {
                let mut lanes = [0.0f64; 4];
                // SAFETY: `lanes` holds four f64; unaligned store.
                unsafe { _mm256_storeu_pd(lanes.as_mut_ptr(), acc[k]) };
                let mut tail = 0.0;
                for j in body..n {
                    tail += f64::from(s[j]) * q[k][j];
                }
                out[k] = (lanes[0] + lanes[1]) + (lanes[2] + lanes[3]) + tail;
            }
            out
        }
    };
}

dot4_avx!(dot4_avx, f64, |p| _mm256_loadu_pd(p));

/// `s · q` for f32 `s`, exactly as [`dot_lanes`] computes it (its four partial sums are the four lanes
/// of one AVX accumulator; f32 to f64 is exact, so the products are those of the f64 values).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn dot_avx_narrow(s: &[f32], q: &[f64]) -> f64 {
    use std::arch::x86_64::*;
    let n = s.len();
    assert_eq!(q.len(), n, "dot: lengths differ");
    let body = n - n % 4;
    let mut acc = _mm256_setzero_pd();
    let mut i = 0;
    while i < body {
        // SAFETY: i + 4 <= body <= n, and both slices hold n values; unaligned loads.
        unsafe {
            let x = _mm256_cvtps_pd(_mm_loadu_ps(s.as_ptr().add(i)));
            let y = _mm256_loadu_pd(q.as_ptr().add(i));
            acc = _mm256_add_pd(acc, _mm256_mul_pd(x, y));
        }
        i += 4;
    }
    let mut lanes = [0.0f64; 4];
    // SAFETY: `lanes` holds four f64; unaligned store.
    unsafe { _mm256_storeu_pd(lanes.as_mut_ptr(), acc) };
    let mut tail = 0.0;
    for j in body..n {
        tail += f64::from(s[j]) * q[j];
    }
    (lanes[0] + lanes[1]) + (lanes[2] + lanes[3]) + tail
}

#[inline(always)]
fn dot_lanes<T: Copy + Into<f64>>(a: &[T], b: &[f64]) -> f64 {
    // Four partial sums: the same value to rounding, and the compiler vectorises it.
    let mut s = [0.0f64; 4];
    let (ca, ra) = a.split_at(a.len() - a.len() % 4);
    let (cb, rb) = b.split_at(ca.len().min(b.len()));
    for (x, y) in ca.chunks_exact(4).zip(cb.chunks_exact(4)) {
        for k in 0..4 {
            s[k] += x[k].into() * y[k];
        }
    }
    let mut tail = 0.0;
    for (x, y) in ra.iter().zip(rb) {
        tail += (*x).into() * y;
    }
    (s[0] + s[1]) + (s[2] + s[3]) + tail
}

/// Cosine distance `1 - a·b` of two unit vectors, in `precision`.
#[inline]
pub fn cosine_distance(a: &[f64], b: &[f64], precision: Precision) -> f64 {
    distance_of_dot(dot(a, b), precision)
}

/// `1 - d` in `precision`.
#[inline(always)]
fn distance_of_dot(d: f64, precision: Precision) -> f64 {
    match precision {
        Precision::F32 => (1.0f32 - d as f32) as f64,
        Precision::F64 => 1.0 - d,
    }
}

/// SciPy's cosine distance of vectors that need not be unit, `1 - u·v / sqrt(|u|² |v|²)` given both squared
/// norms `uu`, `vv`, clipped at 0 as BoT-SORT's `embedding_distance` clips it; 1 (no similarity) when
/// either vector is zero.
#[inline]
pub fn cosine_distance_with_norms(u: &[f64], uu: f64, v: &[f64], vv: f64) -> f64 {
    let nn = uu * vv;
    if nn > 0.0 {
        (1.0 - dot(u, v) / nn.sqrt()).max(0.0)
    } else {
        1.0
    }
}

/// Fills `out` (`rows.len() x cols.len()`) with the cosine distances of unit vectors: track features as
/// rows, detection embeddings as columns (`1 - rows · colsᵀ`, DeepSORT's `_cosine_distance`, BoT-SORT's
/// `embedding_distance` before its clipping).
pub fn cosine_distance_matrix(
    rows: &[&[f64]],
    cols: &[&[f64]],
    precision: Precision,
    out: &mut Matrix,
) {
    out.reset(rows.len(), cols.len(), 0.0);
    for (i, r) in rows.iter().enumerate() {
        for (c, col) in out.row_mut(i).iter_mut().zip(cols) {
            *c = cosine_distance(r, col, precision);
        }
    }
}

/// A unit feature prepared once for [`Gallery::nearest_each`] and [`Gallery::push_query`]: its f64 values,
/// the values rounded to f32 (exact where every value is an f32, as DeepSORT's float32 normalisation makes
/// them) and a bound on its norm, made once per detection instead of once per gallery.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Query {
    values: Vec<f64>,
    narrow: Vec<f32>,
    /// Whether `narrow` holds `values` exactly.
    narrow_exact: bool,
    norm: f64,
}

impl Query {
    /// The query `values` (a unit vector as [`normalized`] gives it).
    pub fn new(values: Vec<f64>) -> Self {
        let narrow: Vec<f32> = values.iter().map(|&x| x as f32).collect();
        let narrow_exact = values.iter().zip(&narrow).all(|(&v, &n)| f64::from(n) == v);
        let norm = norm_bound(&values);
        Query {
            values,
            narrow,
            narrow_exact,
            norm,
        }
    }

    /// The f64 values.
    pub fn values(&self) -> &[f64] {
        &self.values
    }
}

/// An upper bound on the Euclidean norm of `v` (the f64 square root of the f64 sum of squares, whose
/// relative error is below `(n / 4 + 8) 2^-53`, raised by `2^-30` to cover it; infinite for an
/// overflowing or NaN vector, which only widens the fast pass's margin).
fn norm_bound(v: &[f64]) -> f64 {
    let sq = dot(v, v);
    let n = sq.sqrt() * (1.0 + 2f64.powi(-30));
    if n.is_nan() { f64::INFINITY } else { n }
}

/// The error of the fast f32 dot product ([`dot_fast_fma`], [`dot_fast_portable`]) against the f64 one
/// ([`dot_lanes`], which is what the distances are made of): `|fast - exact| <= factor * |a| |b| + slack`
/// for `a`, `b` of length `n <= FAST_MAX_DIM` whose computation neither overflows nor meets a NaN.
///
/// Why. Write `u = 2^-24` (f32) and `w = 2^-53` (f64). Each f32 operation returns `x (1 + d) + e` with
/// `|d| <= u` and `|e| <= 2^-150` (the absolute part only where the result is subnormal); an exact
/// operation (an f32 value widened, the sum `0 + p`) has `d = e = 0`. A computed sum of products in which
/// every product `a_i b_i` passes through at most `K` rounded operations on its way to the result differs
/// from `sum a_i b_i` by at most `gamma_K sum |a_i b_i|`, `gamma_K = K u / (1 - K u)` (Higham, *Accuracy and
/// Stability of Numerical Algorithms*, 2nd ed., eq. 3.5 and lemma 3.1), plus the absolute parts, at most
/// one `2^-150` per operation (`2 n + 16` of them, each carried on with a factor below 2). The counts:
///
/// * the query rounded to f32 (`Query::narrow`): 1 (a sample's values are f32 already, [`Sample`]);
/// * [`dot_fast_fma`] with `A` accumulators a query (2 or 4): each lane `floor(n / (8 A))` fused
///   multiply-adds (one rounding each), at most `A - 1` more blocks of 8 into the first accumulator, the
///   accumulators added as a tree (`log2 A`), the 8 lanes as a tree (3), then at most 7 tail products each
///   multiplied and added (2 for a tail product, 1 more for everything before it): `K <= floor(n / (8 A))
///   + A + log2 A + 10`, so `floor(n / 16) + 13` for `A = 2` and `floor(n / 32) + 16` for `A = 4`;
/// * [`dot_fast_portable`]: a product rounded (1), 8 lanes of `floor(n / 8)` additions, the tree (3), the
///   same tail (7): `K <= floor(n / 8) + 12` (it is also the count for the FMA kernel should a machine
///   evaluate each fused multiply-add as a multiplication and an addition).
///
/// Both are below `K32 = floor(n / 8) + 16`. The f64 dot [`dot_lanes`] (the value the distance is made of
/// today, not the real number) has `K64 = floor(n / 4) + 8` (product, `n / 4` lane additions, 2 tree
/// levels, 3 tail additions) in `w`. So `|fast - exact| <= (gamma32_K32 + gamma64_K64) sum |a_i b_i|`, and
/// by Cauchy-Schwarz `sum |a_i b_i| <= |a| |b|`. With `n <= FAST_MAX_DIM`, `K32 u < 2^-12`, so `gamma_K <=
/// 1.0003 K u`; the factor 1.01 covers that and the few f64 roundings of computing the bound itself.
fn fast_error_bound(n: usize) -> (f64, f64) {
    debug_assert!(n <= FAST_MAX_DIM);
    let k32 = (n / 8 + 16) as f64;
    let k64 = (n / 4 + 8) as f64;
    let factor = (k32 * 2f64.powi(-24) + k64 * 2f64.powi(-53)) * 1.01;
    // 2^-150 per operation, doubled for the carrying, and the f64 dot's own underflow (far below).
    let slack = (4 * n + 64) as f64 * 2f64.powi(-149);
    (factor, slack)
}

/// The longest vector the fast pass takes (longer ones are compared exactly, sample by sample): it keeps
/// `K32 u` of [`fast_error_bound`] below 2^-12.
const FAST_MAX_DIM: usize = 16384;

/// Samples whose fast dot products are held at once (on the stack): the block's best lower bound is known
/// before its candidates are checked, so a gallery of up to this many (DeepSORT's budget is 100) gets
/// the f64 dot only for the samples within the bound of the final lower bound.
const FAST_BLOCK: usize = 128;

/// `s · q` in f32, 8 lanes of products then sums (the error is [`fast_error_bound`]'s).
fn dot_fast_portable(s: &[f32], q: &[f32]) -> f32 {
    let n = s.len().min(q.len());
    let body = n - n % 8;
    let mut acc = [0.0f32; 8];
    for (x, y) in s[..body].chunks_exact(8).zip(q[..body].chunks_exact(8)) {
        for l in 0..8 {
            acc[l] += x[l] * y[l];
        }
    }
    let mut t = ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]));
    for i in body..n {
        t += s[i] * q[i];
    }
    t
}

/// [`dot_fast_portable`] for the first `used` of four queries of `s`'s length (the rest 0).
fn dot4_fast_portable(s: &[f32], q: [&[f32]; 4], used: usize) -> [f32; 4] {
    let mut out = [0.0; 4];
    for k in 0..used {
        out[k] = dot_fast_portable(s, q[k]);
    }
    out
}

/// The first `used` of [`dot_fast_fma`] for four queries (the rest 0), on the kernel for that many: one or
/// two queries take four accumulators each, three or four take two each (four to eight independent
/// chains of fused multiply-adds in flight).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx,fma")]
unsafe fn dot4_fast_fma(s: &[f32], q: [&[f32]; 4], used: usize) -> [f32; 4] {
    // SAFETY (all three): AVX and FMA are enabled in this function, which is all they require.
    match used {
        1 => {
            let [d] = unsafe { dot_fast_fma::<1, 4>(s, [q[0]]) };
            [d, 0.0, 0.0, 0.0]
        }
        2 => {
            let [d0, d1] = unsafe { dot_fast_fma::<2, 4>(s, [q[0], q[1]]) };
            [d0, d1, 0.0, 0.0]
        }
        _ => unsafe { dot_fast_fma::<4, 2>(s, q) },
    }
}

/// `s · q[k]` in f32 with AVX fused multiply-adds, each sample value loaded once for the `Q` queries: `A`
/// (a power of two) 8-lane accumulators per query over blocks of `8 A` values, the remaining 8-blocks
/// into the first accumulator, the accumulators added as a tree, the lanes as a tree, the last `n % 8`
/// products added one by one (the error is [`fast_error_bound`]'s).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx,fma")]
// The loops index the accumulators, the queries and the pointers in step: indices say it plainest.
#[allow(clippy::needless_range_loop)]
unsafe fn dot_fast_fma<const Q: usize, const A: usize>(s: &[f32], q: [&[f32]; Q]) -> [f32; Q] {
    use std::arch::x86_64::*;
    let n = s.len();
    assert!(q.iter().all(|v| v.len() == n), "dot_fast: lengths differ");
    let step = 8 * A;
    let body = n - n % step;
    let body8 = n - n % 8;
    let mut acc = [[_mm256_setzero_ps(); A]; Q];
    let mut i = 0;
    // SAFETY (all loads below): i + 8 A <= body <= n, resp. i + 8 <= body8 <= n, and every slice holds n
    // values (asserted above); unaligned loads.
    while i < body {
        for a in 0..A {
            unsafe {
                let x = _mm256_loadu_ps(s.as_ptr().add(i + 8 * a));
                for k in 0..Q {
                    let y = _mm256_loadu_ps(q[k].as_ptr().add(i + 8 * a));
                    acc[k][a] = _mm256_fmadd_ps(x, y, acc[k][a]);
                }
            }
        }
        i += step;
    }
    while i < body8 {
        unsafe {
            let x = _mm256_loadu_ps(s.as_ptr().add(i));
            for k in 0..Q {
                acc[k][0] = _mm256_fmadd_ps(x, _mm256_loadu_ps(q[k].as_ptr().add(i)), acc[k][0]);
            }
        }
        i += 8;
    }
    let mut out = [0.0f32; Q];
    for k in 0..Q {
        let mut width = A;
        while width > 1 {
            width /= 2;
            for j in 0..width {
                acc[k][j] = _mm256_add_ps(acc[k][2 * j], acc[k][2 * j + 1]);
            }
        }
        let v = acc[k][0];
        let s4 = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
        let s2 = _mm_add_ps(s4, _mm_movehl_ps(s4, s4));
        let s1 = _mm_add_ss(s2, _mm_shuffle_ps(s2, s2, 1));
        let mut t = _mm_cvtss_f32(s1);
        for j in body8..n {
            t += s[j] * q[k][j];
        }
        out[k] = t;
    }
    out
}

/// A track's appearance gallery: the unit features of its latest matches, at most `budget` of them
/// (DeepSORT's `NearestNeighborDistanceMetric` samples of one target, `nn_budget`; oldest dropped first).
/// A track's distance to a detection is the smallest distance to any sample.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Gallery {
    budget: Option<usize>,
    samples: VecDeque<Sample>,
}

/// One sample, held as f32 when every value is an f32 (DeepSORT normalises in float32, so all of its
/// samples are): the same values in half the bytes, and a full gallery is read once per frame from memory
/// that does not fit the cache. A narrow sample keeps a bound on its norm for the fast pass.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
enum Sample {
    Narrow { values: Vec<f32>, norm: f64 },
    Wide(Vec<f64>),
}

impl Sample {
    fn of(q: Query) -> Sample {
        if q.narrow_exact {
            // The same f64 values, so the same norm bound.
            Sample::Narrow {
                values: q.narrow,
                norm: q.norm,
            }
        } else {
            Sample::Wide(q.values)
        }
    }

    fn len(&self) -> usize {
        match self {
            Sample::Narrow { values, .. } => values.len(),
            Sample::Wide(v) => v.len(),
        }
    }

    /// `self · q` as [`dot`] computes it on the f64 values.
    fn dot(&self, q: &[f64]) -> f64 {
        match self {
            Sample::Narrow { values, .. } => dot_lanes(values, q),
            Sample::Wide(v) => dot(v, q),
        }
    }

    /// The f64 values.
    fn values(&self) -> Vec<f64> {
        match self {
            Sample::Narrow { values, .. } => values.iter().map(|&x| x as f64).collect(),
            Sample::Wide(v) => v.clone(),
        }
    }
}

impl Gallery {
    /// An empty gallery keeping at most `budget` samples (`None`: all).
    pub fn new(budget: Option<usize>) -> Self {
        Gallery {
            budget,
            samples: VecDeque::new(),
        }
    }

    /// Adds a unit feature, dropping the oldest beyond the budget.
    pub fn push(&mut self, unit: Vec<f64>) {
        self.push_query(Query::new(unit));
    }

    /// [`Gallery::push`] of a feature already prepared (its f32 values and norm are taken over).
    pub fn push_query(&mut self, unit: Query) {
        self.samples.push_back(Sample::of(unit));
        if let Some(b) = self.budget {
            while self.samples.len() > b {
                self.samples.pop_front();
            }
        }
    }

    /// Number of samples held.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// Whether no sample is held.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// The samples' values, oldest first.
    pub fn samples(&self) -> impl Iterator<Item = Vec<f64>> + '_ {
        self.samples.iter().map(Sample::values)
    }

    /// The smallest cosine distance from `query` (a unit vector) to a sample; `f64::INFINITY` when empty.
    /// Every sample's distance is computed in f64 (the reference [`Gallery::nearest_each`] is equal to).
    pub fn nearest(&self, query: &[f64], precision: Precision) -> f64 {
        self.samples
            .iter()
            .map(|s| distance_of_dot(s.dot(query), precision))
            .fold(f64::INFINITY, f64::min)
    }

    /// [`Gallery::nearest`] for several queries at once: `out[i]` = the nearest distance of the `i`-th
    /// query (`out` is as long as `queries`), bit for bit, with far less arithmetic:
    ///
    /// * A fast pass computes every f32 sample's dot products with the queries in f32 (four queries per
    ///   read of the sample, 8-wide fused multiply-adds where the CPU has them), each within the bound
    ///   `e` of `fast_error_bound` (proved there) of the f64 dot the distance is made of.
    /// * The distance (`1 - dot`, rounded in `precision`) never increases with the dot, so the nearest
    ///   distance is that of the sample with the largest f64 dot `D*`. With `L` the largest `fast - e`
    ///   seen, `L <= D*`; the best sample has `fast + e >= D* >= L`. So only the samples with `fast + e >=
    ///   L` (a fast value not finite counts as one) need the f64 dot; the smallest of their distances is
    ///   the smallest of all. `L` only grows as samples are seen (newest first, the likeliest best), so
    ///   checking each block against the `L` known then checks a superset.
    ///
    /// Samples held in f64 and vectors longer than `FAST_MAX_DIM` are compared in f64 directly.
    pub fn nearest_each<'q>(
        &self,
        queries: impl Iterator<Item = &'q Query> + Clone,
        precision: Precision,
        out: &mut [f64],
    ) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: AVX and FMA were detected at run time, which is all `nearest_each_fma` requires.
            unsafe { self.nearest_each_fma(queries, precision, out) };
            return;
        }
        self.nearest_each_with(
            queries,
            precision,
            out,
            dot4_fast_portable,
            |s, q| q.map(|q| s.dot(q)),
            dot_lanes,
        );
    }

    /// [`Gallery::nearest_each`] with the AVX kernels: [`dot4_fast_fma`] for the fast pass, [`dot4_avx`]
    /// and [`dot_avx_narrow`] (bit-identical to [`dot_lanes`]) for the f64 dots.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx,fma")]
    unsafe fn nearest_each_fma<'q>(
        &self,
        queries: impl Iterator<Item = &'q Query> + Clone,
        precision: Precision,
        out: &mut [f64],
    ) {
        self.nearest_each_with(
            queries,
            precision,
            out,
            // SAFETY: AVX and FMA are enabled in this function (the caller detected them).
            |s, q, used| unsafe { dot4_fast_fma(s, q, used) },
            |s, q| match s {
                // SAFETY: as above; `nearest_each_with` passes queries of the sample's length.
                Sample::Wide(v) => unsafe { dot4_avx(v, q) },
                Sample::Narrow { .. } => q.map(|q| s.dot(q)),
            },
            // SAFETY: as above; lengths equal (the fast path's condition).
            |s, q| unsafe { dot_avx_narrow(s, q) },
        );
    }

    /// The fast pass and the exact check of [`Gallery::nearest_each`], with the kernels given: `fast4` (f32
    /// values of one sample, four f32 queries of its length, the first `used` of them wanted), `exact4`
    /// (one sample, four f64 queries of its length) and `exact1` (f32 values, one f64 query of their
    /// length), the last two giving the f64 dots [`Sample::dot`] gives.
    #[inline(always)]
    fn nearest_each_with<'q>(
        &self,
        queries: impl Iterator<Item = &'q Query> + Clone,
        precision: Precision,
        out: &mut [f64],
        fast4: impl Fn(&[f32], [&[f32]; 4], usize) -> [f32; 4],
        exact4: impl Fn(&Sample, [&[f64]; 4]) -> [f64; 4],
        exact1: impl Fn(&[f32], &[f64]) -> f64,
    ) {
        out.fill(f64::INFINITY);
        let mut queries = queries;
        let (older, newer) = self.samples.as_slices();
        for o4 in out.chunks_mut(4) {
            let Some(first) = queries.next() else { break };
            // A short last group repeats its first query in the unused slots (their results are dropped).
            let mut group: [&Query; 4] = [first; 4];
            for g in group.iter_mut().take(o4.len()).skip(1) {
                *g = queries.next().unwrap_or(first);
            }
            let used = o4.len();
            let n = first.values.len();
            let uniform = group.iter().all(|q| q.values.len() == n);
            let fast_ok = uniform && n <= FAST_MAX_DIM;
            let (factor, slack) = fast_error_bound(n.min(FAST_MAX_DIM));
            // The bound of sample s and query k is `scale[k] * |s| + slack`.
            let scale = group.map(|q| factor * q.norm);
            let narrow = group.map(|q| q.narrow.as_slice());
            let wide = group.map(|q| q.values.as_slice());
            let mut lower = [f64::NEG_INFINITY; 4];
            let mut best = [f64::INFINITY; 4];
            let mut fast = [[0.0f32; 4]; FAST_BLOCK];
            for block in newer.rchunks(FAST_BLOCK).chain(older.rchunks(FAST_BLOCK)) {
                for (f, s) in fast.iter_mut().zip(block) {
                    let Sample::Narrow { values, norm } = s else {
                        continue;
                    };
                    if !fast_ok || values.len() != n {
                        continue;
                    }
                    *f = fast4(values, narrow, used);
                    for k in 0..used {
                        let v = f64::from(f[k]);
                        if v.is_finite() {
                            lower[k] = lower[k].max(v - (scale[k] * norm + slack));
                        }
                    }
                }
                for (f, s) in fast.iter().zip(block) {
                    match s {
                        Sample::Narrow { values, norm } if fast_ok && values.len() == n => {
                            for k in 0..used {
                                let v = f64::from(f[k]);
                                let e = scale[k] * norm + slack;
                                if !v.is_finite() || v + e >= lower[k] {
                                    let d = exact1(values, wide[k]);
                                    best[k] = best[k].min(distance_of_dot(d, precision));
                                }
                            }
                        }
                        _ => {
                            let d = if uniform && s.len() == n {
                                exact4(s, wide)
                            } else {
                                wide.map(|q| s.dot(q))
                            };
                            for k in 0..used {
                                best[k] = best[k].min(distance_of_dot(d[k], precision));
                            }
                        }
                    }
                }
            }
            o4.copy_from_slice(&best[..used]);
        }
    }
}

/// The exponential moving average of a track's unit feature (StrongSORT's EMA, BoT-SORT's
/// `update_features`): `smooth = alpha * smooth + (1 - alpha) * feature`, then normalised, in f64 and in that
/// operation order.
pub fn ema_update(smooth: &mut [f64], feature: &[f64], alpha: f64) {
    // x / 1.0 is x: the same values as without the scaling.
    ema_update_scaled(smooth, feature, 1.0, alpha);
}

/// [`ema_update`] with the feature divided by `feature_norm` first (BoT-SORT normalises the detection's
/// feature once more inside `update_features`): `smooth = alpha * smooth + (1 - alpha) * (feature /
/// feature_norm)`, then normalised.
pub fn ema_update_scaled(smooth: &mut [f64], feature: &[f64], feature_norm: f64, alpha: f64) {
    let beta = 1.0 - alpha;
    for (s, &f) in smooth.iter_mut().zip(feature) {
        *s = alpha * *s + beta * (f / feature_norm);
    }
    normalize(smooth);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The AVX dot products (when the CPU has AVX) are bit-identical to the portable ones, at every length
    /// and tail, on f64 and on f32 samples.
    #[test]
    fn dot_is_the_same_on_every_path() {
        let mut rng = crate::scene::SplitMix64::new(11);
        for n in [0, 1, 3, 4, 5, 8, 31, 512] {
            let v: Vec<Vec<f64>> = (0..5)
                .map(|_| (0..n).map(|_| rng.range(-1.0, 1.0)).collect())
                .collect();
            for q in &v[1..] {
                assert_eq!(
                    dot(&v[0], q).to_bits(),
                    dot_lanes(&v[0], q).to_bits(),
                    "n = {n}"
                );
            }
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx") {
                let narrow: Vec<f32> = v[0].iter().map(|&x| x as f32).collect();
                for q in &v[1..] {
                    // SAFETY: AVX was detected.
                    let d = unsafe { dot_avx_narrow(&narrow, q) };
                    assert_eq!(d.to_bits(), dot_lanes(&narrow, q).to_bits(), "n = {n}");
                }
                // SAFETY: AVX was detected.
                let d = unsafe { dot4_avx(&v[0], [&v[1], &v[2], &v[3], &v[4]]) };
                for k in 0..4 {
                    assert_eq!(
                        d[k].to_bits(),
                        dot_lanes(&v[0], &v[k + 1]).to_bits(),
                        "n = {n}"
                    );
                }
            }
        }
    }

    /// One pass over the samples gives each query exactly what its own `nearest` gives, on every kernel,
    /// for galleries of f32 samples, of f64 samples, and mixed.
    #[test]
    fn nearest_each_equals_nearest_per_query() {
        let mut rng = crate::scene::SplitMix64::new(7);
        let mut unit = |n: usize, precision: Precision| {
            let v: Vec<f32> = (0..n).map(|_| rng.range(-1.0, 1.0) as f32).collect();
            normalized(&v, precision)
        };
        for n in [1, 7, 37, 512] {
            let mut g = Gallery::new(Some(50));
            for i in 0..70 {
                // Every seventh sample in f64 (not narrow).
                let p = if i % 7 == 3 {
                    Precision::F64
                } else {
                    Precision::F32
                };
                g.push(unit(n, p));
            }
            let queries: Vec<Query> = (0..6)
                .map(|i| Query::new(unit(n, [Precision::F32, Precision::F64][i % 2])))
                .collect();
            for precision in [Precision::F32, Precision::F64] {
                let want: Vec<u64> = queries
                    .iter()
                    .map(|q| g.nearest(q.values(), precision).to_bits())
                    .collect();
                for used in 1..=queries.len() {
                    let mut out = vec![0.0; used];
                    g.nearest_each(queries[..used].iter(), precision, &mut out);
                    let got: Vec<u64> = out.iter().map(|d| d.to_bits()).collect();
                    assert_eq!(got, want[..used], "n = {n}, {used} queries");
                    let mut out = vec![0.0; used];
                    g.nearest_each_with(
                        queries[..used].iter(),
                        precision,
                        &mut out,
                        dot4_fast_portable,
                        |s, q| q.map(|q| s.dot(q)),
                        dot_lanes,
                    );
                    let got: Vec<u64> = out.iter().map(|d| d.to_bits()).collect();
                    assert_eq!(got, want[..used], "portable, n = {n}, {used} queries");
                }
            }
        }
        let mut out = [0.0; 2];
        let q = Query::new(vec![1.0, 0.0]);
        Gallery::new(None).nearest_each([&q, &q].into_iter(), Precision::F32, &mut out);
        assert_eq!(out, [f64::INFINITY; 2]);
    }

    /// The fast kernels' values: unit vectors (random, and with one value dominating, and with products
    /// that cancel), every length class (tails of 0..7, the 16-block remainder), each fast value within
    /// the bound of the f64 dot, and the observed error well above zero (the bound is not vacuous: the
    /// worst case seen is a real fraction of it).
    #[test]
    fn fast_dot_is_within_its_bound() {
        let mut rng = crate::scene::SplitMix64::new(3);
        let mut worst = 0.0f64;
        for n in [0, 1, 5, 8, 9, 15, 16, 17, 24, 31, 100, 128, 511, 512, 2048] {
            for shape in 0..3 {
                let v = |rng: &mut crate::scene::SplitMix64| -> Vec<f32> {
                    let mut x: Vec<f32> = (0..n).map(|_| rng.range(-1.0, 1.0) as f32).collect();
                    if shape == 1 && n > 0 {
                        x[0] = 1e3;
                    }
                    let u = normalized(&x, Precision::F32);
                    u.iter().map(|&y| y as f32).collect()
                };
                for _ in 0..20 {
                    let s = v(&mut rng);
                    let mut qs: Vec<Vec<f32>> = (0..4).map(|_| v(&mut rng)).collect();
                    if shape == 2 {
                        // Products of both signs and nearly equal size: the sum cancels.
                        qs[0] = s
                            .iter()
                            .enumerate()
                            .map(|(i, &x)| if i % 2 == 0 { x } else { -x })
                            .collect();
                    }
                    let q: Vec<Query> = qs
                        .iter()
                        .map(|x| Query::new(x.iter().map(|&y| y as f64).collect()))
                        .collect();
                    let (factor, slack) = fast_error_bound(n);
                    let ns = norm_bound(&s.iter().map(|&x| f64::from(x)).collect::<Vec<_>>());
                    let narrow = [0, 1, 2, 3].map(|k| q[k].narrow.as_slice());
                    let mut kernels = vec![dot4_fast_portable(&s, narrow, 4)];
                    #[cfg(target_arch = "x86_64")]
                    if std::arch::is_x86_feature_detected!("avx")
                        && std::arch::is_x86_feature_detected!("fma")
                    {
                        // SAFETY: AVX and FMA were detected.
                        for used in 1..=4 {
                            let mut d = unsafe { dot4_fast_fma(&s, narrow, used) };
                            // The unwanted ones as the portable kernel gives them, checked below too.
                            d[used..].copy_from_slice(&kernels[0][used..]);
                            kernels.push(d);
                        }
                    }
                    for fast in kernels {
                        for k in 0..4 {
                            let exact = dot_lanes(&s, q[k].values());
                            let bound = factor * ns * q[k].norm + slack;
                            let err = (f64::from(fast[k]) - exact).abs();
                            assert!(
                                err <= bound,
                                "n = {n}: error {err:e} over the bound {bound:e}"
                            );
                            if bound > 0.0 {
                                worst = worst.max(err / bound);
                            }
                        }
                    }
                }
            }
        }
        assert!(
            worst > 1e-3,
            "errors seen are a vanishing part of the bound: {worst:e}"
        );
    }

    /// Adversarial near-ties: samples that differ from one another by an f32 rounding step in a few
    /// values, so that their f64 dots with the query are closer than the fast pass can tell apart. Cases
    /// are sought where the fast order of two samples is the reverse of the f64 order; in them taking the
    /// fast favourite would be wrong, and `nearest_each` must still give `nearest`'s bits.
    #[test]
    fn near_ties_where_the_fast_order_is_wrong_are_exact() {
        let mut rng = crate::scene::SplitMix64::new(5);
        let n = 512;
        let mut inversions = 0;
        for _ in 0..400 {
            let base: Vec<f32> = normalized(
                &(0..n)
                    .map(|_| rng.range(-1.0, 1.0) as f32)
                    .collect::<Vec<_>>(),
                Precision::F32,
            )
            .iter()
            .map(|&x| x as f32)
            .collect();
            let query = Query::new(normalized(
                &(0..n)
                    .map(|_| rng.range(-1.0, 1.0) as f32)
                    .collect::<Vec<_>>(),
                Precision::F32,
            ));
            // Two twins of the base, each a few values nudged by one f32 step up or down.
            let twin = |rng: &mut crate::scene::SplitMix64| -> Vec<f32> {
                let mut t = base.clone();
                for _ in 0..8 {
                    let i = rng.index(n);
                    let bits = t[i].to_bits();
                    t[i] = f32::from_bits(if rng.below(2) == 0 {
                        bits + 1
                    } else {
                        bits - 1
                    });
                }
                t
            };
            let (a, b) = (twin(&mut rng), twin(&mut rng));
            let samples = [&base, &a, &b];
            let exact = samples.map(|s| dot_lanes(s, query.values()));
            let fast = samples.map(|s| f64::from(dot_fast_portable(s, &query.narrow)));
            let argmax = |v: [f64; 3]| (0..3).fold(0, |m, i| if v[i] > v[m] { i } else { m });
            // The fast pass's favourite is not the sample with the largest f64 dot.
            if exact[argmax(fast)] != exact[argmax(exact)] {
                inversions += 1;
            }
            let mut g = Gallery::new(Some(3));
            for s in samples {
                g.push(s.iter().map(|&x| x as f64).collect());
            }
            for precision in [Precision::F32, Precision::F64] {
                let want = g.nearest(query.values(), precision);
                let mut out = [0.0];
                g.nearest_each([&query].into_iter(), precision, &mut out);
                assert_eq!(out[0].to_bits(), want.to_bits());
                g.nearest_each_with(
                    [&query].into_iter(),
                    precision,
                    &mut out,
                    dot4_fast_portable,
                    |s, q| q.map(|q| s.dot(q)),
                    dot_lanes,
                );
                assert_eq!(out[0].to_bits(), want.to_bits());
            }
        }
        assert!(
            inversions > 10,
            "only {inversions} cases where the fast favourite is wrong"
        );
    }

    #[test]
    fn normalisation_and_distances() {
        let u = normalized(&[3.0, 4.0], Precision::F32);
        assert_eq!(u, [0.6f32 as f64, 0.8f32 as f64]);
        assert_eq!(normalized(&[0.0, 0.0], Precision::F32), [0.0, 0.0]);
        // The query of an f32 normalisation is the query of its values, whatever the width.
        let mut rng = crate::scene::SplitMix64::new(2);
        for n in [0, 3, 512, 1024, 1025, 3000] {
            let v: Vec<f32> = (0..n).map(|_| rng.range(-2.0, 2.0) as f32).collect();
            for p in [Precision::F32, Precision::F64] {
                assert_eq!(
                    normalized_query(&v, p),
                    Query::new(normalized(&v, p)),
                    "n = {n}"
                );
            }
        }
        // f32: 1 - 0.96 rounded to f32.
        let v = normalized(&[4.0, 3.0], Precision::F32);
        let d = cosine_distance(&u, &v, Precision::F32);
        assert_eq!(d as f32 as f64, d);
        assert!((d - 0.04).abs() < 1e-7);
        let mut m = Matrix::default();
        cosine_distance_matrix(&[&u, &v], &[&v], Precision::F64, &mut m);
        assert_eq!((m.rows(), m.cols()), (2, 1));
        assert!(m.get(1, 0).abs() < 1e-7);
        let mut g = Gallery::new(None);
        assert_eq!(g.nearest(&u, Precision::F64), f64::INFINITY);
        for _ in 0..5 {
            g.push(u.clone());
        }
        assert_eq!(g.len(), 5);
    }

    #[test]
    fn ema_by_hand() {
        // 0.9 * (1, 0) + 0.1 * (0, 1) = (0.9, 0.1), normalised.
        let mut s = vec![1.0, 0.0];
        ema_update(&mut s, &[0.0, 1.0], 0.9);
        let n = (0.81f64 + (1.0f64 - 0.9).powi(2)).sqrt();
        assert!((s[0] - 0.9 / n).abs() < 1e-15 && (s[1] - (1.0 - 0.9) / n).abs() < 1e-15);
        // Scaled: (0, 2) / 2 is the same feature.
        let mut t = vec![1.0, 0.0];
        ema_update_scaled(&mut t, &[0.0, 2.0], 2.0, 0.9);
        assert_eq!(s, t);
    }

    #[test]
    fn scipy_cosine_by_hand() {
        // (3, 4) and (4, 3): 1 - 24 / 25; a zero vector has no similarity; opposite vectors give 2 (only a
        // rounding below 0 is clipped); parallel ones 0.
        let d = cosine_distance_with_norms(&[3.0, 4.0], 25.0, &[4.0, 3.0], 25.0);
        assert!((d - 0.04).abs() < 1e-15, "{d}");
        assert_eq!(
            cosine_distance_with_norms(&[0.0, 0.0], 0.0, &[0.0, 1.0], 1.0),
            1.0
        );
        assert_eq!(
            cosine_distance_with_norms(&[1.0, 0.0], 1.0, &[-2.0, 0.0], 4.0),
            2.0
        );
        assert_eq!(
            cosine_distance_with_norms(&[1.0, 0.0], 1.0, &[2.0, 0.0], 4.0),
            0.0
        );
        let mut z = vec![0.0, 0.0];
        normalize(&mut z);
        assert_eq!(z, [0.0, 0.0]);
    }
}
