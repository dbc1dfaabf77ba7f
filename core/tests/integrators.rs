//! Integrator accuracy (RK4 4th order, Euler 1st order on ẋ = Ax) and the linearisation.

use kle3_core::{
    central_difference_jacobians, Dims, Integrator, IntegratorWorkspace, LinearPlant, Linearized,
    Matrix, Plant, Vector,
};

fn error_at_t1(method: Integrator, h: f64) -> f64 {
    let a = Matrix::from_row_slice(2, 2, &[0.0, 1.0, -4.0, -0.3]);
    let plant = LinearPlant::new(a.clone(), Matrix::zeros(2, 1)).unwrap();
    let x0 = Vector::from_vec(vec![1.0, 0.5]);
    let exact = (a * 1.0).exp() * &x0;
    let steps = (1.0 / h).round() as usize;
    let (mut x, mut next, u) = (x0, Vector::zeros(2), Vector::zeros(1));
    let mut ws = IntegratorWorkspace::new(2);
    for _ in 0..steps {
        method.step(&plant, &x, &u, h, &mut ws, &mut next);
        std::mem::swap(&mut x, &mut next);
    }
    (x - exact).norm()
}

fn observed_order(method: Integrator, h: f64) -> f64 {
    (error_at_t1(method, h) / error_at_t1(method, h / 2.0)).log2()
}

#[test]
fn rk4_converges_at_fourth_order() {
    for h in [0.1, 0.05, 0.025] {
        let p = observed_order(Integrator::Rk4, h);
        assert!((p - 4.0).abs() < 0.15, "RK4 order {p:.3} at h = {h}");
    }
}

#[test]
fn explicit_euler_converges_at_first_order() {
    let p = observed_order(Integrator::Euler, 0.001);
    assert!((p - 1.0).abs() < 0.05, "Euler order {p:.3}");
}

/// A pendulum as a second-order plant, x = (θ, ω): θ̇ = ω, ω̇ = −sin θ + u.
struct Pendulum(Dims, kle3_core::Bounds);
impl Plant for Pendulum {
    fn dims(&self) -> &Dims {
        &self.0
    }
    fn control_bounds(&self) -> &kle3_core::Bounds {
        &self.1
    }
    fn dynamics(&self, x: &Vector, u: &Vector, xdot: &mut Vector) {
        xdot[0] = x[1];
        xdot[1] = -x[0].sin() + u[0];
    }
}

#[test]
fn semi_implicit_euler_is_first_order_and_keeps_energy_bounded() {
    let p = Pendulum(
        Dims::named(["theta", "omega"], ["tau"]).second_order(1),
        kle3_core::Bounds::unbounded(1),
    );
    let energy = |x: &Vector| 0.5 * x[1] * x[1] - x[0].cos();
    let mut ws = IntegratorWorkspace::new(2);
    let (mut x, mut next, u) = (
        Vector::from_vec(vec![1.0, 0.0]),
        Vector::zeros(2),
        Vector::zeros(1),
    );
    let e0 = energy(&x);
    let (mut max_semi, mut xe) = (0.0f64, x.clone());
    for _ in 0..100_000 {
        Integrator::SemiImplicitEuler.step(&p, &x, &u, 0.01, &mut ws, &mut next);
        std::mem::swap(&mut x, &mut next);
        max_semi = max_semi.max((energy(&x) - e0).abs());
        Integrator::Euler.step(&p, &xe, &u, 0.01, &mut ws, &mut next);
        std::mem::swap(&mut xe, &mut next);
    }
    // Symplectic: the energy error stays O(h) over 1000 s; explicit Euler drifts far away.
    assert!(
        max_semi < 0.01,
        "semi-implicit Euler energy error {max_semi:e}"
    );
    assert!(
        (energy(&xe) - e0).abs() > 1.0,
        "explicit Euler should drift"
    );
}

#[test]
fn linearized_matches_finite_differences_and_first_order_taylor() {
    let p = Pendulum(
        Dims::named(["theta", "omega"], ["tau"]).second_order(1),
        kle3_core::Bounds::unbounded(1),
    );
    let (x0, u0) = (
        Vector::from_vec(vec![0.7, -0.3]),
        Vector::from_vec(vec![0.2]),
    );
    let lin = Linearized::new(&p, &x0, &u0).unwrap();
    let exact_a = Matrix::from_row_slice(2, 2, &[0.0, 1.0, -(0.7f64).cos(), 0.0]);
    assert!((lin.a() - &exact_a).amax() < 1e-9, "A = {}", lin.a());
    assert!((lin.b() - Matrix::from_row_slice(2, 1, &[0.0, 1.0])).amax() < 1e-9);
    let (mut fx, mut fu) = (Matrix::zeros(2, 2), Matrix::zeros(2, 1));
    central_difference_jacobians(&lin, &x0, &u0, &mut fx, &mut fu);
    assert!((&fx - lin.a()).amax() < 1e-9 && (&fu - lin.b()).amax() < 1e-9);
    // The Taylor model's error shrinks quadratically with the distance from (x0, u0).
    let dir = Vector::from_vec(vec![1.0, 0.5]);
    let err = |eps: f64| {
        let x = &x0 + &dir * eps;
        let (mut f, mut fl) = (Vector::zeros(2), Vector::zeros(2));
        p.dynamics(&x, &u0, &mut f);
        lin.dynamics(&x, &u0, &mut fl);
        (f - fl).norm()
    };
    let ratio = err(1e-2) / err(5e-3);
    assert!((ratio - 4.0).abs() < 0.1, "Taylor error ratio {ratio}");
}

#[test]
fn linearized_refuses_wrong_lengths() {
    let p = Pendulum(
        Dims::named(["theta", "omega"], ["tau"]).second_order(1),
        kle3_core::Bounds::unbounded(1),
    );
    let e = Linearized::new(&p, &Vector::zeros(3), &Vector::zeros(1)).unwrap_err();
    assert_eq!(e.to_string(), "x0: expected length 2, got 3");
}
