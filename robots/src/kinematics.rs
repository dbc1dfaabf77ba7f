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
        if let Some((k, positive)) = data.coordinate_axis[i] {
            // About ±e_k: E_J = R(±e_k, q)ᵀ has rows i = k+1, j = k+2 (mod 3) mixed by
            // (c, ±s) and row k untouched; r = X_tree's (a revolute X_J has none). The same
            // numbers as Rodrigues' formula and the full product, bit for bit: c is formed as
            // Rodrigues forms the diagonal, 1 − (1 − cos q), and the products it drops are by 0.
            // S = [±e_k; 0] is constant (set by `Data::new`).
            let (s, co) = (q[i].sin(), q[i].cos());
            let cc = T::one() - (T::one() - co);
            let s = if positive { s } else { -s };
            let t = &data.x_tree[i];
            // The rows as constants: a run-time row index would keep E in memory.
            let e = match k {
                0 => mix_rows::<T, 1, 2>(&t.e, cc, s),
                1 => mix_rows::<T, 2, 0>(&t.e, cc, s),
                _ => mix_rows::<T, 0, 1>(&t.e, cc, s),
            };
            data.x_up[i] = Xform { e, r: t.r };
            continue;
        }
        if let JointKind::Prismatic(_) = b.kind {
            // X_J = (1, a·q): X_J ∘ X_tree = (E_tree, r_tree + E_treeᵀ a q) — `compose`'s
            // numbers without its product by the identity. S = [0; a] is constant.
            let t = &data.x_tree[i];
            let r = t.r + t.e.tr_mul(&(data.axis[i] * q[i]));
            data.x_up[i] = Xform { e: t.e, r };
            continue;
        }
        let (xj, s) = joint_transform(&b.kind, &data.axis[i], q[i]);
        data.x_up[i] = xj.compose(&data.x_tree[i]);
        data.s[i] = s;
    }
}

/// E with rows RI and RJ replaced by (c·E_RI + s·E_RJ, −s·E_RI + c·E_RJ).
#[inline(always)]
fn mix_rows<T: RealField + Copy, const RI: usize, const RJ: usize>(
    e: &Matrix3<T>,
    cc: T,
    s: T,
) -> Matrix3<T> {
    let mut out = *e;
    for col in 0..3 {
        let (ti, tj) = (e[(RI, col)], e[(RJ, col)]);
        out[(RI, col)] = cc * ti + s * tj;
        out[(RJ, col)] = -s * ti + cc * tj;
    }
    out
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::ModelBuilder;
    use crate::spatial::{rpy, Inertia};

    #[test]
    fn coordinate_axis_and_prismatic_transforms_equal_the_general_ones_bit_for_bit() {
        let mut b = ModelBuilder::new("axes");
        let axes = [
            Vector3::x(),
            -Vector3::y(),
            Vector3::z(),
            -Vector3::x(),
            Vector3::y(),
            -Vector3::z(),
            Vector3::new(0.3, -0.2, 0.9),
        ];
        // Then prismatic joints (their own shortcut: X_tree's rotation kept, not multiplied by
        // the identity), along a coordinate axis and along a general one.
        let slides = [Vector3::x(), -Vector3::z(), Vector3::new(0.6, 0.0, -0.8)];
        let kinds = axes
            .iter()
            .map(|a| JointKind::Revolute(*a))
            .chain(slides.iter().map(|a| JointKind::Prismatic(*a)));
        let mut parent = None;
        for (k, kind) in kinds.enumerate() {
            let t = k as f64;
            let rot = rpy(0.3 * t - 1.0, 0.2 + 0.1 * t, -0.4 * t);
            let p = Vector3::new(0.1 * t, -0.05, 0.2);
            parent = Some(b.body(&format!("j{k}"), parent, kind, (rot, p), Inertia::zero()));
        }
        let n = axes.len() + slides.len();
        let model = b.build();
        let mut fast = Data::<f64>::new(&model);
        let mut slow = Data::<f64>::new(&model);
        slow.coordinate_axis.iter_mut().for_each(|c| *c = None);
        assert_eq!(
            fast.coordinate_axis.iter().filter(|c| c.is_some()).count(),
            6
        );
        for s in 0..50 {
            let q: Vec<f64> = (0..n)
                .map(|i| (s as f64 * 0.37 + i as f64).sin() * 3.0)
                .collect();
            update_transforms(&model, &mut fast, &q);
            update_transforms(&model, &mut slow, &q);
            for (i, b) in model.bodies.iter().enumerate() {
                // The general joint transform composed with X_tree, and S.
                let (xj, s_ref) = joint_transform(&b.kind, &slow.axis[i], q[i]);
                let reference = xj.compose(&slow.x_tree[i]);
                for d in [&fast, &slow] {
                    assert_eq!(d.x_up[i].e, reference.e, "state {s}, joint {i}");
                    assert_eq!(d.x_up[i].r, reference.r, "state {s}, joint {i}");
                    assert_eq!(d.s[i], s_ref, "state {s}, joint {i}");
                }
            }
        }
    }
}
