//! `type = "uniform"`.

use documented::{Documented, DocumentedFields};
use kle3_core::{ImportanceMeasure, UniformImportance};
use serde::Deserialize;

use crate::experiment::registry::{BuildContext, MeasureSpec};
use crate::experiment::ConfigError;

/// p̃(s) = 1 everywhere in the domain (the default when `[measure]` is absent).
#[derive(Debug, Deserialize, Documented, DocumentedFields, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct UniformSpec {}

#[typetag::deserialize(name = "uniform")]
impl MeasureSpec for UniformSpec {
    fn build(
        &self,
        _: &BuildContext<'_>,
        _: usize,
    ) -> Result<Box<dyn ImportanceMeasure>, ConfigError> {
        Ok(Box::new(UniformImportance))
    }
}
