//! `type = "lqr"`: continuous-time LQR on the model linearised at (x0, u0).

use documented::{Documented, DocumentedFields};
use kle3_core::linalg::diag;
use kle3_core::{EquilibriumPolicy, LqrPolicy, Matrix, Plant, Vector};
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
    /// Equilibrium control: nu numbers, or `"gravity"` — the control that holds x0 at rest
    /// (least squares on f(x0, u) = 0; for an arm the RNEA gravity torque at x0 through the
    /// actuators), refused when x0 cannot be held. Default: zeros.
    pub u0: Option<U0>,
}

/// `u0`: numbers or a rule.
#[derive(Debug, Clone, Deserialize, schemars::JsonSchema)]
#[serde(untagged)]
pub enum U0 {
    /// nu numbers.
    Values(Vec<f64>),
    /// `"gravity"`.
    Rule(String),
}

/// The control that holds `x0` at rest on `model`: u minimising ‖f(x0, u)‖ (f affine in u
/// about 0: f(x0, 0) + f_u u), with the residual.
fn holding_control(model: &dyn Plant, x0: &Vector) -> (Vector, f64) {
    let (nx, nu) = (model.dims().nx, model.dims().nu);
    let u = Vector::zeros(nu);
    let mut f0 = Vector::zeros(nx);
    model.dynamics(x0, &u, &mut f0);
    let (mut fx, mut fu) = (Matrix::zeros(nx, nx), Matrix::zeros(nx, nu));
    model.jacobians(x0, &u, &mut fx, &mut fu);
    let u0 = fu
        .clone()
        .svd(true, true)
        .solve(&(-&f0), 1e-12 * fu.amax().max(1e-300))
        .unwrap_or_else(|_| Vector::zeros(nu));
    let mut r = Vector::zeros(nx);
    model.dynamics(x0, &u0, &mut r);
    (u0, r.amax())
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
        let u0 = match &self.u0 {
            None => Vector::zeros(nu),
            Some(U0::Values(v)) => vector_or_zeros(ctx, "u0", Some(v), nu)?,
            Some(U0::Rule(r)) if r == "gravity" => {
                let (u0, residual) = holding_control(model, &x0);
                let scale = 1.0 + u0.amax();
                if residual.is_nan() || residual > 1e-6 * scale {
                    return Err(ctx.error(format!(
                        "u0 = \"gravity\": no control holds x0 at rest (the best leaves |ẋ| = {residual:.3e}: an unactuated joint is loaded); give u0 as numbers or another x0"
                    )));
                }
                u0
            }
            Some(U0::Rule(r)) => {
                return Err(ctx.error(format!("u0 = \"{r}\": expected nu numbers or \"gravity\"")))
            }
        };
        let pol = LqrPolicy::about(model, &x0, &u0, &diag(&self.q), &diag(&self.r))
            .map_err(|e| ctx.error(format!("lqr: {e}")))?;
        Ok(Box::new(pol))
    }
}
