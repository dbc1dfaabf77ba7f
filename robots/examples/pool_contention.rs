//! Two threads evaluating the Jacobians of one `RigidBodyPlant` at once (as the planner's
//! adjoint and line-search workers do, `explore.threads = 2`) against one thread alone and two
//! threads on two separate plants: the per-Jacobian times show whether the plant's two
//! workspace copies (`WorkspacePool`) keep the threads out of each other's way.
//!
//! `cargo run --release -p kle3-robots --example pool_contention`

use kle3_core::{Matrix, Plant, Vector};
use kle3_robots::RigidBodyPlant;
use std::time::Instant;

/// Mean time of `n` Jacobian evaluations at one state \[ns\].
fn per_jacobian(p: &RigidBodyPlant, n: usize) -> f64 {
    let (nx, nu) = (p.dims().nx, p.dims().nu);
    let x = Vector::from_fn(nx, |i, _| 0.1 * i as f64);
    let u = Vector::zeros(nu);
    let mut xdot = Vector::zeros(nx);
    p.dynamics(&x, &u, &mut xdot);
    let (mut fx, mut fu) = (Matrix::zeros(nx, nx), Matrix::zeros(nx, nu));
    let t = Instant::now();
    for _ in 0..n {
        p.jacobians_with_derivative(&x, &u, &xdot, &mut fx, &mut fu);
    }
    t.elapsed().as_nanos() as f64 / n as f64
}

fn main() {
    let d = kle3_robots::urdf_dir();
    let load = || {
        RigidBodyPlant::from_files(
            &d.join("cart_double_pendulum.urdf"),
            Some(&d.join("cart_double_pendulum.toml")),
        )
        .expect("the shipped cart URDF loads")
    };
    let (p, q) = (load(), load());
    let n = 200_000;
    for round in 0..3 {
        let one = per_jacobian(&p, n);
        let pair = |other: &RigidBodyPlant| {
            std::thread::scope(|s| {
                let h = s.spawn(|| per_jacobian(other, n));
                let a = per_jacobian(&p, n);
                (a, h.join().expect("the second thread"))
            })
        };
        let (a, b) = pair(&p);
        let (c, e) = pair(&q);
        println!(
            "round {round}: one thread {one:.0} ns; two threads on one plant {a:.0} / {b:.0} ns; \
             on two plants {c:.0} / {e:.0} ns"
        );
    }
}
