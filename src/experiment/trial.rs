//! One run of one trial: the closed loop of Algorithm 1 on the world with the learner in it
//! (KL-E3), or the policy alone or with noise (a baseline), recorded step by step.

use std::time::Instant;

use kle3_core::explore::{Component, Fallback, Mode};
use kle3_core::{EquilibriumPolicy, Learner, LearnerError, Observed, Prediction, Vector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::baselines::Baseline;
use super::build::Experiment;
use super::certificate::CertificateCheck;
use super::run::{RunError, INTERRUPT};

/// What one run of a trial does.
#[derive(Debug, Clone, Copy)]
pub(super) enum RunKind<'a> {
    Explore,
    /// A baseline; for `matched_noise` the amplitude aₖ per control of its uniform noise ±aₖ.
    Baseline(&'a Baseline, Option<&'a [f64]>),
}

/// A learner that knows nothing (measures without a learner ignore it).
pub(super) struct NoLearner;
impl Learner for NoLearner {
    fn input_dim(&self) -> usize {
        0
    }
    fn output_dim(&self) -> usize {
        0
    }
    fn observe(&mut self, _: &Vector, _: &Vector) -> Result<Observed, LearnerError> {
        Ok(Observed::Discarded)
    }
    fn predict(&self, _: &Vector) -> Prediction {
        Prediction {
            mean: Vector::zeros(0),
            variance: Vector::zeros(0),
        }
    }
    fn novelty(&self, _: &Vector) -> f64 {
        1.0
    }
}

/// Per-step record.
#[derive(Debug, Clone)]
pub struct StepRecord {
    /// Time \[s\].
    pub t: f64,
    /// State.
    pub x: Vec<f64>,
    /// Control applied.
    pub u: Vec<f64>,
    /// Mode.
    pub mode: Mode,
    /// V(x).
    pub v: f64,
    /// MIG(τ), τ, λ, β, βλ of the current window (planning cycle).
    pub mig: f64,
    /// τ.
    pub tau: f64,
    /// λ.
    pub lambda: f64,
    /// β.
    pub beta: f64,
    /// βλ.
    pub bound: f64,
    /// The learner's smallest stored δ (NaN without a learner).
    pub min_delta: f64,
    /// Whether the controller planned at this step (MIG, τ, λ are then this cycle's).
    pub planned: bool,
}

/// (s, true height, GP mean, GP std) over the domain, and the stored points (s, y).
pub type ShapeCurve = (Vec<[f64; 4]>, Vec<(f64, f64)>);

/// One run (explore or baseline) of one trial.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// Mean |u − μ(x)| per control over the run (what the run added to the policy) [control units].
    pub mean_perturbation: Vec<f64>,
    /// Steps.
    pub records: Vec<StepRecord>,
    /// The learner's data-set CSV.
    pub dataset_csv: String,
    /// The learner saved as a planning model (JSON, [`kle3_core::Learner::save_json`]), when it
    /// can be.
    pub learned_model: Option<String>,
    /// Summary numbers.
    pub summary: serde_json::Value,
    /// For a shape measurement: (s, true height, GP mean, GP std) over the domain, and the
    /// stored points (s, y).
    pub shape: Option<ShapeCurve>,
    /// With `[evaluation]`: (t \[s\], the learner's model error) at t = 0, every period and at
    /// the end.
    pub model_error: Vec<(f64, f64)>,
    /// The learning curves on the evaluation grid ([`super::curves`]).
    pub curves: super::curves::Curves,
    /// For a 1-D search domain: the coverage metrics' target along it, (s, p̃(s)).
    pub target_1d: Option<Vec<(f64, f64)>>,
}

/// Samples of the search domain → learner inputs z: domain components from the sample, other
/// states from the current state, controls from μ at that state (then the domain's controls).
pub(super) fn learner_inputs(
    samples: &[Vector],
    x: &Vector,
    policy: &dyn EquilibriumPolicy,
    domain: &[Component],
    inputs: &[Component],
    nu: usize,
) -> Vec<Vector> {
    samples
        .iter()
        .map(|sj| {
            let mut xf = x.clone();
            for (k, c) in domain.iter().enumerate() {
                if let Component::State(i) = c {
                    xf[*i] = sj[k];
                }
            }
            let mut uf = Vector::zeros(nu);
            policy.control(&xf, &mut uf);
            for (k, c) in domain.iter().enumerate() {
                if let Component::Control(i) = c {
                    uf[*i] = sj[k];
                }
            }
            Vector::from_iterator(
                inputs.len(),
                inputs.iter().map(|c| match c {
                    Component::State(i) => xf[*i],
                    Component::Control(i) => uf[*i],
                }),
            )
        })
        .collect()
}

