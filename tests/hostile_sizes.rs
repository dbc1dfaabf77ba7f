//! Sizes that would exhaust memory or run no step: refused before anything is allocated, naming
//! the field at fault and the memory it would take (each once an allocator abort or a wrong
//! field), with a regression test named after it.

#[path = "support/edits.rs"]
mod edits;
use edits::*;

#[test]
fn sizes_that_would_abort_an_allocator_are_refused_with_the_memory_they_would_take() {
    for (old, new, field) in [
        (
            "duration = 40.0",
            "duration = 1e12",
            "[run] duration = 1000000000000",
        ),
        (
            "horizon = 0.6",
            "horizon = 1e9",
            "[explore] horizon = 1000000000",
        ),
        (
            "memory = 2.0",
            "memory = 1e9",
            "[explore] memory = 1000000000",
        ),
        (
            "samples = 100",
            "samples = 1000000000000",
            "[explore] samples = 1000000000000",
        ),
        (
            "trials = 1",
            "trials = 100000000000",
            "[run] trials = 100000000000",
        ),
    ] {
        let e = refused(POINT, &[(old, new)]);
        assert!(
            e.message.contains(field)
                && e.message.contains("would need about")
                && e.message.contains("the limit is"),
            "{new}: {e}"
        );
    }
    let e = refused(
        "quadrotor_dynamics.toml",
        &[("budget = 80", "budget = 1000000000")],
    );
    assert!(e.message.contains("[learner] budget = 1000000000"), "{e}");
    // The limit is stated and can be raised.
    let e = refused(
        POINT,
        &[("trials = 1", "trials = 1\nmemory_limit_gib = 1e-6")],
    );
    assert!(e.message.contains("memory_limit_gib = 0.000001"), "{e}");
}

#[test]
fn a_size_that_inflates_another_fields_term_is_blamed_itself() {
    // `samples = 1e9` was blamed on "[learner] budget = 80" (the learner's term, which grows
    // with the samples, was the largest), `dt = 1e-9` on "[run] duration = 30" and shown as
    // 0.000000001; `memory = 1e300` gave "about 5828670879…(280 more digits).0 EiB".
    let quad = "quadrotor_dynamics.toml";
    for (old, new, blamed) in [
        (
            "samples = 100",
            "samples = 1000000000",
            "[explore] samples = 1000000000: the run would need about ",
        ),
        (
            "dt = 0.005",
            "dt = 1e-9",
            "[explore] dt = 1e-9: the run would need about",
        ),
        (
            "memory = 0.1",
            "memory = 1e300",
            "[explore] memory = 1e300: the run would need more than can be addressed (about ",
        ),
    ] {
        let e = refused(quad, &[(old, new)]);
        assert!(e.message.contains(blamed), "{new}: {e}");
        assert!(
            e.message.contains("its default); the limit is"),
            "{new}: {e}"
        );
        assert!(!e.message.contains("EiB"), "{new}: {e}");
    }
}

#[test]
fn a_duration_shorter_than_one_control_period_is_refused_not_run_with_no_steps() {
    // duration = 0.005 at dt = 0.02 rounded to 0 steps and wrote empty results.
    let e = refused(POINT, &[("duration = 40.0", "duration = 0.005")]);
    assert!(
        e.message.contains(
            "[run] duration = 0.005: expected at least one control period ([explore] dt = 0.02 s)"
        ),
        "{e}"
    );
}

#[test]
fn a_duration_too_long_to_address_is_shown_as_written_and_said_to_be_unaddressable() {
    // It read "[run] duration = 1000…(309 digits): the run would need about more than can be
    // addressed".
    let e = refused(POINT, &[("duration = 40.0", "duration = 1e308")]);
    assert!(
        e.message.contains(
            "[run] duration = 1e308: the run would need more than can be addressed (about "
        ) && e
            .message
            .contains(" with duration = 10, its default); the limit is"),
        "{e}"
    );
}

#[test]
fn a_training_too_large_for_memory_is_refused_naming_the_field_not_an_allocator_abort() {
    // `iterations = 1e12` and `directions = 1e11` aborted in the allocator ("memory allocation
    // of 40000000000000 bytes failed") before any rollout.
    for (old, new, field) in [
        (
            "iterations = 40",
            "iterations = 1000000000000",
            "[train] iterations = 1000000000000",
        ),
        (
            "directions = 8",
            "directions = 100000000000",
            "[train] directions = 100000000000",
        ),
        (
            "episode = 3.0",
            "episode = 90000.0",
            "[train] episode = 90000",
        ),
    ] {
        let e = train_refused(old, new);
        assert!(
            e.message.contains(field)
                && e.message.contains("the training would need about")
                && e.message.contains("its default); the limit is"),
            "{new}: {e}"
        );
    }
    let e = train_refused(
        "iterations = 40",
        "iterations = 40\nmemory_limit_gib = 1e-9",
    );
    assert!(
        e.message.contains("[train] memory_limit_gib = 0.000000001"),
        "{e}"
    );
    let e = train_refused("iterations = 40", "iterations = 40\nmemory_limit_gib = -1");
    assert!(
        e.message
            .contains("memory_limit_gib = -1: expected a finite value > 0"),
        "{e}"
    );
}
