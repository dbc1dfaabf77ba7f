//! URDF → [`Model`], with the checks urdf-rs does not make (it returns links and joints
//! unordered, gives missing inertials mass 0 and does not normalise axes): one root, no cycles,
//! every joint's links exist, axes normalised, fixed children merged into their parent's
//! inertia, moving links with positive mass and a physical inertia. Meshes are never read.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use urdf_rs::JointType;

use crate::model::{Body, JointKind, JointLimits, Model};
use crate::spatial::{rpy, Inertia, Xform};

/// Why a URDF was refused. Every variant names the file and the element.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum UrdfError {
    /// The file could not be read.
    #[error("{file}: cannot read: {message}")]
    Io { file: String, message: String },
    /// Malformed XML or a value urdf-rs cannot parse (an unknown joint type included).
    #[error("{file}: malformed URDF: {message}")]
    Xml { file: String, message: String },
    /// A joint names a link that does not exist.
    #[error("{file}: <joint name=\"{joint}\">: {role} link `{link}` does not exist{hint}")]
    MissingLink {
        file: String,
        joint: String,
        role: &'static str,
        link: String,
        hint: String,
    },
    /// Not exactly one root link.
    #[error(
        "{file}: {count} root links ({roots}); expected exactly one link that is no joint's child"
    )]
    Roots {
        file: String,
        count: usize,
        roots: String,
    },
    /// A link is the child of two joints.
    #[error("{file}: <link name=\"{link}\"> is the child of joints `{first}` and `{second}`; expected one parent joint per link")]
    TwoParents {
        file: String,
        link: String,
        first: String,
        second: String,
    },
    /// The joints form a cycle (links unreachable from the root).
    #[error("{file}: the joints form a cycle through links {links}; expected a tree")]
    Cycle { file: String, links: String },
    /// A joint type kle3 does not support.
    #[error("{file}: <joint name=\"{joint}\" type=\"{kind}\">: unsupported joint type; expected revolute, continuous, prismatic, fixed or floating")]
    UnsupportedJoint {
        file: String,
        joint: String,
        kind: String,
    },
    /// A zero axis.
    #[error(
        "{file}: <joint name=\"{joint}\"> <axis xyz=\"{x} {y} {z}\">: expected a non-zero axis"
    )]
    ZeroAxis {
        file: String,
        joint: String,
        x: f64,
        y: f64,
        z: f64,
    },
    /// A moving body without positive mass.
    #[error("{file}: <link name=\"{link}\"> <mass value=\"{mass}\">: a moving link needs a mass > 0, or links below it that have mass (give it an <inertial>)")]
    BadMass {
        file: String,
        link: String,
        mass: f64,
    },
    /// A non-physical inertia tensor.
    #[error("{file}: <link name=\"{link}\"> <inertia>: {reason}; expected a symmetric positive-definite tensor (principal moments satisfying the triangle inequality)")]
    BadInertia {
        file: String,
        link: String,
        reason: String,
    },
    /// No moving joint.
    #[error("{file}: no revolute, continuous or prismatic joint; expected at least one")]
    NoJoints { file: String },
}

fn vec3(v: &urdf_rs::Vec3) -> Vector3<f64> {
    Vector3::new(v.0[0], v.0[1], v.0[2])
}

fn link_inertia(file: &str, link: &urdf_rs::Link) -> Result<Inertia, UrdfError> {
    let inr = &link.inertial;
    let i = &inr.inertia;
    let tensor = Matrix3::new(
        i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
    );
    if inr.mass.value < 0.0 || !inr.mass.value.is_finite() {
        return Err(UrdfError::BadMass {
            file: file.into(),
            link: link.name.clone(),
            mass: inr.mass.value,
        });
    }
    if !tensor.iter().all(|v| v.is_finite()) {
        return Err(UrdfError::BadInertia {
            file: file.into(),
            link: link.name.clone(),
            reason: "a non-finite entry".into(),
        });
    }
    let eig = SymmetricEigen::new(tensor).eigenvalues;
    let scale = eig.amax().max(1e-300);
    let mut p: Vec<f64> = eig.iter().copied().collect();
    p.sort_by(f64::total_cmp);
    if inr.mass.value > 0.0 && (p[0] <= -1e-12 * scale || p[0] + p[1] < p[2] * (1.0 - 1e-9)) {
        return Err(UrdfError::BadInertia {
            file: file.into(),
            link: link.name.clone(),
            reason: format!("principal moments {:.4e}, {:.4e}, {:.4e}", p[0], p[1], p[2]),
        });
    }
    let rot = rpy(
        inr.origin.rpy.0[0],
        inr.origin.rpy.0[1],
        inr.origin.rpy.0[2],
    );
    Ok(Inertia {
        mass: inr.mass.value,
        com: vec3(&inr.origin.xyz),
        inertia_com: rot * tensor * rot.transpose(),
    })
}

