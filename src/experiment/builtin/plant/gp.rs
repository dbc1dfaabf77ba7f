//! `type = "gp"` (model only): a GP a run learned and saved (`learned_model.json`) as the
//! planning model.

use documented::{Documented, DocumentedFields};
use kle3_core::explore::Component;
use kle3_core::gp::{GpFile, GpModel, Rate};
use kle3_core::{Plant, Vector};
use serde::Deserialize;

use crate::experiment::params::unknown_component;
use crate::experiment::registry::{BuildContext, BuiltPlant, PlantSpec};
use crate::experiment::ConfigError;

/// (model only) A learned GP from a run's `learned_model.json`: ẋ of the states it learned
/// (outputs `<state>_rate`) is its mean at the inputs it was trained on (the world's states and
/// controls by name); a mechanical world's positions that it did not learn move with their
/// velocities (q̇ = v). Jacobians are exact (the kernel's derivatives).
#[derive(Debug, Deserialize, Documented, DocumentedFields, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct GpModelSpec {
    /// The GP file, relative to the experiment file.
    pub file: String,
}

#[typetag::deserialize(name = "gp")]
impl PlantSpec for GpModelSpec {
    fn build(
        &self,
        ctx: &BuildContext<'_>,
        world: Option<&dyn Plant>,
    ) -> Result<BuiltPlant, ConfigError> {
        let w =
            crate::experiment::params::model_only(ctx, world, "gp", "it needs the world's names")?;
        let dims = w.dims().clone();
        let path = ctx.file.resolve(&self.file);
        let err = |m: String| ctx.error(format!("file: {}: {m}", path.display()));
        let text = kle3_core::text::read_text(&path).map_err(|e| err(e.placed()))?;
        let f: GpFile = serde_json::from_str(&text).map_err(|e| err(e.to_string()))?;
        // A name twice (input_names with `rootz` for `rooty`) was accepted: the model then fed
        // one state into two inputs and none into the other.
        for (what, names) in [
            ("input_names", &f.input_names),
            ("output_names", &f.output_names),
        ] {
            if let Some(m) = crate::experiment::params::twice(what, names) {
                return Err(err(m));
            }
        }
        let inputs = f
            .input_names
            .iter()
            .map(|n| {
                if let Some(i) = dims.state_names.iter().position(|s| s == n) {
                    Ok(Component::State(i))
                } else if let Some(i) = dims.control_names.iter().position(|s| s == n) {
                    Ok(Component::Control(i))
                } else {
                    Err(unknown_component(ctx, "file's input_names", n, &dims))
                }
            })
            .collect::<Result<Vec<_>, _>>()?;
        let mut rates = Vec::with_capacity(dims.nx);
        for (i, name) in dims.state_names.iter().enumerate() {
            let out = format!("{name}_rate");
            if let Some(o) = f.output_names.iter().position(|n| *n == out) {
                rates.push(Rate::Gp(o));
            } else if let Some(nq) = dims.nq.filter(|nq| i < *nq) {
                rates.push(Rate::State(nq + i));
            } else {
                return Err(err(format!(
                    "the GP does not predict `{out}` (its outputs: {}), and `{name}` is not a position whose rate is a velocity",
                    f.output_names.join(", ")
                )));
            }
        }
        let gp = f.to_gp().map_err(err)?;
        let model =
            GpModel::new(gp, inputs, rates, dims, w.control_bounds().clone()).map_err(err)?;
        let nx = model.dims().nx;
        Ok((Box::new(model), Vector::zeros(nx)))
    }
}
