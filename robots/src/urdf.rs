//! URDF → [`Model`]: the file's text is decoded by [`crate::urdf_text`], the elements the
//! dynamics use are read by [`crate::urdf_xml`] (geometry ignored, every value checked and
//! located); here the tree checks — one root, no cycles, every joint's links exist, axes
//! normalised — fixed children merged into their parent's inertia, and the mass checks: every
//! moving link whose subtree has no mass is listed at once (the robot config can supply
//! inertials), a physically inconsistent inertia is a warning (an error with `strict`). Meshes
//! are never read.

use std::collections::HashMap;
use std::path::Path;

use crate::urdf_xml::{self, Inertial};
use nalgebra::{Matrix3, SymmetricEigen, Vector3};

use crate::model::{Body, JointKind, JointLimits, Model};
use crate::spatial::{rpy, Inertia, Xform};

/// Why a URDF was refused. Every variant names the file and the element.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum UrdfError {
    /// The file could not be read.
    #[error("{file}: cannot read: {message}")]
    Io { file: String, message: String },
    /// Malformed XML.
    #[error("{file}: malformed URDF: {message}")]
    Xml { file: String, message: String },
    /// Text that is not in a supported encoding; `message` names the file and locates the
    /// first bad byte.
    #[error("{message}")]
    Encoding { message: String },
    /// A missing or malformed attribute or element: `what` is `<element> attribute="value":
    /// expected …`.
    #[error("{file}:{line}:{column}: {what}")]
    Attribute {
        file: String,
        line: u32,
        column: u32,
        what: String,
    },
    /// Two links or two joints with one name.
    #[error("{file}:{line}: a second <{kind} name=\"{name}\"> (the first is on line {first}); expected unique {kind} names")]
    Duplicate {
        file: String,
        kind: &'static str,
        name: String,
        first: u32,
        line: u32,
    },
    /// A mimic joint, with `strict`.
    #[error("{file}: <joint name=\"{joint}\"> <mimic joint=\"{leader}\">: mimic joints are not supported (without strict kle3 simulates it as an independent joint, with a warning); remove the <mimic> element, or make the joint fixed")]
    Mimic {
        file: String,
        joint: String,
        leader: String,
    },
    /// Moving links whose subtrees have no mass (a kinematics-only description).
    #[error("{file}: {count} moving link(s) without mass in their subtree: {links}. The mass matrix would be singular. Give each an <inertial>, or supply it in the robot config:\n  [links.{first}]\n  mass = 1.0                                  # kg\n  com = [0.0, 0.0, 0.0]                       # m, in the link frame\n  inertia = [0.01, 0.0, 0.0, 0.01, 0.0, 0.01] # ixx ixy ixz iyy iyz izz, kg·m² at the com")]
    MissingInertials {
        file: String,
        count: usize,
        links: String,
        first: String,
    },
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
    /// No `<link>` at all.
    #[error("{file}: <robot name=\"{robot}\"> has no <link> elements; expected at least one (a URDF's bodies are its links, joined by <joint> elements)")]
    NoLinks { file: String, robot: String },
    /// The joints form a cycle (links unreachable from the root).
    #[error("{file}: the joints form a cycle through links {links}; expected a tree")]
    Cycle { file: String, links: String },
    /// A moving joint in a URDF read as one rigid body (a quadrotor's frame).
    #[error("{file}: <joint name=\"{joint}\" type=\"{kind}\">: this URDF is read as one rigid body (fixed joints only), and it has {count} moving joint(s); expected a URDF whose links are all joined by fixed joints")]
    MovingJointInRigidBody {
        file: String,
        joint: String,
        kind: &'static str,
        count: usize,
    },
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

/// How a URDF is turned into a model.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LoadOptions {
    /// Six virtual joints for a floating root ([`parse_urdf_floating`]).
    pub floating_root: bool,
    /// Refuse physically inconsistent inertias and mimic joints (default: load them with a
    /// warning — an inertia as given, a mimic joint as an independent one — as Pinocchio does).
    pub strict: bool,
    /// Inertials that replace or supply a link's (by link name).
    pub links: HashMap<String, Inertial>,
}

