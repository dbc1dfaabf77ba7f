//! How far one RK4 step per control period (what the planner took on every plant before it took
//! the plant's own substeps; `explore.substeps = 1` still does) is from the plant's own step (`Plant::step`: `contact.substeps` RK4 substeps with contacts) on the
//! half-cheetah from its rest pose with u = 0, over 20 steps of 0.01 s (the gallop's horizon).
//! Usage, from the repository root: cargo run --release -p kle3-robots --example contact_step

use kle3_core::{Integrator, IntegratorWorkspace, Plant, Vector};
use kle3_robots::RigidBodyPlant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let p = RigidBodyPlant::from_files(
        "robots/urdf/half_cheetah.urdf".as_ref(),
        Some("robots/urdf/half_cheetah.toml".as_ref()),
    )?;
    // examples/half_cheetah/gallop_true.toml's initial state.
    let x0 = Vector::from_vec(vec![
        0.0, -0.1194, 0.0461, 0.005, 0.0445, -0.0372, -0.022, -0.1068, -0.1021, 0.0, 0.0, 0.0, 0.0,
        0.0, 0.0, 0.0, 0.0, 0.0,
    ]);
    let (dt, steps) = (0.01, 20);
    let u = Vector::zeros(p.dims().nu);
    let mut ws = IntegratorWorkspace::new(x0.len());
    let (mut a, mut b, mut next) = (x0.clone(), x0.clone(), x0.clone());
    let mut worst = vec![0.0f64; x0.len()];
    let mut scale = vec![0.0f64; x0.len()];
    for _ in 0..steps {
        p.step(&a, &u, dt, &mut next);
        std::mem::swap(&mut a, &mut next);
        Integrator::Rk4.step(&p, &b, &u, dt, &mut ws, &mut next);
        std::mem::swap(&mut b, &mut next);
        for i in 0..a.len() {
            worst[i] = worst[i].max((a[i] - b[i]).abs());
            scale[i] = scale[i].max((a[i] - x0[i]).abs());
        }
    }
    println!("{steps} steps of {dt} s, u = 0: max |one RK4 step − the plant's step| (max |x − x0| by the plant's step)");
    for (i, name) in p.dims().state_names.iter().enumerate() {
        println!("  {name:12} {:.2e} ({:.2e})", worst[i], scale[i]);
    }
    Ok(())
}
