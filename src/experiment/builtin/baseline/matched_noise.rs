//! `type = "matched_noise"`: the policy plus uniform noise matched to the trial's KL-E3 run.

use documented::{Documented, DocumentedFields};
use serde::Deserialize;

use crate::experiment::baselines::Baseline;
use crate::experiment::registry::{BaselineSpec, BuildContext};
use crate::experiment::ConfigError;

/// The policy plus uniform noise with the trial's KL-E3 mean |u| per control (re-run until within
/// 1 %) or its mean |u − μ(x)|.
#[derive(Debug, Deserialize, Documented, DocumentedFields, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MatchedNoiseSpec {
    /// What is matched: "effort" (mean |u|) or "perturbation" (mean |u − μ(x)|). Default "effort".
    #[serde(default, rename = "match")]
    pub matched: Option<String>,
}

#[typetag::deserialize(name = "matched_noise")]
impl BaselineSpec for MatchedNoiseSpec {
    fn build(&self, ctx: &BuildContext<'_>) -> Result<Baseline, ConfigError> {
        let total_effort = match self.matched.as_deref() {
            None | Some("effort") => true,
            Some("perturbation") => false,
            Some(other) => {
                return Err(ctx.error(format!(
                    "match = \"{other}\": expected \"effort\" (mean |u|) or \"perturbation\" (mean |u − μ(x)|)"
                )))
            }
        };
        Ok(Baseline::MatchedNoise { total_effort })
    }
}
