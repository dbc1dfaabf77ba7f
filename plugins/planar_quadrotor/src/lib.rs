//! A kle3 robot plugin: the planar quadrotor (a new plant written in plain Rust).
//!
//! State (x, z, θ, ẋ, ż, θ̇) [m, m, rad, m/s, m/s, rad/s], controls (f₁, f₂) \[N\] the two rotor
//! thrusts at ±arm from the centre: ẍ = −(f₁+f₂) sinθ/m, z̈ = (f₁+f₂) cosθ/m − g,
//! θ̈ = arm (f₁ − f₂)/I. Hover: f₁ = f₂ = m g/2.

use kle3_core::plugin::FromParams;
use kle3_core::{Bounds, Dims, Matrix, Plant, Vector};
use serde::Deserialize;

/// Parameters (JSON from the experiment's TOML table).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Params {
    /// Mass \[kg\]. Default 0.5.
    pub mass: f64,
    /// Rotational inertia [kg·m²]. Default 0.005.
    pub inertia: f64,
    /// Arm length \[m\]. Default 0.15.
    pub arm: f64,
    /// Gravity [m/s²]. Default 9.81.
    pub gravity: f64,
    /// Largest thrust per rotor \[N\]. Default 5.
    pub max_thrust: f64,
}

impl Default for Params {
    fn default() -> Self {
        Self {
            mass: 0.5,
            inertia: 0.005,
            arm: 0.15,
            gravity: 9.81,
            max_thrust: 5.0,
        }
    }
}

/// The plant.
#[derive(Debug, Clone)]
pub struct PlanarQuadrotor {
    p: Params,
    dims: Dims,
    bounds: Bounds,
}

impl FromParams for PlanarQuadrotor {
    fn from_params(v: &serde_json::Value) -> Result<Self, String> {
        let p: Params = kle3_core::plugin::params_as(v)?;
        for (n, x) in [
            ("mass", p.mass),
            ("inertia", p.inertia),
            ("arm", p.arm),
            ("max_thrust", p.max_thrust),
        ] {
            if !(x.is_finite() && x > 0.0) {
                return Err(format!("{n} = {x}: expected a finite value > 0"));
            }
        }
        let dims = Dims::named(
            ["x", "z", "theta", "x_dot", "z_dot", "theta_dot"],
            ["f1", "f2"],
        )
        .second_order(3);
        let bounds = Bounds::new(Vector::zeros(2), Vector::from_element(2, p.max_thrust))
            .map_err(|e| e.to_string())?;
        Ok(Self { p, dims, bounds })
    }
}

impl Plant for PlanarQuadrotor {
    fn dims(&self) -> &Dims {
        &self.dims
    }
    fn control_bounds(&self) -> &Bounds {
        &self.bounds
    }
    fn dynamics(&self, x: &Vector, u: &Vector, xdot: &mut Vector) {
        let (m, th) = (self.p.mass, x[2]);
        let f = u[0] + u[1];
        xdot[0] = x[3];
        xdot[1] = x[4];
        xdot[2] = x[5];
        xdot[3] = -f * th.sin() / m;
        xdot[4] = f * th.cos() / m - self.p.gravity;
        xdot[5] = self.p.arm * (u[0] - u[1]) / self.p.inertia;
    }
    fn jacobians(&self, x: &Vector, u: &Vector, fx: &mut Matrix, fu: &mut Matrix) {
        let (m, th, f) = (self.p.mass, x[2], u[0] + u[1]);
        fx.fill(0.0);
        for i in 0..3 {
            fx[(i, 3 + i)] = 1.0;
        }
        fx[(3, 2)] = -f * th.cos() / m;
        fx[(4, 2)] = -f * th.sin() / m;
        fu.fill(0.0);
        for k in 0..2 {
            fu[(3, k)] = -th.sin() / m;
            fu[(4, k)] = th.cos() / m;
        }
        fu[(5, 0)] = self.p.arm / self.p.inertia;
        fu[(5, 1)] = -self.p.arm / self.p.inertia;
    }
}

