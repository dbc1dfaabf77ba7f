//! Bad URDFs and robot configs: each a clear error naming the file, the element and what was
//! expected — never a panic.

use kle3_robots::{parse_urdf, RobotConfig};

const LINK: &str = r#"<inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>"#;

fn robot(body: &str) -> String {
    format!("<robot name=\"r\">{body}</robot>")
}

fn link(name: &str) -> String {
    format!("<link name=\"{name}\">{LINK}</link>")
}

fn joint(name: &str, kind: &str, parent: &str, child: &str) -> String {
    format!("<joint name=\"{name}\" type=\"{kind}\"><parent link=\"{parent}\"/><child link=\"{child}\"/><axis xyz=\"0 0 1\"/><limit lower=\"-1\" upper=\"1\" effort=\"5\" velocity=\"1\"/></joint>")
}

fn err(text: &str) -> String {
    parse_urdf(text, "bad.urdf")
        .expect_err("must be refused")
        .to_string()
}

#[test]
fn malformed_xml_names_the_file() {
    let e = err("<robot name=\"r\"><link name=\"a\"></robot>");
    assert!(e.starts_with("bad.urdf: malformed URDF:"), "{e}");
}

#[test]
fn two_roots_are_refused() {
    let e = err(&robot(&format!(
        "{}{}{}{}",
        link("a"),
        link("b"),
        link("c"),
        joint("j", "revolute", "a", "c")
    )));
    assert_eq!(
        e,
        "bad.urdf: 2 root links (a, b); expected exactly one link that is no joint's child"
    );
}

#[test]
fn a_cycle_is_refused() {
    let body = format!(
        "{}{}{}{}{}{}",
        link("base"),
        link("a"),
        link("b"),
        joint("j0", "revolute", "base", "base_child_dummy_never"),
        joint("j1", "revolute", "a", "b"),
        joint("j2", "revolute", "b", "a")
    );
    // The first joint names a missing link; drop it to isolate the cycle.
    let body = body.replace(
        &joint("j0", "revolute", "base", "base_child_dummy_never"),
        "",
    );
    let e = err(&robot(&body));
    assert_eq!(
        e,
        "bad.urdf: the joints form a cycle through links a, b; expected a tree"
    );
}

#[test]
fn a_joint_naming_a_missing_link_is_refused_with_a_suggestion() {
    let e = err(&robot(&format!(
        "{}{}{}",
        link("base"),
        link("arm"),
        joint("shoulder", "revolute", "base", "amr")
    )));
    assert_eq!(e, "bad.urdf: <joint name=\"shoulder\">: child link `amr` does not exist (did you mean `arm`?)");
}

#[test]
fn zero_or_negative_mass_on_a_moving_link_is_refused() {
    let massless = robot(&format!(
        "{}<link name=\"arm\"/>{}",
        link("base"),
        joint("j", "revolute", "base", "arm")
    ));
    assert_eq!(err(&massless), "bad.urdf: <link name=\"arm\"> <mass value=\"0\">: a moving link needs a mass > 0, or links below it that have mass (give it an <inertial>)");
    let negative = robot(&format!(
        "{}<link name=\"arm\"><inertial><mass value=\"-2\"/><inertia ixx=\"1\" ixy=\"0\" ixz=\"0\" iyy=\"1\" iyz=\"0\" izz=\"1\"/></inertial></link>{}",
        link("base"),
        joint("j", "revolute", "base", "arm")
    ));
    assert!(err(&negative).contains("<link name=\"arm\"> <mass value=\"-2\">"));
}

#[test]
fn a_non_physical_inertia_is_refused() {
    let bad = robot(&format!(
        "{}<link name=\"arm\"><inertial><mass value=\"1\"/><inertia ixx=\"1\" ixy=\"0\" ixz=\"0\" iyy=\"-1\" iyz=\"0\" izz=\"1\"/></inertial></link>{}",
        link("base"),
        joint("j", "revolute", "base", "arm")
    ));
    let e = err(&bad);
    assert!(
        e.starts_with("bad.urdf: <link name=\"arm\"> <inertia>: principal moments")
            && e.contains("positive-definite"),
        "{e}"
    );
    let triangle = bad
        .replace("iyy=\"-1\"", "iyy=\"0.1\"")
        .replace("izz=\"1\"", "izz=\"5\"");
    assert!(err(&triangle).contains("triangle inequality"));
}

#[test]
fn unknown_and_unsupported_joint_types_are_refused() {
    let e = err(&robot(&format!(
        "{}{}{}",
        link("base"),
        link("arm"),
        joint("j", "twisty", "base", "arm")
    )));
    assert!(
        e.starts_with("bad.urdf: malformed URDF:") && e.contains("twisty"),
        "{e}"
    );
    let e = err(&robot(&format!(
        "{}{}{}",
        link("base"),
        link("arm"),
        joint("j", "planar", "base", "arm")
    )));
    assert_eq!(e, "bad.urdf: <joint name=\"j\" type=\"planar\">: unsupported joint type; expected revolute, continuous, prismatic, fixed or floating");
}

#[test]
fn a_zero_axis_is_refused() {
    let j = joint("j", "revolute", "base", "arm").replace("0 0 1", "0 0 0");
    let e = err(&robot(&format!("{}{}{j}", link("base"), link("arm"))));
    assert_eq!(
        e,
        "bad.urdf: <joint name=\"j\"> <axis xyz=\"0 0 0\">: expected a non-zero axis"
    );
}

#[test]
fn a_config_actuating_a_missing_joint_is_refused() {
    let text = robot(&format!(
        "{}{}{}",
        link("base"),
        link("arm"),
        joint("elbow", "revolute", "base", "arm")
    ));
    let mut model = parse_urdf(&text, "ok.urdf").unwrap();
    let cfg = RobotConfig::parse("[[actuators]]\njoint = \"elbw\"\n", "robot.toml").unwrap();
    let e = cfg.apply(&mut model, "robot.toml").unwrap_err().to_string();
    assert_eq!(e, "robot.toml: actuators[0].joint = \"elbw\": no such joint in the URDF (did you mean `elbow`?); joints: elbow");
    let e = RobotConfig::parse("[[actuators]]\njoint = \"elbow\"\ngaer = 2\n", "robot.toml")
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("robot.toml:") && e.contains("gaer") && e.contains("line 3"),
        "{e}"
    );
    let cfg = RobotConfig::parse("[joints.elbow]\ndamping = -1\n", "robot.toml").unwrap();
    let e = cfg.apply(&mut model, "robot.toml").unwrap_err().to_string();
    assert_eq!(
        e,
        "robot.toml: joints.elbow.damping = -1: expected a finite value ≥ 0"
    );
}
