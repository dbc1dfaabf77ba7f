//! The cart double pendulum in closed form (Lagrangian, uniform rods, absolute angles from
//! upright, as in Zhong & Röck 2001), with exact Jacobians.
//!
//! State x = (s, θ₁, θ₂, ṡ, θ̇₁, θ̇₂): cart position s \[m\], link angles θ₁, θ₂ \[rad\] measured from
//! the upward vertical (positive towards +s), and their rates. Control u = horizontal force on the
//! cart \[N\]. Equations of motion M(q) q̈ + c(q, q̇) = (u, 0, 0) with
//!
//! M = [[m₀+m₁+m₂, a₁cosθ₁, a₂cosθ₂], [a₁cosθ₁, J₁, b cos(θ₁−θ₂)], [a₂cosθ₂, b cos(θ₁−θ₂), J₂]],
//! a₁ = m₁l₁ + m₂L₁, a₂ = m₂l₂, b = m₂L₁l₂, J₁ = m₁l₁² + m₂L₁² + I₁, J₂ = m₂l₂² + I₂,
//! lᵢ = Lᵢ/2, Iᵢ = mᵢLᵢ²/12, and
//! c = (−a₁ sinθ₁ θ̇₁² − a₂ sinθ₂ θ̇₂², b sin(θ₁−θ₂) θ̇₂² − a₁ g sinθ₁, −b sin(θ₁−θ₂) θ̇₁² − a₂ g sinθ₂)
//! plus viscous damping on the cart and on the two joints (the second on the relative angle).

use kle3_core::{Bounds, Dims, Matrix, Plant, Vector};
use nalgebra::{Matrix3, Vector3};

/// Physical parameters (SI units). Defaults (the paper's, docs/design.md): cart 1.5 kg, links 0.5 kg and
/// 0.75 kg, lengths 0.5 m and 0.75 m, no damping, force limit ±100 N.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CartDoublePendulumParams {
    /// Cart mass m₀ \[kg\].
    pub cart_mass: f64,
    /// Link masses (m₁, m₂) \[kg\].
    pub link_masses: [f64; 2],
    /// Link lengths (L₁, L₂) \[m\]; uniform rods, centre of mass at mid-length.
    pub link_lengths: [f64; 2],
    /// Gravitational acceleration g [m/s²].
    pub gravity: f64,
    /// Viscous damping of the cart [N·s/m].
    pub cart_damping: f64,
    /// Viscous damping of joint 1 (absolute θ₁) and joint 2 (relative θ₂ − θ₁) [N·m·s/rad].
    pub joint_damping: [f64; 2],
    /// Symmetric force limit |u| ≤ force_limit \[N\].
    pub force_limit: f64,
}

impl Default for CartDoublePendulumParams {
    fn default() -> Self {
        Self {
            cart_mass: 1.5,
            link_masses: [0.5, 0.75],
            link_lengths: [0.5, 0.75],
            gravity: 9.81,
            cart_damping: 0.0,
            joint_damping: [0.0, 0.0],
            force_limit: 100.0,
        }
    }
}

/// Why parameters were refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("cart double pendulum: {field} = {value} is invalid: {expected}")]
pub struct ParamsError {
    /// The field name.
    pub field: &'static str,
    /// Its value.
    pub value: f64,
    /// What was expected.
    pub expected: &'static str,
}

/// The closed-form cart double pendulum as a [`Plant`] (nx = 6, nu = 1).
#[derive(Debug, Clone)]
pub struct CartDoublePendulum {
    params: CartDoublePendulumParams,
    dims: Dims,
    bounds: Bounds,
    m_total: f64,
    a1: f64,
    a2: f64,
    b: f64,
    j1: f64,
    j2: f64,
}

