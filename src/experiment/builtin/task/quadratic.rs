//! `type = "quadratic"`: a quadratic running and terminal cost about a reference.

use documented::{Documented, DocumentedFields};
use kle3_core::linalg::diag;
use kle3_core::{Plant, QuadraticCost, TaskCost, Vector, WithLinearTerm};
use serde::Deserialize;

use crate::experiment::params::{check_len, vector_or_zeros};
use crate::experiment::registry::{BuildContext, TaskSpec};
use crate::experiment::ConfigError;

/// ℓ = ½(x − x_ref)ᵀQ(x − x_ref) + ½uᵀRu + gᵀx, m = ½(x − x_ref)ᵀQf(x − x_ref).
#[derive(Debug, Deserialize, Documented, DocumentedFields, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct QuadraticSpec {
    /// Q, diagonal (nx numbers).
    pub q: Vec<f64>,
    /// R, diagonal (nu numbers). Default: zeros.
    #[serde(default)]
    pub r: Option<Vec<f64>>,
    /// Qf, diagonal (nx numbers). Default: zeros.
    #[serde(default)]
    pub qf: Option<Vec<f64>>,
    /// Reference state (nx numbers). Default: zeros.
    #[serde(default)]
    pub x_ref: Option<Vec<f64>>,
    /// g: a linear term gᵀx (nx numbers; a negative entry rewards that state, e.g. −2 on a
    /// forward velocity). Default: zeros.
    #[serde(default)]
    pub linear: Option<Vec<f64>>,
}

#[typetag::deserialize(name = "quadratic")]
impl TaskSpec for QuadraticSpec {
    fn build(
        &self,
        ctx: &BuildContext<'_>,
        m: &dyn Plant,
    ) -> Result<Box<dyn TaskCost>, ConfigError> {
        let (nx, nu) = (m.dims().nx, m.dims().nu);
        check_len(ctx, "q", &self.q, nx)?;
        let r = self.r.clone().unwrap_or_else(|| vec![0.0; nu]);
        check_len(ctx, "r", &r, nu)?;
        let qf = self.qf.clone().unwrap_or_else(|| vec![0.0; nx]);
        check_len(ctx, "qf", &qf, nx)?;
        let x_ref = vector_or_zeros(ctx, "x_ref", self.x_ref.as_deref(), nx)?;
        let cost = QuadraticCost::new(diag(&self.q), diag(&r), diag(&qf), x_ref, Vector::zeros(nu))
            .map_err(|e| ctx.error(format!("quadratic: {e}")))?;
        Ok(match &self.linear {
            None => Box::new(cost),
            Some(g) => {
                let g = vector_or_zeros(ctx, "linear", Some(g), nx)?;
                Box::new(WithLinearTerm { cost, g })
            }
        })
    }
}
