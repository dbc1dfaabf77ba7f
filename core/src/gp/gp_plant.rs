//! A plant whose dynamics are the mean of a GP over (x, u): ẋ = m(x, u), trained on targets
//! Δx/Δt, with Jacobians from the kernel's derivatives (exact for the GP mean).

use crate::gp::kernel::Kernel;
use crate::gp::sparse_gp::SparseGp;
use crate::linalg::{Matrix, Vector};
use crate::plant::{Bounds, Dims, Plant};

/// ẋ = GP mean at z = (x, u) (nx outputs, nx + nu inputs). Not control-affine in general: f_u is
/// evaluated at the given u, and `control_matrix` at u = 0.
#[derive(Debug, Clone)]
pub struct GpPlant<K: Kernel + Clone> {
    gp: SparseGp<K>,
    dims: Dims,
    bounds: Bounds,
}

/// Why a GP plant could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("GP plant: the GP maps {gp_in} inputs to {gp_out} outputs; expected nx + nu = {expected_in} inputs and nx = {expected_out} outputs")]
pub struct GpPlantError {
    /// GP input dimension.
    pub gp_in: usize,
    /// GP output dimension.
    pub gp_out: usize,
    /// nx + nu.
    pub expected_in: usize,
    /// nx.
    pub expected_out: usize,
}

impl<K: Kernel + Clone + 'static> GpPlant<K> {
    /// Wraps a GP over (x, u) ↦ ẋ with the plant's names and control bounds.
    pub fn new(gp: SparseGp<K>, dims: Dims, bounds: Bounds) -> Result<Self, GpPlantError> {
        use crate::learner::Learner;
        if gp.input_dim() != dims.nx + dims.nu || gp.output_dim() != dims.nx {
            return Err(GpPlantError {
                gp_in: gp.input_dim(),
                gp_out: gp.output_dim(),
                expected_in: dims.nx + dims.nu,
                expected_out: dims.nx,
            });
        }
        Ok(Self { gp, dims, bounds })
    }
    /// The GP.
    pub fn gp(&self) -> &SparseGp<K> {
        &self.gp
    }
    /// The GP, to train it.
    pub fn gp_mut(&mut self) -> &mut SparseGp<K> {
        &mut self.gp
    }
    fn z(&self, x: &Vector, u: &Vector) -> Vector {
        Vector::from_iterator(
            self.dims.nx + self.dims.nu,
            x.iter().chain(u.iter()).copied(),
        )
    }
}

impl<K: Kernel + Clone + 'static> Plant for GpPlant<K> {
    fn dims(&self) -> &Dims {
        &self.dims
    }
    fn control_bounds(&self) -> &Bounds {
        &self.bounds
    }
    fn dynamics(&self, x: &Vector, u: &Vector, xdot: &mut Vector) {
        use crate::learner::Learner;
        xdot.copy_from(&self.gp.predict(&self.z(x, u)).mean);
    }
    fn jacobians(&self, x: &Vector, u: &Vector, fx: &mut Matrix, fu: &mut Matrix) {
        let (nx, nu) = (self.dims.nx, self.dims.nu);
        let mut jac = Matrix::zeros(nx, nx + nu);
        self.gp.mean_jacobian(&self.z(x, u), &mut jac);
        fx.copy_from(&jac.columns(0, nx));
        fu.copy_from(&jac.columns(nx, nu));
    }
}
