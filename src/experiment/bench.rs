//! `kle3 bench`: the planning cycle of an experiment's controller, timed.

use std::time::Instant;

use kle3_core::explore::StageTimes;
use kle3_core::{Learner, Vector};

use super::build::Experiment;
use super::run::RunError;
use super::trial::NoLearner;

impl Experiment {
    /// Times `n` full planning cycles of trial 0's controller at the initial state (each call
    /// plans: no window is pending), with the experiment's importance measure, after 20 cycles
    /// of warm-up.
    pub fn bench_cycles(&self, n: usize) -> Result<BenchReport, RunError> {
        // Stop rules would end planning at the bench's times: the cycle is timed without them.
        let mut me = self.clone();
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
        let learner: &dyn Learner = match &tr.learner {
            Some(g) => g.as_ref(),
            None => &NoLearner,
        };
        let measure = &tr.measure;
        let mut imp = |s: &[Vector], out: &mut [f64]| measure.evaluate(learner, s, out);
        let mut times = Vec::with_capacity(n);
        let mut stages = Vec::with_capacity(n);
        let mut planned = 0;
        let mut linear_cycle = Err(String::new());
        let mut plan_step_error = None;
        for i in 0..n + 20 {
            let t = 1e6 * (i + 1) as f64;
            let start = Instant::now();
            let d = tr
                .controller
                .plan(t, &x, &mut imp)
                .map_err(|e| RunError::Control {
                    trial: 0,
                    t,
                    message: e.to_string(),
                })?;
            let stopped = d.fallback == Some(kle3_core::explore::Fallback::Stopped);
            if i >= 20 && d.planned && !stopped {
                planned += 1;
            }
            if i >= 20 {
                times.push(start.elapsed().as_secs_f64() * 1e6);
                stages.push(*tr.controller.stage_times());
            }
            if i == 20 {
                linear_cycle = super::bench_export::linear_cycle(&tr.controller, &x);
                plan_step_error = plan_step_error_of(&tr.controller);
            }
        }
        times.sort_by(f64::total_cmp);
        Ok(BenchReport {
            times_us: times,
            stages,
            linear_cycle,
            plan_step_error,
            control_period_us: tr.controller.settings().dt * 1e6,
            horizon_steps: tr.controller.horizon_steps(),
            planning: {
                let s = tr.controller.settings();
                let n = tr.controller.substeps();
                let int = serde_json::to_value(s.integrator)
                    .ok()
                    .and_then(|v| v.as_str().map(str::to_owned))
                    .unwrap_or_else(|| format!("{:?}", s.integrator));
                format!(
                    "{int}, {n} substep{} per {} s step",
                    if n == 1 { "" } else { "s" },
                    s.planning_dt()
                )
            },
            cycles_that_planned: planned,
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
    /// 0.01 s step`.
    pub planning: String,
    /// Timed cycles that ran the whole plan (not cut short by a stop rule): all of them.
    pub cycles_that_planned: usize,
}

impl BenchReport {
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
        format!(
            "{config}: {} planning cycles (H = {} steps; {}), median {:.1} µs, p90 {:.1} µs; \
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
        let med = |f: &dyn Fn(&StageTimes) -> u64| self.stage_median(f) as f64 * 1e-3;
        vec![
            (
                "importance",
                "samples, importance measure, memory kernels",
                med(&|s| s.importance_ns),
            ),
            (
                "rollout",
                "nominal rollout under μ (model, policy, cost)",
                med(&|s| s.rollout_ns),
            ),
            (
                "rollout_kl",
                "its D_KL (kernels of every predicted point)",
                med(&|s| s.rollout_kl_ns),
            ),
            ("adjoint_kl", "KL gradient ∂D/∂v", med(&|s| s.adjoint_kl_ns)),
            ("adjoint", "backward pass ρ, hᵀρ", med(&|s| s.adjoint_ns)),
            (
                "mu_star",
                "μ⋆ and MIG at every step, τ",
                med(&|s| s.mu_star_ns),
            ),
            (
                "line_search",
                "λ trials: re-simulation",
                med(&|s| s.line_search_ns),
            ),
            (
                "line_search_kl",
                "λ trials: D_KL of the changed points",
                med(&|s| s.line_search_kl_ns),
            ),
        ]
    }

    /// The median of one per-cycle quantity over the timed cycles (0 without cycles).
    fn stage_median(&self, f: &dyn Fn(&StageTimes) -> u64) -> u64 {
        let mut v: Vec<u64> = self.stages.iter().map(f).collect();
        v.sort_unstable();
        v.get(v.len() / 2).copied().unwrap_or(0)
    }

    /// Median line-search trials per cycle and median model steps they simulated.
    pub fn trial_medians(&self) -> (usize, usize) {
        let med = |f: &dyn Fn(&StageTimes) -> usize| self.stage_median(&|s| f(s) as u64) as usize;
        (med(&|s| s.trials), med(&|s| s.trial_steps))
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
        let (trials, steps) = self.trial_medians();
        out += &format!(
            "  (sum of the stage medians {total:.1} µs; line search: median {trials} trial(s), {steps} model steps)\n"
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
        let (trials, trial_steps) = self.trial_medians();
        serde_json::json!({
            "config": config,
            "cycles": self.times_us.len(),
            "horizon_steps": self.horizon_steps,
            "planning": self.planning,
            "median_us": self.median_us(),
            "p90_us": self.p90_us(),
            "control_period_us": self.control_period_us,
            "realtime_factor": self.realtime_factor(),
            "stage_medians": stages,
            "line_search_trials": trials,
            "line_search_steps": trial_steps,
            "plan_step_error": self.plan_step_error.as_ref().map(|e| e.iter().map(|(n, err, sc)| serde_json::json!({"state": n, "max_abs_error": err, "max_abs": sc})).collect::<Vec<_>>()),
        })
    }
}
