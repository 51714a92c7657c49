//! NumPy's summation order, shared by the evaluation (TrackEval's HOTA, f64) and the appearance trackers
//! (DeepSORT's f32 norms), whose references are NumPy programs: summing as NumPy does keeps their figures
//! identical to the last bit.

use std::ops::{Add, AddAssign};

/// NumPy's pairwise summation of a contiguous array (`pairwise_sum_DOUBLE` / `pairwise_sum_FLOAT`, which
/// `np.sum` and `np.add.reduce` apply along a contiguous axis): below 8 values left to right; up to 128 in
/// eight interleaved partial sums added as `((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))`, then the
/// rest left to right; longer runs split in halves at a multiple of 8. The result is in `T`'s own
/// precision at every step, as NumPy's is.
pub(crate) fn pairwise_sum<T>(a: &[T]) -> T
where
    T: Copy + Default + Add<Output = T> + AddAssign,
{
    let n = a.len();
    if n < 8 {
        let mut res = T::default();
        for &x in a {
            res += x;
        }
        res
    } else if n <= 128 {
        // Blocks of 8 after the first, then the `n % 8` left (NumPy's loop; whole chunks vectorise).
        let (head, rest) = a.split_at(8);
        let mut r = [
            head[0], head[1], head[2], head[3], head[4], head[5], head[6], head[7],
        ];
        let (body, tail) = rest.split_at(rest.len() - rest.len() % 8);
        for c in body.chunks_exact(8) {
            for k in 0..8 {
                r[k] += c[k];
            }
        }
        let mut res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for &x in tail {
            res += x;
        }
        res
    } else {
        let mut n2 = n / 2;
        n2 -= n2 % 8;
        pairwise_sum(&a[..n2]) + pairwise_sum(&a[n2..])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn f64_blocks_keep_what_left_to_right_loses() {
        // 1e16 + 1 + ... loses the ones sequentially but not in numpy's 8-way blocks: partial sum 0 stays
        // 1e16, the other seven are 2; ((1e16 + 2) + 4) + 8 is exact.
        let mut v = vec![1.0f64; 16];
        v[0] = 1e16;
        assert_eq!(pairwise_sum(&v), 1e16 + 8.0 + 6.0);
        assert_eq!(v.iter().sum::<f64>(), 1e16);
        assert_eq!(pairwise_sum(&[1.0f64, 2.0, 3.0]), 6.0);
    }

    #[test]
    fn f32_shape_by_hand() {
        // Below 8 values: left to right.
        assert_eq!(pairwise_sum(&[1.0f32, 2.0, 3.0]), 6.0);
        // 1e8 and fifteen 1s (NumPy gives 100000008): partial sum 0 stays 1e8 (1e8 + 1 rounds back), the
        // other seven are 2; (1e8 + 2) + 4 rounds to 1e8, then + 8 is exact. Left to right, every 1 is lost.
        let mut v = vec![1.0f32; 16];
        v[0] = 1e8;
        assert_eq!(pairwise_sum(&v), 100_000_008.0f32);
        assert_eq!(v.iter().sum::<f32>(), 100_000_000.0);
        // 300 values split as 144 + 156 (150 rounded down to a multiple of 8), each summed in blocks.
        let w: Vec<f32> = (0..300).map(|i| i as f32 * 0.1).collect();
        let halves = pairwise_sum(&w[..144]) + pairwise_sum(&w[144..]);
        assert_eq!(pairwise_sum(&w), halves);
    }
}
