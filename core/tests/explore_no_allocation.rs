//! No allocation inside a control cycle after warm-up (fast μ⋆ path: diagonal R, box bounds).
//! A counting global allocator watches 300 cycles of a running experiment.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use common::{bimodal, controller, double_integrator_2d, TwoPendulums};
use kle3_core::explore::Kle3Settings;
use kle3_core::{Integrator, IntegratorWorkspace, Plant, Vector};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);
thread_local! {
    /// Counting is on for the thread that runs the controller only: the test harness's own
    /// threads may allocate at any time (once seen as one stray allocation under load).
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

// SAFETY: forwards to the system allocator unchanged; only counts calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.with(Cell::get) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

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
            COUNTING.with(|c| c.set(true));
        }
        ctl.step(i as f64 * 0.01, &x, &mut bimodal, &mut u).unwrap();
        Integrator::Rk4.step(&plant, &x, &u, 0.01, &mut ws, &mut next);
        std::mem::swap(&mut x, &mut next);
    }
    COUNTING.with(|c| c.set(false));
    ALLOCS.swap(0, Ordering::SeqCst)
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