/// Counters a run accumulates for its summary.
pub(super) struct RunTally {
    pub windows: usize,
    pub max_bound: f64,
    pub sum_abs_u: Vec<f64>,
    pub sum_abs_du: Vec<f64>,
    pub max_abs_x: Vec<f64>,
    /// Smallest and largest value of each state over the run.
    pub min_x: Vec<f64>,
    pub max_x: Vec<f64>,
    pub learner_errors: usize,
    /// Observations the learner added, stored in place of another, and discarded.
    pub learner_outcomes: [usize; 3],
    pub learner_first_error: Option<String>,
    /// Planning cycles that fell back to μ for an invalid value (importance, objective,
    /// adjoint; not the stop rules), and the first one's time and reason.
    pub fallbacks: [usize; 3],
    pub first_fallback: Option<(f64, String)>,
    /// Planning cycles (those that reached the planner, stop rules included).
    pub planning_cycles: usize,
    pub interrupted: bool,
    pub diverged: Option<f64>,
    pub wall: f64,
}

impl Experiment {
    /// Runs one trial's KL-E3 run or one of its baselines.
    pub(super) fn run_one(
        &self,
        trial: usize,
        kind: RunKind<'_>,
        on_step: &(dyn Fn() + Sync),
    ) -> Result<RunResult, RunError> {
        let mut tr = self.build_trial(trial)?;
        let explore = matches!(kind, RunKind::Explore);
        let seed = self.run.seed.wrapping_add(trial as u64);
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x9e37_79b9_7f4a_7c15);
        let dt = self.explore.dt;
        let steps = self.steps();
        let (nx, nu) = (tr.world.dims().nx, tr.world.dims().nu);
        let bounds = tr.world.control_bounds().clone();
        // Uniform noise ±aₖ on control k (mean |noise| = aₖ/2): a fraction of the world's
        // control range, or the matched amplitude the caller found.
        let fraction_amplitude: Vec<f64>;
        let noise_amplitude: Option<&[f64]> = match kind {
            RunKind::Baseline(Baseline::Noise { fraction }, _) => {
                fraction_amplitude = (0..nu)
                    .map(|i| {
                        let range = bounds.upper[i] - bounds.lower[i];
                        if range.is_finite() {
                            fraction * 0.5 * range
                        } else {
                            0.0
                        }
                    })
                    .collect();
                Some(&fraction_amplitude)
            }
            RunKind::Baseline(_, a) => a,
            RunKind::Explore => None,
        };
        let lyap_v =
            |p: &dyn EquilibriumPolicy, x: &Vector| p.lyapunov().map_or(f64::NAN, |l| l.value(x));
        let mut x = tr.x0.clone();
        let (mut u, mut next) = (Vector::zeros(nu), Vector::zeros(nx));
        let comps: Vec<Component> = self
            .learner
            .as_ref()
            .map(|l| l.comps.clone())
            .unwrap_or_default();
        let dom: Vec<Component> = tr.controller.domain().components().to_vec();
        let mut records = Vec::with_capacity(steps);
        let started = Instant::now();
        let mut tally = RunTally {
            windows: 0,
            max_bound: 0.0,
            sum_abs_u: vec![0.0; nu],
            sum_abs_du: vec![0.0; nu],
            max_abs_x: vec![0.0; nx],
            min_x: vec![f64::INFINITY; nx],
            max_x: vec![f64::NEG_INFINITY; nx],
            learner_errors: 0,
            learner_outcomes: [0; 3],
            learner_first_error: None,
            fallbacks: [0; 3],
            first_fallback: None,
            planning_cycles: 0,
            interrupted: false,
            diverged: None,
            wall: 0.0,
        };
        let mut z = Vector::zeros(comps.len());
        let mut mu = Vector::zeros(nu);
        let mut prev_mode = Mode::Equilibrium;
        let mut check = CertificateCheck::new(nx);
        // [evaluation]: the trial's test points, the learner's error at t = 0 and every period.
        let eval_points = self.evaluation.as_ref().map(|e| e.draw(seed));
        let eval_every = self
            .evaluation
            .as_ref()
            .map_or(usize::MAX, |e| ((e.every / dt).round() as usize).max(1));
        let mut model_error: Vec<(f64, f64)> = Vec::new();
        let evaluate = |tr: &super::build::Trial| -> Option<f64> {
            let (pts, g, meas) = (
                eval_points.as_ref()?,
                tr.learner.as_ref()?,
                self.measurement.as_ref()?,
            );
            Some(super::evaluation::model_error(
                pts,
                &comps,
                &tr.x0,
                tr.world.as_ref(),
                tr.policy.as_ref(),
                meas.as_ref(),
                g.as_ref(),
            ))
        };
        if let Some(e) = evaluate(&tr) {
            model_error.push((0.0, e));
        }
        // Coverage metrics over every domain axis, on the same grid of times.
        let mut coverage = {
            let dom_ref = tr.controller.domain();
            let lo: Vec<f64> = dom_ref.lower().iter().copied().collect();
            let hi: Vec<f64> = dom_ref.upper().iter().copied().collect();
            super::metrics::CoverageMetrics::new(
                &lo,
                &hi,
                &self.sigma(lo.len()),
                self.explore.p_floor,
            )
        };
        let grid_every =
            ((self.evaluation.as_ref().map_or(0.5, |e| e.every) / dt).round() as usize).max(1);
        let (mut kl_series, mut ergodic_series) = (Vec::new(), Vec::new());
        let mut visited = vec![0.0; dom.len()];
        // The target of the coverage metrics: the run's importance before any data (for a
        // learner-driven measure the empty learner's, uniform for a GP; a fixed measure's own
        // target), the same for every run of a trial, so the runs compare.
        let mut eval_importance = vec![0.0; coverage.points().len()];
        {
            let learner_ref: &dyn Learner = match &tr.learner {
                Some(g) => g.as_ref(),
                None => &NoLearner,
            };
            if comps.is_empty() {
                tr.measure
                    .evaluate(learner_ref, coverage.points(), &mut eval_importance);
            } else {
                let zs =
                    learner_inputs(coverage.points(), &x, tr.policy.as_ref(), &dom, &comps, nu);
                tr.measure.evaluate(learner_ref, &zs, &mut eval_importance);
            }
        }
        coverage.set_target(&eval_importance);
        for i in 0..steps {
            if INTERRUPT.load(std::sync::atomic::Ordering::Relaxed) {
                tally.interrupted = true;
                break;
            }
            on_step();
            let t = i as f64 * dt;
            tr.policy.control(&x, &mut mu);
            let mut planned = false;
            let (mode, mig, tau, lambda, beta, bound) = if explore {
                let learner_ref: &dyn Learner = match &tr.learner {
                    Some(g) => g.as_ref(),
                    None => &NoLearner,
                };
                let measure = &tr.measure;
                let policy = tr.policy.as_ref();
                let xs = x.clone();
                let mut imp = |s: &[Vector], out: &mut [f64]| {
                    if comps.is_empty() {
                        measure.evaluate(learner_ref, s, out);
                    } else {
                        let zs = learner_inputs(s, &xs, policy, &dom, &comps, nu);
                        measure.evaluate(learner_ref, &zs, out);
                    }
                };
                let d =
                    tr.controller
                        .step(t, &x, &mut imp, &mut u)
                        .map_err(|e| RunError::Control {
                            trial,
                            t,
                            message: e.to_string(),
                        })?;
                planned = d.planned;
                if d.planned {
                    tally.planning_cycles += 1;
                    let slot = match d.fallback {
                        Some(Fallback::InvalidImportance { .. }) => Some(0),
                        Some(Fallback::NonFiniteObjective) => Some(1),
                        Some(Fallback::NonFiniteAdjoint) => Some(2),
                        Some(Fallback::Stopped) | None => None,
                    };
                    if let (Some(k), Some(f)) = (slot, d.fallback) {
                        tally.fallbacks[k] += 1;
                        tally.first_fallback.get_or_insert((t, f.to_string()));
                    }
                }
                if d.planned && d.lambda > 0.0 {
                    tally.windows += 1;
                    tally.max_bound = tally.max_bound.max(d.bound);
                }
                (d.mode, d.mig_tau, d.tau, d.lambda, d.beta, d.bound)
            } else {
                u.copy_from(&mu);
                if let Some(a) = noise_amplitude {
                    for k in 0..nu {
                        u[k] += a[k] * rng.random_range(-1.0..1.0);
                    }
                    bounds.clamp(&mut u);
                }
                (Mode::Equilibrium, 0.0, f64::NAN, 0.0, 0.0, 0.0)
            };
            for k in 0..nu {
                tally.sum_abs_u[k] += u[k].abs();
                tally.sum_abs_du[k] += (u[k] - mu[k]).abs();
            }
            for (k, v) in x.iter().enumerate() {
                tally.max_abs_x[k] = tally.max_abs_x[k].max(v.abs());
                tally.min_x[k] = tally.min_x[k].min(*v);
                tally.max_x[k] = tally.max_x[k].max(*v);
            }
            tr.world.step(&x, &u, dt, &mut next);
            if explore && mode == Mode::Exploring {
                let window_start =
                    prev_mode != Mode::Exploring || (lambda > 0.0 && (tau - t).abs() < 0.5 * dt);
                check.step(
                    t,
                    window_start,
                    bound,
                    tr.world.as_ref(),
                    (
                        tr.controller.model(),
                        tr.controller.settings().integrator,
                        tr.controller.substeps(),
                    ),
                    tr.policy.as_ref(),
                    (&x, &mu, &u, &next),
                    dt,
                );
            }
            prev_mode = mode;
            if !next.iter().all(|v| v.is_finite()) {
                // The world blew up (e.g. a robot that fell): keep what ran, say so.
                tally.diverged = Some(t);
                break;
            }
            if let (Some(g), Some(meas)) = (tr.learner.as_mut(), self.measurement.as_ref()) {
                let mut y = meas.truth(&x, &next, dt);
                let noise = meas.noise();
                for v in y.iter_mut() {
                    *v += noise * rng.random_range(-1.0..1.0);
                }
                for (k, c) in comps.iter().enumerate() {
                    z[k] = match c {
                        Component::State(i) => next[*i],
                        Component::Control(i) => u[*i],
                    };
                }
                match g.observe(&z, &y) {
                    Ok(Observed::Added) => tally.learner_outcomes[0] += 1,
                    Ok(Observed::Replaced { .. }) => tally.learner_outcomes[1] += 1,
                    Ok(Observed::Discarded) => tally.learner_outcomes[2] += 1,
                    Err(e) => {
                        tally.learner_errors += 1;
                        tally
                            .learner_first_error
                            .get_or_insert_with(|| format!("t = {t:.3} s: {e}"));
                    }
                }
                tr.measure.observe(&z, &y);
            }
            let min_delta = tr
                .learner
                .as_ref()
                .and_then(|g| g.min_stored_novelty())
                .unwrap_or(f64::NAN);
            records.push(StepRecord {
                t,
                x: x.iter().copied().collect(),
                u: u.iter().copied().collect(),
                mode,
                v: lyap_v(tr.policy.as_ref(), &x),
                mig,
                tau,
                lambda,
                beta,
                bound,
                min_delta,
                planned,
            });
            for (k, c) in dom.iter().enumerate() {
                visited[k] = match c {
                    Component::State(j) => x[*j],
                    Component::Control(j) => u[*j],
                };
            }
            coverage.visit(&visited);
            if (i + 1) % grid_every == 0 || i + 1 == steps {
                let t_end = (i + 1) as f64 * dt;
                kl_series.push((t_end, coverage.kl_divergence()));
                ergodic_series.push((t_end, coverage.ergodic()));
            }
            std::mem::swap(&mut x, &mut next);
            if (i + 1) % eval_every == 0 || i + 1 == steps {
                if let Some(e) = evaluate(&tr) {
                    model_error.push(((i + 1) as f64 * dt, e));
                }
            }
        }
        tally.wall = started.elapsed().as_secs_f64();
        let mut result = self.summarize(trial, seed, kind, &tr, records, &comps, tally, &check)?;
        if let (Some(first), Some(last)) = (model_error.first(), model_error.last()) {
            result.summary["model_error_initial"] = serde_json::json!(first.1);
            result.summary["model_error_final"] = serde_json::json!(last.1);
        }
        let every = self.evaluation.as_ref().map_or(0.5, |e| e.every);
        let last = |s: &[(f64, f64)]| {
            s.last()
                .map_or(serde_json::Value::Null, |v| serde_json::json!(v.1))
        };
        result.summary["kl_divergence"] = last(&kl_series);
        result.summary["ergodic_metric"] = last(&ergodic_series);
        result.summary["visited_fraction"] = serde_json::json!(coverage.visited_fraction());
        result.summary["time_outside_domain"] = serde_json::json!(coverage.time_outside());
        result.curves = super::curves::Curves::from_run(
            &result.records,
            [&model_error, &kl_series, &ergodic_series],
            every,
            dt,
        );
        result.model_error = model_error;
        if dom.len() == 1 {
            result.target_1d = Some(
                coverage
                    .points()
                    .iter()
                    .zip(&eval_importance)
                    .map(|(s, p)| (s[0], *p))
                    .collect(),
            );
        }
        Ok(result)
    }
}
