//! Building an experiment from its file: `[run]`, `[explore]` and `[coverage]`, then every role
//! (built-in specs from typetag's registry, else a loaded plugin's type), checked against each
//! other once at load time so that a file that loads can run.

use std::path::Path;
use std::sync::Arc;

use kle3_core::explore::{Component, Kle3Controller, Kle3Settings, SearchDomain};
use kle3_core::linalg::diag;
use kle3_core::{EquilibriumPolicy, ImportanceMeasure, Learner, Plant, Vector};
use serde::Deserialize;

use super::baselines::Baseline;
use super::evaluation::Evaluation;
use super::file::{ConfigError, ExperimentFile};
use super::measurement::Measurement;
use super::params::{state_index, unknown_component};
use super::registry::{
    self, BaselineSpec, BuildContext, BuiltPlant, LearnerSpec, MeasureSpec, MeasurementSpec,
    PlantSpec, PolicySpec, TaskSpec,
};

/// One entry of the search domain.
#[derive(Debug, Clone, Deserialize, schemars::JsonSchema)]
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
#[derive(
    Debug, Clone, Default, Deserialize, documented::DocumentedFields, schemars::JsonSchema,
)]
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
#[derive(Debug, Clone, Deserialize, documented::DocumentedFields, schemars::JsonSchema)]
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
    /// |xᵢ| ≤ bound, `{ state_name = [lower, upper] }` lower ≤ xᵢ ≤ upper (the state's own
    /// units). The summary says whether each run stayed inside. Default: none.
    pub state_limits: std::collections::BTreeMap<String, Limit>,
    /// Per-trial perturbation of the initial state: `{ state_name = a, … }` adds U[−a, a] to that
    /// component of x(0), drawn from the trial's seed (every run of a trial starts from the same
    /// state). Default: none.
    pub initial_uniform: std::collections::BTreeMap<String, f64>,
    /// Where exploration may go: `{ state_name = [lower, upper], … }`. A window whose path,
    /// predicted on the planning model over the horizon, leaves one of these boxes is refused,
    /// and no window starts while the robot is outside one (μ brings it back). Unlike
    /// `state_limits` (checked and reported), these act. Default: none.
    pub explore_within: std::collections::BTreeMap<String, [f64; 2]>,
    /// The most memory a run may take \[GiB\], estimated from the file before anything is
    /// allocated (horizon, memory window, samples, budget, duration × trials). Default: half
    /// this machine's memory.
    pub memory_limit_gib: Option<f64>,
}

/// A bound of `[run] state_limits`: |x| ≤ b, or [lower, upper].
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, schemars::JsonSchema)]
#[serde(untagged)]
pub enum Limit {
    /// |x| ≤ b.
    Abs(f64),
    /// lower ≤ x ≤ upper.
    Band([f64; 2]),
}

impl Limit {
    /// (lower, upper).
    pub fn interval(&self) -> (f64, f64) {
        match *self {
            Limit::Abs(b) => (-b, b),
            Limit::Band([lo, hi]) => (lo, hi),
        }
    }
}

impl Default for RunSpec {
    fn default() -> Self {
        Self {
            name: None,
            duration: 10.0,
            seed: 0,
            trials: 1,
            state_limits: Default::default(),
            initial_uniform: Default::default(),
            explore_within: Default::default(),
            memory_limit_gib: None,
        }
    }
}

/// `[learner]`: its spec (built-in) or type name (plugin), parameters without `type` and
/// `inputs`, and the inputs.
#[derive(Debug, Clone)]
pub(super) struct LearnerEntry {
    pub kind: String,
    pub table: toml::Table,
    pub inputs: Vec<String>,
    pub comps: Vec<Component>,
}

