//! `type = "cart_double_pendulum"`: the closed-form cart double pendulum (Zhong & Röck 2001 form).

use documented::{Documented, DocumentedFields};
use kle3_robots::{CartDoublePendulum, CartDoublePendulumParams};
use serde::Deserialize;

use crate::experiment::params::initial;
use crate::experiment::registry::{BuildContext, BuiltPlant, PlantSpec};
use crate::experiment::ConfigError;
use kle3_core::Plant;

/// Closed-form cart double pendulum (6 states: x, θ₁, θ₂ from upright and their rates; 1 force).
#[derive(Debug, Deserialize, Documented, DocumentedFields, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CartDoublePendulumSpec {
    /// Cart mass m₀ \[kg\]. Default 1.5.
    pub cart_mass: Option<f64>,
    /// Link masses (m₁, m₂) \[kg\]. Default [0.5, 0.75].
    pub link_masses: Option<[f64; 2]>,
    /// Link lengths (L₁, L₂) \[m\], uniform rods. Default [0.5, 0.75].
    pub link_lengths: Option<[f64; 2]>,
    /// Gravitational acceleration [m/s²]. Default 9.81.
    pub gravity: Option<f64>,
    /// Viscous damping of the cart [N·s/m]. Default 0.
    pub cart_damping: Option<f64>,
    /// Viscous damping of joint 1 and of joint 2 (relative angle) [N·m·s/rad]. Default [0, 0].
    pub joint_damping: Option<[f64; 2]>,
    /// Symmetric force limit \[N\]. Default 100.
    pub force_limit: Option<f64>,
    /// Initial state (6 numbers). Default: zeros (upright, at rest).
    pub initial_state: Option<Vec<f64>>,
}

#[typetag::deserialize(name = "cart_double_pendulum")]
impl PlantSpec for CartDoublePendulumSpec {
    fn build(
        &self,
        ctx: &BuildContext<'_>,
        _: Option<&dyn Plant>,
    ) -> Result<BuiltPlant, ConfigError> {
        let d = CartDoublePendulumParams::default();
        let p = CartDoublePendulumParams {
            cart_mass: self.cart_mass.unwrap_or(d.cart_mass),
            link_masses: self.link_masses.unwrap_or(d.link_masses),
            link_lengths: self.link_lengths.unwrap_or(d.link_lengths),
            gravity: self.gravity.unwrap_or(d.gravity),
            cart_damping: self.cart_damping.unwrap_or(d.cart_damping),
            joint_damping: self.joint_damping.unwrap_or(d.joint_damping),
            force_limit: self.force_limit.unwrap_or(d.force_limit),
        };
        let plant = CartDoublePendulum::new(p).map_err(|e| ctx.error(e))?;
        Ok((
            Box::new(plant),
            initial(ctx, self.initial_state.as_deref(), 6)?,
        ))
    }
}
