//! The controller's exact discrete adjoint against central differences of the J it evaluates,
//! and the mode insertion gradient against the objective change of a one-step window.

mod common;

use common::{bimodal, controller, double_integrator_2d, TwoPendulums};
use kle3_core::explore::{Kle3Controller, Kle3Settings};
use kle3_core::{Integrator, Matrix, Plant, Vector};

fn check_gradient(ctl: &mut Kle3Controller, x0: &Vector, label: &str) {
    ctl.begin_cycle(&mut bimodal).unwrap();
    // Memory: a few visited points so that q mixes past and predicted points.
    let mut grad = Vector::zeros(x0.len());
    let j = ctl.objective_gradient(x0, &mut grad);
    assert!(j.is_finite());
    let mut fd = Vector::zeros(x0.len());
    for i in 0..x0.len() {
        let h = 1e-5 * x0[i].abs().max(1.0);
        let (mut xp, mut xm) = (x0.clone(), x0.clone());
        xp[i] += h;
        xm[i] -= h;
        fd[i] = (ctl.objective(&xp) - ctl.objective(&xm)) / (2.0 * h);
    }
    let rel = (&grad - &fd).norm() / fd.norm();
    assert!(
        rel < 1e-5,
        "{label}: ∂J/∂x0 {grad} vs central differences {fd}: relative error {rel:.2e}"
    );
    eprintln!(
        "{label}: relative error {rel:.2e} (|∂J/∂x0| = {:.3e})",
        fd.norm()
    );
}

fn settings(integrator: Integrator) -> Kle3Settings {
    Kle3Settings {
        dt: 0.02,
        horizon: 0.6,
        memory: 0.2,
        samples: 30,
        kl_weight: 3.0,
        barrier_weight: 5.0,
        integrator,
        ..Default::default()
    }
}

fn prefill(ctl: &mut Kle3Controller, nx: usize, nu: usize) {
    for i in 0..10 {
        let x = Vector::from_fn(nx, |j, _| 0.3 * ((i + j) as f64).sin());
        ctl.remember(
            &x,
            &Vector::from_fn(nu, |j, _| 0.2 * ((i * j) as f64).cos()),
        );
    }
}

#[test]
fn adjoint_matches_finite_differences_on_a_linear_plant() {
    let plant = double_integrator_2d(50.0);
    let x0 = Vector::from_vec(vec![0.4, -0.3, 0.8, 0.5]);
    for integrator in [Integrator::Rk4, Integrator::Euler] {
        for substeps in [None, Some(3)] {
            let s = Kle3Settings {
                substeps,
                ..settings(integrator)
            };
            let mut ctl = controller(&plant, &["px", "py"], 0.1, 1.0, s.clone());
            prefill(&mut ctl, 4, 2);
            check_gradient(
                &mut ctl,
                &x0,
                &format!("linear, states, {integrator:?}, substeps {substeps:?}"),
            );
            let mut ctl = controller(&plant, &["px", "vy", "ax"], 0.1, 1.0, s);
            prefill(&mut ctl, 4, 2);
            check_gradient(
                &mut ctl,
                &x0,
                &format!("linear, states + controls, {integrator:?}, substeps {substeps:?}"),
            );
        }
    }
}

#[test]
fn nonlinear_test_plant_jacobians_match_central_differences() {
    let plant = TwoPendulums::new(100.0);
    let (x, u) = (
        Vector::from_vec(vec![0.5, -0.4, 0.3, -0.6]),
        Vector::from_vec(vec![0.7, -0.2]),
    );
    let (mut fx, mut fu, mut fx2, mut fu2) = (
        Matrix::zeros(4, 4),
        Matrix::zeros(4, 2),
        Matrix::zeros(4, 4),
        Matrix::zeros(4, 2),
    );
    plant.jacobians(&x, &u, &mut fx, &mut fu);
    kle3_core::central_difference_jacobians(&plant, &x, &u, &mut fx2, &mut fu2);
    assert!((fx - fx2).amax() < 1e-8 && (fu - fu2).amax() < 1e-8);
}

