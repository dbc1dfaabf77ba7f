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
    match bytes.is_finite() {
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
/// 10¹⁵ on (`1e308`, not its 309 digits).
pub(crate) fn shown(v: f64) -> String {
    match v.abs() >= 1e15 {
        true => format!("{v:e}"),
        false => format!("{v}"),
    }
}

impl Experiment {
    /// The estimate's terms for `trials` trials of a world with nx states and nu controls (f64
    /// arithmetic: no overflow however large the values).
    pub fn memory_terms(&self, nx: usize, nu: usize, trials: usize) -> Vec<Term> {
        let e = &self.explore;
        let (nx, nu) = (nx as f64, nu as f64);
        let d = self.coverage.domain.len() as f64;
        let h = (e.horizon / e.dt).round();
        let mem = (e.memory / e.dt).round();
        let n = e.samples as f64;
        let steps = (self.run.duration / e.dt).round();
        let runs = self.runs_per_trial() as f64;
        let f = 8.0;
        // The controller keeps per horizon step the state, control, Jacobians and adjoint
        // (two controllers per trial thread: the run's and the certificate's counterfactual).
        let per_step = f * (3.0 * nx * nx + 3.0 * nx * nu + 12.0 * (nx + nu) + n);
        let mut t = vec![
            ("explore", "horizon", shown(e.horizon), 2.0 * h * per_step),
            (
                "explore",
                "memory",
                shown(e.memory),
                2.0 * mem * f * (d + n + 4.0),
            ),
            (
                "explore",
                "samples",
                format!("{}", e.samples),
                2.0 * n * f * (3.0 * d + h + mem + 8.0),
            ),
        ];
        if let Some(b) = self
            .file
            .table("learner")
            .and_then(|l| l.get("budget"))
            .and_then(|v| v.as_integer().map(|i| i as f64).or(v.as_float()))
        {
            let inputs = self.learner.as_ref().map_or(1, |l| l.inputs.len()) as f64;
            t.push((
                "learner",
                "budget",
                format!("{b}"),
                runs * f * (4.0 * b * b + 4.0 * b * (inputs + nx + n)),
            ));
        }
        // Every step of every run of every trial is kept until the outputs are written: one
        // trial's under `duration`, the others' under `trials`.
        let record = f * (nx + nu + 16.0);
        t.push((
            "run",
            "duration",
            shown(self.run.duration),
            runs * steps * record,
        ));
        let more = trials.saturating_sub(1) as f64;
        t.push((
            "run",
            "trials",
            format!("{trials}"),
            more * runs * steps * record,
        ));
        t
    }

    /// Refuses a run whose estimate exceeds the limit (`[run] memory_limit_gib`, default half the
    /// machine's memory), naming the largest term's field and value.
    pub fn check_memory(&self, nx: usize, nu: usize, trials: usize) -> Result<(), ConfigError> {
        let terms = self.memory_terms(nx, nu, trials);
        let total: f64 = terms.iter().map(|t| t.3).sum();
        let limit = self
            .run
            .memory_limit_gib
            .map_or_else(default_limit_bytes, |g| g * GIB);
        if total.is_finite() && total <= limit {
            return Ok(());
        }
        let (section, field, value, bytes) = terms
            .iter()
            .max_by(|a, b| a.3.total_cmp(&b.3))
            .cloned()
            .expect("terms");
        let limit_text = limit_text("run", self.run.memory_limit_gib);
        Err(self.file.error(
            section,
            format!(
                "[{section}] {field} = {value}: the run would need {} ({} for this term alone); the limit is {} ({limit_text})",
                about(total),
                about(bytes),
                human(limit)
            ),
        ))
    }
}
