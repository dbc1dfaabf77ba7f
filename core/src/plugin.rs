//! Plugins: dynamically loaded libraries (cdylib) that add plants, importance measures,
//! equilibrium policies, task costs and learners.
//!
//! Rust trait objects are not a stable ABI, so everything that crosses the library boundary is
//! `#[repr(C)]` data and `extern "C"` functions: a header (ABI version, kle3-core version, rustc
//! version, plugin name) and tables of entries, each a name, a parameter description, a factory
//! taking JSON parameters and returning an opaque object, and a vtable over that object. The
//! [`export_plugin!`](crate::export_plugin) macro generates all of it from ordinary Rust types implementing
//! a role trait ([`Plant`], [`PluginMeasure`], [`EquilibriumPolicy`], [`TaskCost`], [`Learner`])
//! plus [`FromParams`]; every call is wrapped in `catch_unwind`, so a
//! panic in a plugin becomes an error (a factory) or NaN (a dynamics call), never an unwind
//! across the boundary. Loaded libraries are reference-counted by the objects made from them and
//! are never unloaded while one lives. All `unsafe` of kle3 lives in this file.

use std::ffi::{c_char, c_void, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::cost::TaskCost;
use crate::learner::{Learner, LearnerError, Observed, Prediction};
use crate::linalg::{Matrix, Vector};
use crate::plant::{Bounds, Dims, Plant};
use crate::policy::{EquilibriumPolicy, Lyapunov};

/// The plugin ABI version; a library built for another one is refused.
pub const ABI_VERSION: u32 = 4;

/// kle3-core's version, NUL-terminated (what a plugin records it was built against).
pub const CORE_VERSION_C: &str = concat!(env!("CARGO_PKG_VERSION"), "\0");
/// The rustc that built kle3-core, NUL-terminated.
pub const RUSTC_VERSION_C: &str = concat!(env!("KLE3_RUSTC_VERSION"), "\0");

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

// ---------- plugin side (instantiated in plugin crates by `export_plugin!`) ----------

/// Plugin-side wrappers; generic so that the macro only names them. They are `extern "C"` entry
/// points whose contract is the plugin ABI (valid pointers and lengths from the host loader, the
/// only caller), hence not `unsafe fn` themselves.
#[allow(clippy::not_unsafe_ptr_arg_deref)]
pub mod export {
    use super::*;

    fn write_msg(msg: &str, buf: *mut u8, cap: usize, len: *mut usize) {
        let n = msg.len().min(cap);
        // SAFETY: the host passes a buffer of `cap` writable bytes and a valid `len` pointer.
        unsafe {
            std::ptr::copy_nonoverlapping(msg.as_ptr(), buf, n);
            *len = n;
        }
    }

    thread_local! {
        static LAST_PANIC: std::cell::RefCell<Option<String>> = const { std::cell::RefCell::new(None) };
    }
    static HOOK: std::sync::Once = std::sync::Once::new();

    /// Installs (once, in the plugin's copy of std) a panic hook that keeps the message for the
    /// error the host gets, printing only the first panic in full (later ones, e.g. one per
    /// control step, would flood the terminal).
    fn install_hook() {
        HOOK.call_once(|| {
            let first = std::sync::atomic::AtomicBool::new(true);
            std::panic::set_hook(Box::new(move |info| {
                let msg = info
                    .payload()
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| info.payload().downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "(no message)".into());
                let at = info
                    .location()
                    .map(|l| format!(" at {}:{}", l.file(), l.line()))
                    .unwrap_or_default();
                if first.swap(false, std::sync::atomic::Ordering::Relaxed) {
                    eprintln!("kle3 plugin panicked{at}: {msg} (later panics are reported as errors only)");
                }
                LAST_PANIC.with(|l| *l.borrow_mut() = Some(format!("{msg}{at}")));
            }));
        });
    }

    /// "what panicked: message" with the last panic's message on this thread.
    fn panicked(what: &str) -> String {
        match LAST_PANIC.with(|l| l.borrow_mut().take()) {
            Some(m) => format!("{what} panicked: {m}"),
            None => format!("{what} panicked"),
        }
    }

    fn params(ptr: *const u8, len: usize) -> Result<serde_json::Value, String> {
        // SAFETY: the host passes `len` readable bytes of UTF-8 JSON.
        let bytes = unsafe { std::slice::from_raw_parts(ptr, len) };
        serde_json::from_slice(bytes).map_err(|e| format!("parameters are not valid JSON: {e}"))
    }

    /// Factory for any `T: FromParams`.
    pub extern "C" fn factory<T: FromParams + 'static>(
        p: *const u8,
        n: usize,
        out: *mut *mut c_void,
        buf: *mut u8,
        cap: usize,
        len: *mut usize,
    ) -> i32 {
        install_hook();
        match catch_unwind(AssertUnwindSafe(|| {
            params(p, n).and_then(|v| T::from_params(&v))
        })) {
            Ok(Ok(obj)) => {
                // SAFETY: `out` is a valid pointer to the host's slot.
                unsafe { *out = Box::into_raw(Box::new(obj)) as *mut c_void };
                OK
            }
            Ok(Err(msg)) => {
                write_msg(&msg, buf, cap, len);
                ERROR
            }
            Err(_) => {
                write_msg(&panicked("the plugin's factory"), buf, cap, len);
                PANIC
            }
        }
    }

    fn obj<'a, T>(p: *const c_void) -> &'a T {
        // SAFETY: `p` came from `factory::<T>` and lives until `free::<T>`.
        unsafe { &*(p as *const T) }
    }

    /// Frees a `T`.
    pub extern "C" fn free<T>(p: *mut c_void) {
        // SAFETY: `p` came from `Box::into_raw` in `factory::<T>` and is freed once.
        let _ = catch_unwind(AssertUnwindSafe(|| unsafe {
            drop(Box::from_raw(p as *mut T))
        }));
    }

    /// Plant dims.
    pub extern "C" fn dims<P: Plant>(p: *const c_void, nx: *mut usize, nu: *mut usize) {
        let d = obj::<P>(p).dims();
        // SAFETY: valid out-pointers from the host.
        unsafe {
            *nx = d.nx;
            *nu = d.nu;
        }
    }

    /// Plant component names.
    pub extern "C" fn name<P: Plant>(
        p: *const c_void,
        i: usize,
        control: bool,
        buf: *mut u8,
        cap: usize,
    ) -> usize {
        let d = obj::<P>(p).dims();
        let s = if control {
            d.control_names.get(i)
        } else {
            d.state_names.get(i)
        };
        let s = s.map_or("", String::as_str);
        let n = s.len().min(cap);
        // SAFETY: the host passes `cap` writable bytes.
        unsafe { std::ptr::copy_nonoverlapping(s.as_ptr(), buf, n) };
        n
    }

    /// Plant bounds.
    pub extern "C" fn bounds<P: Plant>(p: *const c_void, lo: *mut f64, hi: *mut f64) {
        let b = obj::<P>(p).control_bounds();
        // SAFETY: the host passes nu writable doubles each.
        unsafe {
            std::ptr::copy_nonoverlapping(b.lower.as_ptr(), lo, b.len());
            std::ptr::copy_nonoverlapping(b.upper.as_ptr(), hi, b.len());
        }
    }

    fn vecs(p: &dyn Plant, x: *const f64, u: *const f64) -> (Vector, Vector) {
        let d = p.dims();
        // SAFETY: the host passes nx and nu readable doubles.
        unsafe {
            (
                Vector::from_column_slice(std::slice::from_raw_parts(x, d.nx)),
                Vector::from_column_slice(std::slice::from_raw_parts(u, d.nu)),
            )
        }
    }

    /// Plant dynamics.
    pub extern "C" fn dynamics<P: Plant>(
        p: *const c_void,
        x: *const f64,
        u: *const f64,
        out: *mut f64,
    ) -> i32 {
        let plant = obj::<P>(p);
        match catch_unwind(AssertUnwindSafe(|| {
            let (x, u) = vecs(plant, x, u);
            let mut f = Vector::zeros(x.len());
            plant.dynamics(&x, &u, &mut f);
            f
        })) {
            Ok(f) => {
                // SAFETY: the host passes nx writable doubles.
                unsafe { std::ptr::copy_nonoverlapping(f.as_ptr(), out, f.len()) };
                OK
            }
            Err(_) => PANIC,
        }
    }

    /// Plant Jacobians.
    pub extern "C" fn jacobians<P: Plant>(
        p: *const c_void,
        x: *const f64,
        u: *const f64,
        fx: *mut f64,
        fu: *mut f64,
    ) -> i32 {
        let plant = obj::<P>(p);
        match catch_unwind(AssertUnwindSafe(|| {
            let (x, u) = vecs(plant, x, u);
            let (mut a, mut b) = (
                Matrix::zeros(x.len(), x.len()),
                Matrix::zeros(x.len(), u.len()),
            );
            plant.jacobians(&x, &u, &mut a, &mut b);
            (a, b)
        })) {
            Ok((a, b)) => {
                // SAFETY: the host passes nx·nx and nx·nu writable doubles (column-major).
                unsafe {
                    std::ptr::copy_nonoverlapping(a.as_ptr(), fx, a.len());
                    std::ptr::copy_nonoverlapping(b.as_ptr(), fu, b.len());
                }
                OK
            }
            Err(_) => PANIC,
        }
    }

    /// Policy dims.
    pub extern "C" fn policy_dims<P: EquilibriumPolicy>(
        p: *const c_void,
        nx: *mut usize,
        nu: *mut usize,
    ) {
        let pol = obj::<P>(p);
        // SAFETY: valid out-pointers from the host.
        unsafe {
            *nx = pol.nx();
            *nu = pol.nu();
        }
    }

    fn state<P: EquilibriumPolicy>(pol: &P, x: *const f64) -> Vector {
        // SAFETY: the host passes nx readable doubles.
        Vector::from_column_slice(unsafe { std::slice::from_raw_parts(x, pol.nx()) })
    }

    /// Policy control.
    pub extern "C" fn policy_control<P: EquilibriumPolicy>(
        p: *const c_void,
        x: *const f64,
        u: *mut f64,
    ) -> i32 {
        let pol = obj::<P>(p);
        match catch_unwind(AssertUnwindSafe(|| {
            let mut out = Vector::zeros(pol.nu());
            pol.control(&state(pol, x), &mut out);
            out
        })) {
            Ok(o) => {
                // SAFETY: the host passes nu writable doubles.
                unsafe { std::ptr::copy_nonoverlapping(o.as_ptr(), u, o.len()) };
                OK
            }
            Err(_) => PANIC,
        }
    }

    /// Policy Jacobian.
    pub extern "C" fn policy_jacobian<P: EquilibriumPolicy>(
        p: *const c_void,
        x: *const f64,
        j: *mut f64,
    ) -> i32 {
        let pol = obj::<P>(p);
        match catch_unwind(AssertUnwindSafe(|| {
            let mut m = Matrix::zeros(pol.nu(), pol.nx());
            pol.jacobian(&state(pol, x), &mut m);
            m
        })) {
            Ok(m) => {
                // SAFETY: the host passes nu·nx writable doubles.
                unsafe { std::ptr::copy_nonoverlapping(m.as_ptr(), j, m.len()) };
                OK
            }
            Err(_) => PANIC,
        }
    }

    /// Whether the policy has a Lyapunov function.
    pub extern "C" fn policy_has_lyapunov<P: EquilibriumPolicy>(p: *const c_void) -> bool {
        catch_unwind(AssertUnwindSafe(|| obj::<P>(p).lyapunov().is_some())).unwrap_or(false)
    }

    /// V(x).
    pub extern "C" fn policy_lyapunov_value<P: EquilibriumPolicy>(
        p: *const c_void,
        x: *const f64,
        v: *mut f64,
    ) -> i32 {
        let pol = obj::<P>(p);
        match catch_unwind(AssertUnwindSafe(|| {
            pol.lyapunov().map(|l| l.value(&state(pol, x)))
        })) {
            Ok(Some(val)) => {
                // SAFETY: valid out-pointer from the host.
                unsafe { *v = val };
                OK
            }
            Ok(None) => ERROR,
            Err(_) => PANIC,
        }
    }

    /// ∂V/∂x.
    pub extern "C" fn policy_lyapunov_gradient<P: EquilibriumPolicy>(
        p: *const c_void,
        x: *const f64,
        g: *mut f64,
    ) -> i32 {
        let pol = obj::<P>(p);
        match catch_unwind(AssertUnwindSafe(|| {
            pol.lyapunov().map(|l| {
                let mut out = Vector::zeros(pol.nx());
                l.gradient(&state(pol, x), &mut out);
                out
            })
        })) {
            Ok(Some(o)) => {
                // SAFETY: the host passes nx writable doubles.
                unsafe { std::ptr::copy_nonoverlapping(o.as_ptr(), g, o.len()) };
                OK
            }
            Ok(None) => ERROR,
            Err(_) => PANIC,
        }
    }

    fn xu(x: *const f64, nx: usize, u: *const f64, nu: usize) -> (Vector, Vector) {
        // SAFETY: the host passes nx and nu readable doubles.
        unsafe {
            (
                Vector::from_column_slice(std::slice::from_raw_parts(x, nx)),
                Vector::from_column_slice(std::slice::from_raw_parts(u, nu)),
            )
        }
    }

    fn put(v: &Vector, out: *mut f64) {
        // SAFETY: the host passes v.len() writable doubles.
        unsafe { std::ptr::copy_nonoverlapping(v.as_ptr(), out, v.len()) };
    }

    /// ℓ(x, u).
    pub extern "C" fn task_running<T: TaskCost>(
        p: *const c_void,
        x: *const f64,
        nx: usize,
        u: *const f64,
        nu: usize,
        out: *mut f64,
    ) -> i32 {
        let t = obj::<T>(p);
        match catch_unwind(AssertUnwindSafe(|| {
            let (x, u) = xu(x, nx, u, nu);
            t.running(&x, &u)
        })) {
            Ok(v) => {
                // SAFETY: valid out-pointer from the host.
                unsafe { *out = v };
                OK
            }
            Err(_) => PANIC,
        }
    }

    /// ℓ_x, ℓ_u.
    pub extern "C" fn task_running_gradient<T: TaskCost>(
        p: *const c_void,
        x: *const f64,
        nx: usize,
        u: *const f64,
        nu: usize,
        lx: *mut f64,
        lu: *mut f64,
    ) -> i32 {
        let t = obj::<T>(p);
        match catch_unwind(AssertUnwindSafe(|| {
            let (x, u) = xu(x, nx, u, nu);
            let (mut gx, mut gu) = (Vector::zeros(nx), Vector::zeros(nu));
            t.running_gradient(&x, &u, &mut gx, &mut gu);
            (gx, gu)
        })) {
            Ok((gx, gu)) => {
                put(&gx, lx);
                put(&gu, lu);
                OK
            }
            Err(_) => PANIC,
        }
    }

    /// m(x).
    pub extern "C" fn task_terminal<T: TaskCost>(
        p: *const c_void,
        x: *const f64,
        nx: usize,
        out: *mut f64,
    ) -> i32 {
        let t = obj::<T>(p);
        match catch_unwind(AssertUnwindSafe(|| t.terminal(&xu(x, nx, x, 0).0))) {
            Ok(v) => {
                // SAFETY: valid out-pointer from the host.
                unsafe { *out = v };
                OK
            }
            Err(_) => PANIC,
        }
    }

    /// m_x.
    pub extern "C" fn task_terminal_gradient<T: TaskCost>(
        p: *const c_void,
        x: *const f64,
        nx: usize,
        mx: *mut f64,
    ) -> i32 {
        let t = obj::<T>(p);
        match catch_unwind(AssertUnwindSafe(|| {
            let mut g = Vector::zeros(nx);
            t.terminal_gradient(&xu(x, nx, x, 0).0, &mut g);
            g
        })) {
            Ok(g) => {
                put(&g, mx);
                OK
            }
            Err(_) => PANIC,
        }
    }

    /// Measure evaluate.
    pub extern "C" fn evaluate<M: PluginMeasure>(
        p: *const c_void,
        s: *const f64,
        n: usize,
        d: usize,
        out: *mut f64,
    ) -> i32 {
        let m = obj::<M>(p);
        match catch_unwind(AssertUnwindSafe(|| {
            // SAFETY: the host passes n·d readable doubles.
            let flat = unsafe { std::slice::from_raw_parts(s, n * d) };
            let samples: Vec<Vector> = flat
                .chunks(d.max(1))
                .take(n)
                .map(Vector::from_column_slice)
                .collect();
            let mut o = vec![0.0; n];
            m.evaluate(&samples, &mut o);
            o
        })) {
            Ok(o) => {
                // SAFETY: the host passes n writable doubles.
                unsafe { std::ptr::copy_nonoverlapping(o.as_ptr(), out, n) };
                OK
            }
            Err(_) => PANIC,
        }
    }

    /// Measure observe.
    pub extern "C" fn observe<M: PluginMeasure>(
        p: *mut c_void,
        z: *const f64,
        nz: usize,
        y: *const f64,
        ny: usize,
    ) -> i32 {
        // SAFETY: `p` came from `factory::<M>`; the host serialises calls on one object.
        let m = unsafe { &mut *(p as *mut M) };
        match catch_unwind(AssertUnwindSafe(|| {
            // SAFETY: the host passes nz and ny readable doubles.
            let (z, y) = unsafe {
                (
                    std::slice::from_raw_parts(z, nz),
                    std::slice::from_raw_parts(y, ny),
                )
            };
            m.observe(&Vector::from_column_slice(z), &Vector::from_column_slice(y));
        })) {
            Ok(()) => OK,
            Err(_) => PANIC,
        }
    }

    /// Learner dims.
    pub extern "C" fn learner_dims<L: Learner>(p: *const c_void, nz: *mut usize, ny: *mut usize) {
        let l = obj::<L>(p);
        let (a, b) =
            catch_unwind(AssertUnwindSafe(|| (l.input_dim(), l.output_dim()))).unwrap_or((0, 0));
        // SAFETY: valid out-pointers from the host.
        unsafe {
            *nz = a;
            *ny = b;
        }
    }

    /// Learner observe.
    #[allow(clippy::too_many_arguments)]
    pub extern "C" fn learner_observe<L: Learner>(
        p: *mut c_void,
        z: *const f64,
        y: *const f64,
        status: *mut u32,
        index: *mut usize,
        buf: *mut u8,
        cap: usize,
        len: *mut usize,
    ) -> i32 {
        // SAFETY: `p` came from `factory::<L>`; the host serialises calls on one object.
        let l = unsafe { &mut *(p as *mut L) };
        let r = catch_unwind(AssertUnwindSafe(|| {
            let (nz, ny) = (l.input_dim(), l.output_dim());
            // SAFETY: the host passes input_dim and output_dim readable doubles.
            let (z, y) = unsafe {
                (
                    std::slice::from_raw_parts(z, nz),
                    std::slice::from_raw_parts(y, ny),
                )
            };
            l.observe(&Vector::from_column_slice(z), &Vector::from_column_slice(y))
        }));
        match r {
            Ok(Ok(o)) => {
                let (code, i) = match o {
                    Observed::Added => (0, 0),
                    Observed::Replaced { index } => (1, index),
                    Observed::Discarded => (2, 0),
                };
                // SAFETY: valid out-pointers from the host.
                unsafe {
                    *status = code;
                    *index = i;
                }
                OK
            }
            Ok(Err(e)) => {
                write_msg(&e.to_string(), buf, cap, len);
                ERROR
            }
            Err(_) => {
                write_msg(&panicked("the plugin's learner (observe)"), buf, cap, len);
                PANIC
            }
        }
    }

    /// Learner predict.
    pub extern "C" fn learner_predict<L: Learner>(
        p: *const c_void,
        z: *const f64,
        mean: *mut f64,
        var: *mut f64,
    ) -> i32 {
        let l = obj::<L>(p);
        match catch_unwind(AssertUnwindSafe(|| {
            // SAFETY: the host passes input_dim readable doubles.
            let z = unsafe { std::slice::from_raw_parts(z, l.input_dim()) };
            (l.output_dim(), l.predict(&Vector::from_column_slice(z)))
        })) {
            Ok((ny, pr)) if pr.mean.len() == ny && pr.variance.len() == ny => {
                // SAFETY: the host passes output_dim writable doubles for each.
                unsafe {
                    std::ptr::copy_nonoverlapping(pr.mean.as_ptr(), mean, ny);
                    std::ptr::copy_nonoverlapping(pr.variance.as_ptr(), var, ny);
                }
                OK
            }
            Ok(_) => ERROR,
            Err(_) => PANIC,
        }
    }

    /// Learner novelty of a batch.
    pub extern "C" fn learner_novelty_batch<L: Learner>(
        p: *const c_void,
        zs: *const f64,
        n: usize,
        out: *mut f64,
    ) -> i32 {
        let l = obj::<L>(p);
        match catch_unwind(AssertUnwindSafe(|| {
            let d = l.input_dim();
            // SAFETY: the host passes n·input_dim readable doubles.
            let flat = unsafe { std::slice::from_raw_parts(zs, n * d) };
            let z: Vec<Vector> = (0..n)
                .map(|i| Vector::from_column_slice(&flat[i * d..(i + 1) * d]))
                .collect();
            let mut o = vec![0.0; n];
            l.novelty_batch(&z, &mut o);
            o
        })) {
            Ok(o) => {
                // SAFETY: the host passes n writable doubles.
                unsafe { std::ptr::copy_nonoverlapping(o.as_ptr(), out, n) };
                OK
            }
            Err(_) => PANIC,
        }
    }

    /// Number of stored points.
    pub extern "C" fn learner_stored_len<L: Learner>(p: *const c_void) -> usize {
        let l = obj::<L>(p);
        catch_unwind(AssertUnwindSafe(|| l.stored().0.len())).unwrap_or(0)
    }

    /// The stored points, flattened.
    pub extern "C" fn learner_stored<L: Learner>(
        p: *const c_void,
        n: usize,
        zs: *mut f64,
        ys: *mut f64,
    ) -> i32 {
        let l = obj::<L>(p);
        match catch_unwind(AssertUnwindSafe(|| {
            let (z, y) = l.stored();
            let zf: Vec<f64> = z.iter().flat_map(|v| v.iter().copied()).collect();
            let yf: Vec<f64> = y.iter().flat_map(|v| v.iter().copied()).collect();
            (l.input_dim(), l.output_dim(), z.len(), zf, yf)
        })) {
            Ok((dz, dy, m, zf, yf)) if m == n && zf.len() == n * dz && yf.len() == n * dy => {
                // SAFETY: the host passes n·input_dim and n·output_dim writable doubles.
                unsafe {
                    std::ptr::copy_nonoverlapping(zf.as_ptr(), zs, zf.len());
                    std::ptr::copy_nonoverlapping(yf.as_ptr(), ys, yf.len());
                }
                OK
            }
            Ok(_) => ERROR,
            Err(_) => PANIC,
        }
    }

    /// The smallest stored novelty (NaN for none).
    pub extern "C" fn learner_min_stored_novelty<L: Learner>(p: *const c_void, v: *mut f64) -> i32 {
        let l = obj::<L>(p);
        match catch_unwind(AssertUnwindSafe(|| l.min_stored_novelty())) {
            Ok(m) => {
                // SAFETY: a valid out-pointer from the host.
                unsafe { *v = m.unwrap_or(f64::NAN) };
                OK
            }
            Err(_) => PANIC,
        }
    }
}

