//! `type = "gaussian_mixture"`: a fixed target density.

use documented::{Documented, DocumentedFields};
use kle3_core::linalg::diag;
use kle3_core::{GaussianMixture, ImportanceMeasure, Vector};
use serde::Deserialize;

use crate::experiment::registry::{BuildContext, MeasureSpec};
use crate::experiment::ConfigError;

/// A fixed target: p̃(s) = Σᵢ wᵢ 𝒩(s; mᵢ, Σᵢ) over the search domain.
#[derive(Debug, Deserialize, Documented, DocumentedFields, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct GaussianMixtureSpec {
    /// Component weights wᵢ (≥ 0).
    pub weights: Vec<f64>,
    /// Component means mᵢ (one list per component, one number per domain component).
    pub means: Vec<Vec<f64>>,
    /// Component covariances Σᵢ as diagonals (one list per component).
    pub covariances: Vec<Vec<f64>>,
}

#[typetag::deserialize(name = "gaussian_mixture")]
impl MeasureSpec for GaussianMixtureSpec {
    fn build(
        &self,
        ctx: &BuildContext<'_>,
        dim: usize,
    ) -> Result<Box<dyn ImportanceMeasure>, ConfigError> {
        // The means first: a mean of the wrong length is the means' error, not the covariances'.
        for (i, m) in self.means.iter().enumerate() {
            if m.len() != dim {
                return Err(ctx.error(format!(
                    "means[{i}]: {} numbers given, expected {dim} (one per search-domain component of [coverage] domain)",
                    m.len()
                )));
            }
        }
        for (i, c) in self.covariances.iter().enumerate() {
            if c.len() != dim {
                return Err(ctx.error(format!(
                    "covariances[{i}]: {} numbers given, expected {dim} (the diagonal over the search domain)",
                    c.len()
                )));
            }
        }
        let m = GaussianMixture::new(
            self.weights.clone(),
            self.means
                .iter()
                .map(|m| Vector::from_column_slice(m))
                .collect(),
            self.covariances.iter().map(|c| diag(c)).collect(),
        )
        .map_err(|e| ctx.error(e))?;
        Ok(Box::new(m))
    }
}
