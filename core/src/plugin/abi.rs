//! The C ABI between the host and a plugin: versions, the role traits a plugin implements
//! beside the core ones, and the `#[repr(C)]` entry tables and vtables.

use std::ffi::{c_char, c_void};

use crate::linalg::Vector;

/// The plugin ABI version; a library built for another one is refused.
pub const ABI_VERSION: u32 = 4;

/// kle3-core's version, NUL-terminated (what a plugin records it was built against).
pub const CORE_VERSION_C: &str = concat!(env!("CARGO_PKG_VERSION"), "\0");
/// The rustc that built kle3-core, NUL-terminated.
pub const RUSTC_VERSION_C: &str = concat!(env!("KLE3_RUSTC_VERSION"), "\0");

/// A plugin type's parameters deserialized into `T`, an error naming the field at fault and its
/// path (`` `gains[2]`: invalid type: string "x", expected f64 ``), which `serde_json`'s own
/// message does not — for [`FromParams::from_params`]: `params_as::<MyParams>(v)?`.
pub fn params_as<T: serde::de::DeserializeOwned>(params: &serde_json::Value) -> Result<T, String> {
    serde_path_to_error::deserialize(params).map_err(|e| {
        let path = e.path().to_string();
        let message = e.into_inner().to_string();
        // serde's "unknown field `x`" and "missing field `x`" name the field already.
        match path.as_str() {
            "" | "." => message,
            _ if message.contains(&format!("`{path}`")) => message,
            _ => format!("`{path}`: {message}"),
        }
    })
}

/// Builds a plugin type from its JSON parameters (the TOML table of its role, minus `type`).
pub trait FromParams: Sized {
    /// Parameters → object, or a message saying which parameter is wrong and what was expected.
    fn from_params(params: &serde_json::Value) -> Result<Self, String>;
}

/// An importance measure living in a plugin. It sees samples and observations (not the host's
/// learner): p̃(sⱼ) ≥ 0 for samples of dimension d.
pub trait PluginMeasure: Send {
    /// Writes p̃(sⱼ) for each sample into `out`.
    fn evaluate(&self, samples: &[Vector], out: &mut [f64]);
    /// Sees a measurement y at learner input z.
    fn observe(&mut self, _z: &Vector, _y: &Vector) {}
}

/// Result codes of the C functions.
pub const OK: i32 = 0;
/// An error (message in the buffer).
pub const ERROR: i32 = 1;
/// The plugin panicked.
pub const PANIC: i32 = 2;

/// Factory: JSON parameters (bytes, len) → object; on error, a message into (buf, cap, *len).
pub type Factory =
    extern "C" fn(*const u8, usize, *mut *mut c_void, *mut u8, usize, *mut usize) -> i32;

/// The learner vtable. Observation status codes: 0 added, 1 replaced (index written), 2 discarded.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct LearnerVTable {
    /// (obj, *input_dim, *output_dim).
    pub dims: extern "C" fn(*const c_void, *mut usize, *mut usize),
    /// (obj, z, y, *status, *index, msg buf, cap, *len) → OK / ERROR (message) / PANIC.
    pub observe: extern "C" fn(
        *mut c_void,
        *const f64,
        *const f64,
        *mut u32,
        *mut usize,
        *mut u8,
        usize,
        *mut usize,
    ) -> i32,
    /// (obj, z, mean out, variance out) → code.
    pub predict: extern "C" fn(*const c_void, *const f64, *mut f64, *mut f64) -> i32,
    /// (obj, n·input_dim inputs, n, out) → code.
    pub novelty_batch: extern "C" fn(*const c_void, *const f64, usize, *mut f64) -> i32,
    /// Number of stored points.
    pub stored_len: extern "C" fn(*const c_void) -> usize,
    /// (obj, n, inputs out n·input_dim, targets out n·output_dim) → code; n = stored_len.
    pub stored: extern "C" fn(*const c_void, usize, *mut f64, *mut f64) -> i32,
    /// (obj, *value) → code; NaN when the learner has no such value.
    pub min_stored_novelty: extern "C" fn(*const c_void, *mut f64) -> i32,
    /// Frees the object.
    pub free: extern "C" fn(*mut c_void),
}

/// One learner type.
#[repr(C)]
pub struct LearnerEntry {
    /// Type name (NUL-terminated).
    pub name: *const c_char,
    /// Parameter description (NUL-terminated).
    pub params: *const c_char,
    /// Factory.
    pub factory: Factory,
    /// Vtable.
    pub vtable: LearnerVTable,
}

/// The plant vtable.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct PlantVTable {
    /// (obj, *nx, *nu)
    pub dims: extern "C" fn(*const c_void, *mut usize, *mut usize),
    /// (obj, index, is_control, buf, cap) → bytes written of the name.
    pub name: extern "C" fn(*const c_void, usize, bool, *mut u8, usize) -> usize,
    /// (obj, lower*, upper*) of length nu.
    pub bounds: extern "C" fn(*const c_void, *mut f64, *mut f64),
    /// (obj, x*, u*, xdot*) → code.
    pub dynamics: extern "C" fn(*const c_void, *const f64, *const f64, *mut f64) -> i32,
    /// (obj, x*, u*, fx* (column-major nx×nx), fu* (nx×nu)) → code.
    pub jacobians: extern "C" fn(*const c_void, *const f64, *const f64, *mut f64, *mut f64) -> i32,
    /// Frees the object.
    pub free: extern "C" fn(*mut c_void),
}

