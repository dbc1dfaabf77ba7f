//! `type = "urdf"`: a robot from a URDF file and its robot config.

use documented::{Documented, DocumentedFields};
use kle3_core::Plant;
use kle3_robots::RigidBodyPlant;
use serde::Deserialize;

use crate::experiment::params::initial;
use crate::experiment::registry::{BuildContext, BuiltPlant, PlantSpec};
use crate::experiment::ConfigError;

/// A URDF robot: rigid-body dynamics (ABA) with the actuation, damping and contacts of its config.
#[derive(Debug, Deserialize, Documented, DocumentedFields, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct UrdfSpec {
    /// The URDF file, relative to the experiment file.
    pub file: String,
    /// The robot config (TOML beside the URDF: actuators, armature, contacts). Default: none.
    pub config: Option<String>,
    /// Initial state (q then q̇). Default: zeros.
    pub initial_state: Option<Vec<f64>>,
}

#[typetag::deserialize(name = "urdf")]
impl PlantSpec for UrdfSpec {
    fn build(
        &self,
        ctx: &BuildContext<'_>,
        _: Option<&dyn Plant>,
    ) -> Result<BuiltPlant, ConfigError> {
        let config = self.config.as_ref().map(|c| ctx.file.resolve(c));
        let urdf = ctx.file.resolve(&self.file);
        let (plant, warnings) = RigidBodyPlant::from_files_with_warnings(&urdf, config.as_deref())
            .map_err(|e| ctx.error(e))?;
        // Once per file and process (trials build the world again).
        static SHOWN: std::sync::Mutex<Vec<std::path::PathBuf>> = std::sync::Mutex::new(Vec::new());
        let mut shown = SHOWN.lock().unwrap_or_else(|e| e.into_inner());
        if !shown.contains(&urdf) {
            for w in &warnings {
                eprintln!("warning: {w}");
            }
            shown.push(urdf);
        }
        let n = plant.dims().nx;
        Ok((
            Box::new(plant),
            initial(ctx, self.initial_state.as_deref(), n)?,
        ))
    }
}
