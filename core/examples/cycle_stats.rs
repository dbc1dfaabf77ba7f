//! Phase timings of one KL-E3 planning cycle at the two benchmark sizes:
//! `cargo run --release -p kle3-core --example cycle_stats`.
include!("../benches/support/control_cycle_setup.rs");
fn main() {
    for size in &SIZES {
        let (mut ctl, x) = ready(size);
        let n = size.n;
        let mut t = 0.0;
        let reps = 2000;
        let t0 = std::time::Instant::now();
        for _ in 0..reps {
            ctl.begin_cycle(&mut imp).unwrap();
        }
        let tb = t0.elapsed() / reps;
        let t0 = std::time::Instant::now();
        for _ in 0..reps {
            std::hint::black_box(ctl.objective(&x));
        }
        let to = t0.elapsed() / reps;
        let mut g = Vector::zeros(n);
        let t0 = std::time::Instant::now();
        for _ in 0..reps {
            std::hint::black_box(ctl.objective_gradient(&x, &mut g));
        }
        let tg = t0.elapsed() / reps;
        let t0 = std::time::Instant::now();
        for _ in 0..reps {
            t += 1e3;
            std::hint::black_box(ctl.plan(t, &x, &mut imp).unwrap());
        }
        let tp = t0.elapsed() / reps;
        println!(
            "n={n}: begin_cycle {tb:?}, objective {to:?}, objective+adjoint {tg:?}, plan {tp:?}"
        );
        for _ in 0..5 {
            t += 1e3;
            let d = ctl.plan(t, &x, &mut imp).unwrap();
            println!(
                "n={n}: iters {} tau {:.4} lambda {:.4} mig {:.3e} qp {:?}",
                d.line_search_iterations,
                d.tau - t,
                d.lambda,
                d.mig_tau,
                d.qp_status
            );
        }
    }
}
