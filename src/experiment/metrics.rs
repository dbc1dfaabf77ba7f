//! Coverage metrics of a run over every axis of its search domain, independent of the
//! controller's own bookkeeping (docs/design.md; README "Coverage metrics"):
//!
//! - **KL divergence** D(p‖q) = Σⱼ pⱼ ln(pⱼ/qⱼ) on a fixed evaluation set {sⱼ} of the domain,
//!   p the run's importance before any data (for a learner-driven measure, the empty learner's:
//!   uniform for a GP; a fixed measure's own target), normalised with the controller's relative
//!   floor — the same target for every run of a trial, so the runs compare — and q the
//!   time-averaged statistics of *every* visited point so far,
//!   qⱼ ∝ Σₖ exp(−½ (sⱼ − x_v(tₖ))ᵀΣ⁻¹(sⱼ − x_v(tₖ))), normalised with the same floor. The
//!   quantity KL-E3 lowers, but over the whole run instead of its short memory. Lower is better;
//!   a robot that stays at one point scores high unless p is concentrated there.
//! - **Ergodic metric** (Mathew & Mezić 2011): Σₖ Λₖ (cₖ − φₖ)² with the normalised cosine
//!   basis Fₖ of the box, cₖ the time average of Fₖ along the trajectory (points outside the box
//!   projected onto it), φₖ = Σⱼ pⱼFₖ(sⱼ) the target's coefficients on the evaluation set,
//!   Λₖ = (1 + ‖k‖²)^(−(d+1)/2), k = 0 … K−1 per axis (K = 10 for d ≤ 2, 6 for d = 3, 3 for
//!   d ≤ 6, 2 above: Kᵈ functions are updated every step, and 3¹² = 531 441 made the 12-D
//!   half-cheetah exploration 170× slower than its simulation; 2¹² = 4096).
//!   Lower is better; a motionless robot scores high.
//! - **Visited fraction**: the fraction of the evaluation set within a normalised distance
//!   r = 0.02 (‖(s − x)/L‖₂, L the axes' spans) of some visited point. A motionless robot scores
//!   about the volume of one such ball (0.04 of a 1-D domain, ~0 in higher dimensions).
//! - **Time outside**: the fraction of steps with a domain component outside its bounds.
//!
//! The evaluation set is a grid for d ≤ 2 (201 points, 41 × 41) and 1000 uniform samples from a
//! fixed seed above: the same for every run and trial.

// Axis loops index several parallel arrays (bounds, spans, Σ, the points' components) by axis.
#![allow(clippy::needless_range_loop)]

use kle3_core::Vector;

/// Normalised visiting radius of the visited fraction.
pub const VISIT_RADIUS: f64 = 0.02;

/// The running state of the metrics over one run.
#[derive(Debug, Clone)]
pub struct CoverageMetrics {
    lower: Vec<f64>,
    span: Vec<f64>,
    /// 1/σᵢ of the diagonal Σ.
    inv_sigma: Vec<f64>,
    /// The evaluation set, axis-major: `axes[i][j]` = component i of point j.
    axes: Vec<Vec<f64>>,
    /// The same points as vectors (for the importance).
    points: Vec<Vector>,
    /// Σₖ exp(…) per point, over every visited point.
    sums: Vec<f64>,
    visited: Vec<bool>,
    exps: Vec<f64>,
    /// Per basis function: the exponents k (per axis), 1/hₖ and Λₖ.
    basis: Vec<(Vec<usize>, f64, f64)>,
    /// Σ over steps of Fₖ(x(t)).
    c_sums: Vec<f64>,
    cos: Vec<Vec<f64>>,
    steps: usize,
    outside: usize,
    p_floor: f64,
    /// The normalised target p on the evaluation set and its coefficients φₖ (set once).
    p: Vec<f64>,
    phi: Vec<f64>,
    /// Scratch: normalised distances to the current point.
    dist: Vec<f64>,
}

