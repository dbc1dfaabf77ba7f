//! `type = "shape_height"`: the height of a sinusoidal shape under one state component.

use std::sync::Arc;

use documented::{Documented, DocumentedFields};
use kle3_core::{Dims, Vector};
use serde::Deserialize;

use crate::experiment::measurement::Measurement;
use crate::experiment::params::state_index;
use crate::experiment::registry::{BuildContext, MeasurementSpec};
use crate::experiment::ConfigError;

/// y = amplitude·sin(2π s / wavelength) + noise, s the state component `component` after the step.
#[derive(Debug, Deserialize, Documented, DocumentedFields, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ShapeHeightSpec {
    /// The state component s the shape lies under (a state name of the world).
    pub component: String,
    /// Amplitude of the shape \[m\].
    pub amplitude: f64,
    /// Wavelength of the shape [units of s].
    pub wavelength: f64,
    /// Amplitude a of uniform measurement noise U[−a, a] \[m\]. Default 0.
    #[serde(default)]
    pub noise: f64,
}

#[derive(Debug)]
struct ShapeHeight {
    component: usize,
    amplitude: f64,
    wavelength: f64,
    noise: f64,
}

impl Measurement for ShapeHeight {
    fn outputs(&self) -> usize {
        1
    }
    fn truth(&self, _x: &Vector, next: &Vector, _dt: f64) -> Vector {
        Vector::from_element(1, self.shape_height(next[self.component]))
    }
    fn noise(&self) -> f64 {
        self.noise
    }
    fn exact(&self, _world: &dyn kle3_core::Plant, x: &Vector, _u: &Vector) -> Vector {
        Vector::from_element(1, self.shape_height(x[self.component]))
    }
    fn shape_component(&self) -> Option<usize> {
        Some(self.component)
    }
    fn shape_height(&self, s: f64) -> f64 {
        self.amplitude * (2.0 * std::f64::consts::PI * s / self.wavelength).sin()
    }
}

#[typetag::deserialize(name = "shape_height")]
impl MeasurementSpec for ShapeHeightSpec {
    fn build(
        &self,
        ctx: &BuildContext<'_>,
        dims: &Dims,
    ) -> Result<Arc<dyn Measurement>, ConfigError> {
        if !(self.wavelength.is_finite() && self.wavelength > 0.0) {
            return Err(ctx.error(format!(
                "wavelength = {}: expected a finite value > 0 [m]",
                self.wavelength
            )));
        }
        if !self.amplitude.is_finite() {
            return Err(ctx.error(format!(
                "amplitude = {}: expected a finite value",
                self.amplitude
            )));
        }
        crate::experiment::params::check_noise(ctx, self.noise)?;
        Ok(Arc::new(ShapeHeight {
            component: state_index(ctx, "component", &self.component, dims)?,
            amplitude: self.amplitude,
            wavelength: self.wavelength,
            noise: self.noise,
        }))
    }
}