/// Exports a plugin — one line per type, sections optional but in this order:
///
/// ```ignore
/// kle3_core::export_plugin!(
///     name = "my_plugin",
///     plants = [("type_name", "parameter description", MyPlant)],
///     measures = [("my_measure", "…", MyMeasure)],
///     policies = [("my_policy", "…", MyPolicy)],
///     tasks = [("my_task", "…", MyTask)],
///     learners = [("my_learner", "…", MyLearner)],
/// );
/// ```
///
/// Each type implements its role's trait ([`Plant`], [`PluginMeasure`], [`EquilibriumPolicy`],
/// [`TaskCost`], [`Learner`]) and [`FromParams`].
#[macro_export]
macro_rules! export_plugin {
    (name = $name:literal
     $(, plants = [$(($pn:literal, $pp:literal, $pt:ty)),* $(,)?])?
     $(, measures = [$(($mn:literal, $mp:literal, $mt:ty)),* $(,)?])?
     $(, policies = [$(($qn:literal, $qp:literal, $qt:ty)),* $(,)?])?
     $(, tasks = [$(($tn:literal, $tp:literal, $tt:ty)),* $(,)?])?
     $(, learners = [$(($ln:literal, $lp:literal, $lt:ty)),* $(,)?])?
     $(,)?) => {
        static KLE3_TASKS: &[$crate::plugin::TaskEntry] = &[$($($crate::plugin::TaskEntry {
            name: concat!($tn, "\0").as_ptr() as *const ::std::ffi::c_char,
            params: concat!($tp, "\0").as_ptr() as *const ::std::ffi::c_char,
            factory: $crate::plugin::export::factory::<$tt>,
            vtable: $crate::plugin::TaskVTable {
                running: $crate::plugin::export::task_running::<$tt>,
                running_gradient: $crate::plugin::export::task_running_gradient::<$tt>,
                terminal: $crate::plugin::export::task_terminal::<$tt>,
                terminal_gradient: $crate::plugin::export::task_terminal_gradient::<$tt>,
                free: $crate::plugin::export::free::<$tt>,
            },
        }),*)?];
        static KLE3_PLANTS: &[$crate::plugin::PlantEntry] = &[$($($crate::plugin::PlantEntry {
            name: concat!($pn, "\0").as_ptr() as *const ::std::ffi::c_char,
            params: concat!($pp, "\0").as_ptr() as *const ::std::ffi::c_char,
            factory: $crate::plugin::export::factory::<$pt>,
            vtable: $crate::plugin::PlantVTable {
                dims: $crate::plugin::export::dims::<$pt>,
                name: $crate::plugin::export::name::<$pt>,
                bounds: $crate::plugin::export::bounds::<$pt>,
                dynamics: $crate::plugin::export::dynamics::<$pt>,
                jacobians: $crate::plugin::export::jacobians::<$pt>,
                free: $crate::plugin::export::free::<$pt>,
            },
        }),*)?];
        static KLE3_MEASURES: &[$crate::plugin::MeasureEntry] = &[$($($crate::plugin::MeasureEntry {
            name: concat!($mn, "\0").as_ptr() as *const ::std::ffi::c_char,
            params: concat!($mp, "\0").as_ptr() as *const ::std::ffi::c_char,
            factory: $crate::plugin::export::factory::<$mt>,
            vtable: $crate::plugin::MeasureVTable {
                evaluate: $crate::plugin::export::evaluate::<$mt>,
                observe: $crate::plugin::export::observe::<$mt>,
                free: $crate::plugin::export::free::<$mt>,
            },
        }),*)?];
        static KLE3_POLICIES: &[$crate::plugin::PolicyEntry] = &[$($($crate::plugin::PolicyEntry {
            name: concat!($qn, "\0").as_ptr() as *const ::std::ffi::c_char,
            params: concat!($qp, "\0").as_ptr() as *const ::std::ffi::c_char,
            factory: $crate::plugin::export::factory::<$qt>,
            vtable: $crate::plugin::PolicyVTable {
                dims: $crate::plugin::export::policy_dims::<$qt>,
                control: $crate::plugin::export::policy_control::<$qt>,
                jacobian: $crate::plugin::export::policy_jacobian::<$qt>,
                has_lyapunov: $crate::plugin::export::policy_has_lyapunov::<$qt>,
                lyapunov_value: $crate::plugin::export::policy_lyapunov_value::<$qt>,
                lyapunov_gradient: $crate::plugin::export::policy_lyapunov_gradient::<$qt>,
                free: $crate::plugin::export::free::<$qt>,
            },
        }),*)?];
        static KLE3_LEARNERS: &[$crate::plugin::LearnerEntry] = &[$($($crate::plugin::LearnerEntry {
            name: concat!($ln, "\0").as_ptr() as *const ::std::ffi::c_char,
            params: concat!($lp, "\0").as_ptr() as *const ::std::ffi::c_char,
            factory: $crate::plugin::export::factory::<$lt>,
            vtable: $crate::plugin::LearnerVTable {
                dims: $crate::plugin::export::learner_dims::<$lt>,
                observe: $crate::plugin::export::learner_observe::<$lt>,
                predict: $crate::plugin::export::learner_predict::<$lt>,
                novelty_batch: $crate::plugin::export::learner_novelty_batch::<$lt>,
                stored_len: $crate::plugin::export::learner_stored_len::<$lt>,
                stored: $crate::plugin::export::learner_stored::<$lt>,
                min_stored_novelty: $crate::plugin::export::learner_min_stored_novelty::<$lt>,
                free: $crate::plugin::export::free::<$lt>,
            },
        }),*)?];
        /// The plugin header kle3 reads.
        #[no_mangle]
        pub extern "C" fn kle3_plugin_header() -> $crate::plugin::PluginHeader {
            $crate::plugin::PluginHeader {
                abi_version: $crate::plugin::ABI_VERSION,
                core_version: $crate::plugin::CORE_VERSION_C.as_ptr() as *const ::std::ffi::c_char,
                rustc_version: $crate::plugin::RUSTC_VERSION_C.as_ptr() as *const ::std::ffi::c_char,
                name: concat!($name, "\0").as_ptr() as *const ::std::ffi::c_char,
                plants: KLE3_PLANTS.as_ptr(),
                n_plants: KLE3_PLANTS.len(),
                measures: KLE3_MEASURES.as_ptr(),
                n_measures: KLE3_MEASURES.len(),
                policies: KLE3_POLICIES.as_ptr(),
                n_policies: KLE3_POLICIES.len(),
                tasks: KLE3_TASKS.as_ptr(),
                n_tasks: KLE3_TASKS.len(),
                learners: KLE3_LEARNERS.as_ptr(),
                n_learners: KLE3_LEARNERS.len(),
            }
        }
    };
}