/// The measure vtable.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct MeasureVTable {
    /// (obj, samples* (n × d, sample-major), n, d, out*) → code.
    pub evaluate: extern "C" fn(*const c_void, *const f64, usize, usize, *mut f64) -> i32,
    /// (obj, z*, nz, y*, ny) → code.
    pub observe: extern "C" fn(*mut c_void, *const f64, usize, *const f64, usize) -> i32,
    /// Frees the object.
    pub free: extern "C" fn(*mut c_void),
}

/// The equilibrium-policy vtable.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct PolicyVTable {
    /// (obj, *nx, *nu)
    pub dims: extern "C" fn(*const c_void, *mut usize, *mut usize),
    /// (obj, x*, u*) → code.
    pub control: extern "C" fn(*const c_void, *const f64, *mut f64) -> i32,
    /// (obj, x*, mu_x* (nu×nx, column-major)) → code.
    pub jacobian: extern "C" fn(*const c_void, *const f64, *mut f64) -> i32,
    /// (obj) → whether the policy has a Lyapunov function.
    pub has_lyapunov: extern "C" fn(*const c_void) -> bool,
    /// (obj, x*, *V) → code.
    pub lyapunov_value: extern "C" fn(*const c_void, *const f64, *mut f64) -> i32,
    /// (obj, x*, grad*) → code.
    pub lyapunov_gradient: extern "C" fn(*const c_void, *const f64, *mut f64) -> i32,
    /// Frees the object.
    pub free: extern "C" fn(*mut c_void),
}

/// The task-cost vtable (sizes passed with every call).
#[repr(C)]
#[derive(Clone, Copy)]
pub struct TaskVTable {
    /// (obj, x*, nx, u*, nu, *ℓ) → code.
    pub running:
        extern "C" fn(*const c_void, *const f64, usize, *const f64, usize, *mut f64) -> i32,
    /// (obj, x*, nx, u*, nu, ℓx*, ℓu*) → code.
    pub running_gradient: extern "C" fn(
        *const c_void,
        *const f64,
        usize,
        *const f64,
        usize,
        *mut f64,
        *mut f64,
    ) -> i32,
    /// (obj, x*, nx, *m) → code.
    pub terminal: extern "C" fn(*const c_void, *const f64, usize, *mut f64) -> i32,
    /// (obj, x*, nx, mx*) → code.
    pub terminal_gradient: extern "C" fn(*const c_void, *const f64, usize, *mut f64) -> i32,
    /// Frees the object.
    pub free: extern "C" fn(*mut c_void),
}

/// One task-cost type of a plugin.
#[repr(C)]
pub struct TaskEntry {
    /// Type name (NUL-terminated).
    pub name: *const c_char,
    /// Parameter description (NUL-terminated).
    pub params: *const c_char,
    /// Factory.
    pub factory: Factory,
    /// Vtable.
    pub vtable: TaskVTable,
}

/// One policy type of a plugin.
#[repr(C)]
pub struct PolicyEntry {
    /// Type name (NUL-terminated).
    pub name: *const c_char,
    /// Parameter description (NUL-terminated).
    pub params: *const c_char,
    /// Factory.
    pub factory: Factory,
    /// Vtable.
    pub vtable: PolicyVTable,
}

/// One plant type of a plugin.
#[repr(C)]
pub struct PlantEntry {
    /// Type name (NUL-terminated).
    pub name: *const c_char,
    /// Parameter description (NUL-terminated).
    pub params: *const c_char,
    /// Factory.
    pub factory: Factory,
    /// Vtable.
    pub vtable: PlantVTable,
}

/// One measure type of a plugin.
#[repr(C)]
pub struct MeasureEntry {
    /// Type name (NUL-terminated).
    pub name: *const c_char,
    /// Parameter description (NUL-terminated).
    pub params: *const c_char,
    /// Factory.
    pub factory: Factory,
    /// Vtable.
    pub vtable: MeasureVTable,
}

/// What `kle3_plugin_header()` returns.
#[repr(C)]
pub struct PluginHeader {
    /// [`ABI_VERSION`] the plugin was built with.
    pub abi_version: u32,
    /// kle3-core version the plugin was built with (NUL-terminated).
    pub core_version: *const c_char,
    /// rustc version (NUL-terminated, informational).
    pub rustc_version: *const c_char,
    /// Plugin name (NUL-terminated).
    pub name: *const c_char,
    /// Plant entries.
    pub plants: *const PlantEntry,
    /// Number of plant entries.
    pub n_plants: usize,
    /// Measure entries.
    pub measures: *const MeasureEntry,
    /// Number of measure entries.
    pub n_measures: usize,
    /// Policy entries.
    pub policies: *const PolicyEntry,
    /// Number of policy entries.
    pub n_policies: usize,
    /// Task-cost entries.
    pub tasks: *const TaskEntry,
    /// Number of task-cost entries.
    pub n_tasks: usize,
    /// Learner types.
    pub learners: *const LearnerEntry,
    /// Number of learner types.
    pub n_learners: usize,
}

// SAFETY: entries and headers only hold pointers to 'static NUL-terminated strings and 'static
// arrays inside the plugin's image, and function pointers; sharing them between threads is sound.
unsafe impl Sync for PlantEntry {}
// SAFETY: as above.
unsafe impl Sync for MeasureEntry {}
// SAFETY: as above.
unsafe impl Sync for PluginHeader {}
// SAFETY: as above.
unsafe impl Sync for PolicyEntry {}
// SAFETY: as above.
unsafe impl Sync for TaskEntry {}
// SAFETY: entries are immutable statics (pointers to 'static strings and functions).
unsafe impl Sync for LearnerEntry {}
