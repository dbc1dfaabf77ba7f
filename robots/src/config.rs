//! The robot config (TOML, beside the URDF): what URDF cannot say — which joints are actuated and
//! how (gear, control limits), armature, joint stiffness and damping overrides, gravity.
//!
//! ```toml
//! gravity = [0.0, 0.0, -9.81]      # optional, m/s²
//!
//! [[actuators]]
//! joint = "cart_slider"            # must be a joint of the URDF
//! gear = 1.0                       # τ = gear · u (default 1)
//! limit = [-100.0, 100.0]          # bounds on u (default ± effort / gear from the URDF)
//!
//! [joints.pole1_hinge]
//! armature = 0.0                   # kg·m² (or kg for a prismatic joint)
//! stiffness = 0.0                  # τ = −k q
//! damping = 0.0                    # τ = −b q̇, overrides the URDF <dynamics damping>
//! ```

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;

use crate::model::Model;

/// The config file's contents.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// Gravity in the base frame [m/s²]; default (0, 0, −9.81).
    #[serde(default)]
    pub gravity: Option<[f64; 3]>,
    /// The URDF's root link floats (six virtual joints root_x … root_roll come first).
    #[serde(default)]
    pub floating_base: bool,
    /// Actuated joints, in the order of the control vector u.
    #[serde(default)]
    pub actuators: Vec<ActuatorConfig>,
    /// Per-joint passive properties.
    #[serde(default)]
    pub joints: BTreeMap<String, JointConfig>,
    /// Ground-contact parameters (defaults when contacts are given without them).
    #[serde(default)]
    pub contact: Option<crate::contact::ContactParams>,
    /// Contact spheres against the ground plane z = 0.
    #[serde(default)]
    pub contacts: Vec<ContactConfig>,
    /// Inertials that replace or supply a link's (`[links.<link>] mass, com, inertia`): a
    /// kinematics-only URDF (no `<inertial>`) becomes a simulable robot.
    #[serde(default)]
    pub links: BTreeMap<String, LinkConfig>,
    /// Refuse physically inconsistent inertia tensors (default: load them with a warning).
    #[serde(default)]
    pub strict: bool,
}

/// `[links.<link>]`: a link's inertial, in the link frame.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkConfig {
    /// Mass \[kg\] (> 0).
    pub mass: f64,
    /// Centre of mass in the link frame \[m\]. Default: the origin.
    #[serde(default)]
    pub com: [f64; 3],
    /// Inertia at the centre of mass, link axes: ixx, ixy, ixz, iyy, iyz, izz \[kg·m²\].
    pub inertia: [f64; 6],
}

/// A contact sphere: on link `link` (a moving link), centred at `position` (link frame) \[m\].
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactConfig {
    /// The link.
    pub link: String,
    /// Centre in the link frame \[m\].
    pub position: [f64; 3],
    /// Radius \[m\].
    pub radius: f64,
}

/// One actuator.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorConfig {
    /// The joint it drives.
    pub joint: String,
    /// τ = gear · u. Default 1.
    #[serde(default = "one")]
    pub gear: f64,
    /// Bounds [lower, upper] on u; default ± effort/gear.
    #[serde(default)]
    pub limit: Option<[f64; 2]>,
}

fn one() -> f64 {
    1.0
}

/// Passive properties of one joint.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointConfig {
    /// Rotor inertia on M's diagonal.
    #[serde(default)]
    pub armature: Option<f64>,
    /// Stiffness k (τ = −k q).
    #[serde(default)]
    pub stiffness: Option<f64>,
    /// Damping b (τ = −b q̇).
    #[serde(default)]
    pub damping: Option<f64>,
}

/// The text of a robot-config TOML file ([`kle3_core::text::read_text`]: UTF-8, as TOML is; a
/// byte that is not is located).
pub(crate) fn read_config_text(path: &Path) -> Result<String, ConfigError> {
    let file = path.display().to_string();
    kle3_core::text::read_text(path).map_err(|e| match e {
        kle3_core::text::TextError::Io(_) => ConfigError::Io {
            message: e.placed(),
            file,
        },
        _ => ConfigError::Toml {
            message: e.placed(),
            file,
        },
    })
}