// ---------- host side: the loader ----------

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

fn cstr(p: *const c_char) -> String {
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
    factory: Factory,
    vtable: PlantVTable,
    lib: Arc<libloading::Library>,
    plugin: String,
}

/// A measure type offered by a loaded plugin.
#[derive(Clone)]
pub struct PluginMeasureType {
    /// Type name.
    pub name: String,
    /// Parameter description.
    pub params: String,
    factory: Factory,
    vtable: MeasureVTable,
    lib: Arc<libloading::Library>,
    plugin: String,
}

/// A policy type offered by a loaded plugin.
#[derive(Clone)]
pub struct PluginPolicyType {
    /// Type name.
    pub name: String,
    /// Parameter description.
    pub params: String,
    factory: Factory,
    vtable: PolicyVTable,
    lib: Arc<libloading::Library>,
    plugin: String,
}

/// A task-cost type offered by a loaded plugin.
#[derive(Clone)]
pub struct PluginTaskType {
    /// Type name.
    pub name: String,
    /// Parameter description.
    pub params: String,
    factory: Factory,
    vtable: TaskVTable,
    lib: Arc<libloading::Library>,
    plugin: String,
}

/// A learner type offered by a loaded plugin.
#[derive(Clone)]
pub struct PluginLearnerType {
    /// Type name.
    pub name: String,
    /// Parameter description.
    pub params: String,
    factory: Factory,
    vtable: LearnerVTable,
    lib: Arc<libloading::Library>,
    plugin: String,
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

/// Loads a plugin library and checks its header. `taken` are the type names already in use
/// (built-ins and earlier plugins) with who owns them.
pub fn load(path: &Path, taken: &[(String, String)]) -> Result<LoadedPlugin, PluginError> {
    let shown = path.display().to_string();
    // SAFETY: loading a library runs its initialisers; kle3 plugins are Rust cdylibs without
    // any, and the user chose to load this file.
    let lib = unsafe { libloading::Library::new(path) }.map_err(|e| PluginError::Load {
        path: shown.clone(),
        message: e.to_string(),
    })?;
    let header = {
        // SAFETY: the symbol, if present, has the signature `export_plugin!` gives it.
        let f: libloading::Symbol<extern "C" fn() -> PluginHeader> =
            unsafe { lib.get(b"kle3_plugin_header\0") }.map_err(|e| PluginError::Foreign {
                path: shown.clone(),
                message: e.to_string(),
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
unsafe fn entries<'a, T>(ptr: *const T, n: usize) -> &'a [T] {
    if n == 0 || ptr.is_null() {
        &[]
    } else {
        // SAFETY: guaranteed by the caller (see above).
        unsafe { std::slice::from_raw_parts(ptr, n) }
    }
}

fn call_factory(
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

impl PluginPlantType {
    /// Builds a plant from JSON parameters.
    pub fn build(&self, params: &serde_json::Value) -> Result<PluginPlant, PluginError> {
        let obj = call_factory(self.factory, params, &self.plugin, &self.name)?;
        let vt = self.vtable;
        let (mut nx, mut nu) = (0usize, 0usize);
        (vt.dims)(obj, &mut nx, &mut nu);
        let mut buf = vec![0u8; 256];
        let mut names = |control: bool, n: usize| -> Vec<String> {
            (0..n)
                .map(|i| {
                    let k = (vt.name)(obj, i, control, buf.as_mut_ptr(), buf.len());
                    String::from_utf8_lossy(&buf[..k]).into_owned()
                })
                .collect()
        };
        let (sn, cn) = (names(false, nx), names(true, nu));
        let mut dims = Dims::named(sn, cn);
        dims.nx = nx;
        dims.nu = nu;
        let (mut lo, mut hi) = (Vector::zeros(nu), Vector::zeros(nu));
        (vt.bounds)(obj, lo.as_mut_ptr(), hi.as_mut_ptr());
        let bounds = Bounds::new(lo, hi).unwrap_or_else(|_| Bounds::unbounded(nu));
        Ok(PluginPlant {
            obj,
            vt,
            dims,
            bounds,
            _lib: self.lib.clone(),
        })
    }
}

impl PluginMeasureType {
    /// Builds a measure from JSON parameters.
    pub fn build(&self, params: &serde_json::Value) -> Result<PluginMeasureObject, PluginError> {
        let obj = call_factory(self.factory, params, &self.plugin, &self.name)?;
        Ok(PluginMeasureObject {
            obj,
            vt: self.vtable,
            _lib: self.lib.clone(),
        })
    }
}

/// A plant living in a plugin. Keeps its library loaded.
pub struct PluginPlant {
    obj: *mut c_void,
    vt: PlantVTable,
    dims: Dims,
    bounds: Bounds,
    _lib: Arc<libloading::Library>,
}

// SAFETY: the object is a `P: Plant` (Send + Sync) made by `export::factory::<P>`.
unsafe impl Send for PluginPlant {}
// SAFETY: as above; the vtable calls take `&P`.
unsafe impl Sync for PluginPlant {}

impl Drop for PluginPlant {
    fn drop(&mut self) {
        (self.vt.free)(self.obj);
    }
}

impl Plant for PluginPlant {
    fn dims(&self) -> &Dims {
        &self.dims
    }
    fn control_bounds(&self) -> &Bounds {
        &self.bounds
    }
    fn dynamics(&self, x: &Vector, u: &Vector, xdot: &mut Vector) {
        // A panic inside the plugin leaves NaN, which the controller and the runner report.
        if (self.vt.dynamics)(self.obj, x.as_ptr(), u.as_ptr(), xdot.as_mut_ptr()) != OK {
            xdot.fill(f64::NAN);
        }
    }
    fn jacobians(&self, x: &Vector, u: &Vector, fx: &mut Matrix, fu: &mut Matrix) {
        if (self.vt.jacobians)(
            self.obj,
            x.as_ptr(),
            u.as_ptr(),
            fx.as_mut_ptr(),
            fu.as_mut_ptr(),
        ) != OK
        {
            fx.fill(f64::NAN);
            fu.fill(f64::NAN);
        }
    }
}

/// An importance measure living in a plugin (it ignores the host's learner).
pub struct PluginMeasureObject {
    obj: *mut c_void,
    vt: MeasureVTable,
    _lib: Arc<libloading::Library>,
}

// SAFETY: the object is an `M: PluginMeasure` (Send) made by `export::factory::<M>`, used by one
// thread at a time through `&mut self` or `&self` (ImportanceMeasure is Send, not Sync).
unsafe impl Send for PluginMeasureObject {}

impl Drop for PluginMeasureObject {
    fn drop(&mut self) {
        (self.vt.free)(self.obj);
    }
}

impl crate::importance::ImportanceMeasure for PluginMeasureObject {
    fn evaluate(&self, _learner: &dyn crate::learner::Learner, s: &[Vector], out: &mut [f64]) {
        let d = s.first().map_or(0, |v| v.len());
        let flat: Vec<f64> = s.iter().flat_map(|v| v.iter().copied()).collect();
        if (self.vt.evaluate)(self.obj, flat.as_ptr(), s.len(), d, out.as_mut_ptr()) != OK {
            out.fill(f64::NAN);
        }
    }
    fn observe(&mut self, z: &Vector, y: &Vector) {
        let _ = (self.vt.observe)(self.obj, z.as_ptr(), z.len(), y.as_ptr(), y.len());
    }
}

impl PluginPolicyType {
    /// Builds a policy from JSON parameters.
    pub fn build(&self, params: &serde_json::Value) -> Result<PluginPolicyObject, PluginError> {
        let obj = call_factory(self.factory, params, &self.plugin, &self.name)?;
        let vt = self.vtable;
        let (mut nx, mut nu) = (0usize, 0usize);
        (vt.dims)(obj, &mut nx, &mut nu);
        let has_lyapunov = (vt.has_lyapunov)(obj);
        Ok(PluginPolicyObject {
            obj,
            vt,
            nx,
            nu,
            has_lyapunov,
            _lib: self.lib.clone(),
        })
    }
}

/// An equilibrium policy living in a plugin. Keeps its library loaded.
pub struct PluginPolicyObject {
    obj: *mut c_void,
    vt: PolicyVTable,
    nx: usize,
    nu: usize,
    has_lyapunov: bool,
    _lib: Arc<libloading::Library>,
}

// SAFETY: the object is a `P: EquilibriumPolicy` (Send + Sync) made by `export::factory::<P>`.
unsafe impl Send for PluginPolicyObject {}
// SAFETY: as above; the vtable calls take `&P`.
unsafe impl Sync for PluginPolicyObject {}

impl Drop for PluginPolicyObject {
    fn drop(&mut self) {
        (self.vt.free)(self.obj);
    }
}

impl EquilibriumPolicy for PluginPolicyObject {
    fn nx(&self) -> usize {
        self.nx
    }
    fn nu(&self) -> usize {
        self.nu
    }
    fn control(&self, x: &Vector, u: &mut Vector) {
        if (self.vt.control)(self.obj, x.as_ptr(), u.as_mut_ptr()) != OK {
            u.fill(f64::NAN);
        }
    }
    fn jacobian(&self, x: &Vector, mu_x: &mut Matrix) {
        if (self.vt.jacobian)(self.obj, x.as_ptr(), mu_x.as_mut_ptr()) != OK {
            mu_x.fill(f64::NAN);
        }
    }
    fn lyapunov(&self) -> Option<&dyn Lyapunov> {
        self.has_lyapunov.then_some(self as &dyn Lyapunov)
    }
}

impl Lyapunov for PluginPolicyObject {
    fn value(&self, x: &Vector) -> f64 {
        let mut v = f64::NAN;
        if (self.vt.lyapunov_value)(self.obj, x.as_ptr(), &mut v) != OK {
            return f64::NAN;
        }
        v
    }
    fn gradient(&self, x: &Vector, grad: &mut Vector) {
        if (self.vt.lyapunov_gradient)(self.obj, x.as_ptr(), grad.as_mut_ptr()) != OK {
            grad.fill(f64::NAN);
        }
    }
}

impl PluginTaskType {
    /// Builds a task cost from JSON parameters.
    pub fn build(&self, params: &serde_json::Value) -> Result<PluginTaskObject, PluginError> {
        let obj = call_factory(self.factory, params, &self.plugin, &self.name)?;
        Ok(PluginTaskObject {
            obj,
            vt: self.vtable,
            _lib: self.lib.clone(),
        })
    }
}

/// A task cost living in a plugin. Keeps its library loaded; NaN when the plugin fails.
pub struct PluginTaskObject {
    obj: *mut c_void,
    vt: TaskVTable,
    _lib: Arc<libloading::Library>,
}

// SAFETY: the object is a `T: TaskCost` (Send + Sync) made by `export::factory::<T>`.
unsafe impl Send for PluginTaskObject {}
// SAFETY: as above; the vtable calls take `&T`.
unsafe impl Sync for PluginTaskObject {}

impl Drop for PluginTaskObject {
    fn drop(&mut self) {
        (self.vt.free)(self.obj);
    }
}

impl TaskCost for PluginTaskObject {
    fn running(&self, x: &Vector, u: &Vector) -> f64 {
        let mut v = f64::NAN;
        if (self.vt.running)(self.obj, x.as_ptr(), x.len(), u.as_ptr(), u.len(), &mut v) != OK {
            return f64::NAN;
        }
        v
    }
    fn running_gradient(&self, x: &Vector, u: &Vector, lx: &mut Vector, lu: &mut Vector) {
        if (self.vt.running_gradient)(
            self.obj,
            x.as_ptr(),
            x.len(),
            u.as_ptr(),
            u.len(),
            lx.as_mut_ptr(),
            lu.as_mut_ptr(),
        ) != OK
        {
            lx.fill(f64::NAN);
            lu.fill(f64::NAN);
        }
    }
    fn terminal(&self, x: &Vector) -> f64 {
        let mut v = f64::NAN;
        if (self.vt.terminal)(self.obj, x.as_ptr(), x.len(), &mut v) != OK {
            return f64::NAN;
        }
        v
    }
    fn terminal_gradient(&self, x: &Vector, mx: &mut Vector) {
        if (self.vt.terminal_gradient)(self.obj, x.as_ptr(), x.len(), mx.as_mut_ptr()) != OK {
            mx.fill(f64::NAN);
        }
    }
}

impl PluginLearnerType {
    /// Builds a learner from JSON parameters.
    pub fn build(&self, params: &serde_json::Value) -> Result<PluginLearnerObject, PluginError> {
        let obj = call_factory(self.factory, params, &self.plugin, &self.name)?;
        let vt = self.vtable;
        let (mut nz, mut ny) = (0usize, 0usize);
        (vt.dims)(obj, &mut nz, &mut ny);
        Ok(PluginLearnerObject {
            obj,
            vt,
            nz,
            ny,
            _lib: self.lib.clone(),
        })
    }
}

/// A learner living in a plugin. Keeps its library loaded; a panic inside it becomes a
/// [`LearnerError::Numerical`] (observe) or NaN (predictions, novelty).
pub struct PluginLearnerObject {
    obj: *mut c_void,
    vt: LearnerVTable,
    nz: usize,
    ny: usize,
    _lib: Arc<libloading::Library>,
}

// SAFETY: the object is an `L: Learner` (Send) made by `export::factory::<L>`, used by one thread
// at a time (`Learner` is Send, not Sync).
unsafe impl Send for PluginLearnerObject {}

impl Drop for PluginLearnerObject {
    fn drop(&mut self) {
        (self.vt.free)(self.obj);
    }
}

impl Learner for PluginLearnerObject {
    fn input_dim(&self) -> usize {
        self.nz
    }
    fn output_dim(&self) -> usize {
        self.ny
    }
    fn observe(&mut self, z: &Vector, y: &Vector) -> Result<Observed, LearnerError> {
        crate::learner::check_observation(z, y, self.nz, self.ny)?;
        let (mut status, mut index) = (0u32, 0usize);
        let mut buf = vec![0u8; 1024];
        let mut len = 0usize;
        let code = (self.vt.observe)(
            self.obj,
            z.as_ptr(),
            y.as_ptr(),
            &mut status,
            &mut index,
            buf.as_mut_ptr(),
            buf.len(),
            &mut len,
        );
        if code != OK {
            buf.truncate(len);
            return Err(LearnerError::Numerical(
                String::from_utf8_lossy(&buf).into_owned(),
            ));
        }
        Ok(match status {
            0 => Observed::Added,
            1 => Observed::Replaced { index },
            _ => Observed::Discarded,
        })
    }
    fn predict(&self, z: &Vector) -> Prediction {
        let (mut mean, mut variance) = (Vector::zeros(self.ny), Vector::zeros(self.ny));
        if z.len() != self.nz
            || (self.vt.predict)(
                self.obj,
                z.as_ptr(),
                mean.as_mut_ptr(),
                variance.as_mut_ptr(),
            ) != OK
        {
            mean.fill(f64::NAN);
            variance.fill(f64::NAN);
        }
        Prediction { mean, variance }
    }
    fn novelty(&self, z: &Vector) -> f64 {
        let mut out = [f64::NAN];
        self.novelty_batch(std::slice::from_ref(z), &mut out);
        out[0]
    }
    fn novelty_batch(&self, zs: &[Vector], out: &mut [f64]) {
        let n = zs.len().min(out.len());
        if zs.iter().any(|z| z.len() != self.nz) {
            out.fill(f64::NAN);
            return;
        }
        let flat: Vec<f64> = zs[..n].iter().flat_map(|v| v.iter().copied()).collect();
        if (self.vt.novelty_batch)(self.obj, flat.as_ptr(), n, out.as_mut_ptr()) != OK {
            out.fill(f64::NAN);
        }
    }
    fn stored(&self) -> (Vec<Vector>, Vec<Vector>) {
        let n = (self.vt.stored_len)(self.obj);
        let (mut zf, mut yf) = (vec![0.0; n * self.nz], vec![0.0; n * self.ny]);
        if (self.vt.stored)(self.obj, n, zf.as_mut_ptr(), yf.as_mut_ptr()) != OK {
            return (Vec::new(), Vec::new());
        }
        let split = |f: &[f64], d: usize| -> Vec<Vector> {
            (0..n)
                .map(|i| Vector::from_column_slice(&f[i * d..(i + 1) * d]))
                .collect()
        };
        (split(&zf, self.nz), split(&yf, self.ny))
    }
    fn min_stored_novelty(&self) -> Option<f64> {
        let mut v = f64::NAN;
        ((self.vt.min_stored_novelty)(self.obj, &mut v) == OK && !v.is_nan()).then_some(v)
    }
}
