//! The one seeded PRNG of kestrel (SplitMix64) and a stateless hash, written here so that synthetic scenes,
//! RANSAC samples, simulated detectors and test perturbations never change with a crate version: every
//! output is a pure function of the seed and the number of draws, on every platform.

/// SplitMix64 (Steele, Lea, Flood 2014): tiny state, good statistical quality, and every output is a pure
/// function of the seed and the number of draws.
#[derive(Debug, Clone)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        SplitMix64 { state: seed }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        mix(self.state)
    }

    /// Uniform in `[0, 1)` with 53 bits of precision.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in `[lo, hi)`.
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }

    /// Uniform integer in `0..n` (`n > 0`) by modulo. The bias is below 2^-40 for the small `n` used here.
    pub fn below(&mut self, n: u64) -> u64 {
        self.next_u64() % n
    }

    /// Uniform index in `0..n` (`n > 0`) by scaling [`next_f64`](Self::next_f64), not by modulo: the
    /// draw RANSAC has always used, so its samples (and results) stay what they were.
    pub fn index(&mut self, n: usize) -> usize {
        (self.next_f64() * n as f64) as usize % n
    }

    /// Standard normal by Box-Muller from two uniform draws (the cosine branch only).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.next_f64().max(1e-300);
        let u2 = self.next_f64();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }

    /// A child generator for an independent stream (one per object, one for the background, ...), so adding
    /// draws to one part of the scene does not shift the others.
    pub fn fork(&mut self, tag: u64) -> SplitMix64 {
        SplitMix64::new(self.next_u64() ^ mix(tag.wrapping_mul(0xD1B5_4A32_D192_ED03)))
    }
}

/// The SplitMix64 output function: a bijective 64-bit mixer.
#[inline]
pub fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A stateless hash of a lattice point and a seed: the value-noise lattice and the per-pixel sensor noise.
#[inline]
pub fn hash3(seed: u64, a: i64, b: i64, c: i64) -> u64 {
    let h = mix(seed ^ (a as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    let h = mix(h ^ (b as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F));
    mix(h ^ (c as u64).wrapping_mul(0x1656_67B1_9E37_79F9))
}

/// [`hash3`] mapped to `[0, 1)`.
#[inline]
pub fn hash_unit(seed: u64, a: i64, b: i64, c: i64) -> f64 {
    (hash3(seed, a, b, c) >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix_matches_reference_outputs() {
        // First outputs of the reference C implementation (Vigna, splitmix64.c) for seed 0.
        let mut r = SplitMix64::new(0);
        assert_eq!(r.next_u64(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(r.next_u64(), 0x6E78_9E6A_A1B9_65F4);
        assert_eq!(r.next_u64(), 0x06C4_5D18_8009_454F);
    }

    #[test]
    fn index_and_normal_use_the_uniform_draw() {
        // Written out from the definitions: one draw each, the same stream as next_f64.
        let mut a = SplitMix64::new(42);
        let mut b = SplitMix64::new(42);
        let u = b.next_f64();
        assert_eq!(a.index(10), (u * 10.0) as usize);
        let (u1, u2) = (b.next_f64(), b.next_f64());
        let z = (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos();
        assert_eq!(a.normal().to_bits(), z.to_bits());
        // Seed 0's first output 0xE220A8397B1DCDAF: its top 53 bits over 2^53.
        let mut c = SplitMix64::new(0);
        assert_eq!(
            c.next_f64(),
            (0xE220_A839_7B1D_CDAFu64 >> 11) as f64 / 9_007_199_254_740_992.0
        );
    }

    #[test]
    fn unit_range() {
        let mut r = SplitMix64::new(7);
        for _ in 0..10_000 {
            let x = r.next_f64();
            assert!((0.0..1.0).contains(&x));
        }
    }
}
