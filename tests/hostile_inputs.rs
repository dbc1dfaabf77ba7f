//! Experiment and training files that must not hurt the user: each bad value once accepted, or
//! refused at the wrong place or in the wrong words, has a regression test named after it.
//! Sizes that would exhaust memory: `hostile_sizes.rs`; runs and their outputs: `hostile_runs.rs`.

use kle3::experiment::{Experiment, ExperimentFile};

#[path = "support/edits.rs"]
mod edits;
use edits::*;

#[test]
fn a_3d_gaussian_mixture_on_a_2d_domain_is_refused_by_validate_not_a_panic_in_run() {
    let e = refused(
        POINT,
        &[
            (
                "means = [[0.5, 0.5], [-0.5, -0.5]]",
                "means = [[0.5, 0.5, 0.1], [-0.5, -0.5, 0.1]]",
            ),
            (
                "covariances = [[0.025, 0.025], [0.025, 0.025]]",
                "covariances = [[0.025, 0.025, 0.02], [0.025, 0.025, 0.02]]",
            ),
        ],
    );
    assert!(
        e.message.contains("means[0]: 3 numbers given, expected 2"),
        "{e}"
    );
}

#[test]
fn a_mixture_mean_of_the_wrong_length_is_blamed_on_the_means_not_the_covariances() {
    let e = refused(
        POINT,
        &[(
            "means = [[0.5, 0.5], [-0.5, -0.5]]",
            "means = [[0.5, 0.5, 0.3], [-0.5, -0.5]]",
        )],
    );
    assert!(e.message.contains("[measure] means[0]"), "{e}");
}

#[test]
fn a_zero_wavelength_and_a_negative_noise_are_refused() {
    let cart = "cart_double_pendulum.toml";
    let e = refused(cart, &[("wavelength = 1.2", "wavelength = 0.0")]);
    assert!(
        e.message
            .contains("wavelength = 0: expected a finite value > 0"),
        "{e}"
    );
    let e = refused(cart, &[("noise = 0.01", "noise = -0.01")]);
    assert!(
        e.message
            .contains("noise = -0.01: expected a finite amplitude ≥ 0"),
        "{e}"
    );
    let e = refused(
        "quadrotor_dynamics.toml",
        &[("components = [\"wx\"", "noise = -1.0\ncomponents = [\"wx\"")],
    );
    assert!(e.message.contains("noise = -1"), "{e}");
}

#[test]
fn type_errors_name_the_field_and_point_at_its_value() {
    for (old, new, value, expect) in [
        (
            "dt = 0.02",
            "dt = \"fast\"",
            "\"fast\"",
            "[explore] `dt`: invalid type: string \"fast\", expected f64",
        ),
        (
            "trials = 1",
            "trials = 2.5",
            "2.5",
            "[run] `trials`: invalid type: floating point `2.5`",
        ),
        (
            "seed = 3",
            "seed = -1",
            "-1",
            "[explore] `seed`: invalid value: integer `-1`",
        ),
        (
            "q = [10.0, 10.0, 10.0, 10.0]",
            "q = 50.0",
            "50.0",
            "[policy] type \"lqr\" `q`: invalid type: floating point `50.0`, expected a sequence",
        ),
        (
            "initial_state = [0.05, -0.05, 0.0, 0.0]",
            "initial_state = \"upright\"",
            "\"upright\"",
            "`initial_state`: invalid type: string \"upright\"",
        ),
        (
            "trials = 1",
            "trials = 1\nstate_limits = [1.0, 2.0]",
            "[1.0, 2.0]",
            "[run] `state_limits`: invalid type: sequence",
        ),
    ] {
        let (text, _) = edited(POINT, &[(old, new)]);
        let e = refused(POINT, &[(old, new)]);
        assert!(e.message.contains(expect), "{new}: {}", e.message);
        let last = new.lines().last().unwrap();
        let want = position(&text, last);
        let col = want.1 + last.find(value).unwrap();
        assert_eq!((e.line, e.column), (want.0, col), "{new}: {e}");
    }
    let e = refused(
        "quadrotor_dynamics.toml",
        &[("budget = 80", "budget = -50")],
    );
    assert!(
        e.message.contains("`budget`: invalid value: integer `-50`"),
        "{e}"
    );
}

#[test]
fn a_policy_that_diverges_at_the_control_period_is_reported_with_its_spectral_radius() {
    let (text, path) = edited(POINT, &[]);
    let ok = Experiment::from_file(ExperimentFile::parse(&text, &path).unwrap()).unwrap();
    // The shipped LQR at dt = 0.02 s: 0.979 where the loop is 5 s after x(0).
    let (rho, diverged) = ok.closed_loop_radius;
    assert!(!diverged && rho < 0.99, "{rho}");
    // A gain of ~1e5 1/s² sampled at 0.02 s: the discrete loop diverges (ρ = 26.7 at x(0)).
    let (text, _) = edited(
        POINT,
        &[
            ("q = [10.0, 10.0, 10.0, 10.0]", "q = [1e6, 1e6, 1.0, 1.0]"),
            ("r = [1.0, 1.0]", "r = [1e-4, 1e-4]"),
            ("accel_limit = 4.0", "accel_limit = 1e9"),
        ],
    );
    let bad = Experiment::from_file(ExperimentFile::parse(&text, &path).unwrap()).unwrap();
    let (rho, diverged) = bad.closed_loop_radius;
    assert!(diverged && rho > 10.0, "{rho} {diverged}");
}

