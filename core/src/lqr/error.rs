use crate::linalg::MatrixError;
use crate::plant::DimensionError;

/// Why an LQR problem was refused or could not be solved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LqrError {
    /// A, B, Q or R has the wrong shape, a non-finite entry, or Q is not PSD / R not PD.
    #[error(transparent)]
    Matrix(#[from] MatrixError),
    /// x₀ or u₀ has the wrong length.
    #[error(transparent)]
    Dimension(#[from] DimensionError),
    /// (A, B) is not stabilisable: a mode of A that is not stable cannot be moved by B.
    #[error(
        "(A, B) is not stabilisable: the eigenvalue {re:+.6e}{im:+.6e}i of A is {region} \
         and uncontrollable (PBH test: smallest singular value of [A − λI, B] is {sigma:.3e}); \
         actuate that mode or remove it from the model"
    )]
    NotStabilizable {
        re: f64,
        im: f64,
        region: &'static str,
        sigma: f64,
    },
    /// (Q, A) has an unobservable mode on the stability boundary (imaginary axis or unit
    /// circle): the Riccati equation has no stabilising solution.
    #[error(
        "no stabilising LQR solution: the eigenvalue {re:+.6e}{im:+.6e}i of A lies on the {boundary} \
         and Q does not penalise it (PBH test: smallest singular value of [A − λI; Q] is {sigma:.3e}); \
         give that mode a positive weight in Q (e.g. a small weight on a free cart position)"
    )]
    NotDetectableOnBoundary {
        re: f64,
        im: f64,
        boundary: &'static str,
        sigma: f64,
    },
    /// The doubling iteration broke down or did not converge.
    #[error("Riccati solver failed: {reason}")]
    SolverFailed { reason: String },
    /// The solution does not stabilise the closed loop (numerically ill-posed problem).
    #[error(
        "Riccati solution is not stabilising: closed-loop spectral abscissa/radius is {value:e}"
    )]
    NotStabilizing { value: f64 },
}
