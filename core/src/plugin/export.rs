//! Plugin-side wrappers (instantiated in plugin crates by `export_plugin!`): every entry point
//! of every vtable as an `extern "C"` function generic over the plugin's type, each call under
//! `catch_unwind`.
//!
//! Generic so that the macro only names them. They are `extern "C"` entry points whose contract
//! is the plugin ABI (valid pointers and lengths from the host loader, the only caller), hence not
//! `unsafe fn` themselves.
#![allow(clippy::not_unsafe_ptr_arg_deref)]

use std::ffi::c_void;
use std::panic::{catch_unwind, AssertUnwindSafe};

use super::abi::*;
use crate::cost::TaskCost;
use crate::learner::{Learner, Observed};
use crate::linalg::{Matrix, Vector};
use crate::plant::Plant;
use crate::policy::EquilibriumPolicy;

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
                eprintln!(
                    "kle3 plugin panicked{at}: {msg} (later panics are reported as errors only)"
                );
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
