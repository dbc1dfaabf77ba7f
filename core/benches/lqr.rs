//! Riccati solver timings: CARE and DARE at the quadrotor size (n = 22, m = 4) and at the cart
//! double pendulum size (n = 6, m = 1), on seeded random stabilisable systems.

use criterion::{criterion_group, criterion_main, Criterion};
use kle3_core::{solve_care, solve_dare, Matrix};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_system(n: usize, m: usize, seed: u64) -> (Matrix, Matrix, Matrix, Matrix) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut normal = |r, c| Matrix::from_fn(r, c, |_, _| rng.random_range(-1.0..1.0));
    let a = normal(n, n) * (3.0 / (n as f64).sqrt());
    let b = normal(n, m);
    let l = normal(n, n);
    let q = &l * l.transpose() + Matrix::identity(n, n) * 0.1;
    let lr = normal(m, m);
    let r = &lr * lr.transpose() + Matrix::identity(m, m);
    (a, b, q, r)
}

fn bench(c: &mut Criterion) {
    for (n, m) in [(22, 4), (6, 1)] {
        let (a, b, q, r) = random_system(n, m, 7);
        c.bench_function(&format!("care n={n} m={m}"), |bch| {
            bch.iter(|| solve_care(&a, &b, &q, &r).expect("solvable"))
        });
        let ad = &a
            * (0.9
                / a.complex_eigenvalues()
                    .iter()
                    .map(|l| l.norm())
                    .fold(0.0, f64::max))
            * 1.3;
        c.bench_function(&format!("dare n={n} m={m}"), |bch| {
            bch.iter(|| solve_dare(&ad, &b, &q, &r).expect("solvable"))
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