/// A policy plugin: saturated linear feedback u = clamp(u₀ − K (x − x₀)) with an optional
/// quadratic Lyapunov function V = (x − x₀)ᵀP(x − x₀) (e.g. K and P from an LQR design).
#[derive(Debug, Clone)]
pub struct LinearFeedback {
    k: Matrix,
    x0: Vector,
    u0: Vector,
    bounds: Bounds,
    p: Option<Matrix>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LinearFeedbackParams {
    k: Vec<Vec<f64>>,
    x0: Vec<f64>,
    u0: Vec<f64>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    #[serde(default)]
    p: Option<Vec<Vec<f64>>>,
}

fn matrix(rows: &[Vec<f64>], what: &str, r: usize, c: usize) -> Result<Matrix, String> {
    if rows.len() != r || rows.iter().any(|row| row.len() != c) {
        return Err(format!("{what}: expected {r} rows of {c} numbers"));
    }
    Ok(Matrix::from_fn(r, c, |i, j| rows[i][j]))
}

impl FromParams for LinearFeedback {
    fn from_params(v: &serde_json::Value) -> Result<Self, String> {
        let p: LinearFeedbackParams = kle3_core::plugin::params_as(v)?;
        let (nx, nu) = (p.x0.len(), p.u0.len());
        let k = matrix(&p.k, "k", nu, nx)?;
        let pm = p.p.as_ref().map(|m| matrix(m, "p", nx, nx)).transpose()?;
        if p.lower.len() != nu || p.upper.len() != nu {
            return Err(format!("lower/upper: expected {nu} numbers each"));
        }
        let bounds = Bounds::new(Vector::from_vec(p.lower), Vector::from_vec(p.upper))
            .map_err(|e| e.to_string())?;
        Ok(Self {
            k,
            x0: Vector::from_vec(p.x0),
            u0: Vector::from_vec(p.u0),
            bounds,
            p: pm,
        })
    }
}

impl kle3_core::EquilibriumPolicy for LinearFeedback {
    fn nx(&self) -> usize {
        self.x0.len()
    }
    fn nu(&self) -> usize {
        self.u0.len()
    }
    fn control(&self, x: &Vector, u: &mut Vector) {
        u.copy_from(&(&self.u0 - &self.k * (x - &self.x0)));
        self.bounds.clamp(u);
    }
    fn jacobian(&self, x: &Vector, mu_x: &mut Matrix) {
        let raw = &self.u0 - &self.k * (x - &self.x0);
        for i in 0..self.u0.len() {
            let sat = raw[i] < self.bounds.lower[i] || raw[i] > self.bounds.upper[i];
            for j in 0..self.x0.len() {
                mu_x[(i, j)] = if sat { 0.0 } else { -self.k[(i, j)] };
            }
        }
    }
    fn lyapunov(&self) -> Option<&dyn kle3_core::Lyapunov> {
        self.p.as_ref().map(|_| self as &dyn kle3_core::Lyapunov)
    }
}

impl kle3_core::Lyapunov for LinearFeedback {
    fn value(&self, x: &Vector) -> f64 {
        let e = x - &self.x0;
        self.p.as_ref().map_or(f64::NAN, |p| e.dot(&(p * &e)))
    }
    fn gradient(&self, x: &Vector, grad: &mut Vector) {
        let e = x - &self.x0;
        if let Some(p) = &self.p {
            grad.copy_from(&(p * e * 2.0));
        }
    }
}

/// A task-cost plugin: hold an altitude while exploring. ℓ(x, u) = ½ w (z − z_ref)²,
/// m(x) = ½ w_f (z − z_ref)², z = x\[1\] \[m\]; w [1/(m²·s)], w_f [1/m²].
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AltitudeHold {
    /// Reference height z_ref \[m\].
    pub z_ref: f64,
    /// Running weight w ≥ 0.
    pub w: f64,
    /// Terminal weight w_f ≥ 0. Default 0.
    #[serde(default)]
    pub wf: f64,
}

impl FromParams for AltitudeHold {
    fn from_params(v: &serde_json::Value) -> Result<Self, String> {
        let t: Self = kle3_core::plugin::params_as(v)?;
        if !(t.w >= 0.0
            && t.wf >= 0.0
            && t.z_ref.is_finite()
            && t.w.is_finite()
            && t.wf.is_finite())
        {
            return Err(format!(
                "w, wf: expected finite numbers ≥ 0 (got w = {}, wf = {})",
                t.w, t.wf
            ));
        }
        Ok(t)
    }
}

impl kle3_core::TaskCost for AltitudeHold {
    fn running(&self, x: &Vector, _u: &Vector) -> f64 {
        0.5 * self.w * (x[1] - self.z_ref).powi(2)
    }
    fn running_gradient(&self, x: &Vector, _u: &Vector, lx: &mut Vector, lu: &mut Vector) {
        lx.fill(0.0);
        lu.fill(0.0);
        lx[1] = self.w * (x[1] - self.z_ref);
    }
    fn terminal(&self, x: &Vector) -> f64 {
        0.5 * self.wf * (x[1] - self.z_ref).powi(2)
    }
    fn terminal_gradient(&self, x: &Vector, mx: &mut Vector) {
        mx.fill(0.0);
        mx[1] = self.wf * (x[1] - self.z_ref);
    }
}

kle3_core::export_plugin!(
    name = "planar_quadrotor",
    plants = [(
        "planar_quadrotor",
        "mass, inertia, arm, gravity, max_thrust",
        PlanarQuadrotor
    )],
    measures = [],
    policies = [(
        "linear_feedback",
        "k (nu×nx), x0, u0, lower, upper, p (nx×nx, optional: V = eᵀPe)",
        LinearFeedback
    )],
    tasks = [(
        "altitude_hold",
        "z_ref, w, wf (½w(z − z_ref)², terminal ½wf(z − z_ref)²)",
        AltitudeHold
    )],
);
