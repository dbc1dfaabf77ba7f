//! Gaussian-process learners: kernels, the incremental sparse GP, its marginal likelihood, the
//! data-set record, and a plant whose dynamics are a GP's mean.

mod cholesky;
mod dataset;
mod gp_file;
mod gp_model;
mod gp_plant;
mod kernel;
mod marginal_likelihood;
mod sparse_gp;

pub use dataset::{Dataset, Record};
pub use gp_file::{GpFile, GP_FORMAT};
pub use gp_model::{GpModel, Rate};
pub use gp_plant::GpPlant;
pub use kernel::{Kernel, KernelError, Rbf};
pub use marginal_likelihood::{FitReport, FitSettings, FitStatus};
pub use sparse_gp::{GpError, SparseGp, NOISE_FLOOR};
