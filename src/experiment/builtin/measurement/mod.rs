//! Built-in `[measurement]` types, one file each; each registers itself with typetag.

mod shape_height;
mod state_derivative;
