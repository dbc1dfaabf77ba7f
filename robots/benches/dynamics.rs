//! ABA and its Jacobians (∂q̈/∂q, ∂q̈/∂q̇) for the half-cheetah (9 dof, with its ground contacts:
//! dual-number RNEA derivatives) and the panda arm (9 dof: analytical RNEA derivatives).

use criterion::{criterion_group, criterion_main, Criterion};
use kle3_core::{Matrix, Plant, Vector};
use kle3_robots::{aba, urdf_dir, Data, RigidBodyPlant};

fn bench(c: &mut Criterion) {
    let root = urdf_dir();
    let panda = root
        .parent()
        .unwrap()
        .join("tests/fixtures/urdf/panda.urdf");
    for (name, plant) in [
        (
            "half_cheetah",
            RigidBodyPlant::from_files(
                &root.join("half_cheetah.urdf"),
                Some(&root.join("half_cheetah.toml")),
            )
            .unwrap(),
        ),
        ("panda", RigidBodyPlant::from_files(&panda, None).unwrap()),
    ] {
        let model = plant.model().clone();
        let n = model.nq();
        let q: Vec<f64> = (0..n).map(|i| 0.3 * (i as f64).sin()).collect();
        let v: Vec<f64> = (0..n).map(|i| 0.5 * (i as f64).cos()).collect();
        let tau: Vec<f64> = (0..n).map(|i| 0.1 * i as f64).collect();
        let mut data = Data::<f64>::new(&model);
        c.bench_function(&format!("aba {name} ({n} dof)"), |b| {
            b.iter(|| aba(&model, &mut data, &q, &v, &tau, None))
        });
        let x = Vector::from_iterator(2 * n, q.iter().chain(&v).copied());
        let u = Vector::zeros(plant.dims().nu);
        let (mut fx, mut fu) = (
            Matrix::zeros(2 * n, 2 * n),
            Matrix::zeros(2 * n, plant.dims().nu),
        );
        c.bench_function(&format!("aba jacobians {name} ({n} dof)"), |b| {
            b.iter(|| plant.jacobians(&x, &u, &mut fx, &mut fu))
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
