//! One KL-E3 planning cycle at the two sizes of the issue:
//! - cart double pendulum: n = 6, m = 1, H = 100 (T = 0.2 s at 500 Hz), N = 20, 100 remembered
//!   points, 1-D domain (cart position), linear planning model;
//! - quadrotor: n = 22, m = 4, H = 20, N = 100, 20 remembered points, 22-D domain.
//!
//! Each iteration plans from a fresh state (no window committed), so it measures the full cycle:
//! samples, importance, rollout, adjoint, μ⋆, MIG, τ and the line search.

use criterion::{criterion_group, criterion_main, Criterion};

include!("support/control_cycle_setup.rs");

fn bench(c: &mut Criterion) {
    for (name, n, m, dt, horizon, samples, mem, dd) in [
        (
            "cycle cart-double-pendulum size (n=6 m=1 H=100 N=20)",
            6,
            1,
            0.002,
            0.2,
            20,
            100,
            1,
        ),
        (
            "cycle quadrotor size (n=22 m=4 H=20 N=100)",
            22,
            4,
            0.005,
            0.1,
            100,
            20,
            22,
        ),
    ] {
        let mut ctl = controller(n, m, dt, horizon, samples, mem, dd);
        let x = Vector::from_fn(n, |i, _| 0.1 * ((i as f64) * 0.7).sin());
        let mut u = Vector::zeros(m);
        // Fill the memory with visited points.
        for i in 0..mem {
            let xi = &x * (1.0 - i as f64 / mem as f64);
            ctl.remember(&xi, &u);
        }
        let mut t = 0.0;
        c.bench_function(name, |bch| {
            bch.iter(|| {
                // A time far past any committed window, so every iteration plans.
                t += 1e3;
                ctl.plan(t, &x, &mut imp).unwrap();
                ctl.control(t, &x, &mut u);
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
