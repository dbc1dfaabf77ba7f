//! `kle3 bench`: the planning cycle of an experiment's controller, timed.

use std::time::Instant;

use kle3_core::explore::StageTimes;
use kle3_core::{Learner, Vector};

use super::build::Experiment;
use super::build::Trial;
use super::run::RunError;
use super::trial::NoLearner;

/// One experiment's controller made ready to time: trial 0 at its x(0), with the memory filled
/// as in operation and the stop rules off.
struct Prepared {
    tr: Trial,
    x: Vector,
    /// Planning cycles run so far (each at its own time, 1 s apart: no window is pending).
    cycles: usize,
}

impl Prepared {
    fn new(exp: &Experiment) -> Result<Self, RunError> {
        // Stop rules would end planning at the bench's times: the cycle is timed without them.
        let mut me = exp.clone();
        me.explore.stop_after = None;
        me.explore.stop_importance = None;
        let mut tr = me.build_trial(0)?;
        let x = tr.x0.clone();
        // The memory as in operation: the last `memory` seconds of the model under μ from x(0).
        {
            let (model, policy) = (tr.controller.model(), tr.controller.policy());
            let dt = tr.controller.settings().dt;
            let (mut xk, mut next) = (x.clone(), x.clone());
            let mut u = Vector::zeros(policy.nu());
            let mut visited = Vec::new();
            for _ in 0..tr.controller.settings().memory_points() {
                policy.control(&xk, &mut u);
                visited.push((xk.clone(), u.clone()));
                model.step(&xk, &u, dt, &mut next);
                std::mem::swap(&mut xk, &mut next);
            }
            for (xk, u) in &visited {
                tr.controller.remember(xk, u);
            }
        }
        Ok(Self { tr, x, cycles: 0 })
    }

    /// Plans once from x(0); returns the wall time \[µs\], whether the whole plan ran (not cut
    /// short by a stop rule) and (τ, λ) as bits (to compare two controllers' plans).
    fn cycle(&mut self) -> Result<(f64, bool, (u64, u64)), RunError> {
        self.cycles += 1;
        let t = 1e6 * self.cycles as f64;
        let learner: &dyn Learner = match &self.tr.learner {
            Some(g) => g.as_ref(),
            None => &NoLearner,
        };
        let measure = &self.tr.measure;
        let mut imp = |s: &[Vector], out: &mut [f64]| measure.evaluate(learner, s, out);
        let start = Instant::now();
        let d = self
            .tr
            .controller
            .plan(t, &self.x, &mut imp)
            .map_err(|e| RunError::Control {
                trial: 0,
                t,
                message: e.to_string(),
            })?;
        let us = start.elapsed().as_secs_f64() * 1e6;
        let stopped = d.fallback == Some(kle3_core::explore::Fallback::Stopped);
        let plan = ((d.tau - t).to_bits(), d.lambda.to_bits());
        Ok((us, d.planned && !stopped, plan))
    }

    fn report(
        &self,
        mut times_us: Vec<f64>,
        stages: Vec<StageTimes>,
        planned: usize,
    ) -> BenchReport {
        let cycle_us = times_us.clone();
        times_us.sort_by(f64::total_cmp);
        let c = &self.tr.controller;
        BenchReport {
            times_us,
            cycle_us,
            stages,
            linear_cycle: Err(String::new()),
            plan_step_error: None,
            control_period_us: c.settings().dt * 1e6,
            horizon_steps: c.horizon_steps(),
            threads: c.threads(),
            planning: {
                let s = c.settings();
                let n = c.substeps();
                let int = serde_json::to_value(s.integrator)
                    .ok()
                    .and_then(|v| v.as_str().map(str::to_owned))
                    .unwrap_or_else(|| format!("{:?}", s.integrator));
                format!(
                    "{int}, {n} substep{} per {} s step{}",
                    if n == 1 { "" } else { "s" },
                    s.planning_dt(),
                    if c.uses_closed_loop() {
                        ", closed-loop powers"
                    } else {
                        ""
                    }
                )
            },
            cycles_that_planned: planned,
        }
    }
}

