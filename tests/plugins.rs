//! Plugins: built by the test itself, loaded, and used for a robot and for the Fisher measure;
//! a library for another ABI is refused naming both versions; a panicking factory is an error and
//! the host goes on; a foreign library and a name collision are refused.

mod common;

use common::{build_plugins, plugin_path, profile_dir};
use kle3::experiment::{load_plugin, Experiment, ExperimentFile};
use kle3_core::plugin::PluginError;
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn a_plugin_robot_runs_an_experiment() {
    build_plugins();
    let exp = Experiment::load(&root().join("examples/planar_quadrotor_plugin.toml"))
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(exp.plugins()[0].name, "planar_quadrotor");
    let report = exp.run(Some(1), Some(2)).unwrap();
    let (e, b) = (&report.trials[0].kl_e3, &report.trials[0].baselines[0].1);
    assert!(e.summary["windows"].as_u64().unwrap() > 10);
    assert!(
        e.summary["max_v"].as_f64().unwrap() < 1.0,
        "stays near hover: {}",
        e.summary
    );
    let m = |r: &kle3::experiment::RunResult, k: &str| r.summary[k].as_f64().unwrap();
    assert!(
        m(e, "ergodic_metric") < m(b, "ergodic_metric"),
        "{} vs {}",
        e.summary,
        b.summary
    );
    assert!(m(e, "visited_fraction") > m(b, "visited_fraction"));
    let last = e.records.last().unwrap();
    assert!((last.x[1] - 1.0).abs() < 0.2, "height {}", last.x[1]);
}

