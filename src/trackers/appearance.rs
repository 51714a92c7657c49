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
//! its time) first computes every sample's dot products from compact integer copies (8 bits a sample
//! value, 16 a query value: exact integer sums, a quarter of the bytes of the f32 samples to read), with a
//! proven bound on how far they can be from the f64 dots (`CoarseBound`, proved where it is defined), and
//! computes the f64 dot only for the samples that the bound cannot rule out as the nearest: the same
//! distances, bit for bit, for a fraction of the work. [`Gallery::nearest_each_within`] also skips them
//! where every sample is provably further than the distance that matters.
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
            Query::assemble(values, narrow, true)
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
/// them), a bound on its norm and its 16-bit codes for the coarse pass, made once per detection
/// instead of once per gallery.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Query {
    values: Vec<f64>,
    narrow: Vec<f32>,
    /// Whether `narrow` holds `values` exactly.
    narrow_exact: bool,
    norm: f64,
    /// `None` for a vector the coarse pass does not take (see [`Coded::of`]).
    coded: Option<Coded<i16>>,
}

impl Query {
    /// The query `values` (a unit vector as [`normalized`] gives it).
    pub fn new(values: Vec<f64>) -> Self {
        let narrow: Vec<f32> = values.iter().map(|&x| x as f32).collect();
        let narrow_exact = values.iter().zip(&narrow).all(|(&v, &n)| f64::from(n) == v);
        Self::assemble(values, narrow, narrow_exact)
    }

    fn assemble(values: Vec<f64>, narrow: Vec<f32>, narrow_exact: bool) -> Self {
        let norm = norm_bound(&values);
        let coded = if norm.is_finite() {
            Coded::of(&values)
        } else {
            None
        };
        Query {
            values,
            narrow,
            narrow_exact,
            norm,
            coded,
        }
    }

    /// The f64 values.
    pub fn values(&self) -> &[f64] {
        &self.values
    }
}

/// An upper bound on the Euclidean norm of `v`: the f64 square root of the f64 sum of squares (relative
/// error below `(n / 4 + 8) 2^-53`, squares below 2^-1022 losing at most 2^-1074 each) raised by `2^-30`
/// relative and `2^-500` absolute to cover both; infinite for an overflowing or NaN vector, which only
/// widens the bounds it enters.
fn norm_bound(v: &[f64]) -> f64 {
    let sq = dot(v, v);
    let n = sq.sqrt() * (1.0 + 2f64.powi(-30)) + 2f64.powi(-500);
    if n.is_nan() { f64::INFINITY } else { n }
}

/// The longest vector the coarse pass takes (longer ones are compared exactly, sample by sample): it keeps
/// the integer dot products below 2^53 and the rounding terms of [`CoarseBound`] far inside their margins.
const FAST_MAX_DIM: usize = 16384;

/// Samples whose coarse bounds are held at once (on the stack): the block's best lower bound is known
/// before its candidates are checked, so a gallery of up to this many (DeepSORT's budget is 100) gets
/// the f64 dot only for the samples within the bound of the final lower bound.
const FAST_BLOCK: usize = 128;

/// A vector `v` as `scale * codes + residual`: integer codes (`i16` for queries, which are few and read
/// from the L1 cache; `i8` for gallery samples, 512 bytes for a 512-d feature instead of 2,048), a scale
/// (an f32 value) and `residual`, a bound on the Euclidean norm of `v - scale * codes`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
struct Coded<T> {
    codes: Vec<T>,
    scale: f64,
    residual: f64,
}

/// The largest query code: `127 * 256`, so that a sample's 8-bit code is its 16-bit code over 256.
const CODE16_MAX: f64 = 32512.0;

/// `1.5 * 2^52`: `(y + ROUND) - ROUND` is `y` rounded to an integer (to nearest, ties to even) for `|y| <
/// 2^51`, in two additions that vectorise (no `round` call).
const ROUND: f64 = 6755399441055744.0;

impl Coded<i16> {
    /// The 16-bit codes of `v` (finite, which a finite [`norm_bound`] ensures): `scale = max |v_i| /
    /// 32512` rounded to f32, `code_i = round(v_i / scale)` (any integer would do: the residual is measured
    /// from the codes taken; here the product with `1 / scale`, clamped to 32512). `None` where `v` is
    /// longer than `FAST_MAX_DIM` or `scale` (or 256 times it, the samples' scale) is not a positive
    /// finite f32 (the vector is then compared exactly). With AVX2 where the CPU has it (the same
    /// operations, so the same codes and bound).
    ///
    /// The residual bound. `scale` is an f32 (24 significant bits) and a code has at most 15, so `scale *
    /// code` is exact in f64 and the computed `r_i = v_i - scale * code_i` is one rounding from the real
    /// one (relative `2^-53`); their squares summed in 4 lanes in f64 are within `gamma_(n+1)` (`n <=
    /// 2^14`: below `2^-38`) relative plus `2^-1074` a term of underflow; the square root adds `2^-53`.
    /// So `|r| <= sqrt(sum) (1 + 2^-37) + sqrt(n + 1) 2^-537`, covered by `sqrt(sum) (1 + 2^-30) +
    /// 2^-500` (the final multiplication and addition round by `2^-53` each, inside that margin).
    fn of(v: &[f64]) -> Option<Self> {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: AVX2 was detected, which is all `encode16_avx2` requires.
            return unsafe { encode16_avx2(v) };
        }
        encode16(v)
    }

    /// The samples' 8-bit codes: `a_i = round(b_i / 256)` (halves up: `(b_i + 128) >> 8`, at most 127 in
    /// size as `|b_i| <= 32512`), scale `256 t` (exact).
    ///
    /// The residual bound. `v - 256 t a = (v - t b) + t (b - 256 a)`, so its norm is at most `tau + t
    /// sqrt(sum d_i^2)` with `d = b - 256 a` (integers of at most 128 in size: the sum is exact in i32
    /// for `n <= 2^14` and in f64); three roundings of non-negative values, inside the `2^-40` margin.
    fn narrowed(&self) -> Coded<i8> {
        let mut d2 = 0i32;
        let codes = self
            .codes
            .iter()
            .map(|&b| {
                let a = (b + 128) >> 8;
                let d = i32::from(b - 256 * a);
                d2 += d * d;
                a as i8
            })
            .collect();
        let scale = 256.0 * self.scale;
        let residual = (self.residual + self.scale * f64::from(d2).sqrt()) * (1.0 + 2f64.powi(-40));
        Coded {
            codes,
            scale,
            residual,
        }
    }
}

