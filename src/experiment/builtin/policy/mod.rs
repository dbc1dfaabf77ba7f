//! Built-in `[policy]` types, one file each; each registers itself with typetag.

pub mod ars_linear;
pub mod lqr;
pub mod quadrotor_lqr;
