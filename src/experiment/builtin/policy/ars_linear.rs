//! `type = "ars_linear"`: the linear policy `kle3 train` learned by augmented random search.

use documented::{Documented, DocumentedFields};
use kle3_core::ars::{ArsLinearPolicy, PolicyFile};
use kle3_core::{EquilibriumPolicy, Plant, Vector};
use serde::Deserialize;

use crate::experiment::registry::{BuildContext, PolicySpec};
use crate::experiment::ConfigError;

fn yes() -> bool {
    true
}

/// u = sat(M (y − ȳ) ⊘ σ_y) from a `kle3 train` policy file. Its Lyapunov function solves the
/// Lyapunov equation A_yᵀP + PA_y = −diag(1/σ_y²) for the model's linearisation closed with the
/// policy (A_y: the observed states' block) about the closed loop's equilibrium. It certifies
/// the unsaturated linearised closed loop on the model, not the world, saturation or the
/// unobserved states.
#[derive(Debug, Deserialize, Documented, DocumentedFields, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ArsLinearSpec {
    /// The policy file (JSON from `kle3 train`), relative to the experiment file.
    pub file: String,
    /// Derive the Lyapunov function (refusing a closed loop the model says is unstable); false
    /// runs without one (no certificate, no window guard). Default true.
    #[serde(default = "yes")]
    pub certify: bool,
}

#[typetag::deserialize(name = "ars_linear")]
impl PolicySpec for ArsLinearSpec {
    fn build(
        &self,
        ctx: &BuildContext<'_>,
        model: &dyn Plant,
    ) -> Result<Box<dyn EquilibriumPolicy>, ConfigError> {
        let path = ctx.file.resolve(&self.file);
        let err = |m: String| ctx.error(format!("file: {}: {m}", path.display()));
        let text = kle3_core::text::read_text(&path).map_err(|e| err(e.placed()))?;
        let f: PolicyFile = serde_json::from_str(&text).map_err(|e| err(e.to_string()))?;
        let d = model.dims();
        let mut pol = ArsLinearPolicy::from_file(&f, &d.state_names, &d.control_names)
            .map_err(|e| err(e.to_string()))?;
        if self.certify {
            pol.certify_on(
                model,
                &Vector::from_vec(f.equilibrium.clone()),
                &f.state_std,
            )
            .map_err(|e| {
                err(format!(
                    "{e} (set certify = false to run without a certificate)"
                ))
            })?;
        }
        Ok(Box::new(pol))
    }
}