/// Warm-up cycles before timing.
const WARM_UP: usize = 20;

impl Experiment {
    /// Times `n` full planning cycles of trial 0's controller at the initial state (each call
    /// plans: no window is pending), with the experiment's importance measure, after 20 cycles
    /// of warm-up.
    pub fn bench_cycles(&self, n: usize) -> Result<BenchReport, RunError> {
        super::run::at_least_one("cycles", n)?;
        let mut b = Prepared::new(self)?;
        let mut times = Vec::with_capacity(n);
        let mut stages = Vec::with_capacity(n);
        let mut planned = 0;
        let mut linear_cycle = Err(String::new());
        let mut plan_step_error = None;
        for i in 0..n + WARM_UP {
            let (us, whole, _) = b.cycle()?;
            if i >= WARM_UP {
                planned += usize::from(whole);
                times.push(us);
                stages.push(*b.tr.controller.stage_times());
            }
            if i == WARM_UP {
                linear_cycle = super::bench_export::linear_cycle(&b.tr.controller, &b.x);
                plan_step_error = plan_step_error_of(&b.tr.controller);
            }
        }
        Ok(BenchReport {
            linear_cycle,
            plan_step_error,
            ..b.report(times, stages, planned)
        })
    }

    /// Times this experiment (the baseline A) against `other` (B: the same file with other
    /// values) in one process: `n` cycles each after 20 of warm-up, in alternating blocks of
    /// `block` cycles (A, B, A, B, …), so that both see the machine in the same state. Compares
    /// medians and, per pair of blocks, the ratio of B's median to A's.
    pub fn bench_against(
        &self,
        other: &Experiment,
        n: usize,
        block: usize,
    ) -> Result<BenchComparison, RunError> {
        super::run::at_least_one("cycles", n)?;
        super::run::at_least_one("block", block)?;
        let mut sides = [Prepared::new(self)?, Prepared::new(other)?];
        for b in &mut sides {
            for _ in 0..WARM_UP {
                b.cycle()?;
            }
        }
        let mut times = [Vec::with_capacity(n), Vec::with_capacity(n)];
        let mut stages = [Vec::with_capacity(n), Vec::with_capacity(n)];
        let mut planned = [0, 0];
        let mut block_ratios = Vec::new();
        let (mut same_plan, mut compared) = (0, 0);
        let mut done = 0;
        while done < n {
            let m = block.min(n - done);
            let mut medians = [0.0; 2];
            let mut plans = [Vec::with_capacity(m), Vec::with_capacity(m)];
            for (s, b) in sides.iter_mut().enumerate() {
                let mut t = Vec::with_capacity(m);
                for _ in 0..m {
                    let (us, whole, plan) = b.cycle()?;
                    planned[s] += usize::from(whole);
                    t.push(us);
                    plans[s].push(plan);
                    stages[s].push(*b.tr.controller.stage_times());
                }
                times[s].extend_from_slice(&t);
                t.sort_by(f64::total_cmp);
                medians[s] = t[m / 2];
            }
            // Cycle i of A and cycle i of B plan at the same time from the same state.
            compared += m;
            same_plan += plans[0]
                .iter()
                .zip(&plans[1])
                .filter(|(a, b)| a == b)
                .count();
            block_ratios.push(medians[1] / medians[0]);
            done += m;
        }
        let [ta, tb] = times;
        let [sa, sb] = stages;
        Ok(BenchComparison {
            a: sides[0].report(ta, sa, planned[0]),
            b: sides[1].report(tb, sb, planned[1]),
            block,
            block_ratios,
            same_plan,
            compared,
        })
    }
}

