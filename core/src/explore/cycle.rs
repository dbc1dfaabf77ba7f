//! What the controller reports and refuses: its errors, the mode of each cycle, why a cycle fell
//! back to μ, the committed window and the per-cycle diagnostics.

use crate::explore::mu_star::QpStatus;
use crate::explore::settings::SettingsError;
use crate::linalg::{MatrixError, Vector};
use crate::plant::DimensionError;

/// Why a controller could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControllerError {
    /// A setting is out of range.
    #[error(transparent)]
    Settings(#[from] SettingsError),
    /// Σ or R is not SPD or has the wrong shape.
    #[error(transparent)]
    Matrix(#[from] MatrixError),
    /// Model, policy and domain disagree on sizes.
    #[error("{0}")]
    Dimension(String),
}

/// Why a call during operation was refused (the controller state is unchanged).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControlError {
    /// The measured state or a control has the wrong length.
    #[error(transparent)]
    Dimension(#[from] DimensionError),
    /// The measured state contains NaN or ±∞.
    #[error("measured state x[{index}] = {value}: expected a finite value")]
    NonFiniteState { index: usize, value: f64 },
}

/// What the robot is doing this cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Mode {
    /// Applying μ(x), nothing scheduled.
    #[default]
    Equilibrium,
    /// A window is committed and starts later (τ in the future): applying μ(x) until then.
    Scheduled,
    /// Inside the committed window: applying the exploratory control.
    Exploring,
}

impl Mode {
    /// A short lowercase name for records (`equilibrium`, `scheduled`, `exploring`).
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Equilibrium => "equilibrium",
            Mode::Scheduled => "scheduled",
            Mode::Exploring => "exploring",
        }
    }
}

/// Why a planning cycle fell back to μ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fallback {
    /// The importance measure returned an invalid value.
    InvalidImportance { index: usize, value: f64 },
    /// The rollout produced a NaN/∞ objective (the model or cost returned one).
    NonFiniteObjective,
    /// The adjoint pass produced NaN/∞ (a Jacobian or gradient returned one).
    NonFiniteAdjoint,
    /// A stop rule ended exploration ([`crate::explore::Kle3Settings::stop_importance`],
    /// [`crate::explore::Kle3Settings::stop_after`]); μ applies from then on.
    Stopped,
}

impl std::fmt::Display for Fallback {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Fallback::InvalidImportance { index, value } => {
                write!(
                    f,
                    "importance p̃[{index}] = {value} is not a finite value ≥ 0"
                )
            }
            Fallback::NonFiniteObjective => {
                write!(f, "the planning rollout gave a non-finite objective")
            }
            Fallback::NonFiniteAdjoint => write!(f, "the adjoint pass gave non-finite values"),
            Fallback::Stopped => write!(f, "a stop rule ended exploration"),
        }
    }
}

/// A committed exploratory window.
#[derive(Debug, Clone, PartialEq)]
pub struct Window {
    /// Start time τ \[s\].
    pub tau: f64,
    /// Duration λ \[s\] (a whole number of steps).
    pub lambda: f64,
    /// δμ⋆(τ) = μ⋆(τ) − μ(x(τ)) (length nu).
    pub delta: Vector,
    /// μ⋆(τ) (length nu), applied as is with [`crate::explore::WindowControl::Hold`].
    pub u_star: Vector,
    /// β on the planning model [V units per second]: the largest per-step rate of the extra rise
    /// of V caused by the window, [V(Φ(x, u)) − V(Φ(x, μ(x)))]/dt, the discrete form of the
    /// paper's sup V_x h (u − μ).
    pub beta: f64,
}

