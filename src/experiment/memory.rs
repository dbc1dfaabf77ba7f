//! What a run will allocate, estimated from the file before anything is built: every quantity
//! that sizes an allocation (horizon, memory window, samples, budget, duration, trials) is
//! checked against a stated limit, so that a typo (`horizon = 1e9`) is an error naming the
//! field and the memory it would take — not an abort inside an allocator.

use super::build::Experiment;
use super::file::ConfigError;

/// One term of the estimate: (section, field, its value as written, bytes).
pub type Term = (&'static str, &'static str, String, f64);

/// The default limit: half the machine's memory (`/proc/meminfo`), or 8 GiB when unknown.
pub fn default_limit_bytes() -> f64 {
    let total = std::fs::read_to_string("/proc/meminfo").ok().and_then(|t| {
        t.lines()
            .find(|l| l.starts_with("MemTotal:"))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|kb| kb.parse::<f64>().ok())
            .map(|kb| kb * 1024.0)
    });
    total.map_or(8.0 * GIB, |b| b / 2.0)
}

pub(crate) const GIB: f64 = 1024.0 * 1024.0 * 1024.0;

pub(crate) fn human(bytes: f64) -> String {
    // 2⁶⁴ bytes (16 EiB) is all a 64-bit machine can address; beyond it the number (up to
    // 1e284 EiB for `memory = 1e300`) says nothing more.
    if bytes >= 2f64.powi(64) {
        return "more than can be addressed".into();
    }
    let units = ["B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"];
    let mut v = bytes;
    let mut k = 0;
    while v >= 1024.0 && k + 1 < units.len() {
        v /= 1024.0;
        k += 1;
    }
    if v.is_finite() {
        format!("{v:.1} {}", units[k])
    } else {
        "more than can be addressed".into()
    }
}

/// An estimate as a phrase: "about 1.2 GiB", or "more than can be addressed".
pub(crate) fn about(bytes: f64) -> String {
    match bytes < 2f64.powi(64) {
        true => format!("about {}", human(bytes)),
        false => human(bytes),
    }
}

/// Where a limit comes from, for the messages: `[section] memory_limit_gib = g` as given, or
/// the default and how to raise it.
pub(crate) fn limit_text(section: &str, limit_gib: Option<f64>) -> String {
    match limit_gib {
        Some(g) => format!("[{section}] memory_limit_gib = {g}"),
        None => format!("half this machine's memory; raise it with [{section}] memory_limit_gib"),
    }
}

/// A value as the estimate's message shows it: as Rust prints it, but in exponent form from
/// 10¹⁵ on (`1e308`, not its 309 digits) and below 10⁻⁴ (`1e-9`, not `0.000000001`).
pub(crate) fn shown(v: f64) -> String {
    match v.abs() >= 1e15 || (v != 0.0 && v.abs() < 1e-4) {
        true => format!("{v:e}"),
        false => format!("{v}"),
    }
}

/// The values that size a run's allocations, as the estimate reads them ([`Experiment::sizes`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sizes {
    /// `[explore] dt` \[s\].
    pub dt: f64,
    /// `[explore] horizon` \[s\].
    pub horizon: f64,
    /// `[explore] memory` \[s\].
    pub memory: f64,
    /// `[explore] samples`.
    pub samples: f64,
    /// `[learner] budget`, when the learner has one.
    pub budget: Option<f64>,
    /// `[run] duration` \[s\].
    pub duration: f64,
    /// Trials.
    pub trials: f64,
}

/// A `budget` for the message's "what if" when the file's is too large (a budget has no
/// default): the shipped experiments keep 40–300 points.
const MODEST_BUDGET: f64 = 100.0;

impl Experiment {
    /// The sizes of this experiment with `trials` trials.
    pub fn sizes(&self, trials: usize) -> Sizes {
        let e = &self.explore;
        Sizes {
            dt: e.dt,
            horizon: e.horizon,
            memory: e.memory,
            samples: e.samples as f64,
            budget: self
                .file
                .table("learner")
                .and_then(|l| l.get("budget"))
                .and_then(|v| v.as_integer().map(|i| i as f64).or(v.as_float())),
            duration: self.run.duration,
            trials: trials as f64,
        }
    }

    /// The estimate's terms for `trials` trials of a world with nx states and nu controls (f64
    /// arithmetic: no overflow however large the values).
    pub fn memory_terms(&self, nx: usize, nu: usize, trials: usize) -> Vec<Term> {
        self.terms_for(&self.sizes(trials), nx, nu)
    }

