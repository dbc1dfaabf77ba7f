//! Experiment files: every shipped config validates and runs, producing every output; malformed
//! configs give the expected message with its location.

use std::path::{Path, PathBuf};
use std::process::Command;

mod common;

use kle3::experiment::{Experiment, ExperimentFile};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn every_shipped_config_validates_and_runs_with_every_output() {
    common::build_plugins();
    let mut n = 0;
    for entry in std::fs::read_dir(root().join("examples")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        n += 1;
        let mut exp = Experiment::load(&path).unwrap_or_else(|e| panic!("{e}"));
        // A shortened version of each (the full runs are what `kle3 run` does).
        exp.run.duration = exp.run.duration.min(2.0);
        let out = std::env::temp_dir().join(format!(
            "kle3-exp-{}-{}",
            std::process::id(),
            path.file_stem().unwrap().to_string_lossy()
        ));
        let report = exp
            .run(Some(1), Some(1))
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        exp.write_outputs(&report, &out).unwrap();
        let baseline_files: Vec<String> = report.trials[0]
            .baselines
            .iter()
            .map(|(l, _)| format!("baseline_{l}.csv"))
            .collect();
        assert!(
            !baseline_files.is_empty(),
            "{}: no baseline",
            path.display()
        );
        for f in [
            "config.toml",
            "trajectory.csv",
            "dataset.csv",
            "summary.json",
        ]
        .into_iter()
        .chain(baseline_files.iter().map(String::as_str))
        {
            assert!(out.join(f).exists(), "{}: {f} missing", path.display());
        }
        for svg in [
            "states.svg",
            "lyapunov.svg",
            "mig_lambda.svg",
            "coverage.svg",
            "comparison.svg",
        ] {
            let text = std::fs::read_to_string(out.join(svg)).unwrap_or_else(|_| panic!("{svg}"));
            assert!(text.starts_with("<svg"), "{svg}");
        }
        let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
        let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
        assert_eq!(header[0], "t");
        assert!(
            header.ends_with(&[
                "mode",
                "V",
                "MIG",
                "tau",
                "lambda",
                "beta",
                "bound",
                "min_delta"
            ]),
            "{header:?}"
        );
        let width = header.len();
        assert!(
            csv.lines().skip(1).all(|l| l.split(',').count() == width),
            "ragged CSV"
        );
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(s["trials"].as_array().unwrap().len(), 1);
        assert_eq!(s["trials"][0]["kl_e3"]["mode"], "kl_e3");
        let baselines = s["trials"][0]["baselines"].as_object().unwrap();
        assert_eq!(baselines.len(), report.trials[0].baselines.len());
        for (label, b) in baselines {
            assert_eq!(b["mode"], label.as_str());
            assert!(b["steps"].as_u64().unwrap() > 0);
            for m in [
                "kl_divergence",
                "ergodic_metric",
                "visited_fraction",
                "time_outside_domain",
            ] {
                assert!(s["aggregate"][label][m]["mean"].is_number(), "{m}");
            }
        }
        assert!(s["aggregate"]["kl_e3"]["mean_effort"]["mean"].is_number());
        assert!(s["trials"][0]["kl_e3"]["bound_held_on_world"].is_boolean());
        assert!(s["trials"][0]["kl_e3"]["worst_rise_over_bound_on_world"].is_number());
        if std::fs::read_to_string(&path)
            .unwrap()
            .contains("shape_height")
        {
            let svg = std::fs::read_to_string(out.join("shape.svg"))
                .expect("shape.svg for a shape measurement");
            assert!(svg.contains("GP mean") && svg.contains("true shape"));
            for (l, _) in &report.trials[0].baselines {
                assert!(out.join(format!("shape_{l}.svg")).exists(), "shape_{l}.svg");
            }
        }
        std::fs::remove_dir_all(&out).ok();
    }
    assert!(n >= 4, "shipped configs: {n}");
}

