//! `type = "state_derivative"`: finite-difference rates of chosen state components.

use std::sync::Arc;

use documented::{Documented, DocumentedFields};
use kle3_core::{Dims, Vector};
use serde::Deserialize;

use crate::experiment::measurement::Measurement;
use crate::experiment::params::state_index;
use crate::experiment::registry::{BuildContext, MeasurementSpec};
use crate::experiment::ConfigError;

/// y = Δx/Δt of the state components `components` over each step, + noise (exactly: ẋ of them).
#[derive(Debug, Deserialize, Documented, DocumentedFields, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct StateDerivativeSpec {
    /// The state components (names of the world's states) whose rates are measured.
    pub components: Vec<String>,
    /// Amplitude a of uniform measurement noise U[−a, a] [state units/s]. Default 0.
    #[serde(default)]
    pub noise: f64,
}

#[derive(Debug)]
struct StateDerivative {
    components: Vec<usize>,
    noise: f64,
}

impl Measurement for StateDerivative {
    fn outputs(&self) -> usize {
        self.components.len()
    }
    fn truth(&self, x: &Vector, next: &Vector, dt: f64) -> Vector {
        Vector::from_iterator(
            self.components.len(),
            self.components.iter().map(|&c| (next[c] - x[c]) / dt),
        )
    }
    fn noise(&self) -> f64 {
        self.noise
    }
    fn output_names(&self, dims: &Dims) -> Vec<String> {
        self.components
            .iter()
            .map(|&c| format!("{}_rate", dims.state_names[c]))
            .collect()
    }
    fn exact(&self, world: &dyn kle3_core::Plant, x: &Vector, u: &Vector) -> Vector {
        let mut xdot = Vector::zeros(x.len());
        world.dynamics(x, u, &mut xdot);
        Vector::from_iterator(
            self.components.len(),
            self.components.iter().map(|&c| xdot[c]),
        )
    }
}

#[typetag::deserialize(name = "state_derivative")]
impl MeasurementSpec for StateDerivativeSpec {
    fn build(
        &self,
        ctx: &BuildContext<'_>,
        dims: &Dims,
    ) -> Result<Arc<dyn Measurement>, ConfigError> {
        crate::experiment::params::check_noise(ctx, self.noise)?;
        crate::experiment::params::distinct_names(ctx, "components", &self.components)?;
        let components = self
            .components
            .iter()
            .map(|c| state_index(ctx, "component", c, dims))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Arc::new(StateDerivative {
            components,
            noise: self.noise,
        }))
    }
}
