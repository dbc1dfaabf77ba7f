//! Built-in `[measure]` types, one file each; each registers itself with typetag.

pub mod gaussian_mixture;
pub mod gp_variance;
pub mod linear_independence;
pub mod uniform;