#[test]
fn point_coverage_beats_its_baseline_and_trials_are_deterministic() {
    let exp = Experiment::load(&root().join("examples/point_coverage.toml")).unwrap();
    let a = exp.run(Some(2), Some(5)).unwrap();
    let b = exp.run(Some(2), Some(5)).unwrap();
    for k in 0..2 {
        let (e, base) = (&a.trials[k].kl_e3, &a.trials[k].baselines[0].1);
        // Seeds 0–14: KL-E3's ergodic metric 0.0034–0.0078 and KL(p‖q) 0.19–0.28 against
        // 0.27 and 9.5 for the LQR that stays at the origin.
        let m = |r: &kle3::experiment::RunResult, k: &str| r.summary[k].as_f64().unwrap();
        assert!(m(e, "ergodic_metric") < 0.1 * m(base, "ergodic_metric"));
        assert!(m(e, "kl_divergence") < 0.2 * m(base, "kl_divergence"));
        assert!(m(e, "visited_fraction") > m(base, "visited_fraction") + 0.05);
        assert_eq!(
            e.records.last().unwrap().x,
            b.trials[k].kl_e3.records.last().unwrap().x,
            "same seed, same run"
        );
    }
}

#[test]
fn state_columns_use_the_urdf_joint_names() {
    // The shipped experiment's world is the URDF robot: q columns are joint names, q̇ `<joint>_dot`.
    let mut exp = Experiment::load(&root().join("examples/cart_double_pendulum.toml")).unwrap();
    exp.run.duration = 0.5;
    let report = exp.run(None, None).unwrap();
    let out = std::env::temp_dir().join(format!("kle3-urdf-{}", std::process::id()));
    exp.write_outputs(&report, &out).unwrap();
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    assert!(csv.starts_with("t,cart_slider,pole1_hinge,pole2_hinge,cart_slider_dot,pole1_hinge_dot,pole2_hinge_dot,cart_slider_effort,mode"), "{}", csv.lines().next().unwrap());
    std::fs::remove_dir_all(&out).ok();
}

fn err(text: &str) -> String {
    let p = root().join("examples/bad.toml");
    match ExperimentFile::parse(text, &p).and_then(Experiment::from_file) {
        Ok(_) => panic!("must be refused:\n{text}"),
        Err(e) => e.to_string(),
    }
}

const GOOD: &str = r#"
[world]
type = "point_mass"
dims = 2
accel_limit = 4.0

[policy]
type = "lqr"
q = [10.0, 10.0, 10.0, 10.0]
r = [1.0, 1.0]

[coverage]
domain = [{ name = "x", lower = -1.0, upper = 1.0 }]
sigma = [0.02]

[run]
duration = 1.0
"#;

#[test]
fn the_reference_config_is_valid() {
    let p = root().join("examples/bad.toml");
    Experiment::from_file(ExperimentFile::parse(GOOD, &p).unwrap()).unwrap();
}

fn located(msg: &str, line: usize) {
    let prefix = format!("{}:{line}:", root().join("examples/bad.toml").display());
    assert!(
        msg.starts_with(&prefix),
        "expected location {prefix} in: {msg}"
    );
}

