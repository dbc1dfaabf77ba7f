//! Experiment files and runs that must not hurt the user: each failure once seen (a panic, an
//! abort in an allocator, a bad value accepted, an error at the wrong place, lost output) has a
//! regression test named after it.

use std::path::{Path, PathBuf};
use std::process::Command;

use kle3::experiment::{ConfigError, Experiment, ExperimentFile};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The shipped example `name` with each `(old, new)` replaced (each must occur).
fn edited(name: &str, edits: &[(&str, &str)]) -> (String, PathBuf) {
    let path = root().join("examples").join(name);
    let mut text = std::fs::read_to_string(&path).unwrap();
    for (a, b) in edits {
        assert!(text.contains(a), "{name} has no `{a}`");
        text = text.replacen(a, b, 1);
    }
    (text, path)
}

fn refused(name: &str, edits: &[(&str, &str)]) -> ConfigError {
    let (text, path) = edited(name, edits);
    match ExperimentFile::parse(&text, &path).and_then(Experiment::from_file) {
        Ok(_) => panic!("{edits:?} was accepted"),
        Err(e) => e,
    }
}

/// (line, column) of the first occurrence of `needle` in `text`, 1-based.
fn position(text: &str, needle: &str) -> (usize, usize) {
    let off = text.find(needle).unwrap();
    let line = text[..off].matches('\n').count() + 1;
    let col = off - text[..off].rfind('\n').map_or(0, |i| i + 1) + 1;
    (line, col)
}

const POINT: &str = "point_coverage.toml";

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
fn sizes_that_would_abort_an_allocator_are_refused_with_the_memory_they_would_take() {
    for (old, new, field) in [
        (
            "duration = 40.0",
            "duration = 1e12",
            "[run] duration = 1000000000000",
        ),
        (
            "horizon = 0.6",
            "horizon = 1e9",
            "[explore] horizon = 1000000000",
        ),
        (
            "memory = 2.0",
            "memory = 1e9",
            "[explore] memory = 1000000000",
        ),
        (
            "samples = 100",
            "samples = 1000000000000",
            "[explore] samples = 1000000000000",
        ),
        (
            "trials = 1",
            "trials = 100000000000",
            "[run] trials = 100000000000",
        ),
    ] {
        let e = refused(POINT, &[(old, new)]);
        assert!(
            e.message.contains(field)
                && e.message.contains("would need about")
                && e.message.contains("the limit is"),
            "{new}: {e}"
        );
    }
    let e = refused(
        "quadrotor_dynamics.toml",
        &[("budget = 80", "budget = 1000000000")],
    );
    assert!(e.message.contains("[learner] budget = 1000000000"), "{e}");
    // The limit is stated and can be raised.
    let e = refused(
        POINT,
        &[("trials = 1", "trials = 1\nmemory_limit_gib = 1e-6")],
    );
    assert!(e.message.contains("memory_limit_gib = 0.000001"), "{e}");
}

#[test]
fn a_size_that_inflates_another_fields_term_is_blamed_itself() {
    // `samples = 1e9` was blamed on "[learner] budget = 80" (the learner's term, which grows
    // with the samples, was the largest), `dt = 1e-9` on "[run] duration = 30" and shown as
    // 0.000000001; `memory = 1e300` gave "about 5828670879…(280 more digits).0 EiB".
    let quad = "quadrotor_dynamics.toml";
    for (old, new, blamed) in [
        (
            "samples = 100",
            "samples = 1000000000",
            "[explore] samples = 1000000000: the run would need about ",
        ),
        (
            "dt = 0.005",
            "dt = 1e-9",
            "[explore] dt = 1e-9: the run would need about",
        ),
        (
            "memory = 0.1",
            "memory = 1e300",
            "[explore] memory = 1e300: the run would need more than can be addressed (about ",
        ),
    ] {
        let e = refused(quad, &[(old, new)]);
        assert!(e.message.contains(blamed), "{new}: {e}");
        assert!(
            e.message.contains("its default); the limit is"),
            "{new}: {e}"
        );
        assert!(!e.message.contains("EiB"), "{new}: {e}");
    }
}

#[test]
fn a_duration_shorter_than_one_control_period_is_refused_not_run_with_no_steps() {
    // duration = 0.005 at dt = 0.02 rounded to 0 steps and wrote empty results.
    let e = refused(POINT, &[("duration = 40.0", "duration = 0.005")]);
    assert!(
        e.message.contains(
            "[run] duration = 0.005: expected at least one control period ([explore] dt = 0.02 s)"
        ),
        "{e}"
    );
}

