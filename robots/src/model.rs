//! The immutable rigid-body model (Pinocchio's `Model`): a tree of bodies, each attached to its
//! parent by one 1-dof joint, built once (from URDF or in code).

use nalgebra::{Matrix3, Vector3};

use crate::spatial::{Inertia, Xform};

/// A 1-dof joint's kind, with its unit axis in the joint frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum JointKind {
    /// Rotation about the axis \[rad\]; `continuous` in URDF when unlimited.
    Revolute(Vector3<f64>),
    /// Translation along the axis \[m\].
    Prismatic(Vector3<f64>),
}

/// Limits and passive properties of a joint (SI units of the joint: m or rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Lower position limit (−∞ when none).
    pub lower: f64,
    /// Upper position limit (+∞ when none).
    pub upper: f64,
    /// Effort limit [N or N·m] (∞ when none).
    pub effort: f64,
    /// Velocity limit [m/s or rad/s] (∞ when none).
    pub velocity: f64,
}

/// One moving body and the joint that connects it to its parent.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// The joint's name (the generalised coordinate's name).
    pub joint_name: String,
    /// The body's (link's) name.
    pub link_name: String,
    /// Parent body index (None: attached to the fixed base).
    pub parent: Option<usize>,
    /// Joint kind and axis.
    pub kind: JointKind,
    /// Joint frame relative to the parent body frame (X_tree).
    pub x_tree: Xform<f64>,
    /// The body's inertia in its own frame (fixed children merged in).
    pub inertia: Inertia,
    /// Limits.
    pub limits: JointLimits,
    /// Viscous damping b [N·s/m or N·m·s/rad] (τ = −b q̇).
    pub damping: f64,
    /// Coulomb friction from URDF (recorded; not applied — it is not smooth).
    pub friction: f64,
    /// Rotor inertia added to the joint's diagonal of M [kg or kg·m²].
    pub armature: f64,
    /// Joint stiffness k (τ = −k q).
    pub stiffness: f64,
}

/// A rigid-body tree with n one-dof joints, bodies in topological order (parent before child).
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    /// Robot name.
    pub name: String,
    /// The moving bodies.
    pub bodies: Vec<Body>,
    /// Gravity in the base frame [m/s²]. Default (0, 0, −9.81).
    pub gravity: Vector3<f64>,
    /// Inertia rigidly attached to the fixed base (for the record).
    pub base_inertia: Inertia,
}

impl Model {
    /// Number of generalised coordinates n (= velocities).
    pub fn nq(&self) -> usize {
        self.bodies.len()
    }
    /// Joint names in order.
    pub fn joint_names(&self) -> Vec<String> {
        self.bodies.iter().map(|b| b.joint_name.clone()).collect()
    }
    /// Index of a joint by name.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.bodies.iter().position(|b| b.joint_name == name)
    }
    /// Total mass of the moving bodies \[kg\].
    pub fn moving_mass(&self) -> f64 {
        self.bodies.iter().map(|b| b.inertia.mass).sum()
    }
}

/// Builds models in code (tests, plugins): bodies appended in topological order.
#[derive(Debug, Clone)]
pub struct ModelBuilder {
    model: Model,
}

impl ModelBuilder {
    /// An empty model with gravity (0, 0, −9.81).
    pub fn new(name: &str) -> Self {
        Self {
            model: Model {
                name: name.into(),
                bodies: Vec::new(),
                gravity: Vector3::new(0.0, 0.0, -9.81),
                base_inertia: Inertia::zero(),
            },
        }
    }
    /// Appends a body; `parent` must be an earlier body (or None for the base). Returns its index.
    /// The axis is normalised. `placement` = (R, p): the joint frame's axes and origin in the
    /// parent frame.
    pub fn body(
        &mut self,
        joint: &str,
        parent: Option<usize>,
        kind: JointKind,
        placement: (Matrix3<f64>, Vector3<f64>),
        inertia: Inertia,
    ) -> usize {
        assert!(
            parent.is_none_or(|p| p < self.model.bodies.len()),
            "parent must come first"
        );
        let kind = match kind {
            JointKind::Revolute(a) => JointKind::Revolute(a.normalize()),
            JointKind::Prismatic(a) => JointKind::Prismatic(a.normalize()),
        };
        self.model.bodies.push(Body {
            joint_name: joint.into(),
            link_name: format!("{joint}_link"),
            parent,
            kind,
            x_tree: Xform::from_placement(&placement.0, &placement.1),
            inertia,
            limits: JointLimits {
                lower: f64::NEG_INFINITY,
                upper: f64::INFINITY,
                effort: f64::INFINITY,
                velocity: f64::INFINITY,
            },
            damping: 0.0,
            friction: 0.0,
            armature: 0.0,
            stiffness: 0.0,
        });
        self.model.bodies.len() - 1
    }
    /// Sets gravity.
    pub fn gravity(&mut self, g: Vector3<f64>) -> &mut Self {
        self.model.gravity = g;
        self
    }
    /// The model.
    pub fn build(self) -> Model {
        self.model
    }
}
