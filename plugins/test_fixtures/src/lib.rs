//! Test fixture plugin: a plant type whose factory panics, and a learner that panics when it
//! observes (the host must report both and go on).

use kle3_core::plugin::FromParams;
use kle3_core::{Bounds, Dims, Learner, LearnerError, Observed, Plant, Prediction, Vector};

/// Never built: its factory panics.
pub struct Panicking(Dims, Bounds);

impl FromParams for Panicking {
    fn from_params(_: &serde_json::Value) -> Result<Self, String> {
        panic!("this factory always panics")
    }
}

impl Plant for Panicking {
    fn dims(&self) -> &Dims {
        &self.0
    }
    fn control_bounds(&self) -> &Bounds {
        &self.1
    }
    fn dynamics(&self, _: &Vector, _: &Vector, _: &mut Vector) {}
}

/// A one-input learner that predicts 0 and panics in `observe`.
pub struct PanickingLearner;

impl FromParams for PanickingLearner {
    fn from_params(_: &serde_json::Value) -> Result<Self, String> {
        Ok(Self)
    }
}

impl Learner for PanickingLearner {
    fn input_dim(&self) -> usize {
        1
    }
    fn output_dim(&self) -> usize {
        1
    }
    fn observe(&mut self, _: &Vector, _: &Vector) -> Result<Observed, LearnerError> {
        panic!("this learner always panics when it observes")
    }
    fn predict(&self, _: &Vector) -> Prediction {
        Prediction {
            mean: Vector::zeros(1),
            variance: Vector::from_element(1, 1.0),
        }
    }
    fn novelty(&self, _: &Vector) -> f64 {
        1.0
    }
}

kle3_core::export_plugin!(
    name = "test_fixtures",
    plants = [("panicking_plant", "none", Panicking)],
    learners = [("panicking_learner", "none", PanickingLearner)],
);
