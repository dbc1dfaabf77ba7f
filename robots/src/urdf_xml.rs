//! The URDF elements the dynamics use, read from the XML with every position kept for errors:
//! `<link>` (its `<inertial>`), `<joint>` (type, parent, child, origin, axis, limit, dynamics,
//! mimic). Geometry (`<visual>`, `<collision>`, meshes) and everything else is ignored; the
//! parse is iterative (no recursion), so deep nesting cannot overflow the stack.

use std::collections::HashMap;

use super::urdf::UrdfError;

/// `<inertial>`: mass \[kg\], centre of mass and the tensor's frame (origin xyz \[m\], rpy
/// \[rad\]), and the tensor at the centre of mass (ixx, ixy, ixz, iyy, iyz, izz \[kg·m²\]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertial {
    /// Mass \[kg\].
    pub mass: f64,
    /// Centre of mass in the link frame \[m\].
    pub xyz: [f64; 3],
    /// Orientation of the inertia frame \[rad\].
    pub rpy: [f64; 3],
    /// ixx, ixy, ixz, iyy, iyz, izz \[kg·m²\].
    pub inertia: [f64; 6],
}

/// A `<link>`.
#[derive(Debug, Clone, PartialEq)]
pub struct Link {
    /// Its name.
    pub name: String,
    /// Line of the element (1-based).
    pub line: u32,
    /// Its `<inertial>`, if any.
    pub inertial: Option<Inertial>,
}

/// `<limit>`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limit {
    /// lower \[rad or m\] (0 when absent, as URDF says).
    pub lower: f64,
    /// upper.
    pub upper: f64,
    /// effort \[N·m or N\].
    pub effort: f64,
    /// velocity.
    pub velocity: f64,
}

/// A `<joint>`.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// Its name.
    pub name: String,
    /// Line of the element.
    pub line: u32,
    /// `type`.
    pub kind: String,
    /// Parent link.
    pub parent: String,
    /// Child link.
    pub child: String,
    /// origin xyz \[m\].
    pub xyz: [f64; 3],
    /// origin rpy \[rad\].
    pub rpy: [f64; 3],
    /// axis (default 1 0 0).
    pub axis: [f64; 3],
    /// `<limit>`, if any.
    pub limit: Option<Limit>,
    /// `<dynamics damping friction>` (0 when absent).
    pub damping: f64,
    /// Coulomb friction.
    pub friction: f64,
    /// `<mimic joint=…>`: the leader's name.
    pub mimic: Option<String>,
}

/// A URDF robot as the dynamics need it.
#[derive(Debug, Clone, PartialEq)]
pub struct Robot {
    /// `<robot name>`.
    pub name: String,
    /// Links in file order.
    pub links: Vec<Link>,
    /// Joints in file order.
    pub joints: Vec<Joint>,
}

struct Ctx<'a> {
    file: &'a str,
    /// Byte offset of every line's start (roxmltree's own position lookup scans the text from
    /// the start: quadratic over a large file).
    line_starts: Vec<usize>,
    text: &'a str,
}

impl Ctx<'_> {
    /// (line, column), 1-based, of a byte offset.
    fn pos(&self, offset: usize) -> (u32, u32) {
        let line = self.line_starts.partition_point(|&s| s <= offset);
        let start = self.line_starts[line - 1];
        let col = self.text[start..offset.min(self.text.len())]
            .chars()
            .count()
            + 1;
        (line as u32, col as u32)
    }
    fn line(&self, n: roxmltree::Node) -> u32 {
        self.pos(n.range().start).0
    }
    fn err(
        &self,
        n: roxmltree::Node,
        element: &str,
        attribute: &str,
        value: &str,
        expected: &str,
    ) -> UrdfError {
        let (line, column) = self.pos(n.range().start);
        UrdfError::Attribute {
            file: self.file.into(),
            line,
            column,
            what: format!("{element} {attribute}=\"{value}\": expected {expected}"),
        }
    }
    /// `n=` numbers of an attribute (absent: `default`), every one finite.
    fn numbers<const N: usize>(
        &self,
        n: roxmltree::Node,
        element: &str,
        attribute: &str,
        default: Option<[f64; N]>,
    ) -> Result<[f64; N], UrdfError> {
        let Some(text) = n.attribute(attribute) else {
            return default.ok_or_else(|| self.err(n, element, attribute, "", "the attribute"));
        };
        let parts: Vec<&str> = text.split_whitespace().collect();
        let expected = if N == 1 {
            "a finite number".to_string()
        } else {
            format!("{N} finite numbers")
        };
        if parts.len() != N {
            return Err(self.err(n, element, attribute, text, &expected));
        }
        let mut out = [0.0; N];
        for (o, p) in out.iter_mut().zip(&parts) {
            match p.parse::<f64>() {
                Ok(v) if v.is_finite() => *o = v,
                _ => return Err(self.err(n, element, attribute, text, &expected)),
            }
        }
        Ok(out)
    }
    fn number(
        &self,
        n: roxmltree::Node,
        element: &str,
        attribute: &str,
        default: Option<f64>,
    ) -> Result<f64, UrdfError> {
        self.numbers::<1>(n, element, attribute, default.map(|d| [d]))
            .map(|v| v[0])
    }
}

