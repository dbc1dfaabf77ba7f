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

impl ContactParams {
    /// The force law's parameters (k, b, μ, w, ε) as numbers of type T (dual numbers: real,
    /// with no derivative part).
    pub(crate) fn law<T: RealField + Copy>(&self) -> (T, T, T, T, T) {
        (
            c(self.stiffness),
            c(self.damping),
            c(self.friction),
            c(self.smoothing),
            c(self.velocity_smoothing),
        )
    }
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

/// The world force on a sphere with penetration d = r − c_z and world velocity ċ (module docs);
/// `p` = (k, b, μ, w, ε).
#[inline]
fn ground_force<T: RealField + Copy>(d: T, vel: &Vector3<T>, p: (T, T, T, T, T)) -> Vector3<T> {
    let (k, b, mu, w, eps) = p;
    let phi = softplus(d, w);
    let fn_ = logistic(d / w) * softplus(k * phi - b * vel.z, k * w);
    let vt = (vel.x * vel.x + vel.y * vel.y + eps * eps).sqrt();
    Vector3::new(-mu * fn_ * vel.x / vt, -mu * fn_ * vel.y / vt, fn_)
}

/// ∂F/∂p_z (through d = r − p_z: ∂d/∂p_z = −1) and ∂F/∂ṗ (3×3) of [`ground_force`] at (d, ṗ),
/// in one evaluation with four derivative lanes (d, ṗ_x, ṗ_y, ṗ_z): each lane's arithmetic is
/// that of one scalar dual number seeded in its direction, and the real parts (the exp, ln and
/// √ of the force law) are evaluated once instead of once per direction (test
/// `force_law_jacobians_equal_one_dual_number_per_direction`).
fn force_law_jacobians(
    d: f64,
    pdot: &Vector3<f64>,
    p: &ContactParams,
) -> (Vector3<f64>, nalgebra::Matrix3<f64>) {
    use num_dual::DualSVec64;
    let lane = |re: f64, dir: usize, seed: f64| {
        let mut eps = nalgebra::SVector::<f64, 4>::zeros();
        eps[dir] = seed;
        DualSVec64::new(re, num_dual::Derivative::some(eps))
    };
    let dd = lane(d, 0, -1.0);
    let dvel = Vector3::new(
        lane(pdot.x, 1, 1.0),
        lane(pdot.y, 2, 1.0),
        lane(pdot.z, 3, 1.0),
    );
    let df = ground_force(dd, &dvel, p.law());
    let eps = |v: &DualSVec64<4>| v.eps.unwrap_generic(nalgebra::Const::<4>, nalgebra::U1);
    let (ex, ey, ez) = (eps(&df.x), eps(&df.y), eps(&df.z));
    let f_pz = Vector3::new(ex[0], ey[0], ez[0]);
    let f_v = nalgebra::Matrix3::new(
        ex[1], ex[2], ex[3], ey[1], ey[2], ey[3], ez[1], ez[2], ez[3],
    );
    (f_pz, f_v)
}

/// Adds ∂τ_c/∂q and ∂τ_c/∂q̇ (n×n each) of the contacts' joint torques τ_c = Σ_c J_cᵀ F_c into
/// `dq`, `dv`, analytically (Carpentier–Mansard style, in world coordinates): with the contact
/// point p (world), its velocity ṗ, the world force F(p_z, ṗ) and the wrench w = [p × F; F],
/// for joints j, k on the point's chain (k ⪯ b, j ⪯ b):
///   ∂τⱼ/∂qₖ = (Jₖ × Jⱼ)·w [k ⪯ j] + Jⱼ·[∂p × F + p × ∂F; ∂F],  ∂p = vₖ + ωₖ × p,
///   ∂F = F_p ∂p + F_ṗ ∂ṗ,  ∂ṗ = lin(dV) + ang(dV) × p + Ω × ∂p,  dV = Jₖ × (V_b − V_λ(k)),
///   ∂τⱼ/∂q̇ₖ = Jⱼ·[p × ∂F; ∂F] with ∂F = F_ṗ ∂p,
/// where J, V are the world joint motions and body velocities and F_p, F_ṗ the 3×3 Jacobians
/// of the force law (by dual numbers on that small function alone). `x_world` holds the body
/// placements; `j_world`, `v_world` (length n) the world joint motions and body velocities.
#[allow(clippy::too_many_arguments)]
pub fn add_contact_derivatives(
    model: &Model,
    x_world: &[crate::spatial::Xform<f64>],
    j_world: &[Vector6<f64>],
    v_world: &[Vector6<f64>],
    points: &[ContactPoint],
    p: &ContactParams,
    dq: &mut nalgebra::DMatrix<f64>,
    dv: &mut nalgebra::DMatrix<f64>,
) {
    let params = p.law();
    let mut stack = [0usize; 64];
    let mut heap = Vec::new();
    for cp in points {
        let x = &x_world[cp.body];
        let pos = x.r + x.e.tr_mul(&cp.position);
        let vb = v_world[cp.body];
        let (om, vo) = (
            Vector3::new(vb[0], vb[1], vb[2]),
            Vector3::new(vb[3], vb[4], vb[5]),
        );
        let pdot = vo + om.cross(&pos);
        let d = cp.radius - pos.z;
        let f = ground_force(d, &pdot, params);
        let (f_pz, f_v) = force_law_jacobians(d, &pdot, p);
        let wrench =
            |pp: &Vector3<f64>, ff: &Vector3<f64>, dp: &Vector3<f64>, df: &Vector3<f64>| {
                let n = dp.cross(ff) + pp.cross(df);
                Vector6::new(n.x, n.y, n.z, df.x, df.y, df.z)
            };
        let w = wrench(&pos, &f, &Vector3::zeros(), &f);
        // The point's chain, root first (on the stack up to 64 deep).
        let mut len = 0;
        let mut b = Some(cp.body);
        while let Some(bb) = b {
            len += 1;
            b = model.bodies[bb].parent;
        }
        let chain: &mut [usize] = if len <= stack.len() {
            &mut stack[..len]
        } else {
            heap.resize(len, 0);
            &mut heap[..]
        };
        let (mut b, mut at) = (Some(cp.body), len);
        while let Some(bb) = b {
            at -= 1;
            chain[at] = bb;
            b = model.bodies[bb].parent;
        }
        let chain = &*chain;
        for &k in chain {
            let jk = j_world[k];
            let (wk, vk) = (
                Vector3::new(jk[0], jk[1], jk[2]),
                Vector3::new(jk[3], jk[4], jk[5]),
            );
            let dp = vk + wk.cross(&pos);
            let v_parent = match model.bodies[k].parent {
                Some(pk) => v_world[pk],
                None => Vector6::zeros(),
            };
            let dvel = crate::spatial::cross_motion(&jk, &(vb - v_parent));
            let dpdot = Vector3::new(dvel[3], dvel[4], dvel[5])
                + Vector3::new(dvel[0], dvel[1], dvel[2]).cross(&pos)
                + om.cross(&dp);
            let df_q = f_pz * dp.z + f_v * dpdot;
            let dw_q = wrench(&pos, &f, &dp, &df_q);
            let df_v = f_v * dp;
            let dw_v = wrench(&pos, &f, &Vector3::zeros(), &df_v);
            for &j in chain {
                let jj = j_world[j];
                let mut tq = jj.dot(&dw_q);
                if k < j {
                    tq += crate::spatial::cross_motion(&jk, &jj).dot(&w);
                }
                dq[(j, k)] += tq;
                dv[(j, k)] += jj.dot(&dw_v);
            }
        }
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
    let (k, b, mu, w, eps): (T, T, T, T, T) = p.law();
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
        let f_world = ground_force(c::<T>(cp.radius) - pos.z, &vel, (k, b, mu, w, eps));
        let f_body = x.e * f_world;
        let n_body = r_b.cross(&f_body);
        f_ext[cp.body] += Vector6::new(n_body.x, n_body.y, n_body.z, f_body.x, f_body.y, f_body.z);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_dual::Dual64;

    /// The force law's Jacobians as they were computed before [`force_law_jacobians`]: one
    /// scalar dual number per direction (d, then ṗ_x, ṗ_y, ṗ_z), four evaluations.
    fn one_dual_per_direction(
        d: f64,
        pdot: &Vector3<f64>,
        p: &ContactParams,
    ) -> (Vector3<f64>, nalgebra::Matrix3<f64>) {
        let dp = p.law::<Dual64>();
        let (mut f_pz, mut f_v) = (Vector3::zeros(), nalgebra::Matrix3::zeros());
        for dir in 0..4 {
            let mut dd = Dual64::from(d);
            let mut dvel = pdot.map(Dual64::from);
            if dir == 0 {
                dd.eps = -1.0;
            } else {
                dvel[dir - 1].eps = 1.0;
            }
            let df = ground_force(dd, &dvel, dp);
            let col = Vector3::new(df.x.eps, df.y.eps, df.z.eps);
            if dir == 0 {
                f_pz = col;
            } else {
                f_v.set_column(dir - 1, &col);
            }
        }
        (f_pz, f_v)
    }

    #[test]
    fn force_law_jacobians_equal_one_dual_number_per_direction() {
        // Bit for bit (so the contact Jacobians, and every run that plans on them, keep their
        // numbers), from far above the ground (e^{d/w} underflows) through the smoothing width
        // to deep penetration, with sliding and still contacts, and non-default parameters.
        let defaults = ContactParams::default();
        let stiff = ContactParams {
            stiffness: 1e5,
            damping: 50.0,
            friction: 1.1,
            smoothing: 5e-4,
            velocity_smoothing: 1e-3,
            ..defaults
        };
        let mut compared = 0;
        for cp in [defaults, stiff] {
            for i in 0..400 {
                let t = i as f64;
                // d from −0.5 m to +0.05 m, denser near 0.
                let d = -0.5 * (1.0 - t / 400.0).powi(3) + 0.05 * (t / 400.0).powi(2);
                let pdot = Vector3::new(
                    0.8 * (0.37 * t).sin(),
                    if i % 3 == 0 {
                        0.0
                    } else {
                        0.3 * (0.11 * t).cos()
                    },
                    -0.6 * (0.23 * t).sin(),
                );
                let (a, b) = (
                    force_law_jacobians(d, &pdot, &cp),
                    one_dual_per_direction(d, &pdot, &cp),
                );
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(
                    bits(a.0.as_slice()),
                    bits(b.0.as_slice()),
                    "F_pz at d = {d}"
                );
                assert_eq!(bits(a.1.as_slice()), bits(b.1.as_slice()), "F_ṗ at d = {d}");
                compared += usize::from(b.1.amax() > 0.0);
            }
        }
        assert!(
            compared > 300,
            "only {compared} states with a nonzero force"
        );
    }
}
