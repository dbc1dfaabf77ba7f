//! Soft ground contact: smooth penalty forces at contact spheres against the plane z = 0 (world),
//! applied as external body forces, differentiable everywhere (so dual numbers give exact
//! Jacobians).
//!
//! For a sphere of radius r at world point c with velocity ċ: penetration d = r − c_z,
//! φ(d) = softplus_w(d) = w·ln(1 + e^{d/w}) (a smooth max(d, 0) of width w),
//! normal force F_n = σ(d/w)·softplus_{w_f}(k φ(d) − b ċ_z) with σ the logistic function (zero,
//! to e^{d/w}, out of contact; the damping cannot pull), w_f = k·w, and smooth Coulomb friction
//! F_t = −μ F_n v_t / √(‖v_t‖² + ε²) on the tangential velocity v_t = (ċ_x, ċ_y).

use nalgebra::{RealField, Vector3, Vector6};
use serde::Deserialize;

use crate::data::Data;
use crate::kinematics::update_world_placements;
use crate::model::Model;
use crate::spatial::c;

/// Ground-contact parameters (SI units).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContactParams {
    /// Normal stiffness k [N/m]. Default 2e4.
    pub stiffness: f64,
    /// Normal damping b [N·s/m]. Default 300.
    pub damping: f64,
    /// Coulomb friction coefficient μ. Default 0.4 (the half-cheetah's).
    pub friction: f64,
    /// Width w of the smooth penetration \[m\]. Default 1e-3.
    pub smoothing: f64,
    /// Velocity ε below which friction is viscous [m/s]. Default 1e-2.
    pub velocity_smoothing: f64,
    /// Integrator substeps per `step` (stiff contact). Default 4.
    pub substeps: usize,
}

impl Default for ContactParams {
    fn default() -> Self {
        Self {
            stiffness: 2e4,
            damping: 300.0,
            friction: 0.4,
            smoothing: 1e-3,
            velocity_smoothing: 1e-2,
            substeps: 4,
        }
    }
}

/// A contact sphere on a body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactPoint {
    /// Body index.
    pub body: usize,
    /// Centre in the body frame \[m\].
    pub position: Vector3<f64>,
    /// Radius \[m\].
    pub radius: f64,
}

fn softplus<T: RealField + Copy>(x: T, w: T) -> T {
    // w·ln(1 + e^{x/w}), overflow-safe
    let z = x / w;
    if z > c(30.0) {
        x
    } else {
        w * (T::one() + z.exp()).ln()
    }
}

/// 1/(1 + e^{−z}), evaluated so that nothing overflows: for z ≪ 0 (a point far above the
/// ground) e^{−z} would be ∞ and, with dual numbers, its derivative ∞/∞ = NaN.
fn logistic<T: RealField + Copy>(z: T) -> T {
    if z >= T::zero() {
        T::one() / (T::one() + (-z).exp())
    } else {
        let e = z.exp();
        e / (T::one() + e)
    }
}

/// World placement (into `data.x_world`) and body-frame velocity of every body (needs
/// `data.x_up` filled).
fn world_kinematics<T: RealField + Copy>(model: &Model, data: &mut Data<T>, qd: &[T]) {
    update_world_placements(model, data);
    for (i, b) in model.bodies.iter().enumerate() {
        let vp = match b.parent {
            Some(p) => data.x_up[i].motion(&data.v[p]),
            None => Vector6::zeros(),
        };
        data.v[i] = vp + data.s[i] * qd[i];
    }
}

/// External forces (body coordinates) of the contact points at (q, q̇) into `f_ext`; `data.x_up`
/// and `data.s` must hold the transforms of q (see `update_transforms`). Overwrites `data.v`.
pub fn contact_forces<T: RealField + Copy>(
    model: &Model,
    data: &mut Data<T>,
    qd: &[T],
    points: &[ContactPoint],
    p: &ContactParams,
    f_ext: &mut [Vector6<T>],
) {
    for f in f_ext.iter_mut() {
        *f = Vector6::zeros();
    }
    if points.is_empty() {
        return;
    }
    world_kinematics(model, data, qd);
    let (k, b, mu, w, eps): (T, T, T, T, T) = (
        c(p.stiffness),
        c(p.damping),
        c(p.friction),
        c(p.smoothing),
        c(p.velocity_smoothing),
    );
    for cp in points {
        let x = &data.x_world[cp.body];
        let r_b: Vector3<T> = cp.position.map(c);
        // Body → world: rotation Eᵀ, origin x.r.
        let pos = x.r + x.e.tr_mul(&r_b);
        let vb = data.v[cp.body];
        let (om, vl) = (
            vb.fixed_rows::<3>(0).into_owned(),
            vb.fixed_rows::<3>(3).into_owned(),
        );
        let vel = x.e.tr_mul(&(vl + om.cross(&r_b)));
        let d = c::<T>(cp.radius) - pos.z;
        let phi = softplus(d, w);
        let fn_ = logistic(d / w) * softplus(k * phi - b * vel.z, k * w);
        let vt = (vel.x * vel.x + vel.y * vel.y + eps * eps).sqrt();
        let f_world = Vector3::new(-mu * fn_ * vel.x / vt, -mu * fn_ * vel.y / vt, fn_);
        let f_body = x.e * f_world;
        let n_body = r_b.cross(&f_body);
        f_ext[cp.body] += Vector6::new(n_body.x, n_body.y, n_body.z, f_body.x, f_body.y, f_body.z);
    }
}