/// What `kle3 bench --against` measured: the baseline A and the variant B, timed in alternating
/// blocks in one process.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchComparison {
    /// The baseline (the file with `--set`).
    pub a: BenchReport,
    /// The variant (the same with `--against` too).
    pub b: BenchReport,
    /// Cycles per block.
    pub block: usize,
    /// Per pair of blocks (A then B), B's median over A's (one per pair, in order).
    pub block_ratios: Vec<f64>,
    /// Cycles where A and B chose the same τ and λ (bit for bit), of `compared`.
    pub same_plan: usize,
    pub compared: usize,
}

impl BenchComparison {
    /// The median, 10th and 90th percentiles of the per-block ratios B/A.
    pub fn ratio_quantiles(&self) -> (f64, f64, f64) {
        let mut r = self.block_ratios.clone();
        r.sort_by(f64::total_cmp);
        let q = |f: f64| r[((r.len() - 1) as f64 * f).round() as usize];
        (q(0.5), q(0.1), q(0.9))
    }

    /// A table for a terminal: per stage A's and B's medians and B/A, the whole cycle's, and
    /// the per-block ratios.
    pub fn table(&self, config: &str, against: &[String]) -> String {
        let (med, lo, hi) = self.ratio_quantiles();
        let mut out = format!(
            "{config}: A = as given ({}), B = with {} ({}); {} cycles each in alternating blocks of {}\n",
            self.a.planning,
            against.join(" "),
            self.b.planning,
            self.a.times_us.len(),
            self.block
        );
        out += "  stage            A median µs  B median µs    B/A\n";
        for ((name, _, ua), (_, _, ub)) in self.a.stage_medians().iter().zip(self.b.stage_medians())
        {
            out += &format!(
                "  {name:<16} {ua:>11.2}  {ub:>11.2}  {:>5.3}\n",
                ub / ua.max(1e-12)
            );
        }
        let (ma, mb) = (self.a.median_us(), self.b.median_us());
        out += &format!(
            "  {:<16} {ma:>11.2}  {mb:>11.2}  {:>5.3}\n",
            "whole cycle",
            mb / ma
        );
        out += &format!(
            "  per pair of blocks, B/A of the medians: median {med:.3}, 10-90 % {lo:.3}-{hi:.3} ({} pairs)\n",
            self.block_ratios.len()
        );
        out += &format!(
            "  same τ and λ (bit for bit) in {} of {} cycles\n",
            self.same_plan, self.compared
        );
        out
    }

    /// The same as JSON.
    pub fn json(&self, config: &str, against: &[String]) -> serde_json::Value {
        let (med, lo, hi) = self.ratio_quantiles();
        serde_json::json!({
            "config": config,
            "against": against,
            "a": self.a.json(config),
            "b": self.b.json(config),
            "block": self.block,
            "block_ratio_median": med,
            "block_ratio_p10": lo,
            "block_ratio_p90": hi,
            "same_plan": self.same_plan,
            "compared": self.compared,
        })
    }
}

/// The nominal rollout of the last plan against the same rollout by the model's own step at
/// the control period (see [`BenchReport::plan_step_error`]).
fn plan_step_error_of(c: &kle3_core::explore::Kle3Controller) -> Option<Vec<(String, f64, f64)>> {
    let s = c.settings();
    let m = (s.planning_dt() / s.dt).round() as usize;
    let (model, policy) = (c.model(), c.policy());
    let xs = c.nominal_states();
    let nx = xs[0].len();
    let (mut x, mut next) = (xs[0].clone(), xs[0].clone());
    let mut u = Vector::zeros(policy.nu());
    let (mut err, mut scale) = (vec![0.0f64; nx], vec![0.0f64; nx]);
    for xp in &xs[1..] {
        for _ in 0..m {
            policy.control(&x, &mut u);
            model.step(&x, &u, s.dt, &mut next);
            std::mem::swap(&mut x, &mut next);
        }
        for i in 0..nx {
            err[i] = err[i].max((xp[i] - x[i]).abs());
            scale[i] = scale[i].max(x[i].abs());
        }
    }
    let names = &model.dims().state_names;
    Some(
        (0..nx)
            .map(|i| {
                (
                    names.get(i).cloned().unwrap_or_else(|| format!("x{i}")),
                    err[i],
                    scale[i],
                )
            })
            .collect(),
    )
}

