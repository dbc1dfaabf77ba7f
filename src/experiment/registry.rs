//! The roles of an experiment file as spec traits registered with typetag. A built-in type is a
//! serde struct (unknown fields refused, every field documented) with
//! `#[typetag::deserialize(name = "…")]` on its `impl` of the role's spec trait, in one file
//! under `builtin/`; `build` makes the runtime object. Nothing else lists the type: dispatch,
//! `kle3 list`, the "did you mean" hints and the field documentation all read typetag's
//! registry ([`super::reflect`]). Plugin types (a dynamic library cannot join typetag's
//! registry, typetag issue 94) are looked up after the built-ins, through the C ABI.

use std::sync::Arc;

use kle3_core::{Dims, EquilibriumPolicy, ImportanceMeasure, Learner, Plant, TaskCost, Vector};
use serde::de::DeserializeOwned;
use toml::{Table, Value};

use super::baselines::Baseline;
use super::file::{ConfigError, ExperimentFile};
use super::measurement::Measurement;
use super::reflect;

/// A built plant and its default initial state.
pub type BuiltPlant = (Box<dyn Plant>, Vector);

/// What a spec's `build` may look at: the file (for errors and relative paths) and the section
/// it was read from.
#[derive(Clone, Copy)]
pub struct BuildContext<'a> {
    /// The experiment file.
    pub file: &'a ExperimentFile,
    /// The section (`world`, `model`, `policy`, …).
    pub section: &'a str,
}

impl BuildContext<'_> {
    /// An error at the section, the message prefixed with `[section] `.
    pub fn error(&self, message: impl std::fmt::Display) -> ConfigError {
        self.file
            .error(self.section, format!("[{}] {message}", self.section))
    }
}

/// A spec's documentation, from its doc comments (`documented`'s derives).
pub trait SpecDoc {
    /// The type's doc comment.
    fn summary(&self) -> &'static str;
    /// The fields' doc comments, in declaration order.
    fn field_docs(&self) -> &'static [&'static str];
    /// The JSON Schema of the spec's table (from the same struct serde reads).
    fn schema(&self, generator: &mut schemars::SchemaGenerator) -> serde_json::Value;
}

impl<T: documented::Documented + documented::DocumentedFields + schemars::JsonSchema> SpecDoc
    for T
{
    fn summary(&self) -> &'static str {
        T::DOCS
    }
    fn field_docs(&self) -> &'static [&'static str] {
        T::FIELD_DOCS
    }
    fn schema(&self, generator: &mut schemars::SchemaGenerator) -> serde_json::Value {
        T::json_schema(generator).to_value()
    }
}

/// `[world]` and `[model]`: a plant and its default initial state.
#[typetag::deserialize]
pub trait PlantSpec: SpecDoc + std::fmt::Debug {
    /// The plant; `world` is the built world when this is the `[model]`.
    fn build(
        &self,
        ctx: &BuildContext<'_>,
        world: Option<&dyn Plant>,
    ) -> Result<BuiltPlant, ConfigError>;
}

/// `[policy]`: the equilibrium policy μ(x) on the model.
#[typetag::deserialize]
pub trait PolicySpec: SpecDoc + std::fmt::Debug {
    /// The policy for `model`.
    fn build(
        &self,
        ctx: &BuildContext<'_>,
        model: &dyn Plant,
    ) -> Result<Box<dyn EquilibriumPolicy>, ConfigError>;
}

/// `[task]`: the running and terminal cost ℓ, m.
#[typetag::deserialize]
pub trait TaskSpec: SpecDoc + std::fmt::Debug {
    /// The cost for `model`.
    fn build(
        &self,
        ctx: &BuildContext<'_>,
        model: &dyn Plant,
    ) -> Result<Box<dyn TaskCost>, ConfigError>;
}

/// `[measure]`: the importance measure p̃(s).
#[typetag::deserialize]
pub trait MeasureSpec: SpecDoc + std::fmt::Debug {
    /// The measure.
    /// The measure over a search domain of `dim` components.
    fn build(
        &self,
        ctx: &BuildContext<'_>,
        dim: usize,
    ) -> Result<Box<dyn ImportanceMeasure>, ConfigError>;
}

