//! `kle3 bench`: the planning cycle of an experiment's controller, timed.

use std::time::Instant;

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
        let learner: &dyn Learner = match &tr.learner {
            Some(g) => g.as_ref(),
            None => &NoLearner,
        };
        let measure = &tr.measure;
        let mut imp = |s: &[Vector], out: &mut [f64]| measure.evaluate(learner, s, out);
        let mut times = Vec::with_capacity(n);
        let mut planned = 0;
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
            }
        }
        times.sort_by(f64::total_cmp);
        Ok(BenchReport {
            times_us: times,
            control_period_us: tr.controller.settings().dt * 1e6,
            horizon_steps: tr.controller.horizon_steps(),
            cycles_that_planned: planned,
        })
    }
}

/// What `kle3 bench` measured: per-cycle planning times and the controller's period.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchReport {
    /// Per-cycle planning times \[µs\], sorted ascending (at least one).
    pub times_us: Vec<f64>,
    /// The control period dt \[µs\]: the time budget of a cycle that plans.
    pub control_period_us: f64,
    /// Planning steps H of each cycle.
    pub horizon_steps: usize,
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
            "{config}: {} planning cycles (H = {} steps), median {:.1} µs, p90 {:.1} µs; control \
             period {:.0} µs: {:.1}× real time when every period plans",
            self.times_us.len(),
            self.horizon_steps,
            self.median_us(),
            self.p90_us(),
            self.control_period_us,
            self.realtime_factor()
        )
    }
    /// The same as JSON.
    pub fn json(&self, config: &str) -> serde_json::Value {
        serde_json::json!({
            "config": config,
            "cycles": self.times_us.len(),
            "horizon_steps": self.horizon_steps,
            "median_us": self.median_us(),
            "p90_us": self.p90_us(),
            "control_period_us": self.control_period_us,
            "realtime_factor": self.realtime_factor(),
        })
    }
}
