//! # kle3-core
//!
//! The roles of KL-E3 ("Active Area Coverage from Equilibrium", Abraham, Prabhakar, Murphey) as
//! traits, plus the numerical building blocks that every robot and experiment stands on:
//!
//! - [`Plant`]: a control-affine model ẋ = g(x) + h(x)u (worlds and planning models alike),
//!   with [`Integrator`]s (explicit Euler, semi-implicit Euler, RK4) over it;
//! - [`LinearPlant`] and [`Linearized`] (A, B of any plant about (x₀, u₀));
//! - [`EquilibriumPolicy`] with an optional [`Lyapunov`] function, and [`LqrPolicy`] built from
//!   the continuous ([`solve_care`]) or discrete ([`solve_dare`]) Riccati equation;
//! - [`TaskCost`] ([`QuadraticCost`]), [`Learner`] and [`ImportanceMeasure`].
//!
//! Conventions: vectors are column vectors ([`Vector`] = `DVector<f64>`), matrices are
//! row-major in meaning (`m[(i, j)]` is row i, column j); time is in seconds, states and
//! controls in the units of the plant that defines them (SI for the shipped robots).

// Index loops mirror the subscripts of the equations they implement (Σ_j p_j …).
#![allow(clippy::needless_range_loop)]

pub mod ars;
pub mod cost;
pub mod explore;
pub mod fast_exp;
pub mod gp;
pub mod importance;
pub mod integrate;
pub mod jacobian;
pub mod learner;
pub mod least_squares;
pub mod linalg;
pub mod linear;
pub mod lqr;
pub mod measures;
pub mod plant;
pub mod plugin;
pub mod policy;
pub mod small;
pub mod splitmix;
pub mod text;

pub use cost::{QuadraticCost, TaskCost, WithLinearTerm};
pub use explore::{CycleDiagnostics, Kle3Controller, Kle3Settings, Mode, SearchDomain};
pub use importance::ImportanceMeasure;
pub use integrate::{Integrator, IntegratorWorkspace};
pub use jacobian::{central_difference, central_difference_jacobians};
pub use learner::{Learner, LearnerError, Observed, Prediction};
pub use linalg::{Matrix, MatrixError, Vector};
pub use linear::{LinearPlant, Linearized};
pub use lqr::{solve_care, solve_dare, LqrError, LqrKind, LqrPolicy, RiccatiSolution};
pub use measures::{GaussianMixture, GpVariance, LinearIndependence, UniformImportance};
pub use plant::{Bounds, BoundsError, DimensionError, Dims, Plant};
pub use policy::{EquilibriumPolicy, Lyapunov, QuadraticLyapunov};

/// The version of this crate, as plugins and outputs record it.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