#[test]
fn malformed_configs_name_file_line_field_and_expectation() {
    // 1. bad TOML
    let e = err("[world\ntype = 1");
    assert!(e.contains("bad.toml:1:"), "{e}");
    // 2. misspelt key in a role
    let e = err(&GOOD.replace("accel_limit", "accel_limt"));
    located(&e, 5);
    assert!(
        e.contains("[world] type \"point_mass\": unknown field `accel_limt`")
            && e.contains("did you mean `accel_limit`?"),
        "{e}"
    );
    // 3. unknown type
    let e = err(&GOOD.replace("type = \"point_mass\"", "type = \"pointmass\""));
    assert!(
        e.contains("[world] type = \"pointmass\": unknown type (did you mean `point_mass`?)"),
        "{e}"
    );
    // 4. wrong vector length
    let e = err(&GOOD.replace("q = [10.0, 10.0, 10.0, 10.0]", "q = [10.0, 10.0]"));
    located(&e, 9);
    assert!(e.contains("[policy] q: 2 numbers given, expected 4"), "{e}");
    // 5. a non-positive entry of a diagonal that must be positive definite, named and located
    // (it was "controller: Σ (coverage sigma) is not positive definite" at the section)
    let e = err(&GOOD.replace("sigma = [0.02]", "sigma = [-0.02]"));
    located(&e, 14);
    assert!(
        e.contains("[coverage] sigma[0] = -0.02: expected a finite value > 0"),
        "{e}"
    );
    // 6. missing URDF
    let e = err(&GOOD.replace(
        "type = \"point_mass\"\ndims = 2\naccel_limit = 4.0",
        "type = \"urdf\"\nfile = \"no_such.urdf\"",
    ));
    assert!(e.contains("no_such.urdf: cannot read"), "{e}");
    // 7. unknown section
    let e = err(&format!("{GOOD}\n[explre]\nseed = 1\n"));
    assert!(
        e.contains("unknown section `[explre]` (did you mean `[explore]`?)"),
        "{e}"
    );
    // 8. unknown domain component
    let e = err(&GOOD.replace("name = \"x\"", "name = \"xx\""));
    assert!(
        e.contains("[coverage] domain: search domain: `xx` is not a state or control")
            && e.contains("did you mean `x`?"),
        "{e}"
    );
    // 9. missing [world]
    let e = err(&GOOD.replace(
        "[world]\ntype = \"point_mass\"\ndims = 2\naccel_limit = 4.0",
        "",
    ));
    assert!(e.contains("missing [world]"), "{e}");
    // 10. a setting out of range
    let e = err(&format!("{GOOD}\n[explore]\nomega = 2.0\n"));
    assert!(
        e.contains("[explore] setting `omega` = 2: expected a value in (0, 1)"),
        "{e}"
    );
    // 11. misspelt explore setting
    let e = err(&format!("{GOOD}\n[explore]\nkl_wieght = 2.0\n"));
    assert!(
        e.contains("unknown field `kl_wieght`") && e.contains("did you mean `kl_weight`?"),
        "{e}"
    );
    // 12. learner input that does not exist
    let e = err(&format!("{GOOD}\n[learner]\ntype = \"sparse_gp\"\ninputs = [\"z\"]\nlengthscales = [0.2]\nsignal_variance = 1.0\nnoise_variance = 1e-3\nbudget = 10\n"));
    assert!(
        e.contains("[learner] inputs: `z` is not a state or control of the world"),
        "{e}"
    );
    // 13. a learner without a measurement
    let e = err(&format!("{GOOD}\n[learner]\ntype = \"sparse_gp\"\ninputs = [\"x\"]\nlengthscales = [0.2]\nsignal_variance = 1.0\nnoise_variance = 1e-3\nbudget = 10\n"));
    assert!(e.contains("[learner] and [measurement] go together"), "{e}");
    // 14. the paper's zero cart weight: the LQR error reaches the user with its location
    let e = err(&GOOD.replace(
        "q = [10.0, 10.0, 10.0, 10.0]",
        "q = [0.0, 10.0, 10.0, 10.0]",
    ));
    assert!(
        e.contains("[policy] lqr: no stabilising LQR solution"),
        "{e}"
    );
}

