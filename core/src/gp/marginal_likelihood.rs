//! The log marginal likelihood of the stored set and its gradient with respect to the
//! log-hyperparameters (kernel θ and ln σ²), and a fit that maximises it.
//!
//!   log p(Y | Z, θ) = −½ Σ_o y_oᵀ K_n⁻¹ y_o − (p/2) log|K_n| − (M p/2) log 2π,
//!   ∂/∂θ_q = ½ tr((Σ_o α_o α_oᵀ − p K_n⁻¹) ∂K_n/∂θ_q)   (Rasmussen & Williams eq. 5.9).

use crate::gp::kernel::Kernel;
use crate::gp::sparse_gp::SparseGp;
use crate::linalg::{Matrix, Vector};

/// Settings of [`SparseGp::fit_hyperparameters`] (BFGS on the log-parameters).
#[derive(Debug, Clone, PartialEq)]
pub struct FitSettings {
    /// BFGS iterations. Default 200.
    pub max_iterations: usize,
    /// Stop when the log-likelihood gains less than this (absolute) in an iteration. Default 1e-9.
    pub tolerance: f64,
    /// Bounds on every log-parameter (ln ℓ, ln s², ln σ²). Default ±12.
    pub log_bound: f64,
}

impl Default for FitSettings {
    fn default() -> Self {
        Self {
            max_iterations: 200,
            tolerance: 1e-9,
            log_bound: 12.0,
        }
    }
}

/// How a fit ended ("did not converge" is a status, not an error).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FitStatus {
    /// The gain per iteration fell below the tolerance.
    Converged,
    /// The iteration limit was reached.
    MaxIterations,
    /// Fewer than 2 stored points: nothing to fit.
    TooFewPoints,
}

/// Result of a fit.
#[derive(Debug, Clone, PartialEq)]
pub struct FitReport {
    /// How it ended.
    pub status: FitStatus,
    /// Log marginal likelihood at the start and at the end.
    pub initial: f64,
    /// At the end.
    pub final_value: f64,
    /// Iterations used.
    pub iterations: usize,
}

impl<K: Kernel + Clone> SparseGp<K> {
    /// Log marginal likelihood of the stored set under (kernel, noise), and its gradient with
    /// respect to (kernel log-params…, ln σ²) written into `grad` (length n_params + 1).
    pub fn log_marginal_likelihood(
        &self,
        kernel: &K,
        noise: f64,
        grad: Option<&mut Vector>,
    ) -> f64 {
        let z = self.inputs();
        let m = z.len();
        let p = self.targets().first().map_or(0, |y| y.len());
        let mut kn = Matrix::zeros(m, m);
        for i in 0..m {
            for j in 0..=i {
                let v = kernel.k(&z[i], &z[j]);
                kn[(i, j)] = v;
                kn[(j, i)] = v;
            }
            kn[(i, i)] += noise;
        }
        let Some(chol) = kn.cholesky() else {
            return f64::NEG_INFINITY;
        };
        let ymat = Matrix::from_fn(m, p, |i, o| self.targets()[i][o]);
        let alpha = chol.solve(&ymat);
        let log_det: f64 = 2.0
            * chol
                .l_dirty()
                .diagonal()
                .iter()
                .take(m)
                .map(|v| v.ln())
                .sum::<f64>();
        let fit: f64 = (0..p).map(|o| ymat.column(o).dot(&alpha.column(o))).sum();
        let ll = -0.5 * fit
            - 0.5 * p as f64 * log_det
            - 0.5 * (m * p) as f64 * (2.0 * std::f64::consts::PI).ln();
        if let Some(grad) = grad {
            let kinv = chol.inverse();
            // W = Σ_o α_o α_oᵀ − p K_n⁻¹
            let w = &alpha * alpha.transpose() - kinv * p as f64;
            let nk = kernel.n_params();
            grad.fill(0.0);
            let mut dk = Vector::zeros(nk);
            for i in 0..m {
                for j in 0..m {
                    kernel.grad_log_params(&z[i], &z[j], &mut dk);
                    for q in 0..nk {
                        grad[q] += 0.5 * w[(i, j)] * dk[q];
                    }
                }
                // ∂K_n/∂ln σ² = σ² I
                grad[nk] += 0.5 * w[(i, i)] * noise;
            }
        }
        ll
    }

