//! Bad URDFs and robot configs: each a clear error naming the file, the element and what was
//! expected — never a panic.

use kle3_robots::{parse_urdf, parse_urdf_fixed, parse_urdf_with, LoadOptions, RobotConfig};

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
fn a_robot_without_links_is_refused_as_such_not_as_a_cycle() {
    // "<robot name="r"></robot>" (or one holding only elements kle3 does not read, nested 300
    // deep) was refused as "the joints form a cycle through links ; expected a tree".
    let deep = format!("{}{}", "<a>".repeat(300), "</a>".repeat(300));
    for body in ["", "<a><b/></a>", &deep] {
        assert_eq!(
            err(&robot(body)),
            "bad.urdf: <robot name=\"r\"> has no <link> elements; expected at least one (a URDF's \
             bodies are its links, joined by <joint> elements)"
        );
    }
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
    let e = err(&massless);
    assert!(
        e.starts_with("bad.urdf: 1 moving link(s) without mass in their subtree: arm.")
            && e.contains("[links.arm]"),
        "{e}"
    );
    let negative = robot(&format!(
        "{}<link name=\"arm\"><inertial><mass value=\"-2\"/><inertia ixx=\"1\" ixy=\"0\" ixz=\"0\" iyy=\"1\" iyz=\"0\" izz=\"1\"/></inertial></link>{}",
        link("base"),
        joint("j", "revolute", "base", "arm")
    ));
    assert!(err(&negative).contains("<link name=\"arm\"> <mass value=\"-2\">"));
}

#[test]
fn a_non_physical_inertia_loads_with_a_warning_and_strict_refuses_it() {
    let bad = robot(&format!(
        "{}<link name=\"arm\"><inertial><mass value=\"1\"/><inertia ixx=\"1\" ixy=\"0\" ixz=\"0\" iyy=\"-1\" iyz=\"0\" izz=\"1\"/></inertial></link>{}",
        link("base"),
        joint("j", "revolute", "base", "arm")
    ));
    let loaded = parse_urdf_with(&bad, "bad.urdf", &LoadOptions::default()).unwrap();
    assert_eq!(loaded.model.nq(), 1);
    assert!(
        loaded.warnings.len() == 1
            && loaded.warnings[0]
                .contains("<link name=\"arm\"> <inertia>: a negative principal moment"),
        "{:?}",
        loaded.warnings
    );
    let strict = LoadOptions {
        strict: true,
        ..Default::default()
    };
    let e = parse_urdf_with(&bad, "bad.urdf", &strict)
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("bad.urdf: <link name=\"arm\"> <inertia>: a negative principal moment")
            && e.contains("positive-definite"),
        "{e}"
    );
    let triangle = bad
        .replace("iyy=\"-1\"", "iyy=\"0.1\"")
        .replace("izz=\"1\"", "izz=\"5\"");
    let w = parse_urdf_with(&triangle, "bad.urdf", &LoadOptions::default())
        .unwrap()
        .warnings;
    assert!(w[0].contains("triangle inequality"), "{w:?}");
    // A tensor that makes the mass matrix indefinite leaves the dynamics undefined: refused.
    let indefinite = bad.replace("izz=\"1\"", "izz=\"-1\"");
    let e = err(&indefinite);
    assert!(
        e.contains("<link name=\"arm\">") && e.contains("not positive definite"),
        "{e}"
    );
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
        e.contains("<joint name=\"j\" type=\"twisty\">: unsupported joint type"),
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

#[test]
fn nan_in_an_axis_origin_rpy_or_centre_of_mass_is_refused_naming_the_element() {
    let good = robot(&format!(
        "{}{}{}",
        link("base"),
        link("arm"),
        joint("j", "revolute", "base", "arm")
    ));
    for (old, new, element) in [
        (
            "<axis xyz=\"0 0 1\"/>",
            "<axis xyz=\"0 nan 1\"/>",
            "<joint name=\"j\"> <axis> xyz=\"0 nan 1\"",
        ),
        (
            "<axis xyz=\"0 0 1\"/>",
            "<axis xyz=\"0 0 1\"/><origin xyz=\"NaN 0 0\"/>",
            "<joint name=\"j\"> <origin> xyz=\"NaN 0 0\"",
        ),
        (
            "<axis xyz=\"0 0 1\"/>",
            "<axis xyz=\"0 0 1\"/><origin rpy=\"0 0 inf\"/>",
            "<joint name=\"j\"> <origin> rpy=\"0 0 inf\"",
        ),
        (
            "<link name=\"arm\"><inertial>",
            "<link name=\"arm\"><inertial><origin xyz=\"0 nan 0\"/>",
            "<link name=\"arm\"> <inertial> <origin> xyz=\"0 nan 0\"",
        ),
    ] {
        assert!(good.contains(old));
        let e = err(&good.replacen(old, new, 1));
        assert!(
            e.contains(element) && e.contains("expected 3 finite numbers"),
            "{new}: {e}"
        );
    }
}

#[test]
fn a_float_that_does_not_parse_names_the_element_and_attribute() {
    let text = robot(&format!(
        "{}{}{}",
        link("base"),
        link("arm"),
        joint("j", "revolute", "base", "arm")
    ))
    .replacen("<mass value=\"1\"/>", "<mass value=\"1,5\"/>", 2);
    let e = err(&text);
    assert!(
        e.starts_with("bad.urdf:1:")
            && e.contains("<link name=\"base\"> <mass> value=\"1,5\": expected a finite number"),
        "{e}"
    );
}

