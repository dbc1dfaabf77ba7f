//! Plugins in experiment files: `plugins = ["name_or_path", …]` at the top level. A name is
//! looked for as a platform library (`lib<name>.so`, `<name>.dll`, `lib<name>.dylib`) beside the
//! `kle3` executable, in its parent folder and in the folders of `KLE3_PLUGIN_PATH`; anything
//! with a path separator or extension is a path relative to the config file.

use std::path::{Path, PathBuf};

use kle3_core::plugin::{self, LoadedPlugin};
use kle3_core::ImportanceMeasure;
use toml::Table;

use super::file::{ConfigError, ExperimentFile};
use super::params::initial;
use super::registry::{self, BuildContext, BuiltPlant};

/// Where a plugin name or path points, if it exists.
pub fn find_plugin(spec: &str, base: &Path) -> Option<PathBuf> {
    let p = Path::new(spec);
    if spec.contains('/') || spec.contains('\\') || p.extension().is_some() {
        let full = if p.is_absolute() {
            p.to_path_buf()
        } else {
            base.join(p)
        };
        return full.exists().then_some(full);
    }
    let file = format!(
        "{}{spec}{}",
        std::env::consts::DLL_PREFIX,
        std::env::consts::DLL_SUFFIX
    );
    let mut dirs: Vec<PathBuf> = Vec::new();
    if let Ok(exe) = std::env::current_exe() {
        if let Some(d) = exe.parent() {
            dirs.push(d.to_path_buf());
            if let Some(pp) = d.parent() {
                dirs.push(pp.to_path_buf());
            }
        }
    }
    if let Some(paths) = std::env::var_os("KLE3_PLUGIN_PATH") {
        dirs.extend(std::env::split_paths(&paths));
    }
    dirs.into_iter().map(|d| d.join(&file)).find(|p| p.exists())
}

/// Loads one plugin, refusing names that built-ins (or `loaded`) already have.
pub fn load_plugin(
    path: &Path,
    loaded: &[LoadedPlugin],
) -> Result<LoadedPlugin, plugin::PluginError> {
    let mut taken: Vec<(String, String)> = Vec::new();
    for role in plugin::ROLES {
        for n in registry::builtin_types(role) {
            taken.push((n, format!("a built-in {role}")));
        }
    }
    for p in loaded {
        for n in p.type_names() {
            taken.push((n.to_string(), format!("plugin `{}`", p.name)));
        }
    }
    plugin::load(path, &taken)
}

/// A plugin factory's refusal as a config error of `section`, with " (did you mean `x`?)" added
/// to the plugin's "unknown field `a`, expected one of …" as for the built-in types.
fn factory_error(file: &ExperimentFile, section: &str, e: plugin::PluginError) -> ConfigError {
    let e = match e {
        plugin::PluginError::Factory {
            plugin,
            kind,
            message,
        } => plugin::PluginError::Factory {
            plugin,
            kind,
            message: super::file::with_hint(&message),
        },
        other => other,
    };
    file.error(section, format!("[{section}] {e}"))
}

/// Whether two paths name one file (the same path, or on Unix the same device and inode).
fn same_file(a: &Path, b: &Path) -> bool {
    if a == b {
        return true;
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if let (Ok(x), Ok(y)) = (std::fs::metadata(a), std::fs::metadata(b)) {
            return (x.dev(), x.ino()) == (y.dev(), y.ino());
        }
    }
    false
}

/// Loads the file's `plugins = [...]`.
pub fn load_listed(file: &ExperimentFile) -> Result<Vec<LoadedPlugin>, ConfigError> {
    let Some(v) = file.value("plugins") else {
        return Ok(Vec::new());
    };
    let list: Vec<String> = v.clone().try_into().map_err(|e: toml::de::Error| {
        file.error(
            "plugins",
            format!(
                "plugins: {}; expected a list of names or paths",
                e.message()
            ),
        )
    })?;
    let base = file.path.parent().unwrap_or(Path::new(".")).to_path_buf();
    let mut out: Vec<LoadedPlugin> = Vec::new();
    let mut found: Vec<(String, PathBuf)> = Vec::new();
    for spec in list {
        let path = find_plugin(&spec, &base).ok_or_else(|| {
            file.error("plugins", format!("plugins: `{spec}` not found (a path relative to the config, or a library name looked for beside the kle3 executable and in KLE3_PLUGIN_PATH)"))
        })?;
        // The same library twice was refused as its types "colliding with" themselves. The same
        // file: one canonical path, or (cargo hard-links target/<profile>/libX.so to its deps/
        // copy) one inode.
        let canonical = std::fs::canonicalize(&path).unwrap_or_else(|_| path.clone());
        if let Some((first, _)) = found.iter().find(|(_, p)| same_file(p, &canonical)) {
            return Err(file.error(
                "plugins",
                format!("plugins: `{spec}` and `{first}` are the same library ({}); expected each plugin once", path.display()),
            ));
        }
        found.push((spec.clone(), canonical));
        let p = load_plugin(&path, &out).map_err(|e| file.error("plugins", e.to_string()))?;
        out.push(p);
    }
    Ok(out)
}

