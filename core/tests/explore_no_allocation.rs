//! No allocation inside a control cycle after warm-up (fast μ⋆ path: diagonal R, box bounds).
//! A counting global allocator watches 300 cycles of a running experiment.

mod common;

use common::{bimodal, controller, double_integrator_2d, TwoPendulums};
use kle3_core::explore::Kle3Settings;
use kle3_core::{Integrator, IntegratorWorkspace, Plant, Vector};

include!("support/counting_allocator.rs");

fn count_allocations<P: Plant + Clone + 'static>(plant: P, domain: &[&str]) -> usize {
    let settings = Kle3Settings {
        dt: 0.01,
        horizon: 0.3,
        samples: 40,
        kl_weight: 10.0,
        ..Default::default()
    };
    let mut ctl = controller(&plant, domain, 0.05, 0.1, settings);
    let nx = plant.dims().nx;
    let mut ws = IntegratorWorkspace::new(nx);
    let (mut x, mut next, mut u) = (
        Vector::from_element(nx, 0.05),
        Vector::zeros(nx),
        Vector::zeros(plant.dims().nu),
    );
    for i in 0..400 {
        if i == 100 {
            start_counting();
        }
        ctl.step(i as f64 * 0.01, &x, &mut bimodal, &mut u).unwrap();
        Integrator::Rk4.step(&plant, &x, &u, 0.01, &mut ws, &mut next);
        std::mem::swap(&mut x, &mut next);
    }
    stop_counting()
}

#[test]
fn control_cycles_do_not_allocate_after_warm_up() {
    let n = count_allocations(double_integrator_2d(4.0), &["px", "py"]);
    assert_eq!(n, 0, "{n} allocations in 300 cycles (linear model)");
    let n = count_allocations(TwoPendulums::new(20.0), &["q1", "u2"]);
    assert_eq!(
        n, 0,
        "{n} allocations in 300 cycles (nonlinear model, controls in the domain)"
    );
}
