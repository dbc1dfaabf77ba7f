//! Built-in `[policy]` types, one file each; each registers itself with typetag.

mod lqr;
mod quadrotor_lqr;
