//! Built-in `[world]` / `[model]` types, one file each; each registers itself with typetag.

pub mod cart_double_pendulum;
pub mod gp;
pub mod least_squares;
pub mod linearized;
pub mod point_mass;
pub mod quadrotor;
pub mod urdf;