/// `[learner]` (without `inputs`, which the runner reads for every learner type).
#[typetag::deserialize]
pub trait LearnerSpec: SpecDoc + std::fmt::Debug {
    /// A learner with `inputs` inputs and `outputs` outputs.
    fn build(
        &self,
        ctx: &BuildContext<'_>,
        inputs: usize,
        outputs: usize,
    ) -> Result<Box<dyn Learner>, ConfigError>;
}

/// `[measurement]`: what the robot senses for the learner.
#[typetag::deserialize]
pub trait MeasurementSpec: SpecDoc + std::fmt::Debug {
    /// The measurement, with component names resolved against the world's `dims`.
    fn build(
        &self,
        ctx: &BuildContext<'_>,
        dims: &Dims,
    ) -> Result<Arc<dyn Measurement>, ConfigError>;
}

/// `[baseline]` / `[[baseline]]`: what KL-E3 is compared with on the same seeds.
#[typetag::deserialize]
pub trait BaselineSpec: SpecDoc + std::fmt::Debug {
    /// The baseline.
    fn build(&self, ctx: &BuildContext<'_>) -> Result<Baseline, ConfigError>;
}

/// One registered type as `kle3 list` shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct TypeDoc {
    /// The `type = "…"` name.
    pub name: String,
    /// What it is (the spec's doc comment).
    pub summary: String,
    /// (field, its doc comment), in declaration order.
    pub fields: Vec<(String, String)>,
}

/// The roles as `kle3 list` shows them: (section title, role name of
/// [`kle3_core::plugin::ROLES`] or `""` for host-only roles, registered types).
pub fn catalogue() -> Vec<(&'static str, &'static str, Vec<TypeDoc>)> {
    vec![
        ("world] / [model", "plant", docs::<dyn PlantSpec>()),
        ("policy", "policy", docs::<dyn PolicySpec>()),
        ("task", "task", docs::<dyn TaskSpec>()),
        ("measure", "measure", docs::<dyn MeasureSpec>()),
        ("learner", "learner", docs::<dyn LearnerSpec>()),
        ("measurement", "", docs::<dyn MeasurementSpec>()),
        ("baseline", "", docs::<dyn BaselineSpec>()),
    ]
}

/// The names of the built-in types of a plugin-capable role (the role names of
/// [`kle3_core::plugin::ROLES`]), for the plugin loader's collision check.
pub fn builtin_types(role: &str) -> Vec<String> {
    catalogue()
        .into_iter()
        .find(|(_, r, _)| *r == role && !role.is_empty())
        .map(|(_, _, types)| types.into_iter().map(|t| t.name).collect())
        .unwrap_or_default()
}

/// Every registered type of the role `T` with its documentation.
pub fn docs<T: ?Sized + SpecDoc>() -> Vec<TypeDoc>
where
    Box<T>: DeserializeOwned,
{
    reflect::names::<T>()
        .into_iter()
        .map(|name| {
            let (spec, fields) = reflect::sample::<T>(&name).unwrap_or_else(|e| {
                // Only a spec whose own Deserialize refuses neutral values gets here.
                panic!("spec `{name}` cannot be sampled for its documentation: {e}")
            });
            let field_docs = spec.field_docs();
            TypeDoc {
                summary: one_paragraph(spec.summary()),
                fields: fields
                    .iter()
                    .enumerate()
                    .map(|(i, f)| {
                        (
                            f.to_string(),
                            field_docs
                                .get(i)
                                .map_or(String::new(), |d| one_paragraph(d)),
                        )
                    })
                    .collect(),
                name,
            }
        })
        .collect()
}

/// A doc comment on one line, without rustdoc's escaped brackets.
fn one_paragraph(doc: &str) -> String {
    doc.replace("\\[", "[")
        .replace("\\]", "]")
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
}

