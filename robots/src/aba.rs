//! Articulated-body algorithm: forward dynamics q̈ = M⁻¹(τ − C q̇ − g + Σ Jᵀ f_ext), O(n)
//! (Featherstone Table 7.1).

use nalgebra::{RealField, Vector3, Vector6};

use crate::data::Data;
use crate::kinematics::update_transforms;
use crate::model::Model;
use crate::spatial::{c, cross_force, cross_motion, Xform, ROT_IDENTITY};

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
        data.v[i] = motion(data.rot_shape[i], &data.x_up[i], &vp) + vj;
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
            let x = &data.x_up[i];
            let (ia_p, fp) = match data.rot_shape[i] {
                0 => (x.tr_inertia_shaped::<0>(&ia), x.tr_force_shaped::<0>(&pa)),
                1 => (x.tr_inertia_shaped::<1>(&ia), x.tr_force_shaped::<1>(&pa)),
                2 => (x.tr_inertia_shaped::<2>(&ia), x.tr_force_shaped::<2>(&pa)),
                ROT_IDENTITY => (
                    x.tr_inertia_shaped::<ROT_IDENTITY>(&ia),
                    x.tr_force_shaped::<ROT_IDENTITY>(&pa),
                ),
                _ => (x.tr_inertia(&ia), x.tr_force(&pa)),
            };
            data.ia[p] += ia_p;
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
        let a = motion(data.rot_shape[i], &data.x_up[i], &ap) + data.c[i];
        let qdd = (data.u[i] - data.u_vec[i].dot(&a)) / data.d[i];
        data.out[i] = qdd;
        data.a[i] = a + data.s[i] * qdd;
    }
}

/// X m by the rotation's known shape (`Data::rot_shape`; the same numbers as [`Xform::motion`]).
#[inline(always)]
fn motion<T: RealField + Copy>(shape: usize, x: &Xform<T>, m: &Vector6<T>) -> Vector6<T> {
    match shape {
        0 => x.motion_shaped::<0>(m),
        1 => x.motion_shaped::<1>(m),
        2 => x.motion_shaped::<2>(m),
        ROT_IDENTITY => x.motion_shaped::<ROT_IDENTITY>(m),
        _ => x.motion(m),
    }
}