/// A loaded, validated experiment.
#[derive(Debug, Clone)]
pub struct Experiment {
    pub(super) file: ExperimentFile,
    pub(super) plugins: Vec<kle3_core::plugin::LoadedPlugin>,
    /// `[run]`.
    pub run: RunSpec,
    /// The controller's settings (`[explore]`).
    pub explore: Kle3Settings,
    pub(super) coverage: CoverageSpec,
    pub(super) learner: Option<LearnerEntry>,
    pub(super) measurement: Option<Arc<dyn Measurement>>,
    /// (label, baseline): the label names the output file and the summary entry.
    pub(super) baselines: Vec<(String, Baseline)>,
    /// (state index, name, lower, upper) from `[run] state_limits`.
    pub(super) state_limits: Vec<(usize, String, f64, f64)>,
    /// (state index, a) from `[run] initial_uniform`.
    pub(super) initial_uniform: Vec<(usize, f64)>,
    /// (state index, lower, upper) from `[run] explore_within`.
    pub(super) explore_within: Vec<(usize, f64, f64)>,
    /// `[evaluation]`.
    pub(super) evaluation: Option<Evaluation>,
    /// The spectral radius of the sampled closed loop x⁺ = Φ_dt(x, μ(x)) on the world where it
    /// is 5 s after x(0) (> 1: the policy diverges at the control period), and whether the loop
    /// diverged on the way (then the radius is at x(0)).
    pub closed_loop_radius: (f64, bool),
}

/// Everything one run of one trial uses, freshly built.
pub(super) struct Trial {
    pub world: Box<dyn Plant>,
    pub x0: Vector,
    /// μ for the runner (the controller owns its own copy).
    pub policy: Box<dyn EquilibriumPolicy>,
    pub controller: Kle3Controller,
    pub measure: Box<dyn ImportanceMeasure>,
    pub learner: Option<Box<dyn Learner>>,
}

