//! Host side: loading a library, checking its versions and names, and calling its factories.

use std::ffi::{c_char, c_void, CStr};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::abi::*;

/// Why a plugin was refused or failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PluginError {
    /// The file does not exist or cannot be loaded as a library.
    #[error("plugin {path}: cannot load: {message}")]
    Load { path: String, message: String },
    /// A library without `kle3_plugin_header`: not a kle3 plugin.
    #[error("plugin {path}: not a kle3 plugin (no `kle3_plugin_header` symbol): {message}")]
    Foreign { path: String, message: String },
    /// Built for another ABI or kle3-core version.
    #[error("{0}")]
    Version(Box<VersionMismatch>),
    /// A type name that a built-in or another plugin already has.
    #[error("plugin {path}: type `{name}` collides with {other}; rename it")]
    Collision {
        path: String,
        name: String,
        other: String,
    },
    /// The factory refused its parameters or panicked.
    #[error("plugin `{plugin}` type `{kind}`: {message}")]
    Factory {
        plugin: String,
        kind: String,
        message: String,
    },
}

/// The two sides of a version mismatch.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("plugin {path} (`{name}`): built for plugin ABI {plugin_abi} with kle3-core {plugin_core} (rustc {plugin_rustc}); this kle3 has ABI {host_abi} and kle3-core {host_core} (rustc {host_rustc}): rebuild the plugin against this kle3")]
pub struct VersionMismatch {
    /// The library.
    pub path: String,
    /// The plugin's name.
    pub name: String,
    /// Its ABI version.
    pub plugin_abi: u32,
    /// Its kle3-core version.
    pub plugin_core: String,
    /// Its rustc.
    pub plugin_rustc: String,
    /// This kle3's ABI version.
    pub host_abi: u32,
    /// This kle3-core's version.
    pub host_core: String,
    /// This kle3's rustc.
    pub host_rustc: String,
}

pub(super) fn cstr(p: *const c_char) -> String {
    if p.is_null() {
        return String::new();
    }
    // SAFETY: plugin strings are 'static and NUL-terminated (made by `export_plugin!`).
    unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
}

/// A plant type offered by a loaded plugin.
#[derive(Clone)]
pub struct PluginPlantType {
    /// Type name.
    pub name: String,
    /// Parameter description.
    pub params: String,
    pub(super) factory: Factory,
    pub(super) vtable: PlantVTable,
    pub(super) lib: Arc<libloading::Library>,
    pub(super) plugin: String,
}

/// A measure type offered by a loaded plugin.
#[derive(Clone)]
pub struct PluginMeasureType {
    /// Type name.
    pub name: String,
    /// Parameter description.
    pub params: String,
    pub(super) factory: Factory,
    pub(super) vtable: MeasureVTable,
    pub(super) lib: Arc<libloading::Library>,
    pub(super) plugin: String,
}

/// A policy type offered by a loaded plugin.
#[derive(Clone)]
pub struct PluginPolicyType {
    /// Type name.
    pub name: String,
    /// Parameter description.
    pub params: String,
    pub(super) factory: Factory,
    pub(super) vtable: PolicyVTable,
    pub(super) lib: Arc<libloading::Library>,
    pub(super) plugin: String,
}

/// A task-cost type offered by a loaded plugin.
#[derive(Clone)]
pub struct PluginTaskType {
    /// Type name.
    pub name: String,
    /// Parameter description.
    pub params: String,
    pub(super) factory: Factory,
    pub(super) vtable: TaskVTable,
    pub(super) lib: Arc<libloading::Library>,
    pub(super) plugin: String,
}

/// A learner type offered by a loaded plugin.
#[derive(Clone)]
pub struct PluginLearnerType {
    /// Type name.
    pub name: String,
    /// Parameter description.
    pub params: String,
    pub(super) factory: Factory,
    pub(super) vtable: LearnerVTable,
    pub(super) lib: Arc<libloading::Library>,
    pub(super) plugin: String,
}

/// A loaded plugin library.
#[derive(Clone)]
pub struct LoadedPlugin {
    /// The plugin's name.
    pub name: String,
    /// Where it was loaded from.
    pub path: PathBuf,
    /// Its plant types.
    pub plants: Vec<PluginPlantType>,
    /// Its measure types.
    pub measures: Vec<PluginMeasureType>,
    /// Its policy types.
    pub policies: Vec<PluginPolicyType>,
    /// Its task-cost types.
    pub tasks: Vec<PluginTaskType>,
    /// Its learner types.
    pub learners: Vec<PluginLearnerType>,
}

/// The roles a plugin can offer types for, as named in [`LoadedPlugin::types`].
pub const ROLES: [&str; 5] = ["plant", "measure", "policy", "task", "learner"];

impl LoadedPlugin {
    /// (name, parameter description) of the plugin's types of `role` (one of [`ROLES`]; empty
    /// for any other).
    pub fn types(&self, role: &str) -> Vec<(&str, &str)> {
        fn rows<'a>(it: impl Iterator<Item = (&'a String, &'a String)>) -> Vec<(&'a str, &'a str)> {
            it.map(|(n, p)| (n.as_str(), p.as_str())).collect()
        }
        match role {
            "plant" => rows(self.plants.iter().map(|t| (&t.name, &t.params))),
            "measure" => rows(self.measures.iter().map(|t| (&t.name, &t.params))),
            "policy" => rows(self.policies.iter().map(|t| (&t.name, &t.params))),
            "task" => rows(self.tasks.iter().map(|t| (&t.name, &t.params))),
            "learner" => rows(self.learners.iter().map(|t| (&t.name, &t.params))),
            _ => Vec::new(),
        }
    }

    /// Every type name the plugin offers, of every role.
    pub fn type_names(&self) -> Vec<&str> {
        ROLES
            .iter()
            .flat_map(|r| self.types(r).into_iter().map(|t| t.0))
            .collect()
    }
}

