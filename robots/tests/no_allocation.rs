//! The controller planning with a nonlinear URDF model (RK4 through ABA, exact Jacobians from the
//! RNEA derivatives) allocates nothing per cycle after warm-up, like the linear and closed-form
//! models of kle3-core's test; the URDF world's own steps do not allocate either.

include!("../../core/tests/support/counting_allocator.rs");
include!("support/shipped.rs");

#[test]
fn urdf_planning_model_cycles_do_not_allocate_after_warm_up() {
    let world = shipped("cart_double_pendulum");
    let mut ctl = cart_controller(0.01);
    let (nx, nu) = (world.dims().nx, world.dims().nu);
    let mut importance = cart_importance;
    let (mut x, mut next, mut u) = (
        Vector::from_vec(vec![0.0, 0.02, -0.03, 0.0, 0.0, 0.0]),
        Vector::zeros(nx),
        Vector::zeros(nu),
    );
    let mut windows = 0;
    for i in 0..200 {
        if i == 50 {
            start_counting();
        }
        let diag = ctl
            .step(i as f64 * 0.01, &x, &mut importance, &mut u)
            .unwrap();
        windows += usize::from(diag.planned && diag.lambda > 0.0);
        world.step(&x, &u, 0.01, &mut next);
        std::mem::swap(&mut x, &mut next);
    }
    let n = stop_counting();
    assert!(windows > 0, "the controller explored");
    assert!(
        x.iter().all(|v| v.is_finite()) && x[1].abs() < 0.5,
        "upright: {x}"
    );
    assert_eq!(
        n, 0,
        "{n} allocations in 150 cycles with the URDF planning model"
    );
}

#[test]
fn contact_plant_dynamics_steps_and_jacobians_do_not_allocate() {
    // The half-cheetah with its soft ground contacts: dynamics, substepped steps and the
    // dual-number Jacobians of the contact path.
    let plant = shipped("half_cheetah");
    assert!(!plant.contacts().is_empty());
    let d = plant.dims().clone();
    // Torso low enough that the back foot is in contact, moving and sliding (as in the contact
    // Jacobian test).
    let mut x = Vector::zeros(d.nx);
    (x[1], x[2], x[5], x[9], x[10], x[11]) = (-0.15, 0.1, 0.3, 0.5, -0.2, 0.3);
    let u = Vector::from_element(d.nu, 0.1);
    let (mut xdot, mut next) = (Vector::zeros(d.nx), Vector::zeros(d.nx));
    let (mut fx, mut fu) = (Matrix::zeros(d.nx, d.nx), Matrix::zeros(d.nx, d.nu));
    plant.jacobians(&x, &u, &mut fx, &mut fu);
    start_counting();
    for _ in 0..5 {
        plant.dynamics(&x, &u, &mut xdot);
        plant.step(&x, &u, 0.01, &mut next);
        plant.jacobians(&x, &u, &mut fx, &mut fu);
        plant.jacobians_with_derivative(&x, &u, &xdot, &mut fx, &mut fu);
    }
    let n = stop_counting();
    assert!(fx.iter().all(|v| v.is_finite()) && next.iter().all(|v| v.is_finite()));
    assert_eq!(n, 0, "{n} allocations in 5 rounds of half-cheetah calls");
}

#[test]
fn quadrotor_plant_and_its_lqr_do_not_allocate() {
    use kle3_core::EquilibriumPolicy;
    use kle3_robots::{Quadrotor, QuadrotorLqr};
    use nalgebra::{Matrix3, Rotation3, Vector3};
    let quad = Quadrotor::from_files(
        &urdf_dir().join("quadrotor.urdf"),
        &urdf_dir().join("quadrotor.toml"),
    )
    .unwrap();
    let p0 = Vector3::new(0.0, 0.0, 1.0);
    let policy = QuadrotorLqr::hover(
        &quad,
        p0,
        &(Matrix::identity(12, 12) * 10.0),
        &(Matrix::identity(4, 4) * 0.1),
    )
    .unwrap();
    let rot: Matrix3<f64> = *Rotation3::from_scaled_axis(Vector3::new(0.1, -0.2, 0.05)).matrix();
    let x = Quadrotor::state(
        &rot,
        &Vector3::new(0.2, -0.1, 1.1),
        &Vector3::new(0.1, 0.0, -0.1),
        &Vector3::new(0.0, 0.2, 0.0),
    );
    let (mut u, mut xdot) = (Vector::zeros(4), Vector::zeros(22));
    let (mut fx, mut fu) = (Matrix::zeros(22, 22), Matrix::zeros(22, 4));
    let (mut mu_x, mut grad, mut out) =
        (Matrix::zeros(4, 22), Vector::zeros(22), Vector::zeros(22));
    let ubar = Vector::from_element(4, 0.3);
    let v = policy.lyapunov().unwrap();
    start_counting();
    let mut s = 0.0;
    for _ in 0..5 {
        policy.control(&x, &mut u);
        policy.jacobian(&x, &mut mu_x);
        policy.add_jacobian_transpose_product(&x, &ubar, &mut mu_x, &mut out);
        s += v.value(&x) + v.difference(&x, &xdot);
        v.gradient(&x, &mut grad);
        quad.dynamics(&x, &u, &mut xdot);
        quad.jacobians(&x, &u, &mut fx, &mut fu);
        quad.control_matrix(&x, &mut fu);
    }
    let n = stop_counting();
    assert!(s.is_finite() && grad.iter().all(|g| g.is_finite()));
    assert_eq!(
        n, 0,
        "{n} allocations in 5 rounds of quadrotor and LQR calls"
    );
}
