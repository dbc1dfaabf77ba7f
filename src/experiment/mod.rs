//! Experiments from TOML files. Each role `{ type = "...", ... }` is a spec registered with
//! typetag (`builtin/`, one file per type) or a plugin's type; the runner is Algorithm 1 with a
//! learner in the loop and baselines on the same seeds.
//!
//! - [`file`](mod@file): the experiment file, its sections and located errors;
//! - `registry`: the role spec traits, typetag dispatch, `kle3 list`'s documentation;
//! - `build`: the roles built from the file and checked against each other;
//! - `trial`, `certificate`: one run's closed loop and the check of the bound βλ;
//! - `baselines`, `run`: the baselines, trials in parallel;
//! - `evaluate`, `outputs`, `bench`: summaries, files and plots, `kle3 bench`.

pub mod baselines;
pub mod bench;
pub mod bench_export;
pub mod build;
pub mod builtin;
pub mod certificate;
pub mod compare;
pub mod csv;
pub mod curves;
pub mod evaluate;
pub mod evaluation;
pub mod file;
pub mod load_checks;
pub mod measurement;
pub mod memory;
pub mod metrics;
pub mod outputs;
pub mod params;
pub mod plugins;
pub mod reflect;
pub mod registry;
pub mod report;
pub mod run;
pub mod schema;
pub mod train;
pub mod trial;

pub use baselines::Baseline;
pub use bench::BenchReport;
pub use build::{CoverageSpec, DomainEntry, Experiment, Limit, RunSpec};
pub use curves::Curves;
pub use evaluation::{Evaluation, EvaluationSpec};
pub use file::{with_hint, ConfigError, ExperimentFile, SECTIONS};
pub use measurement::Measurement;
pub use plugins::{find_plugin, load_plugin};
pub use registry::{builtin_types, catalogue, TypeDoc};
pub use run::{Report, RunError, TrialResult, INTERRUPT};
pub use trial::{RunResult, ShapeCurve, StepRecord};