#[test]
fn cli_run_validate_and_list() {
    let bin = env!("CARGO_BIN_EXE_kle3");
    let out = Command::new(bin)
        .args(["validate"])
        .arg(root().join("examples/point_coverage.toml"))
        .output()
        .unwrap();
    assert!(out.status.success() && String::from_utf8_lossy(&out.stdout).contains("valid"));
    let out = Command::new(bin).arg("list").output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    for t in [
        "point_mass",
        "urdf",
        "lqr",
        "linear_independence",
        "sparse_gp",
        "shape_height",
        "noise",
    ] {
        assert!(text.contains(t), "list lacks {t}");
    }
    let dir = std::env::temp_dir().join(format!("kle3-cli-run-{}", std::process::id()));
    let out = Command::new(bin)
        .args(["run"])
        .arg(root().join("examples/point_coverage.toml"))
        .args(["--trials", "2", "--seed", "1", "--out"])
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
    assert_eq!(s["trials"].as_array().unwrap().len(), 2);
    std::fs::remove_dir_all(&dir).ok();
    let out = Command::new(bin)
        .args(["run", "no/such.toml"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no/such.toml:1:1: cannot read"));
    let _ = Path::new(".");
}

#[test]
fn bench_reports_median_p90_and_the_real_time_factor() {
    let out = Command::new(env!("CARGO_BIN_EXE_kle3"))
        .args(["bench"])
        .arg(root().join("examples/point_coverage.toml"))
        .args(["--cycles", "50", "--json"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["cycles"], 50);
    let (med, p90) = (
        v["median_us"].as_f64().unwrap(),
        v["p90_us"].as_f64().unwrap(),
    );
    assert!(med > 0.0 && p90 >= med);
    // point_coverage.toml: dt = 0.02 s, T = 0.6 s.
    assert_eq!(v["control_period_us"].as_f64().unwrap(), 20_000.0);
    assert_eq!(v["horizon_steps"], 30);
    let factor = v["realtime_factor"].as_f64().unwrap();
    assert!((factor - 20_000.0 / med).abs() < 1e-9 * factor);
}

#[test]
fn ctrl_c_leaves_flushed_valid_outputs() {
    let dir = std::env::temp_dir().join(format!("kle3-int-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("long.toml");
    let text = std::fs::read_to_string(root().join("examples/point_coverage.toml"))
        .unwrap()
        .replace("duration = 40.0", "duration = 100000.0");
    std::fs::write(&cfg, text).unwrap();
    let out = dir.join("out");
    let mut child = Command::new(env!("CARGO_BIN_EXE_kle3"))
        .arg("run")
        .arg(&cfg)
        .arg("--out")
        .arg(&out)
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let code = child.wait().unwrap();
    assert!(
        code.success(),
        "the run ends normally after Ctrl-C: {code:?}"
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["trials"][0]["kl_e3"]["interrupted"], true);
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let width = csv.lines().next().unwrap().split(',').count();
    assert!(
        csv.lines().count() > 10 && csv.lines().all(|l| l.split(',').count() == width),
        "complete rows only"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn shape_estimation_beats_lqr_alone_and_matched_noise_while_staying_upright() {
    // The paper's first experiment, whole (20 s; about 3 s of wall time in the test profile): the GP's shape RMSE and the covered
    // fraction of the rail are better with KL-E3 than with LQR alone and than with LQR plus
    // noise of the same mean control effort; the links stay upright; V's rise in each window
    // stays within the certified βλ. βλ is certified on the planning model (the linearisation at
    // upright); the world is the nonlinear URDF pendulum (links up to 0.070 rad), on which the
    // rise may exceed βλ by the model error: over 10 seeds of the full run by at most 2.5e-4 (V
    // units) while the largest βλ is ≈ 89 — asserted here as ≤ 1e-3 of the trial's largest βλ.
    // (On the model itself the bound is exact: tests/explore_lyapunov.rs.)
    let text = std::fs::read_to_string(root().join("examples/cart_double_pendulum.toml"))
        .unwrap()
        .replace("trials = 1", "trials = 2");
    let exp = Experiment::from_file(
        ExperimentFile::parse(&text, &root().join("examples/cdp_two_trials.toml")).unwrap(),
    )
    .unwrap();
    let report = exp.run(Some(2), Some(0)).unwrap();
    for (k, t) in report.trials.iter().enumerate() {
        let e = &t.kl_e3;
        let labels: Vec<&str> = t.baselines.iter().map(|(l, _)| l.as_str()).collect();
        assert_eq!(labels, ["policy_only", "matched_noise"]);
        for (label, b) in &t.baselines {
            let (ce, cb) = (
                e.summary["visited_fraction"].as_f64().unwrap(),
                b.summary["visited_fraction"].as_f64().unwrap(),
            );
            let (ke, kb) = (
                e.summary["kl_divergence"].as_f64().unwrap(),
                b.summary["kl_divergence"].as_f64().unwrap(),
            );
            let (re, rb) = (
                e.summary["rmse"].as_f64().unwrap(),
                b.summary["rmse"].as_f64().unwrap(),
            );
            eprintln!("trial {k} vs {label}: visited {ce:.3} vs {cb:.3}, KL {ke:.3} vs {kb:.3}, RMSE {re:.4} vs {rb:.4}");
            // Full run, 10 seeds: coverage 1.0 vs 0.72, RMSE 0.005–0.056 vs ≈ 0.17 (with the
            // Cholesky-factor GP; 0.004–0.031 with the explicit inverse before it).
            // 10 seeds: visited 0.86–0.99 vs 0.13, KL(p‖q) 0.05–0.12 vs 0.75.
            assert!(ce > 0.6 && ce > cb + 0.3, "visited {ce} vs {label} {cb}");
            assert!(ke < 0.5 * kb, "KL {ke} vs {label} {kb}");
            // Asserted with a margin: a CPU without FMA rounds the kernels differently and the
            // closed loop amplifies it into other runs (the AVX2 and AVX-512 kernels perform the
            // same operations).
            assert!(re < 0.5 * rb, "RMSE {re} vs {label} {rb}");
        }
        // The noise baseline spends the same mean |u| as KL-E3 (within the 1 % it iterates to).
        let m = &t.baselines[1].1.summary["matched"];
        let (target, got) = (
            m["target"][0].as_f64().unwrap(),
            m["achieved"][0].as_f64().unwrap(),
        );
        assert!(
            (got - target).abs() <= 0.01 * target,
            "matched effort {got} vs {target}"
        );
        assert!(target > 1.0, "KL-E3 does spend effort: {target}");
        // Upright at every step: the configured state limits (|θ₁|, |θ₂| ≤ 0.2 rad) held, and
        // the recorded angles agree.
        assert_eq!(e.summary["state_limits_held"], true);
        // On the rail: the cart never left [−1, 1] (state_limits include it; 10 seeds: at most
        // 0.93 m with explore_within ±0.8), and no step outside the search domain.
        assert_eq!(e.summary["time_outside_domain"], 0.0);
        let cart = e.summary["state_range"]["cart_slider"].as_array().unwrap();
        assert!(
            cart.iter().all(|v| v.as_f64().unwrap().abs() <= 1.0),
            "{cart:?}"
        );
        assert!(e.summary["windows_refused_by_limits"].as_u64().unwrap() > 0);
        // Exploration ended at 15 s (stop_after) and the last window by 15.3 s (λ ≤ 0.3 s);
        // afterwards no step explores.
        let stopped = e.summary["exploration_stopped_at"].as_f64().unwrap();
        assert!(
            (15.0..=15.3 + 1e-9).contains(&stopped),
            "stopped at {stopped}"
        );
        assert!(e.summary["last_window_end"].as_f64().unwrap() <= 15.3 + 1e-9);
        assert!(e
            .records
            .iter()
            .filter(|r| r.t > 15.3)
            .all(|r| r.mode == kle3_core::explore::Mode::Equilibrium));
        let max_angle = e
            .records
            .iter()
            .map(|r| r.x[1].abs().max(r.x[2].abs()))
            .fold(0.0, f64::max);
        assert!(max_angle < 0.1, "upright: max |θ| = {max_angle}");
        assert_eq!(e.summary["bound_certified_on"], "[model] linearized");
        // With V_μ predicted by the planning model from the measured states (what the window
        // guard bounds), the rise stays within βλ up to the last step's model error.
        assert_eq!(e.summary["bound_held_with_model_counterfactual"], true);
        let over = e.summary["worst_rise_minus_bound_on_world"]
            .as_f64()
            .unwrap();
        let max_bound = e.summary["max_bound"].as_f64().unwrap();
        assert!(e.summary["windows"].as_u64().unwrap() > 50 && max_bound > 0.1);
        assert!(
            over <= 1e-3 * max_bound,
            "V rise − βλ on the world: {over} (largest βλ {max_bound})"
        );
    }
}

#[test]
fn baselines_are_listed_labelled_and_checked() {
    let two = GOOD.to_string() + "\n[[baseline]]\ntype = \"noise\"\nfraction = 0.1\n\n[[baseline]]\ntype = \"noise\"\nfraction = 0.2\n\n[[baseline]]\ntype = \"matched_noise\"\nmatch = \"perturbation\"\n";
    let exp = Experiment::from_file(
        ExperimentFile::parse(&two, &root().join("examples/bad.toml")).unwrap(),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let report = exp.run(None, None).unwrap();
    let t = &report.trials[0];
    let labels: Vec<&str> = t.baselines.iter().map(|(l, _)| l.as_str()).collect();
    assert_eq!(labels, ["noise", "noise_2", "matched_noise"]);
    // Uniform ±a noise, a = fraction · half the range (4 m/s²) = 0.4, 0.8: mean |u − μ| ≈ a/2.
    let p = |i: usize| t.baselines[i].1.mean_perturbation[0];
    assert!(
        (p(0) - 0.2).abs() < 0.02 && (p(1) - 0.4).abs() < 0.04,
        "{} {}",
        p(0),
        p(1)
    );
    let m = &t.baselines[2].1.summary["matched"];
    assert_eq!(m["quantity"], "mean |u - mu(x)|");
    assert_eq!(m["runs"], 1);
    assert!(
        (m["achieved"][0].as_f64().unwrap() - m["target"][0].as_f64().unwrap()).abs()
            < 0.1 * m["target"][0].as_f64().unwrap(),
        "{m}"
    );
    let e =
        err(&(GOOD.to_string() + "\n[baseline]\ntype = \"matched_noise\"\nmatch = \"efort\"\n"));
    assert!(
        e.contains("[baseline] match = \"efort\": expected \"effort\""),
        "{e}"
    );
    let e = err(&(GOOD.to_string() + "\n[baseline]\ntype = \"policy_only\"\nfraction = 0.1\n"));
    assert!(
        e.contains(
            "[baseline] type \"policy_only\": unknown field `fraction`, there are no fields"
        ),
        "{e}"
    );
    let e = err(&(GOOD.to_string() + "\n[baseline]\ntype = \"noize\"\n"));
    assert!(e.contains("did you mean `noise`?"), "{e}");
    let e = err(&GOOD.replace(
        "duration = 1.0",
        "duration = 1.0\nstate_limits = { xx = 0.1 }",
    ));
    assert!(
        e.contains("[run] state_limits: `xx` is not a state or control")
            && e.contains("did you mean `x`?"),
        "{e}"
    );
    let e = err(&GOOD.replace(
        "duration = 1.0",
        "duration = 1.0\nstate_limits = { x = -0.1 }",
    ));
    assert!(
        e.contains("state_limits: x = -0.1: expected a finite bound > 0 or [lower, upper]"),
        "{e}"
    );
}

#[test]
fn urdf_joint_limits_and_explore_within_enter_the_planning() {
    let text = std::fs::read_to_string(root().join("examples/cart_double_pendulum.toml"))
        .unwrap()
        .replace("duration = 20.0", "duration = 0.2");
    let exp = Experiment::from_file(
        ExperimentFile::parse(&text, &root().join("examples/cdp_limits.toml")).unwrap(),
    )
    .unwrap();
    let report = exp.run(Some(1), Some(0)).unwrap();
    let limits = report.trials[0].kl_e3.summary["limits_in_planning"]
        .as_array()
        .unwrap()
        .clone();
    let has = |state: &str, lo: f64, hi: f64| {
        limits
            .iter()
            .any(|l| l["state"] == state && l["lower"] == lo && l["upper"] == hi)
    };
    // explore_within of the example, and the URDF's rail (<limit lower="-5" upper="5">).
    assert!(has("cart_slider", -0.8, 0.8), "{limits:?}");
    assert!(has("cart_slider", -5.0, 5.0), "{limits:?}");
}

#[test]
fn the_model_certificate_is_checked_with_the_planners_own_integrator() {
    // βλ is certified for the model as the planner integrates it; the window guard predicts
    // with that integrator, and so must the check. Planning on the URDF cart with explicit
    // Euler (the option that makes nonlinear planning real time, README): the rise over the
    // model's Euler counterfactual stays within βλ up to one step's model error. Checked with
    // RK4 instead (as before this test), the same run reported violations.
    let text = std::fs::read_to_string(root().join("examples/cart_double_pendulum.toml"))
        .unwrap()
        .replace("duration = 20.0", "duration = 4.0")
        .replace(
            "[model]\ntype = \"linearized\"",
            "[model]\ntype = \"urdf\"\nfile = \"../robots/urdf/cart_double_pendulum.urdf\"\n\
             config = \"../robots/urdf/cart_double_pendulum.toml\"",
        )
        .replace("[explore]\n", "[explore]\nintegrator = \"euler\"\n");
    assert!(text.contains("integrator = \"euler\"") && text.contains("type = \"urdf\"\nfile"));
    let exp = Experiment::from_file(
        ExperimentFile::parse(&text, &root().join("examples/cdp_euler.toml")).unwrap(),
    )
    .unwrap();
    let report = exp.run(Some(1), Some(0)).unwrap();
    let e = &report.trials[0].kl_e3;
    assert!(
        e.summary["windows"].as_u64().unwrap() > 20,
        "{}",
        e.summary["windows"]
    );
    assert_eq!(e.summary["bound_held_with_model_counterfactual"], true);
}