#[test]
fn an_error_in_a_set_value_names_the_set_not_a_line_of_the_file() {
    // `--set explore.horizon="abc"` was reported at the file's `horizon = 0.2` line
    // ("cart_double_pendulum.toml:70:11: [explore] `horizon`: invalid type …"), blaming a
    // value the file does not hold; an unknown field from --set at the section's header.
    let path = root().join("examples/cart_double_pendulum.toml");
    let cases = [
        (
            r#"explore.horizon="abc""#,
            "`horizon`: invalid type: string \"abc\"",
        ),
        ("explore.horizn=1", "unknown field `horizn`"),
        ("explore.horizon=0.0", "setting `horizon` = 0"),
        (
            r#"model.type="urdfx""#,
            "unknown type (did you mean `urdf`?)",
        ),
        ("policy.q=[1,2]", "q: 2 numbers given, expected 6"),
        ("run.duration=-1", "duration = -1"),
        ("explore=3", "expected struct"),
    ];
    for (set, what) in cases {
        let e = match Experiment::load_with(&path, &[set.to_string()]) {
            Ok(_) => panic!("--set {set} was accepted"),
            Err(e) => e,
        };
        let shown = e.to_string();
        assert_eq!(e.set.as_deref(), Some(set), "{shown}");
        assert!(
            shown.starts_with(&format!("{}: --set {set}: ", path.display())),
            "{shown}"
        );
        assert!(shown.contains(what), "{set}: {shown}");
    }
    // A --set of another field leaves an error in the file's own value located in the file.
    let (text, _) = edited(
        "cart_double_pendulum.toml",
        &[("horizon = 1.0", "horizon = \"x\"")],
    );
    let copy = path.with_file_name(format!("hostile-set-{}.toml", std::process::id()));
    std::fs::write(&copy, &text).unwrap();
    let result = Experiment::load_with(&copy, &["explore.kl_weight=2".to_string()]);
    std::fs::remove_file(&copy).unwrap();
    let Err(e) = result else {
        panic!("a string horizon was accepted")
    };
    assert_eq!(e.set, None, "{e}");
    assert_eq!((e.line, e.column), position(&text, "\"x\""), "{e}");
}

