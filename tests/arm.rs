//! A real arm out of the box (examples/arm_joint_space.toml): the UR5 of example-robot-data
//! holds its pose under LQR about `u0 = "gravity"`, KL-E3 covers the shoulder-lift × elbow box,
//! and the arm settles back once exploration stops.

use std::path::PathBuf;

use kle3::experiment::Experiment;

#[test]
fn the_arm_explores_its_joint_box_within_its_limits_and_settles() {
    let file = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples/arm_joint_space.toml");
    let exp = Experiment::load(&file).unwrap_or_else(|e| panic!("{e}"));
    let report = exp.run(Some(4), Some(0)).unwrap();
    let x0 = [0.0, -1.2, 1.0, 0.0, 0.0, 0.0];
    // The URDF's limits: ±2π for every joint but the elbow's ±π.
    use std::f64::consts::{PI, TAU};
    let limit = [TAU, TAU, PI, TAU, TAU, TAU];
    for t in &report.trials {
        let s = &t.kl_e3.summary;
        let visited = s["visited_fraction"].as_f64().unwrap();
        let base = t.baselines[0].1.summary["visited_fraction"]
            .as_f64()
            .unwrap();
        // Seeds 0–9 (measured): KL-E3 0.605–0.696, the policy alone 0.001; final V ≤ 1.0e-7;
        // the largest excursion of any joint 2.3 rad (a wrist). Asserted with margins.
        assert!(visited > 0.5 && base < 0.01, "visited {visited} vs {base}");
        assert!(s["final_v"].as_f64().unwrap() < 1e-5, "{}", s["final_v"]);
        for r in &t.kl_e3.records {
            for i in 0..6 {
                assert!(
                    (r.x[i] - x0[i]).abs() < 3.0 && r.x[i].abs() < limit[i],
                    "joint {i}: {}",
                    r.x[i]
                );
            }
        }
    }
}

#[test]
fn u0_gravity_holds_the_pose_and_an_unholdable_pose_is_refused() {
    let file = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples/arm_joint_space.toml");
    let text = std::fs::read_to_string(&file).unwrap();
    // The policy alone, from x0 at rest: the arm does not move (gravity is compensated).
    let exp = Experiment::load(&file).unwrap();
    let report = exp.run(Some(1), Some(0)).unwrap();
    let b = &report.trials[0].baselines[0].1;
    let drift = b
        .records
        .iter()
        .map(|r| (r.x[1] + 1.2).abs().max((r.x[2] - 1.0).abs()))
        .fold(0.0, f64::max);
    assert!(drift < 1e-6, "the held pose drifted by {drift} rad");
    // Without a shoulder-lift motor, no control holds the raised arm.
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let cfg = std::fs::read_to_string(root.join("robots/urdf/ur5.toml")).unwrap();
    let block = "[[actuators]]\njoint = \"shoulder_lift_joint\"\nlimit = [-150.0, 150.0]\n";
    assert!(cfg.contains(block));
    let dir = std::env::temp_dir().join(format!("kle3-arm-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("ur5_5.toml"), cfg.replace(block, "")).unwrap();
    let five = text
        .replace(
            "\"../robots/urdf/ur5.toml\"",
            &format!("{:?}", dir.join("ur5_5.toml").display().to_string()),
        )
        .replace(
            "\"../robots/tests/",
            &format!("\"{}/robots/tests/", root.display()),
        )
        .replace(
            "u0 = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]",
            "u0 = [0.0, 0.0, 0.0, 0.0, 0.0]",
        )
        .replace(
            "r = [0.01, 0.01, 0.01, 0.1, 0.1, 0.1]",
            "r = [0.01, 0.01, 0.1, 0.1, 0.1]",
        );
    let e = kle3::experiment::ExperimentFile::parse(&five, &file)
        .and_then(Experiment::from_file)
        .map(|_| ())
        .expect_err("refused");
    assert!(
        e.message
            .contains("u0 = \"gravity\": no control holds x0 at rest"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
    let bad = text.replace("u0 = \"gravity\"", "u0 = \"gravty\"");
    let e = kle3::experiment::ExperimentFile::parse(&bad, &file)
        .and_then(Experiment::from_file)
        .map(|_| ())
        .expect_err("refused");
    assert!(
        e.message
            .contains("u0 = \"gravty\": expected nu numbers or \"gravity\""),
        "{e}"
    );
}
