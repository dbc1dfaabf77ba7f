//! # kle3
//!
//! Safe active data acquisition for robots: KL-ergodic exploration from equilibrium (KL-E3).
//! This facade re-exports the workspace crates: [`kle3_core`] (roles, integrators, LQR) and
//! [`kle3_robots`] (robot plants).

// The README's example is compiled and run as a doctest, so it stays true.
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;

pub mod demo;
pub mod experiment;
pub mod explore_demo;
pub mod inspect;
pub mod plots;

pub use kle3_core;
pub use kle3_robots;

/// The most used items in one import.
pub mod prelude {
    pub use kle3_core::{
        Bounds, Dims, EquilibriumPolicy, Integrator, IntegratorWorkspace, LinearPlant, Linearized,
        LqrPolicy, Lyapunov, Matrix, Plant, TaskCost, Vector,
    };
    pub use kle3_robots::CartDoublePendulum;
}
