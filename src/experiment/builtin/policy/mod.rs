//! Built-in `[policy]` types, one file each; each registers itself with typetag.

pub mod lqr;
pub mod quadrotor_lqr;
