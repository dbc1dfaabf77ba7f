//! A learned GP on disk (JSON): hyper-parameters, names and the stored set — what a run writes
//! and `[model] type = "gp"` reads.

use serde::{Deserialize, Serialize};

use super::kernel::Rbf;
use super::sparse_gp::SparseGp;
use crate::linalg::Vector;

/// The `format` of a GP file this version reads and writes.
pub const GP_FORMAT: &str = "kle3-gp-1";

/// A sparse GP with an RBF kernel, as stored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GpFile {
    /// Always [`GP_FORMAT`].
    pub format: String,
    /// The input names (length D): state and control names of the plant it was learned on.
    pub input_names: Vec<String>,
    /// The output names (length p): `<state>_rate` for a learned ẋ component.
    pub output_names: Vec<String>,
    /// RBF lengthscales (length D) [input units].
    pub lengthscales: Vec<f64>,
    /// Signal variance s² [output units²].
    pub signal_variance: f64,
    /// Noise variance σ² in use [output units²].
    pub noise_variance: f64,
    /// The stored inputs zᵢ (M rows of D).
    pub inputs: Vec<Vec<f64>>,
    /// The stored targets yᵢ (M rows of p).
    pub targets: Vec<Vec<f64>>,
}

impl GpFile {
    /// The file of an RBF sparse GP's current stored set.
    pub fn of(gp: &SparseGp<Rbf>, input_names: &[String], output_names: &[String]) -> Self {
        Self {
            format: GP_FORMAT.into(),
            input_names: input_names.to_vec(),
            output_names: output_names.to_vec(),
            lengthscales: gp.kernel().lengthscales.as_slice().to_vec(),
            signal_variance: gp.kernel().signal_variance,
            noise_variance: gp.noise_variance(),
            inputs: gp.inputs().iter().map(|z| z.as_slice().to_vec()).collect(),
            targets: gp.targets().iter().map(|y| y.as_slice().to_vec()).collect(),
        }
    }

    /// The GP again: the stored points added in order (budget = their number, so none is
    /// replaced). Its mean equals the saved GP's up to rounding.
    pub fn to_gp(&self) -> Result<SparseGp<Rbf>, String> {
        if self.format != GP_FORMAT {
            return Err(format!("format `{}`: expected `{GP_FORMAT}`", self.format));
        }
        let (d, p) = (self.input_names.len(), self.output_names.len());
        if self.lengthscales.len() != d {
            return Err(format!(
                "lengthscales: {} numbers for {d} inputs",
                self.lengthscales.len()
            ));
        }
        if self.inputs.is_empty() || self.inputs.len() != self.targets.len() {
            return Err(format!(
                "{} inputs and {} targets: expected the same number, at least one",
                self.inputs.len(),
                self.targets.len()
            ));
        }
        let kernel = Rbf::new(
            Vector::from_vec(self.lengthscales.clone()),
            self.signal_variance,
        )
        .map_err(|e| e.to_string())?;
        let mut gp = SparseGp::new(kernel, self.noise_variance, self.inputs.len(), p)
            .map_err(|e| e.to_string())?;
        for (i, (z, y)) in self.inputs.iter().zip(&self.targets).enumerate() {
            if z.len() != d || y.len() != p {
                return Err(format!(
                    "stored point {i}: {} inputs and {} targets, expected {d} and {p}",
                    z.len(),
                    y.len()
                ));
            }
            gp.add(&Vector::from_vec(z.clone()), &Vector::from_vec(y.clone()))
                .map_err(|e| format!("stored point {i}: {e}"))?;
        }
        Ok(gp)
    }
}
