//! Running an experiment: every trial (in parallel) with its baselines on the same seed.

use std::time::Instant;

use super::build::Experiment;
use super::file::ConfigError;
use super::trial::RunResult;

/// Set (e.g. by a Ctrl-C handler) to stop running trials at the next step; what ran is kept and
/// written, and the summary says `"interrupted": true`.
pub static INTERRUPT: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Why a run failed after validation.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The config was refused.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// An output could not be written.
    #[error("writing {path}: {message}")]
    Io {
        /// The file or folder.
        path: String,
        /// What went wrong.
        message: String,
    },
    /// A count given to a run or a bench is out of range (`run_with` with 0 trials,
    /// `bench_cycles` with 0 cycles).
    #[error("{what} = {value}: expected {expected}")]
    Argument {
        /// The argument, as the caller named it (`trials`, `cycles`, `block`).
        what: &'static str,
        /// The value given.
        value: usize,
        /// What is accepted.
        expected: &'static str,
    },
    /// The controller refused a state (e.g. the world produced NaN).
    #[error("trial {trial}, t = {t:.3} s: {message}")]
    Control {
        /// The trial.
        trial: usize,
        /// Simulated time \[s\].
        t: f64,
        /// The controller's error.
        message: String,
    },
}

/// Refuses a count of 0 (`what` names it in the error) instead of running one silently.
pub(crate) fn at_least_one(what: &'static str, value: usize) -> Result<(), RunError> {
    match value {
        0 => Err(RunError::Argument {
            what,
            value,
            expected: "at least 1",
        }),
        _ => Ok(()),
    }
}

/// One trial: the KL-E3 run and each baseline's run, on the same seed.
#[derive(Debug, Clone)]
pub struct TrialResult {
    /// KL-E3.
    pub kl_e3: RunResult,
    /// (label, run) per `[baseline]`, in the file's order.
    pub baselines: Vec<(String, RunResult)>,
}

/// All trials.
#[derive(Debug, Clone)]
pub struct Report {
    /// Per trial.
    pub trials: Vec<TrialResult>,
    /// Wall time \[s\].
    pub wall_seconds: f64,
}

impl Experiment {
    /// Runs per trial (KL-E3 plus each baseline).
    pub fn runs_per_trial(&self) -> usize {
        1 + self.baselines.len()
    }

    /// Runs every trial (in parallel) and its baseline; `trials`/`seed` override `[run]`.
    pub fn run(&self, trials: Option<usize>, seed: Option<u64>) -> Result<Report, RunError> {
        self.run_with(trials, seed, &|| {})
    }

    /// Steps per trial run (explore or baseline).
    pub fn steps(&self) -> usize {
        (self.run.duration / self.explore.dt).round() as usize
    }

    /// [`Self::run`] calling `on_step` once per simulated step of every run (for progress).
    pub fn run_with(
        &self,
        trials: Option<usize>,
        seed: Option<u64>,
        on_step: &(dyn Fn() + Sync),
    ) -> Result<Report, RunError> {
        let mut me = self.clone();
        if let Some(t) = trials {
            at_least_one("trials", t)?;
            me.run.trials = t;
        }
        if let Some(s) = seed {
            me.run.seed = s;
        }
        {
            let (w, _) = me.world()?;
            me.check_memory(w.dims().nx, w.dims().nu, me.run.trials)?;
        }
        let started = Instant::now();
        let n = me.run.trials;
        let cores = std::thread::available_parallelism().map_or(1, |v| v.get());
        let threads = cores.min(n);
        // Concurrent trials take the cores first; the planner's line-search threads share the rest.
        me.explore.threads = me.explore.threads.min((cores / threads).max(1));
        let mut out: Vec<Option<Result<TrialResult, RunError>>> = (0..n).map(|_| None).collect();
        std::thread::scope(|scope| {
            let chunks: Vec<Vec<usize>> = (0..threads)
                .map(|t| (0..n).filter(|k| k % threads == t).collect())
                .collect();
            let handles: Vec<_> = chunks
                .into_iter()
                .map(|ks| {
                    let me = &me;
                    scope.spawn(move || {
                        ks.into_iter()
                            .map(|k| (k, me.run_trial(k, on_step)))
                            .collect::<Vec<_>>()
                    })
                })
                .collect();
            for h in handles {
                for (k, r) in h.join().expect("trial thread panicked") {
                    out[k] = Some(r);
                }
            }
        });
        let trials = out
            .into_iter()
            .map(|r| r.expect("every trial ran"))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Report {
            trials,
            wall_seconds: started.elapsed().as_secs_f64(),
        })
    }
}
