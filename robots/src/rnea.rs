//! Recursive Newton–Euler: τ = M(q) q̈ + C(q, q̇) q̇ + g(q) − Σ Jᵀ f_ext (Featherstone Table 5.1).

use nalgebra::{RealField, Vector3, Vector6};

use crate::data::Data;
use crate::kinematics::update_transforms;
use crate::model::Model;
use crate::spatial::{c, cross_force, cross_motion};

/// Inverse dynamics: writes τ (length n) into `data.out`. `f_ext`: optional external forces on
/// each body, in body coordinates. Armature is included (τ += armature·q̈).
pub fn rnea<T: RealField + Copy>(
    model: &Model,
    data: &mut Data<T>,
    q: &[T],
    qd: &[T],
    qdd: &[T],
    f_ext: Option<&[Vector6<T>]>,
) {
    update_transforms(model, data, q);
    let g: Vector3<T> = model.gravity.map(c);
    let a0 = Vector6::new(T::zero(), T::zero(), T::zero(), -g.x, -g.y, -g.z);
    let n = model.nq();
    for i in 0..n {
        let vj = data.s[i] * qd[i];
        let (vp, ap) = match model.bodies[i].parent {
            Some(p) => (data.v[p], data.a[p]),
            None => (Vector6::zeros(), a0),
        };
        data.v[i] = data.x_up[i].motion(&vp) + vj;
        data.a[i] = data.x_up[i].motion(&ap) + data.s[i] * qdd[i] + cross_motion(&data.v[i], &vj);
        let iv = data.inertia[i] * data.v[i];
        data.f[i] = data.inertia[i] * data.a[i] + cross_force(&data.v[i], &iv);
        if let Some(fe) = f_ext {
            data.f[i] -= fe[i];
        }
    }
    for i in (0..n).rev() {
        data.out[i] = data.s[i].dot(&data.f[i]) + c::<T>(model.bodies[i].armature) * qdd[i];
        if let Some(p) = model.bodies[i].parent {
            let fp = data.x_up[i].tr_force(&data.f[i]);
            data.f[p] += fp;
        }
    }
}
