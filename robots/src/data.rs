//! The per-call workspace of the rigid-body algorithms (Pinocchio's `Data`): allocated once per
//! model and scalar type, reused by every call.

use nalgebra::{DMatrix, DVector, Matrix6, RealField, Vector6};

use crate::model::Model;
use crate::spatial::{Rbi, Xform};

/// Workspace for RNEA, CRBA and ABA over scalar T.
#[derive(Debug, Clone)]
pub struct Data<T: RealField + Copy> {
    /// Parent-to-body transforms X_up(i) = X_J(qᵢ) X_tree(i).
    pub x_up: Vec<Xform<T>>,
    /// Motion subspace Sᵢ (body frame).
    pub s: Vec<Vector6<T>>,
    /// Body velocities.
    pub v: Vec<Vector6<T>>,
    /// Body accelerations (RNEA, ABA).
    pub a: Vec<Vector6<T>>,
    /// Body forces (RNEA) / bias forces pA (ABA).
    pub f: Vec<Vector6<T>>,
    /// Velocity-product accelerations cᵢ (ABA).
    pub c: Vec<Vector6<T>>,
    /// Articulated (ABA) or composite (CRBA) inertias.
    pub ia: Vec<Matrix6<T>>,
    /// Uᵢ = IAᵢSᵢ.
    pub u_vec: Vec<Vector6<T>>,
    /// Dᵢ = SᵢᵀUᵢ (+ armature).
    pub d: Vec<T>,
    /// uᵢ = τᵢ − SᵢᵀpAᵢ.
    pub u: Vec<T>,
    /// Spatial inertias of the bodies in scalar T (constant).
    pub inertia: Vec<Matrix6<T>>,
    /// The same in compact form (constant).
    pub rbi: Vec<Rbi<T>>,
    /// Composite inertias (CRBA), compact.
    pub ycrb: Vec<Rbi<T>>,
    /// X_tree and joint axes in scalar T (constant; converted once).
    pub x_tree: Vec<Xform<T>>,
    /// Joint axes in scalar T.
    pub axis: Vec<nalgebra::Vector3<T>>,
    /// For a revolute joint about a coordinate axis ±e_k: (k, +1 or −1) — its transform then
    /// mixes two rows of X_tree (12 products instead of Rodrigues and a 3×3 product).
    pub coordinate_axis: Vec<Option<(usize, bool)>>,
    /// For a joint whose S is a unit 6-vector ±e_K (a revolute joint about a coordinate axis:
    /// K < 3; a prismatic joint along one: K = 3 + axis): (K, +1 or −1) — CRBA then takes
    /// I·S as a column of I and Sᵀf as ±f_K.
    pub s_axis: Vec<Option<(usize, bool)>>,
    /// The shape of each `x_up` rotation known from the model ([`crate::spatial::ROT_GENERAL`]).
    pub rot_shape: Vec<usize>,
    /// Whether every transform on body i's path to the root that CRBA applies has a general
    /// rotation (then its column takes the loop without the shape dispatch).
    pub plain_path: Vec<bool>,
    /// Joint-space output (τ from RNEA, q̈ from ABA), length n.
    pub out: DVector<T>,
    /// Mass matrix (CRBA), n×n.
    pub m: DMatrix<T>,
    /// Body placements in the base frame (contact forces), base ← body.
    pub x_world: Vec<Xform<T>>,
}

impl<T: RealField + Copy> Data<T> {
    /// A workspace for `model`.
    pub fn new(model: &Model) -> Self {
        let n = model.nq();
        let z6 = Vector6::zeros();
        use crate::model::JointKind;
        use crate::spatial::{ROT_GENERAL, ROT_IDENTITY};
        // S = ±e_K for a joint about or along a coordinate axis (K < 3 revolute, 3 + axis
        // prismatic); the other per-joint shortcuts follow from it.
        let s_axis: Vec<Option<(usize, bool)>> = model
            .bodies
            .iter()
            .map(|b| {
                let (a, offset) = match b.kind {
                    JointKind::Revolute(a) => (a, 0),
                    JointKind::Prismatic(a) => (a, 3),
                };
                (0..3).find_map(|k| {
                    let others = (0..3).filter(|&i| i != k).all(|i| a[i] == 0.0);
                    (others && a[k].abs() == 1.0).then_some((offset + k, a[k] > 0.0))
                })
            })
            .collect();
        let coordinate_axis = s_axis.iter().map(|a| a.filter(|&(k, _)| k < 3)).collect();
        let rot_shape = model
            .bodies
            .iter()
            .zip(&s_axis)
            .map(|(b, axis)| match (b.kind, axis) {
                _ if b.x_tree.e != nalgebra::Matrix3::identity() => ROT_GENERAL,
                (JointKind::Prismatic(_), _) => ROT_IDENTITY,
                (JointKind::Revolute(_), Some((k, _))) => *k,
                (JointKind::Revolute(_), None) => ROT_GENERAL,
            })
            .collect();
        let mut d = Self {
            x_up: vec![Xform::identity(); n],
            // Constant per joint (revolute [a; 0], prismatic [0; a]); `update_transforms`
            // rewrites it only for joints it does not specialise.
            s: model
                .bodies
                .iter()
                .map(|b| {
                    let z = T::zero();
                    match b.kind {
                        JointKind::Revolute(a) => {
                            let a = a.map(crate::spatial::c::<T>);
                            Vector6::new(a.x, a.y, a.z, z, z, z)
                        }
                        JointKind::Prismatic(a) => {
                            let a = a.map(crate::spatial::c::<T>);
                            Vector6::new(z, z, z, a.x, a.y, a.z)
                        }
                    }
                })
                .collect(),
            v: vec![z6; n],
            a: vec![z6; n],
            f: vec![z6; n],
            c: vec![z6; n],
            ia: vec![Matrix6::zeros(); n],
            u_vec: vec![z6; n],
            d: vec![T::zero(); n],
            u: vec![T::zero(); n],
            inertia: model.bodies.iter().map(|b| b.inertia.matrix()).collect(),
            rbi: model.bodies.iter().map(|b| Rbi::of(&b.inertia)).collect(),
            ycrb: model.bodies.iter().map(|b| Rbi::of(&b.inertia)).collect(),
            x_tree: model
                .bodies
                .iter()
                .map(|b| Xform {
                    e: b.x_tree.e.map(crate::spatial::c),
                    r: b.x_tree.r.map(crate::spatial::c),
                })
                .collect(),
            axis: model
                .bodies
                .iter()
                .map(|b| match b.kind {
                    crate::model::JointKind::Revolute(a)
                    | crate::model::JointKind::Prismatic(a) => a.map(crate::spatial::c),
                })
                .collect(),
            coordinate_axis,
            s_axis,
            rot_shape,
            plain_path: Vec::new(),
            out: DVector::zeros(n),
            m: DMatrix::zeros(n, n),
            x_world: vec![Xform::identity(); n],
        };
        d.plain_path = (0..n)
            .map(|i| {
                let mut j = i;
                let mut plain = true;
                while let Some(p) = model.bodies[j].parent {
                    plain &= d.rot_shape[j] == ROT_GENERAL;
                    j = p;
                }
                plain
            })
            .collect();
        d
    }
}
