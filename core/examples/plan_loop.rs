//! A tight loop of planning cycles at one benchmark size, for profilers:
//! `cargo run --release -p kle3-core --example plan_loop [quad]`.
include!("../benches/support/control_cycle_setup.rs");
fn main() {
    let quad = std::env::args().nth(1).is_some();
    let (mut ctl, x) = ready(&SIZES[usize::from(quad)]);
    let mut t = 0.0;
    let reps = 50_000;
    let t0 = std::time::Instant::now();
    for _ in 0..reps {
        t += 1e3;
        std::hint::black_box(ctl.plan(t, &x, &mut imp).unwrap());
    }
    println!("{:?} per plan", t0.elapsed() / reps);
}
