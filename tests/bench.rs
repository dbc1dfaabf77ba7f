//! `kle3 bench`'s stage breakdown and its export for the NumPy/JAX peers (tools/bench/).

use std::path::PathBuf;

use kle3::experiment::Experiment;

/// `kle3 bench examples/NAME ARGS…`, run to its end.
fn kle3_bench(name: &str, args: &[&str]) -> std::process::Output {
    let cfg = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("examples")
        .join(name);
    std::process::Command::new(env!("CARGO_BIN_EXE_kle3"))
        .arg("bench")
        .arg(cfg)
        .args(args)
        .output()
        .unwrap()
}

fn example(name: &str) -> Experiment {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("examples")
        .join(name);
    Experiment::load(&path).unwrap()
}

#[test]
fn the_bench_records_every_stage_of_every_planned_cycle() {
    let b = example("cart_double_pendulum.toml")
        .bench_cycles(30)
        .unwrap();
    assert_eq!(b.stages.len(), 30);
    for (i, s) in b.stages.iter().enumerate() {
        for (name, ns) in [
            ("importance", s.importance_ns),
            ("rollout", s.rollout_ns),
            ("rollout_kl", s.rollout_kl_ns),
            ("adjoint", s.adjoint_ns),
            ("adjoint_kl", s.adjoint_kl_ns),
            ("mu_star", s.mu_star_ns),
        ] {
            assert!(ns > 0, "cycle {i}: stage {name} took 0 ns");
        }
        assert!(s.total_ns() >= s.rollout_ns + s.adjoint_ns);
    }
    let (trials, steps, _) = b.trial_medians();
    assert!(
        trials >= 1 && steps >= trials,
        "{trials} trials, {steps} steps"
    );
    for (i, s) in b.stages.iter().enumerate() {
        assert!(
            s.trials_refused_beta + s.trials_refused_limit <= s.trials,
            "cycle {i}: {s:?}"
        );
    }
    // As shipped (λ₀ = 0.3 s, β_max = 300) the cap refuses most trials in their first steps;
    // the means are the per-cycle sums over the cycles.
    let (beta, limit, full) = b.trial_outcome_means();
    let n = b.stages.len() as f64;
    let sum = |f: &dyn Fn(&kle3_core::explore::StageTimes) -> usize| {
        b.stages.iter().map(f).sum::<usize>() as f64 / n
    };
    assert!(beta > 0.0, "{beta}");
    assert_eq!(beta + limit + full, sum(&|s| s.trials));
    let table = b.stage_table();
    for name in [
        "importance",
        "rollout_kl",
        "line_search_kl",
        "model steps",
        "refused by the β cap",
    ] {
        assert!(table.contains(name), "{table}");
    }
    let j = b.json("cart");
    assert!(
        j["stage_medians"]["adjoint_us"].as_f64().unwrap() > 0.0,
        "{j}"
    );
    assert_eq!(j["horizon_steps"], 500);
    assert_eq!(j["line_search_refused_beta_mean"].as_f64(), Some(beta));
}

#[test]
fn the_export_carries_the_linear_cycle_and_names_why_when_it_cannot() {
    let b = example("cart_double_pendulum.toml")
        .bench_cycles(5)
        .unwrap();
    let v = b.linear_cycle.expect("the cart plans on its linearisation");
    assert_eq!(v["model"]["h"], 500);
    assert_eq!(
        v["coverage"]["memory_whitened"].as_array().unwrap().len(),
        100
    );
    assert_eq!(
        v["coverage"]["samples_whitened"].as_array().unwrap().len(),
        20
    );
    // K: the LQR is not saturated at its equilibrium, so the gain is not all zeros.
    let k = v["model"]["k"][0].as_array().unwrap();
    assert!(k.iter().any(|x| x.as_f64().unwrap().abs() > 1.0), "{k:?}");
    assert!(v["kle3"]["j0"].as_f64().unwrap().is_finite());
    // The quadrotor's V has free directions (position, the rotation matrix's redundant
    // entries): outside what the peers implement, and the export says so.
    let q = example("quadrotor_dynamics.toml").bench_cycles(3).unwrap();
    let why = q.linear_cycle.expect_err("the quadrotor's V is singular");
    assert!(why.contains("Hessian is singular"), "{why}");
}

