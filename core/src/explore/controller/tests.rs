//! Unit tests of the controller that reach into its internals (trial rollouts, reuse).

use super::*;
use crate::explore::rollout::ClosedLoop;
use crate::linalg::diag;
use crate::{Bounds, Dims, LinearPlant, LqrPolicy, QuadraticCost};

/// A planar double integrator under LQR with a β_max, its memory filled, one cycle begun.
fn controller() -> (Kle3Controller, Vector) {
    controller_on(&[("px", -1.0, 1.0), ("py", -1.0, 1.0)])
}

/// [`controller`] over the search domain `spec` (state and control names of px, py, vx, vy,
/// ax, ay).
fn controller_on(spec: &[(&str, f64, f64)]) -> (Kle3Controller, Vector) {
    controller_with(spec, 1)
}

/// [`controller_on`] with `threads` line-search threads.
fn controller_with(spec: &[(&str, f64, f64)], threads: usize) -> (Kle3Controller, Vector) {
    let settings = Kle3Settings {
        dt: 0.02,
        horizon: 0.5,
        kl_weight: 20.0,
        beta_max: Some(1.0),
        threads,
        ..Default::default()
    };
    controller_of(double_integrator(), spec, settings)
}

/// The planar double integrator x = (px, py, vx, vy), u = (ax, ay), |u| ≤ 4.
fn double_integrator() -> LinearPlant {
    let mut a = Matrix::zeros(4, 4);
    a[(0, 2)] = 1.0;
    a[(1, 3)] = 1.0;
    let b = Matrix::from_row_slice(4, 2, &[0., 0., 0., 0., 1., 0., 0., 1.]);
    LinearPlant::new(a, b)
        .unwrap()
        .with_dims(Dims::named(["px", "py", "vx", "vy"], ["ax", "ay"]))
        .unwrap()
        .with_bounds(Bounds::symmetric(2, 4.0).unwrap())
        .unwrap()
}

/// [`double_integrator`] bent by a position-dependent force and gain, so that its Jacobians vary
/// with the state (the adjoint evaluates them at every stage): v̇x = ax(1 + 0.3 cos py) −
/// 0.5 sin px, v̇y = ay − 0.5 sin py cos px.
struct Bent(LinearPlant);

impl Plant for Bent {
    fn dims(&self) -> &Dims {
        self.0.dims()
    }
    fn control_bounds(&self) -> &Bounds {
        self.0.control_bounds()
    }
    fn dynamics(&self, x: &Vector, u: &Vector, xdot: &mut Vector) {
        let (px, py) = (x[0], x[1]);
        xdot[0] = x[2];
        xdot[1] = x[3];
        xdot[2] = u[0] * (1.0 + 0.3 * py.cos()) - 0.5 * px.sin();
        xdot[3] = u[1] - 0.5 * py.sin() * px.cos();
    }
    fn jacobians(&self, x: &Vector, u: &Vector, fx: &mut Matrix, fu: &mut Matrix) {
        let (px, py) = (x[0], x[1]);
        fx.fill(0.0);
        fx[(0, 2)] = 1.0;
        fx[(1, 3)] = 1.0;
        fx[(2, 0)] = -0.5 * px.cos();
        fx[(2, 1)] = -0.3 * u[0] * py.sin();
        fx[(3, 0)] = 0.5 * py.sin() * px.sin();
        fx[(3, 1)] = -0.5 * py.cos() * px.cos();
        fu.fill(0.0);
        fu[(2, 0)] = 1.0 + 0.3 * py.cos();
        fu[(3, 1)] = 1.0;
    }
}

#[test]
fn the_bent_test_plants_jacobians_match_central_differences() {
    let plant = Bent(double_integrator());
    let (x, u) = (
        Vector::from_vec(vec![0.3, -0.7, 0.2, 0.1]),
        Vector::from_vec(vec![1.5, -0.4]),
    );
    let (mut fx, mut fu) = (Matrix::zeros(4, 4), Matrix::zeros(4, 2));
    let (mut fx_fd, mut fu_fd) = (Matrix::zeros(4, 4), Matrix::zeros(4, 2));
    plant.jacobians(&x, &u, &mut fx, &mut fu);
    crate::central_difference_jacobians(&plant, &x, &u, &mut fx_fd, &mut fu_fd);
    assert!((&fx - &fx_fd).amax() < 1e-8 && (&fu - &fu_fd).amax() < 1e-8);
}

