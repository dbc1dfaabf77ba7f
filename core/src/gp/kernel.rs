//! Covariance functions.

use crate::linalg::{Matrix, Vector};

/// A stationary covariance function k(z, z') over inputs of length `dim()`.
pub trait Kernel: Send + Sync {
    /// Input dimension.
    fn dim(&self) -> usize;
    /// k(a, b) (units of the output squared).
    fn k(&self, a: &Vector, b: &Vector) -> f64;
    /// ∂k(a, b)/∂a (length dim), added times `scale` into `out`.
    fn add_grad_a(&self, a: &Vector, b: &Vector, scale: f64, out: &mut Vector);
    /// k(z, z) (the prior variance, same for every z for a stationary kernel).
    fn prior_variance(&self) -> f64;
    /// Number of hyperparameters (in log space).
    fn n_params(&self) -> usize;
    /// Log-hyperparameters θ.
    fn log_params(&self) -> Vector;
    /// Sets the log-hyperparameters θ (length n_params).
    fn set_log_params(&mut self, theta: &Vector);
    /// ∂k(a, b)/∂θ_p (length n_params) into `out`.
    fn grad_log_params(&self, a: &Vector, b: &Vector, out: &mut Vector);
    /// Parameter names, for messages and records.
    fn param_names(&self) -> Vec<String>;
    /// The cross-covariance matrix out[(i, j)] = k(a_i, b_j) (len a × len b).
    fn cross(&self, a: &[Vector], b: &[Vector], out: &mut Matrix) {
        for (j, bj) in b.iter().enumerate() {
            for (i, ai) in a.iter().enumerate() {
                out[(i, j)] = self.k(ai, bj);
            }
        }
    }
}

/// Why kernel hyperparameters were refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("RBF kernel: {field} = {value}: expected a finite value > 0")]
pub struct KernelError {
    /// The offending field (`lengthscales[2]`, `signal_variance`).
    pub field: String,
    /// Its value.
    pub value: f64,
}

/// Squared-exponential kernel with ARD lengthscales:
/// k(a, b) = s² exp(−½ Σ_d (a_d − b_d)² / ℓ_d²). Hyperparameters θ = (ln ℓ_1..ln ℓ_D, ln s²).
#[derive(Debug, Clone, PartialEq)]
pub struct Rbf {
    /// Lengthscales ℓ_d (units of the inputs), one per input dimension.
    pub lengthscales: Vector,
    /// Signal variance s² (units of the output squared).
    pub signal_variance: f64,
    inv_l2: Vector,
}

impl Rbf {
    /// An RBF kernel; every lengthscale and the signal variance must be finite and > 0.
    pub fn new(lengthscales: Vector, signal_variance: f64) -> Result<Self, KernelError> {
        for (i, &l) in lengthscales.iter().enumerate() {
            if !(l.is_finite() && l > 0.0) {
                return Err(KernelError {
                    field: format!("lengthscales[{i}]"),
                    value: l,
                });
            }
        }
        if !(signal_variance.is_finite() && signal_variance > 0.0) {
            return Err(KernelError {
                field: "signal_variance".into(),
                value: signal_variance,
            });
        }
        let inv_l2 = lengthscales.map(|l| 1.0 / (l * l));
        Ok(Self {
            lengthscales,
            signal_variance,
            inv_l2,
        })
    }

    /// Isotropic: the same lengthscale on `dim` inputs.
    pub fn isotropic(
        dim: usize,
        lengthscale: f64,
        signal_variance: f64,
    ) -> Result<Self, KernelError> {
        Self::new(Vector::from_element(dim, lengthscale), signal_variance)
    }

    #[inline]
    fn r2(&self, a: &Vector, b: &Vector) -> f64 {
        let mut s = 0.0;
        for d in 0..a.len() {
            let t = a[d] - b[d];
            s += t * t * self.inv_l2[d];
        }
        s
    }
}

impl Kernel for Rbf {
    fn dim(&self) -> usize {
        self.lengthscales.len()
    }
    fn k(&self, a: &Vector, b: &Vector) -> f64 {
        self.signal_variance * crate::fast_exp::exp(-0.5 * self.r2(a, b))
    }
    fn add_grad_a(&self, a: &Vector, b: &Vector, scale: f64, out: &mut Vector) {
        // ∂k/∂a_d = −k (a_d − b_d)/ℓ_d²
        let k = self.k(a, b) * scale;
        for d in 0..a.len() {
            out[d] -= k * (a[d] - b[d]) * self.inv_l2[d];
        }
    }
    fn prior_variance(&self) -> f64 {
        self.signal_variance
    }
    fn n_params(&self) -> usize {
        self.lengthscales.len() + 1
    }
    fn log_params(&self) -> Vector {
        let n = self.lengthscales.len();
        Vector::from_fn(n + 1, |i, _| {
            if i < n {
                self.lengthscales[i].ln()
            } else {
                self.signal_variance.ln()
            }
        })
    }
    fn set_log_params(&mut self, theta: &Vector) {
        let n = self.lengthscales.len();
        for i in 0..n {
            self.lengthscales[i] = theta[i].exp();
            self.inv_l2[i] = 1.0 / (self.lengthscales[i] * self.lengthscales[i]);
        }
        self.signal_variance = theta[n].exp();
    }
    fn grad_log_params(&self, a: &Vector, b: &Vector, out: &mut Vector) {
        // ∂k/∂ln ℓ_d = k (a_d − b_d)²/ℓ_d²;  ∂k/∂ln s² = k.
        let k = self.k(a, b);
        let n = self.lengthscales.len();
        for d in 0..n {
            let t = a[d] - b[d];
            out[d] = k * t * t * self.inv_l2[d];
        }
        out[n] = k;
    }
    fn cross(&self, a: &[Vector], b: &[Vector], out: &mut Matrix) {
        // r² = ‖ã‖² + ‖b̃‖² − 2 ã·b̃ with ã = a/ℓ: one gemm, then vectorised exps.
        let (m, n, d) = (a.len(), b.len(), self.dim());
        let inv_l = self.inv_l2.map(f64::sqrt);
        let at = Matrix::from_fn(m, d, |i, c| a[i][c] * inv_l[c]);
        let bt = Matrix::from_fn(d, n, |c, j| b[j][c] * inv_l[c]);
        let a2: Vec<f64> = (0..m).map(|i| at.row(i).norm_squared()).collect();
        out.gemm(1.0, &at, &bt, 0.0);
        for j in 0..n {
            let b2 = bt.column(j).norm_squared();
            let col = &mut out.as_mut_slice()[j * m..(j + 1) * m];
            for (o, a2i) in col.iter_mut().zip(&a2) {
                *o = -0.5 * (a2i + b2 - 2.0 * *o).max(0.0);
            }
            crate::fast_exp::scaled_exp_in_place(col, self.signal_variance);
        }
    }
    fn param_names(&self) -> Vec<String> {
        let mut v: Vec<String> = (0..self.lengthscales.len())
            .map(|i| format!("ln lengthscale[{i}]"))
            .collect();
        v.push("ln signal_variance".into());
        v
    }
}
