//! What KL-E3 is compared with on the same seed: the policy alone, the policy with a fixed
//! fraction of noise, or with noise matched to the trial's KL-E3 run.

use serde_json::json;

use super::build::Experiment;
use super::run::{RunError, TrialResult, INTERRUPT};
use super::trial::{RunKind, RunResult};

/// A baseline run's kind (built by the `[baseline]` specs in `builtin/baseline/`).
#[derive(Debug, Clone)]
pub enum Baseline {
    /// The equilibrium policy alone.
    PolicyOnly,
    /// Uniform noise of ± fraction·(range/2) on each bounded control.
    Noise {
        /// The fraction of half the control range, in [0, 1].
        fraction: f64,
    },
    /// Uniform noise matched to the trial's KL-E3 run, per control: the same mean |u| (total
    /// control effort; the amplitude is found by fixed-point iteration on re-runs) or the same
    /// mean |u − μ(x)| (what the run added to the policy).
    MatchedNoise {
        /// Match mean |u| (true) or mean |u − μ(x)| (false).
        total_effort: bool,
    },
}

/// Fixed-point iterations for `matched_noise` with `match = "effort"`, and the relative
/// tolerance at which they stop.
const MATCH_ITERATIONS: usize = 8;
const MATCH_TOLERANCE: f64 = 0.01;

impl Experiment {
    /// A trial: its KL-E3 run, then each baseline on the same seed.
    pub(super) fn run_trial(
        &self,
        k: usize,
        on_step: &(dyn Fn() + Sync),
    ) -> Result<TrialResult, RunError> {
        let kl_e3 = self.run_one(k, RunKind::Explore, on_step)?;
        let mut baselines = Vec::new();
        for (label, b) in &self.baselines {
            let run = match b {
                Baseline::PolicyOnly | Baseline::Noise { .. } => {
                    self.run_one(k, RunKind::Baseline(b, None), on_step)?
                }
                Baseline::MatchedNoise { total_effort } => {
                    self.matched_noise(k, b, *total_effort, &kl_e3, on_step)?
                }
            };
            baselines.push((label.clone(), run));
        }
        Ok(TrialResult { kl_e3, baselines })
    }

    /// The matched-noise baseline of trial `k`. Uniform noise ±aₖ has mean |noise| aₖ/2, so
    /// matching the perturbation takes aₖ = 2·mean|u − μ(x)| of the KL-E3 run; matching the total
    /// effort starts there and iterates aₖ ← aₖ·target/achieved (mean |u| grows monotonically
    /// with aₖ) until within 1 % or 8 re-runs. The summary records target, achieved and runs.
    fn matched_noise(
        &self,
        k: usize,
        b: &Baseline,
        total_effort: bool,
        kl_e3: &RunResult,
        on_step: &(dyn Fn() + Sync),
    ) -> Result<RunResult, RunError> {
        let effort = |r: &RunResult| -> Vec<f64> {
            r.summary["mean_effort"]
                .as_array()
                .map(|a| a.iter().map(|v| v.as_f64().unwrap_or(f64::NAN)).collect())
                .unwrap_or_default()
        };
        let mut a: Vec<f64> = kl_e3.mean_perturbation.iter().map(|m| 2.0 * m).collect();
        let target = if total_effort {
            effort(kl_e3)
        } else {
            kl_e3.mean_perturbation.clone()
        };
        let mut runs = 1;
        // The first run advances the progress bar; re-runs are not counted in it.
        let silent: &(dyn Fn() + Sync) = &|| {};
        let mut run = self.run_one(k, RunKind::Baseline(b, Some(&a)), on_step)?;
        while total_effort && runs < MATCH_ITERATIONS {
            let got = effort(&run);
            let off = target
                .iter()
                .zip(&got)
                .map(|(t, g)| ((g - t) / t.max(1e-12)).abs())
                .fold(0.0, f64::max);
            if off.is_nan()
                || off <= MATCH_TOLERANCE
                || INTERRUPT.load(std::sync::atomic::Ordering::Relaxed)
            {
                break;
            }
            for ((ai, t), g) in a.iter_mut().zip(&target).zip(&got) {
                if *g > 0.0 && g.is_finite() {
                    *ai *= t / g;
                }
            }
            runs += 1;
            run = self.run_one(k, RunKind::Baseline(b, Some(&a)), silent)?;
        }
        let achieved = if total_effort {
            effort(&run)
        } else {
            run.mean_perturbation.clone()
        };
        run.summary["matched"] = json!({
            "quantity": if total_effort { "mean |u|" } else { "mean |u - mu(x)|" },
            "target": target,
            "achieved": achieved,
            "noise_amplitude": a,
            "runs": runs,
        });
        Ok(run)
    }
}