fn child<'a, 'i>(n: roxmltree::Node<'a, 'i>, tag: &str) -> Option<roxmltree::Node<'a, 'i>> {
    n.children()
        .find(|c| c.is_element() && c.tag_name().name() == tag)
}

/// Reads the robot; `file` names the source in errors.
pub fn read(text: &str, file: &str) -> Result<Robot, UrdfError> {
    let doc = roxmltree::Document::parse_with_options(
        text,
        roxmltree::ParsingOptions {
            allow_dtd: true,
            ..Default::default()
        },
    )
    .map_err(|e| UrdfError::Xml {
        file: file.into(),
        message: e.to_string(),
    })?;
    let line_starts = std::iter::once(0)
        .chain(text.match_indices('\n').map(|(i, _)| i + 1))
        .collect();
    let cx = Ctx {
        file,
        line_starts,
        text,
    };
    let robot = doc.root_element();
    if robot.tag_name().name() != "robot" {
        return Err(cx.err(
            robot,
            &format!("<{}>", robot.tag_name().name()),
            "",
            "",
            "a <robot> root element",
        ));
    }
    let name = robot.attribute("name").unwrap_or("").to_string();
    let mut links = Vec::new();
    let mut joints = Vec::new();
    let mut link_lines: HashMap<String, u32> = HashMap::new();
    let mut joint_lines: HashMap<String, u32> = HashMap::new();
    for n in robot.children().filter(|c| c.is_element()) {
        match n.tag_name().name() {
            "link" => {
                let lname = n
                    .attribute("name")
                    .ok_or_else(|| cx.err(n, "<link>", "name", "", "a name"))?
                    .to_string();
                let el = format!("<link name=\"{lname}\">");
                if let Some(first) = link_lines.insert(lname.clone(), cx.line(n)) {
                    return Err(UrdfError::Duplicate {
                        file: file.into(),
                        kind: "link",
                        name: lname,
                        first,
                        line: cx.line(n),
                    });
                }
                let inertial = match child(n, "inertial") {
                    None => None,
                    Some(i) => {
                        let (xyz, rpy) = match child(i, "origin") {
                            None => ([0.0; 3], [0.0; 3]),
                            Some(o) => (
                                cx.numbers(
                                    o,
                                    &format!("{el} <inertial> <origin>"),
                                    "xyz",
                                    Some([0.0; 3]),
                                )?,
                                cx.numbers(
                                    o,
                                    &format!("{el} <inertial> <origin>"),
                                    "rpy",
                                    Some([0.0; 3]),
                                )?,
                            ),
                        };
                        let mass = match child(i, "mass") {
                            None => {
                                return Err(cx.err(
                                    i,
                                    &format!("{el} <inertial>"),
                                    "<mass>",
                                    "",
                                    "a <mass value=…> element",
                                ))
                            }
                            Some(m) => cx.number(m, &format!("{el} <mass>"), "value", None)?,
                        };
                        let inertia = match child(i, "inertia") {
                            None => {
                                return Err(cx.err(
                                    i,
                                    &format!("{el} <inertial>"),
                                    "<inertia>",
                                    "",
                                    "an <inertia ixx=… …> element",
                                ))
                            }
                            Some(t) => {
                                let e = format!("{el} <inertia>");
                                let mut v = [0.0; 6];
                                for (k, a) in ["ixx", "ixy", "ixz", "iyy", "iyz", "izz"]
                                    .iter()
                                    .enumerate()
                                {
                                    v[k] = cx.number(t, &e, a, Some(0.0))?;
                                }
                                v
                            }
                        };
                        Some(Inertial {
                            mass,
                            xyz,
                            rpy,
                            inertia,
                        })
                    }
                };
                links.push(Link {
                    name: lname,
                    line: cx.line(n),
                    inertial,
                });
            }
            "joint" => {
                let jname = n
                    .attribute("name")
                    .ok_or_else(|| cx.err(n, "<joint>", "name", "", "a name"))?
                    .to_string();
                let el = format!("<joint name=\"{jname}\">");
                if let Some(first) = joint_lines.insert(jname.clone(), cx.line(n)) {
                    return Err(UrdfError::Duplicate {
                        file: file.into(),
                        kind: "joint",
                        name: jname,
                        first,
                        line: cx.line(n),
                    });
                }
                let kind = n
                    .attribute("type")
                    .ok_or_else(|| {
                        cx.err(
                            n,
                            &el,
                            "type",
                            "",
                            "revolute, continuous, prismatic, fixed or floating",
                        )
                    })?
                    .to_string();
                let link_of = |tag: &str| -> Result<String, UrdfError> {
                    let c = child(n, tag).ok_or_else(|| {
                        cx.err(
                            n,
                            &el,
                            &format!("<{tag}>"),
                            "",
                            &format!("a <{tag} link=…> element"),
                        )
                    })?;
                    c.attribute("link").map(str::to_string).ok_or_else(|| {
                        cx.err(c, &format!("{el} <{tag}>"), "link", "", "a link name")
                    })
                };
                let (parent, childl) = (link_of("parent")?, link_of("child")?);
                let (xyz, rpy) = match child(n, "origin") {
                    None => ([0.0; 3], [0.0; 3]),
                    Some(o) => (
                        cx.numbers(o, &format!("{el} <origin>"), "xyz", Some([0.0; 3]))?,
                        cx.numbers(o, &format!("{el} <origin>"), "rpy", Some([0.0; 3]))?,
                    ),
                };
                let axis = match child(n, "axis") {
                    None => [1.0, 0.0, 0.0],
                    Some(a) => {
                        cx.numbers(a, &format!("{el} <axis>"), "xyz", Some([1.0, 0.0, 0.0]))?
                    }
                };
                let limit = match child(n, "limit") {
                    None => None,
                    Some(l) => {
                        let e = format!("{el} <limit>");
                        let lim = Limit {
                            lower: cx.number(l, &e, "lower", Some(0.0))?,
                            upper: cx.number(l, &e, "upper", Some(0.0))?,
                            effort: cx.number(l, &e, "effort", Some(f64::INFINITY))?,
                            velocity: cx.number(l, &e, "velocity", Some(f64::INFINITY))?,
                        };
                        if lim.lower > lim.upper {
                            return Err(cx.err(
                                l,
                                &e,
                                "lower/upper",
                                &format!("{} > {}", lim.lower, lim.upper),
                                "lower ≤ upper",
                            ));
                        }
                        Some(lim)
                    }
                };
                let (damping, friction) = match child(n, "dynamics") {
                    None => (0.0, 0.0),
                    Some(d) => (
                        cx.number(d, &format!("{el} <dynamics>"), "damping", Some(0.0))?,
                        cx.number(d, &format!("{el} <dynamics>"), "friction", Some(0.0))?,
                    ),
                };
                let mimic =
                    child(n, "mimic").map(|m| m.attribute("joint").unwrap_or("").to_string());
                joints.push(Joint {
                    name: jname,
                    line: cx.line(n),
                    kind,
                    parent,
                    child: childl,
                    xyz,
                    rpy,
                    axis,
                    limit,
                    damping,
                    friction,
                    mimic,
                });
            }
            _ => {}
        }
    }
    Ok(Robot {
        name,
        links,
        joints,
    })
}
