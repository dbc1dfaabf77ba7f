//! The `kle3` binary: help, version, and the shipped demo end to end.

use std::process::Command;

fn kle3() -> Command {
    Command::new(env!("CARGO_BIN_EXE_kle3"))
}

/// `kle3 demo ARGS --out DIR`.
fn demo(args: &[&str], dir: &std::path::Path) -> std::process::Output {
    kle3()
        .arg("demo")
        .args(args)
        .arg("--out")
        .arg(dir)
        .output()
        .unwrap()
}

#[test]
fn help_lists_the_demo_and_version_prints_the_crate_version() {
    let out = kle3().arg("--help").output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("demo"), "{text}");
    let out = kle3().arg("--version").output().unwrap();
    assert_eq!(
        String::from_utf8_lossy(&out.stdout).trim(),
        format!("kle3 {}", env!("CARGO_PKG_VERSION"))
    );
}

#[test]
fn demo_balances_the_pendulum_and_writes_its_trajectory() {
    let dir = std::env::temp_dir().join(format!("kle3-demo-{}", std::process::id()));
    let out = kle3()
        .args(["demo", "--duration", "4", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "t,x,theta1,theta2,x_dot,theta1_dot,theta2_dot,force,V"
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 2001, "4 s at 500 Hz plus the initial state");
    let last = rows.last().unwrap();
    assert!(
        last[2].abs() < 0.02 && last[3].abs() < 0.02,
        "links upright at the end: {last:?}"
    );
    assert!(
        last[8] < 0.05 * rows[0][8],
        "V fell: {} -> {}",
        rows[0][8],
        last[8]
    );
    assert!(
        rows.iter().all(|r| r[7].abs() <= 100.0),
        "force within its limit"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn demo_with_the_papers_zero_cart_weight_explains_why_it_cannot_be_solved() {
    let dir = std::env::temp_dir().join(format!("kle3-demo0-{}", std::process::id()));
    let out = kle3()
        .args(["demo", "--q-cart", "0", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("imaginary axis") && err.contains("Q does not penalise it"),
        "{err}"
    );
}

#[test]
fn demo_rejects_a_non_positive_duration() {
    let out = kle3().args(["demo", "--duration", "-1"]).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("duration = -1"));
}

#[test]
fn demo_rejects_a_nan_start_and_a_duration_of_more_steps_than_it_writes() {
    // A NaN angle used to write a trajectory of NaNs; a duration of 1e12 s ran without end.
    for (args, expected) in [
        (
            &["--theta1", "nan"][..],
            "demo setting theta1 = NaN: expected a finite value",
        ),
        (&["--q-cart", "inf"][..], "demo setting q_cart = inf"),
        (
            &["--duration", "1e12"][..],
            "demo setting duration = 1000000000000: expected at most 10 000 000 steps",
        ),
    ] {
        let dir = std::env::temp_dir().join(format!("kle3-demo-bad-{}", std::process::id()));
        let out = demo(args, &dir);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success() && err.contains(expected),
            "{args:?}: {err}"
        );
        assert!(
            !dir.join("trajectory.csv").exists(),
            "{args:?} wrote a trajectory"
        );
    }
}

#[test]
fn an_explore_within_box_that_excludes_x0_is_warned_about() {
    // It was accepted silently: no window can start while the robot is outside the box.
    let cart = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/cart_double_pendulum.toml"
    );
    let out = kle3()
        .args([
            "validate",
            cart,
            "--set",
            "run.explore_within={cart_slider=[0.9,1.0]}",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("x(0) is outside [run] explore_within (cart_slider = 0 ∉ [0.9, 1]): no window starts until the robot is inside it"),
        "{err}"
    );
    let out = kle3().args(["validate", cart]).output().unwrap();
    assert!(
        !String::from_utf8_lossy(&out.stderr).contains("explore_within"),
        "the shipped box contains x(0)"
    );
}

#[test]
fn counts_of_zero_are_refused_not_run_as_one() {
    // `--cycles 0`, `--trials 0` and `--block 0` used to become 1 silently, `explore --steps 0`
    // wrote a summary of no steps, and a huge `--steps` aborted in the allocator.
    let cart = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/cart_double_pendulum.toml"
    );
    let dir = std::env::temp_dir().join(format!("kle3-zero-counts-{}", std::process::id()));
    let d = dir.to_str().unwrap();
    for (args, expected) in [
        (
            vec!["bench", cart, "--cycles", "0"],
            "'--cycles <CYCLES>': 0 is not in 1..=10000000",
        ),
        (
            vec![
                "bench",
                cart,
                "--against",
                "explore.threads=1",
                "--block",
                "0",
            ],
            "'--block <BLOCK>': 0 is not in 1..=",
        ),
        (
            vec!["run", cart, "--trials", "0", "--out", d],
            "'--trials <TRIALS>': 0 is not in 1..=",
        ),
        (
            vec!["explore", "--steps", "0", "--out", d],
            "'--steps <STEPS>': 0 is not in 1..=10000000",
        ),
        (
            vec!["explore", "--steps", "1000000000000", "--out", d],
            "'--steps <STEPS>': 1000000000000 is not in 1..=10000000",
        ),
    ] {
        let out = kle3().args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success() && err.contains(expected),
            "{args:?}: {err}"
        );
        assert!(!dir.exists(), "{args:?} created its output folder");
    }
}

