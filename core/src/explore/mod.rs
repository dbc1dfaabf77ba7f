//! KL-E3: KL-divergence coverage from equilibrium — the controller and its parts.

mod adjoint;
mod controller;
mod coverage;
mod domain;
mod mu_star;
mod rollout;
mod settings;

pub use controller::{
    ControlError, ControllerError, CycleDiagnostics, Fallback, Kle3Controller, Mode, Window,
};
pub use coverage::{Coverage, ImportanceError};
pub use domain::{closest, Component, DomainError, SearchDomain};
pub use mu_star::{clamp_solution, saturated_unconstrained, solve_qp, MuStarProblem, QpStatus};
pub use settings::{Kle3Settings, QpMethod, SettingsError, TauRule, WindowControl};
