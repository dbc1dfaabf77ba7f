//! Composite rigid-body algorithm: the joint-space mass matrix M(q) (Featherstone Table 6.2).

use nalgebra::{RealField, Vector6};

use crate::data::Data;
use crate::kinematics::update_transforms;
use crate::model::Model;
use crate::spatial::c;

/// Writes M(q) (n×n, symmetric positive definite, armature on the diagonal) into `data.m`.
pub fn crba<T: RealField + Copy>(model: &Model, data: &mut Data<T>, q: &[T]) {
    update_transforms(model, data, q);
    let n = model.nq();
    // Composite inertias in compact form (10 numbers), Xᵀ I X by the rotation's shape
    // (`Data::rot_shape`: an unrotated X_tree leaves a plane rotation or none).
    data.ycrb.copy_from_slice(&data.rbi);
    for i in (0..n).rev() {
        if let Some(p) = model.bodies[i].parent {
            let add = data.x_up[i].tr_rbi_by(data.rot_shape[i], &data.ycrb[i]);
            data.ycrb[p].add_assign(&add);
        }
    }
    let Data {
        m,
        ycrb,
        s,
        x_up,
        s_axis,
        rot_shape,
        plain_path,
        ..
    } = data;
    let m = m.as_mut_slice();
    for i in 0..n {
        let mut f = match s_axis[i] {
            Some((0, pos)) => ycrb[i].mul_axis::<0>(pos),
            Some((1, pos)) => ycrb[i].mul_axis::<1>(pos),
            Some((2, pos)) => ycrb[i].mul_axis::<2>(pos),
            Some((3, pos)) => ycrb[i].mul_axis::<3>(pos),
            Some((4, pos)) => ycrb[i].mul_axis::<4>(pos),
            Some((_, pos)) => ycrb[i].mul_axis::<5>(pos),
            None => ycrb[i].mul_motion(&s[i]),
        };
        m[i * n + i] = s_dot(s_axis[i], &s[i], &f) + c::<T>(model.bodies[i].armature);
        let mut j = i;
        // A path of general rotations only takes the loop without the shape dispatch (which
        // costs such a column ≈ 3 %: the panda's).
        if plain_path[i] {
            while let Some(p) = model.bodies[j].parent {
                f = x_up[j].tr_force(&f);
                j = p;
                let h = s_dot(s_axis[j], &s[j], &f);
                m[j * n + i] = h;
                m[i * n + j] = h;
            }
            continue;
        }
        while let Some(p) = model.bodies[j].parent {
            f = x_up[j].tr_force_by(rot_shape[j], &f);
            j = p;
            let h = s_dot(s_axis[j], &s[j], &f);
            // Column-major: (i, j) at j·n + i.
            m[j * n + i] = h;
            m[i * n + j] = h;
        }
    }
}

/// Sᵀf: ±f_K when S = ±e_K (`Data::s_axis`; the same number as the dot product, up to the sign
/// of a zero), else the dot product. Constant indices: a run-time one would keep f in memory.
#[inline(always)]
fn s_dot<T: RealField + Copy>(axis: Option<(usize, bool)>, s: &Vector6<T>, f: &Vector6<T>) -> T {
    let (k, pos) = match axis {
        Some(a) => a,
        None => return s.dot(f),
    };
    let v = match k {
        0 => f[0],
        1 => f[1],
        2 => f[2],
        3 => f[3],
        4 => f[4],
        _ => f[5],
    };
    if pos {
        v
    } else {
        -v
    }
}
