//! `kle3 train`: ARS on a world from a training file (`[world]`, `[reward]`, `[train]`), writing
//! the policy (`policy.json`, for `[policy] type = "ars_linear"`), the rollouts' data set
//! (`dataset.csv`, for `[model] type = "least_squares"`), the learning curve and a summary.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use kle3_core::ars::{self, ArsSettings, PolicyFile, Trained, POLICY_FORMAT};
use kle3_core::{Plant, TaskCost, Vector};
use serde_json::json;

use super::file::{ConfigError, ExperimentFile};
use super::outputs::write_atomic;
use super::params::state_index;
use super::registry::{self, BuildContext, PlantSpec, TaskSpec};

/// The sections of a training file.
pub const TRAIN_SECTIONS: [&str; 4] = ["world", "reward", "train", "plugins"];

/// A training file, built and checked.
pub struct TrainJob {
    file: ExperimentFile,
    plugins: Vec<kle3_core::plugin::LoadedPlugin>,
    /// The ARS settings of `[train]`.
    pub settings: ArsSettings,
    observed: Vec<usize>,
    terminate: Vec<(usize, f64, f64)>,
    x0: Vector,
    cost: Box<dyn TaskCost>,
}

/// What a training gave, with its wall time.
pub struct TrainReport {
    /// The result.
    pub trained: Trained,
    /// Wall time \[s\].
    pub wall_seconds: f64,
}

/// What a training will allocate \[bytes\] (f64 arithmetic: no overflow however large the
/// values), the worst case of rollouts that never terminate: every `record_every`-th step of
/// every rollout of every iteration stays in the data set as (x, u, ẋ) in three vectors, with
/// one record per iteration; one iteration's rollouts and directions are held at once, and the
/// final evaluation keeps every state.
fn memory_estimate(s: &ArsSettings, nx: usize, nu: usize) -> f64 {
    let (nx, nu, f) = (nx as f64, nu as f64, 8.0);
    let steps = (s.episode / s.dt).round().max(1.0);
    let rows = (steps / s.record_every as f64).ceil();
    // Three vectors' entries, their headers (24 B) and allocator overhead (≈ 16 B each).
    let row = f * (2.0 * nx + nu) + 3.0 * 40.0;
    let (iterations, directions) = (s.iterations as f64, s.directions as f64);
    let per_iteration = 2.0 * directions * rows * row;
    iterations * (per_iteration + 48.0)
        + per_iteration
        + directions * nx * nu * f
        + steps * (f * nx + 40.0)
}

/// Refuses a training whose [`memory_estimate`] exceeds the limit (`[train] memory_limit_gib`,
/// default half the machine's memory). It blames the field whose default would lower the
/// estimate most, and says what the estimate would be then.
fn check_memory(
    file: &ExperimentFile,
    s: &ArsSettings,
    (nx, nu): (usize, usize),
    limit_gib: Option<f64>,
) -> Result<(), ConfigError> {
    use super::memory::{about, default_limit_bytes, human, limit_text, shown, GIB};
    let total = memory_estimate(s, nx, nu);
    let limit = limit_gib.map_or_else(default_limit_bytes, |g| g * GIB);
    if total.is_finite() && total <= limit {
        return Ok(());
    }
    let d = ArsSettings::default();
    // (field, its value, its default, the estimate with the default in its place).
    let reset = |field: &'static str, value: f64, default: f64, with: ArsSettings| {
        (
            field,
            shown(value),
            shown(default),
            memory_estimate(&with, nx, nu),
        )
    };
    let (field, value, default, lowered) = [
        reset(
            "iterations",
            s.iterations as f64,
            d.iterations as f64,
            ArsSettings {
                iterations: d.iterations,
                ..s.clone()
            },
        ),
        reset(
            "directions",
            s.directions as f64,
            d.directions as f64,
            ArsSettings {
                directions: d.directions,
                top: s.top.min(d.directions),
                ..s.clone()
            },
        ),
        reset(
            "episode",
            s.episode,
            d.episode,
            ArsSettings {
                episode: d.episode,
                ..s.clone()
            },
        ),
        reset(
            "record_every",
            s.record_every as f64,
            d.record_every as f64,
            ArsSettings {
                record_every: d.record_every,
                ..s.clone()
            },
        ),
    ]
    .into_iter()
    .min_by(|a, b| a.3.total_cmp(&b.3))
    .expect("candidates");
    let limit_text = limit_text("train", limit_gib);
    Err(file.error(
        "train",
        format!(
            "[train] {field} = {value}: the training would need {} ({} with {field} = {default}, its default); the limit is {} ({limit_text})",
            about(total),
            about(lowered),
            human(limit)
        ),
    ))
}