impl CoverageMetrics {
    /// For a box domain `lower`…`upper` with coverage Σ = diag(`sigma`) and the relative floor
    /// of the importance.
    pub fn new(lower: &[f64], upper: &[f64], sigma: &[f64], p_floor: f64) -> Self {
        let d = lower.len();
        let span: Vec<f64> = lower
            .iter()
            .zip(upper)
            .map(|(l, u)| (u - l).max(1e-300))
            .collect();
        let grid_axis =
            |i: usize, k: usize, n: usize| lower[i] + span[i] * k as f64 / (n - 1) as f64;
        let points: Vec<Vector> = match d {
            1 => (0..201)
                .map(|k| Vector::from_element(1, grid_axis(0, k, 201)))
                .collect(),
            2 => (0..41 * 41)
                .map(|k| Vector::from_vec(vec![grid_axis(0, k % 41, 41), grid_axis(1, k / 41, 41)]))
                .collect(),
            _ => {
                let mut u = vec![0.0; 1000 * d];
                kle3_core::splitmix::SplitMix64::new(0x6b6c_6533).fill_unit(&mut u);
                (0..1000)
                    .map(|j| Vector::from_fn(d, |i, _| lower[i] + span[i] * u[j * d + i]))
                    .collect()
            }
        };
        let n = points.len();
        let axes: Vec<Vec<f64>> = (0..d)
            .map(|i| points.iter().map(|p| p[i]).collect())
            .collect();
        let k_max: usize = match d {
            1 | 2 => 10,
            3 => 6,
            4..=6 => 3,
            _ => 2,
        };
        let mut basis = Vec::new();
        let terms = k_max.pow(d as u32);
        for t in 0..terms {
            let mut k = Vec::with_capacity(d);
            let mut r = t;
            for _ in 0..d {
                k.push(r % k_max);
                r /= k_max;
            }
            // ‖Fₖ‖₂ = 1 on the box: hₖ² = Πᵢ Lᵢ·(1 if kᵢ = 0 else ½).
            let h2: f64 = (0..d)
                .map(|i| span[i] * if k[i] == 0 { 1.0 } else { 0.5 })
                .product();
            let k2: f64 = k.iter().map(|&v| (v * v) as f64).sum();
            let lam = (1.0 + k2).powf(-((d + 1) as f64) / 2.0);
            basis.push((k, 1.0 / h2.sqrt(), lam));
        }
        Self {
            lower: lower.to_vec(),
            span,
            inv_sigma: sigma.iter().map(|s| 1.0 / s).collect(),
            axes,
            points,
            sums: vec![0.0; n],
            visited: vec![false; n],
            exps: vec![0.0; n],
            c_sums: vec![0.0; basis.len()],
            cos: vec![vec![0.0; k_max]; d],
            basis,
            steps: 0,
            outside: 0,
            p_floor,
            p: vec![1.0 / n as f64; n],
            phi: Vec::new(),
            dist: vec![0.0; n],
        }
    }

    /// The evaluation set (where the importance is evaluated for p).
    pub fn points(&self) -> &[Vector] {
        &self.points
    }

    /// Adds the visited domain point `x` (one per step).
    pub fn visit(&mut self, x: &[f64]) {
        let d = x.len();
        self.steps += 1;
        if (0..d).any(|i| x[i] < self.lower[i] || x[i] > self.lower[i] + self.span[i]) {
            self.outside += 1;
        }
        self.exps.fill(0.0);
        self.dist.fill(0.0);
        let r2 = VISIT_RADIUS * VISIT_RADIUS;
        let dist = &mut self.dist;
        for i in 0..d {
            let (xi, w, s) = (
                x[i],
                -0.5 * self.inv_sigma[i],
                1.0 / (self.span[i] * self.span[i]),
            );
            for ((e, dj), a) in self.exps.iter_mut().zip(dist.iter_mut()).zip(&self.axes[i]) {
                let diff = a - xi;
                *e += w * diff * diff;
                *dj += s * diff * diff;
            }
        }
        kle3_core::fast_exp::exp_in_place(&mut self.exps);
        for ((s, e), (v, dj)) in self
            .sums
            .iter_mut()
            .zip(&self.exps)
            .zip(self.visited.iter_mut().zip(self.dist.iter()))
        {
            *s += e;
            *v |= *dj <= r2;
        }
        // The cosine basis at x, projected onto the box.
        for i in 0..d {
            let u = ((x[i] - self.lower[i]) / self.span[i]).clamp(0.0, 1.0);
            for (k, c) in self.cos[i].iter_mut().enumerate() {
                *c = (k as f64 * std::f64::consts::PI * u).cos();
            }
        }
        for ((k, inv_h, _), c) in self.basis.iter().zip(self.c_sums.iter_mut()) {
            let mut f = *inv_h;
            for (i, &ki) in k.iter().enumerate() {
                f *= self.cos[i][ki];
            }
            *c += f;
        }
    }

    /// p from the importance values at [`Self::points`]: normalised with the relative floor.
    fn normalise(&self, v: &[f64]) -> Vec<f64> {
        let max = v
            .iter()
            .copied()
            .filter(|x| x.is_finite())
            .fold(0.0, f64::max);
        let floor = if max > 0.0 { self.p_floor * max } else { 1.0 };
        let w: Vec<f64> = v
            .iter()
            .map(|x| {
                if x.is_finite() {
                    x.max(0.0) + floor
                } else {
                    floor
                }
            })
            .collect();
        let total: f64 = w.iter().sum();
        w.into_iter().map(|x| x / total).collect()
    }