fn json(file: &ExperimentFile, section: &str, t: &Table) -> Result<serde_json::Value, ConfigError> {
    // JSON has no NaN or infinity: serde_json writes them as null, and the plugin said
    // "invalid type: null, expected f64" of a value the file gave as `nan`.
    if let Some((path, x)) = non_finite(t) {
        return Err(file.error(
            section,
            format!("[{section}] {path} = {x}: expected a finite number (a plugin's parameters reach it as JSON, which has no NaN or infinity)"),
        ));
    }
    serde_json::to_value(t).map_err(|e| file.error(section, format!("[{section}]: {e}")))
}

/// The first float in `t` that is NaN or infinite, with its path (`gains[2]`, `limits.upper`).
fn non_finite(t: &Table) -> Option<(String, f64)> {
    fn walk(v: &toml::Value, path: String) -> Option<(String, f64)> {
        match v {
            toml::Value::Float(x) if !x.is_finite() => Some((path, *x)),
            toml::Value::Array(a) => a
                .iter()
                .enumerate()
                .find_map(|(i, v)| walk(v, format!("{path}[{i}]"))),
            toml::Value::Table(t) => t.iter().find_map(|(k, v)| walk(v, format!("{path}.{k}"))),
            _ => None,
        }
    }
    t.iter().find_map(|(k, v)| walk(v, k.clone()))
}

/// A plugin plant of type `kind`, if a plugin has it.
pub fn plant(
    plugins: &[LoadedPlugin],
    file: &ExperimentFile,
    section: &str,
    kind: &str,
    t: &Table,
) -> Result<Option<BuiltPlant>, ConfigError> {
    let Some(ty) = plugins
        .iter()
        .flat_map(|p| p.plants.iter())
        .find(|ty| ty.name == kind)
    else {
        return Ok(None);
    };
    let mut t = t.clone();
    let x0: Option<Vec<f64>> = match t.remove("initial_state") {
        None => None,
        Some(v) => Some(v.try_into().map_err(|e: toml::de::Error| {
            file.error(
                section,
                format!("[{section}] initial_state: {}", e.message()),
            )
        })?),
    };
    let p = ty
        .build(&json(file, section, &t)?)
        .map_err(|e| factory_error(file, section, e))?;
    let n = kle3_core::Plant::dims(&p).nx;
    let x0 = initial(&BuildContext { file, section }, x0.as_deref(), n)?;
    Ok(Some((Box::new(p), x0)))
}

/// `fn $name(plugins, file, kind, table)`: builds the plugin type `kind` of one role from the
/// role's table (as JSON), or `None` when no loaded plugin has it; errors name the section.
macro_rules! plugin_role {
    ($(#[$doc:meta])* $name:ident, $field:ident, $section:literal, $out:ty) => {
        $(#[$doc])*
        pub fn $name(
            plugins: &[LoadedPlugin],
            file: &ExperimentFile,
            kind: &str,
            t: &Table,
        ) -> Result<Option<Box<$out>>, ConfigError> {
            let Some(ty) = plugins
                .iter()
                .flat_map(|p| p.$field.iter())
                .find(|ty| ty.name == kind)
            else {
                return Ok(None);
            };
            let obj = ty
                .build(&json(file, $section, t)?)
                .map_err(|e| factory_error(file, $section, e))?;
            Ok(Some(Box::new(obj)))
        }
    };
}

plugin_role!(
    /// A plugin importance measure of type `kind`, if a plugin has it.
    measure, measures, "measure", dyn ImportanceMeasure
);
plugin_role!(
    /// A plugin equilibrium policy of type `kind`, if a plugin has it.
    policy, policies, "policy", dyn kle3_core::EquilibriumPolicy
);
plugin_role!(
    /// A plugin task cost of type `kind`, if a plugin has it.
    task, tasks, "task", dyn kle3_core::TaskCost
);
plugin_role!(
    /// A plugin learner of type `kind` (parameters: the `[learner]` table without `type` and
    /// `inputs`), if a plugin has it.
    learner, learners, "learner", dyn kle3_core::Learner
);
