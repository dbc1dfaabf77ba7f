//! The paper's second experiment (examples/quadrotor_dynamics.toml) as shipped, on 10 of its
//! seeds: KL-E3's data teaches the GP the quadrotor's dynamics better than motor babble, the
//! GP's replacement path is exercised, the quadrotor stays a hovering quadrotor, and MIG(τ)
//! shrinks as the KL weight decays.
//!
//! Margins, from `kle3 run examples/quadrotor_dynamics.toml --trials 100 --seed 100` (seeds
//! 100–199, 30 s each): the paired difference of the final model error (KL-E3 − babble) has mean
//! −0.40 and standard deviation 0.43 per trial, KL-E3 lower in 83/100; the worst tilt is 1.1°
//! and the worst height error 0.021 m; MIG(τ) of the second half is 0.10–0.13 of the first's on
//! seeds 0–9.

use kle3::experiment::Experiment;
use std::path::PathBuf;

#[test]
fn kl_e3_learns_the_quadrotor_better_than_motor_babble_while_hovering() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples/quadrotor_dynamics.toml");
    let exp = Experiment::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let report = exp.run(Some(10), Some(0)).unwrap();
    let num = |v: &serde_json::Value, k: &str| {
        v[k].as_f64()
            .unwrap_or_else(|| panic!("{k} missing in {v}"))
    };
    let mut diffs = Vec::new();
    for t in &report.trials {
        let (e, b) = (&t.kl_e3.summary, &t.baselines[0].1.summary);
        let (ee, eb) = (num(e, "model_error_final"), num(b, "model_error_final"));
        eprintln!(
            "trial {}: model error {ee:.3} vs {eb:.3}, min δ {:.3e} vs {:.3e}, replaced {} / {}",
            e["trial"],
            num(e, "min_stored_delta"),
            num(b, "min_stored_delta"),
            e["learner_replaced"],
            b["learner_replaced"]
        );
        diffs.push(ee - eb);
        // Both learned something: the error fell from its value before any data.
        assert!(
            ee < 0.6 * num(e, "model_error_initial") && eb < 0.6 * num(b, "model_error_initial")
        );
        for s in [e, b] {
            // The budget (80) filled and points were replaced; the Cholesky updates never needed
            // a re-factorisation.
            assert!(num(s, "learner_replaced") > 20.0, "{s}");
            assert_eq!(s["learner_diagnostics"]["refactorisations"], 0.0);
            // Still hovering: tilt ≤ 3° (seen ≤ 1.1°), height within 5 cm (seen ≤ 2.1 cm).
            assert!(
                num(s, "worst_tilt_deg") < 3.0 && num(s, "worst_height_error") < 0.05,
                "{s}"
            );
            assert_eq!(s["state_limits_held"], true);
        }
        // MIG(τ) shrinks as the KL weight decays (second half ≈ 0.1 of the first).
        assert!(
            num(e, "mig_second_half") > 0.5 * num(e, "mig_first_half"),
            "{e}"
        );
    }
    let mean = diffs.iter().sum::<f64>() / diffs.len() as f64;
    let wins = diffs.iter().filter(|d| **d < 0.0).count();
    // 10-trial mean of N(−0.40, 0.43²): standard error 0.14, so −0.1 is 2.2 of them above.
    assert!(mean < -0.1, "mean paired difference {mean}");
    // 83 % wins per trial: 6 or more of 10 with probability ≈ 0.97.
    assert!(wins >= 6, "KL-E3 lower in {wins}/10");
}