    /// Sets the target from the importance values at [`Self::points`] (normalised with the
    /// relative floor) and precomputes its coefficients φₖ = Σⱼ pⱼFₖ(sⱼ) — φ is the density
    /// p/volume, so ∫φFₖ over the box ≈ Σⱼ pⱼFₖ(sⱼ). Default: uniform.
    pub fn set_target(&mut self, importance: &[f64]) {
        self.p = self.normalise(importance);
        let d = self.axes.len();
        let k_max = self.cos.first().map_or(0, |c| c.len());
        // cos(kπu) per point, axis and k, once.
        let n = self.points.len();
        let mut table = vec![0.0; n * d * k_max];
        for j in 0..n {
            for i in 0..d {
                let u = (self.axes[i][j] - self.lower[i]) / self.span[i];
                for k in 0..k_max {
                    table[(j * d + i) * k_max + k] = (k as f64 * std::f64::consts::PI * u).cos();
                }
            }
        }
        self.phi = self
            .basis
            .iter()
            .map(|(k, inv_h, _)| {
                let mut phi = 0.0;
                for (j, pj) in self.p.iter().enumerate() {
                    let mut f = *inv_h;
                    for (i, &ki) in k.iter().enumerate() {
                        f *= table[(j * d + i) * k_max + ki];
                    }
                    phi += pj * f;
                }
                phi
            })
            .collect();
    }

    /// D(p‖q) against the target ([`Self::set_target`]); NaN before any visit.
    pub fn kl_divergence(&self) -> f64 {
        if self.steps == 0 {
            return f64::NAN;
        }
        let q = self.normalise(&self.sums);
        self.p
            .iter()
            .zip(&q)
            .map(|(pj, qj)| pj * (pj / qj).ln())
            .sum()
    }

    /// The ergodic metric against the target ([`Self::set_target`]); NaN before any visit.
    pub fn ergodic(&mut self) -> f64 {
        if self.steps == 0 {
            return f64::NAN;
        }
        if self.phi.is_empty() {
            let uniform = vec![1.0; self.points.len()];
            self.set_target(&uniform);
        }
        let mut total = 0.0;
        for (((_, _, lam), c_sum), phi) in self.basis.iter().zip(&self.c_sums).zip(&self.phi) {
            let c = c_sum / self.steps as f64;
            total += lam * (c - phi) * (c - phi);
        }
        total
    }

    /// Fraction of the evaluation set within [`VISIT_RADIUS`] of a visited point.
    pub fn visited_fraction(&self) -> f64 {
        self.visited.iter().filter(|v| **v).count() as f64 / self.visited.len() as f64
    }

    /// Fraction of the steps spent outside the domain.
    pub fn time_outside(&self) -> f64 {
        if self.steps == 0 {
            0.0
        } else {
            self.outside as f64 / self.steps as f64
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn uniform(m: &CoverageMetrics) -> Vec<f64> {
        vec![1.0; m.points().len()]
    }

    #[test]
    fn a_motionless_robot_covers_nothing_and_a_sweep_covers_the_domain() {
        let (lo, hi) = ([-1.0, -1.0], [1.0, 1.0]);
        let mut still = CoverageMetrics::new(&lo, &hi, &[0.01, 0.01], 1e-6);
        let mut sweep = CoverageMetrics::new(&lo, &hi, &[0.01, 0.01], 1e-6);
        for k in 0..4000 {
            still.visit(&[0.0, 0.0]);
            // A boustrophedon over the square.
            let row = k / 100;
            let col = k % 100;
            let x = -1.0 + 2.0 * if row % 2 == 0 { col } else { 99 - col } as f64 / 99.0;
            sweep.visit(&[x, -1.0 + 2.0 * row as f64 / 39.0]);
        }
        let (u_still, u_sweep) = (uniform(&still), uniform(&sweep));
        still.set_target(&u_still);
        sweep.set_target(&u_sweep);
        assert!(
            still.visited_fraction() < 0.01,
            "{}",
            still.visited_fraction()
        );
        assert!(
            sweep.visited_fraction() > 0.9,
            "{}",
            sweep.visited_fraction()
        );
        assert!(still.kl_divergence() > 2.0, "{}", still.kl_divergence());
        assert!(sweep.kl_divergence() < 0.05, "{}", sweep.kl_divergence());
        assert!(still.ergodic() > 20.0 * sweep.ergodic());
        assert_eq!(still.time_outside(), 0.0);
    }

    #[test]
    fn the_kl_divergence_matches_its_definition_and_outside_time_is_counted() {
        let mut m = CoverageMetrics::new(&[0.0], &[1.0], &[0.04], 0.0);
        let visits = [0.2, 0.25, 0.7, 1.3];
        for v in visits {
            m.visit(&[v]);
        }
        assert_eq!(m.time_outside(), 0.25);
        let p: Vec<f64> = m
            .points()
            .iter()
            .map(|s| (-(s[0] - 0.3).powi(2) / 0.02).exp())
            .collect();
        let q: Vec<f64> = m
            .points()
            .iter()
            .map(|s| {
                visits
                    .iter()
                    .map(|v| (-0.5 * (s[0] - v).powi(2) / 0.04).exp())
                    .sum()
            })
            .collect();
        let (sp, sq): (f64, f64) = (p.iter().sum(), q.iter().sum());
        let direct: f64 = p
            .iter()
            .zip(&q)
            .map(|(a, b)| (a / sp) * ((a / sp) / (b / sq)).ln())
            .sum();
        m.set_target(&p);
        assert!((m.kl_divergence() - direct).abs() < 1e-12 * direct.abs().max(1.0));
    }
}
