//! Linear-quadratic regulators: Riccati solvers and the LQR equilibrium policy.

mod care;
mod dare;
mod error;
mod lyapunov_equation;
mod policy;
mod sda;
mod stabilizability;

pub use care::solve_care;
pub use dare::solve_dare;
pub use error::LqrError;
pub use lyapunov_equation::{max_real_part, solve_continuous_lyapunov, LyapunovEquationError};
pub use policy::{LqrKind, LqrPolicy};
pub use sda::RiccatiSolution;
pub use stabilizability::{uncontrollable_mode, unobservable_mode, Region};
