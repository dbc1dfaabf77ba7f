//! Experiments from TOML files: roles `{ type = "...", ... }` looked up in one registry, the
//! runner (Algorithm 1 with a learner in the loop, baselines on the same seeds), and the outputs.

mod plugins;
mod registry;
mod runner;
mod spec;

pub use plugins::{find_plugin, load_plugin};
pub use registry::{
    builtin_types, BASELINES, LEARNERS, MEASUREMENTS, MEASURES, PLANTS, POLICIES, TASKS,
};
pub use runner::{
    CoverageSpec, DomainEntry, Experiment, Report, RunError, RunResult, RunSpec, StepRecord,
    INTERRUPT,
};
pub use spec::{with_hint, ConfigError, ExperimentFile, SECTIONS};