/// What `kle3 bench` measured: per-cycle planning times and the controller's period.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchReport {
    /// Per-cycle planning times \[µs\], sorted ascending (at least one).
    pub times_us: Vec<f64>,
    /// The same times in the order the cycles ran \[µs\]: `cycle_us[i]` is the cycle whose
    /// breakdown is `stages[i]`.
    pub cycle_us: Vec<f64>,
    /// Each timed cycle's stage breakdown, in the order the cycles ran.
    pub stages: Vec<StageTimes>,
    /// Per state, the largest |x_plan(t) − x_fine(t)| over the horizon between the nominal
    /// rollout under μ as planned (the planner's integrator at `plan_dt`) and the same rollout by
    /// the planning model's own step (`Plant::step`: RK4, with contacts its substeps) at the
    /// control period (state units), and the largest |x_fine(t)| (for scale). `None` only
    /// when no timed cycle ran.
    pub plan_step_error: Option<Vec<(String, f64, f64)>>,
    /// The first timed cycle's data and results for the NumPy/JAX cycles of `tools/bench/`
    /// ([`super::bench_export::linear_cycle`]), or why this experiment has none.
    pub linear_cycle: Result<serde_json::Value, String>,
    /// The control period dt \[µs\]: the time budget of a cycle that plans.
    pub control_period_us: f64,
    /// Planning steps H of each cycle.
    pub horizon_steps: usize,
    /// How the planner integrates its model: the integrator, its steps per planning step
    /// (`Kle3Controller::substeps`) and the planning step \[s\], e.g. `rk4, 4 substeps per
    /// 0.01 s step`; `, closed-loop powers` with `explore.closed_loop` in effect.
    pub planning: String,
    /// Line-search threads the controller used (`Kle3Controller::threads`: `explore.threads`,
    /// at most the cores the process may run on).
    pub threads: usize,
    /// Timed cycles that ran the whole plan (not cut short by a stop rule): all of them.
    pub cycles_that_planned: usize,
}

/// The cycle's stages ([`StageTimes`]): name, what it is, its time \[ns\] — the rows of
/// [`BenchReport::stage_medians`] and the time columns of [`BenchReport::trace_csv`].
type Stage = (&'static str, &'static str, fn(&StageTimes) -> u64);
const STAGES: [Stage; 8] = [
    (
        "importance",
        "samples, importance measure, memory kernels",
        |s| s.importance_ns,
    ),
    (
        "rollout",
        "nominal rollout under μ (model, policy, cost)",
        |s| s.rollout_ns,
    ),
    (
        "rollout_kl",
        "its D_KL (kernels of every predicted point)",
        |s| s.rollout_kl_ns,
    ),
    ("adjoint_kl", "KL gradient ∂D/∂v", |s| s.adjoint_kl_ns),
    ("adjoint", "backward pass ρ, hᵀρ", |s| s.adjoint_ns),
    ("mu_star", "μ⋆ and MIG at every step, τ", |s| {
        s.mu_star_ns
    }),
    ("line_search", "λ trials: re-simulation", |s| {
        s.line_search_ns
    }),
    (
        "line_search_kl",
        "λ trials: D_KL of the changed points",
        |s| s.line_search_kl_ns,
    ),
];

