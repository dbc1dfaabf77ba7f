//! Built-in `[world]` / `[model]` types, one file each; each registers itself with typetag.

mod cart_double_pendulum;
mod linearized;
mod point_mass;
mod quadrotor;
mod urdf;