/// A controller planning on `plant` (under LQR about the origin) over the search domain `spec`,
/// its memory filled, one cycle begun.
fn controller_of(
    plant: impl Plant + 'static,
    spec: &[(&str, f64, f64)],
    settings: Kle3Settings,
) -> (Kle3Controller, Vector) {
    let (x0, u0) = (Vector::zeros(4), Vector::zeros(2));
    let policy = LqrPolicy::about(
        &plant,
        &x0,
        &u0,
        &Matrix::identity(4, 4),
        &Matrix::identity(2, 2),
    )
    .unwrap();
    let cost = QuadraticCost::new(
        Matrix::identity(4, 4) * 0.1,
        Matrix::zeros(2, 2),
        Matrix::zeros(4, 4),
        x0.clone(),
        u0.clone(),
    )
    .unwrap();
    let domain = SearchDomain::new(plant.dims(), spec).unwrap();
    let sigma = diag(&vec![0.02; spec.len()]);
    let mut ctl = Kle3Controller::new(
        Box::new(plant),
        Box::new(policy),
        Box::new(cost),
        domain,
        &sigma,
        &diag(&[0.05, 0.05]),
        settings,
    )
    .unwrap();
    let x = Vector::from_vec(vec![0.1, -0.2, 0.3, 0.0]);
    for i in 0..20 {
        ctl.remember(&(&x * (i as f64 / 20.0)), &u0);
    }
    let mut imp = |s: &[Vector], out: &mut [f64]| {
        for (o, si) in out.iter_mut().zip(s) {
            *o = (-((si[0] - 0.5).powi(2) + (si[1] - 0.5).powi(2)) / 0.05).exp();
        }
    };
    ctl.begin_cycle(&mut imp).unwrap();
    (ctl, x)
}

#[test]
fn adjoint_jacobians_on_worker_threads_give_the_one_thread_cycles_and_costates_bit_for_bit() {
    // A model whose Jacobians vary (the adjoint evaluates them at every stage point): 30 cycles
    // with 1, 2, 3 and 8 threads, RK4 with one and three substeps and explicit Euler with two;
    // every diagnostic and every ρ_k identical bit for bit. `patient`: a worker's chunk is
    // waited for, never taken back (else the caller takes back a chunk not started yet).
    use crate::integrate::Integrator;
    for (integrator, substeps) in [
        (Integrator::Rk4, 1),
        (Integrator::Rk4, 3),
        (Integrator::Euler, 2),
    ] {
        let run = |threads: usize, patient: bool| {
            let settings = Kle3Settings {
                dt: 0.02,
                horizon: 0.5,
                kl_weight: 20.0,
                beta_max: Some(1.0),
                integrator,
                substeps: Some(substeps),
                threads,
                ..Default::default()
            };
            let spec = [("px", -1.0, 1.0), ("py", -1.0, 1.0)];
            let (mut ctl, x) = controller_of(Bent(double_integrator()), &spec, settings);
            ctl.set_threads_unclamped(threads);
            ctl.patient_workers = patient;
            let mut imp = |s: &[Vector], out: &mut [f64]| {
                for (o, si) in out.iter_mut().zip(s) {
                    *o = (-((si[0] - 0.5).powi(2) + (si[1] - 0.5).powi(2)) / 0.05).exp();
                }
            };
            let (mut out, mut on_workers, mut windows) = (Vec::new(), 0, 0);
            for i in 0..30 {
                let xi = &x * (1.0 + 0.05 * i as f64);
                let d = ctl.plan(10.0 * i as f64, &xi, &mut imp).unwrap().clone();
                on_workers += ctl.stage_times().worker_jacobian_steps;
                windows += usize::from(d.lambda > 0.0);
                out.push(format!("{d:?} {:?} {:?}", ctl.costate(), ctl.adj.g));
            }
            (out, on_workers, windows)
        };
        let (one, none, windows) = run(1, false);
        assert_eq!(none, 0);
        assert!(windows > 3, "{windows} cycles with a window");
        for (threads, patient) in [(2, true), (3, true), (8, true), (2, false)] {
            let (many, on_workers, _) = run(threads, patient);
            let what = format!(
                "{integrator:?}, {substeps} substeps, {threads} threads, patient {patient}"
            );
            for (a, b) in one.iter().zip(&many) {
                assert_eq!(a, b, "{what}");
            }
            eprintln!("{what}: {on_workers} steps' Jacobians on workers");
            // Patient: every whole chunk is posted as soon as the rollout has simulated it (4
            // steps while the rollout runs, the last one after it), the workers in turn, so all
            // 25 steps of every cycle's adjoint come from their tables (each worker holding
            // several chunks with 2 threads). Otherwise which steps the workers take depends on
            // their timing.
            if patient {
                assert_eq!(on_workers, 30 * 25, "{what}");
            }
        }
    }
}