/// examples/cart_double_pendulum_fisher.toml shortened to `duration` (its text and the
/// experiment built from it).
fn fisher_experiment(duration: &str) -> (String, Experiment) {
    let text = std::fs::read_to_string(root().join("examples/cart_double_pendulum_fisher.toml"))
        .unwrap()
        .replace("duration = 20.0", &format!("duration = {duration}"));
    let exp = Experiment::from_file(
        ExperimentFile::parse(&text, &root().join("examples/cdp_fisher_short.toml")).unwrap(),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    (text, exp)
}

#[test]
fn the_fisher_information_plugin_drives_the_shape_experiment() {
    build_plugins();
    let (_, exp) = fisher_experiment("2.0");
    assert_eq!(exp.plugins()[0].measures[0].name, "fisher_information");
    let report = exp.run(Some(1), Some(0)).unwrap();
    let e = &report.trials[0].kl_e3;
    assert!(e.summary["windows"].as_u64().unwrap() > 0);
    assert!(e.records.iter().all(|r| r.x[1].abs() < 0.5), "upright");
}

#[test]
fn another_abi_version_is_refused_naming_both_versions() {
    build_plugins();
    let e = load_plugin(&plugin_path("kle3_plugin_abi_mismatch"), &[]).expect_err("refused");
    let msg = e.to_string();
    assert!(
        matches!(&e, PluginError::Version(v) if v.plugin_abi == 999 && v.host_abi == kle3_core::plugin::ABI_VERSION),
        "{msg}"
    );
    assert!(
        msg.contains("built for plugin ABI 999")
            && msg.contains(&format!(
                "this kle3 has ABI {}",
                kle3_core::plugin::ABI_VERSION
            ))
            && msg.contains(kle3_core::VERSION),
        "{msg}"
    );
}

#[test]
fn a_panicking_factory_is_an_error_and_the_host_goes_on() {
    build_plugins();
    let p = load_plugin(&plugin_path("kle3_plugin_test_fixtures"), &[]).unwrap();
    let e = p.plants[0]
        .build(&serde_json::json!({}))
        .err()
        .expect("the factory panics");
    assert!(
        e.to_string().starts_with(
            "plugin `test_fixtures` type `panicking_plant`: the plugin's factory panicked: this factory always panics at plugins/test_fixtures/src/lib.rs:"
        ),
        "{e}"
    );
    // The host goes on: another plugin loads and works.
    let q = load_plugin(&plugin_path("kle3_plugin_planar_quadrotor"), &[p]).unwrap();
    let plant = q.plants[0]
        .build(&serde_json::json!({"mass": 0.5}))
        .unwrap();
    let mut f = kle3_core::Vector::zeros(6);
    kle3_core::Plant::dynamics(
        &plant,
        &kle3_core::Vector::zeros(6),
        &kle3_core::Vector::from_vec(vec![2.4525, 2.4525]),
        &mut f,
    );
    assert!(f.amax() < 1e-12, "hover: {f}");
    let e = q.plants[0]
        .build(&serde_json::json!({"mass": -1.0}))
        .err()
        .unwrap();
    assert!(
        e.to_string()
            .contains("mass = -1: expected a finite value > 0"),
        "{e}"
    );
    let e = q.plants[0]
        .build(&serde_json::json!({"mas": 1.0}))
        .err()
        .unwrap();
    assert!(e.to_string().contains("unknown field `mas`"), "{e}");
}

#[test]
fn foreign_libraries_and_name_collisions_are_refused() {
    build_plugins();
    // A library that is not a kle3 plugin (the plugin crates' rlib-less cdylib of another kind:
    // use the C library).
    let libm = [
        "/lib/x86_64-linux-gnu/libm.so.6",
        "/usr/lib/x86_64-linux-gnu/libm.so.6",
        "/lib64/libm.so.6",
    ]
    .iter()
    .map(PathBuf::from)
    .find(|p| p.exists());
    if let Some(libm) = libm {
        let e = load_plugin(&libm, &[]).expect_err("refused").to_string();
        assert!(
            e.contains("not a kle3 plugin (no `kle3_plugin_header` symbol)"),
            "{e}"
        );
    }
    let e = load_plugin(&profile_dir().join("no_such_plugin.so"), &[])
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("cannot load"), "{e}");
    // The dynamic loader's reason, not only libloading's "dlopen failed" (regression).
    assert!(
        e.contains("no_such_plugin.so: cannot open shared object file: No such file or directory"),
        "{e}"
    );
    let not_elf =
        std::env::temp_dir().join(format!("kle3-not-a-library-{}.so", std::process::id()));
    // Text longer than the loader's first read (shorter is "file too short").
    std::fs::write(&not_elf, "plain text\n".repeat(400)).unwrap();
    let e = load_plugin(&not_elf, &[]).err().unwrap().to_string();
    std::fs::remove_file(&not_elf).unwrap();
    assert!(
        e.contains("cannot load: dlopen failed: ") && e.contains("invalid ELF header"),
        "{e}"
    );
    let first = load_plugin(&plugin_path("kle3_plugin_planar_quadrotor"), &[]).unwrap();
    let e = load_plugin(&plugin_path("kle3_plugin_planar_quadrotor"), &[first])
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("type `planar_quadrotor` collides with plugin `planar_quadrotor`"),
        "{e}"
    );
    // A missing plugin named in a config: located error.
    let bad = "plugins = [\"kle3_plugin_nope\"]\n[world]\ntype = \"point_mass\"\naccel_limit = 1.0\n[coverage]\ndomain = [{ name = \"x\", lower = -1.0, upper = 1.0 }]\n";
    let e = ExperimentFile::parse(bad, &root().join("examples/x.toml"))
        .and_then(Experiment::from_file)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("plugins: `kle3_plugin_nope` not found"), "{e}");
}

