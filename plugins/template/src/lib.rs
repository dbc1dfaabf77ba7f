//! A kle3 plugin to start from: one robot and one importance measure, written as ordinary Rust
//! and exported with `kle3_core::export_plugin!`. `docs/plugins.md` walks through it.
//!
//! - `pendulum`: a damped pendulum hanging from a motor, θ measured from straight down:
//!   θ̈ = −(g/l) sin θ − b θ̇ /(m l²) + τ/(m l²); state (θ, θ̇) [rad, rad/s], control τ [N·m].
//! - `bump`: p̃(s) = exp(−½ ‖s − c‖² / w²), a target around the point c of the search domain.

use kle3_core::plugin::{FromParams, PluginMeasure};
use kle3_core::{Bounds, Dims, Matrix, Plant, Vector};
use serde::Deserialize;

/// The pendulum's parameters, read from its `[world]` table (as JSON).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PendulumParams {
    /// Point mass at the tip \[kg\]. Default 1.
    pub mass: f64,
    /// Length of the massless rod \[m\]. Default 0.5.
    pub length: f64,
    /// Viscous damping at the joint [N·m·s/rad]. Default 0.1.
    pub damping: f64,
    /// Gravity [m/s²]. Default 9.81.
    pub gravity: f64,
    /// Motor torque limit |τ| ≤ max_torque [N·m]. Default 5.
    pub max_torque: f64,
}

impl Default for PendulumParams {
    fn default() -> Self {
        Self {
            mass: 1.0,
            length: 0.5,
            damping: 0.1,
            gravity: 9.81,
            max_torque: 5.0,
        }
    }
}

/// The plant: built once from its parameters, then only evaluated.
#[derive(Debug, Clone)]
pub struct Pendulum {
    p: PendulumParams,
    dims: Dims,
    bounds: Bounds,
}

impl FromParams for Pendulum {
    fn from_params(v: &serde_json::Value) -> Result<Self, String> {
        let p: PendulumParams = kle3_core::plugin::params_as(v)?;
        for (name, x) in [
            ("mass", p.mass),
            ("length", p.length),
            ("max_torque", p.max_torque),
        ] {
            if !(x.is_finite() && x > 0.0) {
                return Err(format!("{name} = {x}: expected a finite value > 0"));
            }
        }
        if !(p.damping.is_finite() && p.damping >= 0.0) {
            return Err(format!(
                "damping = {}: expected a finite value ≥ 0",
                p.damping
            ));
        }
        // Names are how experiment files refer to components (domain, learner inputs, limits).
        let dims = Dims::named(["theta", "theta_dot"], ["torque"]).second_order(1);
        let bounds = Bounds::symmetric(1, p.max_torque).map_err(|e| e.to_string())?;
        Ok(Self { p, dims, bounds })
    }
}

impl Pendulum {
    /// 1/(m l²) [1/(kg·m²)].
    fn inv_inertia(&self) -> f64 {
        1.0 / (self.p.mass * self.p.length * self.p.length)
    }
}

impl Plant for Pendulum {
    fn dims(&self) -> &Dims {
        &self.dims
    }
    fn control_bounds(&self) -> &Bounds {
        &self.bounds
    }
    fn dynamics(&self, x: &Vector, u: &Vector, xdot: &mut Vector) {
        let k = self.inv_inertia();
        xdot[0] = x[1];
        xdot[1] =
            -(self.p.gravity / self.p.length) * x[0].sin() - self.p.damping * k * x[1] + k * u[0];
    }
    // Exact Jacobians (the default would use central differences).
    fn jacobians(&self, x: &Vector, _u: &Vector, fx: &mut Matrix, fu: &mut Matrix) {
        let k = self.inv_inertia();
        fx[(0, 0)] = 0.0;
        fx[(0, 1)] = 1.0;
        fx[(1, 0)] = -(self.p.gravity / self.p.length) * x[0].cos();
        fx[(1, 1)] = -self.p.damping * k;
        fu[(0, 0)] = 0.0;
        fu[(1, 0)] = k;
    }
}

/// The bump's parameters, read from its `[measure]` table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BumpParams {
    /// Centre c (one number per search-domain component).
    pub center: Vec<f64>,
    /// Width w (> 0), in the domain's units.
    pub width: f64,
}

/// The measure: a fixed target; it ignores what the robot observes.
#[derive(Debug, Clone)]
pub struct Bump {
    c: Vec<f64>,
    w: f64,
}

impl FromParams for Bump {
    fn from_params(v: &serde_json::Value) -> Result<Self, String> {
        let p: BumpParams = kle3_core::plugin::params_as(v)?;
        if !(p.width.is_finite() && p.width > 0.0) {
            return Err(format!("width = {}: expected a finite value > 0", p.width));
        }
        if p.center.is_empty() || p.center.iter().any(|c| !c.is_finite()) {
            return Err("center: expected finite numbers, one per domain component".into());
        }
        Ok(Self {
            c: p.center,
            w: p.width,
        })
    }
}

impl PluginMeasure for Bump {
    fn evaluate(&self, samples: &[Vector], out: &mut [f64]) {
        for (s, o) in samples.iter().zip(out.iter_mut()) {
            let d2: f64 = s.iter().zip(&self.c).map(|(a, b)| (a - b) * (a - b)).sum();
            *o = (-0.5 * d2 / (self.w * self.w)).exp();
        }
    }
}

kle3_core::export_plugin!(
    name = "template",
    plants = [(
        "pendulum",
        "mass, length, damping, gravity, max_torque",
        Pendulum
    )],
    measures = [("bump", "center, width", Bump)],
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobians_match_central_differences() {
        let p = Pendulum::from_params(&serde_json::json!({})).unwrap();
        let (x, u) = (
            Vector::from_vec(vec![0.7, -0.3]),
            Vector::from_vec(vec![0.4]),
        );
        let (mut fx, mut fu) = (Matrix::zeros(2, 2), Matrix::zeros(2, 1));
        p.jacobians(&x, &u, &mut fx, &mut fu);
        let (mut fx_fd, mut fu_fd) = (Matrix::zeros(2, 2), Matrix::zeros(2, 1));
        kle3_core::central_difference_jacobians(&p, &x, &u, &mut fx_fd, &mut fu_fd);
        assert!((fx - fx_fd).amax() < 1e-7 && (fu - fu_fd).amax() < 1e-7);
    }
}