/// A model and what was noticed while building it (inconsistent inertias, …).
#[derive(Debug, Clone, PartialEq)]
pub struct Loaded {
    /// The model.
    pub model: Model,
    /// One line per notice, naming the link.
    pub warnings: Vec<String>,
}

fn v3(a: [f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

/// The link's inertia; a negative or non-finite mass is an error; a tensor that is not
/// positive definite or breaks the triangle inequality is a warning (an error when `strict`).
fn link_inertia(
    file: &str,
    name: &str,
    inr: Option<&Inertial>,
    strict: bool,
    warnings: &mut Vec<String>,
) -> Result<Inertia, UrdfError> {
    let Some(inr) = inr else {
        return Ok(Inertia::zero());
    };
    let i = &inr.inertia;
    let tensor = Matrix3::new(i[0], i[1], i[2], i[1], i[3], i[4], i[2], i[4], i[5]);
    if inr.mass < 0.0 || !inr.mass.is_finite() {
        return Err(UrdfError::BadMass {
            file: file.into(),
            link: name.into(),
            mass: inr.mass,
        });
    }
    let eig = SymmetricEigen::new(tensor).eigenvalues;
    let scale = eig.amax().max(1e-300);
    let mut p: Vec<f64> = eig.iter().copied().collect();
    p.sort_by(f64::total_cmp);
    if inr.mass > 0.0 && (p[0] <= -1e-12 * scale || p[0] + p[1] < p[2] * (1.0 - 1e-9)) {
        let reason = if p[0] <= -1e-12 * scale {
            "a negative principal moment"
        } else {
            "principal moments that break the triangle inequality"
        };
        let text = format!(
            "<link name=\"{name}\"> <inertia>: {reason} ({:.4e}, {:.4e}, {:.4e} kg·m²): not a physical rigid body",
            p[0], p[1], p[2]
        );
        if strict {
            return Err(UrdfError::BadInertia {
                file: file.into(),
                link: name.into(),
                reason: format!(
                    "{reason}: principal moments {:.4e}, {:.4e}, {:.4e}",
                    p[0], p[1], p[2]
                ),
            });
        }
        warnings.push(format!(
            "{file}: {text}; loaded as given (strict refuses it)"
        ));
    }
    let rot = rpy(inr.rpy[0], inr.rpy[1], inr.rpy[2]);
    Ok(Inertia {
        mass: inr.mass,
        com: v3(inr.xyz),
        inertia_com: rot * tensor * rot.transpose(),
    })
}

/// Reads a URDF file into a [`Model`].
pub fn load_urdf(path: &Path) -> Result<Model, UrdfError> {
    let file = path.display().to_string();
    let text = crate::urdf_text::read_urdf_text(path)?;
    parse_urdf(&text, &file)
}

/// Parses URDF text into a [`Model`]; `file` names the source in errors.
pub fn parse_urdf(text: &str, file: &str) -> Result<Model, UrdfError> {
    parse_urdf_with(text, file, &LoadOptions::default()).map(|l| l.model)
}

/// Parses a URDF whose root link floats: six virtual joints `root_x, root_y, root_z` (prismatic
/// along the world axes) and `root_yaw, root_pitch, root_roll` (Z–Y–X Euler angles, singular at
/// pitch = ±π/2) come first. A `type="floating"` joint inside a URDF expands the same way, its
/// joints named `<joint>_x` … `<joint>_roll`.
pub fn parse_urdf_floating(text: &str, file: &str) -> Result<Model, UrdfError> {
    let o = LoadOptions {
        floating_root: true,
        ..Default::default()
    };
    parse_urdf_with(text, file, &o).map(|l| l.model)
}

/// Parses URDF text with options, returning the model and the warnings.
pub fn parse_urdf_with(text: &str, file: &str, o: &LoadOptions) -> Result<Loaded, UrdfError> {
    let mut warnings = Vec::new();
    let (model, _) = build(text, file, o, &mut warnings)?;
    let model = check_moving(model, file)?;
    Ok(Loaded { model, warnings })
}

/// A URDF whose joints are all fixed — or none moving — as a model with no moving body
/// (`inspect` shows such a file as what it is: one rigid body).
pub fn parse_urdf_fixed(text: &str, file: &str) -> Result<Loaded, UrdfError> {
    let mut warnings = Vec::new();
    let (model, _) = build(text, file, &LoadOptions::default(), &mut warnings)?;
    Ok(Loaded { model, warnings })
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
    let text = crate::urdf_text::read_urdf_text(path)?;
    let (model, links) = build(&text, &file, &LoadOptions::default(), &mut Vec::new())?;
    if let Some(b) = model.bodies.first() {
        // Reported as an "unsupported joint type" named "moving joint in a single rigid body".
        return Err(UrdfError::MovingJointInRigidBody {
            file,
            joint: b.joint_name.clone(),
            kind: match b.kind {
                JointKind::Revolute(_) => "revolute",
                JointKind::Prismatic(_) => "prismatic",
            },
            count: model.bodies.len(),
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
    o: &LoadOptions,
    warnings: &mut Vec<String>,
) -> Result<(Model, Vec<LinkPlacement>), UrdfError> {
    let floating_root = o.floating_root;
    let robot = urdf_xml::read(text, file)?;
    let links: HashMap<&str, &urdf_xml::Link> =
        robot.links.iter().map(|l| (l.name.as_str(), l)).collect();
    for name in o.links.keys() {
        if !links.contains_key(name.as_str()) {
            let names = robot.links.iter().map(|l| l.name.as_str());
            let hint = kle3_core::explore::closest(name, names)
                .map(|c| format!(" (did you mean `{c}`?)"))
                .unwrap_or_default();
            return Err(UrdfError::MissingLink {
                file: file.into(),
                joint: "(robot config [links])".into(),
                role: "an inertial for",
                link: name.clone(),
                hint,
            });
        }
    }
    if robot.links.is_empty() {
        // Reported as "the joints form a cycle through links ;" before.
        return Err(UrdfError::NoLinks {
            file: file.into(),
            robot: robot.name.clone(),
        });
    }
    let names: Vec<&str> = robot.links.iter().map(|l| l.name.as_str()).collect();
    let mut parent_joint: HashMap<&str, &str> = HashMap::new();
    let mut children: HashMap<&str, Vec<&urdf_xml::Joint>> = HashMap::new();
    for j in &robot.joints {
        if let Some(leader) = &j.mimic {
            if o.strict {
                return Err(UrdfError::Mimic {
                    file: file.into(),
                    joint: j.name.clone(),
                    leader: leader.clone(),
                });
            }
            warnings.push(format!(
                "{file}: <joint name=\"{}\"> <mimic joint=\"{leader}\">: simulated as an independent joint (as Pinocchio does by default); strict refuses it",
                j.name
            ));
        }
        for (role, link) in [("parent", &j.parent), ("child", &j.child)] {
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
        if let Some(first) = parent_joint.insert(j.child.as_str(), j.name.as_str()) {
            return Err(UrdfError::TwoParents {
                file: file.into(),
                link: j.child.clone(),
                first: first.into(),
                second: j.name.clone(),
            });
        }
        children.entry(j.parent.as_str()).or_default().push(j);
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
        joint: Option<(&'a urdf_xml::Joint, JointKind)>,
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
            let unlimited = j.kind == "continuous";
            let lim = j.limit.unwrap_or(urdf_xml::Limit {
                lower: 0.0,
                upper: 0.0,
                effort: f64::INFINITY,
                velocity: f64::INFINITY,
            });
            let pos_or_inf = |v: f64| {
                if v > 0.0 && v.is_finite() {
                    v
                } else {
                    f64::INFINITY
                }
            };
            // lower = upper (URDF's default 0, 0) is no range; lower > upper is refused by the
            // reader.
            let no_range = unlimited || lim.lower >= lim.upper;
            model.bodies.push(Body {
                joint_name: j.name.clone(),
                link_name: j.child.clone(),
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
                damping: j.damping,
                friction: j.friction,
                armature: 0.0,
                stiffness: 0.0,
            });
            fr.owner = Some(model.bodies.len() - 1);
            fr.rot = Matrix3::identity();
            fr.pos = Vector3::zeros();
        }
        placements.push((fr.link.to_string(), fr.owner, fr.rot, fr.pos));
        let inertial = o.links.get(fr.link).or(link.inertial.as_ref());
        let inertia = link_inertia(file, fr.link, inertial, o.strict, warnings)?
            .transformed(&fr.rot, &fr.pos);
        match fr.owner {
            Some(b) => model.bodies[b].inertia = model.bodies[b].inertia.add(&inertia),
            None => model.base_inertia = model.base_inertia.add(&inertia),
        }
        let mut pending = Vec::new();
        for j in children.get(fr.link).map(Vec::as_slice).unwrap_or(&[]) {
            let r_j = rpy(j.rpy[0], j.rpy[1], j.rpy[2]);
            let rot = fr.rot * r_j;
            let pos = fr.pos + fr.rot * v3(j.xyz);
            let axis = v3(j.axis);
            let mut floating = None;
            let kind = match j.kind.as_str() {
                "fixed" => None,
                "floating" => {
                    floating = Some(j.name.clone());
                    None
                }
                "revolute" | "continuous" | "prismatic" => {
                    if axis.norm() < 1e-12 {
                        return Err(UrdfError::ZeroAxis {
                            file: file.into(),
                            joint: j.name.clone(),
                            x: axis.x,
                            y: axis.y,
                            z: axis.z,
                        });
                    }
                    Some(if j.kind == "prismatic" {
                        JointKind::Prismatic(axis.normalize())
                    } else {
                        JointKind::Revolute(axis.normalize())
                    })
                }
                other => {
                    return Err(UrdfError::UnsupportedJoint {
                        file: file.into(),
                        joint: j.name.clone(),
                        kind: other.to_string(),
                    })
                }
            };
            pending.push(Frame {
                link: j.child.as_str(),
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
                        st.push(j.child.as_str());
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
    let massless: Vec<&str> = model
        .bodies
        .iter()
        .zip(&subtree)
        .filter(|(_, m)| **m <= 0.0)
        .map(|(b, _)| b.link_name.as_str())
        .collect();
    if let Some(first) = massless.first() {
        return Err(UrdfError::MissingInertials {
            file: file.into(),
            count: massless.len(),
            links: massless.join(", "),
            first: first.to_string(),
        });
    }
    // Inconsistent inertias are accepted; a mass matrix that is not positive definite is not
    // (the dynamics are undefined): checked at q = 0, naming the links with non-physical moments.
    // M = Σ Jᵀ I J is positive semidefinite when every body's inertia is; only a model with an
    // indefinite body inertia needs the O(n³) factorisation (a 5000-link chain must not).
    let suspects: Vec<&str> = model
        .bodies
        .iter()
        .filter(|b| {
            let e = SymmetricEigen::new(b.inertia.inertia_com).eigenvalues;
            e.min() < -1e-12 * e.amax().max(1e-300)
        })
        .map(|b| b.link_name.as_str())
        .collect();
    if suspects.is_empty() {
        return Ok(model);
    }
    let mut data = crate::data::Data::new(&model);
    crate::crba::crba(&model, &mut data, &vec![0.0; model.nq()]);
    if data.m.clone().cholesky().is_none() {
        return Err(UrdfError::BadInertia {
            file: file.into(),
            link: suspects.join(", "),
            reason:
                "the mass matrix at q = 0 is not positive definite (the dynamics are undefined)"
                    .into(),
        });
    }
    Ok(model)
}
