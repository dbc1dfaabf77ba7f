//! `type = "policy_only"`: the equilibrium policy alone (the default baseline).

use documented::{Documented, DocumentedFields};
use serde::Deserialize;

use crate::experiment::baselines::Baseline;
use crate::experiment::registry::{BaselineSpec, BuildContext};
use crate::experiment::ConfigError;

/// The equilibrium policy alone (the default when no `[baseline]` is given).
#[derive(Debug, Deserialize, Documented, DocumentedFields, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PolicyOnlySpec {}

#[typetag::deserialize(name = "policy_only")]
impl BaselineSpec for PolicyOnlySpec {
    fn build(&self, _: &BuildContext<'_>) -> Result<Baseline, ConfigError> {
        Ok(Baseline::PolicyOnly)
    }
}
