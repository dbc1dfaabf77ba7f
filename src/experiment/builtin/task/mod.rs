//! Built-in `[task]` types, one file each; each registers itself with typetag.

pub mod none;
pub mod quadratic;
