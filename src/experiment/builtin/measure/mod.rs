//! Built-in `[measure]` types, one file each; each registers itself with typetag.

mod gaussian_mixture;
mod gp_variance;
mod linear_independence;
mod uniform;
