//! The SE(3) quadrotor: parameters from URDF + config, hover, exact Jacobians, the 12-D
//! linearisation, and LQR on the 22-D state.

use kle3_core::linalg::diag;
use kle3_core::{
    central_difference, central_difference_jacobians, EquilibriumPolicy, Integrator,
    IntegratorWorkspace, Matrix, Plant, Vector,
};
use kle3_robots::{minimal_error, urdf_dir, Quadrotor, QuadrotorLqr};
use nalgebra::{Matrix3, Rotation3, Vector3};

fn quad() -> Quadrotor {
    Quadrotor::from_files(
        &urdf_dir().join("quadrotor.urdf"),
        &urdf_dir().join("quadrotor.toml"),
    )
    .unwrap()
}

fn pose(rx: f64, ry: f64, rz: f64) -> Matrix3<f64> {
    *Rotation3::from_scaled_axis(Vector3::new(rx, ry, rz)).matrix()
}

#[test]
fn parameters_and_wrench_match_fan_and_murphey() {
    let q = quad();
    assert!((q.mass() - 0.6).abs() < 1e-15);
    assert!(
        (q.inertia() - Matrix3::from_diagonal(&Vector3::new(0.04, 0.0375, 0.0675))).amax() < 1e-15
    );
    let u = Vector::from_vec(vec![1.0, 2.0, 3.0, 4.5]);
    let w = q.wrench_matrix() * &u;
    let (kt, km, l) = (0.6, 0.15, 0.2);
    let expect = [
        kt * l * (u[1] - u[3]),
        kt * l * (u[2] - u[0]),
        km * (u[0] - u[1] + u[2] - u[3]),
        0.0,
        0.0,
        kt * u.sum(),
    ];
    for i in 0..6 {
        assert!(
            (w[i] - expect[i]).abs() < 1e-12,
            "wrench[{i}] = {} vs {}",
            w[i],
            expect[i]
        );
    }
    assert_eq!(q.control_bounds().lower[0], 0.0);
    assert_eq!(q.control_bounds().upper[3], 6.0);
    assert_eq!(q.dims().nx, 22);
}

#[test]
fn hover_is_an_equilibrium_within_the_bounds() {
    let q = quad();
    let u0 = q.hover_control();
    for i in 0..4 {
        assert!(
            (u0[i] - 0.6 * 9.81 / (4.0 * 0.6)).abs() < 1e-12,
            "u0 = {u0}"
        );
    }
    let x = Quadrotor::state(
        &Matrix3::identity(),
        &Vector3::new(1.0, -2.0, 3.0),
        &Vector3::zeros(),
        &Vector3::zeros(),
    );
    let mut f = Vector::zeros(22);
    q.dynamics(&x, &u0, &mut f);
    assert!(f.amax() < 1e-12, "ẋ at hover = {f}");
}

#[test]
fn jacobians_are_exact_against_central_differences() {
    let q = quad();
    let x = Quadrotor::state(
        &pose(0.3, -0.5, 1.2),
        &Vector3::new(0.1, 0.2, 0.3),
        &Vector3::new(0.7, -0.4, 1.1),
        &Vector3::new(-0.5, 0.9, 0.2),
    );
    let u = Vector::from_vec(vec![1.0, 2.5, 3.0, 0.5]);
    let (mut fx, mut fu) = (Matrix::zeros(22, 22), Matrix::zeros(22, 4));
    let (mut fx2, mut fu2) = (fx.clone(), fu.clone());
    q.jacobians(&x, &u, &mut fx, &mut fu);
    central_difference_jacobians(&q, &x, &u, &mut fx2, &mut fu2);
    assert!(
        (&fx - &fx2).amax() < 1e-8,
        "f_x differs by {}",
        (&fx - &fx2).amax()
    );
    assert!((&fu - &fu2).amax() < 1e-8);
}

