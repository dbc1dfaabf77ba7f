//! Phase timings of one KL-E3 planning cycle at the two benchmark sizes:
//! `cargo run --release -p kle3-core --example cycle_stats`.
include!("../benches/support/control_cycle_setup.rs");
fn main() {
    for (n, m, dt, hz, ns, mem, dd) in [
        (6, 1, 0.002, 0.2, 20, 100, 1),
        (22, 4, 0.005, 0.1, 100, 20, 22),
    ] {
        let mut ctl = controller(n, m, dt, hz, ns, mem, dd);
        let x = Vector::from_fn(n, |i, _| 0.1 * ((i as f64) * 0.7).sin());
        let u = Vector::zeros(m);
        for i in 0..mem {
            ctl.remember(&(&x * (1.0 - i as f64 / mem as f64)), &u);
        }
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
