//! Joint transforms and forward kinematics.

use nalgebra::{Matrix3, RealField, Vector3, Vector6};

use crate::data::Data;
use crate::model::{JointKind, Model};
use crate::spatial::{axis_angle, Xform};

/// X_J(q) and S for one joint with axis `a` (already in scalar T).
#[inline]
pub fn joint_transform<T: RealField + Copy>(
    kind: &JointKind,
    a: &Vector3<T>,
    q: T,
) -> (Xform<T>, Vector6<T>) {
    let a = *a;
    match kind {
        JointKind::Revolute(_) => {
            let rot = axis_angle(&a, q);
            (
                Xform {
                    e: rot.transpose(),
                    r: Vector3::zeros(),
                },
                Vector6::new(a.x, a.y, a.z, T::zero(), T::zero(), T::zero()),
            )
        }
        JointKind::Prismatic(_) => (
            Xform {
                e: Matrix3::identity(),
                r: a * q,
            },
            Vector6::new(T::zero(), T::zero(), T::zero(), a.x, a.y, a.z),
        ),
    }
}

/// Fills `data.x_up` and `data.s` for configuration q (length n).
pub fn update_transforms<T: RealField + Copy>(model: &Model, data: &mut Data<T>, q: &[T]) {
    for (i, b) in model.bodies.iter().enumerate() {
        let (xj, s) = joint_transform(&b.kind, &data.axis[i], q[i]);
        data.x_up[i] = xj.compose(&data.x_tree[i]);
        data.s[i] = s;
    }
}

/// Fills `data.x_world` (body ← base Plücker transforms: each body's placement in the base
/// frame) from `data.x_up`, which must hold the transforms of the configuration.
pub fn update_world_placements<T: RealField + Copy>(model: &Model, data: &mut Data<T>) {
    for (i, b) in model.bodies.iter().enumerate() {
        data.x_world[i] = match b.parent {
            Some(p) => data.x_up[i].compose(&data.x_world[p]),
            None => data.x_up[i],
        };
    }
}

/// Placement of every body frame in the base frame (world ← body): rotation (body axes in world
/// coordinates) and origin, for configuration q.
pub fn forward_kinematics(model: &Model, q: &[f64]) -> Vec<(Matrix3<f64>, Vector3<f64>)> {
    let mut data = Data::<f64>::new(model);
    update_transforms(model, &mut data, q);
    update_world_placements(model, &mut data);
    data.x_world
        .iter()
        .map(|x| (x.e.transpose(), x.r))
        .collect()
}

/// The 6×n frame Jacobian of body `i` at q: the body's spatial velocity [ω; v] (in body
/// coordinates, v of the body origin) is J q̇.
pub fn frame_jacobian(model: &Model, q: &[f64], body: usize) -> nalgebra::DMatrix<f64> {
    let n = model.nq();
    let mut data = Data::<f64>::new(model);
    update_transforms(model, &mut data, q);
    let mut jac = nalgebra::DMatrix::zeros(6, n);
    // Walk from the body to the root, carrying the transform body ← j.
    let mut x = Xform::<f64>::identity();
    let mut j = Some(body);
    while let Some(k) = j {
        let col = x.motion(&data.s[k]);
        jac.set_column(k, &col);
        x = x.compose(&data.x_up[k]);
        j = model.bodies[k].parent;
    }
    jac
}