/// Why a config was refused; names the file and the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{file}: cannot read: {message}")]
    Io { file: String, message: String },
    /// TOML syntax or schema error (the message has line and column).
    #[error("{file}: {message}")]
    Toml { file: String, message: String },
    /// A joint name that the URDF does not have.
    #[error("{file}: {field} = \"{joint}\": no such joint in the URDF{hint}; joints: {available}")]
    UnknownJoint {
        file: String,
        field: String,
        joint: String,
        hint: String,
        available: String,
    },
    /// A value out of range.
    #[error("{file}: {field} = {value}: expected {expected}")]
    Value {
        file: String,
        field: String,
        value: String,
        expected: &'static str,
    },
}

impl RobotConfig {
    /// The URDF loading options this config asks for (floating base, strict, link inertials);
    /// refuses a non-positive or non-finite mass and non-finite values by link name.
    pub fn load_options(&self, file: &str) -> Result<crate::urdf::LoadOptions, ConfigError> {
        let mut links = std::collections::HashMap::new();
        for (name, l) in &self.links {
            if !(l.mass.is_finite() && l.mass > 0.0) {
                return Err(ConfigError::Value {
                    file: file.into(),
                    field: format!("links.{name}.mass"),
                    value: l.mass.to_string(),
                    expected: "a finite mass > 0 [kg]",
                });
            }
            if !l.com.iter().chain(&l.inertia).all(|v| v.is_finite()) {
                return Err(ConfigError::Value {
                    file: file.into(),
                    field: format!("links.{name}"),
                    value: format!("com {:?}, inertia {:?}", l.com, l.inertia),
                    expected: "finite numbers",
                });
            }
            links.insert(
                name.clone(),
                crate::urdf_xml::Inertial {
                    mass: l.mass,
                    xyz: l.com,
                    rpy: [0.0; 3],
                    inertia: l.inertia,
                },
            );
        }
        Ok(crate::urdf::LoadOptions {
            floating_root: self.floating_base,
            strict: self.strict,
            links,
        })
    }