#[test]
fn list_shows_plugin_types() {
    build_plugins();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_kle3"))
        .args(["list", "--plugin"])
        .arg(plugin_path("kle3_plugin_planar_quadrotor"))
        .args(["--plugin"])
        .arg(plugin_path("kle3_plugin_fisher_information"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("planar_quadrotor") && text.contains("(plugin `planar_quadrotor`)"),
        "{text}"
    );
    assert!(
        text.contains("fisher_information") && text.contains("(plugin `fisher_information`)"),
        "{text}"
    );
    assert!(
        text.contains("linear_feedback"),
        "plugin policies listed: {text}"
    );
    let learners = text.split("[learner]").nth(1).unwrap_or("");
    assert!(
        learners.contains("fourier_regression") && learners.contains("sparse_gp"),
        "plugin learners listed under [learner]: {text}"
    );
    assert!(
        text.contains("altitude_hold"),
        "plugin tasks listed: {text}"
    );
}

#[test]
fn a_plugin_task_cost_matches_the_host_quadratic_cost_and_drives_a_run() {
    build_plugins();
    let p = load_plugin(&plugin_path("kle3_plugin_planar_quadrotor"), &[]).unwrap();
    let ty = p.tasks.iter().find(|t| t.name == "altitude_hold").unwrap();
    let c = ty
        .build(&serde_json::json!({"z_ref": 1.0, "w": 3.0, "wf": 7.0}))
        .unwrap();
    let host = kle3_core::QuadraticCost::new(
        kle3_core::linalg::diag(&[0.0, 3.0, 0.0, 0.0, 0.0, 0.0]),
        kle3_core::Matrix::zeros(2, 2),
        kle3_core::linalg::diag(&[0.0, 7.0, 0.0, 0.0, 0.0, 0.0]),
        kle3_core::Vector::from_vec(vec![0.0, 1.0, 0.0, 0.0, 0.0, 0.0]),
        kle3_core::Vector::zeros(2),
    )
    .unwrap();
    use kle3_core::TaskCost;
    let x = kle3_core::Vector::from_vec(vec![0.3, 1.4, -0.2, 0.1, 0.5, 0.0]);
    let u = kle3_core::Vector::from_vec(vec![2.0, 3.0]);
    assert!((c.running(&x, &u) - host.running(&x, &u)).abs() < 1e-12);
    assert!((c.terminal(&x) - host.terminal(&x)).abs() < 1e-12);
    let (mut lx, mut lu) = (kle3_core::Vector::zeros(6), kle3_core::Vector::zeros(2));
    c.running_gradient(&x, &u, &mut lx, &mut lu);
    let mut fd = kle3_core::Matrix::zeros(1, 6);
    kle3_core::central_difference(|xx, out| out[0] = c.running(xx, &u), &x, &mut fd);
    assert!(
        (fd.row(0).transpose() - &lx).amax() < 1e-6,
        "∂ℓ/∂x through the plugin boundary"
    );
    assert!(lu.amax() == 0.0);
    let mut mx = kle3_core::Vector::zeros(6);
    c.terminal_gradient(&x, &mut mx);
    kle3_core::central_difference(|xx, out| out[0] = c.terminal(xx), &x, &mut fd);
    assert!(
        (fd.row(0).transpose() - &mx).amax() < 1e-6,
        "∂m/∂x through the plugin boundary"
    );
    let e = ty
        .build(&serde_json::json!({"z_ref": 1.0, "w": -1.0}))
        .err()
        .unwrap();
    assert!(e.to_string().contains("expected finite numbers ≥ 0"), "{e}");

    // The same task named in an experiment file is built from the plugin and used by the run.
    let text = std::fs::read_to_string(root().join("examples/planar_quadrotor_plugin.toml"))
        .unwrap()
        .replace("duration = 10.0", "duration = 1.0")
        .replace(
            "[coverage]",
            "[task]\ntype = \"altitude_hold\"\nz_ref = 1.0\nw = 5.0\n\n[coverage]",
        );
    let exp = Experiment::from_file(
        ExperimentFile::parse(&text, &root().join("examples/pq_task.toml")).unwrap(),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let report = exp.run(Some(1), Some(0)).unwrap();
    assert!(report.trials[0].kl_e3.summary["windows"].as_u64().unwrap() > 0);
    let bad = text.replace("w = 5.0", "w = -5.0");
    let msg = match Experiment::from_file(
        ExperimentFile::parse(&bad, &root().join("examples/pq_task.toml")).unwrap(),
    ) {
        Err(e) => e.to_string(),
        Ok(exp) => match exp.run(Some(1), Some(0)) {
            Err(e) => e.to_string(),
            Ok(_) => panic!("a negative task weight was accepted"),
        },
    };
    assert!(
        msg.contains("[task]") && msg.contains("pq_task.toml"),
        "{msg}"
    );
}

#[test]
fn a_plugin_policy_matches_the_same_lqr_designed_on_the_host() {
    build_plugins();
    let p = load_plugin(&plugin_path("kle3_plugin_planar_quadrotor"), &[]).unwrap();
    let plant = p.plants[0].build(&serde_json::json!({})).unwrap();
    let x0 = kle3_core::Vector::from_vec(vec![0.0, 1.0, 0.0, 0.0, 0.0, 0.0]);
    let u0 = kle3_core::Vector::from_vec(vec![2.4525, 2.4525]);
    let lqr = kle3_core::LqrPolicy::about(
        &plant,
        &x0,
        &u0,
        &kle3_core::linalg::diag(&[10.0, 10.0, 10.0, 1.0, 1.0, 1.0]),
        &kle3_core::linalg::diag(&[0.1, 0.1]),
    )
    .unwrap();
    let rows = |m: &kle3_core::Matrix| -> Vec<Vec<f64>> {
        (0..m.nrows())
            .map(|i| m.row(i).iter().copied().collect())
            .collect()
    };
    let params = serde_json::json!({"k": rows(lqr.gain()), "p": rows(lqr.p()), "x0": x0.as_slice(), "u0": u0.as_slice(), "lower": [0.0, 0.0], "upper": [5.0, 5.0]});
    let pol = p
        .policies
        .iter()
        .find(|t| t.name == "linear_feedback")
        .unwrap()
        .build(&params)
        .unwrap();
    use kle3_core::EquilibriumPolicy;
    for x in [
        kle3_core::Vector::from_vec(vec![0.1, 0.9, 0.05, -0.1, 0.2, 0.0]),
        kle3_core::Vector::from_vec(vec![2.0, -1.0, 0.5, 1.0, 0.0, 0.3]),
    ] {
        let (mut a, mut b) = (kle3_core::Vector::zeros(2), kle3_core::Vector::zeros(2));
        pol.control(&x, &mut a);
        lqr.control(&x, &mut b);
        assert!((&a - &b).amax() < 1e-12, "{a} vs {b}");
        let (mut ja, mut jb) = (
            kle3_core::Matrix::zeros(2, 6),
            kle3_core::Matrix::zeros(2, 6),
        );
        pol.jacobian(&x, &mut ja);
        lqr.jacobian(&x, &mut jb);
        assert!((&ja - &jb).amax() < 1e-12);
        let mut fd = kle3_core::Matrix::zeros(2, 6);
        kle3_core::central_difference(|xx, out| pol.control(xx, out), &x, &mut fd);
        assert!(
            (&ja - &fd).amax() < 1e-6,
            "∂μ/∂x through the plugin boundary"
        );
        let (va, vb) = (
            pol.lyapunov().unwrap().value(&x),
            lqr.lyapunov().unwrap().value(&x),
        );
        assert!((va - vb).abs() < 1e-10 * vb.abs().max(1.0));
        let (mut ga, mut gb) = (kle3_core::Vector::zeros(6), kle3_core::Vector::zeros(6));
        pol.lyapunov().unwrap().gradient(&x, &mut ga);
        lqr.lyapunov().unwrap().gradient(&x, &mut gb);
        assert!((&ga - &gb).amax() < 1e-10 * gb.amax().max(1.0));
    }
    let e = p.policies[0].build(&serde_json::json!({"k": [[1.0]], "x0": [0.0, 0.0], "u0": [0.0], "lower": [0.0], "upper": [1.0]})).err().unwrap();
    assert!(
        e.to_string().contains("k: expected 1 rows of 2 numbers"),
        "{e}"
    );
}

#[test]
fn a_plugin_learner_learns_the_shape_and_writes_its_dataset() {
    build_plugins();
    let (text, exp) = fisher_experiment("12.0");
    assert_eq!(exp.plugins()[0].learners[0].name, "fourier_regression");
    let report = exp.run(Some(1), Some(0)).unwrap();
    let t = &report.trials[0];
    let (e, lqr) = (&t.kl_e3, &t.baselines[0].1);
    let (re, rl) = (
        e.summary["rmse"].as_f64().unwrap(),
        lqr.summary["rmse"].as_f64().unwrap(),
    );
    // 12 s: the data covers the rail after about 10 s (with this seed RMSE 0.30 at 8 s, 4e-4 at
    // 10 s, 1e-3 at 12 s); LQR alone sees only the middle and the Fourier fit extrapolates
    // (RMSE 2–6).
    assert!(
        re < 0.15 && re < rl,
        "RMSE {re} (KL-E3) vs {rl} (LQR alone)"
    );
    assert_eq!(e.summary["learner_errors"], 0);
    // The parametric learner keeps every observation: one dataset row per step.
    let out = std::env::temp_dir().join(format!("kle3-fourier-{}", std::process::id()));
    exp.write_outputs(&report, &out).unwrap();
    let csv = std::fs::read_to_string(out.join("dataset.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "id,cart_slider,y0,delta,kept,replaced_by"
    );
    assert_eq!(lines.count(), e.records.len());
    assert_eq!(
        e.summary["dataset_size"].as_u64().unwrap() as usize,
        e.records.len()
    );
    let shape = std::fs::read_to_string(out.join("shape.svg")).unwrap();
    assert!(shape.contains("true shape"));
    std::fs::remove_dir_all(&out).ok();

    // Its dimensions are checked against [learner] inputs.
    let refused = |bad: &str| {
        Experiment::from_file(
            ExperimentFile::parse(bad, &root().join("examples/cdp_fisher_short.toml")).unwrap(),
        )
        .err()
        .unwrap()
        .to_string()
    };
    let msg = refused(&text.replace(
        "inputs = [\"cart_slider\"]",
        "inputs = [\"cart_slider\", \"cart_slider_dot\"]",
    ));
    assert!(
        msg.contains("[learner] inputs: learner `fourier_regression` takes 1 input(s)"),
        "{msg}"
    );
    // Its own parameter errors reach the user with the section.
    let msg = refused(&text.replace(
        "harmonics = 3\nperiod = 2.4                    #",
        "harmonics = 0\nperiod = 2.4                    #",
    ));
    assert!(
        msg.contains("[learner] plugin `fisher_information` type `fourier_regression`: harmonics = 0: expected 1..=50"),
        "{msg}"
    );
}

#[test]
fn a_panicking_plugin_learner_is_counted_and_the_run_goes_on() {
    build_plugins();
    let p = load_plugin(&plugin_path("kle3_plugin_test_fixtures"), &[]).unwrap();
    let mut l = p.learners[0].build(&serde_json::json!({})).unwrap();
    let v = |x: f64| kle3_core::Vector::from_element(1, x);
    let e = kle3_core::Learner::observe(&mut l, &v(0.1), &v(0.2)).unwrap_err();
    assert!(
        e.to_string()
            .contains("learner (observe) panicked: this learner always panics"),
        "{e}"
    );
    // Wrong lengths are refused on the host side, before the plugin sees them.
    let e = kle3_core::Learner::observe(&mut l, &kle3_core::Vector::zeros(2), &v(0.2)).unwrap_err();
    assert!(e.to_string().contains("expected length 1, got 2"), "{e}");
    assert_eq!(kle3_core::Learner::predict(&l, &v(0.3)).variance[0], 1.0);

    let text = format!(
        "plugins = [\"{}\"]\n{}",
        plugin_path("kle3_plugin_test_fixtures").display(),
        r#"
[world]
type = "point_mass"
dims = 1
accel_limit = 4.0

[policy]
type = "lqr"
q = [10.0, 10.0]
r = [1.0]

[coverage]
domain = [{ name = "x", lower = -1.0, upper = 1.0 }]

[learner]
type = "panicking_learner"
inputs = ["x"]

[measurement]
type = "shape_height"
component = "x"
amplitude = 0.3
wavelength = 1.2

[run]
duration = 0.5
"#
    );
    let exp = Experiment::from_file(
        ExperimentFile::parse(&text, &root().join("examples/panicking.toml")).unwrap(),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let report = exp.run(None, None).unwrap();
    let s = &report.trials[0].kl_e3.summary;
    assert_eq!(
        s["learner_errors"].as_u64().unwrap() as usize,
        report.trials[0].kl_e3.records.len(),
        "every observation failed and was counted"
    );
    assert!(s["learner_first_error"]
        .as_str()
        .unwrap()
        .contains("learner (observe) panicked: this learner always panics"));
    // `kle3 run` says so (it used to print the table alone).
    let cfg = std::env::temp_dir().join(format!(
        "kle3-panicking-learner-{}.toml",
        std::process::id()
    ));
    std::fs::write(&cfg, &text).unwrap();
    let out = cfg.with_extension("out");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_kle3"))
        .args(["run", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    let _ = std::fs::remove_dir_all(&out);
    std::fs::remove_file(&cfg).unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("warning: trial 0, kl_e3: the learner failed on ")
            && err.contains("learner (observe) panicked: this learner always panics"),
        "{err}"
    );
}

#[test]
fn a_plugin_parameter_error_names_the_field_and_a_nan_is_refused_before_json() {
    // `mass = nan` reached the plugin as JSON null ("invalid type: null, expected f64"), and a
    // type error named no field and pointed at the section's header.
    build_plugins();
    let path = root().join("examples/planar_quadrotor_plugin.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let mass_line = text.lines().position(|l| l.starts_with("mass = ")).unwrap() + 1;
    for (value, expect) in [
        ("nan", "[world] mass = NaN: expected a finite number (a plugin's parameters reach it as JSON, which has no NaN or infinity)"),
        ("[1.0, inf]", "[world] mass[1] = inf: expected a finite number"),
        ("\"heavy\"", "`mass`: invalid type: string \"heavy\", expected f64"),
    ] {
        let edited = text.replacen("mass = 0.5", &format!("mass = {value}"), 1);
        let e = match ExperimentFile::parse(&edited, &path).and_then(Experiment::from_file) {
            Ok(_) => panic!("mass = {value} was accepted"),
            Err(e) => e,
        };
        assert!(e.message.contains(expect), "{value}: {e}");
        assert_eq!(e.line, mass_line, "{value}: {e}");
    }
    // A misspelt parameter gets the host's "did you mean", as a built-in type's does.
    let typo = text.replacen("mass = 0.5", "masss = 0.5", 1);
    let e = match ExperimentFile::parse(&typo, &path).and_then(Experiment::from_file) {
        Ok(_) => panic!("masss was accepted"),
        Err(e) => e,
    };
    assert!(
        e.message.contains("unknown field `masss`")
            && e.message.ends_with("(did you mean `mass`?)"),
        "{e}"
    );
    assert_eq!(e.line, mass_line, "{e}");
}

#[test]
fn a_plugin_listed_twice_is_named_as_such_not_as_colliding_with_itself() {
    // It was refused as "type `planar_quadrotor` collides with plugin `planar_quadrotor`;
    // rename it". By name twice, and by its path twice.
    build_plugins();
    let path = root().join("examples/planar_quadrotor_plugin.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let lib = format!(
        "{:?}",
        plugin_path("kle3_plugin_planar_quadrotor")
            .display()
            .to_string()
    );
    for entry in ["\"kle3_plugin_planar_quadrotor\"", lib.as_str()] {
        let twice = text.replacen(
            "plugins = [\"kle3_plugin_planar_quadrotor\"]",
            &format!("plugins = [{entry}, {entry}]"),
            1,
        );
        assert_ne!(twice, text);
        let e = match ExperimentFile::parse(&twice, &path).and_then(Experiment::from_file) {
            Ok(_) => panic!("a plugin listed twice was accepted"),
            Err(e) => e,
        };
        assert!(
            e.message.contains("are the same library")
                && e.message.contains("expected each plugin once"),
            "{entry}: {e}"
        );
    }
}
