//! A single rigid body on SE(3) driven by thrusters — the paper's quadrotor (Fan & Murphey 2016).
//!
//! State (22, as in the paper): g ∈ SE(3) flattened row-major (16: R and p, bottom row 0 0 0 1),
//! body angular velocity ω (3, rad/s) and body linear velocity v (3, m/s). Dynamics:
//!   Ṙ = R ω̂,  ṗ = R v,  J ω̇ = τ(u) − ω × Jω,  m v̇ = F(u) − m ω × v + m Rᵀ g_w,
//! with the wrench [τ; F] = W u of thrusters i at positions rᵢ (from the centre of mass) along
//! unit axes aᵢ: Fᵢ = ktᵢ uᵢ aᵢ, τᵢ = rᵢ × Fᵢ + spinᵢ kmᵢ uᵢ aᵢ.
//!
//! Minimal coordinates for LQR (12): e = (p − p₀, e_R, ω, v) with the SO(3) error
//! e_R = ½ vee(R₀ᵀR − RᵀR₀) (equal to the rotation vector of R₀ᵀR to first order);
//! [`Quadrotor::hover_linearization`] gives (A, B) in e about hover and [`QuadrotorLqr`] applies
//! an LQR designed there to the 22-D state, with its exact ∂μ/∂x.

use std::path::Path;

use kle3_core::{
    Bounds, Dims, EquilibriumPolicy, LinearPlant, LqrError, LqrPolicy, Lyapunov, Matrix, Plant,
    Vector,
};
use nalgebra::{Matrix3, Vector3};
use serde::Deserialize;

use crate::config::ConfigError;
use crate::spatial::skew;
use crate::urdf::{load_rigid_body, UrdfError};

/// The thruster config file (TOML beside the URDF).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ThrusterConfig {
    /// Gravity in the world frame [m/s²]; default (0, 0, −9.81).
    #[serde(default)]
    pub gravity: Option<[f64; 3]>,
    /// The thrusters, in the order of u.
    pub thrusters: Vec<Thruster>,
}

/// One thruster.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Thruster {
    /// The URDF link at the rotor (its origin places the thrust).
    pub link: String,
    /// Thrust per unit u \[N\].
    pub thrust_coefficient: f64,
    /// Drag torque per unit u [N·m].
    #[serde(default)]
    pub drag_coefficient: f64,
    /// Spin direction (+1 or −1) of the drag torque about the axis.
    #[serde(default = "one")]
    pub spin: f64,
    /// Thrust axis in the body frame; default (0, 0, 1).
    #[serde(default)]
    pub axis: Option<[f64; 3]>,
    /// Bounds on u.
    pub limit: [f64; 2],
}

fn one() -> f64 {
    1.0
}

