//! `type = "none"`: no task cost (pure coverage); the default `[task]`.

use documented::{Documented, DocumentedFields};
use kle3_core::{Matrix, Plant, QuadraticCost, TaskCost, Vector};
use serde::Deserialize;

use crate::experiment::registry::{BuildContext, TaskSpec};
use crate::experiment::ConfigError;

/// No task cost (pure coverage): ℓ = m = 0. The default when `[task]` is absent.
#[derive(Debug, Default, Deserialize, Documented, DocumentedFields, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct NoTaskSpec {}

#[typetag::deserialize(name = "none")]
impl TaskSpec for NoTaskSpec {
    fn build(&self, _: &BuildContext<'_>, m: &dyn Plant) -> Result<Box<dyn TaskCost>, ConfigError> {
        let (nx, nu) = (m.dims().nx, m.dims().nu);
        Ok(Box::new(
            QuadraticCost::new(
                Matrix::zeros(nx, nx),
                Matrix::zeros(nu, nu),
                Matrix::zeros(nx, nx),
                Vector::zeros(nx),
                Vector::zeros(nu),
            )
            .expect("zeros"),
        ))
    }
}