/// Reads a URDF file into a [`Model`].
pub fn load_urdf(path: &Path) -> Result<Model, UrdfError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| UrdfError::Io {
        file: file.clone(),
        message: e.to_string(),
    })?;
    parse_urdf(&text, &file)
}

/// Parses URDF text into a [`Model`]; `file` names the source in errors.
pub fn parse_urdf(text: &str, file: &str) -> Result<Model, UrdfError> {
    let (model, _) = build(text, file, false)?;
    check_moving(model, file)
}

/// Parses a URDF whose root link floats: six virtual joints `root_x, root_y, root_z` (prismatic
/// along the world axes) and `root_yaw, root_pitch, root_roll` (Z–Y–X Euler angles, singular at
/// pitch = ±π/2) come first. A `type="floating"` joint inside a URDF expands the same way, its
/// joints named `<joint>_x` … `<joint>_roll`.
pub fn parse_urdf_floating(text: &str, file: &str) -> Result<Model, UrdfError> {
    let (model, _) = build(text, file, true)?;
    check_moving(model, file)
}

/// A URDF whose joints are all fixed, lumped into one rigid body (the quadrotor's frame).
#[derive(Debug, Clone, PartialEq)]
pub struct RigidBodyUrdf {
    /// Robot name.
    pub name: String,
    /// The lumped inertia in the root link's frame.
    pub inertia: Inertia,
    /// Every link's placement (axes R, origin p) in the root link's frame.
    pub links: HashMap<String, (Matrix3<f64>, Vector3<f64>)>,
}

/// Reads a URDF of one rigid body (fixed joints only) and lumps it.
pub fn load_rigid_body(path: &Path) -> Result<RigidBodyUrdf, UrdfError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| UrdfError::Io {
        file: file.clone(),
        message: e.to_string(),
    })?;
    let (model, links) = build(&text, &file, false)?;
    if let Some(b) = model.bodies.first() {
        return Err(UrdfError::UnsupportedJoint {
            file,
            joint: b.joint_name.clone(),
            kind: "moving joint in a single rigid body".into(),
        });
    }
    if model.base_inertia.mass <= 0.0 {
        return Err(UrdfError::BadMass {
            file,
            link: model.name.clone(),
            mass: model.base_inertia.mass,
        });
    }
    Ok(RigidBodyUrdf {
        name: model.name,
        inertia: model.base_inertia,
        links: links.into_iter().map(|(n, _, r, p)| (n, (r, p))).collect(),
    })
}

type LinkPlacement = (String, Option<usize>, Matrix3<f64>, Vector3<f64>);

