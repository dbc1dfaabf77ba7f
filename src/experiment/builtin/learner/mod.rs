//! Built-in `[learner]` types, one file each; each registers itself with typetag.

mod sparse_gp;
