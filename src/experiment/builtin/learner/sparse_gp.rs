//! `type = "sparse_gp"`: the incremental sparse GP.

use documented::{Documented, DocumentedFields};
use kle3_core::gp::{Rbf, SparseGp};
use kle3_core::{Learner, Vector};
use serde::Deserialize;

use crate::experiment::params::check_len;
use crate::experiment::registry::{BuildContext, LearnerSpec};
use crate::experiment::ConfigError;

/// Incremental sparse GP with an RBF-ARD kernel and a budget of stored points, replaced by
/// linear independence δ (max–min).
#[derive(Debug, Deserialize, Documented, DocumentedFields, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SparseGpSpec {
    /// RBF lengthscales (one per input, or one for all) [input units].
    pub lengthscales: Vec<f64>,
    /// Signal variance s² [output units²].
    pub signal_variance: f64,
    /// Noise variance σ² [output units²].
    pub noise_variance: f64,
    /// Budget M: the most points stored.
    pub budget: usize,
    /// η: observations with δ(z) ≤ η·s² are not stored. Default 0.
    #[serde(default)]
    pub novelty_threshold: f64,
}

#[typetag::deserialize(name = "sparse_gp")]
impl LearnerSpec for SparseGpSpec {
    fn build(
        &self,
        ctx: &BuildContext<'_>,
        d: usize,
        outputs: usize,
    ) -> Result<Box<dyn Learner>, ConfigError> {
        let ls = if self.lengthscales.len() == 1 {
            vec![self.lengthscales[0]; d]
        } else {
            self.lengthscales.clone()
        };
        check_len(ctx, "lengthscales", &ls, d)?;
        let k = Rbf::new(Vector::from_vec(ls), self.signal_variance).map_err(|e| ctx.error(e))?;
        let gp = SparseGp::new(k, self.noise_variance, self.budget, outputs)
            .and_then(|g| g.with_novelty_threshold(self.novelty_threshold))
            .map_err(|e| ctx.error(e))?;
        Ok(Box::new(gp))
    }
}