/// The scale of a vector whose largest value is `m` in size and its inverse (see [`Coded::of`]).
#[inline(always)]
fn scale16(m: f64) -> Option<(f64, f64)> {
    if m == 0.0 {
        // Every code 0, the residual exactly 0.
        return Some((0.0, 0.0));
    }
    let s = (m / CODE16_MAX) as f32;
    (s > 0.0 && (256.0 * s).is_finite()).then(|| (f64::from(s), 1.0 / f64::from(s)))
}

/// The residual bound of [`Coded::of`] from `sum`, the sum of the squared residuals.
#[inline(always)]
fn residual_bound(sum: f64) -> f64 {
    sum.sqrt() * (1.0 + 2f64.powi(-30)) + 2f64.powi(-500)
}

/// [`Coded::of`] with AVX2: the same operations as [`encode16`] in the same lanes (the largest size, the
/// product with `1 / scale` clamped, rounded to nearest even, the residual's squares summed in 4 lanes),
/// so the same codes and bound.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn encode16_avx2(v: &[f64]) -> Option<Coded<i16>> {
    use std::arch::x86_64::*;
    let n = v.len();
    if n > FAST_MAX_DIM {
        return None;
    }
    let body = n - n % 4;
    let abs = _mm256_castsi256_pd(_mm256_set1_epi64x(i64::MAX));
    let mut mx = _mm256_setzero_pd();
    for i in (0..body).step_by(4) {
        // SAFETY: i + 4 <= body <= n; unaligned load.
        let x = unsafe { _mm256_loadu_pd(v.as_ptr().add(i)) };
        mx = _mm256_max_pd(mx, _mm256_and_pd(x, abs));
    }
    let mut lanes = [0.0f64; 4];
    // SAFETY: `lanes` holds four f64; unaligned store.
    unsafe { _mm256_storeu_pd(lanes.as_mut_ptr(), mx) };
    let m = v[body..].iter().fold(
        lanes[0].max(lanes[1]).max(lanes[2].max(lanes[3])),
        |m, x| m.max(x.abs()),
    );
    let (scale, inv) = scale16(m)?;
    let mut codes = vec![0i16; n];
    let (vs, vinv) = (_mm256_set1_pd(scale), _mm256_set1_pd(inv));
    let (lo, hi) = (_mm256_set1_pd(-CODE16_MAX), _mm256_set1_pd(CODE16_MAX));
    let mut sum = _mm256_setzero_pd();
    for i in (0..body).step_by(4) {
        // SAFETY: i + 4 <= body <= n, and `codes` holds n values; unaligned load and 8-byte store.
        unsafe {
            let x = _mm256_loadu_pd(v.as_ptr().add(i));
            let y = _mm256_min_pd(_mm256_max_pd(_mm256_mul_pd(x, vinv), lo), hi);
            let c = _mm256_round_pd::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(y);
            let r = _mm256_sub_pd(x, _mm256_mul_pd(vs, c));
            sum = _mm256_add_pd(sum, _mm256_mul_pd(r, r));
            let c32 = _mm256_cvtpd_epi32(c);
            _mm_storel_epi64(codes.as_mut_ptr().add(i).cast(), _mm_packs_epi32(c32, c32));
        }
    }
    // SAFETY: as above.
    unsafe { _mm256_storeu_pd(lanes.as_mut_ptr(), sum) };
    let total = (lanes[0] + lanes[1]) + (lanes[2] + lanes[3]);
    finish16(v, codes, body, scale, inv, total)
}

/// The encoders' common end: the values from `body` on coded one by one (their squared residuals added
/// to `total`, the body's), then the residual bound.
fn finish16(
    v: &[f64],
    mut codes: Vec<i16>,
    body: usize,
    scale: f64,
    inv: f64,
    mut total: f64,
) -> Option<Coded<i16>> {
    for (&x, c) in v[body..].iter().zip(&mut codes[body..]) {
        let (ck, rr) = code16(x, scale, inv);
        *c = ck;
        total += rr;
    }
    let residual = residual_bound(total);
    residual.is_finite().then_some(Coded {
        codes,
        scale,
        residual,
    })
}

/// One value's code and squared residual.
#[inline(always)]
fn code16(x: f64, scale: f64, inv: f64) -> (i16, f64) {
    let c = ((x * inv).clamp(-CODE16_MAX, CODE16_MAX) + ROUND) - ROUND;
    let r = x - scale * c;
    (c as i16, r * r)
}

/// [`Coded::of`] without AVX2.
fn encode16(v: &[f64]) -> Option<Coded<i16>> {
    if v.len() > FAST_MAX_DIM {
        return None;
    }
    let mut lanes = [0.0f64; 4];
    let (body, tail) = v.split_at(v.len() - v.len() % 4);
    for x in body.chunks_exact(4) {
        for k in 0..4 {
            lanes[k] = lanes[k].max(x[k].abs());
        }
    }
    let m = tail.iter().fold(
        lanes[0].max(lanes[1]).max(lanes[2].max(lanes[3])),
        |m, x| m.max(x.abs()),
    );
    let (scale, inv) = scale16(m)?;
    let mut codes = vec![0i16; v.len()];
    let mut sum = [0.0f64; 4];
    for (x, c) in body.chunks_exact(4).zip(codes.chunks_exact_mut(4)) {
        for k in 0..4 {
            let (ck, rr) = code16(x[k], scale, inv);
            c[k] = ck;
            sum[k] += rr;
        }
    }
    let total = (sum[0] + sum[1]) + (sum[2] + sum[3]);
    finish16(v, codes, body.len(), scale, inv, total)
}

/// The integers summed per block of the AVX2 kernel before they are widened (see [`dot_codes_avx2`]).
const CODE_BLOCK: usize = 2048;

