//! The certified Lyapunov bound on the linearised cart double pendulum (world = planning model):
//! at every step of every window, V(x(t)) − V_μ(x(t)) ≤ βλ, where V_μ follows the paper's
//! definition — V at the window start plus the rise V would have had under μ along the actual
//! trajectory — accumulated per step as V_μ ← V_μ + V(Φ(x, μ(x))) − V(x). With β_max set, β ≤ β_max.
//! On a world that differs from the model, the window guard keeps the measured rise within βλ.
//! Also: the adjoint on the nonlinear cart double pendulum (exact Jacobians) against central
//! differences.

use kle3::kle3_core::explore::{Kle3Controller, Kle3Settings, Mode, SearchDomain};
use kle3::kle3_core::linalg::diag;
use kle3::kle3_core::{
    EquilibriumPolicy, Integrator, IntegratorWorkspace, Linearized, LqrPolicy, Matrix, Plant,
    QuadraticCost, Vector,
};
use kle3::kle3_robots::CartDoublePendulum;

fn lqr(plant: &dyn Plant) -> LqrPolicy {
    LqrPolicy::about(
        plant,
        &Vector::zeros(6),
        &Vector::zeros(1),
        &diag(&[1.0, 50.0, 50.0, 50.0, 700.0, 700.0]),
        &diag(&[0.01]),
    )
    .unwrap()
}

fn importance(s: &[Vector], out: &mut [f64]) {
    for (o, si) in out.iter_mut().zip(s) {
        *o = (-(si[0] - 0.6).powi(2) / 0.02).exp() + (-(si[0] + 0.6).powi(2) / 0.02).exp();
    }
}

fn controller(model: Box<dyn Plant>, policy: LqrPolicy, beta_max: Option<f64>) -> Kle3Controller {
    controller_with(model, policy, beta_max, true)
}

fn controller_with(
    model: Box<dyn Plant>,
    policy: LqrPolicy,
    beta_max: Option<f64>,
    window_guard: bool,
) -> Kle3Controller {
    let dims = model.dims().clone();
    let domain = SearchDomain::new(&dims, &[("x", -1.0, 1.0)]).unwrap();
    let settings = Kle3Settings {
        dt: 0.002,
        horizon: 0.2,
        memory: 0.2,
        samples: 20,
        kl_weight: 100.0,
        lambda0: 0.05,
        lambda_max: 0.05,
        beta_max,
        window_guard,
        ..Default::default()
    };
    let cost = QuadraticCost::new(
        Matrix::zeros(6, 6),
        Matrix::zeros(1, 1),
        Matrix::zeros(6, 6),
        Vector::zeros(6),
        Vector::zeros(1),
    )
    .unwrap();
    Kle3Controller::new(
        model,
        Box::new(policy),
        Box::new(cost),
        domain,
        &diag(&[0.1]),
        &diag(&[0.02]),
        settings,
    )
    .unwrap()
}

struct Stats {
    windows: usize,
    worst_ratio: f64,
    max_beta: f64,
    max_rise: f64,
    max_angle: f64,
}

