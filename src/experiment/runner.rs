//! Building an experiment from its file and running it (Algorithm 1 with a learner in the loop),
//! with the baseline on the same seeds, trials in parallel, and the outputs.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use kle3_core::explore::{Component, Kle3Controller, Kle3Settings, Mode, SearchDomain};
use kle3_core::linalg::diag;
use kle3_core::{
    EquilibriumPolicy, ImportanceMeasure, Learner, LearnerError, Observed, Plant, Prediction,
    Vector,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;
use serde_json::json;

use super::registry::{self, lookup};
use super::spec::{ConfigError, ExperimentFile};

/// Set (e.g. by a Ctrl-C handler) to stop running trials at the next step; what ran is kept and
/// written, and the summary says `"interrupted": true`.
pub static INTERRUPT: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// One entry of the search domain.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DomainEntry {
    /// State or control component name.
    pub name: String,
    /// Lower bound.
    pub lower: f64,
    /// Upper bound.
    pub upper: f64,
}

/// `[coverage]`: the search domain, Σ (diagonal) and the μ⋆ weight R (diagonal).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CoverageSpec {
    /// Search-domain components and bounds.
    pub domain: Vec<DomainEntry>,
    /// Σ diagonal (one per domain component, or one for all). Default 0.1.
    #[serde(default)]
    pub sigma: Vec<f64>,
    /// R for μ⋆, diagonal (one per control, or one for all). Default 1.
    #[serde(default)]
    pub r: Vec<f64>,
}

/// `[run]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunSpec {
    /// Experiment name (output folder prefix). Default: the file's stem.
    pub name: Option<String>,
    /// Simulated duration \[s\]. Default 10.
    pub duration: f64,
    /// Seed of trial 0 (trial k uses seed + k). Default 0.
    pub seed: u64,
    /// Trials. Default 1.
    pub trials: usize,
    /// Safety envelope checked at every step of every run: `{ state_name = bound, … }` means
    /// |xᵢ| ≤ bound (the state's own units). The summary says whether each run stayed inside.
    /// Default: none.
    pub state_limits: std::collections::BTreeMap<String, f64>,
}

impl Default for RunSpec {
    fn default() -> Self {
        Self {
            name: None,
            duration: 10.0,
            seed: 0,
            trials: 1,
            state_limits: Default::default(),
        }
    }
}

#[derive(Debug, Clone)]
enum Measurement {
    ShapeHeight {
        component: usize,
        amplitude: f64,
        wavelength: f64,
        noise: f64,
    },
    StateDerivative {
        components: Vec<usize>,
        noise: f64,
    },
}

#[derive(Debug, Clone)]
enum Baseline {
    PolicyOnly,
    /// Uniform noise of ± fraction·(range/2) on each bounded control.
    Noise {
        fraction: f64,
    },
    /// Uniform noise matched to the trial's KL-E3 run, per control: the same mean |u| (total
    /// control effort; the amplitude is found by fixed-point iteration on re-runs) or the same
    /// mean |u − μ(x)| (what the run added to the policy).
    MatchedNoise {
        total_effort: bool,
    },
}

/// Fixed-point iterations for `matched_noise` with `match = "effort"`, and the relative
/// tolerance at which they stop.
const MATCH_ITERATIONS: usize = 8;
const MATCH_TOLERANCE: f64 = 0.01;

/// What one run of a trial does.
#[derive(Debug, Clone, Copy)]
enum RunKind<'a> {
    Explore,
    /// A baseline; for `matched_noise` the amplitude aₖ per control of its uniform noise ±aₖ.
    Baseline(&'a Baseline, Option<&'a [f64]>),
}

/// `[learner]`: its type, parameters (without `type` and `inputs`), inputs.
#[derive(Debug, Clone)]
struct LearnerSpec {
    kind: String,
    table: toml::Table,
    inputs: Vec<String>,
    comps: Vec<Component>,
}

/// A loaded, validated experiment.
#[derive(Debug, Clone)]
pub struct Experiment {
    file: ExperimentFile,
    plugins: Vec<kle3_core::plugin::LoadedPlugin>,
    /// `[run]`.
    pub run: RunSpec,
    explore: Kle3Settings,
    coverage: CoverageSpec,
    learner: Option<LearnerSpec>,
    measurement: Option<Measurement>,
    /// (label, baseline): the label names the output file and the summary entry.
    baselines: Vec<(String, Baseline)>,
    /// (state index, name, bound) from `[run] state_limits`.
    state_limits: Vec<(usize, String, f64)>,
}

struct Trial {
    world: Box<dyn Plant>,
    x0: Vector,
    policy: Box<dyn EquilibriumPolicy>,
    controller: Kle3Controller,
    measure: Box<dyn ImportanceMeasure>,
    learner: Option<Box<dyn Learner>>,
}

/// A learner that knows nothing (measures without a learner ignore it).
struct NoLearner;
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

fn component(dims: &kle3_core::Dims, name: &str) -> Option<Component> {
    dims.state_names
        .iter()
        .position(|n| n == name)
        .map(Component::State)
        .or_else(|| {
            dims.control_names
                .iter()
                .position(|n| n == name)
                .map(Component::Control)
        })
}