#[test]
fn the_bench_measures_the_planning_rollout_against_the_models_own_step() {
    // As shipped (RK4 at dt on the linearisation, planned through its exact affine step) the
    // two rollouts agree to rounding.
    let e = example("cart_double_pendulum.toml");
    let report = e.bench_cycles(2).unwrap();
    assert_eq!(report.planning, "rk4, 1 substep per 0.002 s step");
    // explore.threads = 2 as shipped, at most the cores; said in the line when above 1.
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    assert_eq!(report.threads, 2.min(cores));
    assert_eq!(
        report.line("cart").contains("; 2 line-search threads)"),
        cores >= 2
    );
    let err = report.plan_step_error.unwrap();
    for (name, abs, scale) in &err {
        assert!(*abs <= 1e-9 * scale, "as shipped, {name}: {abs} of {scale}");
    }
    // With the closed loop's powers: said in the line, and the same rollout to rounding.
    let mut e = example("cart_double_pendulum.toml");
    e.explore.closed_loop = true;
    let report = e.bench_cycles(2).unwrap();
    assert_eq!(
        report.planning,
        "rk4, 1 substep per 0.002 s step, closed-loop powers"
    );
    for (name, abs, scale) in &report.plan_step_error.unwrap() {
        assert!(
            *abs <= 1e-9 * scale,
            "closed loop, {name}: {abs} of {scale}"
        );
    }
    for (integrator, plan_dt) in [
        (kle3_core::Integrator::Euler, None),
        (kle3_core::Integrator::Rk4, Some(0.004)),
    ] {
        let mut e = example("cart_double_pendulum.toml");
        e.explore.integrator = integrator;
        e.explore.plan_dt = plan_dt;
        let err = e.bench_cycles(2).unwrap().plan_step_error.unwrap();
        assert_eq!(err.len(), 6, "{integrator:?}");
        // The two rollouts differ (the reference taken from the planner itself would give 0).
        for (name, abs, scale) in &err {
            assert!(
                abs.is_finite() && *abs > 0.0,
                "{integrator:?} {name}: {abs}"
            );
            assert!(*scale > 0.0, "{integrator:?} {name}: {scale}");
            // Euler at the control period: 1.1–1.7 % of the motion on every state here (and on
            // the URDF model, README); 10 % fails a wrong step or reference.
            if integrator == kle3_core::Integrator::Euler {
                assert!(*abs < 0.1 * scale, "Euler {name}: {abs} of {scale}");
            }
        }
        eprintln!("{integrator:?} {plan_dt:?}: {err:?}");
    }
}

