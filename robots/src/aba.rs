//! Articulated-body algorithm: forward dynamics q̈ = M⁻¹(τ − C q̇ − g + Σ Jᵀ f_ext), O(n)
//! (Featherstone Table 7.1).

use nalgebra::{RealField, Vector3, Vector6};

use crate::data::Data;
use crate::kinematics::update_transforms;
use crate::model::Model;
use crate::spatial::{c, cross_force, cross_motion};

/// Forward dynamics: writes q̈ (length n) into `data.out`. `f_ext`: optional external forces
/// on each body, in body coordinates. Armature is included in Dᵢ.
pub fn aba<T: RealField + Copy>(
    model: &Model,
    data: &mut Data<T>,
    q: &[T],
    qd: &[T],
    tau: &[T],
    f_ext: Option<&[Vector6<T>]>,
) {
    update_transforms(model, data, q);
    let n = model.nq();
    for i in 0..n {
        let vj = data.s[i] * qd[i];
        let vp = match model.bodies[i].parent {
            Some(p) => data.v[p],
            None => Vector6::zeros(),
        };
        data.v[i] = data.x_up[i].motion_by(data.rot_shape[i], &vp) + vj;
        data.c[i] = cross_motion(&data.v[i], &vj);
        data.ia[i] = data.inertia[i];
        let iv = data.inertia[i] * data.v[i];
        data.f[i] = cross_force(&data.v[i], &iv);
        if let Some(fe) = f_ext {
            data.f[i] -= fe[i];
        }
    }
    for i in (0..n).rev() {
        data.u_vec[i] = data.ia[i] * data.s[i];
        data.d[i] = data.s[i].dot(&data.u_vec[i]) + c::<T>(model.bodies[i].armature);
        data.u[i] = tau[i] - data.s[i].dot(&data.f[i]);
        if let Some(p) = model.bodies[i].parent {
            let ui = data.u_vec[i];
            let ia = data.ia[i] - ui * ui.transpose() / data.d[i];
            let pa = data.f[i] + ia * data.c[i] + ui * (data.u[i] / data.d[i]);
            let (x, shape) = (&data.x_up[i], data.rot_shape[i]);
            data.ia[p] += x.tr_inertia_by(shape, &ia);
            let fp = x.tr_force_by(shape, &pa);
            data.f[p] += fp;
        }
    }
    let g: Vector3<T> = model.gravity.map(c);
    let a0 = Vector6::new(T::zero(), T::zero(), T::zero(), -g.x, -g.y, -g.z);
    for i in 0..n {
        let ap = match model.bodies[i].parent {
            Some(p) => data.a[p],
            None => a0,
        };
        let a = data.x_up[i].motion_by(data.rot_shape[i], &ap) + data.c[i];
        let qdd = (data.u[i] - data.u_vec[i].dot(&a)) / data.d[i];
        data.out[i] = qdd;
        data.a[i] = a + data.s[i] * qdd;
    }
}
