//! ABA and its Jacobians (∂q̈/∂q, ∂q̈/∂q̇) for the half-cheetah (9 dof, with its ground contacts:
//! dual-number RNEA derivatives), the panda arm (9 dof: analytical RNEA derivatives) and the
//! twelve real robots vendored from example-robot-data (`tests/fixtures/urdf/real/`).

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
    ]
    .into_iter()
    .chain(real_robots(&root))
    {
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

fn real_robots(root: &std::path::Path) -> Vec<(&'static str, RigidBodyPlant)> {
    let dir = root.parent().unwrap().join("tests/fixtures/urdf/real");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "urdf"))
        .collect();
    files.sort();
    files
        .into_iter()
        .map(|p| {
            let name: &'static str = Box::leak(
                p.file_stem()
                    .unwrap()
                    .to_string_lossy()
                    .into_owned()
                    .into_boxed_str(),
            );
            (name, RigidBodyPlant::from_files(&p, None).unwrap())
        })
        .collect()
}

criterion_group!(benches, bench);
criterion_main!(benches);