#[test]
fn a_training_files_type_error_is_located_at_the_field_and_train_takes_set() {
    // `top = "four"` was reported at the [train] header as "[train]: invalid type: string
    // "four", expected usize", naming no field.
    let e = train_refused("top = 4", "top = \"four\"");
    let (text, _) = edited("half_cheetah/stand.toml", &[("top = 4", "top = \"four\"")]);
    assert!(e.message.contains("[train] `top`: invalid type"), "{e}");
    assert_eq!((e.line, e.column), position(&text, "\"four\""), "{e}");
    // The same value from `kle3 train --set`: named as such.
    let path = root().join("examples/half_cheetah/stand.toml");
    let set = vec![r#"train.top="four""#.to_string()];
    let e = match kle3::experiment::train::TrainJob::load_with(&path, &set) {
        Ok(_) => panic!("--set train.top=\"four\" was accepted"),
        Err(e) => e,
    };
    assert_eq!(e.set.as_deref(), Some(set[0].as_str()), "{e}");
    // And a valid one applies (and is what the job trains with).
    let job =
        kle3::experiment::train::TrainJob::load_with(&path, &["train.iterations=3".to_string()])
            .unwrap();
    assert_eq!(job.settings.iterations, 3);
}

#[test]
fn a_byte_that_is_not_utf8_is_located_in_the_file() {
    // Reported at 1:1 as "cannot read: stream did not contain valid UTF-8", wherever it was.
    let path = std::env::temp_dir().join(format!("kle3-latin1-{}.toml", std::process::id()));
    std::fs::write(&path, b"[run]\nduration = 1.0 # caf\xe9\n").unwrap();
    let e = match Experiment::load_with(&path, &[]) {
        Ok(_) => panic!("a Latin-1 file was accepted"),
        Err(e) => e,
    };
    let t = kle3::experiment::train::TrainJob::load(&path).err();
    std::fs::remove_file(&path).unwrap();
    assert_eq!((e.line, e.column), (2, 21), "{e}");
    assert!(
        e.message
            .contains("byte 0xe9 is not UTF-8; expected a UTF-8 text file"),
        "{e}"
    );
    // A training file is read by the same code.
    assert_eq!(t.map(|t| (t.line, t.column)), Some((2, 21)));
}

#[test]
fn a_horizon_shorter_than_the_planning_step_says_which_step_and_where_it_comes_from() {
    // `--set explore.plan_dt=5.0` was reported as "`horizon` = 0.1: expected a finite value ≥
    // the planning step", which did not say that the step was now 5 s, nor why.
    let path = root().join("examples/quadrotor_dynamics.toml");
    for (set, expect) in [
        (
            "explore.plan_dt=5.0",
            "`horizon` = 0.1: expected a finite value ≥ the planning step (plan_dt = 5 s)",
        ),
        (
            "explore.horizon=0.001",
            "`horizon` = 0.001: expected a finite value ≥ the planning step (dt = 0.005 s)",
        ),
    ] {
        let Err(e) = Experiment::load_with(&path, &[set.to_string()]) else {
            panic!("--set {set} was accepted")
        };
        assert!(e.message.contains(expect), "{set}: {e}");
    }
}

#[test]
fn values_accepted_before_and_now_refused_name_their_field_and_line() {
    // Each was accepted (a NaN position, all-zero mixture weights, a repeated input) or
    // refused far from its cause (a negative σ as "controller: Σ … not positive definite", an
    // empty measurement as the learner's "input/output dimension = 10/0").
    let quad = "quadrotor_dynamics.toml";
    let cases: [(&str, (&str, &str), &str, &str); 7] = [
        (
            quad,
            ("position = [0.0, 0.0, 1.0]", "position = [0.0, 0.0, nan]"),
            "[world] position: NaN is not finite",
            "nan]",
        ),
        (
            "point_coverage.toml",
            ("weights = [1.0, 1.0]", "weights = [0.0, 0.0]"),
            "weights = [0.0, 0.0]: all zero; expected at least one > 0",
            "weights",
        ),
        (
            quad,
            ("sigma = [0.1]", "sigma = [-0.1]"),
            "[coverage] sigma[0] = -0.1: expected a finite value > 0",
            "sigma = [-",
        ),
        (
            quad,
            ("r = [60.0]", "r = [0.0]"),
            "[coverage] r[0] = 0: expected a finite value > 0",
            "r = [0.0]",
        ),
        (
            quad,
            ("inputs = [\"wx\", \"wy\"", "inputs = [\"wx\", \"wx\""),
            "[learner] inputs: `wx` is given twice (inputs[0] and inputs[1])",
            "inputs",
        ),
        (
            quad,
            (
                "components = [\"wx\", \"wy\", \"wz\", \"vx\", \"vy\", \"vz\"]",
                "components = []",
            ),
            "[measurement] components = []: expected at least one name",
            "components",
        ),
        // A role's message that leads with its own name is located at the field it names.
        (
            quad,
            ("signal_variance = 1.0", "signal_variance = -1.0"),
            "signal_variance = -1: expected a finite value > 0",
            "signal_variance",
        ),
    ];
    for (name, edit, expect, at) in cases {
        let (text, _) = edited(name, &[edit]);
        let e = refused(name, &[edit]);
        assert!(e.message.contains(expect), "{}: {e}", edit.1);
        let line = position(&text, edit.1).0;
        assert_eq!(e.line, line, "{}: {e} (expected line {line})", edit.1);
        assert!(text.lines().nth(line - 1).unwrap().contains(at));
    }
}

#[test]
fn a_world_urdf_with_moving_joints_is_refused_as_not_one_rigid_body() {
    // The quadrotor's frame given the cart's URDF was refused with the joint "type" "moving
    // joint in a single rigid body".
    let e = refused(
        "quadrotor_dynamics.toml",
        &[(
            "urdf = \"../robots/urdf/quadrotor.urdf\"",
            "urdf = \"../robots/urdf/cart_double_pendulum.urdf\"",
        )],
    );
    assert!(
        e.message.contains("<joint name=\"cart_slider\" type=\"prismatic\">: this URDF is read as one rigid body (fixed joints only), and it has 3 moving joint(s)"),
        "{e}"
    );
}

#[test]
fn a_byte_that_is_not_utf8_in_a_file_a_role_reads_is_located() {
    // A GP file, a policy file or a data set with a Latin-1 byte was refused as "stream did not
    // contain valid UTF-8", without a place.
    let dir = std::env::temp_dir().join(format!("kle3-role-latin1-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let gp = dir.join("learned_model.json");
    std::fs::write(&gp, b"{\n  \"format\": \"kle3-gp \xb5\"\n}\n").unwrap();
    let file = gp.display().to_string();
    let e = refused(
        "cart_double_pendulum.toml",
        &[(
            "[model]\ntype = \"linearized\"",
            &format!("[model]\ntype = \"gp\"\nfile = \"{file}\""),
        )],
    );
    assert!(
        e.message.contains(&format!(
            "file: {file}: line 2, column 22: byte 0xb5 is not UTF-8; expected a UTF-8 text file"
        )),
        "{e}"
    );
    let csv = dir.join("dataset.csv");
    std::fs::write(&csv, b"x,u\n1,2\n3,\xe94\n").unwrap();
    let e = kle3::experiment::csv::read_csv(&csv).unwrap_err();
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(
        e,
        format!(
            "{}:3:3: byte 0xe9 is not UTF-8; expected a UTF-8 text file",
            csv.display()
        )
    );
}
