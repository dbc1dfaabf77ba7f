//! Built-in `[measurement]` types, one file each; each registers itself with typetag.

pub mod shape_height;
pub mod state_derivative;