#[test]
fn a_duration_too_long_to_address_is_shown_as_written_and_said_to_be_unaddressable() {
    // It read "[run] duration = 1000…(309 digits): the run would need about more than can be
    // addressed".
    let e = refused(POINT, &[("duration = 40.0", "duration = 1e308")]);
    assert!(
        e.message.contains(
            "[run] duration = 1e308: the run would need more than can be addressed (about "
        ) && e
            .message
            .contains(" with duration = 10, its default); the limit is"),
        "{e}"
    );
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

fn kle3() -> Command {
    Command::new(env!("CARGO_BIN_EXE_kle3"))
}

fn csv_is_whole(path: &Path) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let n = lines.next().unwrap().split(',').count();
    let mut rows = 0;
    for l in lines {
        assert_eq!(
            l.split(',').count(),
            n,
            "{}: a row with the wrong field count",
            path.display()
        );
        rows += 1;
    }
    assert!(rows > 0, "{}", path.display());
}

#[test]
fn two_simultaneous_runs_of_the_same_file_keep_both_results_intact() {
    let cwd = std::env::temp_dir().join(format!("kle3-concurrent-{}", std::process::id()));
    std::fs::create_dir_all(&cwd).unwrap();
    let file = root().join("examples").join(POINT);
    let spawn = || {
        kle3()
            .current_dir(&cwd)
            .arg("run")
            .arg(&file)
            .args(["--set", "run.duration=4"])
            .stdout(std::process::Stdio::piped())
            .spawn()
            .unwrap()
    };
    let (a, b) = (spawn(), spawn());
    let outs: Vec<String> = [a, b]
        .into_iter()
        .map(|c| {
            let o = c.wait_with_output().unwrap();
            assert!(o.status.success());
            let text = String::from_utf8_lossy(&o.stdout).into_owned();
            let line = text
                .lines()
                .find(|l| l.contains("written: "))
                .unwrap()
                .to_string();
            line.split("written: ")
                .nth(1)
                .unwrap()
                .split(' ')
                .next()
                .unwrap()
                .to_string()
        })
        .collect();
    assert_ne!(outs[0], outs[1], "both runs wrote into {}", outs[0]);
    for o in &outs {
        let dir = cwd.join(o);
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
                .unwrap();
        assert!(s.is_object());
        for f in ["trajectory.csv", "baseline_policy_only.csv"] {
            csv_is_whole(&dir.join(f));
        }
        assert!(std::fs::read_dir(&dir).unwrap().all(|e| !e
            .unwrap()
            .file_name()
            .to_string_lossy()
            .starts_with(".writing")));
    }
    let _ = std::fs::remove_dir_all(&cwd);
}

