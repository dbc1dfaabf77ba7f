//! Uniform samples for the coverage objective from SplitMix64 (Steele, Lea & Flood, "Fast
//! splittable pseudorandom number generators", OOPSLA 2014): value i of a stream is the 64-bit
//! finaliser of seed + (i + 1)·γ, γ = 0x9e37_79b9_7f4a_7c15. Each value depends on its index
//! only, so a whole batch is one branch-free loop that vectorises (AVX-512DQ has 64-bit
//! multiplies and u64 → f64 conversions); it passes BigCrush and costs a fraction of a ChaCha
//! block per number, which matters at 2 200 numbers per planning cycle.

const GAMMA: u64 = 0x9e37_79b9_7f4a_7c15;

/// The SplitMix64 finaliser (Stafford's "Mix13" variant).
#[inline(always)]
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A reproducible stream of uniform numbers in [0, 1) (53 random bits each).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// The stream of `seed`.
    pub fn new(seed: u64) -> Self {
        Self { state: seed }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(GAMMA);
        mix(self.state)
    }

    /// Fills `out` with the next `out.len()` uniform numbers in [0, 1) — the same numbers, in
    /// order, as that many single draws.
    pub fn fill_unit(&mut self, out: &mut [f64]) {
        fill_unit_from(self.state, out);
        self.state = self
            .state
            .wrapping_add(GAMMA.wrapping_mul(out.len() as u64));
    }
}

/// out[i] = 2⁻⁵³·⌊mix(state + (i + 1)γ) / 2¹¹⌋, dispatched to the widest vectors the CPU has.
#[multiversion::multiversion(targets("x86_64+avx512f+avx512dq", "x86_64+avx2+fma"))]
fn fill_unit_from(state: u64, out: &mut [f64]) {
    const SCALE: f64 = 1.0 / (1u64 << 53) as f64;
    for (i, o) in out.iter_mut().enumerate() {
        let z = state.wrapping_add(GAMMA.wrapping_mul(i as u64 + 1));
        *o = (mix(z) >> 11) as f64 * SCALE;
    }
}

#[cfg(test)]
mod tests {
    use super::SplitMix64;

    #[test]
    fn splitmix_matches_the_published_reference_values() {
        // The first outputs of SplitMix64 seeded with 0 (the reference C implementation
        // `splitmix64.c` by Vigna, as used to seed xoshiro).
        let mut g = SplitMix64::new(0);
        assert_eq!(g.next_u64(), 0xe220_a839_7b1d_cdaf);
        assert_eq!(g.next_u64(), 0x6e78_9e6a_a1b9_65f4);
        assert_eq!(g.next_u64(), 0x06c4_5d18_8009_454f);
    }

    #[test]
    fn batch_fill_equals_single_draws_and_continues_the_stream() {
        let (mut a, mut b) = (SplitMix64::new(42), SplitMix64::new(42));
        let mut batch = vec![0.0; 37];
        a.fill_unit(&mut batch);
        for v in &batch {
            assert_eq!(*v, (b.next_u64() >> 11) as f64 / (1u64 << 53) as f64);
        }
        assert_eq!(a.next_u64(), b.next_u64());
    }

    #[test]
    fn unit_draws_are_uniform_by_a_chi_square_test() {
        // 10⁶ draws in 100 bins: χ² with 99 degrees of freedom has mean 99 and standard
        // deviation 14; 160 is beyond its 99.999th percentile. Mean and variance within 5σ of
        // 1/2 and 1/12.
        let mut g = SplitMix64::new(7);
        let mut xs = vec![0.0; 1_000_000];
        g.fill_unit(&mut xs);
        let mut bins = [0usize; 100];
        for &x in &xs {
            assert!((0.0..1.0).contains(&x));
            bins[(x * 100.0) as usize] += 1;
        }
        let e = xs.len() as f64 / 100.0;
        let chi2: f64 = bins.iter().map(|&b| (b as f64 - e).powi(2) / e).sum();
        assert!(chi2 < 160.0, "χ² = {chi2}");
        let n = xs.len() as f64;
        let mean = xs.iter().sum::<f64>() / n;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
        assert!(
            (mean - 0.5).abs() < 5.0 * (1.0 / 12.0 / n).sqrt(),
            "mean {mean}"
        );
        assert!(
            (var - 1.0 / 12.0).abs() < 5.0 * (1.0 / 180.0 / n).sqrt(),
            "variance {var}"
        );
    }
}
