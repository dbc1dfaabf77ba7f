//! `type = "linearized"` (model only): the world linearised about (x0, u0).

use documented::{Documented, DocumentedFields};
use kle3_core::{Linearized, Plant};
use serde::Deserialize;

use crate::experiment::params::vector_or_zeros;
use crate::experiment::registry::{BuildContext, BuiltPlant, PlantSpec};
use crate::experiment::ConfigError;

/// (model only) The world linearised about (x0, u0): ẋ ≈ f(x0,u0) + A(x − x0) + B(u − u0).
#[derive(Debug, Deserialize, Documented, DocumentedFields, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct LinearizedSpec {
    /// Linearisation state (nx numbers). Default: zeros.
    pub x0: Option<Vec<f64>>,
    /// Linearisation control (nu numbers). Default: zeros.
    pub u0: Option<Vec<f64>>,
}

#[typetag::deserialize(name = "linearized")]
impl PlantSpec for LinearizedSpec {
    fn build(
        &self,
        ctx: &BuildContext<'_>,
        world: Option<&dyn Plant>,
    ) -> Result<BuiltPlant, ConfigError> {
        let w = crate::experiment::params::model_only(
            ctx,
            world,
            "linearized",
            "it linearises the world",
        )?;
        let (nx, nu) = (w.dims().nx, w.dims().nu);
        let x0 = vector_or_zeros(ctx, "x0", self.x0.as_deref(), nx)?;
        let u0 = vector_or_zeros(ctx, "u0", self.u0.as_deref(), nu)?;
        let lin = Linearized::new(w, &x0, &u0).map_err(|e| ctx.error(e))?;
        Ok((Box::new(lin), x0))
    }
}