#[test]
fn duplicate_joint_and_link_names_are_refused_with_both_lines() {
    let dup_link = format!(
        "<robot name=\"r\">\n{}\n{}\n{}\n</robot>",
        link("base"),
        link("base"),
        joint("j", "revolute", "base", "base")
    );
    let e = err(&dup_link);
    assert!(
        e.contains("a second <link name=\"base\"> (the first is on line 2)"),
        "{e}"
    );
    let dup_joint = robot(&format!(
        "{}{}{}{}{}",
        link("base"),
        link("a"),
        link("b"),
        joint("j", "revolute", "base", "a"),
        joint("j", "revolute", "a", "b")
    ));
    assert!(err(&dup_joint).contains("a second <joint name=\"j\">"));
}

#[test]
fn lower_above_upper_is_refused_not_silently_unlimited() {
    let text = robot(&format!(
        "{}{}{}",
        link("base"),
        link("arm"),
        joint("j", "revolute", "base", "arm")
    ))
    .replace("lower=\"-1\" upper=\"1\"", "lower=\"1\" upper=\"-1\"");
    let e = err(&text);
    assert!(
        e.contains("<joint name=\"j\"> <limit> lower/upper=\"1 > -1\": expected lower ≤ upper"),
        "{e}"
    );
}

#[test]
fn a_mimic_joint_is_never_silently_ignored() {
    let text = robot(&format!(
        "{}{}{}{}{}",
        link("base"),
        link("a"),
        link("b"),
        joint("j1", "revolute", "base", "a"),
        joint("j2", "revolute", "a", "b")
            .replace("</joint>", "<mimic joint=\"j1\" multiplier=\"2\"/></joint>")
    ));
    // As Pinocchio by default: an independent joint — with a warning naming it.
    let l = parse_urdf_with(&text, "x.urdf", &LoadOptions::default()).unwrap();
    assert_eq!(l.model.nq(), 2);
    assert!(
        l.warnings.iter().any(|w| w.contains(
            "<joint name=\"j2\"> <mimic joint=\"j1\">: simulated as an independent joint"
        )),
        "{:?}",
        l.warnings
    );
    let strict = LoadOptions {
        strict: true,
        ..Default::default()
    };
    let e = parse_urdf_with(&text, "x.urdf", &strict)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("<joint name=\"j2\"> <mimic joint=\"j1\">: mimic joints are not supported"),
        "{e}"
    );
}

#[test]
fn geometry_the_dynamics_do_not_use_is_ignored() {
    // A <mesh> without filename (urdf-rs refused it: "missing field `filename`").
    let text = robot(&format!(
        "{}<link name=\"arm\">{LINK}<visual><geometry><mesh/></geometry></visual><collision><geometry><box/></geometry></collision></link>{}",
        link("base"),
        joint("j", "revolute", "base", "arm")
    ));
    assert_eq!(parse_urdf(&text, "x.urdf").unwrap().nq(), 1);
}

#[test]
fn every_massless_moving_link_is_listed_at_once_and_the_config_can_supply_them() {
    let text = robot(&format!(
        "{}<link name=\"a\"/><link name=\"b\"/>{}{}",
        link("base"),
        joint("j1", "revolute", "base", "a"),
        joint("j2", "revolute", "a", "b")
    ));
    let e = err(&text);
    assert!(
        e.contains("2 moving link(s) without mass in their subtree: a, b."),
        "{e}"
    );
    let cfg = RobotConfig::parse(
        "[links.a]\nmass = 1.0\ninertia = [0.01, 0.0, 0.0, 0.01, 0.0, 0.01]\n[links.b]\nmass = 0.5\ncom = [0.0, 0.0, 0.1]\ninertia = [0.01, 0.0, 0.0, 0.01, 0.0, 0.01]\n",
        "r.toml",
    )
    .unwrap();
    let m = parse_urdf_with(&text, "x.urdf", &cfg.load_options("r.toml").unwrap())
        .unwrap()
        .model;
    assert_eq!(
        (m.bodies[0].inertia.mass, m.bodies[1].inertia.mass),
        (1.0, 0.5)
    );
    let bad = RobotConfig::parse(
        "[links.a]\nmass = 0.0\ninertia = [1, 0, 0, 1, 0, 1]\n",
        "r.toml",
    )
    .unwrap();
    assert!(bad
        .load_options("r.toml")
        .unwrap_err()
        .to_string()
        .contains("links.a.mass = 0"));
}

#[test]
fn a_model_with_only_fixed_joints_loads_as_one_rigid_body() {
    let text = robot(&format!(
        "{}{}{}",
        link("base"),
        link("arm"),
        joint("j", "fixed", "base", "arm")
    ));
    assert!(err(&text).contains("no revolute, continuous or prismatic joint"));
    let l = parse_urdf_fixed(&text, "x.urdf").unwrap();
    assert_eq!((l.model.nq(), l.model.base_inertia.mass), (0, 2.0));
}

#[test]
fn deep_nesting_is_an_error_not_a_stack_overflow() {
    let n = 100_000;
    let text = format!(
        "<robot name=\"r\">{}{}</robot>",
        "<a>".repeat(n),
        "</a>".repeat(n)
    );
    let _ = parse_urdf(&text, "deep.urdf").unwrap_err();
}

#[test]
fn a_5000_link_chain_loads() {
    let mut body = link("l0");
    for k in 1..5000 {
        body.push_str(&link(&format!("l{k}")));
        body.push_str(&joint(
            &format!("j{k}"),
            "revolute",
            &format!("l{}", k - 1),
            &format!("l{k}"),
        ));
    }
    assert_eq!(parse_urdf(&robot(&body), "chain.urdf").unwrap().nq(), 4999);
}