#[test]
fn adjoint_matches_finite_differences_on_a_nonlinear_plant() {
    // Substeps from the settings (3) and from the plant's own `Plant::substeps` (4): the adjoint
    // runs back through every substep's stages.
    let mut stiff = TwoPendulums::new(100.0);
    stiff.substeps = 4;
    let x0 = Vector::from_vec(vec![0.5, -0.4, 0.3, -0.6]);
    for integrator in [Integrator::Rk4, Integrator::Euler] {
        for (plant, substeps) in [
            (TwoPendulums::new(100.0), None),
            (TwoPendulums::new(100.0), Some(3)),
            (stiff.clone(), None),
        ] {
            let s = Kle3Settings {
                substeps,
                ..settings(integrator)
            };
            let label = format!("{integrator:?}, substeps {}", plant.substeps);
            let mut ctl = controller(&plant, &["q1", "q2"], 0.1, 1.0, s.clone());
            assert_eq!(ctl.substeps(), substeps.unwrap_or(plant.substeps));
            prefill(&mut ctl, 4, 2);
            check_gradient(&mut ctl, &x0, &format!("nonlinear, states, {label}"));
            let mut ctl = controller(&plant, &["q1", "u2"], 0.2, 1.0, s);
            prefill(&mut ctl, 4, 2);
            check_gradient(
                &mut ctl,
                &x0,
                &format!("nonlinear, states + controls, {label}"),
            );
        }
    }
}

#[test]
fn the_planner_integrates_with_the_models_own_substeps() {
    // The nominal rollout under μ, as planned, against the same rollout by the model's own
    // `Plant::step` (RK4 in `substeps` steps): the same operations, the same bits. With the
    // settings' substeps = 1 it is the coarser one-step rollout, which differs.
    let mut plant = TwoPendulums::new(100.0);
    plant.substeps = 4;
    let x0 = Vector::from_vec(vec![0.5, -0.4, 0.3, -0.6]);
    let by_step = |ctl: &Kle3Controller| {
        let (dt, policy) = (ctl.settings().dt, ctl.policy());
        let mut xs = vec![x0.clone()];
        let mut u = Vector::zeros(2);
        let mut next = x0.clone();
        for _ in 1..ctl.nominal_states().len() {
            let x = xs.last().unwrap();
            policy.control(x, &mut u);
            plant.step(x, &u, dt, &mut next);
            xs.push(next.clone());
        }
        xs
    };
    let plan = |substeps: Option<usize>| {
        let s = Kle3Settings {
            substeps,
            ..settings(Integrator::Rk4)
        };
        let mut ctl = controller(&plant, &["q1", "q2"], 0.1, 1.0, s);
        prefill(&mut ctl, 4, 2);
        ctl.plan(0.0, &x0, &mut bimodal).unwrap();
        ctl
    };
    let ctl = plan(None);
    assert_eq!(ctl.substeps(), 4);
    // A linearisation is as stiff as its plant: it keeps the substeps.
    let lin = kle3_core::Linearized::new(&plant, &x0, &Vector::zeros(2)).unwrap();
    assert_eq!(lin.substeps(), 4);
    assert_eq!(ctl.nominal_states(), &by_step(&ctl)[..]);
    let coarse = plan(Some(1));
    let worst = coarse
        .nominal_states()
        .iter()
        .zip(ctl.nominal_states())
        .map(|(a, b)| (a - b).amax())
        .fold(0.0, f64::max);
    assert!(
        worst > 1e-9,
        "one step per dt should differ from four: {worst:e}"
    );
}

#[test]
fn mode_insertion_gradient_predicts_the_one_step_objective_change() {
    let plant = TwoPendulums::new(100.0);
    let x0 = Vector::from_vec(vec![0.5, -0.4, 0.3, -0.6]);
    let s = Kle3Settings {
        dt: 0.005,
        horizon: 0.3,
        samples: 30,
        kl_weight: 3.0,
        fixed_samples: true,
        ..Default::default()
    };
    let mut ctl = controller(&plant, &["q1", "q2"], 0.1, 20.0, s);
    prefill(&mut ctl, 4, 2);
    let diag = ctl.plan(0.0, &x0, &mut bimodal).unwrap().clone();
    let j0 = diag.j0;
    assert!(
        (ctl.objective(&x0) - j0).abs() < 1e-12 * j0.abs(),
        "same cycle data, same J"
    );
    let mig = ctl.mig_profile().to_vec();
    let deltas = ctl.deviations().to_vec();
    let dt = ctl.settings().dt;
    let mut checked = 0;
    for k in (0..ctl.horizon_steps() - 1).step_by(7) {
        assert!(mig[k] <= 0.0, "MIG({k}) = {} > 0", mig[k]);
        if deltas[k].norm() == 0.0 {
            continue;
        }
        assert!(mig[k] < 0.0, "MIG({k}) = 0 with δ ≠ 0");
        let j1 = ctl.objective_with_window(&x0, k, 1, &deltas[k]);
        let slope = (j1 - j0) / dt;
        let rel = (slope - mig[k]).abs() / mig[k].abs();
        assert!(
            rel < 0.05,
            "step {k}: (J(dt) − J(0))/dt = {slope:.6e}, MIG = {:.6e}, rel {rel:.3}",
            mig[k]
        );
        checked += 1;
    }
    assert!(checked >= 5, "only {checked} steps with δ ≠ 0");
}