#[test]
fn the_library_refuses_zero_trials_and_zero_bench_cycles_too() {
    let exp = kle3::experiment::Experiment::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/point_coverage.toml"
    )))
    .unwrap();
    let e = exp
        .run_with(Some(0), None, &|| ())
        .err()
        .unwrap()
        .to_string();
    assert_eq!(e, "trials = 0: expected at least 1");
    let e = exp.bench_cycles(0).err().unwrap().to_string();
    assert_eq!(e, "cycles = 0: expected at least 1");
    let e = exp.bench_against(&exp, 10, 0).err().unwrap().to_string();
    assert_eq!(e, "block = 0: expected at least 1");
    let e = kle3::explore_demo::run(true, 0, None).err().unwrap();
    assert!(e.contains("steps = 0: expected 1 to 10000000"), "{e}");
}

fn urdf(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("robots/urdf")
        .join(name)
}

#[test]
fn inspect_json_reports_the_tree_and_dynamics() {
    let out = kle3()
        .arg("inspect")
        .arg(urdf("cart_double_pendulum.urdf"))
        .arg("--config")
        .arg(urdf("cart_double_pendulum.toml"))
        .args(["--q", "0.1,0.2,-0.3", "--v", "0,1,0", "--json"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["nq"], 3);
    assert_eq!(v["joints"][1]["name"], "pole1_hinge");
    assert_eq!(v["joints"][0]["type"], "prismatic");
    assert_eq!(v["actuators"][0]["joint"], "cart_slider");
    assert!((v["total_moving_mass"].as_f64().unwrap() - 2.75).abs() < 1e-12);
    let m = &v["mass_matrix"];
    assert!(
        (m[0][0].as_f64().unwrap() - 2.75).abs() < 1e-12,
        "cart row of M is the total mass"
    );
    assert_eq!(v["dqdd_dq"].as_array().unwrap().len(), 3);
}

#[test]
fn inspect_refuses_a_wrong_state_length_and_a_missing_file() {
    let out = kle3()
        .arg("inspect")
        .arg(urdf("cart_double_pendulum.urdf"))
        .args(["--q", "0.1,0.2"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--q has 2 numbers; expected 3"));
    let out = kle3().args(["inspect", "no/such.urdf"]).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no/such.urdf: cannot read"));
}

#[test]
fn inspect_at_a_state_that_overflows_the_dynamics_is_an_error_not_tables_of_nan() {
    // `--q 1e308,0,0` printed ∂q̈/∂q and ∂q̈/∂v as tables of NaN, exit code 0.
    for (opt, value, what) in [
        ("--q", "1e308,0,0", "∂q̈/∂q, ∂q̈/∂v are not finite"),
        ("--v", "0,1e200,0", "q̈ = ABA(q, v, tau)"),
    ] {
        let out = kle3()
            .arg("inspect")
            .arg(urdf("cart_double_pendulum.urdf"))
            .args([opt, value])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{opt} {value} was accepted");
        assert!(
            err.contains("cart_double_pendulum.urdf: at the state given"),
            "{err}"
        );
        assert!(err.contains(what), "{err}");
        assert!(!String::from_utf8_lossy(&out.stdout).contains("NaN"));
    }
}

#[test]
fn inspect_prints_no_matrix_tables_above_forty_joints_and_json_keeps_every_entry() {
    // A 4999-joint chain printed three 4999 × 4999 tables (≈ 1 GB of text).
    let n = 41;
    let inertial = r#"<inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial>"#;
    let mut text = format!("<robot name=\"chain\"><link name=\"l0\">{inertial}</link>");
    for i in 1..=n {
        text.push_str(&format!(
            "<link name=\"l{i}\">{inertial}</link><joint name=\"j{i}\" type=\"revolute\"><parent link=\"l{}\"/><child link=\"l{i}\"/><axis xyz=\"0 0 1\"/><limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/></joint>",
            i - 1
        ));
    }
    text.push_str("</robot>");
    let path = std::env::temp_dir().join(format!("kle3-chain-{}.urdf", std::process::id()));
    std::fs::write(&path, text).unwrap();
    let out = kle3().arg("inspect").arg(&path).output().unwrap();
    let shown = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        shown
            .matches("(41 × 41: not printed above 40 joints; --json gives every entry)")
            .count(),
        3,
        "{shown}"
    );
    let out = kle3()
        .arg("inspect")
        .arg(&path)
        .arg("--json")
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["mass_matrix"].as_array().unwrap().len(), n);
    assert_eq!(v["dqdd_dq"][n - 1].as_array().unwrap().len(), n);
    std::fs::remove_file(&path).unwrap();
}

#[test]
fn explore_covers_the_target_better_than_lqr_alone_and_writes_its_outputs() {
    let dir = std::env::temp_dir().join(format!("kle3-explore-{}", std::process::id()));
    let out = kle3()
        .args(["explore", "--steps", "800", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let (k, l) = (
        s["kle3"]["kl_visits"].as_f64().unwrap(),
        s["lqr"]["kl_visits"].as_f64().unwrap(),
    );
    assert!(k < l - 3.0, "KL-E3 {k} vs LQR {l}");
    assert!(s["kle3"]["windows"].as_u64().unwrap() > 10);
    let csv = std::fs::read_to_string(dir.join("kle3.csv")).unwrap();
    assert_eq!(
        csv.lines().next().unwrap(),
        "t,px,py,vx,vy,ax,ay,V,mode,MIG,tau,lambda,beta,bound"
    );
    assert_eq!(csv.lines().count(), 801);
    assert!(csv.contains(",exploring,"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_closed_stdout_ends_the_program_quietly_instead_of_panicking() {
    // `kle3 list | head -1`: the reader goes away after the first line.
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_kle3"))
        .arg("list")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take()); // close the read end before kle3 writes
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert!(out.status.success(), "{:?}: {err}", out.status);
}

#[test]
fn set_overrides_a_value_as_if_written_in_the_file_and_is_recorded() {
    let dir = std::env::temp_dir().join(format!("kle3-set-{}", std::process::id()));
    let file = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/point_coverage.toml");
    let out = kle3()
        .args([
            "run",
            file,
            "--set",
            "run.duration=0.5",
            "--set",
            "run.name=\"short\"",
            "--out",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let steps = std::fs::read_to_string(dir.join("trajectory.csv"))
        .unwrap()
        .lines()
        .count()
        - 1;
    let dt = summary["explore"]["dt"].as_f64().unwrap_or(0.02);
    assert_eq!(
        steps as f64,
        (0.5 / dt).round(),
        "the run lasted the duration set"
    );
    let config = std::fs::read_to_string(dir.join("config.toml")).unwrap();
    assert!(config.contains("# with --set run.duration=0.5"), "{config}");
    // A misspelt section, and a value out of range, are refused by name.
    for (set, expect) in [
        (
            "rn.duration=1",
            "unknown section `rn` (did you mean `run`?)",
        ),
        ("explore.kl_weight=-1", "`kl_weight` = -1"),
    ] {
        let out = kle3()
            .args(["validate", file, "--set", set])
            .output()
            .unwrap();
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(expect), "{set}: {err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn compare_prints_its_series_in_the_order_given_not_sorted() {
    // The text listed the series in the JSON object's sorted key order (`alpha` before `zeta`
    // whatever the command line said).
    let dir = std::env::temp_dir().join(format!("kle3-compare-order-{}", std::process::id()));
    for (name, rows) in [("z", "t,x\n0,1\n1,2\n"), ("a", "t,x\n0,5\n1,3\n")] {
        std::fs::create_dir_all(dir.join(name)).unwrap();
        std::fs::write(dir.join(name).join("trajectory.csv"), rows).unwrap();
    }
    let out = kle3()
        .arg("compare")
        .arg(dir.join("figure"))
        .args(["--column", "x"])
        .arg("--series")
        .arg(format!("zeta={}:trajectory.csv", dir.join("z").display()))
        .arg("--series")
        .arg(format!("alpha={}:trajectory.csv", dir.join("a").display()))
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (z, a) = (text.find("zeta").unwrap(), text.find("alpha").unwrap());
    assert!(z < a, "{text}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("figure.json")).unwrap()).unwrap();
    assert_eq!(json["order"], serde_json::json!(["zeta", "alpha"]));
    assert_eq!(json["series"]["zeta"]["final_mean"], 2.0);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_full_disk_under_stdout_is_an_error_not_exit_code_zero() {
    // `kle3 schema > file` on a full disk left a truncated file and exited 0 (write errors
    // other than a closed pipe were ignored).
    let Ok(full) = std::fs::OpenOptions::new().write(true).open("/dev/full") else {
        eprintln!("no /dev/full here: nothing to check");
        return;
    };
    for args in [
        &["schema"][..],
        &["list"],
        &["validate", "examples/point_coverage.toml"],
    ] {
        let out = kle3()
            .args(args)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .stdout(full.try_clone().unwrap())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(
            err.contains("cannot write the standard output: No space left on device"),
            "{args:?}: {err}"
        );
    }
    // A closed pipe (`kle3 list | head -1`) still ends quietly with 0.
    let mut child = kle3()
        .arg("list")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn demo_says_balanced_only_when_lqr_held_the_pendulum() {
    // `--theta1 100` fell and swung (136 rad at the end, V rising) under the headline
    // "cart double pendulum balanced by LQR".
    let dir = std::env::temp_dir().join(format!("kle3-demo-fell-{}", std::process::id()));
    for (args, headline) in [
        (
            &["--theta1", "100"][..],
            "NOT balanced — |theta1| + |theta2| = 136.",
        ),
        (
            &["--duration", "0.1"],
            "not balanced yet — |theta1| + |theta2| = 0.2",
        ),
        (
            &[],
            "cart double pendulum balanced by LQR (500 Hz, RK4, 10 s)",
        ),
    ] {
        let out = demo(args, &dir);
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let first = text.lines().next().unwrap();
        assert!(first.contains(headline), "{args:?}: {first}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
