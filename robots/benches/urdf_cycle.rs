//! One KL-E3 planning cycle with a nonlinear URDF robot as the planning model (the cart double
//! pendulum: RK4 through ABA, exact Jacobians from the RNEA derivatives, four per step in the
//! adjoint), at the paper's horizon T = 0.2 s with dt = 0.01 s (H = 20) and at 500 Hz (H = 100).

use criterion::{criterion_group, criterion_main, Criterion};

include!("../tests/support/shipped.rs");

fn bench(c: &mut Criterion) {
    let x = Vector::from_vec(vec![0.0, 0.02, -0.03, 0.0, 0.0, 0.0]);
    let mut imp = cart_importance;
    for (dt, name) in [
        (0.01, "cycle urdf cart model (RK4, H=20)"),
        (0.002, "cycle urdf cart model (RK4, H=100)"),
    ] {
        let mut ctl = cart_controller(dt);
        let u = Vector::zeros(1);
        for i in 0..ctl.horizon_steps() {
            ctl.remember(&(&x * (i as f64 * 0.05)), &u);
        }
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
