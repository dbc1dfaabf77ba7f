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
    for size in &SIZES {
        let (mut ctl, x) = ready(size);
        let mut u = Vector::zeros(size.m);
        let mut t = 0.0;
        c.bench_function(size.name, |bch| {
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
