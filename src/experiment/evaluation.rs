//! `[evaluation]`: the learned model's error against the world, as the run goes (the paper's
//! quadrotor figure (a)). Test points z are drawn once per trial, uniformly in a stated box of
//! the learner's input space; at each z the learner's mean is compared with what the
//! measurement gives exactly in the world (for `state_derivative`, ẋ of its components at the
//! state and control that z describes). The error is the mean over the points of the Euclidean
//! norm ‖f̂(z) − f(z)‖₂, in the measurement's units. A learner that learned nothing predicts its
//! prior mean (0): its error is the mean ‖f(z)‖₂, not 0.

use kle3_core::explore::Component;
use kle3_core::{EquilibriumPolicy, Learner, Plant, Vector};
use rand::{Rng, SeedableRng};
use serde::Deserialize;

use super::file::{ConfigError, ExperimentFile};
use super::measurement::Measurement;

/// The `[evaluation]` section as written.
#[derive(Debug, Clone, Deserialize, documented::DocumentedFields, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct EvaluationSpec {
    /// Test points per trial. Default 10.
    #[serde(default = "ten")]
    pub points: usize,
    /// Evaluate every this many seconds of simulated time (and at the end) \[s\]. Default 0.5.
    #[serde(default = "half")]
    pub every: f64,
    /// Lower corner of the box over the learner's inputs (one per input, or one for all).
    pub lower: Vec<f64>,
    /// Upper corner of the box (one per input, or one for all).
    pub upper: Vec<f64>,
}

fn ten() -> usize {
    10
}
fn half() -> f64 {
    0.5
}

/// A checked `[evaluation]`.
#[derive(Debug, Clone)]
pub struct Evaluation {
    /// Test points per trial.
    pub points: usize,
    /// Evaluation period \[s\].
    pub every: f64,
    /// The box (one bound per learner input).
    pub lower: Vec<f64>,
    /// The box's upper corner.
    pub upper: Vec<f64>,
}

/// The most test points a trial may draw.
const MAX_POINTS: usize = 100_000;

impl Evaluation {
    /// From the file's `[evaluation]` for a learner with `inputs` inputs.
    pub fn from_file(file: &ExperimentFile, inputs: usize) -> Result<Option<Self>, ConfigError> {
        if !file.has("evaluation") {
            return Ok(None);
        }
        let s: EvaluationSpec = file.section_required("evaluation")?;
        let err = |m: String| file.error("evaluation", format!("[evaluation] {m}"));
        if inputs == 0 {
            return Err(err(
                "needs a [learner] (it measures the learner's error)".into()
            ));
        }
        if s.points == 0 || s.points > MAX_POINTS {
            return Err(err(format!(
                "points = {}: expected 1 to {MAX_POINTS}",
                s.points
            )));
        }
        if !(s.every.is_finite() && s.every > 0.0) {
            return Err(err(format!(
                "every = {}: expected a finite value > 0 [s]",
                s.every
            )));
        }
        let widen = |v: &[f64], field: &str| -> Result<Vec<f64>, ConfigError> {
            match v.len() {
                1 => Ok(vec![v[0]; inputs]),
                n if n == inputs => Ok(v.to_vec()),
                n => Err(err(format!(
                    "{field}: {n} numbers given, expected 1 or {inputs} (one per learner input)"
                ))),
            }
        };
        let (lower, upper) = (widen(&s.lower, "lower")?, widen(&s.upper, "upper")?);
        if let Some(i) = (0..inputs)
            .find(|&i| !(lower[i].is_finite() && upper[i].is_finite() && lower[i] <= upper[i]))
        {
            return Err(err(format!(
                "lower/upper: input {i} has [{}, {}]: expected finite bounds with lower ≤ upper",
                lower[i], upper[i]
            )));
        }
        Ok(Some(Self {
            points: s.points,
            every: s.every,
            lower,
            upper,
        }))
    }

    /// The trial's test points, drawn from `seed`.
    pub fn draw(&self, seed: u64) -> Vec<Vector> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0x2545_f491_4f6c_dd1d);
        (0..self.points)
            .map(|_| {
                Vector::from_iterator(
                    self.lower.len(),
                    self.lower
                        .iter()
                        .zip(&self.upper)
                        .map(|(lo, hi)| lo + (hi - lo) * rng.random::<f64>()),
                )
            })
            .collect()
    }
}

/// Mean over `points` of ‖f̂(z) − f(z)‖₂: z's state components set in `x_ref`, the controls from
/// μ at that state and then z's control components.
#[allow(clippy::too_many_arguments)]
pub fn model_error(
    points: &[Vector],
    inputs: &[Component],
    x_ref: &Vector,
    world: &dyn Plant,
    policy: &dyn EquilibriumPolicy,
    measurement: &dyn Measurement,
    learner: &dyn Learner,
) -> f64 {
    let nu = world.dims().nu;
    let mut total = 0.0;
    for z in points {
        let mut x = x_ref.clone();
        for (k, c) in inputs.iter().enumerate() {
            if let Component::State(i) = c {
                x[*i] = z[k];
            }
        }
        let mut u = Vector::zeros(nu);
        policy.control(&x, &mut u);
        for (k, c) in inputs.iter().enumerate() {
            if let Component::Control(i) = c {
                u[*i] = z[k];
            }
        }
        let f = measurement.exact(world, &x, &u);
        let f_hat = learner.predict(z).mean;
        total += (f_hat - f).norm();
    }
    total / points.len().max(1) as f64
}
