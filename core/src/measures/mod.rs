//! Importance measures p̃(s) ≥ 0 (the `ImportanceMeasure` role), one per file.

mod gaussian_mixture;
mod gp_variance;
mod linear_independence;
mod uniform;

pub use gaussian_mixture::{GaussianMixture, MixtureError};
pub use gp_variance::GpVariance;
pub use linear_independence::LinearIndependence;
pub use uniform::UniformImportance;