impl CartDoublePendulum {
    /// A plant with the given parameters; masses and lengths must be positive, damping and the
    /// force limit non-negative, every value finite.
    pub fn new(params: CartDoublePendulumParams) -> Result<Self, ParamsError> {
        let p = &params;
        let positive = [
            ("cart_mass", p.cart_mass),
            ("link_masses[0]", p.link_masses[0]),
            ("link_masses[1]", p.link_masses[1]),
            ("link_lengths[0]", p.link_lengths[0]),
            ("link_lengths[1]", p.link_lengths[1]),
        ];
        for (field, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(ParamsError {
                    field,
                    value,
                    expected: "a finite value > 0",
                });
            }
        }
        let non_negative = [
            ("gravity", p.gravity),
            ("cart_damping", p.cart_damping),
            ("joint_damping[0]", p.joint_damping[0]),
            ("joint_damping[1]", p.joint_damping[1]),
        ];
        for (field, value) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return Err(ParamsError {
                    field,
                    value,
                    expected: "a finite value ≥ 0",
                });
            }
        }
        if p.force_limit.is_nan() || p.force_limit < 0.0 {
            return Err(ParamsError {
                field: "force_limit",
                value: p.force_limit,
                expected: "a value ≥ 0 (inf for no limit)",
            });
        }
        let [m1, m2] = p.link_masses;
        let [len1, len2] = p.link_lengths;
        let (l1, l2) = (0.5 * len1, 0.5 * len2);
        let (i1, i2) = (m1 * len1 * len1 / 12.0, m2 * len2 * len2 / 12.0);
        let dims = Dims::named(
            ["x", "theta1", "theta2", "x_dot", "theta1_dot", "theta2_dot"],
            ["force"],
        )
        .second_order(3)
        .with_units(["m", "rad", "rad", "m/s", "rad/s", "rad/s"], ["N"]);
        let bounds = Bounds::symmetric(1, p.force_limit).expect("force_limit checked ≥ 0");
        Ok(Self {
            m_total: p.cart_mass + m1 + m2,
            a1: m1 * l1 + m2 * len1,
            a2: m2 * l2,
            b: m2 * len1 * l2,
            j1: m1 * l1 * l1 + m2 * len1 * len1 + i1,
            j2: m2 * l2 * l2 + i2,
            params,
            dims,
            bounds,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &CartDoublePendulumParams {
        &self.params
    }

    /// Mass matrix M(q) (3×3, kg and kg·m²).
    pub fn mass_matrix(&self, x: &Vector) -> Matrix3<f64> {
        let (t1, t2) = (x[1], x[2]);
        let m01 = self.a1 * t1.cos();
        let m02 = self.a2 * t2.cos();
        let m12 = self.b * (t1 - t2).cos();
        Matrix3::new(
            self.m_total,
            m01,
            m02, //
            m01,
            self.j1,
            m12, //
            m02,
            m12,
            self.j2,
        )
    }

    /// Bias forces c(q, q̇) (Coriolis, centrifugal, gravity, damping), so M q̈ = (u, 0, 0) − c.
    pub fn bias(&self, x: &Vector) -> Vector3<f64> {
        let (t1, t2, sd, w1, w2) = (x[1], x[2], x[3], x[4], x[5]);
        let g = self.params.gravity;
        let [d1, d2] = self.params.joint_damping;
        let s12 = (t1 - t2).sin();
        let rel = w2 - w1;
        Vector3::new(
            -self.a1 * t1.sin() * w1 * w1 - self.a2 * t2.sin() * w2 * w2
                + self.params.cart_damping * sd,
            self.b * s12 * w2 * w2 - self.a1 * g * t1.sin() + d1 * w1 - d2 * rel,
            -self.b * s12 * w1 * w1 - self.a2 * g * t2.sin() + d2 * rel,
        )
    }

    /// Total mechanical energy T + V \[J\] (V = 0 with both links horizontal at cart height).
    pub fn energy(&self, x: &Vector) -> f64 {
        let qd = Vector3::new(x[3], x[4], x[5]);
        let kinetic = 0.5 * qd.dot(&(self.mass_matrix(x) * qd));
        // V = g (m₁l₁cosθ₁ + m₂(L₁cosθ₁ + l₂cosθ₂)) = g (a₁cosθ₁ + a₂cosθ₂)
        let potential = self.params.gravity * (self.a1 * x[1].cos() + self.a2 * x[2].cos());
        kinetic + potential
    }

    fn accelerations(&self, x: &Vector, u: f64) -> (Matrix3<f64>, Vector3<f64>) {
        let m_inv = self
            .mass_matrix(x)
            .try_inverse()
            .unwrap_or_else(|| Matrix3::from_element(f64::NAN));
        let tau = Vector3::new(u, 0.0, 0.0) - self.bias(x);
        (m_inv, m_inv * tau)
    }
}

impl Plant for CartDoublePendulum {
    fn dims(&self) -> &Dims {
        &self.dims
    }
    fn control_bounds(&self) -> &Bounds {
        &self.bounds
    }
    fn dynamics(&self, x: &Vector, u: &Vector, xdot: &mut Vector) {
        let (_, qdd) = self.accelerations(x, u[0]);
        xdot[0] = x[3];
        xdot[1] = x[4];
        xdot[2] = x[5];
        xdot[3] = qdd[0];
        xdot[4] = qdd[1];
        xdot[5] = qdd[2];
    }
    fn jacobians(&self, x: &Vector, u: &Vector, fx: &mut Matrix, fu: &mut Matrix) {
        let (t1, t2, w1, w2) = (x[1], x[2], x[4], x[5]);
        let g = self.params.gravity;
        let [d1, d2] = self.params.joint_damping;
        let (a1, a2, b) = (self.a1, self.a2, self.b);
        let (s12, c12) = ((t1 - t2).sin(), (t1 - t2).cos());
        let (m_inv, qdd) = self.accelerations(x, u[0]);
        // ∂M/∂θ₁ and ∂M/∂θ₂ (symmetric).
        let dm1 = Matrix3::new(
            0.0,
            -a1 * t1.sin(),
            0.0, //
            -a1 * t1.sin(),
            0.0,
            -b * s12, //
            0.0,
            -b * s12,
            0.0,
        );
        let dm2 = Matrix3::new(
            0.0,
            0.0,
            -a2 * t2.sin(), //
            0.0,
            0.0,
            b * s12, //
            -a2 * t2.sin(),
            b * s12,
            0.0,
        );
        // ∂c/∂θ₁, ∂c/∂θ₂.
        let dc1 = Vector3::new(
            -a1 * t1.cos() * w1 * w1,
            b * c12 * w2 * w2 - a1 * g * t1.cos(),
            -b * c12 * w1 * w1,
        );
        let dc2 = Vector3::new(
            -a2 * t2.cos() * w2 * w2,
            -b * c12 * w2 * w2,
            b * c12 * w1 * w1 - a2 * g * t2.cos(),
        );
        // ∂c/∂q̇ (columns ṡ, θ̇₁, θ̇₂).
        let dcv = Matrix3::new(
            self.params.cart_damping,
            -2.0 * a1 * t1.sin() * w1,
            -2.0 * a2 * t2.sin() * w2, //
            0.0,
            d1 + d2,
            2.0 * b * s12 * w2 - d2, //
            0.0,
            -2.0 * b * s12 * w1 - d2,
            d2,
        );
        // ∂q̈/∂θₖ = −M⁻¹(∂M/∂θₖ q̈ + ∂c/∂θₖ); ∂q̈/∂s = 0; ∂q̈/∂q̇ = −M⁻¹ ∂c/∂q̇.
        let dq1 = -(m_inv * (dm1 * qdd + dc1));
        let dq2 = -(m_inv * (dm2 * qdd + dc2));
        let dv = -(m_inv * dcv);
        fx.fill(0.0);
        for i in 0..3 {
            fx[(i, 3 + i)] = 1.0;
            fx[(3 + i, 1)] = dq1[i];
            fx[(3 + i, 2)] = dq2[i];
            for j in 0..3 {
                fx[(3 + i, 3 + j)] = dv[(i, j)];
            }
        }
        fu.fill(0.0);
        for i in 0..3 {
            fu[(3 + i, 0)] = m_inv[(i, 0)];
        }
    }
    fn control_matrix(&self, x: &Vector, h: &mut Matrix) {
        let m_inv = self
            .mass_matrix(x)
            .try_inverse()
            .unwrap_or_else(|| Matrix3::from_element(f64::NAN));
        h.fill(0.0);
        for i in 0..3 {
            h[(3 + i, 0)] = m_inv[(i, 0)];
        }
    }
}