#[test]
fn an_unwritable_output_folder_is_refused_before_simulating() {
    // A file where the folder's parent should be: no folder can be made there. The run asked
    // for would simulate 10⁵ s (minutes); the error comes before any of it.
    let blocker = std::env::temp_dir().join(format!("kle3-blocker-{}", std::process::id()));
    std::fs::write(&blocker, b"").unwrap();
    let out = kle3()
        .arg("run")
        .arg(root().join("examples").join(POINT))
        .args(["--set", "run.duration=1e5", "--out"])
        .arg(blocker.join("out"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(&blocker.join("out").display().to_string()),
        "{err}"
    );
    let _ = std::fs::remove_file(&blocker);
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

/// The shipped training file with `(old, new)` replaced, loaded from its own folder.
fn train_refused(old: &str, new: &str) -> ConfigError {
    let (text, path) = edited("half_cheetah/stand.toml", &[(old, new)]);
    let copy = path.with_file_name(format!("hostile-{}.toml", std::process::id()));
    std::fs::write(&copy, text).unwrap();
    let result = kle3::experiment::train::TrainJob::load(&copy);
    std::fs::remove_file(&copy).unwrap();
    match result {
        Ok(_) => panic!("{new} was accepted"),
        Err(e) => e,
    }
}

#[test]
fn a_training_too_large_for_memory_is_refused_naming_the_field_not_an_allocator_abort() {
    // `iterations = 1e12` and `directions = 1e11` aborted in the allocator ("memory allocation
    // of 40000000000000 bytes failed") before any rollout.
    for (old, new, field) in [
        (
            "iterations = 40",
            "iterations = 1000000000000",
            "[train] iterations = 1000000000000",
        ),
        (
            "directions = 8",
            "directions = 100000000000",
            "[train] directions = 100000000000",
        ),
        (
            "episode = 3.0",
            "episode = 90000.0",
            "[train] episode = 90000",
        ),
    ] {
        let e = train_refused(old, new);
        assert!(
            e.message.contains(field)
                && e.message.contains("the training would need about")
                && e.message.contains("its default); the limit is"),
            "{new}: {e}"
        );
    }
    let e = train_refused(
        "iterations = 40",
        "iterations = 40\nmemory_limit_gib = 1e-9",
    );
    assert!(
        e.message.contains("[train] memory_limit_gib = 0.000000001"),
        "{e}"
    );
    let e = train_refused("iterations = 40", "iterations = 40\nmemory_limit_gib = -1");
    assert!(
        e.message
            .contains("memory_limit_gib = -1: expected a finite value > 0"),
        "{e}"
    );
}

#[test]
fn a_rerun_into_a_folder_with_more_trials_names_the_files_it_did_not_rewrite() {
    // `--trials 3 --out X` then `--trials 1 --out X` left trial_00..02/ beside a summary.json of
    // one trial, silently.
    let path = root().join("examples").join(POINT);
    let load = |trials: &str| {
        Experiment::load_with(
            &path,
            &["run.duration=1.0".into(), format!("run.trials={trials}")],
        )
        .unwrap()
    };
    let out = std::env::temp_dir().join(format!("kle3-rerun-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let three = load("3");
    let stale = three
        .write_outputs(&three.run_with(None, None, &|| ()).unwrap(), &out)
        .unwrap();
    assert!(stale.is_empty(), "a fresh folder: {stale:?}");
    let one = load("1");
    let stale = one
        .write_outputs(&one.run_with(None, None, &|| ()).unwrap(), &out)
        .unwrap();
    std::fs::remove_dir_all(&out).unwrap();
    assert!(
        !stale.is_empty()
            && stale.iter().all(|p| p.starts_with("trial_00")
                || p.starts_with("trial_01")
                || p.starts_with("trial_02")),
        "{stale:?}"
    );
    assert!(
        stale.contains(&PathBuf::from("trial_02/trajectory.csv")),
        "{stale:?}"
    );
}

#[test]
fn planning_that_falls_back_to_mu_is_counted_in_the_summary_and_warned_about() {
    // A KL weight that overflows J made every cycle fall back to μ, and the run said nothing:
    // KL-E3's row looked like a run that found nothing to explore.
    let path = root().join("examples").join(POINT);
    let summary = |set: &[&str]| {
        let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
        let exp = Experiment::load_with(&path, &set).unwrap();
        let r = exp.run_with(None, None, &|| ()).unwrap();
        r.trials[0].kl_e3.summary.clone()
    };
    let s = summary(&["run.duration=2.0", "explore.kl_weight=1e308"]);
    let planned = s["planning_cycles"].as_u64().unwrap();
    assert!(planned > 0, "{s}");
    assert_eq!(
        s["planning_fallbacks"]["non_finite_objective"], planned,
        "{s}"
    );
    assert_eq!(
        s["first_planning_fallback"]["why"],
        "the planning rollout gave a non-finite objective"
    );
    let s = summary(&["run.duration=2.0"]);
    assert_eq!(
        s["planning_fallbacks"],
        serde_json::json!({"invalid_importance": 0, "non_finite_objective": 0, "non_finite_adjoint": 0})
    );
    assert!(s["first_planning_fallback"].is_null());
    // And `kle3 run` says so.
    let out = std::env::temp_dir().join(format!("kle3-fallbacks-{}", std::process::id()));
    let o = kle3()
        .args([
            "run",
            path.to_str().unwrap(),
            "--set",
            "run.duration=2.0",
            "--set",
            "explore.kl_weight=1e308",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    let _ = std::fs::remove_dir_all(&out);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains(&format!(
            "warning: trial 0: {planned} of {planned} planning cycles fell back to μ"
        )),
        "{err}"
    );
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
fn a_run_name_that_is_a_path_is_refused_not_written_outside_runs() {
    // `[run] name = "../../etc"` made the default output folder runs/../../etc-<time>.
    for name in ["../../etc", "a/b", "", ".."] {
        let e = refused(
            POINT,
            &[("[run]\n", &format!("[run]\nname = {name:?}\n") as &str)],
        );
        assert!(
            e.message.contains(&format!(
                "[run] name = {name:?}: expected a plain folder name"
            )),
            "{name}: {e}"
        );
    }
}
