//! `type = "lqr"`: continuous-time LQR on the model linearised at (x0, u0).

use documented::{Documented, DocumentedFields};
use kle3_core::linalg::diag;
use kle3_core::{EquilibriumPolicy, LqrPolicy, Plant};
use serde::Deserialize;

use crate::experiment::params::{check_len, vector_or_zeros};
use crate::experiment::registry::{BuildContext, PolicySpec};
use crate::experiment::ConfigError;

/// Continuous LQR on the model linearised at (x0, u0); V(x) = (x − x0)ᵀP(x − x0).
#[derive(Debug, Deserialize, Documented, DocumentedFields, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct LqrSpec {
    /// Q, diagonal (nx numbers).
    pub q: Vec<f64>,
    /// R, diagonal (nu numbers).
    pub r: Vec<f64>,
    /// Equilibrium state (nx numbers). Default: zeros.
    pub x0: Option<Vec<f64>>,
    /// Equilibrium control (nu numbers). Default: zeros.
    pub u0: Option<Vec<f64>>,
}

#[typetag::deserialize(name = "lqr")]
impl PolicySpec for LqrSpec {
    fn build(
        &self,
        ctx: &BuildContext<'_>,
        model: &dyn Plant,
    ) -> Result<Box<dyn EquilibriumPolicy>, ConfigError> {
        let (nx, nu) = (model.dims().nx, model.dims().nu);
        check_len(ctx, "q", &self.q, nx)?;
        check_len(ctx, "r", &self.r, nu)?;
        let x0 = vector_or_zeros(ctx, "x0", self.x0.as_deref(), nx)?;
        let u0 = vector_or_zeros(ctx, "u0", self.u0.as_deref(), nu)?;
        let pol = LqrPolicy::about(model, &x0, &u0, &diag(&self.q), &diag(&self.r))
            .map_err(|e| ctx.error(format!("lqr: {e}")))?;
        Ok(Box::new(pol))
    }
}