    /// Reads a config file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let file = path.display().to_string();
        let text = read_config_text(path)?;
        Self::parse(&text, &file)
    }

    /// Parses config text; `file` names it in errors.
    pub fn parse(text: &str, file: &str) -> Result<Self, ConfigError> {
        toml::from_str(text).map_err(|e| ConfigError::Toml {
            file: file.into(),
            message: e.to_string().trim_end().to_string(),
        })
    }

    /// The contact points on `model` (links looked up by name) and the contact parameters.
    pub fn contact_points(
        &self,
        model: &Model,
        file: &str,
    ) -> Result<
        (
            Vec<crate::contact::ContactPoint>,
            crate::contact::ContactParams,
        ),
        ConfigError,
    > {
        let links: Vec<&str> = model.bodies.iter().map(|b| b.link_name.as_str()).collect();
        let mut out = Vec::new();
        for (k, cp) in self.contacts.iter().enumerate() {
            let Some(body) = links.iter().position(|l| *l == cp.link) else {
                let hint = kle3_core::explore::closest(&cp.link, links.iter().copied())
                    .map(|c| format!(" (did you mean `{c}`?)"))
                    .unwrap_or_default();
                return Err(ConfigError::UnknownJoint {
                    file: file.into(),
                    field: format!("contacts[{k}].link"),
                    joint: cp.link.clone(),
                    hint,
                    available: links.join(", "),
                });
            };
            let ok = cp.radius.is_finite()
                && cp.radius >= 0.0
                && cp.position.iter().all(|v| v.is_finite());
            if !ok {
                return Err(ConfigError::Value {
                    file: file.into(),
                    field: format!("contacts[{k}]"),
                    value: format!("position {:?}, radius {}", cp.position, cp.radius),
                    expected: "a finite position and a radius ≥ 0",
                });
            }
            out.push(crate::contact::ContactPoint {
                body,
                position: nalgebra::Vector3::from(cp.position),
                radius: cp.radius,
            });
        }
        let params = self.contact.unwrap_or_default();
        for (field, v) in [
            ("stiffness", params.stiffness),
            ("damping", params.damping),
            ("friction", params.friction),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ConfigError::Value {
                    file: file.into(),
                    field: format!("contact.{field}"),
                    value: v.to_string(),
                    expected: "a finite value ≥ 0",
                });
            }
        }
        for (field, v) in [
            ("smoothing", params.smoothing),
            ("velocity_smoothing", params.velocity_smoothing),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ConfigError::Value {
                    file: file.into(),
                    field: format!("contact.{field}"),
                    value: v.to_string(),
                    expected: "a finite value > 0",
                });
            }
        }
        if params.substeps == 0 {
            return Err(ConfigError::Value {
                file: file.into(),
                field: "contact.substeps".into(),
                value: "0".into(),
                expected: "at least 1",
            });
        }
        Ok((out, params))
    }

    /// Applies the passive properties and gravity to `model` and returns the actuation
    /// (joint index, gear, u bounds) in control order.
    pub fn apply(
        &self,
        model: &mut Model,
        file: &str,
    ) -> Result<Vec<(usize, f64, [f64; 2])>, ConfigError> {
        let names = model.joint_names();
        let unknown = |field: String, joint: &str| {
            let hint = kle3_core::explore::closest(joint, names.iter().map(String::as_str))
                .map(|c| format!(" (did you mean `{c}`?)"))
                .unwrap_or_default();
            ConfigError::UnknownJoint {
                file: file.into(),
                field,
                joint: joint.into(),
                hint,
                available: names.join(", "),
            }
        };
        let value = |field: String, v: f64, expected: &'static str| ConfigError::Value {
            file: file.into(),
            field,
            value: v.to_string(),
            expected,
        };
        if let Some(g) = self.gravity {
            if !g.iter().all(|v| v.is_finite()) {
                return Err(value("gravity".into(), f64::NAN, "three finite numbers"));
            }
            model.gravity = nalgebra::Vector3::new(g[0], g[1], g[2]);
        }
        for (name, jc) in &self.joints {
            let i = model
                .joint_index(name)
                .ok_or_else(|| unknown(format!("[joints.{name}]"), name))?;
            let b = &mut model.bodies[i];
            for (field, v, slot) in [
                ("armature", jc.armature, &mut b.armature),
                ("stiffness", jc.stiffness, &mut b.stiffness),
                ("damping", jc.damping, &mut b.damping),
            ] {
                if let Some(v) = v {
                    if !(v.is_finite() && v >= 0.0) {
                        return Err(value(
                            format!("joints.{name}.{field}"),
                            v,
                            "a finite value ≥ 0",
                        ));
                    }
                    *slot = v;
                }
            }
        }
        let mut out = Vec::new();
        for (k, a) in self.actuators.iter().enumerate() {
            let i = model
                .joint_index(&a.joint)
                .ok_or_else(|| unknown(format!("actuators[{k}].joint"), &a.joint))?;
            if !(a.gear.is_finite() && a.gear != 0.0) {
                return Err(value(
                    format!("actuators[{k}].gear"),
                    a.gear,
                    "a finite non-zero value",
                ));
            }
            let limit = match a.limit {
                Some([lo, hi]) if lo.is_nan() || hi.is_nan() || lo > hi => {
                    return Err(value(
                        format!("actuators[{k}].limit"),
                        lo,
                        "[lower, upper] with lower ≤ upper",
                    ))
                }
                Some(l) => l,
                None => {
                    let e = model.bodies[i].limits.effort / a.gear.abs();
                    [-e, e]
                }
            };
            out.push((i, a.gear, limit));
        }
        Ok(out)
    }
}
