//! `type = "gp_variance"`.

use documented::{Documented, DocumentedFields};
use kle3_core::{GpVariance, ImportanceMeasure};
use serde::Deserialize;

use crate::experiment::registry::{BuildContext, MeasureSpec};
use crate::experiment::ConfigError;

/// The learner's predictive variance at s.
#[derive(Debug, Deserialize, Documented, DocumentedFields, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct GpVarianceSpec {}

#[typetag::deserialize(name = "gp_variance")]
impl MeasureSpec for GpVarianceSpec {
    fn build(
        &self,
        _: &BuildContext<'_>,
        _: usize,
    ) -> Result<Box<dyn ImportanceMeasure>, ConfigError> {
        Ok(Box::new(GpVariance))
    }
}