#[test]
fn a_trial_cut_short_by_beta_max_is_rejected_exactly_when_the_full_one_would_be() {
    let (mut ctl, x) = controller();
    let w = ctl.kl_weight();
    ctl.objective(&x);
    let delta = Vector::from_vec(vec![3.0, -2.0]);
    let mut tried = (0, 0);
    for (start, steps) in [(0, 1), (0, 5), (3, 10), (7, 18)] {
        let trial = |ctl: &mut Kle3Controller, cap: Option<f64>| {
            let window = TrialWindow {
                start,
                steps,
                delta: &delta,
                hold: true,
                beta_cap: cap,
                reuse: false,
            };
            let j = ctl.trial.simulate(
                &ctl.p,
                &mut ctl.coverage,
                w,
                &x,
                Some(window),
                Some(&ctl.nom),
            );
            (j, ctl.trial.beta)
        };
        let (j_full, beta) = trial(&mut ctl, None);
        assert!(
            j_full.is_finite() && beta.is_finite(),
            "J {j_full}, β {beta}"
        );
        // A cap below β: cut short, J = +∞, so the line search's test fails as it would
        // have on β; a cap at or above β: the same J to the last bit.
        if beta > 0.0 {
            let (j_cut, _) = trial(&mut ctl, Some(0.5 * beta));
            assert_eq!(j_cut, f64::INFINITY, "window {start}+{steps}: β {beta}");
            tried.0 += 1;
        }
        let (j_kept, b_kept) = trial(&mut ctl, Some(beta));
        assert_eq!((j_kept, b_kept), (j_full, beta), "window {start}+{steps}");
        tried.1 += 1;
    }
    assert!(tried.0 >= 2 && tried.1 == 4, "{tried:?}");
}

/// Runs `cycles` plans from states along a drifting path; returns every cycle's diagnostics.
fn plans(reuse: bool, state_limit: bool, cycles: usize) -> (Vec<CycleDiagnostics>, usize) {
    let (diags, steps, _) = plans_on(1, false, reuse, state_limit, true, cycles);
    (diags, steps)
}

