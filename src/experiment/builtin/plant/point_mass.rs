//! `type = "point_mass"`: a double integrator in 1–3 dimensions.

use documented::{Documented, DocumentedFields};
use kle3_core::{Bounds, Dims, LinearPlant, Matrix, Plant};
use serde::Deserialize;

use crate::experiment::params::initial;
use crate::experiment::registry::{BuildContext, BuiltPlant, PlantSpec};
use crate::experiment::ConfigError;

/// A point mass (double integrator): states x, y, z and their rates, controls the accelerations.
#[derive(Debug, Deserialize, Documented, DocumentedFields, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PointMassSpec {
    /// Dimensions, 1–3. Default 2.
    #[serde(default = "two")]
    pub dims: usize,
    /// Symmetric acceleration limit [m/s²].
    pub accel_limit: f64,
    /// Initial state (positions then velocities). Default: zeros.
    pub initial_state: Option<Vec<f64>>,
}

fn two() -> usize {
    2
}

#[typetag::deserialize(name = "point_mass")]
impl PlantSpec for PointMassSpec {
    fn build(
        &self,
        ctx: &BuildContext<'_>,
        _: Option<&dyn Plant>,
    ) -> Result<BuiltPlant, ConfigError> {
        if !(1..=3).contains(&self.dims) {
            return Err(ctx.error(format!("dims = {}: expected 1, 2 or 3", self.dims)));
        }
        if !(self.accel_limit.is_finite() && self.accel_limit > 0.0) {
            return Err(ctx.error(format!(
                "accel_limit = {}: expected a finite value > 0",
                self.accel_limit
            )));
        }
        let d = self.dims;
        let mut a = Matrix::zeros(2 * d, 2 * d);
        let mut b = Matrix::zeros(2 * d, d);
        for i in 0..d {
            a[(i, d + i)] = 1.0;
            b[(d + i, i)] = 1.0;
        }
        let axes = ["x", "y", "z"];
        let states: Vec<String> = (0..d)
            .map(|i| axes[i].to_string())
            .chain((0..d).map(|i| format!("{}_dot", axes[i])))
            .collect();
        let controls: Vec<String> = (0..d).map(|i| format!("a{}", axes[i])).collect();
        let plant = LinearPlant::new(a, b)
            .and_then(|pl| {
                pl.with_dims(Dims::named(states, controls).second_order(d).with_units(
                    (0..2 * d).map(|i| if i < d { "m" } else { "m/s" }),
                    (0..d).map(|_| "m/s²"),
                ))
            })
            .and_then(|pl| pl.with_bounds(Bounds::symmetric(d, self.accel_limit).expect("checked")))
            .map_err(|e| ctx.error(e))?;
        Ok((
            Box::new(plant),
            initial(ctx, self.initial_state.as_deref(), 2 * d)?,
        ))
    }
}