#[test]
fn minimal_error_jacobian_and_hover_linearisation_are_consistent() {
    let q = quad();
    let p0 = Vector3::new(0.0, 0.0, 1.0);
    let x = Quadrotor::state(
        &pose(0.2, -0.1, 0.4),
        &Vector3::new(0.3, 0.1, 0.9),
        &Vector3::new(0.1, 0.2, -0.3),
        &Vector3::new(0.2, 0.0, 0.1),
    );
    let mut je = Matrix::zeros(12, 22);
    minimal_error(&x, &p0, &Matrix3::identity(), Some(&mut je));
    let mut fd = Matrix::zeros(12, 22);
    central_difference(
        |xx, out| out.copy_from(&minimal_error(xx, &p0, &Matrix3::identity(), None)),
        &x,
        &mut fd,
    );
    assert!((&je - &fd).amax() < 1e-9);
    // Near hover, ė = J_e(x) f(x, u0 + δu) ≈ A e + B δu to first order.
    let lin = q.hover_linearization();
    let u0 = q.hover_control();
    let eps = 1e-5;
    let x = Quadrotor::state(
        &pose(eps, -2.0 * eps, 0.5 * eps),
        &(p0 + Vector3::new(eps, 0.0, -eps)),
        &Vector3::new(eps, eps, -eps),
        &Vector3::new(-eps, 2.0 * eps, eps),
    );
    let du = Vector::from_vec(vec![eps, -eps, 2.0 * eps, 0.0]);
    let mut f = Vector::zeros(22);
    q.dynamics(&x, &(&u0 + &du), &mut f);
    minimal_error(&x, &p0, &Matrix3::identity(), Some(&mut je));
    let edot = &je * f;
    let e = minimal_error(&x, &p0, &Matrix3::identity(), None);
    let pred = lin.a() * e + lin.b() * du;
    assert!(
        (&edot - &pred).amax() < 1e-8,
        "ė {edot} vs A e + B δu {pred}"
    );
}

#[test]
fn lqr_on_the_minimal_coordinates_returns_the_22d_quadrotor_to_hover() {
    let q = quad();
    let p0 = Vector3::new(0.0, 0.0, 1.0);
    let mut qw = Matrix::identity(12, 12) * 10.0;
    qw[(2, 2)] = 100.0; // height
    let pol = QuadrotorLqr::hover(&q, p0, &qw, &diag(&[0.1; 4])).unwrap();
    let v = pol.lyapunov().unwrap();
    // ∂μ/∂x and ∂V/∂x against central differences (unsaturated state).
    let x = Quadrotor::state(
        &pose(0.02, -0.01, 0.03),
        &Vector3::new(0.01, -0.02, 1.01),
        &Vector3::new(0.01, 0.0, -0.01),
        &Vector3::new(0.0, 0.01, 0.0),
    );
    let (mut mx, mut fd) = (Matrix::zeros(4, 22), Matrix::zeros(4, 22));
    pol.jacobian(&x, &mut mx);
    central_difference(|xx, out| pol.control(xx, out), &x, &mut fd);
    assert!((&mx - &fd).amax() < 1e-6, "∂μ/∂x");
    let mut g = Vector::zeros(22);
    v.gradient(&x, &mut g);
    let mut gfd = Matrix::zeros(1, 22);
    central_difference(|xx, out| out[0] = v.value(xx), &x, &mut gfd);
    assert!((&g - gfd.row(0).transpose()).amax() < 1e-6);
    // Closed loop from a 0.3 rad tilt and a 0.5 m offset, RK4 at 200 Hz for 8 s.
    let mut x = Quadrotor::state(
        &pose(0.3, -0.2, 0.5),
        &Vector3::new(0.5, -0.3, 0.6),
        &Vector3::zeros(),
        &Vector3::zeros(),
    );
    let (mut u, mut next) = (Vector::zeros(4), Vector::zeros(22));
    let mut ws = IntegratorWorkspace::new(22);
    let v0 = v.value(&x);
    for _ in 0..1600 {
        pol.control(&x, &mut u);
        assert!(q.control_bounds().contains(&u));
        Integrator::Rk4.step(&q, &x, &u, 0.005, &mut ws, &mut next);
        std::mem::swap(&mut x, &mut next);
    }
    let (rot, p, _, _) = Quadrotor::split(&x);
    assert!((p - p0).norm() < 1e-3, "position {p}");
    assert!((rot - Matrix3::identity()).amax() < 1e-3, "attitude {rot}");
    assert!(v.value(&x) < 1e-6 * v0);
    // RK4 keeps R orthonormal to integration accuracy over the run.
    assert!((rot.transpose() * rot - Matrix3::identity()).amax() < 1e-8);
}
