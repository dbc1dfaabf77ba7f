//! Sparse GP timings at the quadrotor learner's size: M = 80 stored points, 10-D inputs.
//! - one `add` at budget (a replacement or a discard, with the max–min check);
//! - one replacement at budget (a point far from all others);
//! - linear-independence importance δ(s) for N = 100 samples.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use kle3_core::gp::{Rbf, SparseGp};
use kle3_core::{ImportanceMeasure, LinearIndependence, Vector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn filled(seed: u64) -> (SparseGp, ChaCha8Rng) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut gp = SparseGp::new(Rbf::isotropic(10, 1.5, 1.0).unwrap(), 1e-3, 80, 3).unwrap();
    while gp.len() < 80 {
        let z = Vector::from_fn(10, |_, _| rng.random_range(-1.0..1.0));
        gp.add(&z, &Vector::from_fn(3, |i, _| z[i].sin())).unwrap();
    }
    (gp, rng)
}

fn bench(c: &mut Criterion) {
    let (gp, mut rng) = filled(1);
    c.bench_function("gp add at budget (M=80, D=10, p=3)", |b| {
        b.iter_batched(
            || {
                let z = Vector::from_fn(10, |_, _| rng.random_range(-1.5..1.5));
                (gp.clone(), z)
            },
            |(mut g, z)| {
                let y = Vector::from_fn(3, |i, _| z[i].cos());
                g.add(&z, &y).unwrap()
            },
            BatchSize::SmallInput,
        )
    });
    // A point far from every stored one (δ = s²): always stored in place of the least
    // independent (a removal, an append and the checks).
    c.bench_function("gp replace at budget (M=80, D=10, p=3)", |b| {
        b.iter_batched(
            || gp.clone(),
            |mut g| {
                let z = Vector::from_element(10, 4.0);
                let out = g.add(&z, &Vector::from_element(3, 0.5)).unwrap();
                assert!(matches!(out, kle3_core::Observed::Replaced { .. }));
                out
            },
            BatchSize::SmallInput,
        )
    });
    let samples: Vec<Vector> = (0..100)
        .map(|_| Vector::from_fn(10, |_, _| rng.random_range(-1.0..1.0)))
        .collect();
    let mut out = vec![0.0; 100];
    c.bench_function(
        "gp linear-independence importance (N=100, M=80, D=10)",
        |b| b.iter(|| LinearIndependence.evaluate(&gp, &samples, &mut out)),
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