/// The per-query constants of the coarse pass's error bound, for the queries of one group.
///
/// The claim. For a sample `s` (f32 values, `|s| <= N_s`) with codes `a`, scale `p`, residual bound `rho`,
/// and a query `q` (f64 values, `|q| <= N_q`) with codes `b`, scale `t`, residual bound `tau`, let `I =
/// sum a_i b_i` (an exact integer: [`dot_codes_avx2`], [`dot_codes_portable`]), `F = fl((p t) I)`, and
/// `D` the f64 dot [`dot_lanes`] computes (what the distance is made of). Then `fl(F - E) <= D <=
/// fl(F + E)` for the computed `E = A alpha + rho beta + N_s gamma`, `A = fl(N_s + rho)` and the
/// constants below.
///
/// Why. Exactly, `s = p a + r` and `q = t b + u` with `|r| <= rho`, `|u| <= tau` ([`Coded::of`]), so
/// `s . q = p t I + (p a) . u + r . q`, and by Cauchy-Schwarz `|(p a) . u| <= |p a| tau <= (N_s + rho)
/// tau` and `|r . q| <= rho N_q`. `p t` is exact in f64 (two f32 values) and `I` is below `127 * 32767 *
/// 2^14 < 2^53`, so `F` is one rounding from `p t I`, whose size is at most `|p a| |t b| <= (N_s + rho)
/// (N_q + tau)`: `|F - p t I| <= 2^-53 (N_s + rho) (N_q + tau)`. `D` is within `gamma_K64 sum |s_i q_i| <=
/// g N_s N_q` of `s . q`, `K64 = floor(n / 4) + 8` (product, `n / 4` lane additions, 2 tree levels, 3
/// tail additions; Higham, *Accuracy and Stability of Numerical Algorithms*, 2nd ed., lemma 3.1) and
/// `g = 1.01 K64 2^-53` covering `gamma`'s denominator. So `|F - D| <= E0 = (N_s + rho) tau + rho N_q +
/// g N_s N_q + 2^-53 (N_s + rho) (N_q + tau)`. Rounding `F - E` moves it by at most `2^-53 (|F| + E)`,
/// and `|F| + E <= 6 (N_s + rho) (N_q + tau)` (each term of `E0` is at most that product, `|F|` a hair more), so `E1 = E0 +
/// 2^-50 (N_s + rho) (N_q + tau)`, i.e. `(N_s + rho) (tau + 2^-49 (N_q + tau)) + rho N_q + g N_s N_q`
/// (2^-53 + 2^-50 < 2^-49), suffices for both ends. The constants carry `E1`'s terms times `1 + 2^-40`;
/// the at most 12 roundings of making them, `A` and `E` (all of non-negative values) lose less than
/// `2^-49` relative, so the computed `E >= E1`.
#[derive(Clone, Copy)]
struct CoarseBound {
    /// `p t` is `sample scale * scale`.
    scale: f64,
    alpha: f64,
    beta: f64,
    gamma: f64,
}

impl CoarseBound {
    fn of(q: &Query, coded: &Coded<i16>, n: usize) -> Self {
        let g = 1.01 * (n / 4 + 8) as f64 * 2f64.powi(-53);
        let margin = 1.0 + 2f64.powi(-40);
        let (nq, tau) = (q.norm, coded.residual);
        CoarseBound {
            scale: coded.scale,
            alpha: (tau + 2f64.powi(-49) * (nq + tau)) * margin,
            beta: nq * margin,
            gamma: g * nq * margin,
        }
    }

    /// `(F - E, F + E)` for a sample of norm bound `norm` and codes `c` whose integer dot with the query
    /// is `dot`.
    #[inline(always)]
    fn range(&self, dot: i64, norm: f64, c: &Coded<i8>) -> (f64, f64) {
        let f = (c.scale * self.scale) * dot as f64;
        let e = (norm + c.residual) * self.alpha + c.residual * self.beta + norm * self.gamma;
        (f - e, f + e)
    }
}

/// The error of the refining f32 dot product (the second tier of [`Gallery::nearest_each`], for the
/// candidates the coarse pass leaves) ([`dot_fast_fma`], [`dot_fast_portable`]) against the f64 one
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
/// * [`dot_fast_fma`] with `A = 4` accumulators: each lane `floor(n / 32)` fused multiply-adds (one
///   rounding each), at most 3 more blocks of 8 into the first accumulator, the accumulators added as a
///   tree (2), the 8 lanes as a tree (3), then at most 7 tail products each multiplied and added (2 for a
///   tail product, 1 more for everything before it): `K <= floor(n / 32) + 16`;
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

/// `s · q` of the codes, exactly.
fn dot_codes_portable(s: &[i8], q: &[i16]) -> i64 {
    s.iter()
        .zip(q)
        .map(|(&a, &b)| i64::from(a) * i64::from(b))
        .sum()
}

/// [`dot_codes_portable`] for the first `used` of four queries of `s`'s length (the rest 0).
fn codes4_portable(s: &[i8], q: [&[i16]; 4], used: usize) -> [i64; 4] {
    let mut out = [0; 4];
    for k in 0..used {
        out[k] = dot_codes_portable(s, q[k]);
    }
    out
}

/// The first `used` of [`dot_codes_avx2`] for four queries (the rest 0).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn codes4_avx2(s: &[i8], q: [&[i16]; 4], used: usize) -> [i64; 4] {
    // SAFETY (all three): AVX2 is enabled in this function, which is all they require.
    match used {
        1 => {
            let [d] = unsafe { dot_codes_avx2::<1>(s, [q[0]]) };
            [d, 0, 0, 0]
        }
        2 => {
            let [d0, d1] = unsafe { dot_codes_avx2::<2>(s, [q[0], q[1]]) };
            [d0, d1, 0, 0]
        }
        _ => unsafe { dot_codes_avx2::<4>(s, q) },
    }
}

