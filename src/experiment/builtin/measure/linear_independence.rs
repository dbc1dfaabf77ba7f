//! `type = "linear_independence"`.

use documented::{Documented, DocumentedFields};
use kle3_core::{ImportanceMeasure, LinearIndependence};
use serde::Deserialize;

use crate::experiment::registry::{BuildContext, MeasureSpec};
use crate::experiment::ConfigError;

/// δ(s) = k(s,s) − kᵀK⁻¹k from the learner: how linearly independent s is of the stored set.
#[derive(Debug, Deserialize, Documented, DocumentedFields, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct LinearIndependenceSpec {}

#[typetag::deserialize(name = "linear_independence")]
impl MeasureSpec for LinearIndependenceSpec {
    fn build(
        &self,
        _: &BuildContext<'_>,
        _: usize,
    ) -> Result<Box<dyn ImportanceMeasure>, ConfigError> {
        Ok(Box::new(LinearIndependence))
    }
}
