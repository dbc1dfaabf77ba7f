//! # kle3-robots
//!
//! Robot plants for kle3. For now: the cart double pendulum of the paper's first experiment as a
//! closed-form Lagrangian model ([`CartDoublePendulum`]); the URDF rigid-body machinery builds on
//! the same [`kle3_core::Plant`] role.

// Index loops mirror the subscripts of the equations they implement (Σ_j p_j …).
#![allow(clippy::needless_range_loop)]

pub mod cart_double_pendulum;

pub use cart_double_pendulum::{CartDoublePendulum, CartDoublePendulumParams};