/// [`plans`] with `threads` line-search threads (`patient`: a trial posted to a worker is
/// waited for, never taken back); also returns the trials the workers ran, the windows
/// refused by the state limit and the trials refused by the β cap. Checks each cycle's trial
/// outcomes: the refusals are among its trials, a limit refusal is booked as one, and a
/// committed window is a trial that ran to the horizon.
fn plans_on(
    threads: usize,
    patient: bool,
    reuse: bool,
    state_limit: bool,
    capped: bool,
    cycles: usize,
) -> (Vec<CycleDiagnostics>, usize, (usize, usize, usize)) {
    let (mut ctl, x) = controller_with(&[("px", -1.0, 1.0), ("py", -1.0, 1.0)], threads);
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    assert_eq!(ctl.threads(), threads.min(cores), "clamped to the cores");
    ctl.set_threads_unclamped(threads);
    assert_eq!(ctl.threads(), threads);
    ctl.patient_workers = patient;
    ctl.reuse_trials = reuse;
    if !capped {
        // Without the β cap most trials run to the horizon, and their window lengths matter.
        ctl.settings.beta_max = None;
        // A strict Armijo test and long first windows, so that several trials are rejected.
        (
            ctl.settings.armijo,
            ctl.settings.lambda0,
            ctl.settings.lambda_max,
        ) = (0.9, 0.5, 0.5);
    }
    if state_limit {
        ctl.set_state_limits(&[(0, -0.35, 0.35)]).unwrap();
    }
    let mut imp = |s: &[Vector], out: &mut [f64]| {
        for (o, si) in out.iter_mut().zip(s) {
            *o = (-((si[0] - 0.5).powi(2) + (si[1] - 0.5).powi(2)) / 0.05).exp();
        }
    };
    let (mut steps, mut on_workers, mut refused_beta) = (0, 0, 0);
    let diags = (0..cycles)
        .map(|i| {
            let xi = &x * (1.0 + 0.05 * i as f64);
            let t = 10.0 * i as f64;
            let limits_before = ctl.windows_refused_by_limits();
            let d = ctl.plan(t, &xi, &mut imp).unwrap().clone();
            let st = *ctl.stage_times();
            steps += st.trial_steps;
            on_workers += st.worker_trials;
            refused_beta += st.trials_refused_beta;
            let refused = st.trials_refused_beta + st.trials_refused_limit;
            assert!(refused <= st.trials, "cycle {i}: {st:?}");
            assert_eq!(
                st.trials_refused_limit,
                ctl.windows_refused_by_limits() - limits_before,
                "cycle {i}"
            );
            if d.lambda > 0.0 {
                assert!(
                    st.trials > refused,
                    "cycle {i}: a window from no full trial"
                );
            }
            if !capped {
                assert_eq!(st.trials_refused_beta, 0, "cycle {i}: no cap, no β refusal");
            }
            d
        })
        .collect();
    let limits = ctl.windows_refused_by_limits();
    (diags, steps, (on_workers, limits, refused_beta))
}

#[test]
fn line_search_trials_on_worker_threads_give_the_one_thread_cycles_bit_for_bit() {
    // The same 30 cycles with 1, 2, 3 and 8 line-search threads: every diagnostic identical
    // bit for bit (the windows, J, β, τ, λ, the iterations), and so the refusals by the
    // state limit; with and without the β cap (which refuses most trials at their first step,
    // whatever their length). `patient` makes the workers run every trial posted to them (else the caller
    // takes back what a worker has not started, which a slow wake-up decides).
    for (state_limit, capped) in [(false, true), (true, true), (false, false), (true, false)] {
        for reuse in [true, false] {
            let (one, _, (none, refused, by_beta)) =
                plans_on(1, false, reuse, state_limit, capped, 30);
            assert_eq!(none, 0);
            // The cap refuses most trials at their first window steps (~5 of 7 a search).
            assert_eq!(by_beta > 0, capped, "{by_beta} trials refused by the β cap");
            let committed = one.iter().filter(|d| d.lambda > 0.0).count();
            let searched: usize = one.iter().map(|d| d.line_search_iterations).sum();
            assert!(
                searched > 40 && committed > 3,
                "{searched} trials, {committed} windows"
            );
            for (threads, patient) in [(2, true), (3, true), (8, true), (2, false)] {
                let (many, _, (on_workers, refused_many, by_beta_many)) =
                    plans_on(threads, patient, reuse, state_limit, capped, 30);
                let what = format!(
                    "{threads} threads, patient {patient}, reuse {reuse}, limit {state_limit}, β cap {capped}"
                );
                assert_eq!(format!("{many:?}"), format!("{one:?}"), "{what}");
                assert_eq!(refused_many, refused, "{what}");
                assert_eq!(by_beta_many, by_beta, "{what}");
                eprintln!(
                    "{what}: {searched} trials, {committed} windows, {on_workers} on workers"
                );
                // Which trials a worker ends up with depends on timing (the caller takes new
                // ones while it waits), but with `patient` each search's second trial is
                // posted to one and read (14–27 seen).
                if patient {
                    assert!(
                        on_workers > 5,
                        "{what}: the workers ran {on_workers} trials"
                    );
                }
            }
        }
    }
}