    /// Maximises the log marginal likelihood over (kernel log-params, ln σ²) by BFGS with a
    /// backtracking (Armijo) line search, then re-factorises with the result.
    pub fn fit_hyperparameters(&mut self, settings: &FitSettings) -> FitReport {
        let nk = self.kernel().n_params();
        let np = nk + 1;
        let base = self.kernel().clone();
        let clamp = |v: f64| v.clamp(-settings.log_bound, settings.log_bound);
        // f(θ) = −LML, minimised.
        let eval = |theta: &Vector, grad: &mut Vector| -> f64 {
            let mut k = base.clone();
            k.set_log_params(&theta.rows(0, nk).clone_owned());
            let ll = self.log_marginal_likelihood(&k, theta[nk].exp(), Some(grad));
            *grad *= -1.0;
            -ll
        };
        let mut theta = Vector::from_iterator(
            np,
            base.log_params()
                .iter()
                .copied()
                .chain([self.noise_variance().ln()]),
        );
        let mut g = Vector::zeros(np);
        let mut f = eval(&theta, &mut g);
        let initial = -f;
        if self.len() < 2 || !f.is_finite() {
            return FitReport {
                status: FitStatus::TooFewPoints,
                initial,
                final_value: -f,
                iterations: 0,
            };
        }
        let mut h = Matrix::identity(np, np) * (1.0 / g.amax().max(1.0));
        let mut status = FitStatus::MaxIterations;
        let mut iterations = 0;
        let mut g_new = Vector::zeros(np);
        for it in 1..=settings.max_iterations {
            iterations = it;
            let mut dir = -(&h * &g);
            if dir.dot(&g) >= 0.0 {
                // Not a descent direction: reset to steepest descent.
                h = Matrix::identity(np, np) * (1.0 / g.amax().max(1.0));
                dir = -(&h * &g);
            }
            let mut t = 1.0;
            let mut accepted = None;
            for _ in 0..40 {
                let cand = theta.map(|v| v) + &dir * t;
                let cand = cand.map(clamp);
                let fc = eval(&cand, &mut g_new);
                if fc.is_finite() && fc <= f + 1e-4 * t * dir.dot(&g) {
                    accepted = Some((cand, fc));
                    break;
                }
                t *= 0.5;
            }
            let Some((cand, fc)) = accepted else {
                status = FitStatus::Converged; // no decrease possible along any tried step
                break;
            };
            let s_vec = &cand - &theta;
            let y_vec = &g_new - &g;
            let gain = f - fc;
            theta = cand;
            f = fc;
            g.copy_from(&g_new);
            let sy = s_vec.dot(&y_vec);
            if sy > 1e-12 {
                // BFGS update of the inverse Hessian.
                let rho = 1.0 / sy;
                let id = Matrix::identity(np, np);
                let left = &id - &s_vec * y_vec.transpose() * rho;
                let right = &id - &y_vec * s_vec.transpose() * rho;
                h = &left * &h * &right + &s_vec * s_vec.transpose() * rho;
            }
            if gain < settings.tolerance || g.amax() < 1e-9 {
                status = FitStatus::Converged;
                break;
            }
        }
        let mut kernel = base.clone();
        kernel.set_log_params(&theta.rows(0, nk).clone_owned());
        self.set_hyperparameters(kernel, theta[nk].exp())
            .expect("noise stays positive: exp of a bounded log");
        FitReport {
            status,
            initial,
            final_value: -f,
            iterations,
        }
    }
}
