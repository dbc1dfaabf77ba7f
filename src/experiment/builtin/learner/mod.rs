//! Built-in `[learner]` types, one file each; each registers itself with typetag.

pub mod sparse_gp;
