//! `type = "quadrotor"`: the rigid body on SE(3) with four thrusters (Fan & Murphey).

use documented::{Documented, DocumentedFields};
use kle3_core::Plant;
use kle3_robots::Quadrotor;
use serde::Deserialize;

use crate::experiment::registry::{BuildContext, BuiltPlant, PlantSpec};
use crate::experiment::ConfigError;

/// Quadrotor on SE(3): 22 states (g as a flattened 4×4, ω, v), 4 squared rotor speeds.
#[derive(Debug, Deserialize, Documented, DocumentedFields, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct QuadrotorSpec {
    /// The URDF file (mass, inertia), relative to the experiment file.
    pub urdf: String,
    /// The thruster config (TOML: arm, thrust and drag coefficients, input range).
    pub config: String,
    /// Initial position \[m\], level and at rest. Default [0, 0, 0].
    #[serde(default)]
    pub position: [f64; 3],
}

#[typetag::deserialize(name = "quadrotor")]
impl PlantSpec for QuadrotorSpec {
    fn build(
        &self,
        ctx: &BuildContext<'_>,
        _: Option<&dyn Plant>,
    ) -> Result<BuiltPlant, ConfigError> {
        let q = Quadrotor::from_files(
            &ctx.file.resolve(&self.urdf),
            &ctx.file.resolve(&self.config),
        )
        .map_err(|e| ctx.error(e))?;
        // NaN here was accepted (validate warned of a spectral radius of NaN).
        crate::experiment::params::check_len(ctx, "position", &self.position, 3)?;
        let x0 = Quadrotor::state(
            &nalgebra::Matrix3::identity(),
            &nalgebra::Vector3::from(self.position),
            &nalgebra::Vector3::zeros(),
            &nalgebra::Vector3::zeros(),
        );
        Ok((Box::new(q), x0))
    }
}
