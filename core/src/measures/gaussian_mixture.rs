use crate::importance::ImportanceMeasure;
use crate::learner::Learner;
use crate::linalg::{check_pd, check_shape, Matrix, MatrixError, Vector};

/// A fixed target p̃(s) = Σ_c w_c 𝒩(s; μ_c, Σ_c), for pure coverage without a learner.
#[derive(Debug, Clone)]
pub struct GaussianMixture {
    weights: Vec<f64>,
    means: Vec<Vector>,
    /// Inverse Cholesky factors L_c⁻¹ and normalisers w_c / ((2π)^{d/2} |Σ_c|^{1/2}).
    l_inv: Vec<Matrix>,
    norm: Vec<f64>,
}

/// Why a mixture was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MixtureError {
    /// Lengths disagree or nothing given.
    #[error("gaussian mixture: {0}")]
    Shape(String),
    /// A weight is negative or not finite.
    #[error("gaussian mixture: weights[{index}] = {value}: expected a finite value ≥ 0")]
    Weight { index: usize, value: f64 },
    /// A covariance is not SPD.
    #[error(transparent)]
    Covariance(#[from] MatrixError),
}

impl GaussianMixture {
    /// From weights (≥ 0), means (length d each) and covariances (d×d SPD each).
    pub fn new(
        weights: Vec<f64>,
        means: Vec<Vector>,
        covariances: Vec<Matrix>,
    ) -> Result<Self, MixtureError> {
        if weights.is_empty() || weights.len() != means.len() || means.len() != covariances.len() {
            return Err(MixtureError::Shape(format!(
                "{} weights, {} means and {} covariances: expected the same number, at least 1",
                weights.len(),
                means.len(),
                covariances.len()
            )));
        }
        // All zero is a density of zero everywhere: the coverage target p/∫p is 0/0 (it was
        // accepted, and every run then planned on a NaN target).
        if weights.iter().all(|w| *w == 0.0) {
            return Err(MixtureError::Shape(format!(
                "weights = {weights:?}: all zero; expected at least one > 0"
            )));
        }
        let d = means[0].len();
        let mut l_inv = Vec::new();
        let mut norm = Vec::new();
        for (c, ((w, mu), cov)) in weights.iter().zip(&means).zip(&covariances).enumerate() {
            if !(w.is_finite() && *w >= 0.0) {
                return Err(MixtureError::Weight {
                    index: c,
                    value: *w,
                });
            }
            if mu.len() != d {
                return Err(MixtureError::Shape(format!(
                    "means[{c}] has length {}, expected {d}",
                    mu.len()
                )));
            }
            let name = format!("covariances[{c}]");
            check_shape(&name, cov, d, d)?;
            check_pd(&name, cov)?;
            let l = cov.clone().cholesky().expect("checked SPD").l();
            let det_sqrt: f64 = l.diagonal().iter().product();
            l_inv.push(
                l.solve_lower_triangular(&Matrix::identity(d, d))
                    .expect("invertible"),
            );
            norm.push(w / ((2.0 * std::f64::consts::PI).powf(d as f64 / 2.0) * det_sqrt));
        }
        Ok(Self {
            weights,
            means,
            l_inv,
            norm,
        })
    }

    /// The density at s.
    pub fn density(&self, s: &Vector) -> f64 {
        let mut p = 0.0;
        for c in 0..self.weights.len() {
            let z = &self.l_inv[c] * (s - &self.means[c]);
            p += self.norm[c] * (-0.5 * z.norm_squared()).exp();
        }
        p
    }
}

impl ImportanceMeasure for GaussianMixture {
    fn evaluate(&self, _learner: &dyn Learner, s: &[Vector], out: &mut [f64]) {
        for (si, o) in s.iter().zip(out.iter_mut()) {
            *o = self.density(si);
        }
    }
}
