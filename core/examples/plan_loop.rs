//! A tight loop of planning cycles at one benchmark size, for profilers:
//! `cargo run --release -p kle3-core --example plan_loop [quad]`.
include!("../benches/support/control_cycle_setup.rs");
fn main() {
    let quad = std::env::args().nth(1).is_some();
    let (n, m, dt, hz, ns, mem, dd) = if quad {
        (22, 4, 0.005, 0.1, 100, 20, 22)
    } else {
        (6, 1, 0.002, 0.2, 20, 100, 1)
    };
    let mut ctl = controller(n, m, dt, hz, ns, mem, dd);
    let x = Vector::from_fn(n, |i, _| 0.1 * ((i as f64) * 0.7).sin());
    let u = Vector::zeros(m);
    for i in 0..mem {
        ctl.remember(&(&x * (1.0 - i as f64 / mem as f64)), &u);
    }
    let mut t = 0.0;
    let reps = 50_000;
    let t0 = std::time::Instant::now();
    for _ in 0..reps {
        t += 1e3;
        std::hint::black_box(ctl.plan(t, &x, &mut imp).unwrap());
    }
    println!("{:?} per plan", t0.elapsed() / reps);
}