fn run(beta_max: Option<f64>) -> Stats {
    let cdp = CartDoublePendulum::new(Default::default()).unwrap();
    let lin = Linearized::new(&cdp, &Vector::zeros(6), &Vector::zeros(1)).unwrap();
    let policy = lqr(&lin);
    let mut ctl = controller(Box::new(lin.clone()), policy.clone(), beta_max);
    let v = policy.lyapunov().unwrap();
    let mut ws = IntegratorWorkspace::new(6);
    let (mut x, mut next, mut u, mut mu) = (
        Vector::zeros(6),
        Vector::zeros(6),
        Vector::zeros(1),
        Vector::zeros(1),
    );
    let mut s = Stats {
        windows: 0,
        worst_ratio: 0.0,
        max_beta: 0.0,
        max_rise: 0.0,
        max_angle: 0.0,
    };
    let (mut v_mu, mut bound, mut beta) = (0.0, 0.0, 0.0);
    let mut prev_mode = Mode::Equilibrium;
    for i in 0..5000 {
        let t = i as f64 * 0.002;
        let d = ctl.step(t, &x, &mut importance, &mut u).unwrap().clone();
        if d.planned && d.lambda > 0.0 {
            s.windows += 1;
            bound = d.bound;
            beta = d.beta;
            s.max_beta = s.max_beta.max(beta);
            if let Some(b) = beta_max {
                assert!(beta <= b, "β = {beta} > β_max = {b}");
            }
        }
        let starts = d.mode == Mode::Exploring
            && (prev_mode != Mode::Exploring || (d.planned && (d.tau - t).abs() < 1e-9));
        if starts {
            v_mu = v.value(&x); // a window starts: V_μ(τ) = V(x(τ))
        }
        prev_mode = d.mode;
        let v_now = v.value(&x);
        Integrator::Rk4.step(&lin, &x, &u, 0.002, &mut ws, &mut next);
        if d.mode == Mode::Exploring {
            // Rise V would have had under μ from the actual state this step.
            policy.control(&x, &mut mu);
            let mut next_mu = Vector::zeros(6);
            Integrator::Rk4.step(&lin, &x, &mu, 0.002, &mut ws, &mut next_mu);
            v_mu += v.value(&next_mu) - v_now;
            let excess = v.value(&next) - v_mu;
            s.max_rise = s.max_rise.max(excess);
            assert!(
                excess <= bound * (1.0 + 1e-9) + 1e-12,
                "t = {t:.3}: V − V_μ = {excess:.6e} > βλ = {bound:.6e} (β = {beta:.4e})"
            );
            if bound > 0.0 {
                s.worst_ratio = s.worst_ratio.max(excess / bound);
            }
        }
        std::mem::swap(&mut x, &mut next);
        s.max_angle = s.max_angle.max(x[1].abs()).max(x[2].abs());
    }
    s
}

#[test]
fn lyapunov_rise_stays_within_beta_lambda_on_the_linearised_cart_double_pendulum() {
    let s = run(None);
    eprintln!(
        "windows {}, worst (V − V_μ)/βλ = {:.3}, max β = {:.3e}, max rise {:.3e}, max angle {:.3e}",
        s.windows, s.worst_ratio, s.max_beta, s.max_rise, s.max_angle
    );
    assert!(
        s.windows >= 10,
        "exploration must happen: {} windows",
        s.windows
    );
    assert!(s.max_rise > 0.0, "V must rise in some window");
}

#[test]
fn beta_max_caps_beta_and_the_bound_still_holds() {
    let free = run(None);
    let cap = 0.25 * free.max_beta;
    let s = run(Some(cap));
    eprintln!(
        "capped at {cap:.3e}: windows {}, max β = {:.3e}, worst ratio {:.3}",
        s.windows, s.max_beta, s.worst_ratio
    );
    assert!(
        s.windows >= 5,
        "capped exploration still happens: {} windows",
        s.windows
    );
    assert!(s.max_beta <= cap);
}

#[test]
fn adjoint_matches_finite_differences_on_the_nonlinear_cart_double_pendulum() {
    let cdp = CartDoublePendulum::new(Default::default()).unwrap();
    let policy = lqr(&cdp);
    let mut ctl = controller(Box::new(cdp), policy, None);
    ctl.begin_cycle(&mut importance).unwrap();
    let x0 = Vector::from_vec(vec![0.2, 0.05, -0.03, 0.3, -0.2, 0.1]);
    let mut grad = Vector::zeros(6);
    ctl.objective_gradient(&x0, &mut grad);
    let mut fd = Vector::zeros(6);
    for i in 0..6 {
        let h = 1e-6;
        let (mut xp, mut xm) = (x0.clone(), x0.clone());
        xp[i] += h;
        xm[i] -= h;
        fd[i] = (ctl.objective(&xp) - ctl.objective(&xm)) / (2.0 * h);
    }
    let rel = (&grad - &fd).norm() / fd.norm();
    eprintln!("nonlinear CDP: relative error {rel:.2e}");
    assert!(rel < 1e-5, "∂J/∂x0 {grad} vs {fd}: {rel:.2e}");
}