/// The line search's counts per cycle ([`StageTimes`]), the last columns of
/// [`BenchReport::trace_csv`].
type Count = (&'static str, fn(&StageTimes) -> usize);
const TRACE_COUNTS: [Count; 6] = [
    ("trials", |s| s.trials),
    ("trials_refused_beta", |s| s.trials_refused_beta),
    ("trials_refused_limit", |s| s.trials_refused_limit),
    ("trial_steps", |s| s.trial_steps),
    ("worker_trials", |s| s.worker_trials),
    ("worker_jacobian_steps", |s| s.worker_jacobian_steps),
];

impl BenchReport {
    /// Every timed cycle as one CSV row, in the order the cycles ran (`kle3 bench --trace`):
    /// `cycle` (0 = the first timed one, after the warm-up), `wall_us` (the cycle's wall time
    /// \[µs\]), each stage's time \[µs\] ([`StageTimes`]; their sum is at most `wall_us`) and the
    /// line search's counts. Shows what a median hides: a slow start, phases in which a worker
    /// thread takes no trial (`worker_trials` 0), the machine changing speed.
    pub fn trace_csv(&self) -> String {
        let mut out = String::from("cycle,wall_us");
        for (name, _, _) in STAGES {
            out.push_str(&format!(",{name}_us"));
        }
        for (name, _) in TRACE_COUNTS {
            out.push_str(&format!(",{name}"));
        }
        out.push('\n');
        for (i, (wall, s)) in self.cycle_us.iter().zip(&self.stages).enumerate() {
            out.push_str(&format!("{i},{wall:.3}"));
            for (_, _, ns) in STAGES {
                out.push_str(&format!(",{:.3}", ns(s) as f64 * 1e-3));
            }
            for (_, count) in TRACE_COUNTS {
                out.push_str(&format!(",{}", count(s)));
            }
            out.push('\n');
        }
        out
    }

    /// The median time \[µs\].
    pub fn median_us(&self) -> f64 {
        self.times_us[self.times_us.len() / 2]
    }
    /// The 90th-percentile time \[µs\].
    pub fn p90_us(&self) -> f64 {
        self.times_us[(self.times_us.len() * 9 / 10).min(self.times_us.len() - 1)]
    }
    /// How many times faster than real time a controller that plans every period is: the
    /// control period over the median cycle (> 1: it keeps up).
    pub fn realtime_factor(&self) -> f64 {
        self.control_period_us / self.median_us()
    }
    /// One line for a terminal.
    pub fn line(&self, config: &str) -> String {
        let threads = match self.threads {
            1 => String::new(),
            n => format!("; {n} line-search threads"),
        };
        format!(
            "{config}: {} planning cycles (H = {} steps; {}{threads}), median {:.1} µs, p90 {:.1} µs; \
             control period {:.0} µs: {:.1}× real time when every period plans",
            self.times_us.len(),
            self.horizon_steps,
            self.planning,
            self.median_us(),
            self.p90_us(),
            self.control_period_us,
            self.realtime_factor()
        )
    }
    /// Per stage: (name, what it is, median \[µs\] over the timed cycles). The medians of the
    /// parts need not add up to the median of the whole.
    pub fn stage_medians(&self) -> Vec<(&'static str, &'static str, f64)> {
        STAGES
            .iter()
            .map(|&(name, what, ns)| (name, what, self.stage_median(&ns) as f64 * 1e-3))
            .collect()
    }

    /// The median of one per-cycle quantity over the timed cycles (0 without cycles).
    fn stage_median(&self, f: &dyn Fn(&StageTimes) -> u64) -> u64 {
        let mut v: Vec<u64> = self.stages.iter().map(f).collect();
        v.sort_unstable();
        v.get(v.len() / 2).copied().unwrap_or(0)
    }

    /// Median line-search trials per cycle, median model steps they simulated, and the median
    /// of those trials the worker threads ran (`explore.threads`).
    pub fn trial_medians(&self) -> (usize, usize, usize) {
        (
            self.count_median(&|s| s.trials),
            self.count_median(&|s| s.trial_steps),
            self.count_median(&|s| s.worker_trials),
        )
    }

    /// Per cycle on average over the timed cycles: line-search trials refused by the β cap,
    /// refused by a state limit, and run to the horizon (the rest: these pay for the
    /// re-simulation and the D_KL of the whole remaining horizon). Zeros without cycles.
    pub fn trial_outcome_means(&self) -> (f64, f64, f64) {
        let n = self.stages.len().max(1) as f64;
        let total = |f: &dyn Fn(&StageTimes) -> usize| self.stages.iter().map(f).sum::<usize>();
        let beta = total(&|s| s.trials_refused_beta);
        let limit = total(&|s| s.trials_refused_limit);
        let full = total(&|s| s.trials - s.trials_refused_beta - s.trials_refused_limit);
        (beta as f64 / n, limit as f64 / n, full as f64 / n)
    }

    /// The median of one per-cycle count over the timed cycles.
    fn count_median(&self, f: &dyn Fn(&StageTimes) -> usize) -> usize {
        self.stage_median(&|s| f(s) as u64) as usize
    }

    /// Median planning steps per cycle whose adjoint Jacobians the worker threads computed.
    pub fn worker_jacobian_steps(&self) -> usize {
        self.count_median(&|s| s.worker_jacobian_steps)
    }

    /// The stage breakdown as a table for a terminal.
    pub fn stage_table(&self) -> String {
        let mut out = String::from("  stage            median µs  share  what\n");
        let stages = self.stage_medians();
        let total: f64 = stages.iter().map(|s| s.2).sum();
        for (name, what, us) in &stages {
            out += &format!(
                "  {name:<16} {us:>9.2}  {:>4.0} %  {what}\n",
                100.0 * us / total.max(1e-12)
            );
        }
        let (trials, steps, on_workers) = self.trial_medians();
        let workers = if self.stages.iter().any(|s| s.worker_trials > 0) {
            format!(", {on_workers} of the trials on worker threads")
        } else {
            String::new()
        };
        let jac_steps = if self.stages.iter().any(|s| s.worker_jacobian_steps > 0) {
            format!(
                "; adjoint: the Jacobians of median {} of the {} steps on worker threads",
                self.worker_jacobian_steps(),
                self.horizon_steps
            )
        } else {
            String::new()
        };
        out += &format!(
            "  (sum of the stage medians {total:.1} µs; line search: median {trials} trial(s), {steps} model steps{workers}{jac_steps})\n"
        );
        let (beta, limit, full) = self.trial_outcome_means();
        out += &format!(
            "  line-search trials per cycle, mean: {beta:.2} refused by the β cap, {limit:.2} by a state limit (both stop at the refused step), {full:.2} run to the horizon\n"
        );
        if let Some(e) = &self.plan_step_error {
            out += "  planning rollout vs the model's own step at the control period, nominal rollout under μ over the horizon: max |error| (max |x|)\n   ";
            for (name, err, scale) in e {
                out += &format!(" {name} {err:.2e} ({scale:.2e});");
            }
            out.pop();
            out.push('\n');
        }
        out
    }

    /// The same as JSON.
    pub fn json(&self, config: &str) -> serde_json::Value {
        let stages: serde_json::Map<String, serde_json::Value> = self
            .stage_medians()
            .into_iter()
            .map(|(name, _, us)| (format!("{name}_us"), us.into()))
            .collect();
        let (trials, trial_steps, worker_trials) = self.trial_medians();
        let (refused_beta, refused_limit, full_trials) = self.trial_outcome_means();
        serde_json::json!({
            "config": config,
            "cycles": self.times_us.len(),
            "horizon_steps": self.horizon_steps,
            "planning": self.planning,
            "threads": self.threads,
            "median_us": self.median_us(),
            "p90_us": self.p90_us(),
            "control_period_us": self.control_period_us,
            "realtime_factor": self.realtime_factor(),
            "stage_medians": stages,
            "line_search_trials": trials,
            "line_search_steps": trial_steps,
            "line_search_worker_trials": worker_trials,
            "line_search_refused_beta_mean": refused_beta,
            "line_search_refused_limit_mean": refused_limit,
            "line_search_full_trials_mean": full_trials,
            "adjoint_worker_jacobian_steps": self.worker_jacobian_steps(),
            "plan_step_error": self.plan_step_error.as_ref().map(|e| e.iter().map(|(n, err, sc)| serde_json::json!({"state": n, "max_abs_error": err, "max_abs": sc})).collect::<Vec<_>>()),
        })
    }
}
