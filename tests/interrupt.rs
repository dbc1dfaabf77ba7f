//! Ctrl-C (the INTERRUPT flag) stops the runs at the next step: what ran is kept, and the
//! summary and the table say which runs were cut and how far they got. A binary of its own:
//! the flag is process-wide.

use kle3::experiment::{Experiment, INTERRUPT};
use std::path::PathBuf;
use std::sync::atomic::Ordering;

#[test]
fn an_interrupted_run_says_so_and_keeps_what_ran() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples/cart_double_pendulum.toml");
    let exp = Experiment::load(&path).unwrap();
    let steps = exp.steps();
    // Interrupt at the 2000th simulated step (of 10 000 per run).
    let count = std::sync::atomic::AtomicUsize::new(0);
    let report = exp
        .run_with(Some(1), Some(0), &|| {
            if count.fetch_add(1, Ordering::Relaxed) == 2000 {
                INTERRUPT.store(true, Ordering::Relaxed);
            }
        })
        .unwrap();
    INTERRUPT.store(false, Ordering::Relaxed);
    let e = &report.trials[0].kl_e3;
    assert_eq!(e.summary["interrupted"], true);
    assert!(
        e.records.len() < steps && e.records.len() > 1000,
        "{}",
        e.records.len()
    );
    assert_eq!(e.summary["steps_run"], e.records.len());
    assert_eq!(e.summary["steps"], steps);
    let note = report.interrupted_runs().expect("the report knows");
    assert!(note.contains("kl_e3 trial 0 after"), "{note}");
    assert!(report.table().contains("INTERRUPTED"), "{}", report.table());
    // An uninterrupted run does not claim to be cut.
    let full = exp.run(Some(1), Some(0)).unwrap();
    assert!(full.interrupted_runs().is_none());
    assert!(!full.table().contains("INTERRUPTED"));
    assert_eq!(full.trials[0].kl_e3.summary["steps_run"], steps);
}

#[test]
fn kle3_bench_of_an_experiment_with_a_stop_rule_times_full_planning_cycles() {
    // The shipped cart experiment stops exploring at 15 s; the bench plans at later times and
    // timed only the stop check (0.1 µs) until the rule was lifted for it.
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples/cart_double_pendulum.toml");
    let exp = Experiment::load(&path).unwrap();
    let b = exp.bench_cycles(30).unwrap();
    assert_eq!(b.times_us.len(), 30);
    assert_eq!(b.cycles_that_planned, 30);
}
