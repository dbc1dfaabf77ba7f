//! The closed-form cart double pendulum: exact Jacobians against central differences, energy
//! conservation under RK4, and parameter validation.

use kle3_core::{
    central_difference_jacobians, Integrator, IntegratorWorkspace, Linearized, Matrix, Plant,
    Vector,
};
use kle3_robots::{CartDoublePendulum, CartDoublePendulumParams};

fn damped() -> CartDoublePendulum {
    CartDoublePendulum::new(CartDoublePendulumParams {
        cart_damping: 0.3,
        joint_damping: [0.05, 0.02],
        ..Default::default()
    })
    .unwrap()
}

#[test]
fn analytic_jacobians_match_central_differences() {
    let plant = damped();
    let mut seed = 12345u64;
    let mut rnd = move || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    for _ in 0..50 {
        let x = Vector::from_fn(6, |i, _| if i < 3 { 3.0 * rnd() } else { 4.0 * rnd() });
        let u = Vector::from_element(1, 20.0 * rnd());
        let (mut fx, mut fu) = (Matrix::zeros(6, 6), Matrix::zeros(6, 1));
        let (mut fx_fd, mut fu_fd) = (Matrix::zeros(6, 6), Matrix::zeros(6, 1));
        plant.jacobians(&x, &u, &mut fx, &mut fu);
        central_difference_jacobians(&plant, &x, &u, &mut fx_fd, &mut fu_fd);
        let scale = fx_fd.amax().max(1.0);
        assert!(
            (&fx - &fx_fd).amax() < 1e-7 * scale,
            "f_x at {x}: {fx} vs {fx_fd}"
        );
        assert!(
            (&fu - &fu_fd).amax() < 1e-7 * fu_fd.amax().max(1.0),
            "f_u at {x}"
        );
        let mut h = Matrix::zeros(6, 1);
        plant.control_matrix(&x, &mut h);
        assert!(
            (&h - &fu).amax() < 1e-14,
            "h(x) = f_u for a control-affine plant"
        );
    }
}

/// Largest |E(t) − E(0)| over 10 s of unforced, undamped (chaotic) motion at step `dt`.
fn energy_drift(plant: &CartDoublePendulum, dt: f64) -> (f64, f64, Vector) {
    let x0 = Vector::from_vec(vec![0.0, 0.8, -0.6, 0.5, 1.0, -2.0]);
    let (mut x, u, mut next) = (x0.clone(), Vector::zeros(1), Vector::zeros(6));
    let mut ws = IntegratorWorkspace::new(6);
    let e0 = plant.energy(&x);
    let mut drift: f64 = 0.0;
    for _ in 0..(10.0 / dt).round() as usize {
        Integrator::Rk4.step(plant, &x, &u, dt, &mut ws, &mut next);
        std::mem::swap(&mut x, &mut next);
        drift = drift.max((plant.energy(&x) - e0).abs());
    }
    (drift, e0, x)
}

#[test]
fn undamped_unactuated_energy_is_conserved_under_rk4() {
    let plant = CartDoublePendulum::new(CartDoublePendulumParams::default()).unwrap();
    let (drift, e0, x) = energy_drift(&plant, 0.002);
    // Stated bound: relative energy drift below 1e-5 over 10 s at 500 Hz ...
    assert!(drift / e0.abs() < 1e-5, "energy drift {drift:e} of {e0}");
    // ... and it is integration error only: it falls at RK4's rate when dt halves (a wrong term
    // in the equations of motion would leave an O(1) drift that does not shrink).
    let (drift_half, _, _) = energy_drift(&plant, 0.001);
    assert!(
        drift / drift_half > 10.0,
        "drift {drift:e} at 2 ms vs {drift_half:e} at 1 ms"
    );
    // Momentum along the rail is conserved too (no force, no damping; RK4 error only).
    let p = |x: &Vector| (plant.mass_matrix(x) * nalgebra::Vector3::new(x[3], x[4], x[5]))[0];
    let x0 = Vector::from_vec(vec![0.0, 0.8, -0.6, 0.5, 1.0, -2.0]);
    let dp = (p(&x) - p(&x0)).abs();
    assert!(dp < 1e-5 * p(&x0).abs().max(1.0), "momentum drift {dp:e}");
}

#[test]
fn upright_linearisation_is_an_unstable_equilibrium() {
    let plant = CartDoublePendulum::new(CartDoublePendulumParams::default()).unwrap();
    let lin = Linearized::new(&plant, &Vector::zeros(6), &Vector::zeros(1)).unwrap();
    assert!(lin.f0().amax() == 0.0, "upright is an equilibrium");
    let max_re = lin
        .a()
        .complex_eigenvalues()
        .iter()
        .map(|l| l.re)
        .fold(f64::MIN, f64::max);
    assert!(
        max_re > 1.0,
        "upright must be unstable, max Re λ = {max_re}"
    );
    // Pushing the cart forward tips the links backwards.
    assert!(lin.b()[(3, 0)] > 0.0 && lin.b()[(4, 0)] < 0.0);
}

#[test]
fn invalid_parameters_are_refused() {
    let e = CartDoublePendulum::new(CartDoublePendulumParams {
        link_masses: [0.5, -1.0],
        ..Default::default()
    })
    .unwrap_err();
    assert_eq!(
        e.to_string(),
        "cart double pendulum: link_masses[1] = -1 is invalid: expected a finite value > 0"
            .replace("expected ", "")
    );
    let e = CartDoublePendulum::new(CartDoublePendulumParams {
        force_limit: f64::NAN,
        ..Default::default()
    })
    .unwrap_err();
    assert!(e.to_string().contains("force_limit"));
}