pub(super) fn component(dims: &kle3_core::Dims, name: &str) -> Option<Component> {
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

impl Experiment {
    /// Loads and validates (builds every object once) an experiment file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        Self::from_file(ExperimentFile::load(path)?)
    }

    /// As [`Self::load`], with `section.field=value` assignments applied first
    /// ([`ExperimentFile::set`]).
    pub fn load_with(path: &Path, set: &[String]) -> Result<Self, ConfigError> {
        let mut f = ExperimentFile::load(path)?;
        for a in set {
            f.set(a, &super::file::SECTIONS)?;
        }
        Self::from_file(f)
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
        // round(duration/dt) steps are simulated: less than half a control period ran no step
        // and wrote empty results.
        if run.duration < explore.dt * (1.0 - 1e-9) {
            return Err(file.error(
                "run",
                format!(
                    "[run] duration = {}: expected at least one control period ([explore] dt = {} s)",
                    run.duration, explore.dt
                ),
            ));
        }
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
            initial_uniform: Vec::new(),
            explore_within: Vec::new(),
            evaluation: None,
            closed_loop_radius: (f64::NAN, false),
        };
        // Build once to validate everything and resolve names against the plants.
        let world = me.world()?;
        let dims = world.0.dims().clone();
        if let Some((kind, mut t)) = me.file.role("learner")? {
            let builtin = registry::names::<dyn LearnerSpec>().contains(&kind);
            let plugin = me
                .plugins
                .iter()
                .any(|p| p.learners.iter().any(|l| l.name == kind));
            if !builtin && !plugin {
                return Err(me.unknown_type::<dyn LearnerSpec>("learner", &kind));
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
            let ctx = me.ctx("learner");
            super::params::distinct_names(&ctx, "inputs", &inputs)?;
            let comps = inputs
                .iter()
                .map(|n| {
                    component(&dims, n).ok_or_else(|| unknown_component(&ctx, "inputs", n, &dims))
                })
                .collect::<Result<Vec<_>, _>>()?;
            me.learner = Some(LearnerEntry {
                kind,
                table: t,
                inputs,
                comps,
            });
        }
        if let Some((kind, t)) = me.file.role("measurement")? {
            let spec =
                registry::parse_builtin::<dyn MeasurementSpec>(&me.file, "measurement", &kind, &t)?;
            me.measurement = Some(spec.build(&me.ctx("measurement"), &dims)?);
        }
        me.baselines = me.baselines()?;
        for (name, limit) in &me.run.state_limits {
            let i = state_index(&me.ctx("run"), "state_limits", name, &dims)?;
            let (lo, hi) = limit.interval();
            let ok = match limit {
                Limit::Abs(b) => b.is_finite() && *b > 0.0,
                Limit::Band(_) => lo.is_finite() && hi.is_finite() && lo < hi,
            };
            if !ok {
                let given = match limit {
                    Limit::Abs(b) => b.to_string(),
                    Limit::Band([lo, hi]) => format!("[{lo}, {hi}]"),
                };
                return Err(me.file.error(
                    "run",
                    format!("[run] state_limits: {name} = {given}: expected a finite bound > 0 or [lower, upper] with lower < upper"),
                ));
            }
            me.state_limits.push((i, name.clone(), lo, hi));
        }
        for (name, &[lo, hi]) in &me.run.explore_within {
            let i = state_index(&me.ctx("run"), "explore_within", name, &dims)?;
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(me.file.error(
                    "run",
                    format!("[run] explore_within: {name} = [{lo}, {hi}]: expected finite bounds with lower < upper"),
                ));
            }
            me.explore_within.push((i, lo, hi));
        }
        // The default output folder is runs/<name>-<time>: `name = "../../etc"` wrote outside
        // runs/, `"a/b"` into a subfolder, `""` into `runs/-<time>`.
        if let Some(n) = &me.run.name {
            if n.trim().is_empty() || n == "." || n == ".." || n.contains(['/', '\\', '\0']) {
                return Err(me.file.error(
                    "run",
                    format!("[run] name = {n:?}: expected a plain folder name (not empty, no / or \\, not . or ..): the default output folder is runs/<name>-<time>"),
                ));
            }
        }
        for (name, &a) in &me.run.initial_uniform {
            let i = state_index(&me.ctx("run"), "initial_uniform", name, &dims)?;
            if !(a.is_finite() && a >= 0.0) {
                return Err(me.file.error(
                    "run",
                    format!("[run] initial_uniform: {name} = {a}: expected a finite amplitude ≥ 0"),
                ));
            }
            me.initial_uniform.push((i, a));
        }
        me.evaluation =
            Evaluation::from_file(&me.file, me.learner.as_ref().map_or(0, |l| l.inputs.len()))?;
        if me.learner.is_some() != me.measurement.is_some() {
            return Err(me.file.error(
                "learner",
                "[learner] and [measurement] go together: give both or neither".into(),
            ));
        }
        if let Some(g) = me.run.memory_limit_gib {
            if !(g.is_finite() && g > 0.0) {
                return Err(me.file.error(
                    "run",
                    format!("[run] memory_limit_gib = {g}: expected a finite value > 0"),
                ));
            }
        }
        me.check_memory(dims.nx, dims.nu, me.run.trials)?;
        let tr = me.build_trial(0)?;
        me.warn_at_load(&tr);
        Ok(me)
    }

    pub(super) fn ctx<'a>(&'a self, section: &'a str) -> BuildContext<'a> {
        BuildContext {
            file: &self.file,
            section,
        }
    }

    /// "Unknown type" for a plugin-capable role: the built-in names and the loaded plugins'.
    fn unknown_type<T: ?Sized>(&self, section: &str, kind: &str) -> ConfigError
    where
        Box<T>: serde::de::DeserializeOwned,
    {
        let role = match section {
            "world" | "model" => "plant",
            s => s,
        };
        let mut names = registry::names::<T>();
        for p in &self.plugins {
            names.extend(p.types(role).into_iter().map(|(n, _)| n.to_string()));
        }
        registry::unknown(&self.file, section, kind, names.iter().map(String::as_str))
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
            let spec = registry::parse_builtin::<dyn BaselineSpec>(f, "baseline", &kind, &t)?;
            let b = spec.build(&self.ctx("baseline"))?;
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

    /// The `[world]`: a plugin plant or a built-in one; its component names must be unique.
    pub(super) fn world(&self) -> Result<BuiltPlant, ConfigError> {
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
        let built = match self.plant("world", &kind, &t, None)? {
            Some(p) => p,
            None => return Err(self.unknown_type::<dyn PlantSpec>("world", &kind)),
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

    /// A plant of type `kind`: built-in first, then the plugins; `None` when neither has it.
    fn plant(
        &self,
        section: &str,
        kind: &str,
        t: &toml::Table,
        world: Option<&dyn Plant>,
    ) -> Result<Option<BuiltPlant>, ConfigError> {
        match registry::parse::<dyn PlantSpec>(&self.file, section, kind, t)? {
            Some(spec) => spec.build(&self.ctx(section), world).map(Some),
            None => super::plugins::plant(&self.plugins, &self.file, section, kind, t),
        }
    }

    /// The loaded plugins.
    pub fn plugins(&self) -> &[kle3_core::plugin::LoadedPlugin] {
        &self.plugins
    }

    fn policy(&self, model: &dyn Plant) -> Result<Box<dyn EquilibriumPolicy>, ConfigError> {
        let f = &self.file;
        let (kind, t) = f
            .role("policy")?
            .ok_or_else(|| f.error("policy", "missing [policy] (the equilibrium policy)".into()))?;
        if let Some(spec) = registry::parse::<dyn PolicySpec>(f, "policy", &kind, &t)? {
            return spec.build(&self.ctx("policy"), model);
        }
        super::plugins::policy(&self.plugins, f, &kind, &t)?
            .ok_or_else(|| self.unknown_type::<dyn PolicySpec>("policy", &kind))
    }

    pub(super) fn build_trial(&self, trial: usize) -> Result<Trial, ConfigError> {
        let f = &self.file;
        let (world, mut x0) = self.world()?;
        if !self.initial_uniform.is_empty() {
            use rand::{Rng, SeedableRng};
            let seed = self.run.seed.wrapping_add(trial as u64);
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0x5851_f42d_4c95_7f2d);
            for &(i, a) in &self.initial_uniform {
                x0[i] += a * rng.random_range(-1.0..=1.0);
            }
        }
        let model = match f.role("model")? {
            None => self.world()?.0,
            Some((kind, t)) => match self.plant("model", &kind, &t, Some(world.as_ref()))? {
                Some(m) => m.0,
                None => return Err(self.unknown_type::<dyn PlantSpec>("model", &kind)),
            },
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
        let (policy, policy2) = (self.policy(model.as_ref())?, self.policy(model.as_ref())?);
        let (task_kind, task_table) = f
            .role("task")?
            .unwrap_or_else(|| ("none".into(), toml::Table::new()));
        let task = match registry::parse::<dyn TaskSpec>(f, "task", &task_kind, &task_table)? {
            Some(spec) => spec.build(&self.ctx("task"), model.as_ref())?,
            None => super::plugins::task(&self.plugins, f, &task_kind, &task_table)?
                .ok_or_else(|| self.unknown_type::<dyn TaskSpec>("task", &task_kind))?,
        };
        let measure = match f.role("measure")? {
            None => Box::new(kle3_core::UniformImportance) as Box<dyn ImportanceMeasure>,
            Some((k, t)) => match registry::parse::<dyn MeasureSpec>(f, "measure", &k, &t)? {
                Some(spec) => spec.build(&self.ctx("measure"), self.coverage.domain.len())?,
                None => super::plugins::measure(&self.plugins, f, &k, &t)?
                    .ok_or_else(|| self.unknown_type::<dyn MeasureSpec>("measure", &k))?,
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
        let mut controller = controller;
        // Windows stay inside `[run] explore_within` and the world's own position limits (a
        // URDF's joint limits).
        let mut limits = self.explore_within.clone();
        limits.extend(world.state_limits());
        controller
            .set_state_limits(&limits)
            .map_err(|e| f.error("run", format!("[run] explore_within: {e}")))?;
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

    /// Σ's diagonal for a domain of `d` components (`[coverage] sigma`, broadcast; default 0.1).
    pub(super) fn sigma(&self, d: usize) -> Vec<f64> {
        match self.coverage.sigma.len() {
            0 => vec![0.1; d],
            1 => vec![self.coverage.sigma[0]; d],
            _ => self.coverage.sigma.clone(),
        }
    }

    /// What the controller plans with (the `[model]` type, or the world's when absent): βλ is
    /// certified on this model's rollout; the world check measures how it carries over.
    pub(super) fn model_kind(&self) -> String {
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
        let outputs = self.measurement.as_ref().map_or(1, |m| m.outputs());
        let d = spec.inputs.len();
        let l = match registry::parse::<dyn LearnerSpec>(f, "learner", &spec.kind, &spec.table)? {
            Some(s) => s.build(&self.ctx("learner"), d, outputs)?,
            None => super::plugins::learner(&self.plugins, f, &spec.kind, &spec.table)?
                .ok_or_else(|| self.unknown_type::<dyn LearnerSpec>("learner", &spec.kind))?,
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

    /// The file.
    pub fn file(&self) -> &ExperimentFile {
        &self.file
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
    // Both are diagonals of positive-definite matrices: a negative or zero entry was refused
    // later as "controller: Σ (coverage sigma) is not positive definite", naming no entry.
    if let Some((i, x)) = v
        .iter()
        .enumerate()
        .find(|(_, x)| !(x.is_finite() && **x > 0.0))
    {
        return Err(f.error(
            "coverage",
            format!("[coverage] {field}[{i}] = {x}: expected a finite value > 0"),
        ));
    }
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