    /// [`Self::memory_terms`] for the sizes `z`.
    fn terms_for(&self, z: &Sizes, nx: usize, nu: usize) -> Vec<Term> {
        let (nx, nu) = (nx as f64, nu as f64);
        let d = self.coverage.domain.len() as f64;
        let h = (z.horizon / z.dt).round();
        let mem = (z.memory / z.dt).round();
        let n = z.samples;
        let steps = (z.duration / z.dt).round();
        let runs = self.runs_per_trial() as f64;
        let f = 8.0;
        // The controller keeps per horizon step the state, control, Jacobians and adjoint
        // (two controllers per trial thread: the run's and the certificate's counterfactual).
        let per_step = f * (3.0 * nx * nx + 3.0 * nx * nu + 12.0 * (nx + nu) + n);
        let mut t = vec![
            ("explore", "horizon", shown(z.horizon), 2.0 * h * per_step),
            (
                "explore",
                "memory",
                shown(z.memory),
                2.0 * mem * f * (d + n + 4.0),
            ),
            (
                "explore",
                "samples",
                shown(z.samples),
                2.0 * n * f * (3.0 * d + h + mem + 8.0),
            ),
        ];
        if let Some(b) = z.budget {
            let inputs = self.learner.as_ref().map_or(1, |l| l.inputs.len()) as f64;
            t.push((
                "learner",
                "budget",
                shown(b),
                runs * f * (4.0 * b * b + 4.0 * b * (inputs + nx + n)),
            ));
        }
        // Every step of every run of every trial is kept until the outputs are written: one
        // trial's under `duration`, the others' under `trials`.
        let record = f * (nx + nu + 16.0);
        t.push(("run", "duration", shown(z.duration), runs * steps * record));
        let more = (z.trials - 1.0).max(0.0);
        t.push((
            "run",
            "trials",
            shown(z.trials),
            more * runs * steps * record,
        ));
        t
    }

    /// Refuses a run whose estimate exceeds the limit (`[run] memory_limit_gib`, default half the
    /// machine's memory). It blames the field whose default (for `budget`, which has none,
    /// 100 points) would lower the estimate most — `samples = 1e9` inflates the
    /// learner's term too, `dt = 1e-9` every term, so the largest term would blame the wrong
    /// field — and says what the estimate would be then.
    pub fn check_memory(&self, nx: usize, nu: usize, trials: usize) -> Result<(), ConfigError> {
        let z = self.sizes(trials);
        // NaN (0 × ∞: no further trial of infinitely many steps) counts as too much: under
        // total_cmp x86's negative NaN would sort below every estimate.
        let total_of = |z: &Sizes| {
            let t = self.terms_for(z, nx, nu).iter().map(|t| t.3).sum::<f64>();
            if t.is_nan() {
                f64::INFINITY
            } else {
                t
            }
        };
        let total = total_of(&z);
        let limit = self
            .run
            .memory_limit_gib
            .map_or_else(default_limit_bytes, |g| g * GIB);
        if total.is_finite() && total <= limit {
            return Ok(());
        }
        let d = kle3_core::explore::Kle3Settings::default();
        let run = super::build::RunSpec::default();
        // (section, field, its value, the value tried, how it is named, the sizes with it).
        // (section, field, its value, the value tried, how that is named, how to set it).
        type Set = fn(&mut Sizes, f64);
        let mut tries: Vec<(&str, &str, f64, f64, &str, Set)> = [
            ("explore", "dt", z.dt, d.dt, (|s, v| s.dt = v) as Set),
            ("explore", "horizon", z.horizon, d.horizon, |s, v| {
                s.horizon = v
            }),
            ("explore", "memory", z.memory, d.memory, |s, v| s.memory = v),
            ("explore", "samples", z.samples, d.samples as f64, |s, v| {
                s.samples = v
            }),
            ("run", "duration", z.duration, run.duration, |s, v| {
                s.duration = v
            }),
            ("run", "trials", z.trials, 1.0, |s, v| s.trials = v),
        ]
        .into_iter()
        .map(|(s, f, v, t, set)| (s, f, v, t, "its default", set))
        .collect();
        if let Some(b) = z.budget {
            let modest = MODEST_BUDGET.min(b);
            tries.push(("learner", "budget", b, modest, "a modest budget", |s, v| {
                s.budget = Some(v)
            }));
        }
        let (section, field, value, tried, named, lowered) = tries
            .into_iter()
            .map(|(s, f, v, t, n, set)| {
                let mut with = z;
                set(&mut with, t);
                (s, f, v, t, n, total_of(&with))
            })
            .min_by(|a, b| a.5.total_cmp(&b.5))
            .expect("candidates");
        let limit_text = limit_text("run", self.run.memory_limit_gib);
        Err(self.file.error(
            section,
            format!(
                "[{section}] {field} = {}: the run would need {} ({} with {field} = {}, {named}); the limit is {} ({limit_text})",
                shown(value),
                about(total),
                about(lowered),
                shown(tried),
                human(limit)
            ),
        ))
    }
}
