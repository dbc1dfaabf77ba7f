//! `type = "quadrotor_lqr"`: LQR on the quadrotor's 12-D hover linearisation.

use documented::{Documented, DocumentedFields};
use kle3_core::linalg::diag;
use kle3_core::{EquilibriumPolicy, Plant};
use kle3_robots::{Quadrotor, QuadrotorLqr};
use serde::Deserialize;

use crate::experiment::params::check_len;
use crate::experiment::registry::{BuildContext, PolicySpec};
use crate::experiment::ConfigError;

/// LQR on the quadrotor's 12-D hover linearisation (position, rotation error, ω, v) at `position`.
#[derive(Debug, Deserialize, Documented, DocumentedFields, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct QuadrotorLqrSpec {
    /// Q, diagonal (12 numbers: position, rotation, ω, v).
    pub q: Vec<f64>,
    /// R, diagonal (one per rotor).
    pub r: Vec<f64>,
    /// Hover position \[m\]. Default [0, 0, 0].
    #[serde(default)]
    pub position: [f64; 3],
    /// The quadrotor's URDF, relative to the experiment file.
    pub urdf: String,
    /// The quadrotor's thruster config.
    pub config: String,
}

#[typetag::deserialize(name = "quadrotor_lqr")]
impl PolicySpec for QuadrotorLqrSpec {
    fn build(
        &self,
        ctx: &BuildContext<'_>,
        _model: &dyn Plant,
    ) -> Result<Box<dyn EquilibriumPolicy>, ConfigError> {
        let q = Quadrotor::from_files(
            &ctx.file.resolve(&self.urdf),
            &ctx.file.resolve(&self.config),
        )
        .map_err(|e| ctx.error(e))?;
        check_len(ctx, "q", &self.q, 12)?;
        check_len(ctx, "position", &self.position, 3)?;
        check_len(ctx, "r", &self.r, q.dims().nu)?;
        let pol = QuadrotorLqr::hover(
            &q,
            nalgebra::Vector3::from(self.position),
            &diag(&self.q),
            &diag(&self.r),
        )
        .map_err(|e| ctx.error(e))?;
        Ok(Box::new(pol))
    }
}