#[test]
fn line_search_trials_the_callers_last_refusal_decides_are_not_handed_to_workers() {
    // A tight β cap refuses a search's first (longest) window within its first steps, which
    // decides every window longer than that step (`Traj::refused_by_reuse`): the caller books
    // those itself and batches only the rest. Patient workers run every trial posted to them,
    // so the count is the batches' and does not depend on timing; without reuse nothing is
    // decided in advance and every batch's second trial goes to the worker.
    let run = |reuse: bool| {
        let (mut ctl, x) = controller_with(&[("px", -1.0, 1.0), ("py", -1.0, 1.0)], 2);
        ctl.set_threads_unclamped(2);
        ctl.patient_workers = true;
        ctl.reuse_trials = reuse;
        // Long first windows: several candidates per search.
        (ctl.settings.lambda0, ctl.settings.lambda_max) = (0.5, 0.5);
        let mut imp = |s: &[Vector], out: &mut [f64]| {
            for (o, si) in out.iter_mut().zip(s) {
                *o = (-((si[0] - 0.5).powi(2) + (si[1] - 0.5).powi(2)) / 0.05).exp();
            }
        };
        let (mut diags, mut trials, mut by_beta, mut on_workers) = (Vec::new(), 0, 0, 0);
        for i in 0..30 {
            let xi = &x * (1.0 + 0.05 * i as f64);
            diags.push(format!(
                "{:?}",
                ctl.plan(10.0 * i as f64, &xi, &mut imp).unwrap()
            ));
            let st = ctl.stage_times();
            (trials, by_beta) = (trials + st.trials, by_beta + st.trials_refused_beta);
            on_workers += st.worker_trials;
        }
        (diags, trials, by_beta, on_workers)
    };
    let (with, trials, by_beta, on_workers) = run(true);
    let (without, trials_all, by_beta_all, on_workers_all) = run(false);
    assert_eq!(with, without);
    assert_eq!((trials, by_beta), (trials_all, by_beta_all));
    eprintln!(
        "{trials} trials, {by_beta} refused by the cap; on the worker {on_workers} with reuse, \
         {on_workers_all} without"
    );
    assert!(
        trials > 90 && by_beta > 60,
        "{trials} trials, {by_beta} refused"
    );
    assert!(
        on_workers < on_workers_all,
        "{on_workers} trials on the worker with reuse, {on_workers_all} without"
    );
}

#[test]
fn line_search_trials_reusing_the_previous_trials_steps_give_the_same_cycles_bit_for_bit() {
    for state_limit in [false, true] {
        let ((with, kept), (without, all)) =
            (plans(true, state_limit, 30), plans(false, state_limit, 30));
        // Debug strings: τ is NaN on cycles without a window, and NaN ≠ NaN.
        assert_eq!(
            format!("{with:?}"),
            format!("{without:?}"),
            "state limit {state_limit}"
        );
        let searched: usize = with.iter().map(|d| d.line_search_iterations).sum();
        let committed = with.iter().filter(|d| d.lambda > 0.0).count();
        eprintln!("{searched} trials, {committed} windows, steps {kept} of {all}");
        assert!(
            searched > 40 && committed > 3,
            "{searched} trials, {committed} windows"
        );
        assert!(kept < all, "no steps were kept: {kept} of {all}");
    }
}