/// Why a run failed after validation.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The config was refused.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// An output could not be written.
    #[error("writing {path}: {message}")]
    Io { path: String, message: String },
    /// The controller refused a state (e.g. the world produced NaN).
    #[error("trial {trial}, t = {t:.3} s: {message}")]
    Control {
        trial: usize,
        t: f64,
        message: String,
    },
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
    /// Summary numbers.
    pub summary: serde_json::Value,
    /// For a shape measurement: (s, true height, GP mean, GP std) over the domain, and the
    /// stored points (s, y).
    pub shape: Option<ShapeCurve>,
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
    /// Loads and validates (builds every object once) an experiment file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        Self::from_file(ExperimentFile::load(path)?)
    }

    /// From parsed text.
    pub fn from_file(file: ExperimentFile) -> Result<Self, ConfigError> {
        let run: RunSpec = file.section("run")?;
        if !(run.duration.is_finite() && run.duration > 0.0) {
            return Err(file.error(
                "run",
                format!(
                    "[run] duration = {}: expected a finite value > 0",
                    run.duration
                ),
            ));
        }
        if run.trials == 0 {
            return Err(file.error("run", "[run] trials = 0: expected at least 1".into()));
        }
        let explore: Kle3Settings = file.section("explore")?;
        explore
            .validate()
            .map_err(|e| file.error("explore", format!("[explore] {e}")))?;
        if !file.has("coverage") {
            return Err(file.error(
                "coverage",
                "missing [coverage] (domain = [{ name = ..., lower = ..., upper = ... }])".into(),
            ));
        }
        let coverage: CoverageSpec = file.section("coverage")?;
        let plugins = super::plugins::load_listed(&file)?;
        let mut me = Self {
            file,
            plugins,
            run,
            explore,
            coverage,
            learner: None,
            measurement: None,
            baselines: Vec::new(),
            state_limits: Vec::new(),
        };
        // Build once to validate everything and resolve names against the plants.
        let world = me.world()?;
        let dims = world.0.dims().clone();
        if let Some((kind, mut t)) = me.file.role("learner")? {
            let builtin = registry::LEARNERS.iter().any(|e| e.0 == kind);
            let plugin = me
                .plugins
                .iter()
                .any(|p| p.learners.iter().any(|l| l.name == kind));
            if !builtin && !plugin {
                let extra: Vec<&str> = me
                    .plugins
                    .iter()
                    .flat_map(|p| p.learners.iter().map(|l| l.name.as_str()))
                    .collect();
                return Err(registry::unknown(
                    &me.file,
                    "learner",
                    &kind,
                    registry::LEARNERS
                        .iter()
                        .map(|e| e.0)
                        .chain(extra.iter().copied()),
                ));
            }
            let inputs: Vec<String> = match t.remove("inputs") {
                None => {
                    return Err(me.file.error(
                        "learner",
                        "[learner] needs `inputs = [...]`: the names of the state or control components the learner takes as input".into(),
                    ))
                }
                Some(v) => v.try_into().map_err(|e: toml::de::Error| {
                    me.file.error(
                        "learner",
                        format!("[learner] inputs: {}; expected a list of component names", e.message()),
                    )
                })?,
            };
            let comps = inputs
                .iter()
                .map(|n| {
                    component(&dims, n)
                        .ok_or_else(|| me.unknown_name("learner", "inputs", n, &dims))
                })
                .collect::<Result<Vec<_>, _>>()?;
            me.learner = Some(LearnerSpec {
                kind,
                table: t,
                inputs,
                comps,
            });
        }
        if let Some((kind, t)) = me.file.role("measurement")? {
            me.measurement = Some(me.measurement_spec(&kind, &t, &dims)?);
        }
        me.baselines = me.baselines()?;
        for (name, &bound) in &me.run.state_limits {
            let i = dims
                .state_names
                .iter()
                .position(|n| n == name)
                .ok_or_else(|| me.unknown_name("run", "state_limits", name, &dims))?;
            if !(bound.is_finite() && bound > 0.0) {
                return Err(me.file.error(
                    "run",
                    format!("[run] state_limits: {name} = {bound}: expected a finite bound > 0"),
                ));
            }
            me.state_limits.push((i, name.clone(), bound));
        }
        if me.learner.is_some() != me.measurement.is_some() {
            return Err(me.file.error(
                "learner",
                "[learner] and [measurement] go together: give both or neither".into(),
            ));
        }
        me.build_trial(0)?;
        Ok(me)
    }

    /// `[baseline]` or `[[baseline]]`s (default: the policy alone), each with its label: its
    /// type, with `_2`, `_3`, … appended when a type repeats.
    fn baselines(&self) -> Result<Vec<(String, Baseline)>, ConfigError> {
        let f = &self.file;
        let given = f.roles("baseline")?;
        if given.is_empty() {
            return Ok(vec![("policy_only".into(), Baseline::PolicyOnly)]);
        }
        let mut out: Vec<(String, Baseline)> = Vec::new();
        let mut kinds: Vec<String> = Vec::new();
        for (kind, t) in given {
            let b = match kind.as_str() {
                "policy_only" => {
                    if let Some(k) = t.keys().next() {
                        return Err(f.error(
                            "baseline",
                            format!("[baseline] type \"policy_only\": unknown field `{k}`; it takes no parameters"),
                        ));
                    }
                    Baseline::PolicyOnly
                }
                "matched_noise" => {
                    #[derive(Deserialize)]
                    #[serde(deny_unknown_fields)]
                    struct M {
                        #[serde(default, rename = "match")]
                        matched: Option<String>,
                    }
                    let m: M = f.params("baseline", &kind, &t)?;
                    let total_effort = match m.matched.as_deref() {
                        None | Some("effort") => true,
                        Some("perturbation") => false,
                        Some(other) => {
                            return Err(f.error(
                                "baseline",
                                format!("[baseline] match = \"{other}\": expected \"effort\" (mean |u|) or \"perturbation\" (mean |u − μ(x)|)"),
                            ))
                        }
                    };
                    Baseline::MatchedNoise { total_effort }
                }
                "noise" => {
                    #[derive(Deserialize)]
                    #[serde(deny_unknown_fields)]
                    struct N {
                        fraction: f64,
                    }
                    let n: N = f.params("baseline", &kind, &t)?;
                    if !(n.fraction.is_finite() && (0.0..=1.0).contains(&n.fraction)) {
                        return Err(f.error(
                            "baseline",
                            format!(
                                "[baseline] fraction = {}: expected a value in [0, 1]",
                                n.fraction
                            ),
                        ));
                    }
                    Baseline::Noise {
                        fraction: n.fraction,
                    }
                }
                _ => {
                    return Err(registry::unknown(
                        f,
                        "baseline",
                        &kind,
                        registry::BASELINES.iter().map(|e| e.0),
                    ))
                }
            };
            kinds.push(kind.clone());
            let repeats = kinds.iter().filter(|k| **k == kind).count() - 1;
            let label = if repeats == 0 {
                kind.clone()
            } else {
                format!("{kind}_{}", repeats + 1)
            };
            out.push((label, b));
        }
        Ok(out)
    }

    fn unknown_name(
        &self,
        section: &str,
        field: &str,
        name: &str,
        dims: &kle3_core::Dims,
    ) -> ConfigError {
        let all: Vec<&str> = dims
            .state_names
            .iter()
            .chain(dims.control_names.iter())
            .map(String::as_str)
            .collect();
        let hint = kle3_core::explore::closest(name, all.iter().copied())
            .map(|c| format!(" (did you mean `{c}`?)"))
            .unwrap_or_default();
        self.file.error(section, format!("[{section}] {field}: `{name}` is not a state or control of the world{hint}; expected one of {}", all.join(", ")))
    }

    fn measurement_spec(
        &self,
        kind: &str,
        t: &toml::Table,
        dims: &kle3_core::Dims,
    ) -> Result<Measurement, ConfigError> {
        let f = &self.file;
        let state = |n: &str| -> Result<usize, ConfigError> {
            dims.state_names
                .iter()
                .position(|s| s == n)
                .ok_or_else(|| self.unknown_name("measurement", "component", n, dims))
        };
        match kind {
            "shape_height" => {
                #[derive(Deserialize)]
                #[serde(deny_unknown_fields)]
                struct S {
                    component: String,
                    amplitude: f64,
                    wavelength: f64,
                    #[serde(default)]
                    noise: f64,
                }
                let s: S = f.params("measurement", kind, t)?;
                Ok(Measurement::ShapeHeight {
                    component: state(&s.component)?,
                    amplitude: s.amplitude,
                    wavelength: s.wavelength,
                    noise: s.noise,
                })
            }
            "state_derivative" => {
                #[derive(Deserialize)]
                #[serde(deny_unknown_fields)]
                struct S {
                    components: Vec<String>,
                    #[serde(default)]
                    noise: f64,
                }
                let s: S = f.params("measurement", kind, t)?;
                let components = s
                    .components
                    .iter()
                    .map(|c| state(c))
                    .collect::<Result<Vec<_>, _>>()?;
                Ok(Measurement::StateDerivative {
                    components,
                    noise: s.noise,
                })
            }
            _ => Err(registry::unknown(
                f,
                "measurement",
                kind,
                registry::MEASUREMENTS.iter().map(|e| e.0),
            )),
        }
    }

    fn world(&self) -> Result<registry::BuiltPlant, ConfigError> {
        let (kind, t) = self.file.role("world")?.ok_or_else(|| {
            self.file
                .error("world", "missing [world] (the simulated robot)".into())
        })?;
        if kind == "linearized" {
            return Err(self.file.error(
                "world",
                "[world] type \"linearized\" is only valid for [model]".into(),
            ));
        }
        let built = match super::plugins::plant(&self.plugins, &self.file, "world", &kind, &t)? {
            Some(p) => p,
            None => {
                let b = lookup(&self.file, "world", &kind, registry::PLANTS)
                    .map_err(|e| self.with_plugin_names(e, "world", &kind))?;
                b(&self.file, "world", &t, None)?
            }
        };
        // Names are how configs and CSV columns refer to components: they must be unique.
        let d = built.0.dims();
        let all: Vec<&String> = d.state_names.iter().chain(&d.control_names).collect();
        if let Some(dup) = all.iter().enumerate().find(|(i, n)| all[..*i].contains(n)) {
            return Err(self.file.error(
                "world",
                format!("[world] type \"{kind}\": the component name `{}` is used twice among its states and controls ({}); names must be unique", dup.1, all.iter().map(|s| s.as_str()).collect::<Vec<_>>().join(", ")),
            ));
        }
        Ok(built)
    }

    fn with_plugin_names(&self, e: ConfigError, section: &str, kind: &str) -> ConfigError {
        let extra: Vec<&str> = self
            .plugins
            .iter()
            .flat_map(|p| p.plants.iter().map(|t| t.name.as_str()))
            .collect();
        if extra.is_empty() {
            return e;
        }
        let names = registry::PLANTS
            .iter()
            .map(|e| e.0)
            .chain(extra.iter().copied());
        registry::unknown(&self.file, section, kind, names)
    }

    /// The loaded plugins.
    pub fn plugins(&self) -> &[kle3_core::plugin::LoadedPlugin] {
        &self.plugins
    }

    fn build_trial(&self, trial: usize) -> Result<Trial, ConfigError> {
        let f = &self.file;
        let (world, x0) = self.world()?;
        let model = match f.role("model")? {
            None => self.world()?.0,
            Some((kind, t)) => {
                lookup(f, "model", &kind, registry::PLANTS)?(f, "model", &t, Some(world.as_ref()))?
                    .0
            }
        };
        if model.dims().nx != world.dims().nx || model.dims().nu != world.dims().nu {
            return Err(f.error(
                "model",
                format!(
                    "[model] has nx = {}, nu = {} but the world has {}, {}",
                    model.dims().nx,
                    model.dims().nu,
                    world.dims().nx,
                    world.dims().nu
                ),
            ));
        }
        let (pk, pt) = f
            .role("policy")?
            .ok_or_else(|| f.error("policy", "missing [policy] (the equilibrium policy)".into()))?;
        let (policy, policy2) = match super::plugins::policy(&self.plugins, f, &pk, &pt)? {
            Some(p) => (
                p,
                super::plugins::policy(&self.plugins, f, &pk, &pt)?.expect("same type"),
            ),
            None => {
                let pb = lookup(f, "policy", &pk, registry::POLICIES)?;
                (pb(f, &pt, model.as_ref())?, pb(f, &pt, model.as_ref())?)
            }
        };
        let task = match f.role("task")? {
            None => registry::TASKS[0].2(f, &toml::Table::new(), model.as_ref())?,
            Some((k, t)) => match super::plugins::task(&self.plugins, f, &k, &t)? {
                Some(c) => c,
                None => lookup(f, "task", &k, registry::TASKS)?(f, &t, model.as_ref())?,
            },
        };
        let measure = match f.role("measure")? {
            None => Box::new(kle3_core::UniformImportance) as Box<dyn ImportanceMeasure>,
            Some((k, t)) => match super::plugins::measure(&self.plugins, f, &k, &t)? {
                Some(m) => m,
                None => lookup(f, "measure", &k, registry::MEASURES)?(f, &t)?,
            },
        };
        let c = &self.coverage;
        let names: Vec<(&str, f64, f64)> = c
            .domain
            .iter()
            .map(|d| (d.name.as_str(), d.lower, d.upper))
            .collect();
        let domain = SearchDomain::new(model.dims(), &names)
            .map_err(|e| f.error("coverage", format!("[coverage] domain: {e}")))?;
        let d = domain.dim();
        let sigma = broadcast(f, "sigma", &c.sigma, d, 0.1, "one per domain component")?;
        let nu = model.dims().nu;
        let r = broadcast(f, "r", &c.r, nu, 1.0, "one per control")?;
        let settings = Kle3Settings {
            seed: self
                .explore
                .seed
                .wrapping_add(self.run.seed)
                .wrapping_add(trial as u64),
            ..self.explore.clone()
        };
        let controller = Kle3Controller::new(
            model,
            policy,
            task,
            domain,
            &diag(&sigma),
            &diag(&r),
            settings,
        )
        .map_err(|e| f.error("coverage", format!("controller: {e}")))?;
        let learner = self.build_learner()?;
        Ok(Trial {
            world,
            x0,
            policy: policy2,
            controller,
            measure,
            learner,
        })
    }

    /// What the controller plans with (the `[model]` type, or the world's when absent): βλ is
    /// certified on this model's rollout; the world check measures how it carries over.
    fn model_kind(&self) -> String {
        match self.file.role("model") {
            Ok(Some((k, _))) => format!("[model] {k}"),
            _ => "[world] (no [model] given)".into(),
        }
    }

    /// The `[learner]`, built-in or from a plugin, checked against its inputs and the
    /// measurement's outputs.
    fn build_learner(&self) -> Result<Option<Box<dyn Learner>>, ConfigError> {
        let Some(spec) = &self.learner else {
            return Ok(None);
        };
        let f = &self.file;
        let outputs = match &self.measurement {
            Some(Measurement::StateDerivative { components, .. }) => components.len(),
            _ => 1,
        };
        let d = spec.inputs.len();
        let l = match super::plugins::learner(&self.plugins, f, &spec.kind, &spec.table)? {
            Some(l) => l,
            None => {
                lookup(f, "learner", &spec.kind, registry::LEARNERS)?(f, &spec.table, d, outputs)?
            }
        };
        if l.input_dim() != d || l.output_dim() != outputs {
            return Err(f.error(
                "learner",
                format!(
                    "[learner] inputs: learner `{}` takes {} input(s) and gives {} output(s), but inputs lists {d} and the measurement gives {outputs}",
                    spec.kind,
                    l.input_dim(),
                    l.output_dim()
                ),
            ));
        }
        Ok(Some(l))
    }

    fn truth(&self, x: &Vector, next: &Vector, dt: f64) -> Vector {
        match &self.measurement {
            Some(Measurement::ShapeHeight {
                component,
                amplitude,
                wavelength,
                ..
            }) => Vector::from_element(
                1,
                amplitude * (2.0 * std::f64::consts::PI * next[*component] / wavelength).sin(),
            ),
            Some(Measurement::StateDerivative { components, .. }) => Vector::from_iterator(
                components.len(),
                components.iter().map(|&c| (next[c] - x[c]) / dt),
            ),
            None => Vector::zeros(0),
        }
    }

    /// Runs one trial's KL-E3 run or one of its baselines.
    fn run_one(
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
        let steps = (self.run.duration / dt).round() as usize;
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
        let mut windows = 0usize;
        let mut max_bound = 0.0f64;
        let mut z = Vector::zeros(comps.len());
        let mut mu = Vector::zeros(nu);
        let mut interrupted = false;
        let mut diverged: Option<f64> = None;
        let (mut prev_mode, mut v_mu, mut window_bound, mut worst_ratio, mut violations) =
            (Mode::Equilibrium, 0.0, 0.0, 0.0f64, 0usize);
        let mut x_mu = Vector::zeros(nx);
        let mut worst_overshoot = f64::NEG_INFINITY;
        let (mut m_mu, mut m_u) = (Vector::zeros(nx), Vector::zeros(nx));
        let (mut excess_model, mut violations_model) = (0.0, 0usize);
        let (mut sum_abs_u, mut sum_abs_du) = (vec![0.0; nu], vec![0.0; nu]);
        let mut max_abs_x = vec![0.0f64; nx];
        let (mut learner_errors, mut learner_first_error) = (0usize, None::<String>);
        for i in 0..steps {
            if INTERRUPT.load(std::sync::atomic::Ordering::Relaxed) {
                interrupted = true;
                break;
            }
            on_step();
            let t = i as f64 * dt;
            tr.policy.control(&x, &mut mu);
            let (mode, mig, tau, lambda, beta, bound) = if explore {
                let learner_ref: &dyn Learner = match &tr.learner {
                    Some(g) => g.as_ref(),
                    None => &NoLearner,
                };
                let measure = &tr.measure;
                let policy = &tr.policy;
                let xs = x.clone();
                // Samples of the search domain → learner inputs: domain components from the sample,
                // other states from the current state, controls from μ at that state.
                let mut imp = |s: &[Vector], out: &mut [f64]| {
                    if comps.is_empty() {
                        measure.evaluate(learner_ref, s, out);
                        return;
                    }
                    let zs: Vec<Vector> = s
                        .iter()
                        .map(|sj| {
                            let mut xf = xs.clone();
                            for (k, c) in dom.iter().enumerate() {
                                if let Component::State(i) = c {
                                    xf[*i] = sj[k];
                                }
                            }
                            let mut uf = Vector::zeros(nu);
                            policy.control(&xf, &mut uf);
                            for (k, c) in dom.iter().enumerate() {
                                if let Component::Control(i) = c {
                                    uf[*i] = sj[k];
                                }
                            }
                            Vector::from_iterator(
                                comps.len(),
                                comps.iter().map(|c| match c {
                                    Component::State(i) => xf[*i],
                                    Component::Control(i) => uf[*i],
                                }),
                            )
                        })
                        .collect();
                    measure.evaluate(learner_ref, &zs, out);
                };
                let d =
                    tr.controller
                        .step(t, &x, &mut imp, &mut u)
                        .map_err(|e| RunError::Control {
                            trial,
                            t,
                            message: e.to_string(),
                        })?;
                if d.planned && d.lambda > 0.0 {
                    windows += 1;
                    max_bound = max_bound.max(d.bound);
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
                sum_abs_u[k] += u[k].abs();
                sum_abs_du[k] += (u[k] - mu[k]).abs();
            }
            for (m, v) in max_abs_x.iter_mut().zip(x.iter()) {
                *m = m.max(v.abs());
            }
            tr.world.step(&x, &u, dt, &mut next);
            // The certified bound, checked on the world: inside a window, V(x) − V_μ(x) ≤ βλ with
            // V_μ accumulating the rise V would have had under μ from the actual state — once with
            // the world's counterfactual (what a simulation can know), once with the planning
            // model's (what a robot can know, and what the window guard bounds).
            if explore && mode == Mode::Exploring {
                if prev_mode != Mode::Exploring || (lambda > 0.0 && (tau - t).abs() < 0.5 * dt) {
                    v_mu = lyap_v(tr.policy.as_ref(), &x);
                    window_bound = bound;
                    excess_model = 0.0;
                }
                let model = tr.controller.model();
                model.step(&x, &mu, dt, &mut m_mu);
                model.step(&x, &u, dt, &mut m_u);
                let v_next = lyap_v(tr.policy.as_ref(), &next);
                excess_model += v_next - lyap_v(tr.policy.as_ref(), &m_mu);
                // The guard can only act on predictions: one step's model error is allowed.
                let last_error = (v_next - lyap_v(tr.policy.as_ref(), &m_u)).max(0.0);
                if excess_model - window_bound - last_error > 1e-9 * (1.0 + window_bound.abs()) {
                    violations_model += 1;
                }
                tr.world.step(&x, &mu, dt, &mut x_mu);
                v_mu += lyap_v(tr.policy.as_ref(), &x_mu) - lyap_v(tr.policy.as_ref(), &x);
                let excess = lyap_v(tr.policy.as_ref(), &next) - v_mu;
                if excess.is_finite() && window_bound > 0.0 {
                    worst_ratio = worst_ratio.max(excess / window_bound);
                    worst_overshoot = worst_overshoot.max(excess - window_bound);
                }
                if excess > window_bound * (1.0 + 1e-9) + 1e-12 {
                    violations += 1;
                }
            }
            prev_mode = mode;
            if !next.iter().all(|v| v.is_finite()) {
                // The world blew up (e.g. a robot that fell): keep what ran, say so.
                diverged = Some(t);
                break;
            }
            if let Some(g) = tr.learner.as_mut() {
                let mut y = self.truth(&x, &next, dt);
                let noise = match &self.measurement {
                    Some(Measurement::ShapeHeight { noise, .. })
                    | Some(Measurement::StateDerivative { noise, .. }) => *noise,
                    None => 0.0,
                };
                for v in y.iter_mut() {
                    *v += noise * rng.random_range(-1.0..1.0);
                }
                for (k, c) in comps.iter().enumerate() {
                    z[k] = match c {
                        Component::State(i) => next[*i],
                        Component::Control(i) => u[*i],
                    };
                }
                if let Err(e) = g.observe(&z, &y) {
                    learner_errors += 1;
                    learner_first_error.get_or_insert_with(|| format!("t = {t:.3} s: {e}"));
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
            });
            std::mem::swap(&mut x, &mut next);
        }
        let wall = started.elapsed().as_secs_f64();
        let ran = records.len().max(1) as f64;
        let mean_effort: Vec<f64> = sum_abs_u.iter().map(|v| v / ran).collect();
        let mean_perturbation: Vec<f64> = sum_abs_du.iter().map(|v| v / ran).collect();
        // Summary: coverage of the first domain component, the shape RMSE, V.
        let c0 = &self.coverage.domain[0];
        let comp0 = dom[0];
        let sigma0 = self.coverage.sigma.first().copied().unwrap_or(0.1).sqrt();
        let grid: Vec<f64> = (0..201)
            .map(|k| c0.lower + (c0.upper - c0.lower) * k as f64 / 200.0)
            .collect();
        let visited: Vec<f64> = records
            .iter()
            .map(|r| match comp0 {
                Component::State(i) => r.x[i],
                Component::Control(i) => r.u[i],
            })
            .collect();
        let covered = grid
            .iter()
            .filter(|g| visited.iter().any(|v| (*v - **g).abs() <= 2.0 * sigma0))
            .count() as f64
            / grid.len() as f64;
        // For a shape measurement over the learner's only input: the true shape, the learner's
        // mean and std over the domain, and the RMSE of the mean.
        let shape_curve = match (&self.measurement, &tr.learner) {
            (
                Some(Measurement::ShapeHeight {
                    component,
                    amplitude,
                    wavelength,
                    ..
                }),
                Some(g),
            ) if comps == [Component::State(*component)] => Some(
                grid.iter()
                    .map(|s| {
                        let p = g.predict(&Vector::from_element(1, *s));
                        [
                            *s,
                            amplitude * (2.0 * std::f64::consts::PI * s / wavelength).sin(),
                            p.mean[0],
                            p.variance[0].max(0.0).sqrt(),
                        ]
                    })
                    .collect::<Vec<[f64; 4]>>(),
            ),
            _ => None,
        };
        let rmse = shape_curve.as_ref().map(|c| {
            (c.iter().map(|r| (r[2] - r[1]).powi(2)).sum::<f64>() / c.len() as f64).sqrt()
        });
        let max_v = records
            .iter()
            .map(|r| r.v)
            .fold(f64::NEG_INFINITY, f64::max);
        let mut dataset_csv = Vec::new();
        let stored = tr.learner.as_ref().map(|g| g.stored());
        if let (Some(g), Some(spec)) = (&tr.learner, &self.learner) {
            g.write_dataset_csv(&mut dataset_csv, &spec.inputs)
                .map_err(|e| RunError::Io {
                    path: "dataset".into(),
                    message: e.to_string(),
                })?;
        }
        let names = &tr.world.dims().state_names;
        let max_abs_state: serde_json::Map<String, serde_json::Value> = names
            .iter()
            .zip(&max_abs_x)
            .map(|(n, v)| (n.clone(), json!(v)))
            .collect();
        let limits_held = (!self.state_limits.is_empty()).then(|| {
            self.state_limits
                .iter()
                .all(|(i, _, b)| max_abs_x[*i] <= *b)
        });
        let label = match kind {
            RunKind::Explore => "kl_e3".to_string(),
            RunKind::Baseline(b, _) => self
                .baselines
                .iter()
                .find(|(_, x)| std::ptr::eq(x, b))
                .map_or("baseline".into(), |(l, _)| l.clone()),
        };
        let summary = json!({
            "trial": trial, "seed": seed, "mode": label,
            "steps": steps, "windows": windows, "max_bound": max_bound, "max_v": max_v,
            "final_v": records.last().map_or(f64::NAN, |r| r.v),
            "coverage": covered, "rmse": rmse,
            "mean_effort": mean_effort,
            "mean_perturbation": mean_perturbation,
            "max_abs_state": max_abs_state,
            "state_limits_held": limits_held,
            "dataset_size": stored.as_ref().map_or(0, |s| s.0.len()),
            "min_stored_delta": tr.learner.as_ref().and_then(|g| g.min_stored_novelty()),
            "learner_errors": learner_errors,
            "learner_first_error": learner_first_error,
            "wall_seconds": wall,
            "interrupted": interrupted,
            "diverged_at": diverged,
            "bound_certified_on": self.model_kind(),
            "windows_cut_by_guard": tr.controller.windows_cut(),
            "bound_held_with_model_counterfactual": violations_model == 0,
            "bound_held_on_world": violations == 0,
            "bound_violations_on_world": violations,
            "worst_rise_over_bound_on_world": worst_ratio,
            "worst_rise_minus_bound_on_world": if worst_overshoot.is_finite() { json!(worst_overshoot) } else { serde_json::Value::Null },
        });
        let shape = shape_curve.map(|curve| {
            let pts = stored
                .as_ref()
                .map(|(zs, ys)| zs.iter().zip(ys).map(|(z, y)| (z[0], y[0])).collect())
                .unwrap_or_default();
            (curve, pts)
        });
        Ok(RunResult {
            mean_perturbation,
            records,
            dataset_csv: String::from_utf8(dataset_csv).unwrap_or_default(),
            summary,
            shape,
        })
    }

    /// A trial: its KL-E3 run, then each baseline on the same seed.
    fn run_trial(&self, k: usize, on_step: &(dyn Fn() + Sync)) -> Result<TrialResult, RunError> {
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
            me.run.trials = t.max(1);
        }
        if let Some(s) = seed {
            me.run.seed = s;
        }
        let started = Instant::now();
        let n = me.run.trials;
        let threads = std::thread::available_parallelism()
            .map_or(1, |v| v.get())
            .min(n);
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

    /// Times `n` full planning cycles of trial 0's controller at the initial state (each call
    /// plans: no window is pending), with the experiment's importance measure, after 20 cycles
    /// of warm-up.
    pub fn bench_cycles(&self, n: usize) -> Result<BenchReport, RunError> {
        let mut tr = self.build_trial(0)?;
        let x = tr.x0.clone();
        let learner: &dyn Learner = match &tr.learner {
            Some(g) => g.as_ref(),
            None => &NoLearner,
        };
        let measure = &tr.measure;
        let mut imp = |s: &[Vector], out: &mut [f64]| measure.evaluate(learner, s, out);
        let mut times = Vec::with_capacity(n);
        for i in 0..n + 20 {
            let t = 1e6 * (i + 1) as f64;
            let start = Instant::now();
            tr.controller
                .plan(t, &x, &mut imp)
                .map_err(|e| RunError::Control {
                    trial: 0,
                    t,
                    message: e.to_string(),
                })?;
            if i >= 20 {
                times.push(start.elapsed().as_secs_f64() * 1e6);
            }
        }
        times.sort_by(f64::total_cmp);
        Ok(BenchReport {
            times_us: times,
            control_period_us: tr.controller.settings().dt * 1e6,
            horizon_steps: tr.controller.horizon_steps(),
        })
    }

    /// The file.
    pub fn file(&self) -> &ExperimentFile {
        &self.file
    }

    /// The default output folder: `runs/<name>-<unix seconds>`.
    pub fn default_out(&self) -> PathBuf {
        let name = self.run.name.clone().unwrap_or_else(|| {
            self.file
                .path
                .file_stem()
                .map_or("experiment".into(), |s| s.to_string_lossy().into_owned())
        });
        let secs = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        PathBuf::from("runs").join(format!("{name}-{secs}"))
    }

    /// Writes config.toml, trajectory.csv (trial 0's KL-E3 run), `baseline_<label>.csv` (trial 0's
    /// run of each baseline), dataset.csv, summary.json and the SVG plots.
    pub fn write_outputs(&self, report: &Report, out: &Path) -> Result<(), RunError> {
        let io = |p: &Path| {
            let path = p.display().to_string();
            move |e: std::io::Error| RunError::Io {
                path: path.clone(),
                message: e.to_string(),
            }
        };
        std::fs::create_dir_all(out).map_err(io(out))?;
        std::fs::write(
            out.join("config.toml"),
            format!(
                "# resolved from {}\n{}",
                self.file.path.display(),
                self.file.text
            ),
        )
        .map_err(io(out))?;
        let (dims_s, dims_c) = {
            let (w, _) = self.world()?;
            (w.dims().state_names.clone(), w.dims().control_names.clone())
        };
        let a = &report.trials[0].kl_e3;
        let files: Vec<(String, &RunResult)> = std::iter::once(("trajectory.csv".to_string(), a))
            .chain(
                report.trials[0]
                    .baselines
                    .iter()
                    .map(|(l, r)| (format!("baseline_{l}.csv"), r)),
            )
            .collect();
        for (name, r) in files {
            let path = out.join(name);
            let mut w = std::io::BufWriter::new(std::fs::File::create(&path).map_err(io(&path))?);
            writeln!(
                w,
                "t,{},{},mode,V,MIG,tau,lambda,beta,bound,min_delta",
                dims_s.join(","),
                dims_c.join(",")
            )
            .map_err(io(&path))?;
            for rec in &r.records {
                let xs: Vec<String> = rec.x.iter().map(|v| format!("{v:.6e}")).collect();
                let us: Vec<String> = rec.u.iter().map(|v| format!("{v:.6e}")).collect();
                writeln!(
                    w,
                    "{:.4},{},{},{},{:.6e},{:.6e},{:.4},{:.4},{:.6e},{:.6e},{:.6e}",
                    rec.t,
                    xs.join(","),
                    us.join(","),
                    rec.mode.as_str(),
                    rec.v,
                    rec.mig,
                    rec.tau,
                    rec.lambda,
                    rec.beta,
                    rec.bound,
                    rec.min_delta
                )
                .map_err(io(&path))?;
            }
            w.flush().map_err(io(&path))?;
        }
        std::fs::write(out.join("dataset.csv"), &a.dataset_csv).map_err(io(out))?;
        let c0 = &self.coverage.domain[0];
        let comp = dims_s
            .iter()
            .position(|n| *n == c0.name)
            .unwrap_or(usize::MAX);
        crate::plots::write_plots(
            out,
            &a.records,
            &dims_s,
            (comp, c0.lower, c0.upper, &c0.name),
        )
        .map_err(|message| RunError::Io {
            path: out.display().to_string(),
            message,
        })?;
        let plot_err = |message| RunError::Io {
            path: out.display().to_string(),
            message,
        };
        // The learned shape of trial 0's every run: shape.svg (KL-E3), shape_<label>.svg.
        let shapes = std::iter::once(("shape.svg".to_string(), "KL-E3", a)).chain(
            report.trials[0]
                .baselines
                .iter()
                .map(|(l, r)| (format!("shape_{l}.svg"), l.as_str(), r)),
        );
        for (file, label, r) in shapes {
            if let Some((curve, pts)) = &r.shape {
                crate::plots::shape_plot(&out.join(file), curve, pts, &c0.name, label)
                    .map_err(plot_err)?;
            }
        }
        // Coverage and RMSE (when there is one) of every run, over the trials.
        let agg = report.aggregate();
        let rows: Vec<(String, Vec<crate::plots::MetricStats>)> = report
            .labels()
            .into_iter()
            .map(|l| {
                let metrics = ["coverage", "rmse"]
                    .iter()
                    .filter(|m| agg[&l][**m].is_object())
                    .map(|m| {
                        let v = &agg[&l][*m];
                        let f = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
                        (m.to_string(), f("min"), f("mean"), f("max"))
                    })
                    .collect();
                (l, metrics)
            })
            .collect();
        crate::plots::comparison_plot(&out.join("comparison.svg"), &rows).map_err(plot_err)?;
        let summary = json!({
            "experiment": self.file.path.display().to_string(),
            "kle3_version": kle3_core::VERSION,
            "trials": report.trials.iter().map(|t| json!({
                "kl_e3": t.kl_e3.summary,
                "baselines": t.baselines.iter().map(|(l, r)| (l.clone(), r.summary.clone())).collect::<serde_json::Map<_, _>>(),
            })).collect::<Vec<_>>(),
            "aggregate": report.aggregate(),
            "state_limits": self.state_limits.iter().map(|(_, n, b)| (n.clone(), json!(b))).collect::<serde_json::Map<_, _>>(),
            "wall_seconds": report.wall_seconds,
        });
        std::fs::write(
            out.join("summary.json"),
            serde_json::to_string_pretty(&summary).expect("serialisable"),
        )
        .map_err(io(out))?;
        Ok(())
    }
}