/// The tree checks and the model; also every link's placement in its owner body's frame.
fn build(
    text: &str,
    file: &str,
    floating_root: bool,
) -> Result<(Model, Vec<LinkPlacement>), UrdfError> {
    let robot = urdf_rs::read_from_string(text).map_err(|e| UrdfError::Xml {
        file: file.into(),
        message: e.to_string(),
    })?;
    let links: HashMap<&str, &urdf_rs::Link> =
        robot.links.iter().map(|l| (l.name.as_str(), l)).collect();
    let names: Vec<&str> = robot.links.iter().map(|l| l.name.as_str()).collect();
    let mut parent_joint: HashMap<&str, &str> = HashMap::new();
    let mut children: HashMap<&str, Vec<&urdf_rs::Joint>> = HashMap::new();
    for j in &robot.joints {
        for (role, link) in [("parent", &j.parent.link), ("child", &j.child.link)] {
            if !links.contains_key(link.as_str()) {
                let hint = kle3_core::explore::closest(link, names.iter().copied())
                    .map(|c| format!(" (did you mean `{c}`?)"))
                    .unwrap_or_default();
                return Err(UrdfError::MissingLink {
                    file: file.into(),
                    joint: j.name.clone(),
                    role,
                    link: link.clone(),
                    hint,
                });
            }
        }
        if let Some(first) = parent_joint.insert(j.child.link.as_str(), j.name.as_str()) {
            return Err(UrdfError::TwoParents {
                file: file.into(),
                link: j.child.link.clone(),
                first: first.into(),
                second: j.name.clone(),
            });
        }
        children.entry(j.parent.link.as_str()).or_default().push(j);
    }
    let roots: Vec<&str> = names
        .iter()
        .copied()
        .filter(|l| !parent_joint.contains_key(l))
        .collect();
    if roots.len() != 1 {
        if roots.is_empty() {
            return Err(UrdfError::Cycle {
                file: file.into(),
                links: names.join(", "),
            });
        }
        return Err(UrdfError::Roots {
            file: file.into(),
            count: roots.len(),
            roots: roots.join(", "),
        });
    }
    let mut model = Model {
        name: robot.name.clone(),
        bodies: Vec::new(),
        gravity: Vector3::new(0.0, 0.0, -9.81),
        base_inertia: Inertia::zero(),
    };
    // Depth-first from the root, children in file order (Pinocchio's order); a moving joint
    // creates its body when its child link is visited; fixed joints merge into the owner.
    let mut visited = 0usize;
    struct Frame<'a> {
        link: &'a str,
        /// Body (or base) the link is rigidly attached to, before this link's own joint.
        owner: Option<usize>,
        /// The link's (or its moving joint's) frame in the owner frame.
        rot: Matrix3<f64>,
        pos: Vector3<f64>,
        /// The moving joint leading to this link, if any.
        joint: Option<(&'a urdf_rs::Joint, JointKind)>,
        /// A floating joint (named) leading to this link: six virtual 1-dof joints.
        floating: Option<String>,
    }
    let mut placements = Vec::new();
    let mut stack = vec![Frame {
        link: roots[0],
        owner: None,
        rot: Matrix3::identity(),
        pos: Vector3::zeros(),
        joint: None,
        floating: floating_root.then(|| "root".to_string()),
    }];
    while let Some(mut fr) = stack.pop() {
        visited += 1;
        let link = links[fr.link];
        if let Some(name) = fr.floating.take() {
            // Floating: translations along the parent's x, y, z, then Z–Y–X Euler rotations
            // (yaw, pitch, roll) — minimal coordinates, singular at pitch = ±π/2.
            let axes: [(&str, JointKind); 6] = [
                ("x", JointKind::Prismatic(Vector3::x())),
                ("y", JointKind::Prismatic(Vector3::y())),
                ("z", JointKind::Prismatic(Vector3::z())),
                ("yaw", JointKind::Revolute(Vector3::z())),
                ("pitch", JointKind::Revolute(Vector3::y())),
                ("roll", JointKind::Revolute(Vector3::x())),
            ];
            for (k, (suffix, kind)) in axes.into_iter().enumerate() {
                let placement = if k == 0 {
                    Xform::from_placement(&fr.rot, &fr.pos)
                } else {
                    Xform::identity()
                };
                model.bodies.push(Body {
                    joint_name: format!("{name}_{suffix}"),
                    link_name: if k == 5 {
                        fr.link.to_string()
                    } else {
                        format!("{name}_{suffix}_link")
                    },
                    parent: fr.owner,
                    kind,
                    x_tree: placement,
                    inertia: Inertia::zero(),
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
                fr.owner = Some(model.bodies.len() - 1);
            }
            fr.rot = Matrix3::identity();
            fr.pos = Vector3::zeros();
        }
        if let Some((j, kind)) = fr.joint {
            let unlimited = j.joint_type == JointType::Continuous;
            let lim = &j.limit;
            let pos_or_inf = |v: f64| {
                if v > 0.0 && v.is_finite() {
                    v
                } else {
                    f64::INFINITY
                }
            };
            let no_range =
                unlimited || lim.lower.is_nan() || lim.upper.is_nan() || lim.lower >= lim.upper;
            let dynamics = j.dynamics.clone().unwrap_or_default();
            model.bodies.push(Body {
                joint_name: j.name.clone(),
                link_name: j.child.link.clone(),
                parent: fr.owner,
                kind,
                x_tree: Xform::from_placement(&fr.rot, &fr.pos),
                inertia: Inertia::zero(),
                limits: JointLimits {
                    lower: if no_range {
                        f64::NEG_INFINITY
                    } else {
                        lim.lower
                    },
                    upper: if no_range { f64::INFINITY } else { lim.upper },
                    effort: pos_or_inf(lim.effort),
                    velocity: pos_or_inf(lim.velocity),
                },
                damping: dynamics.damping,
                friction: dynamics.friction,
                armature: 0.0,
                stiffness: 0.0,
            });
            fr.owner = Some(model.bodies.len() - 1);
            fr.rot = Matrix3::identity();
            fr.pos = Vector3::zeros();
        }
        placements.push((fr.link.to_string(), fr.owner, fr.rot, fr.pos));
        let inertia = link_inertia(file, link)?.transformed(&fr.rot, &fr.pos);
        match fr.owner {
            Some(b) => model.bodies[b].inertia = model.bodies[b].inertia.add(&inertia),
            None => model.base_inertia = model.base_inertia.add(&inertia),
        }
        let mut pending = Vec::new();
        for j in children.get(fr.link).map(Vec::as_slice).unwrap_or(&[]) {
            let r_j = rpy(j.origin.rpy.0[0], j.origin.rpy.0[1], j.origin.rpy.0[2]);
            let rot = fr.rot * r_j;
            let pos = fr.pos + fr.rot * vec3(&j.origin.xyz);
            let axis = vec3(&j.axis.xyz);
            let mut floating = None;
            let kind = match j.joint_type {
                JointType::Fixed => None,
                JointType::Floating => {
                    floating = Some(j.name.clone());
                    None
                }
                JointType::Revolute | JointType::Continuous | JointType::Prismatic => {
                    if axis.norm() < 1e-12 {
                        return Err(UrdfError::ZeroAxis {
                            file: file.into(),
                            joint: j.name.clone(),
                            x: axis.x,
                            y: axis.y,
                            z: axis.z,
                        });
                    }
                    Some(if j.joint_type == JointType::Prismatic {
                        JointKind::Prismatic(axis.normalize())
                    } else {
                        JointKind::Revolute(axis.normalize())
                    })
                }
                ref other => {
                    return Err(UrdfError::UnsupportedJoint {
                        file: file.into(),
                        joint: j.name.clone(),
                        kind: format!("{other:?}").to_lowercase(),
                    })
                }
            };
            pending.push(Frame {
                link: j.child.link.as_str(),
                owner: fr.owner,
                rot,
                pos,
                joint: kind.map(|k| (*j, k)),
                floating,
            });
        }
        // Reverse so that the first child in the file is visited first (preorder).
        stack.extend(pending.into_iter().rev());
    }
    if visited != names.len() {
        let reached: std::collections::HashSet<&str> = {
            let mut s = std::collections::HashSet::new();
            let mut st = vec![roots[0]];
            while let Some(l) = st.pop() {
                if s.insert(l) {
                    for j in children.get(l).map(Vec::as_slice).unwrap_or(&[]) {
                        st.push(j.child.link.as_str());
                    }
                }
            }
            s
        };
        let cyc: Vec<&str> = names
            .iter()
            .copied()
            .filter(|l| !reached.contains(l))
            .collect();
        return Err(UrdfError::Cycle {
            file: file.into(),
            links: cyc.join(", "),
        });
    }
    Ok((model, placements))
}

/// The checks a model with moving joints must pass.
fn check_moving(model: Model, file: &str) -> Result<Model, UrdfError> {
    if model.bodies.is_empty() {
        return Err(UrdfError::NoJoints { file: file.into() });
    }
    // A moving link may be massless (a virtual link between two joints, as in the
    // half-cheetah's root) only if what it carries has mass; otherwise M is singular.
    let mut subtree: Vec<f64> = model.bodies.iter().map(|b| b.inertia.mass).collect();
    for i in (0..model.bodies.len()).rev() {
        if let Some(p) = model.bodies[i].parent {
            subtree[p] += subtree[i];
        }
    }
    for (b, m) in model.bodies.iter().zip(&subtree) {
        if *m <= 0.0 {
            return Err(UrdfError::BadMass {
                file: file.into(),
                link: b.link_name.clone(),
                mass: b.inertia.mass,
            });
        }
    }
    Ok(model)
}