/// Per-cycle diagnostics. On cycles that do not plan (inside a committed window) the window's
/// values are repeated and `planned` is false.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CycleDiagnostics {
    /// Time of the cycle \[s\].
    pub t: f64,
    /// What is applied this cycle.
    pub mode: Mode,
    /// Whether this cycle planned (false inside a committed window).
    pub planned: bool,
    /// J(0): the objective of the nominal rollout under μ.
    pub j0: f64,
    /// J(λ) of the accepted window (J(0) if none).
    pub j_lambda: f64,
    /// D_KL of the nominal rollout.
    pub kl: f64,
    /// The KL weight used this cycle.
    pub kl_weight: f64,
    /// Mode insertion gradient at τ, ρᵀ(f(x, μ⋆) − f(x, μ)) [cost per second]. ≤ 0.
    pub mig_tau: f64,
    /// τ \[s\] (NaN if no window).
    pub tau: f64,
    /// λ \[s\] (0 if no window).
    pub lambda: f64,
    /// ‖δμ⋆(τ)‖ (units of u).
    pub delta_norm: f64,
    /// β (0 if no window).
    pub beta: f64,
    /// The certified bound β·λ on V(x(t)) − V_μ(x(t)).
    pub bound: f64,
    /// V(x) at the measured state (NaN without a Lyapunov function).
    pub v: f64,
    /// Line-search iterations used.
    pub line_search_iterations: usize,
    /// How μ⋆(τ) was computed.
    pub qp_status: QpStatus,
    /// Why the cycle fell back to μ, if it did.
    pub fallback: Option<Fallback>,
    /// This cycle ended the window early: the measured rise of V plus the predicted next step's
    /// would have exceeded βλ (see [`crate::explore::Kle3Settings::window_guard`]).
    pub window_cut: bool,
}

/// Where the last planning cycle's time went, per step of Algorithm 1 \[ns\] (wall clock, one
/// `Instant` pair per stage: ~50 ns of overhead per cycle). All zero on cycles that did not plan;
/// a stage the cycle did not reach stays zero.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StageTimes {
    /// Drawing the samples, the importance measure on them, p and the memory's kernels.
    pub importance_ns: u64,
    /// The nominal rollout under μ without its KL: model steps, policy, running cost, projection.
    pub rollout_ns: u64,
    /// The nominal rollout's D_KL (kernels of every predicted point).
    pub rollout_kl_ns: u64,
    /// The KL gradient ∂D/∂v_k of the adjoint.
    pub adjoint_kl_ns: u64,
    /// The backward pass ρ_k, h(x_k)ᵀρ_{k+1} (without the KL gradient).
    pub adjoint_ns: u64,
    /// μ⋆ and the mode insertion gradient at every step, τ, and the QP at τ when used.
    pub mu_star_ns: u64,
    /// The λ line search without the trials' KL: re-simulation of each trial.
    pub line_search_ns: u64,
    /// The trials' D_KL (kernels of the points a trial changes).
    pub line_search_kl_ns: u64,
    /// Line-search trials simulated.
    pub trials: usize,
    /// Of the trials, those refused by the β cap (a window step's rate of V above β_max,
    /// [`crate::explore::Kle3Settings::beta_max`]): their simulation stops at that step.
    pub trials_refused_beta: usize,
    /// Of the trials, those refused because a predicted state left a state limit: their
    /// simulation stops at that step. The others (`trials` minus both) ran to the horizon and
    /// paid for their D_KL; at most one of them is accepted.
    pub trials_refused_limit: usize,
    /// Model steps the trials simulated (the steps copied from a previous rollout not counted).
    pub trial_steps: usize,
    /// Of the trials, those the line-search worker threads ran ([`crate::explore::Kle3Settings::threads`];
    /// their KL time is not in `line_search_kl_ns`, which with the other stages adds up to the
    /// cycle's wall time).
    pub worker_trials: usize,
    /// Planning steps whose adjoint Jacobians a worker thread computed (models whose Jacobians
    /// vary with the state; 0 with one thread).
    pub worker_jacobian_steps: usize,
}

impl StageTimes {
    /// The whole cycle \[ns\] (the sum of the stages).
    pub fn total_ns(&self) -> u64 {
        self.importance_ns
            + self.rollout_ns
            + self.rollout_kl_ns
            + self.adjoint_kl_ns
            + self.adjoint_ns
            + self.mu_star_ns
            + self.line_search_ns
            + self.line_search_kl_ns
    }
}