impl Report {
    /// Every run of every trial as (label, run): `kl_e3` first, then the baselines.
    fn runs(&self) -> impl Iterator<Item = (&str, &RunResult)> {
        self.trials.iter().flat_map(|t| {
            std::iter::once(("kl_e3", &t.kl_e3))
                .chain(t.baselines.iter().map(|(l, r)| (l.as_str(), r)))
        })
    }

    /// The labels in order (`kl_e3`, then each baseline).
    pub fn labels(&self) -> Vec<String> {
        let mut v = vec!["kl_e3".to_string()];
        if let Some(t) = self.trials.first() {
            v.extend(t.baselines.iter().map(|(l, _)| l.clone()));
        }
        v
    }

    /// Across trials, per label: mean / min / max of coverage, RMSE and mean effort (mean |u|
    /// over controls), and whether the bound and the state limits held in every trial.
    pub fn aggregate(&self) -> serde_json::Value {
        let stat = |v: &[f64]| -> serde_json::Value {
            if v.is_empty() {
                return serde_json::Value::Null;
            }
            let mean = v.iter().sum::<f64>() / v.len() as f64;
            json!({
                "mean": mean,
                "min": v.iter().copied().fold(f64::INFINITY, f64::min),
                "max": v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            })
        };
        let mut out = serde_json::Map::new();
        for label in self.labels() {
            let runs: Vec<&RunResult> = self
                .runs()
                .filter(|(l, _)| *l == label)
                .map(|(_, r)| r)
                .collect();
            let nums = |key: &str| -> Vec<f64> {
                runs.iter()
                    .filter_map(|r| r.summary[key].as_f64())
                    .collect()
            };
            let effort: Vec<f64> = runs
                .iter()
                .filter_map(|r| r.summary["mean_effort"].as_array())
                .map(|a| a.iter().filter_map(|v| v.as_f64()).sum::<f64>() / a.len().max(1) as f64)
                .collect();
            let all = |key: &str| -> serde_json::Value {
                let v: Vec<bool> = runs
                    .iter()
                    .filter_map(|r| r.summary[key].as_bool())
                    .collect();
                if v.is_empty() {
                    serde_json::Value::Null
                } else {
                    json!(v.iter().all(|b| *b))
                }
            };
            out.insert(
                label,
                json!({
                    "trials": runs.len(),
                    "coverage": stat(&nums("coverage")),
                    "rmse": stat(&nums("rmse")),
                    "mean_effort": stat(&effort),
                    "windows": stat(&nums("windows")),
                    "bound_held_with_model_counterfactual": all("bound_held_with_model_counterfactual"),
                    "bound_held_on_world": all("bound_held_on_world"),
                    "state_limits_held": all("state_limits_held"),
                }),
            );
        }
        serde_json::Value::Object(out)
    }