#[test]
fn the_fused_linear_loops_give_the_generic_loops_bits_with_cost_saturation_and_limits() {
    // The same 30 cycles with the fused rollout and backward pass (linear model, affine μ) and
    // without: every state, ρ_k and g_k, and so every diagnostic, identical bit for bit — with
    // and without a state limit (trials refused on it inside the fused steps), with and without
    // a running cost (without one the fused loops carry x and ρ in registers and a trial keeps
    // only v_k and x_H of its free steps, so those are what is compared of the trials).
    let run = |fused: bool, limit: bool, zero_cost: bool, with_control: bool| {
        // With a control in the domain, v_k and the adjoint's projection take u = μ(x_k) too.
        let (mut ctl, x) = if with_control {
            controller_on(&[("px", -1.0, 1.0), ("ax", -4.0, 4.0), ("py", -1.0, 1.0)])
        } else {
            controller()
        };
        ctl.problem_mut().fused_linear = fused;
        if limit {
            ctl.set_state_limits(&[(0, -0.35, 0.35)]).unwrap();
        }
        let mut imp = |s: &[Vector], out: &mut [f64]| {
            for (o, si) in out.iter_mut().zip(s) {
                *o = (-((si[0] - 0.5).powi(2) + (si[1] - 0.5).powi(2)) / 0.05).exp();
            }
        };
        if zero_cost {
            // One cycle with the running cost first: the lean loops must not leave its
            // accumulated cost in the trajectories (the generic loop rewrites every entry).
            ctl.plan(-1e4, &(&x * 2.0), &mut imp).unwrap();
            let z = |n| Matrix::zeros(n, n);
            let (x0, u0) = (Vector::zeros(4), Vector::zeros(2));
            ctl.problem_mut().cost =
                Box::new(QuadraticCost::new(z(4), z(2), z(4), x0, u0).unwrap());
        }
        let (mut diags, mut traj, mut saturated) = (Vec::new(), Vec::new(), 0);
        for i in 0..30 {
            // Growing states: the larger ones saturate μ (bounds ±4) along the rollout.
            let xi = &x * (1.0 + 0.3 * i as f64);
            diags.push(ctl.plan(100.0 * i as f64, &xi, &mut imp).unwrap().clone());
            let trial_xs = if zero_cost {
                vec![ctl.trial.xs[ctl.p.h].clone()]
            } else {
                ctl.trial.xs.clone()
            };
            traj.push((
                ctl.nom.xs.clone(),
                trial_xs,
                ctl.trial.vs.clone(),
                ctl.adj.rho.clone(),
                ctl.adj.g.clone(),
            ));
            saturated += ctl.nom.mus.iter().filter(|u| u.amax() >= 4.0).count();
        }
        (format!("{diags:?}"), traj, saturated, ctl.limit_refusals)
    };
    for (zero_cost, limit, control) in (0..8).map(|c| (c & 1 == 1, c & 2 == 2, c & 4 == 4)) {
        let case = format!("limit {limit}, zero cost {zero_cost}, control in domain {control}");
        let (fused, generic) = (
            run(true, limit, zero_cost, control),
            run(false, limit, zero_cost, control),
        );
        assert_eq!(fused.0, generic.0, "{case}");
        assert!(fused.1 == generic.1, "{case}: x, v, ρ or g differ");
        assert!(
            fused.2 > 0,
            "no saturated step: the test would not cover it"
        );
        assert_eq!(fused.3, generic.3, "{case}");
        if limit {
            assert!(fused.3 > 0, "{case}: no trial refused on the limit");
        }
    }
}

#[test]
fn a_cycle_inside_a_window_reports_zero_stage_times() {
    let (mut ctl, x) = controller();
    let mut imp = |s: &[Vector], out: &mut [f64]| {
        for (o, si) in out.iter_mut().zip(s) {
            *o = (-((si[0] - 0.5).powi(2) + (si[1] - 0.5).powi(2)) / 0.05).exp();
        }
    };
    for i in 0..50 {
        let t = 10.0 * i as f64;
        let d = ctl
            .plan(t, &(&x * (1.0 + 0.05 * i as f64)), &mut imp)
            .unwrap()
            .clone();
        if d.lambda > 0.0 {
            assert!(ctl.stage_times().rollout_ns > 0 && ctl.stage_times().trials > 0);
            let inside = d.tau + 0.5 * d.lambda;
            assert!(!ctl.plan(inside, &x, &mut imp).unwrap().planned);
            assert_eq!(*ctl.stage_times(), StageTimes::default());
            return;
        }
    }
    panic!("no window committed in 50 cycles");
}

