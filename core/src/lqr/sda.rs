//! The structure-preserving doubling algorithm (SDA) shared by the CARE and DARE solvers, and the
//! input checks both need.
//!
//! For a symplectic pencil in standard form (A₀, G₀, H₀) with G₀, H₀ symmetric, the iteration
//!
//!   Wₖ = I + GₖHₖ,
//!   Aₖ₊₁ = Aₖ Wₖ⁻¹ Aₖ,   Gₖ₊₁ = Gₖ + Aₖ Wₖ⁻¹ Gₖ Aₖᵀ,   Hₖ₊₁ = Hₖ + Aₖᵀ Hₖ Wₖ⁻¹ Aₖ
//!
//! converges quadratically, Hₖ → X, to the stabilising solution of X = H₀ + A₀ᵀ X (I + G₀X)⁻¹ A₀
//! (Chu, Fan, Lin & Wang, "Structure-preserving algorithms for periodic discrete-time algebraic
//! Riccati equations", 2004; Chu, Fan & Lin, LAA 396, 2005 for the continuous case). It only
//! inverts n×n matrices, which makes it both fast and robust for the n ≤ 30 we need.

use crate::linalg::{
    check_finite, check_pd, check_psd, check_shape, check_square, symmetrize, Matrix, MatrixError,
};

use super::error::LqrError;
use super::stabilizability::{
    boundary_name, describe, uncontrollable_among, unobservable_among, Region,
};

/// The solution of an LQR Riccati equation.
#[derive(Debug, Clone)]
pub struct RiccatiSolution {
    /// The stabilising solution P (n×n, symmetric positive semidefinite). Cost-to-go xᵀPx.
    pub p: Matrix,
    /// The optimal gain K (m×n): u = −K x.
    pub k: Matrix,
    /// Doubling iterations used.
    pub iterations: usize,
    /// Relative residual of the Riccati equation at P (dimensionless; ≈ 1e-15 when well posed).
    pub residual: f64,
    /// Closed-loop spectral abscissa max Re λ(A − BK) (continuous) or spectral radius
    /// max |λ(A − BK)| (discrete). Stable: < 0, resp. < 1.
    pub closed_loop: f64,
}

/// Checks shapes, finiteness, Q ⪰ 0, R ≻ 0 and the PBH conditions; returns (n, m).
pub(crate) fn validate(
    a: &Matrix,
    b: &Matrix,
    q: &Matrix,
    r: &Matrix,
    region: Region,
) -> Result<(usize, usize), LqrError> {
    check_square("A", a)?;
    let n = a.nrows();
    let m = b.ncols();
    if n == 0 {
        return Err(MatrixError::Shape {
            name: "A".into(),
            expected_rows: 1,
            expected_cols: 1,
            rows: 0,
            cols: 0,
        }
        .into());
    }
    check_shape("B", b, n, m)?;
    if m == 0 {
        return Err(MatrixError::Shape {
            name: "B".into(),
            expected_rows: n,
            expected_cols: 1,
            rows: n,
            cols: 0,
        }
        .into());
    }
    check_shape("Q", q, n, n)?;
    check_shape("R", r, m, m)?;
    check_finite("A", a)?;
    check_finite("B", b)?;
    check_psd("Q", q)?;
    check_pd("R", r)?;
    // A mode on the stability boundary that Q does not see leaves the Hamiltonian (symplectic
    // pencil) with a boundary eigenvalue: no stabilising solution, although a solver may still
    // return a marginal one. Checked up front (one eigen-decomposition of A; an SVD only for
    // boundary eigenvalues). Stabilisability is diagnosed by [`explain_failure`] instead: a
    // stabilising solution is its own certificate, so the PBH SVDs run only when solving fails.
    // Eigenvalues that do not converge skip the check: the solver and its closed-loop test
    // still decide.
    let eigenvalues = crate::linalg::bounded_eigenvalues(a).unwrap_or_default();
    if let Some((l, sigma)) = unobservable_among(a, q, region, eigenvalues.as_slice()) {
        return Err(LqrError::NotDetectableOnBoundary {
            re: l.re,
            im: l.im,
            boundary: boundary_name(region),
            sigma,
        });
    }
    Ok((n, m))
}

/// Turns a solver failure into the PBH reason when (A, B) is not stabilisable; otherwise keeps it.
pub(crate) fn explain_failure(a: &Matrix, b: &Matrix, region: Region, err: LqrError) -> LqrError {
    let Some(eigenvalues) = crate::linalg::bounded_eigenvalues(a) else {
        return err;
    };
    match uncontrollable_among(a, b, region, eigenvalues.as_slice()) {
        Some((l, sigma)) => LqrError::NotStabilizable {
            re: l.re,
            im: l.im,
            region: describe(region, l),
            sigma,
        },
        None => err,
    }
}

/// G = B R⁻¹ Bᵀ (n×n), R already known to be positive definite.
pub(crate) fn g_matrix(b: &Matrix, r: &Matrix) -> Matrix {
    let chol = r.clone().cholesky().expect("R checked positive definite");
    let rinv_bt = chol.solve(&b.transpose());
    let mut g = b * rinv_bt;
    symmetrize(&mut g);
    g
}

/// Maximum doubling iterations; quadratic convergence needs ~log₂(digits / log(1/ρ)) of them.
const MAX_ITERATIONS: usize = 100;

/// Runs the doubling iteration from (A₀, G₀, H₀); returns (X, iterations).
pub(crate) fn doubling(
    mut a: Matrix,
    mut g: Matrix,
    mut h: Matrix,
) -> Result<(Matrix, usize), LqrError> {
    let n = a.nrows();
    let mut prev_diff = f64::INFINITY;
    for k in 1..=MAX_ITERATIONS {
        let mut w = Matrix::identity(n, n);
        w.gemm(1.0, &g, &h, 1.0);
        let lu = w.lu();
        let wa = lu.solve(&a).ok_or_else(|| LqrError::SolverFailed {
            reason: format!("I + G·H became singular at doubling iteration {k}"),
        })?;
        let wg = lu.solve(&g).expect("same LU factor as the solve above");
        let at = a.transpose();
        let mut g_next = &g + &a * wg * &at;
        let mut h_next = &h + at * &h * &wa;
        let a_next = &a * wa;
        symmetrize(&mut g_next);
        symmetrize(&mut h_next);
        if !h_next.iter().all(|v| v.is_finite()) || !a_next.iter().all(|v| v.is_finite()) {
            return Err(LqrError::SolverFailed {
                reason: format!("non-finite values at doubling iteration {k}"),
            });
        }
        let diff = (&h_next - &h).norm() / h_next.norm().max(f64::MIN_POSITIVE);
        a = a_next;
        g = g_next;
        h = h_next;
        // Converged, or at round-off level and no longer improving.
        if diff <= 1e-15 || (diff <= 1e-11 && diff >= prev_diff) || a.norm() <= 1e-300 {
            return Ok((h, k));
        }
        prev_diff = diff;
    }
    Err(LqrError::SolverFailed {
        reason: format!("doubling did not converge in {MAX_ITERATIONS} iterations"),
    })
}