/// Runs the controller planning on the linearisation while the world is `world`; returns
/// (windows cut by the guard, worst over windows of [Σ (V(xₖ₊₁) − V(Φ_model(xₖ, μ(xₖ)))) − βλ −
/// the last step's model error of V], i.e. what the guard promises to keep ≤ 0).
fn guarded_run(world: &dyn Plant, guard: bool) -> (usize, f64, usize) {
    let cdp = CartDoublePendulum::new(Default::default()).unwrap();
    let lin = Linearized::new(&cdp, &Vector::zeros(6), &Vector::zeros(1)).unwrap();
    let policy = lqr(&lin);
    let mut ctl = controller_with(Box::new(lin.clone()), policy.clone(), None, guard);
    let v = policy.lyapunov().unwrap();
    let mut ws = IntegratorWorkspace::new(6);
    let z = || Vector::zeros(6);
    let (mut x, mut next, mut pred_u, mut pred_mu) = (z(), z(), z(), z());
    let (mut u, mut mu) = (Vector::zeros(1), Vector::zeros(1));
    let (mut excess, mut worst, mut bound, mut windows) = (0.0, f64::NEG_INFINITY, 0.0, 0);
    let mut prev_mode = Mode::Equilibrium;
    for i in 0..5000 {
        let t = i as f64 * 0.002;
        let d = ctl.step(t, &x, &mut importance, &mut u).unwrap().clone();
        let starts = d.mode == Mode::Exploring
            && (prev_mode != Mode::Exploring || (d.planned && (d.tau - t).abs() < 1e-9));
        if starts {
            excess = 0.0;
            bound = d.bound;
            windows += 1;
        }
        prev_mode = d.mode;
        Integrator::Rk4.step(world, &x, &u, 0.002, &mut ws, &mut next);
        if d.mode == Mode::Exploring {
            policy.control(&x, &mut mu);
            Integrator::Rk4.step(&lin, &x, &mu, 0.002, &mut ws, &mut pred_mu);
            Integrator::Rk4.step(&lin, &x, &u, 0.002, &mut ws, &mut pred_u);
            excess += v.value(&next) - v.value(&pred_mu);
            let last_error = (v.value(&next) - v.value(&pred_u)).max(0.0);
            worst = f64::max(worst, excess - bound - last_error);
        }
        std::mem::swap(&mut x, &mut next);
    }
    (ctl.windows_cut(), worst, windows)
}

#[test]
fn window_guard_keeps_the_measured_rise_within_beta_lambda_on_a_mismatched_world() {
    // The world's actuator is 1.6× stronger than the model's: windows push V up faster than
    // planned, so βλ (certified on the model) does not hold on the world unless the guard ends
    // windows early.
    let cdp = CartDoublePendulum::new(Default::default()).unwrap();
    let lin = Linearized::new(&cdp, &Vector::zeros(6), &Vector::zeros(1)).unwrap();
    let world = kle3::kle3_core::LinearPlant::new(lin.a().clone(), lin.b() * 1.6).unwrap();
    let (cut_off, worst_off, w_off) = guarded_run(&world, false);
    let (cut_on, worst_on, w_on) = guarded_run(&world, true);
    eprintln!("guard off: {w_off} windows, worst excess {worst_off:.3e}; on: {w_on} windows, {cut_on} cut, worst {worst_on:.3e}");
    assert_eq!(cut_off, 0);
    assert!(
        worst_off > 0.0,
        "without the guard the bound fails on this world"
    );
    assert!(cut_on > 0, "the guard acts");
    assert!(worst_on <= 1e-9, "with the guard: {worst_on:.3e}");
    // On the model itself the guard never acts (the certificate is exact there).
    let (cut_model, worst_model, w_model) = guarded_run(&lin, true);
    assert!(w_model > 10);
    assert_eq!(cut_model, 0, "no cut when the world is the model");
    assert!(worst_model <= 1e-9);
}
