//! Running mean and standard deviation of the observed states (ARS's "V2" normalisation).

/// Welford's running mean and variance per component (n components).
#[derive(Debug, Clone, PartialEq)]
pub struct StateNormaliser {
    count: f64,
    mean: Vec<f64>,
    /// Σ (x − mean)² per component.
    m2: Vec<f64>,
}

impl StateNormaliser {
    /// No observations: mean 0, standard deviation 1.
    pub fn new(n: usize) -> Self {
        Self {
            count: 0.0,
            mean: vec![0.0; n],
            m2: vec![0.0; n],
        }
    }
    /// Adds one observation (length n).
    pub fn push(&mut self, x: &[f64]) {
        self.count += 1.0;
        for ((m, s), v) in self.mean.iter_mut().zip(&mut self.m2).zip(x) {
            let d = v - *m;
            *m += d / self.count;
            *s += d * (v - *m);
        }
    }
    /// Merges another normaliser's observations (Chan et al.'s pairwise update).
    pub fn merge(&mut self, other: &Self) {
        if other.count == 0.0 {
            return;
        }
        let n = self.count + other.count;
        for i in 0..self.mean.len() {
            let d = other.mean[i] - self.mean[i];
            self.m2[i] += other.m2[i] + d * d * self.count * other.count / n;
            self.mean[i] += d * other.count / n;
        }
        self.count = n;
    }
    /// Observations so far.
    pub fn count(&self) -> usize {
        self.count as usize
    }
    /// The mean (length n; zeros before any observation).
    pub fn mean(&self) -> &[f64] {
        &self.mean
    }
    /// The standard deviation per component, floored at `floor` (ones before two observations):
    /// a component that never moved is not divided by zero.
    pub fn std(&self, floor: f64) -> Vec<f64> {
        if self.count < 2.0 {
            return vec![1.0; self.mean.len()];
        }
        self.m2
            .iter()
            .map(|s| (s / (self.count - 1.0)).sqrt().max(floor))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn merged_normalisers_equal_one_over_all_observations() {
        let xs: Vec<[f64; 2]> = (0..50)
            .map(|i| [(i as f64 * 0.7).sin() * 3.0 + 1.0, i as f64 * 0.1])
            .collect();
        let mut all = StateNormaliser::new(2);
        let (mut a, mut b) = (StateNormaliser::new(2), StateNormaliser::new(2));
        for (i, x) in xs.iter().enumerate() {
            all.push(x);
            if i < 17 {
                a.push(x)
            } else {
                b.push(x)
            }
        }
        a.merge(&b);
        let (ma, sa, mb, sb) = (all.mean(), all.std(0.0), a.mean(), a.std(0.0));
        for i in 0..2 {
            assert!((ma[i] - mb[i]).abs() < 1e-12 && (sa[i] - sb[i]).abs() < 1e-12);
        }
        // the closed form of the sample standard deviation of 0, 0.1, …, 4.9
        let n: f64 = 50.0;
        let var = 0.01 * n * (n + 1.0) / 12.0;
        assert!((sa[1] - var.sqrt()).abs() < 1e-12);
    }
}