#[test]
fn closed_loop_powers_match_the_step_by_step_rollout() {
    // The same 30 cycles with the closed loop's powers (free steps as Aⁿx + dₙ, adjoint through
    // Aᵀ) and step by step: every predicted state, ρ_k and g_k within rounding of each other,
    // the same τ and λ — with steps where μ saturates (bounds ±4), under a state limit.
    let run = |powers: bool, zero_cost: bool| {
        let (mut ctl, x) = controller();
        assert!(ctl.p.closed_loop.is_none(), "closed_loop is off by default");
        if zero_cost {
            // No running cost: the free steps take the loop that carries x in registers.
            let z = |n| Matrix::zeros(n, n);
            let (x0, u0) = (Vector::zeros(4), Vector::zeros(2));
            ctl.problem_mut().cost =
                Box::new(QuadraticCost::new(z(4), z(2), z(4), x0, u0).unwrap());
            assert!(ctl.p.cost.running_is_zero());
        }
        if powers {
            let a = ctl.p.policy.affine().unwrap();
            let ls = ctl.p.linear_step.as_ref().unwrap();
            let cl = ClosedLoop::new(ls, a, ctl.p.h);
            ctl.problem_mut().closed_loop = cl;
            assert!(ctl.uses_closed_loop());
        }
        ctl.set_state_limits(&[(0, -2.0, 2.0)]).unwrap();
        let mut imp = |s: &[Vector], out: &mut [f64]| {
            for (o, si) in out.iter_mut().zip(s) {
                *o = (-((si[0] - 0.5).powi(2) + (si[1] - 0.5).powi(2)) / 0.05).exp();
            }
        };
        let (mut out, mut saturated) = (Vec::new(), 0);
        for i in 0..30 {
            let xi = &x * (1.0 + 0.3 * i as f64);
            let d = ctl.plan(100.0 * i as f64, &xi, &mut imp).unwrap().clone();
            saturated += ctl.nom.unsaturated.iter().filter(|f| !**f).count();
            out.push((
                d,
                ctl.nom.xs.clone(),
                ctl.adj.rho.clone(),
                ctl.adj.g.clone(),
            ));
        }
        (out, saturated)
    };
    for zero_cost in [false, true] {
        let ((with, sat), (without, _)) = (run(true, zero_cost), run(false, zero_cost));
        assert!(
            sat > 0,
            "no saturated step: the test would not cover the switch"
        );
        let close = |a: &[Vector], b: &[Vector], what: &str, i: usize| {
            let scale = b.iter().map(|v| v.amax()).fold(1e-300, f64::max);
            let err = a
                .iter()
                .zip(b)
                .map(|(p, q)| (p - q).amax())
                .fold(0.0, f64::max);
            assert!(
                err <= 1e-12 * scale,
                "cycle {i}: {what} differ by {err:e} (scale {scale:e})"
            );
        };
        let mut windows = 0;
        for (i, (w, s)) in with.iter().zip(&without).enumerate() {
            close(&w.1, &s.1, "x_k", i);
            close(&w.2, &s.2, "ρ_k", i);
            close(&w.3, &s.3, "g_k", i);
            let rel = |a: f64, b: f64| (a - b).abs() <= 1e-10 * b.abs().max(1e-300);
            assert!(
                rel(w.0.j0, s.0.j0) && rel(w.0.kl, s.0.kl),
                "cycle {i}: J(0) or KL"
            );
            assert!(rel(w.0.mig_tau, s.0.mig_tau), "cycle {i}: MIG(τ)");
            // τ is NaN without a window: compared as bits.
            let tl = |d: &CycleDiagnostics| (d.tau.to_bits(), d.lambda.to_bits());
            assert_eq!(tl(&w.0), tl(&s.0), "cycle {i}: τ, λ");
            windows += usize::from(s.0.lambda > 0.0);
        }
        assert!(
            windows > 3,
            "{windows} windows: the trials' free steps are not covered"
        );
    }
}