    /// A few lines for a terminal: per label, coverage, RMSE and effort (mean over trials).
    pub fn table(&self) -> String {
        let agg = self.aggregate();
        let mut s = format!(
            "  {:<16} {:>9} {:>9} {:>9} {:>8}  {}\n",
            "run",
            "coverage",
            "RMSE",
            "effort",
            "windows",
            "βλ held (model V_μ / world V_μ), state limits held"
        );
        let f =
            |v: &serde_json::Value| v["mean"].as_f64().map_or("—".into(), |x| format!("{x:.4}"));
        for label in self.labels() {
            let a = &agg[&label];
            s += &format!(
                "  {:<16} {:>9} {:>9} {:>9} {:>8}  {} / {}, {}\n",
                label,
                f(&a["coverage"]),
                f(&a["rmse"]),
                f(&a["mean_effort"]),
                a["windows"]["mean"]
                    .as_f64()
                    .map_or("—".into(), |x| format!("{x:.1}")),
                a["bound_held_with_model_counterfactual"]
                    .as_bool()
                    .map_or("—", |b| if b { "yes" } else { "no" }),
                a["bound_held_on_world"]
                    .as_bool()
                    .map_or("—", |b| if b { "yes" } else { "no" }),
                a["state_limits_held"]
                    .as_bool()
                    .map_or("—", |b| if b { "yes" } else { "no" }),
            );
        }
        s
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

/// A `[coverage]` vector given as nothing (→ `default` everywhere), one number (→ repeated) or
/// exactly `n` numbers.
fn broadcast(
    f: &ExperimentFile,
    field: &str,
    v: &[f64],
    n: usize,
    default: f64,
    per: &str,
) -> Result<Vec<f64>, ConfigError> {
    match v.len() {
        0 => Ok(vec![default; n]),
        1 => Ok(vec![v[0]; n]),
        k if k == n => Ok(v.to_vec()),
        k => Err(f.error(
            "coverage",
            format!("[coverage] {field}: {k} numbers given, expected {n} ({per})"),
        )),
    }
}