impl TrainJob {
    /// Reads and builds a training file (every error located in it).
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        Self::load_with(path, &[])
    }

    /// [`Self::load`] with `--set section.field=value` assignments applied over the file, in
    /// order (as [`crate::experiment::Experiment::load_with`]); an error in such a value names
    /// the assignment, and summary.json lists them (`overrides`).
    pub fn load_with(path: &Path, set: &[String]) -> Result<Self, ConfigError> {
        let mut file = ExperimentFile::load_with_sections(path, &TRAIN_SECTIONS)?;
        for a in set {
            file.set(a, &TRAIN_SECTIONS)?;
        }
        let plugins = super::plugins::load_listed(&file)?;
        let mut t = file.table("train").cloned().unwrap_or_default();
        let observe: Option<Vec<String>> = match t.remove("observe") {
            None => None,
            Some(v) => Some(v.try_into().map_err(|e: toml::de::Error| {
                file.error(
                    "train",
                    format!(
                        "[train] observe: {}; expected a list of state names",
                        e.message()
                    ),
                )
            })?),
        };
        let memory_limit_gib = match t.remove("memory_limit_gib") {
            None => None,
            Some(v) => match v.as_float().or(v.as_integer().map(|i| i as f64)) {
                Some(g) if g.is_finite() && g > 0.0 => Some(g),
                _ => {
                    return Err(file.error(
                        "train",
                        format!("[train] memory_limit_gib = {v}: expected a finite value > 0"),
                    ))
                }
            },
        };
        let terminate: BTreeMap<String, [f64; 2]> = match t.remove("terminate") {
            None => BTreeMap::new(),
            Some(v) => v.try_into().map_err(|e: toml::de::Error| {
                file.error(
                    "train",
                    format!(
                        "[train] terminate: {}; expected {{ state = [lower, upper], … }}",
                        e.message()
                    ),
                )
            })?,
        };
        // Located at the field's value, named with its path (as an experiment's sections).
        let settings: ArsSettings =
            file.deserialize_located("train", toml::Value::Table(t), "[train]", 0)?;
        settings
            .validate()
            .map_err(|e| file.error("train", format!("[train] {e}")))?;
        let mut me = Self {
            file,
            plugins,
            settings,
            observed: Vec::new(),
            terminate: Vec::new(),
            x0: Vector::zeros(0),
            cost: Box::new(
                kle3_core::QuadraticCost::new(
                    kle3_core::Matrix::zeros(0, 0),
                    kle3_core::Matrix::zeros(0, 0),
                    kle3_core::Matrix::zeros(0, 0),
                    Vector::zeros(0),
                    Vector::zeros(0),
                )
                .expect("empty cost"),
            ),
        };
        let (world, x0) = me.world()?;
        let dims = world.dims().clone();
        check_memory(&me.file, &me.settings, (dims.nx, dims.nu), memory_limit_gib)?;
        let ctx = BuildContext {
            file: &me.file,
            section: "train",
        };
        me.observed = match observe {
            None => (0..dims.nx).collect(),
            Some(names) => names
                .iter()
                .map(|n| state_index(&ctx, "observe", n, &dims))
                .collect::<Result<_, _>>()?,
        };
        for (name, [lo, hi]) in &terminate {
            let i = state_index(&ctx, "terminate", name, &dims)?;
            if lo.partial_cmp(hi) != Some(std::cmp::Ordering::Less) {
                return Err(ctx.error(format!(
                    "terminate: {name} = [{lo}, {hi}]: expected lower < upper"
                )));
            }
            me.terminate.push((i, *lo, *hi));
        }
        let (kind, t) = me.file.role("reward")?.ok_or_else(|| {
            me.file.error("reward", "missing [reward]: the running cost ℓ(x, u) (reward per second = alive_bonus − ℓ), e.g. type = \"quadratic\"".into())
        })?;
        let spec = registry::parse_builtin::<dyn TaskSpec>(&me.file, "reward", &kind, &t)?;
        me.cost = spec.build(
            &BuildContext {
                file: &me.file,
                section: "reward",
            },
            world.as_ref(),
        )?;
        me.x0 = x0;
        Ok(me)
    }

    fn world(&self) -> Result<(Box<dyn Plant>, Vector), ConfigError> {
        let (kind, t) = self.file.role("world")?.ok_or_else(|| {
            self.file
                .error("world", "missing [world] (the simulated robot)".into())
        })?;
        let built = match registry::parse::<dyn PlantSpec>(&self.file, "world", &kind, &t)? {
            Some(spec) => spec.build(
                &BuildContext {
                    file: &self.file,
                    section: "world",
                },
                None,
            )?,
            None => super::plugins::plant(&self.plugins, &self.file, "world", &kind, &t)?
                .ok_or_else(|| {
                    let names = registry::names::<dyn PlantSpec>();
                    registry::unknown(&self.file, "world", &kind, names.iter().map(String::as_str))
                })?,
        };
        Ok(built)
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.file.path
    }

    /// The default output folder `runs/<file stem>-<UTC time>` (not yet created).
    pub fn default_out(&self) -> PathBuf {
        let stem = self
            .file
            .path
            .file_stem()
            .map_or("train".into(), |s| s.to_string_lossy().into_owned());
        PathBuf::from("runs").join(format!("{stem}-{}", super::outputs::iso_now()))
    }

    /// Trains; `progress` sees every iteration (false stops).
    pub fn run(
        &self,
        progress: &mut dyn FnMut(&ars::Iteration) -> bool,
    ) -> Result<TrainReport, String> {
        let start = std::time::Instant::now();
        let make = || {
            self.world()
                .map(|w| w.0)
                .expect("the world built once already")
        };
        let problem = ars::TrainProblem {
            make_plant: &make,
            cost: self.cost.as_ref(),
            x0: self.x0.clone(),
            observed: self.observed.clone(),
            terminate: self.terminate.clone(),
        };
        let trained = ars::train(&problem, &self.settings, progress).map_err(|e| e.to_string())?;
        Ok(TrainReport {
            trained,
            wall_seconds: start.elapsed().as_secs_f64(),
        })
    }

    /// Writes policy.json, dataset.csv, training.csv, training.svg, evaluation.csv and
    /// summary.json into `out`; returns the summary.
    pub fn write(&self, r: &TrainReport, out: &Path) -> Result<serde_json::Value, String> {
        let io = |p: &Path| {
            let p = p.display().to_string();
            move |e: std::io::Error| format!("{p}: {e}")
        };
        std::fs::create_dir_all(out).map_err(io(out))?;
        let (world, _) = self.world().map_err(|e| e.to_string())?;
        let d = world.dims();
        let t = &r.trained;
        let std = t.normaliser.std(self.settings.std_floor);
        let equilibrium = t
            .evaluation
            .last()
            .cloned()
            .unwrap_or_else(|| self.x0.as_slice().to_vec());
        let b = world.control_bounds();
        let policy = PolicyFile {
            format: POLICY_FORMAT.into(),
            state_names: d.state_names.clone(),
            control_names: d.control_names.clone(),
            observed: self
                .observed
                .iter()
                .map(|&i| d.state_names[i].clone())
                .collect(),
            weights: t.weights.clone(),
            state_mean: t.normaliser.mean().to_vec(),
            state_std: std,
            control_lower: b.lower.as_slice().to_vec(),
            control_upper: b.upper.as_slice().to_vec(),
            equilibrium,
        };
        write_atomic(
            &out.join("policy.json"),
            serde_json::to_string_pretty(&policy)
                .map_err(|e| e.to_string())?
                .as_bytes(),
        )?;
        let mut csv = Vec::new();
        let rate: Vec<String> = d.state_names.iter().map(|n| format!("{n}_rate")).collect();
        writeln!(
            csv,
            "{},{},{}",
            d.state_names.join(","),
            d.control_names.join(","),
            rate.join(",")
        )
        .ok();
        for (x, u, dx) in &t.dataset {
            let row: Vec<String> = x
                .iter()
                .chain(u)
                .chain(dx)
                .map(|v| format!("{v:e}"))
                .collect();
            writeln!(csv, "{}", row.join(",")).ok();
        }
        write_atomic(&out.join("dataset.csv"), &csv)?;
        let mut hist = Vec::new();
        writeln!(
            hist,
            "iteration,mean_reward,eval_reward,eval_steps,reward_std"
        )
        .ok();
        for h in &t.history {
            writeln!(
                hist,
                "{},{:e},{:e},{},{:e}",
                h.iteration, h.mean_reward, h.eval_reward, h.eval_steps, h.reward_std
            )
            .ok();
        }
        write_atomic(&out.join("training.csv"), &hist)?;
        let mut ev = Vec::new();
        writeln!(ev, "t,{}", d.state_names.join(",")).ok();
        for (k, x) in t.evaluation.iter().enumerate() {
            let row: Vec<String> = x.iter().map(|v| format!("{v:e}")).collect();
            writeln!(ev, "{:.4},{}", k as f64 * self.settings.dt, row.join(",")).ok();
        }
        write_atomic(&out.join("evaluation.csv"), &ev)?;
        let it: Vec<f64> = t.history.iter().map(|h| h.iteration as f64).collect();
        let line =
            |label: &str, v: Vec<f64>| (label.to_string(), it.clone(), v.clone(), v.clone(), v);
        let panels = vec![(
            "ARS reward per episode".to_string(),
            "reward".to_string(),
            false,
            vec![
                line(
                    "policy after the update",
                    t.history.iter().map(|h| h.eval_reward).collect(),
                ),
                line(
                    "mean of the perturbed rollouts",
                    t.history.iter().map(|h| h.mean_reward).collect(),
                ),
            ],
        )];
        crate::plots::band_panels(&out.join("training.svg"), &panels, 1, "iteration", "none")
            .map_err(|e| format!("{}: {e}", out.display()))?;
        // The evaluation rollout's range of each observed state.
        let ranges: serde_json::Map<String, serde_json::Value> = self
            .observed
            .iter()
            .map(|&i| {
                let (lo, hi) = t
                    .evaluation
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                        (a.min(x[i]), b.max(x[i]))
                    });
                (d.state_names[i].clone(), json!([lo, hi]))
            })
            .collect();
        let last = t.history.last();
        let summary = json!({
            "file": self.file.path.display().to_string(),
            "overrides": self.file.overrides,
            "wall_seconds": r.wall_seconds,
            "settings": self.settings,
            "iterations": t.history.len(),
            "first_eval_reward": t.history.first().map(|h| h.eval_reward),
            "final_eval_reward": last.map(|h| h.eval_reward),
            "final_eval_steps": last.map(|h| h.eval_steps),
            "episode_steps": (self.settings.episode / self.settings.dt).round(),
            "dataset_rows": t.dataset.len(),
            "evaluation_state_range": ranges,
        });
        write_atomic(
            &out.join("summary.json"),
            serde_json::to_string_pretty(&summary)
                .map_err(|e| e.to_string())?
                .as_bytes(),
        )?;
        Ok(summary)
    }
}