impl std::fmt::Debug for LoadedPlugin {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LoadedPlugin")
            .field("name", &self.name)
            .field("path", &self.path)
            .finish()
    }
}

/// An error with its causes: libloading's own text is only "dlopen failed"; the dynamic
/// loader's reason ("…: cannot open shared object file: No such file or directory", "…: invalid
/// ELF header") is its source.
fn with_causes(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        text.push_str(&format!(": {c}"));
        cause = c.source();
    }
    text
}

/// Loads a plugin library and checks its header. `taken` are the type names already in use
/// (built-ins and earlier plugins) with who owns them.
pub fn load(path: &Path, taken: &[(String, String)]) -> Result<LoadedPlugin, PluginError> {
    let shown = path.display().to_string();
    // SAFETY: loading a library runs its initialisers; kle3 plugins are Rust cdylibs without
    // any, and the user chose to load this file.
    let lib = unsafe { libloading::Library::new(path) }.map_err(|e| PluginError::Load {
        path: shown.clone(),
        message: with_causes(&e),
    })?;
    let header = {
        // SAFETY: the symbol, if present, has the signature `export_plugin!` gives it.
        let f: libloading::Symbol<extern "C" fn() -> PluginHeader> =
            unsafe { lib.get(b"kle3_plugin_header\0") }.map_err(|e| PluginError::Foreign {
                path: shown.clone(),
                message: with_causes(&e),
            })?;
        f()
    };
    let name = cstr(header.name);
    let (core, rustc) = (cstr(header.core_version), cstr(header.rustc_version));
    let host_core = CORE_VERSION_C.trim_end_matches('\0').to_string();
    if header.abi_version != ABI_VERSION || core != host_core {
        return Err(PluginError::Version(Box::new(VersionMismatch {
            path: shown,
            name,
            plugin_abi: header.abi_version,
            plugin_core: core,
            plugin_rustc: rustc,
            host_abi: ABI_VERSION,
            host_core,
            host_rustc: RUSTC_VERSION_C.trim_end_matches('\0').to_string(),
        })));
    }
    let lib = Arc::new(lib);
    let mut seen: Vec<(String, String)> = taken.to_vec();
    let mut check = |n: &str| -> Result<(), PluginError> {
        if let Some((_, other)) = seen.iter().find(|(t, _)| t == n) {
            return Err(PluginError::Collision {
                path: shown.clone(),
                name: n.into(),
                other: other.clone(),
            });
        }
        seen.push((n.into(), format!("plugin `{name}`")));
        Ok(())
    };
    let mut out = LoadedPlugin {
        name: name.clone(),
        path: path.to_path_buf(),
        plants: Vec::new(),
        measures: Vec::new(),
        policies: Vec::new(),
        tasks: Vec::new(),
        learners: Vec::new(),
    };
    // Every role's entry table becomes its host-side types the same way.
    macro_rules! collect {
        ($ptr:expr, $n:expr, $ty:ident, $into:expr) => {
            // SAFETY: the header's array holds `$n` entries in the plugin's image (the export
            // macro writes a static slice and its length); null only when `$n` is 0.
            for e in unsafe { entries($ptr, $n) } {
                let n = cstr(e.name);
                check(&n)?;
                $into.push($ty {
                    name: n,
                    params: cstr(e.params),
                    factory: e.factory,
                    vtable: e.vtable,
                    lib: lib.clone(),
                    plugin: name.clone(),
                });
            }
        };
    }
    collect!(header.plants, header.n_plants, PluginPlantType, out.plants);
    collect!(
        header.measures,
        header.n_measures,
        PluginMeasureType,
        out.measures
    );
    collect!(
        header.policies,
        header.n_policies,
        PluginPolicyType,
        out.policies
    );
    collect!(header.tasks, header.n_tasks, PluginTaskType, out.tasks);
    collect!(
        header.learners,
        header.n_learners,
        PluginLearnerType,
        out.learners
    );
    Ok(out)
}

/// The entry table `ptr[..n]` (empty when `n` is 0, whatever `ptr` is).
///
/// # Safety
/// When `n > 0`, `ptr` points to `n` valid entries that outlive the returned slice.
pub(super) unsafe fn entries<'a, T>(ptr: *const T, n: usize) -> &'a [T] {
    if n == 0 || ptr.is_null() {
        &[]
    } else {
        // SAFETY: guaranteed by the caller (see above).
        unsafe { std::slice::from_raw_parts(ptr, n) }
    }
}

pub(super) fn call_factory(
    factory: Factory,
    params: &serde_json::Value,
    plugin: &str,
    kind: &str,
) -> Result<*mut c_void, PluginError> {
    let json = params.to_string();
    let mut obj: *mut c_void = std::ptr::null_mut();
    let mut buf = vec![0u8; 4096];
    let mut len = 0usize;
    let code = factory(
        json.as_ptr(),
        json.len(),
        &mut obj,
        buf.as_mut_ptr(),
        buf.len(),
        &mut len,
    );
    if code == OK && !obj.is_null() {
        return Ok(obj);
    }
    buf.truncate(len);
    Err(PluginError::Factory {
        plugin: plugin.into(),
        kind: kind.into(),
        message: String::from_utf8_lossy(&buf).into_owned(),
    })
}
