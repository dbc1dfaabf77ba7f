//! Composite rigid-body algorithm: the joint-space mass matrix M(q) (Featherstone Table 6.2).

use nalgebra::RealField;

use crate::data::Data;
use crate::kinematics::update_transforms;
use crate::model::Model;
use crate::spatial::c;

/// Writes M(q) (n×n, symmetric positive definite, armature on the diagonal) into `data.m`.
pub fn crba<T: RealField + Copy>(model: &Model, data: &mut Data<T>, q: &[T]) {
    update_transforms(model, data, q);
    let n = model.nq();
    // Composite inertias in compact form (10 numbers; Xᵀ I X in ~75 operations).
    data.ycrb.copy_from_slice(&data.rbi);
    for i in (0..n).rev() {
        if let Some(p) = model.bodies[i].parent {
            let add = data.x_up[i].tr_rbi(&data.ycrb[i]);
            data.ycrb[p].add_assign(&add);
        }
    }
    let Data {
        m, ycrb, s, x_up, ..
    } = data;
    let m = m.as_mut_slice();
    for i in 0..n {
        let mut f = ycrb[i].mul_motion(&s[i]);
        m[i * n + i] = s[i].dot(&f) + c::<T>(model.bodies[i].armature);
        let mut j = i;
        while let Some(p) = model.bodies[j].parent {
            f = x_up[j].tr_force(&f);
            j = p;
            let h = s[j].dot(&f);
            // Column-major: (i, j) at j·n + i.
            m[j * n + i] = h;
            m[i * n + j] = h;
        }
    }
}
