//! One KL-E3 planning cycle with a nonlinear URDF robot as the planning model (the cart double
//! pendulum: RK4 through ABA, exact Jacobians from the RNEA derivatives, four per step in the
//! adjoint), at the paper's horizon T = 0.2 s with dt = 0.01 s (H = 20) and at 500 Hz (H = 100).

use criterion::{criterion_group, criterion_main, Criterion};
use kle3_core::explore::{Kle3Controller, Kle3Settings, SearchDomain};
use kle3_core::{Integrator, LqrPolicy, Matrix, Plant, QuadraticCost, Vector};
use kle3_robots::{urdf_dir, RigidBodyPlant};

fn cart() -> RigidBodyPlant {
    let root = urdf_dir();
    RigidBodyPlant::from_files(
        &root.join("cart_double_pendulum.urdf"),
        Some(&root.join("cart_double_pendulum.toml")),
    )
    .unwrap()
}

fn controller(dt: f64) -> Kle3Controller {
    let model = cart();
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
        memory: 0.2,
        samples: 20,
        kl_weight: 10.0,
        integrator: Integrator::Rk4,
        ..Default::default()
    };
    let mut ctl = Kle3Controller::new(
        Box::new(model),
        Box::new(policy),
        Box::new(cost),
        domain,
        &(Matrix::identity(1, 1) * 0.1),
        &(Matrix::identity(nu, nu) * 20.0),
        settings,
    )
    .unwrap();
    let x = Vector::from_vec(vec![0.0, 0.02, -0.03, 0.0, 0.0, 0.0]);
    let u = Vector::zeros(nu);
    for i in 0..ctl.horizon_steps() {
        ctl.remember(&(&x * (i as f64 * 0.05)), &u);
    }
    ctl
}

fn bench(c: &mut Criterion) {
    let x = Vector::from_vec(vec![0.0, 0.02, -0.03, 0.0, 0.0, 0.0]);
    let mut imp = |s: &[Vector], out: &mut [f64]| {
        for (o, si) in out.iter_mut().zip(s) {
            *o = (-(si[0] - 0.5).powi(2) * 4.0).exp();
        }
    };
    for (dt, name) in [
        (0.01, "cycle urdf cart model (RK4, H=20)"),
        (0.002, "cycle urdf cart model (RK4, H=100)"),
    ] {
        let mut ctl = controller(dt);
        let mut t = 0.0;
        c.bench_function(name, |b| {
            b.iter(|| {
                // A time far past any committed window, so every iteration plans.
                t += 1e3;
                ctl.plan(t, &x, &mut imp).unwrap();
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
