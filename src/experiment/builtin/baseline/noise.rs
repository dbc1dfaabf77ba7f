//! `type = "noise"`: the policy plus uniform noise, a fixed fraction of the control range.

use documented::{Documented, DocumentedFields};
use serde::Deserialize;

use crate::experiment::baselines::Baseline;
use crate::experiment::registry::{BaselineSpec, BuildContext};
use crate::experiment::ConfigError;

/// The policy plus uniform noise of ± fraction·(range/2) on each bounded control ("motor babble").
#[derive(Debug, Deserialize, Documented, DocumentedFields, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct NoiseSpec {
    /// The noise amplitude as a fraction of half the control range, in [0, 1].
    pub fraction: f64,
}

#[typetag::deserialize(name = "noise")]
impl BaselineSpec for NoiseSpec {
    fn build(&self, ctx: &BuildContext<'_>) -> Result<Baseline, ConfigError> {
        if !(self.fraction.is_finite() && (0.0..=1.0).contains(&self.fraction)) {
            return Err(ctx.error(format!(
                "fraction = {}: expected a value in [0, 1]",
                self.fraction
            )));
        }
        Ok(Baseline::Noise {
            fraction: self.fraction,
        })
    }
}
