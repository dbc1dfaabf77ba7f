//! Discrete-time algebraic Riccati equation (DARE), by structure-preserving doubling.

use nalgebra::Complex;

use crate::linalg::{symmetrize, Matrix};

use super::error::LqrError;
use super::sda::{doubling, explain_failure, g_matrix, validate, RiccatiSolution};
use super::stabilizability::Region;

/// Solves P = AᵀPA − AᵀPB(R + BᵀPB)⁻¹BᵀPA + Q for the stabilising P and returns P and
/// K = (R + BᵀPB)⁻¹BᵀPA (u = −Kx for x⁺ = Ax + Bu).
///
/// A is n×n, B n×m, Q n×n symmetric positive semidefinite, R m×m symmetric positive definite.
/// Errors as [`super::solve_care`], with the unit circle in place of the imaginary axis.
pub fn solve_dare(
    a: &Matrix,
    b: &Matrix,
    q: &Matrix,
    r: &Matrix,
) -> Result<RiccatiSolution, LqrError> {
    validate(a, b, q, r, Region::Discrete)?;
    solve_validated(a, b, q, r).map_err(|e| explain_failure(a, b, Region::Discrete, e))
}

fn solve_validated(
    a: &Matrix,
    b: &Matrix,
    q: &Matrix,
    r: &Matrix,
) -> Result<RiccatiSolution, LqrError> {
    let g = g_matrix(b, r);
    // The DARE is already in standard symplectic form: X = Q + Aᵀ X (I + G X)⁻¹ A.
    let (mut p, iterations) = doubling(a.clone(), g, q.clone())?;
    symmetrize(&mut p);
    let s = r + b.transpose() * &p * b;
    let bt_p_a = b.transpose() * &p * a;
    let k = s
        .clone()
        .cholesky()
        .ok_or_else(|| LqrError::SolverFailed {
            reason: "R + BᵀPB is not positive definite".into(),
        })?
        .solve(&bt_p_a);
    let res = a.transpose() * &p * a - &p - bt_p_a.transpose() * &k + q;
    let denom = q.norm() + p.norm() * (1.0 + a.norm() * a.norm());
    let residual = res.norm() / denom.max(f64::MIN_POSITIVE);
    // NaN (not known) when the closed loop's eigenvalues do not converge: refused below.
    let closed_loop = crate::linalg::bounded_eigenvalues(&(a - b * &k)).map_or(f64::NAN, |l| {
        l.iter()
            .map(|l: &Complex<f64>| l.norm())
            .fold(0.0, f64::max)
    });
    if closed_loop >= 1.0 || !closed_loop.is_finite() {
        return Err(LqrError::NotStabilizing { value: closed_loop });
    }
    if residual > 1e-8 {
        return Err(LqrError::SolverFailed {
            reason: format!("relative residual {residual:.3e} too large"),
        });
    }
    Ok(RiccatiSolution {
        p,
        k,
        iterations,
        residual,
        closed_loop,
    })
}
