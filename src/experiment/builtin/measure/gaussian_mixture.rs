//! `type = "gaussian_mixture"`: a fixed target density.

use documented::{Documented, DocumentedFields};
use kle3_core::linalg::diag;
use kle3_core::{GaussianMixture, ImportanceMeasure, Vector};
use serde::Deserialize;

use crate::experiment::registry::{BuildContext, MeasureSpec};
use crate::experiment::ConfigError;

/// A fixed target: p̃(s) = Σᵢ wᵢ 𝒩(s; mᵢ, Σᵢ) over the search domain.
#[derive(Debug, Deserialize, Documented, DocumentedFields)]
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
    fn build(&self, ctx: &BuildContext<'_>) -> Result<Box<dyn ImportanceMeasure>, ConfigError> {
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
