//! KL-E3: KL-divergence coverage from equilibrium — the controller and its parts.

mod adjoint;
mod controller;
mod coverage;
mod cycle;
mod domain;
mod mu_star;
mod rollout;
mod settings;
mod trial_worker;

pub use controller::Kle3Controller;
pub use coverage::{Coverage, ImportanceError};
pub use cycle::{
    ControlError, ControllerError, CycleDiagnostics, Fallback, Mode, StageTimes, Window,
};
pub use domain::{closest, Component, DomainError, SearchDomain};
pub use mu_star::{
    clamp_solution, clamp_with_cap, saturated_unconstrained, solve_qp, MuStarProblem, QpStatus,
};
pub use settings::{Kle3Settings, QpMethod, SettingsError, TauRule, WindowControl};
