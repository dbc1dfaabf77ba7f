//! Host side: the objects a plugin's factories make, wrapped as the core role traits. Each
//! holds its library alive (`Arc`) and frees its object through the vtable on drop.

use std::ffi::c_void;
use std::sync::Arc;

use crate::cost::TaskCost;
use crate::learner::{Learner, LearnerError, Observed, Prediction};
use crate::linalg::{Matrix, Vector};
use crate::plant::{Bounds, Dims, Plant};
use crate::policy::{EquilibriumPolicy, Lyapunov};

use super::abi::*;
use super::loader::*;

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
