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
        Precision::F32 => {
            let squares: Vec<f32> = v.iter().map(|&x| x * x).collect();
            let norm = crate::numeric::pairwise_sum(&squares).sqrt();
            if norm > 0.0 {
                v.iter().map(|&x| (x / norm) as f64).collect()
            } else {
                vec![0.0; v.len()]
            }
        }
        Precision::F64 => normalized_f64(&v.iter().map(|&x| x as f64).collect::<Vec<_>>()),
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
// f32 to f64 is exact, so the products are those of the f64 values.
dot4_avx!(dot4_avx_narrow, f32, |p| _mm256_cvtps_pd(_mm_loadu_ps(p)));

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
/// that does not fit the cache.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
enum Sample {
    Narrow(Vec<f32>),
    Wide(Vec<f64>),
}

impl Sample {
    fn of(unit: Vec<f64>) -> Sample {
        if unit.iter().all(|&x| (x as f32) as f64 == x) {
            Sample::Narrow(unit.iter().map(|&x| x as f32).collect())
        } else {
            Sample::Wide(unit)
        }
    }

    fn len(&self) -> usize {
        match self {
            Sample::Narrow(v) => v.len(),
            Sample::Wide(v) => v.len(),
        }
    }

    /// `self · q` as [`dot`] computes it on the f64 values.
    fn dot(&self, q: &[f64]) -> f64 {
        match self {
            Sample::Narrow(v) => dot_lanes(v, q),
            Sample::Wide(v) => dot(v, q),
        }
    }

    /// The f64 values.
    fn values(&self) -> Vec<f64> {
        match self {
            Sample::Narrow(v) => v.iter().map(|&x| x as f64).collect(),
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
    pub fn nearest(&self, query: &[f64], precision: Precision) -> f64 {
        self.samples
            .iter()
            .map(|s| distance_of_dot(s.dot(query), precision))
            .fold(f64::INFINITY, f64::min)
    }

    /// [`Gallery::nearest`] for several queries at once: `out[i]` = the nearest distance of the `i`-th
    /// query (`out` is as long as `queries`). The same distances and minima as one call per query, with
    /// each sample read once for all the queries instead of once per query: a full gallery (100 samples
    /// of 512 values) is larger than the cache, the queries of a frame are not.
    pub fn nearest_each<'q>(
        &self,
        queries: impl Iterator<Item = &'q [f64]> + Clone,
        precision: Precision,
        out: &mut [f64],
    ) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx") {
            // SAFETY: AVX was detected at run time, which is all `nearest_each_avx` requires.
            unsafe { self.nearest_each_avx(queries, precision, out) };
            return;
        }
        self.nearest_each_lanes(queries, precision, out);
    }

    /// [`Gallery::nearest_each`] on AVX: queries four at a time against each sample ([`dot4_avx`],
    /// bit-identical to [`dot_lanes`]), the feature test once a call.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn nearest_each_avx<'q>(
        &self,
        queries: impl Iterator<Item = &'q [f64]> + Clone,
        precision: Precision,
        out: &mut [f64],
    ) {
        out.fill(f64::INFINITY);
        let mut queries = queries;
        for o4 in out.chunks_mut(4) {
            let mut group: [&[f64]; 4] = [&[]; 4];
            for (g, q) in group.iter_mut().zip(queries.by_ref()) {
                *g = q;
            }
            // A short last group repeats its first query in the unused slots (their results are dropped).
            for k in o4.len()..4 {
                group[k] = group[0];
            }
            for s in &self.samples {
                let d = if group.iter().all(|q| q.len() == s.len()) {
                    // SAFETY: AVX is enabled in this function (the caller detected it); lengths checked.
                    match s {
                        Sample::Narrow(v) => unsafe { dot4_avx_narrow(v, group) },
                        Sample::Wide(v) => unsafe { dot4_avx(v, group) },
                    }
                } else {
                    group.map(|q| s.dot(q))
                };
                for (o, &d) in o4.iter_mut().zip(&d) {
                    *o = o.min(distance_of_dot(d, precision));
                }
            }
        }
    }

    #[inline(always)]
    fn nearest_each_lanes<'q>(
        &self,
        queries: impl Iterator<Item = &'q [f64]> + Clone,
        precision: Precision,
        out: &mut [f64],
    ) {
        out.fill(f64::INFINITY);
        for s in &self.samples {
            for (o, q) in out.iter_mut().zip(queries.clone()) {
                *o = o.min(distance_of_dot(s.dot(q), precision));
            }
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

    /// One pass over the samples gives each query exactly what its own `nearest` gives.
    #[test]
    fn nearest_each_equals_nearest_per_query() {
        let mut rng = crate::scene::SplitMix64::new(7);
        let mut unit = |n: usize| {
            let v: Vec<f32> = (0..n).map(|_| rng.range(-1.0, 1.0) as f32).collect();
            normalized(&v, Precision::F32)
        };
        let mut g = Gallery::new(Some(5));
        for _ in 0..8 {
            g.push(unit(37));
        }
        let queries: Vec<Vec<f64>> = (0..6).map(|_| unit(37)).collect();
        for precision in [Precision::F32, Precision::F64] {
            let mut out = vec![0.0; queries.len()];
            g.nearest_each(queries.iter().map(|q| q.as_slice()), precision, &mut out);
            for (q, o) in queries.iter().zip(&out) {
                assert_eq!(o.to_bits(), g.nearest(q, precision).to_bits());
            }
        }
        let mut out = [0.0; 2];
        Gallery::new(None).nearest_each(
            queries.iter().take(2).map(|q| q.as_slice()),
            Precision::F32,
            &mut out,
        );
        assert_eq!(out, [f64::INFINITY; 2]);
    }

    #[test]
    fn normalisation_and_distances() {
        let u = normalized(&[3.0, 4.0], Precision::F32);
        assert_eq!(u, [0.6f32 as f64, 0.8f32 as f64]);
        assert_eq!(normalized(&[0.0, 0.0], Precision::F32), [0.0, 0.0]);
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