/// The registered built-in names of role `T`.
pub fn names<T: ?Sized>() -> Vec<String>
where
    Box<T>: DeserializeOwned,
{
    reflect::names::<T>()
}

/// The spec of the built-in type `kind` from the section's parameters (the table without
/// `type`), or `None` when no built-in has that name. Errors name the section and type.
pub fn parse<T: ?Sized>(
    file: &ExperimentFile,
    section: &str,
    kind: &str,
    params: &Table,
) -> Result<Option<Box<T>>, ConfigError>
where
    Box<T>: DeserializeOwned,
{
    if !names::<T>().iter().any(|n| n == kind) {
        return Ok(None);
    }
    let mut tagged = Table::new();
    tagged.insert(kind.to_string(), Value::Table(params.clone()));
    file.deserialize_located::<Box<T>>(
        section,
        Value::Table(tagged),
        &format!("[{section}] type \"{kind}\""),
        1,
    )
    .map(Some)
}

/// The "unknown type" error, with the closest name and the list.
pub fn unknown<'a>(
    file: &ExperimentFile,
    section: &str,
    kind: &str,
    names: impl Iterator<Item = &'a str> + Clone,
) -> ConfigError {
    let hint = kle3_core::explore::closest(kind, names.clone())
        .map(|c| format!(" (did you mean `{c}`?)"))
        .unwrap_or_default();
    file.error(
        section,
        format!(
            "[{section}] type = \"{kind}\": unknown type{hint}; expected one of {}",
            names.collect::<Vec<_>>().join(", ")
        ),
    )
}

/// A host-only role (no plugin can supply it): the built-in spec or the "unknown type" error.
pub fn parse_builtin<T: ?Sized>(
    file: &ExperimentFile,
    section: &str,
    kind: &str,
    params: &Table,
) -> Result<Box<T>, ConfigError>
where
    Box<T>: DeserializeOwned,
{
    parse::<T>(file, section, kind, params)?.ok_or_else(|| {
        let names = names::<T>();
        unknown(file, section, kind, names.iter().map(String::as_str))
    })
}

/// The plain sections (not roles) with their fields' documentation, for `kle3 list`.
pub fn sections() -> Vec<(
    &'static str,
    &'static [&'static str],
    &'static [&'static str],
)> {
    use documented::DocumentedFields;
    vec![
        (
            "coverage",
            super::CoverageSpec::FIELD_NAMES,
            super::CoverageSpec::FIELD_DOCS,
        ),
        (
            "explore",
            kle3_core::explore::Kle3Settings::FIELD_NAMES,
            kle3_core::explore::Kle3Settings::FIELD_DOCS,
        ),
        (
            "run",
            super::RunSpec::FIELD_NAMES,
            super::RunSpec::FIELD_DOCS,
        ),
        (
            "evaluation",
            super::EvaluationSpec::FIELD_NAMES,
            super::EvaluationSpec::FIELD_DOCS,
        ),
    ]
}

/// `kle3 list`: every role's built-in types with their fields, then the loaded plugins' types,
/// then the plain sections' fields.
pub fn list_text(plugins: &[kle3_core::plugin::LoadedPlugin]) -> String {
    let mut s = String::new();
    for (title, role, types) in catalogue() {
        s.push_str(&format!("[{title}]\n"));
        for t in types {
            s.push_str(&format!("  {:<22} {}\n", t.name, t.summary));
            for (field, doc) in &t.fields {
                s.push_str(&format!("      {field:<18} {doc}\n"));
            }
        }
        if role.is_empty() {
            continue;
        }
        for p in plugins {
            for (n, params) in p.types(role) {
                s.push_str(&format!("  {n:<22} {params} (plugin `{}`)\n", p.name));
            }
        }
    }
    for (section, names, docs) in sections() {
        s.push_str(&format!("[{section}]\n"));
        for (n, d) in names.iter().zip(docs.iter()) {
            s.push_str(&format!("      {n:<18} {}\n", one_paragraph(d)));
        }
    }
    s
}
