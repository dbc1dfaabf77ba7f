//! Median timings of ABA and of the ABA Jacobians (µs) for a URDF at a fixed state, as JSON.
//! Usage: dynamics_timing URDF [CONFIG]   (used by tools/bench/aba_vs_pinocchio.py)

use kle3_core::{Matrix, Plant, Vector};
use kle3_robots::{aba, Data, RigidBodyPlant};

fn median(mut f: impl FnMut(), reps: usize) -> f64 {
    let mut t = Vec::with_capacity(reps);
    for _ in 0..reps {
        let s = std::time::Instant::now();
        for _ in 0..20 {
            f();
        }
        t.push(s.elapsed().as_secs_f64() * 1e6 / 20.0);
    }
    t.sort_by(f64::total_cmp);
    t[reps / 2]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let urdf = args.get(1).ok_or("usage: dynamics_timing URDF [CONFIG]")?;
    let plant = RigidBodyPlant::from_files(urdf.as_ref(), args.get(2).map(|s| s.as_ref()))?;
    let model = plant.model().clone();
    let n = model.nq();
    let q: Vec<f64> = (0..n).map(|i| 0.3 * (i as f64).sin()).collect();
    let v: Vec<f64> = (0..n).map(|i| 0.5 * (i as f64).cos()).collect();
    let tau: Vec<f64> = (0..n).map(|i| 0.1 * i as f64).collect();
    let mut data = Data::<f64>::new(&model);
    let t_aba = median(|| aba(&model, &mut data, &q, &v, &tau, None), 2000);
    let x = Vector::from_iterator(2 * n, q.iter().chain(&v).copied());
    let u = Vector::zeros(plant.dims().nu);
    let (mut fx, mut fu) = (
        Matrix::zeros(2 * n, 2 * n),
        Matrix::zeros(2 * n, plant.dims().nu),
    );
    let t_jac = median(|| plant.jacobians(&x, &u, &mut fx, &mut fu), 300);
    println!(
        "{}",
        serde_json::json!({"nq": n, "aba_us": t_aba, "aba_jacobians_us": t_jac})
    );
    Ok(())
}