#[test]
fn bench_against_times_both_sides_in_alternating_blocks_and_compares_their_plans() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples/cart_double_pendulum.toml");
    let a = Experiment::load(&path).unwrap();
    let b = Experiment::load_with(&path, &["explore.closed_loop=true".into()]).unwrap();
    let c = a.bench_against(&b, 45, 10).unwrap();
    // 45 cycles each: blocks of 10, 10, 10, 10, 5.
    assert_eq!((c.a.times_us.len(), c.b.times_us.len()), (45, 45));
    assert_eq!((c.a.stages.len(), c.b.stages.len()), (45, 45));
    assert_eq!(c.block_ratios.len(), 5);
    assert!(c.block_ratios.iter().all(|r| r.is_finite() && *r > 0.0));
    assert_eq!(c.compared, 45);
    assert!(c.a.planning.ends_with("step") && c.b.planning.ends_with("closed-loop powers"));
    assert_eq!((c.a.cycles_that_planned, c.b.cycles_that_planned), (45, 45));
    // A against itself: the same plan in every cycle (the planner is deterministic).
    let same = a.bench_against(&a, 12, 4).unwrap();
    assert_eq!((same.same_plan, same.compared), (12, 12));
    let table = c.table("cart", &["explore.closed_loop=true".into()]);
    for want in [
        "whole cycle",
        "line_search_kl",
        "B = with explore.closed_loop=true",
        "of 45 cycles",
    ] {
        assert!(table.contains(want), "{want}: {table}");
    }
    let j = c.json("cart", &["explore.closed_loop=true".into()]);
    assert_eq!(j["compared"], 45);
    assert!(j["b"]["stage_medians"]["adjoint_us"].as_f64().unwrap() > 0.0);
    // The quantiles of the per-block ratios: median, 10th and 90th percentiles.
    let mut q = c.clone();
    q.block_ratios = (1..=11).rev().map(f64::from).collect();
    assert_eq!(q.ratio_quantiles(), (6.0, 2.0, 10.0));
}

#[test]
fn bench_against_names_a_bad_value_and_refuses_export() {
    let run = |args: &[&str]| kle3_bench("point_coverage.toml", args);
    let out = run(&["--cycles", "4", "--against", "explore.closed_loop=maybe"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("closed_loop"), "{err}");
    let out = run(&["--cycles", "4", "--against", "explre.horizon=1"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("--against explre.horizon=1: unknown section"),
        "{err}"
    );
    let out = run(&[
        "--cycles",
        "4",
        "--against",
        "explore.closed_loop=true",
        "--export",
        "x.json",
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot be combined with --against"));
    let out = run(&[
        "--cycles",
        "6",
        "--block",
        "2",
        "--against",
        "explore.closed_loop=true",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        (v["block"].as_u64(), v["compared"].as_u64()),
        (Some(2), Some(6))
    );
    assert_eq!(v["a"]["cycles"], 6);
}

#[test]
fn bench_trace_writes_every_timed_cycle_in_order_and_refuses_against() {
    let dir = std::env::temp_dir().join(format!("kle3-trace-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let trace = dir.join("trace.csv");
    let path = trace.to_str().unwrap();
    let cart = "cart_double_pendulum.toml";
    let out = kle3_bench(cart, &["--cycles", "25", "--json", "--trace", path]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let (header, rows) = kle3::experiment::csv::read_csv(&trace).unwrap();
    assert_eq!(header[..2], ["cycle", "wall_us"]);
    assert_eq!(header.len(), 16, "{header:?}");
    assert_eq!(rows.len(), 25);
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(r[0], i as f64);
        assert!(r.iter().all(|v| v.is_finite()), "row {i}: {r:?}");
        // The stages are timed inside the cycle's wall time (3 decimals in the file).
        let stages: f64 = r[2..10].iter().sum();
        assert!(
            stages <= r[1] + 0.01,
            "row {i}: stages {stages} µs, wall {}",
            r[1]
        );
        assert!(
            r[col("rollout_us")] > 0.0 && r[col("trials")] >= 1.0,
            "row {i}: {r:?}"
        );
        assert!(
            r[col("trials_refused_beta")] + r[col("trials_refused_limit")] <= r[col("trials")],
            "row {i}: {r:?}"
        );
    }
    // The rows are the cycles the report's median is taken over.
    let mut wall: Vec<f64> = rows.iter().map(|r| r[1]).collect();
    wall.sort_by(f64::total_cmp);
    let median = j["median_us"].as_f64().unwrap();
    assert!(
        (wall[12] - median).abs() < 1e-3,
        "{} against {median}",
        wall[12]
    );
    let out = kle3_bench(
        cart,
        &[
            "--cycles",
            "4",
            "--against",
            "explore.threads=1",
            "--trace",
            path,
        ],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("--trace times one experiment"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
