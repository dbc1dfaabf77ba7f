//! Median time of CRBA and of its first step, the joint transforms, per URDF (fixed base), over
//! 64 configurations cycled (as `../shared/bench/dyn_speed` cycles 256), in ns.
//! Usage, from the repository root:
//!   cargo run --release -p kle3-robots --example crba_timing -- URDF [URDF ...]

use std::hint::black_box;

use kle3_robots::kinematics::update_transforms;
use kle3_robots::{crba, Data, RigidBodyPlant};

/// Median over `reps` batches of 100 calls, ns per call.
fn median(mut f: impl FnMut(), reps: usize) -> f64 {
    let mut t = Vec::with_capacity(reps);
    for _ in 0..reps {
        let s = std::time::Instant::now();
        for _ in 0..100 {
            f();
        }
        t.push(s.elapsed().as_secs_f64() * 1e9 / 100.0);
    }
    t.sort_by(f64::total_cmp);
    t[reps / 2]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let files: Vec<String> = std::env::args().skip(1).collect();
    if files.is_empty() {
        return Err("usage: crba_timing URDF [URDF ...]".into());
    }
    for f in files {
        let plant = RigidBodyPlant::from_files(f.as_ref(), None)?;
        let model = plant.model().clone();
        let n = model.nq();
        let qs: Vec<Vec<f64>> = (0..64)
            .map(|s| {
                (0..n)
                    .map(|i| 1.3 * ((7 * s + 3 * i) as f64).sin())
                    .collect()
            })
            .collect();
        let mut data = Data::<f64>::new(&model);
        let mut k = 0;
        let t_crba = median(
            || {
                k = (k + 1) % qs.len();
                crba(&model, &mut data, black_box(&qs[k]));
                black_box(&data.m);
            },
            3000,
        );
        let t_x = median(
            || {
                k = (k + 1) % qs.len();
                update_transforms(&model, &mut data, black_box(&qs[k]));
                black_box(&data.x_up);
            },
            3000,
        );
        println!("{f}: n = {n}, crba {t_crba:.0} ns, of which joint transforms {t_x:.0} ns");
    }
    Ok(())
}