/// `s · q[k]` of the codes with AVX2, exactly (the same integers as [`dot_codes_portable`]): each 16
/// sample codes sign-extended to i16 once for the `Q` queries, `madd` (pairs of i16 products summed into
/// i32 lanes), the lanes widened to i64 every `CODE_BLOCK` values. A `madd` lane is at most `2 * 128 *
/// 32768 = 2^23` in size and a lane takes `CODE_BLOCK / 16 = 128` of them before it is widened: at most
/// `2^30`, so no i32 sum overflows, whatever the codes.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
// The loops index the accumulators and the queries in step: indices say it plainest.
#[allow(clippy::needless_range_loop)]
unsafe fn dot_codes_avx2<const Q: usize>(s: &[i8], q: [&[i16]; Q]) -> [i64; Q] {
    use std::arch::x86_64::*;
    let n = s.len();
    assert!(q.iter().all(|v| v.len() == n), "dot_codes: lengths differ");
    let body = n - n % 16;
    let mut wide = [_mm256_setzero_si256(); Q];
    let mut i = 0;
    while i < body {
        let end = (i + CODE_BLOCK).min(body);
        let mut acc = [_mm256_setzero_si256(); Q];
        // One 16-value step at `$i` (a macro, not a closure, so that it is compiled with AVX2 on every
        // toolchain the crate supports).
        macro_rules! step {
            ($i:expr) => {
                // SAFETY: $i + 16 <= end <= body <= n at each use below, and every slice holds n values
                // (asserted above); unaligned loads of 16 i8 and 16 i16.
                unsafe {
                    let x = _mm256_cvtepi8_epi16(_mm_loadu_si128(s.as_ptr().add($i).cast()));
                    for k in 0..Q {
                        let y = _mm256_loadu_si256(q[k].as_ptr().add($i).cast());
                        acc[k] = _mm256_add_epi32(acc[k], _mm256_madd_epi16(x, y));
                    }
                }
            };
        }
        // Two steps a turn, one more at the end of an odd block.
        while i + 32 <= end {
            step!(i);
            step!(i + 16);
            i += 32;
        }
        if i < end {
            step!(i);
            i += 16;
        }
        for k in 0..Q {
            let lo = _mm256_cvtepi32_epi64(_mm256_castsi256_si128(acc[k]));
            let hi = _mm256_cvtepi32_epi64(_mm256_extracti128_si256(acc[k], 1));
            wide[k] = _mm256_add_epi64(wide[k], _mm256_add_epi64(lo, hi));
        }
    }
    let mut total = [0i64; Q];
    for k in 0..Q {
        let mut lanes = [0i64; 4];
        // SAFETY: `lanes` holds four i64; unaligned store.
        unsafe { _mm256_storeu_si256(lanes.as_mut_ptr().cast(), wide[k]) };
        total[k] = (lanes[0] + lanes[1]) + (lanes[2] + lanes[3]);
        for j in body..n {
            total[k] += i64::from(s[j]) * i64::from(q[k][j]);
        }
    }
    total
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
/// samples are): the same values in half the bytes. A narrow sample keeps a bound on its norm and its
/// 8-bit [`Coded`] copy for the coarse pass (`n + 40` bytes more: 552 for a 512-d feature, a quarter of
/// its f32 values), so that a full gallery, read once per frame from memory that does not fit the
/// cache, is read at a byte a value; the f32 values are read only for the few candidates.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
enum Sample {
    Narrow {
        values: Vec<f32>,
        norm: f64,
        coded: Option<Coded<i8>>,
    },
    Wide(Vec<f64>),
}

impl Sample {
    fn of(q: Query) -> Sample {
        if q.narrow_exact {
            // The same f64 values, so the same norm bound.
            Sample::Narrow {
                coded: q.coded.as_ref().map(Coded::narrowed),
                values: q.narrow,
                norm: q.norm,
            }
        } else {
            Sample::Wide(q.values)
        }
    }

    /// A narrow sample of length `n` with codes: its values, norm bound and codes.
    fn coarse(&self, n: usize) -> Option<(&[f32], f64, &Coded<i8>)> {
        match self {
            Sample::Narrow {
                values,
                norm,
                coded: Some(c),
            } if values.len() == n => Some((values, *norm, c)),
            _ => None,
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
    /// query (`out` is as long as `queries`), bit for bit, with far less arithmetic and memory traffic:
    ///
    /// * A coarse pass computes the exact integer dot products of every narrow sample's 8-bit codes with
    ///   the queries' 16-bit codes (four queries per read of the sample, AVX2 where the CPU has it), and
    ///   from each an interval `[F - E, F + E]` that holds the f64 dot the distance is made of
    ///   (`CoarseBound`, proved there; `E` is below 0.01 for random 512-d unit vectors).
    /// * The distance (`1 - dot`, rounded in `precision`) never increases with the dot, so the nearest
    ///   distance is that of the sample with the largest f64 dot `D*`. With `L` the largest lower end
    ///   seen, `L <= D*`; the best sample's interval reaches `D* >= L`. So only the samples whose upper
    ///   end reaches `L` (the candidates) can be the nearest. `L` only grows as samples are seen (newest
    ///   first, the likeliest best), so checking each block against the `L` known then checks a superset.
    /// * Where there are several candidates, their f32 dots (fused multiply-adds, within
    ///   `fast_error_bound` of the f64 dot) narrow them the same way, and only the ones left get the f64
    ///   dot; the smallest of their distances is the smallest of all.
    ///
    /// Samples held in f64 and vectors longer than `FAST_MAX_DIM` are compared in f64 directly.
    pub fn nearest_each<'q>(
        &self,
        queries: impl Iterator<Item = &'q Query> + Clone,
        precision: Precision,
        out: &mut [f64],
    ) {
        self.nearest_each_within(queries, precision, f64::INFINITY, out);
    }

    /// [`Gallery::nearest_each`] where only distances up to `limit` matter: `out[i]` is the nearest
    /// distance bit for bit when that is at most `limit`, and otherwise some value above `limit` (a lower
    /// bound of the nearest distance). DeepSORT clips every appearance cost above `max_cosine_distance`
    /// to the same value, so there the two give the same costs; for random features (cosine distances
    /// near 1) no f64 dot is needed at all.
    ///
    /// Why. When the largest upper end `U` of a block's intervals has `distance(U) > limit`, every
    /// sample of the block is further than `limit` (the distance never increases with the dot), so the
    /// block's candidates are not checked and `distance(U)` is kept instead. If the nearest sample is
    /// within `limit`, its block was not passed over and it is a candidate there, so the minimum is
    /// exact; if not, every value taken is above `limit`.
    pub fn nearest_each_within<'q>(
        &self,
        queries: impl Iterator<Item = &'q Query> + Clone,
        precision: Precision,
        limit: f64,
        out: &mut [f64],
    ) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: AVX2 and FMA were detected at run time, which is all `nearest_each_avx2` requires.
            unsafe { self.nearest_each_avx2(queries, precision, limit, out) };
            return;
        }
        self.nearest_each_with(
            queries,
            precision,
            limit,
            out,
            codes4_portable,
            dot_fast_portable,
            |s, q| q.map(|q| s.dot(q)),
            dot_lanes,
        );
    }

    /// [`Gallery::nearest_each_within`] with the AVX2 kernels: [`codes4_avx2`] for the coarse pass,
    /// [`dot4_avx`] and [`dot_avx_narrow`] (bit-identical to [`dot_lanes`]) for the f64 dots.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn nearest_each_avx2<'q>(
        &self,
        queries: impl Iterator<Item = &'q Query> + Clone,
        precision: Precision,
        limit: f64,
        out: &mut [f64],
    ) {
        self.nearest_each_with(
            queries,
            precision,
            limit,
            out,
            // SAFETY: AVX2 and FMA are enabled in this function (the caller detected them).
            |s, q, used| unsafe { codes4_avx2(s, q, used) },
            // SAFETY: as above; the candidates have the query's length (the coarse path's condition).
            |s, q| unsafe { dot_fast_fma::<1, 4>(s, [q]) }[0],
            |s, q| match s {
                // SAFETY: as above (AVX2 implies AVX); `nearest_each_with` passes queries of the sample's
                // length.
                Sample::Wide(v) => unsafe { dot4_avx(v, q) },
                Sample::Narrow { .. } => q.map(|q| s.dot(q)),
            },
            // SAFETY: as above; lengths equal (the coarse path's condition).
            |s, q| unsafe { dot_avx_narrow(s, q) },
        );
    }

    /// The coarse pass and the exact check of [`Gallery::nearest_each_within`], with the kernels given:
    /// `codes4` (one sample's codes, four queries' codes of its length, the first `used` of them wanted;
    /// exact integers), `exact4` (one sample, four f64 queries of its length) and `exact1` (f32 values,
    /// one f64 query of their length), the last two giving the f64 dots [`Sample::dot`] gives.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn nearest_each_with<'q>(
        &self,
        queries: impl Iterator<Item = &'q Query> + Clone,
        precision: Precision,
        limit: f64,
        out: &mut [f64],
        codes4: impl Fn(&[i8], [&[i16]; 4], usize) -> [i64; 4],
        fast1: impl Fn(&[f32], &[f32]) -> f32,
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
            let coarse_ok = uniform && group.iter().all(|q| q.coded.is_some());
            let bounds = group.map(|q| {
                q.coded
                    .as_ref()
                    .map(|c| CoarseBound::of(q, c, n))
                    .unwrap_or(CoarseBound {
                        scale: 0.0,
                        alpha: f64::INFINITY,
                        beta: f64::INFINITY,
                        gamma: f64::INFINITY,
                    })
            });
            let codes = group.map(|q| q.coded.as_ref().map_or(&[][..], |c| c.codes.as_slice()));
            let wide = group.map(|q| q.values.as_slice());
            // Whether a sample takes the coarse pass (and then its values, norm bound and codes).
            let coarse = |s| coarse_ok.then(|| Sample::coarse(s, n)).flatten();
            let mut lower = [f64::NEG_INFINITY; 4];
            let mut best = [f64::INFINITY; 4];
            // The smallest distance bound of the blocks passed over (all of their samples beyond `limit`).
            let mut beyond = [f64::INFINITY; 4];
            // Written for each coarse sample of a block before it is read back (not zeroed: 4 KB a
            // group, as much as the coarse pass over a short gallery).
            let mut upper = [const { std::mem::MaybeUninit::<[f64; 4]>::uninit() }; FAST_BLOCK];
            let mut candidates = [0usize; FAST_BLOCK];
            let mut fine = [0.0f64; FAST_BLOCK];
            let narrow = group.map(|q| q.narrow.as_slice());
            for block in newer.rchunks(FAST_BLOCK).chain(older.rchunks(FAST_BLOCK)) {
                let mut block_upper = [f64::NEG_INFINITY; 4];
                for (u, s) in upper.iter_mut().zip(block) {
                    if let Some((_, norm, c)) = coarse(s) {
                        let dots = codes4(&c.codes, codes, used);
                        let mut hi = [0.0; 4];
                        // All four lanes (the unused ones repeat a query, their values unread): the
                        // bounds in vector registers, without a branch on `used`.
                        for k in 0..4 {
                            let (l, h) = bounds[k].range(dots[k], norm, c);
                            lower[k] = if l > lower[k] { l } else { lower[k] };
                            hi[k] = h;
                            block_upper[k] = if h > block_upper[k] {
                                h
                            } else {
                                block_upper[k]
                            };
                        }
                        u.write(hi);
                    } else {
                        let d = if uniform && s.len() == n {
                            exact4(s, wide)
                        } else {
                            wide.map(|q| s.dot(q))
                        };
                        for k in 0..used {
                            best[k] = best[k].min(distance_of_dot(d[k], precision));
                            // D* is at least any sample's dot.
                            lower[k] = lower[k].max(d[k]);
                        }
                    }
                }
                let mut check = [false; 4];
                for k in 0..used {
                    let d = distance_of_dot(block_upper[k], precision);
                    if d > limit {
                        beyond[k] = beyond[k].min(d);
                    } else {
                        check[k] = true;
                    }
                }
                if !check.contains(&true) {
                    continue;
                }
                for k in (0..used).filter(|&k| check[k]) {
                    // The candidates: samples whose upper end reaches `lower`.
                    let mut count = 0;
                    for (j, (u, s)) in upper.iter().zip(block).enumerate() {
                        if coarse(s).is_some() {
                            // SAFETY: the pass above wrote `u` for this sample, which takes the
                            // coarse pass.
                            if unsafe { u.assume_init_ref() }[k] >= lower[k] {
                                candidates[count] = j;
                                count += 1;
                            }
                        }
                    }
                    let parts = |j: usize| coarse(&block[j]).expect("a candidate is coarse");
                    if count > 1 {
                        // The second tier: the f32 dot, within `fast_error_bound` (some 1e-5) of the
                        // f64 one, rules out all but the near-ties; `lower` stays a valid lower bound.
                        let (factor, slack) = fast_error_bound(n);
                        let scale = factor * group[k].norm;
                        let mut refined = lower[k];
                        for (f, &j) in fine.iter_mut().zip(&candidates[..count]) {
                            let (values, norm, _) = parts(j);
                            let v = f64::from(fast1(values, narrow[k]));
                            *f = v;
                            if v.is_finite() {
                                refined = refined.max(v - (scale * norm + slack));
                            }
                        }
                        let mut kept = 0;
                        for i in 0..count {
                            let (_, norm, _) = parts(candidates[i]);
                            let v = fine[i];
                            if !v.is_finite() || v + (scale * norm + slack) >= refined {
                                candidates[kept] = candidates[i];
                                kept += 1;
                            }
                        }
                        count = kept;
                    }
                    for &j in &candidates[..count] {
                        let (values, _, _) = parts(j);
                        let d = exact1(values, wide[k]);
                        best[k] = best[k].min(distance_of_dot(d, precision));
                    }
                }
            }
            for k in 0..used {
                o4[k] = best[k].min(beyond[k]);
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

    /// The AVX2 integer kernel gives the portable kernel's integers at every length class (tails of 0..15,
    /// one value short of, at and past a `CODE_BLOCK`, several blocks), with the largest codes of both
    /// signs (where an i32 sum would overflow without the widening) and random ones.
    #[test]
    fn code_dots_are_exact_on_every_path() {
        let mut rng = crate::scene::SplitMix64::new(13);
        for n in [0, 1, 15, 16, 17, 31, 512, 2047, 2048, 2049, 4096 + 7, 9000] {
            for shape in 0..3 {
                let s: Vec<i8> = (0..n)
                    .map(|i| match shape {
                        0 => i8::MIN,
                        1 => [i8::MAX, i8::MIN][i % 2],
                        _ => rng.range(-128.0, 128.0) as i8,
                    })
                    .collect();
                let q: Vec<Vec<i16>> = (0..4)
                    .map(|k| {
                        (0..n)
                            .map(|i| match shape {
                                0 => i16::MIN,
                                1 => [i16::MIN, i16::MAX][(i + k) % 2],
                                _ => rng.range(-32768.0, 32768.0) as i16,
                            })
                            .collect()
                    })
                    .collect();
                let q4 = [0, 1, 2, 3].map(|k| q[k].as_slice());
                let want = codes4_portable(&s, q4, 4);
                let by_hand: Vec<i64> = (0..4)
                    .map(|k| (0..n).map(|i| i64::from(s[i]) * i64::from(q[k][i])).sum())
                    .collect();
                assert_eq!(want[..], by_hand[..], "n = {n}");
                if shape == 0 {
                    assert_eq!(want[0], n as i64 * 128 * 32768);
                }
                #[cfg(target_arch = "x86_64")]
                if std::arch::is_x86_feature_detected!("avx2") {
                    for used in 1..=4 {
                        // SAFETY: AVX2 was detected.
                        let got = unsafe { codes4_avx2(&s, q4, used) };
                        assert_eq!(got[..used], want[..used], "n = {n}, {used} queries");
                    }
                }
            }
        }
    }

    /// The AVX2 encoder gives the portable one's codes, scale and bound, bit for bit, at every tail
    /// length; the codes are the rounded quotients, at most 32512 in size, and the narrowed ones at most
    /// 127; each residual bound holds the residual measured in exact arithmetic (f64 of the f32 parts).
    #[test]
    fn encoders_agree_and_bound_their_residual() {
        let mut rng = crate::scene::SplitMix64::new(19);
        for n in [0, 1, 2, 3, 4, 5, 7, 8, 9, 511, 512, 513] {
            for shape in 0..3 {
                let v: Vec<f64> = (0..n)
                    .map(|i| match shape {
                        0 => rng.range(-1.0, 1.0),
                        1 => [0.25, -0.25, 1e-9, 0.0][i % 4],
                        _ => f64::from(rng.range(-3.0, 3.0) as f32),
                    })
                    .collect();
                let c = encode16(&v).unwrap();
                #[cfg(target_arch = "x86_64")]
                if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: AVX2 was detected.
                    assert_eq!(unsafe { encode16_avx2(&v) }, Some(c.clone()), "n = {n}");
                }
                let narrow = c.narrowed();
                assert_eq!(narrow.scale, 256.0 * c.scale);
                for (coded, max) in [
                    (&c.codes, 32512),
                    (&narrow.codes.iter().map(|&a| a as i16).collect(), 127),
                ] {
                    assert!(coded.iter().all(|&x| i32::from(x).abs() <= max));
                }
                // The residuals `v_i - scale * code_i` recomputed (one rounding each, the sum's few
                // more covered by the 1e-12): their norm is within the stored bound.
                for (scale, codes, bound) in [
                    (
                        c.scale,
                        c.codes.iter().map(|&x| f64::from(x)).collect::<Vec<_>>(),
                        c.residual,
                    ),
                    (
                        narrow.scale,
                        narrow.codes.iter().map(|&x| f64::from(x)).collect(),
                        narrow.residual,
                    ),
                ] {
                    let sq: f64 = v
                        .iter()
                        .zip(&codes)
                        .map(|(&x, &k)| {
                            let r = x - scale * k;
                            r * r
                        })
                        .sum();
                    assert!(
                        sq.sqrt() * (1.0 + 1e-12) <= bound,
                        "n = {n}: {} over {bound}",
                        sq.sqrt()
                    );
                }
                if shape == 1 && n >= 4 {
                    // 0.25 is the largest: code 32512; the scale is 0.25 / 32512 rounded to f32.
                    assert_eq!(c.codes[..4], [32512, -32512, 0, 0]);
                    assert_eq!(c.scale, f64::from((0.25 / 32512.0) as f32));
                }
            }
        }
    }

    /// One pass over the samples gives each query exactly what its own `nearest` gives, on every kernel,
    /// for galleries of f32 samples, of f64 samples, and mixed, of one block and of several (no budget);
    /// with a limit, the same bits wherever the nearest is within it and a value above it elsewhere.
    #[test]
    fn nearest_each_equals_nearest_per_query() {
        let mut rng = crate::scene::SplitMix64::new(7);
        let mut unit = |n: usize, precision: Precision| {
            let v: Vec<f32> = (0..n).map(|_| rng.range(-1.0, 1.0) as f32).collect();
            normalized(&v, precision)
        };
        let mut within = 0;
        let mut beyond = 0;
        for (n, budget, pushed) in [
            (1, Some(50), 70),
            (7, Some(50), 70),
            (37, Some(50), 70),
            (512, Some(50), 70),
            (24, None, 300),
        ] {
            let mut g = Gallery::new(budget);
            let mut kept = Vec::new();
            for i in 0..pushed {
                // Every seventh sample in f64 (not narrow).
                let p = if i % 7 == 3 {
                    Precision::F64
                } else {
                    Precision::F32
                };
                let s = unit(n, p);
                kept.push(s.clone());
                g.push(s);
            }
            // Queries: random ones, and near copies of samples (distances near 0, within any limit).
            let mut queries: Vec<Query> = (0..6)
                .map(|i| Query::new(unit(n, [Precision::F32, Precision::F64][i % 2])))
                .collect();
            for i in [pushed - 1, pushed - 9, pushed - 30] {
                let near: Vec<f32> = kept[i]
                    .iter()
                    .enumerate()
                    .map(|(j, &x)| (x + if j == 0 { 1e-3 } else { 0.0 }) as f32)
                    .collect();
                queries.push(Query::new(normalized(&near, Precision::F32)));
            }
            for precision in [Precision::F32, Precision::F64] {
                let want: Vec<f64> = queries
                    .iter()
                    .map(|q| g.nearest(q.values(), precision))
                    .collect();
                for limit in [f64::INFINITY, 0.3, 0.01, 1.0, 2.0, -1.0] {
                    for used in 1..=queries.len() {
                        let mut runs = Vec::new();
                        let mut out = vec![0.0; used];
                        g.nearest_each_within(queries[..used].iter(), precision, limit, &mut out);
                        runs.push(("dispatched", out));
                        let mut out = vec![0.0; used];
                        g.nearest_each_with(
                            queries[..used].iter(),
                            precision,
                            limit,
                            &mut out,
                            codes4_portable,
                            dot_fast_portable,
                            |s, q| q.map(|q| s.dot(q)),
                            dot_lanes,
                        );
                        runs.push(("portable", out));
                        if limit == f64::INFINITY {
                            let mut out = vec![0.0; used];
                            g.nearest_each(queries[..used].iter(), precision, &mut out);
                            runs.push(("no limit", out));
                        }
                        for (kernel, got) in runs {
                            for (k, (&got, &want)) in got.iter().zip(&want).enumerate() {
                                if want <= limit {
                                    within += 1;
                                    assert_eq!(
                                        got.to_bits(),
                                        want.to_bits(),
                                        "{kernel}, n = {n}, query {k}, limit {limit}"
                                    );
                                } else {
                                    beyond += 1;
                                    assert!(
                                        got > limit && got <= want,
                                        "{kernel}, n = {n}, query {k}: {got} for {want} over {limit}"
                                    );
                                }
                            }
                        }
                    }
                }
            }
        }
        assert!(within > 1000 && beyond > 1000, "{within} / {beyond}");
        let mut out = [0.0; 2];
        let q = Query::new(vec![1.0, 0.0]);
        Gallery::new(None).nearest_each([&q, &q].into_iter(), Precision::F32, &mut out);
        assert_eq!(out, [f64::INFINITY; 2]);
    }

    /// Vectors the coarse pass does not take (a NaN, an infinity, values too small for an f32 scale), a
    /// zero vector (all codes 0, residual 0) and queries of another length than the samples: still
    /// `nearest`'s bits.
    #[test]
    fn vectors_without_codes_are_compared_exactly() {
        let n = 40;
        let mut rng = crate::scene::SplitMix64::new(17);
        let mut g = Gallery::new(Some(10));
        let unit = |rng: &mut crate::scene::SplitMix64| {
            normalized(
                &(0..n)
                    .map(|_| rng.range(-1.0, 1.0) as f32)
                    .collect::<Vec<_>>(),
                Precision::F32,
            )
        };
        for _ in 0..5 {
            g.push(unit(&mut rng));
        }
        let mut tiny = vec![0.0; n];
        tiny[3] = f64::from(f32::from_bits(1));
        let mut nan = unit(&mut rng);
        nan[5] = f64::NAN;
        g.push(tiny.clone());
        g.push(vec![0.0; n]);
        assert!(matches!(&g.samples[5], Sample::Narrow { coded: None, .. }));
        assert!(
            matches!(&g.samples[6], Sample::Narrow { coded: Some(c), .. }
            if c.scale == 0.0 && c.residual < 1e-100)
        );
        let mut inf = unit(&mut rng);
        inf[0] = f64::INFINITY;
        let queries = [
            Query::new(unit(&mut rng)),
            Query::new(nan),
            Query::new(inf),
            Query::new(tiny),
            Query::new(vec![0.0; n]),
            Query::new(unit(&mut rng)[..n - 1].to_vec()),
        ];
        assert!(queries[1].coded.is_none() && queries[2].coded.is_none());
        assert!(queries[3].coded.is_none() && queries[4].coded.is_some());
        for precision in [Precision::F32, Precision::F64] {
            let want: Vec<u64> = queries
                .iter()
                .map(|q| g.nearest(q.values(), precision).to_bits())
                .collect();
            for (a, b) in [(0, 4), (4, 6), (0, 6), (1, 2), (3, 5)] {
                let mut out = vec![0.0; b - a];
                g.nearest_each(queries[a..b].iter(), precision, &mut out);
                let got: Vec<u64> = out.iter().map(|d| d.to_bits()).collect();
                assert_eq!(got, want[a..b], "queries {a}..{b}");
            }
        }
    }

    /// `F - E <= D <= F + E` for the f64 dot `D` ([`CoarseBound`]): unit vectors (random, with one value
    /// dominating, with products that cancel, and queries along a sample's own residual, where
    /// Cauchy-Schwarz is nearly tight), every length class (tails, 16-blocks, a `CODE_BLOCK` and more).
    /// The bound is not vacuous: on the residual-aligned queries the error seen is most of it.
    #[test]
    fn coarse_interval_holds_the_f64_dot() {
        let mut rng = crate::scene::SplitMix64::new(3);
        let mut worst = 0.0f64;
        let mut width512 = Vec::new();
        for n in [1, 5, 8, 15, 16, 17, 31, 100, 511, 512, 2048, 2049, 5000] {
            for shape in 0..4 {
                let v = |rng: &mut crate::scene::SplitMix64| -> Vec<f64> {
                    let mut x: Vec<f32> = (0..n).map(|_| rng.range(-1.0, 1.0) as f32).collect();
                    if shape == 1 {
                        x[0] = 1e3;
                    }
                    normalized(&x, Precision::F32)
                };
                for _ in 0..10 {
                    let s = Query::new(v(&mut rng));
                    let Sample::Narrow {
                        values,
                        norm,
                        coded: Some(c),
                    } = Sample::of(s.clone())
                    else {
                        panic!("a unit f32 sample has codes");
                    };
                    let mut qs: Vec<Vec<f64>> = (0..4).map(|_| v(&mut rng)).collect();
                    if shape == 2 {
                        // Products of both signs and nearly equal size: the sum cancels.
                        qs[0] = s
                            .values()
                            .iter()
                            .enumerate()
                            .map(|(i, &x)| if i % 2 == 0 { x } else { -x })
                            .collect();
                    }
                    if shape == 3 {
                        // Along the sample's residual `s - scale * codes` (the worst case of `r . q`).
                        let r: Vec<f32> = values
                            .iter()
                            .zip(&c.codes)
                            .map(|(&x, &a)| (f64::from(x) - c.scale * f64::from(a)) as f32)
                            .collect();
                        qs[0] = normalized(&r, Precision::F32);
                    }
                    for q in qs.into_iter().map(Query::new) {
                        let qc = q.coded.as_ref().unwrap();
                        let i = dot_codes_portable(&c.codes, &qc.codes);
                        let (lo, hi) = CoarseBound::of(&q, qc, n).range(i, norm, &c);
                        let exact = dot_lanes(&values, q.values());
                        assert!(
                            lo <= exact && exact <= hi,
                            "n = {n}, shape {shape}: {exact} outside [{lo}, {hi}]"
                        );
                        let (f, e) = ((lo + hi) / 2.0, (hi - lo) / 2.0);
                        worst = worst.max((f - exact).abs() / e);
                        if n == 512 && shape == 0 {
                            width512.push(e);
                        }
                    }
                }
            }
        }
        assert!(
            worst > 0.8,
            "the error seen is a small part of the bound: {worst}"
        );
        // Below 0.01 for random 512-d unit vectors (the docs' figure): sample codes `max |s| / 127` apart.
        let mean = width512.iter().sum::<f64>() / width512.len() as f64;
        assert!((0.002..0.01).contains(&mean), "{mean}");
    }

    /// The f32 tier's kernels: unit vectors (random, one value dominating, products that cancel), every
    /// length class, each value within `fast_error_bound` of the f64 dot, the bound not vacuous.
    #[test]
    fn fast_dot_is_within_its_bound() {
        let mut rng = crate::scene::SplitMix64::new(23);
        let mut worst = 0.0f64;
        for n in [0, 1, 5, 8, 9, 31, 32, 33, 100, 511, 512, 2048] {
            for shape in 0..3 {
                let v = |rng: &mut crate::scene::SplitMix64| -> Vec<f32> {
                    let mut x: Vec<f32> = (0..n).map(|_| rng.range(-1.0, 1.0) as f32).collect();
                    if shape == 1 && n > 0 {
                        x[0] = 1e3;
                    }
                    normalized(&x, Precision::F32)
                        .iter()
                        .map(|&y| y as f32)
                        .collect()
                };
                for _ in 0..20 {
                    let s = v(&mut rng);
                    let mut q = v(&mut rng);
                    if shape == 2 {
                        q = s
                            .iter()
                            .enumerate()
                            .map(|(i, &x)| if i % 2 == 0 { x } else { -x })
                            .collect();
                    }
                    let q = Query::new(q.iter().map(|&y| f64::from(y)).collect());
                    let ns = norm_bound(&s.iter().map(|&x| f64::from(x)).collect::<Vec<_>>());
                    let (factor, slack) = fast_error_bound(n);
                    let bound = factor * ns * q.norm + slack;
                    let exact = dot_lanes(&s, q.values());
                    let mut fast = vec![dot_fast_portable(&s, &q.narrow)];
                    #[cfg(target_arch = "x86_64")]
                    if std::arch::is_x86_feature_detected!("avx")
                        && std::arch::is_x86_feature_detected!("fma")
                    {
                        // SAFETY: AVX and FMA were detected.
                        fast.push(unsafe { dot_fast_fma::<1, 4>(&s, [&q.narrow]) }[0]);
                    }
                    for f in fast {
                        let err = (f64::from(f) - exact).abs();
                        assert!(err <= bound, "n = {n}: {err:e} over {bound:e}");
                        worst = worst.max(err / bound);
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
    /// values, so that their f64 dots with the query are far closer than the coarse pass can tell apart.
    /// Cases are sought where the coarse order of two samples is the reverse of the f64 order; in them
    /// taking the coarse favourite would be wrong, and `nearest_each` must still give `nearest`'s bits.
    #[test]
    fn near_ties_where_the_coarse_order_is_wrong_are_exact() {
        let mut rng = crate::scene::SplitMix64::new(5);
        let n = 512;
        let mut inversions = 0;
        for round in 0..400 {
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
            // Two twins of the base, each a few values nudged by a few f32 steps up or down (enough to
            // move some codes).
            // Every other case nudged by one f32 step instead, below what the f32 tier tells apart.
            let ulp = round % 2 == 1;
            let twin = |rng: &mut crate::scene::SplitMix64| -> Vec<f32> {
                let mut t = base.clone();
                for _ in 0..8 {
                    let i = rng.index(n);
                    t[i] = if ulp {
                        let bits = t[i].to_bits();
                        f32::from_bits(if rng.below(2) == 0 {
                            bits + 1
                        } else {
                            bits - 1
                        })
                    } else {
                        t[i] * (1.0 + (rng.range(-1.0, 1.0) as f32) * 0.05)
                    };
                }
                t
            };
            let (a, b) = (twin(&mut rng), twin(&mut rng));
            let samples = [&base, &a, &b];
            let exact = samples.map(|s| dot_lanes(s, query.values()));
            let qc = query.coded.as_ref().unwrap();
            let coarse = samples.map(|s| {
                let values: Vec<f64> = s.iter().map(|&x| f64::from(x)).collect();
                let c = Coded::of(&values).unwrap().narrowed();
                let i = dot_codes_portable(&c.codes, &qc.codes);
                c.scale * qc.scale * i as f64
            });
            let argmax = |v: [f64; 3]| (0..3).fold(0, |m, i| if v[i] > v[m] { i } else { m });
            // The coarse favourite is not the sample with the largest f64 dot.
            if exact[argmax(coarse)] != exact[argmax(exact)] {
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
                    f64::INFINITY,
                    &mut out,
                    codes4_portable,
                    dot_fast_portable,
                    |s, q| q.map(|q| s.dot(q)),
                    dot_lanes,
                );
                assert_eq!(out[0].to_bits(), want.to_bits());
            }
        }
        assert!(
            inversions > 10,
            "only {inversions} cases where the coarse favourite is wrong"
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