/// Why a quadrotor could not be loaded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum QuadrotorError {
    /// The URDF was refused.
    #[error(transparent)]
    Urdf(#[from] UrdfError),
    /// The config was refused.
    #[error(transparent)]
    Config(#[from] ConfigError),
}

/// The rigid body with thrusters as a [`Plant`] (nx = 22).
#[derive(Debug, Clone)]
pub struct Quadrotor {
    mass: f64,
    j: Matrix3<f64>,
    j_inv: Matrix3<f64>,
    gravity: Vector3<f64>,
    /// Wrench matrix W (6×nu): [τ; F] = W u, body frame about the centre of mass.
    w: Matrix,
    dims: Dims,
    bounds: Bounds,
}

const STATE_NAMES: [&str; 22] = [
    "g11", "g12", "g13", "px", "g21", "g22", "g23", "py", "g31", "g32", "g33", "pz", "g41", "g42",
    "g43", "g44", "wx", "wy", "wz", "vx", "vy", "vz",
];

impl Quadrotor {
    /// From mass \[kg\], inertia about the centre of mass J [kg·m²], gravity, the wrench matrix W
    /// (6×nu) and bounds on u.
    pub fn new(
        mass: f64,
        j: Matrix3<f64>,
        gravity: Vector3<f64>,
        w: Matrix,
        bounds: Bounds,
    ) -> Self {
        let nu = w.ncols();
        // g's rotation entries are dimensionless, its position column in m; u is a squared
        // rotor speed in the thruster config's units.
        let units = (0..22).map(|i| match i {
            3 | 7 | 11 => "m",
            16..=18 => "rad/s",
            19..=21 => "m/s",
            _ => "",
        });
        let dims = Dims::named(
            STATE_NAMES.iter().map(|s| s.to_string()),
            (1..=nu).map(|i| format!("u{i}")),
        )
        .with_units(units, (0..nu).map(|_| "(rotor speed)²"));
        Self {
            mass,
            j_inv: j.try_inverse().expect("inertia checked positive definite"),
            j,
            gravity,
            w,
            dims,
            bounds,
        }
    }

    /// Loads the body from a URDF of fixed joints (links lumped) and the thrusters from config.
    pub fn from_files(urdf: &Path, config: &Path) -> Result<Self, QuadrotorError> {
        let body = load_rigid_body(urdf)?;
        let file = config.display().to_string();
        let text = crate::config::read_config_text(config)?;
        let cfg: ThrusterConfig = toml::from_str(&text).map_err(|e| ConfigError::Toml {
            file: file.clone(),
            message: e.to_string().trim_end().to_string(),
        })?;
        let names: Vec<String> = body.links.keys().cloned().collect();
        let com = body.inertia.com;
        let nu = cfg.thrusters.len();
        if nu == 0 {
            return Err(ConfigError::Value {
                file,
                field: "thrusters".into(),
                value: "[]".into(),
                expected: "at least one [[thrusters]] entry",
            }
            .into());
        }
        let mut w = Matrix::zeros(6, nu);
        let (mut lo, mut hi) = (Vector::zeros(nu), Vector::zeros(nu));
        for (k, t) in cfg.thrusters.iter().enumerate() {
            let Some((_, pos)) = body.links.get(&t.link) else {
                let hint = kle3_core::explore::closest(&t.link, names.iter().map(String::as_str))
                    .map(|c| format!(" (did you mean `{c}`?)"))
                    .unwrap_or_default();
                return Err(ConfigError::UnknownJoint {
                    file,
                    field: format!("thrusters[{k}].link"),
                    joint: t.link.clone(),
                    hint,
                    available: names.join(", "),
                }
                .into());
            };
            let a = Vector3::from(t.axis.unwrap_or([0.0, 0.0, 1.0]));
            if a.norm() < 1e-12
                || !t.thrust_coefficient.is_finite()
                || !t.drag_coefficient.is_finite()
            {
                return Err(ConfigError::Value {
                    file,
                    field: format!("thrusters[{k}]"),
                    value: format!(
                        "axis {a:?}, kt {}, km {}",
                        t.thrust_coefficient, t.drag_coefficient
                    ),
                    expected: "a non-zero axis and finite coefficients",
                }
                .into());
            }
            if t.limit[0].is_nan() || t.limit[1].is_nan() || t.limit[0] > t.limit[1] {
                return Err(ConfigError::Value {
                    file,
                    field: format!("thrusters[{k}].limit"),
                    value: format!("{:?}", t.limit),
                    expected: "[lower, upper] with lower ≤ upper",
                }
                .into());
            }
            let a = a.normalize();
            let f = a * t.thrust_coefficient;
            let tau = (pos - com).cross(&f) + a * (t.spin * t.drag_coefficient);
            for i in 0..3 {
                w[(i, k)] = tau[i];
                w[(3 + i, k)] = f[i];
            }
            lo[k] = t.limit[0];
            hi[k] = t.limit[1];
        }
        let g = Vector3::from(cfg.gravity.unwrap_or([0.0, 0.0, -9.81]));
        Ok(Self::new(
            body.inertia.mass,
            body.inertia.inertia_com,
            g,
            w,
            Bounds::new(lo, hi).expect("checked"),
        ))
    }

    /// Mass \[kg\].
    pub fn mass(&self) -> f64 {
        self.mass
    }
    /// Inertia about the centre of mass [kg·m²].
    pub fn inertia(&self) -> &Matrix3<f64> {
        &self.j
    }
    /// The wrench matrix W (6×nu).
    pub fn wrench_matrix(&self) -> &Matrix {
        &self.w
    }

    /// The 22-D state of pose (R, p) with body velocities ω, v.
    pub fn state(
        rot: &Matrix3<f64>,
        p: &Vector3<f64>,
        omega: &Vector3<f64>,
        v: &Vector3<f64>,
    ) -> Vector {
        let mut x = Vector::zeros(22);
        for r in 0..3 {
            for c in 0..3 {
                x[4 * r + c] = rot[(r, c)];
            }
            x[4 * r + 3] = p[r];
        }
        x[15] = 1.0;
        for i in 0..3 {
            x[16 + i] = omega[i];
            x[19 + i] = v[i];
        }
        x
    }

    /// (R, p, ω, v) of a 22-D state.
    pub fn split(x: &Vector) -> (Matrix3<f64>, Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let rot = Matrix3::from_fn(|r, c| x[4 * r + c]);
        let p = Vector3::new(x[3], x[7], x[11]);
        (
            rot,
            p,
            Vector3::new(x[16], x[17], x[18]),
            Vector3::new(x[19], x[20], x[21]),
        )
    }

    /// The hover control u₀ (least-norm W u₀ = [0; −m g_w]) — check it lies within the bounds.
    pub fn hover_control(&self) -> Vector {
        let mut target = Vector::zeros(6);
        for i in 0..3 {
            target[3 + i] = -self.mass * self.gravity[i];
        }
        let pinv = self.w.clone().pseudo_inverse(1e-12).expect("SVD converges");
        pinv * target
    }

    /// Body-frame accelerations (ω̇, v̇) under a body wrench (τ about the centre of mass, F):
    /// J ω̇ = τ − ω × Jω,  v̇ = F/m − ω × v + Rᵀg.
    pub fn accelerations(
        &self,
        rot: &Matrix3<f64>,
        w: &Vector3<f64>,
        v: &Vector3<f64>,
        tau: &Vector3<f64>,
        f: &Vector3<f64>,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let wdot = self.j_inv * (tau - w.cross(&(self.j * w)));
        let vdot = f / self.mass - w.cross(v) + rot.transpose() * self.gravity;
        (wdot, vdot)
    }

    /// (A, B) of the 12-D error e = (p − p₀, e_R, ω, v) about hover (R₀ = I).
    pub fn hover_linearization(&self) -> LinearPlant {
        let mut a = Matrix::zeros(12, 12);
        let mut b = Matrix::zeros(12, self.w.ncols());
        for i in 0..3 {
            a[(i, 9 + i)] = 1.0; // ṗ = v
            a[(3 + i, 6 + i)] = 1.0; // ė_R = ω
        }
        let g_hat = skew(&self.gravity);
        for i in 0..3 {
            for k in 0..3 {
                a[(9 + i, 3 + k)] = g_hat[(i, k)]; // v̇ ≈ g_w × e_R
            }
        }
        let tau = self.w.rows(0, 3);
        for k in 0..self.w.ncols() {
            let t = Vector3::new(tau[(0, k)], tau[(1, k)], tau[(2, k)]);
            let jw = self.j_inv * t;
            for i in 0..3 {
                b[(6 + i, k)] = jw[i];
                b[(9 + i, k)] = self.w[(3 + i, k)] / self.mass;
            }
        }
        let names = [
            "ex", "ey", "ez", "eRx", "eRy", "eRz", "wx", "wy", "wz", "vx", "vy", "vz",
        ];
        LinearPlant::new(a, b)
            .expect("finite")
            .with_dims(Dims::named(
                names,
                self.dims.control_names.iter().map(String::as_str),
            ))
            .expect("sizes")
            .with_bounds(self.bounds.clone())
            .expect("sizes")
    }
}

impl Plant for Quadrotor {
    fn dims(&self) -> &Dims {
        &self.dims
    }
    fn control_bounds(&self) -> &Bounds {
        &self.bounds
    }
    fn dynamics(&self, x: &Vector, u: &Vector, xdot: &mut Vector) {
        let (rot, _p, w, v) = Self::split(x);
        let mut wrench = [0.0; 6];
        kle3_core::small::gemv_acc(self.w.as_slice(), u.as_slice(), &mut wrench);
        let tau = Vector3::new(wrench[0], wrench[1], wrench[2]);
        let f = Vector3::new(wrench[3], wrench[4], wrench[5]);
        let rdot = rot * skew(&w);
        let pdot = rot * v;
        let (wdot, vdot) = self.accelerations(&rot, &w, &v, &tau, &f);
        xdot.fill(0.0);
        for r in 0..3 {
            for c in 0..3 {
                xdot[4 * r + c] = rdot[(r, c)];
            }
            xdot[4 * r + 3] = pdot[r];
        }
        for i in 0..3 {
            xdot[16 + i] = wdot[i];
            xdot[19 + i] = vdot[i];
        }
    }
    fn jacobians(&self, x: &Vector, _u: &Vector, fx: &mut Matrix, fu: &mut Matrix) {
        let (rot, _p, w, v) = Self::split(x);
        fx.fill(0.0);
        let w_hat = skew(&w);
        let ridx = |r: usize, c: usize| 4 * r + c;
        for r in 0..3 {
            for c in 0..3 {
                // Ṙ_rc = Σ_k R_rk ω̂_kc
                for k in 0..3 {
                    fx[(ridx(r, c), ridx(r, k))] += w_hat[(k, c)];
                }
                // ∂Ṙ/∂ω_i = R ê_i^
                for i in 0..3 {
                    let mut e = Vector3::zeros();
                    e[i] = 1.0;
                    fx[(ridx(r, c), 16 + i)] = (rot * skew(&e))[(r, c)];
                }
            }
            // ṗ_r = Σ_k R_rk v_k
            for k in 0..3 {
                fx[(4 * r + 3, ridx(r, k))] = v[k];
                fx[(4 * r + 3, 19 + k)] = rot[(r, k)];
            }
        }
        // ω̇ = J⁻¹(τ − ω × Jω): ∂/∂ω = −J⁻¹(ω̂J − (Jω)^)
        let dw = -(self.j_inv * (w_hat * self.j - skew(&(self.j * w))));
        // v̇ = F/m − ω × v + Rᵀg: ∂/∂ω = v̂, ∂/∂v = −ω̂, ∂/∂R_ab = δ_bi g_a
        let v_hat = skew(&v);
        for i in 0..3 {
            for k in 0..3 {
                fx[(16 + i, 16 + k)] = dw[(i, k)];
                fx[(19 + i, 16 + k)] = v_hat[(i, k)];
                fx[(19 + i, 19 + k)] = -w_hat[(i, k)];
            }
            for a in 0..3 {
                fx[(19 + i, ridx(a, i))] += self.gravity[a];
            }
        }
        self.control_matrix(x, fu);
    }
    /// h = ∂f/∂u: [0; J⁻¹W_τ; W_f/m] per thruster, the same at every state.
    fn control_matrix(&self, _x: &Vector, h: &mut Matrix) {
        h.fill(0.0);
        for k in 0..self.w.ncols() {
            let t = self.j_inv * Vector3::new(self.w[(0, k)], self.w[(1, k)], self.w[(2, k)]);
            for i in 0..3 {
                h[(16 + i, k)] = t[i];
                h[(19 + i, k)] = self.w[(3 + i, k)] / self.mass;
            }
        }
    }
}

/// e(x) = (p − p₀, ½ vee(R₀ᵀR − RᵀR₀), ω, v) and its Jacobian ∂e/∂x (12×22).
pub fn minimal_error(
    x: &Vector,
    p0: &Vector3<f64>,
    r0: &Matrix3<f64>,
    jac: Option<&mut Matrix>,
) -> Vector {
    let mut e = [0.0; 12];
    error_into(x, p0, r0, &mut e);
    if let Some(j) = jac {
        j.copy_from(&error_jacobian(r0));
    }
    Vector::from_column_slice(&e)
}

/// e(x) (see [`minimal_error`]) into `e`, without allocating.
fn error_into(x: &Vector, p0: &Vector3<f64>, r0: &Matrix3<f64>, e: &mut [f64; 12]) {
    let (rot, p, w, v) = Quadrotor::split(x);
    let s = r0.transpose() * rot - rot.transpose() * r0;
    for i in 0..3 {
        e[i] = p[i] - p0[i];
        e[6 + i] = w[i];
        e[9 + i] = v[i];
    }
    // vee(S) = (S₃₂, S₁₃, S₂₁)
    e[3] = 0.5 * s[(2, 1)];
    e[4] = 0.5 * s[(0, 2)];
    e[5] = 0.5 * s[(1, 0)];
}

/// ∂e/∂x (12×22): it depends on R₀ only (e is linear in the flattened R, p, ω, v).
fn error_jacobian(r0: &Matrix3<f64>) -> Matrix {
    let mut j = Matrix::zeros(12, 22);
    for i in 0..3 {
        j[(i, 4 * i + 3)] = 1.0;
        j[(6 + i, 16 + i)] = 1.0;
        j[(9 + i, 19 + i)] = 1.0;
    }
    // S_mn = Σ_k R0_km R_kn − Σ_k R_km R0_kn;  ∂S_mn/∂R_ab = R0_am δ_bn − δ_bm R0_an.
    for (row, (m, n)) in [(3usize, (2usize, 1usize)), (4, (0, 2)), (5, (1, 0))] {
        for a in 0..3 {
            for b in 0..3 {
                let d = (if b == n { r0[(a, m)] } else { 0.0 })
                    - (if b == m { r0[(a, n)] } else { 0.0 });
                j[(row, 4 * a + b)] = 0.5 * d;
            }
        }
    }
    j
}

/// An LQR designed on the 12-D hover linearisation, applied to the 22-D state:
/// μ(x) = sat(u₀ − K e(x)), ∂μ/∂x = −K ∂e/∂x (zero rows where saturated), V(x) = e(x)ᵀP e(x).
#[derive(Debug, Clone)]
pub struct QuadrotorLqr {
    lqr: LqrPolicy,
    p0: Vector3<f64>,
    r0: Matrix3<f64>,
    /// −K ∂e/∂x (nu×22): the unsaturated rows of ∂μ/∂x (∂e/∂x is constant).
    neg_k_je: Matrix,
    /// 2 (∂e/∂x)ᵀ P (22×12): ∂V/∂x = 2 J_eᵀ P e.
    two_je_t_p: Matrix,
}

impl QuadrotorLqr {
    /// LQR with weights Q (12×12) and R (nu×nu) about hover at position `p0`.
    pub fn hover(
        quad: &Quadrotor,
        p0: Vector3<f64>,
        q: &Matrix,
        r: &Matrix,
    ) -> Result<Self, LqrError> {
        let lin = quad.hover_linearization();
        let u0 = quad.hover_control();
        let lqr = LqrPolicy::continuous(
            lin.a(),
            lin.b(),
            q,
            r,
            &Vector::zeros(12),
            &u0,
            quad.control_bounds().clone(),
        )?;
        let r0 = Matrix3::identity();
        let je = error_jacobian(&r0);
        Ok(Self {
            neg_k_je: -(lqr.gain() * &je),
            two_je_t_p: je.transpose() * lqr.p() * 2.0,
            lqr,
            p0,
            r0,
        })
    }
    /// The 12-D LQR.
    pub fn inner(&self) -> &LqrPolicy {
        &self.lqr
    }
}

impl EquilibriumPolicy for QuadrotorLqr {
    fn nx(&self) -> usize {
        22
    }
    fn nu(&self) -> usize {
        self.lqr.nu()
    }
    fn control(&self, x: &Vector, u: &mut Vector) {
        let e = self.error(x);
        self.unsaturated(&e, u.as_mut_slice());
        self.lqr.bounds().clamp(u);
    }
    fn jacobian(&self, x: &Vector, mu_x: &mut Matrix) {
        // Rows of −K J_e, zero on saturated axes (on the stack for up to 64 thrusters).
        let e = self.error(x);
        let nu = self.lqr.nu();
        let (mut buf, mut heap) = ([0.0; 64], Vec::new());
        let ub: &mut [f64] = if nu <= 64 {
            &mut buf[..nu]
        } else {
            heap.resize(nu, 0.0);
            &mut heap
        };
        self.unsaturated(&e, ub);
        let b = self.lqr.bounds();
        for i in 0..nu {
            let free = ub[i] >= b.lower[i] && ub[i] <= b.upper[i];
            for j in 0..22 {
                mu_x[(i, j)] = if free { self.neg_k_je[(i, j)] } else { 0.0 };
            }
        }
    }
    fn lyapunov(&self) -> Option<&dyn Lyapunov> {
        Some(self)
    }
}

impl QuadrotorLqr {
    fn error(&self, x: &Vector) -> [f64; 12] {
        let mut e = [0.0; 12];
        error_into(x, &self.p0, &self.r0, &mut e);
        e
    }
    /// u₀ − K e (before saturation) into `u` (length nu).
    fn unsaturated(&self, e: &[f64; 12], u: &mut [f64]) {
        u.fill(0.0);
        kle3_core::small::gemv_acc(self.lqr.gain().as_slice(), e, u);
        for (ui, u0) in u.iter_mut().zip(self.lqr.u0().as_slice()) {
            *ui = u0 - *ui;
        }
    }
}

impl Lyapunov for QuadrotorLqr {
    fn value(&self, x: &Vector) -> f64 {
        let e = self.error(x);
        kle3_core::small::bilinear(self.lqr.p().as_slice(), 12, |i| e[i], |i| e[i])
    }
    fn gradient(&self, x: &Vector, grad: &mut Vector) {
        // ∂V/∂x = 2 J_eᵀ P e.
        let e = self.error(x);
        grad.fill(0.0);
        kle3_core::small::gemv_acc(self.two_je_t_p.as_slice(), &e, grad.as_mut_slice());
    }
}
