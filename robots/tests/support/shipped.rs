// Shipped robots and a controller planning with the URDF cart double pendulum, shared by
// kle3-robots' tests and benches through `include!`.
use kle3_core::explore::{Kle3Controller, Kle3Settings, SearchDomain};
use kle3_core::{Integrator, LqrPolicy, Matrix, Plant, QuadraticCost, Vector};
use kle3_robots::{urdf_dir, RigidBodyPlant};

/// `robots/urdf/<name>.urdf` with its robot config `<name>.toml`.
#[allow(dead_code)]
fn shipped(name: &str) -> RigidBodyPlant {
    let root = urdf_dir();
    RigidBodyPlant::from_files(
        &root.join(format!("{name}.urdf")),
        Some(&root.join(format!("{name}.toml"))),
    )
    .unwrap()
}

/// KL-E3 planning with the nonlinear URDF cart double pendulum as model (RK4, exact
/// Jacobians): LQR with the paper's weights (cart 1), T = 0.2 s at step `dt` [s], 20 samples,
/// coverage of the cart position, R = 20 for μ⋆.
#[allow(dead_code)]
fn cart_controller(dt: f64) -> Kle3Controller {
    let model = shipped("cart_double_pendulum");
    let d = model.dims().clone();
    let (nx, nu) = (d.nx, d.nu);
    let q = Matrix::from_diagonal(&Vector::from_vec(vec![1.0, 50.0, 50.0, 50.0, 700.0, 700.0]));
    let policy = LqrPolicy::about(
        &model,
        &Vector::zeros(nx),
        &Vector::zeros(nu),
        &q,
        &(Matrix::identity(nu, nu) * 0.01),
    )
    .unwrap();
    let cost = QuadraticCost::new(
        Matrix::zeros(nx, nx),
        Matrix::zeros(nu, nu),
        Matrix::zeros(nx, nx),
        Vector::zeros(nx),
        Vector::zeros(nu),
    )
    .unwrap();
    let domain = SearchDomain::new(&d, &[("cart_slider", -1.0, 1.0)]).unwrap();
    let settings = Kle3Settings {
        dt,
        horizon: 0.2,
        samples: 20,
        kl_weight: 10.0,
        integrator: Integrator::Rk4,
        ..Default::default()
    };
    Kle3Controller::new(
        Box::new(model),
        Box::new(policy),
        Box::new(cost),
        domain,
        &(Matrix::identity(1, 1) * 0.1),
        &(Matrix::identity(nu, nu) * 20.0),
        settings,
    )
    .unwrap()
}

/// The importance of the cart tests: a bump at 0.5 m.
#[allow(dead_code)]
fn cart_importance(s: &[Vector], out: &mut [f64]) {
    for (o, si) in out.iter_mut().zip(s) {
        *o = (-(si[0] - 0.5).powi(2) * 4.0).exp();
    }
}
