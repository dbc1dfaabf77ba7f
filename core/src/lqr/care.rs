//! Continuous-time algebraic Riccati equation (CARE), by a Cayley transform to a symplectic
//! pencil and structure-preserving doubling (SDA-1 of Chu, Fan & Lin, LAA 396, 2005).

use nalgebra::Complex;

use crate::linalg::{symmetrize, Matrix};

use super::error::LqrError;
use super::sda::{doubling, explain_failure, g_matrix, validate, RiccatiSolution};
use super::stabilizability::Region;

/// Solves AᵀP + PA − PBR⁻¹BᵀP + Q = 0 for the stabilising P and returns P and K = R⁻¹BᵀP.
///
/// A is n×n, B n×m, Q n×n symmetric positive semidefinite, R m×m symmetric positive definite.
/// Errors name the offending input: wrong shapes, non-finite entries, Q not PSD, R not PD,
/// (A, B) not stabilisable, or a mode on the imaginary axis that Q does not see.
pub fn solve_care(
    a: &Matrix,
    b: &Matrix,
    q: &Matrix,
    r: &Matrix,
) -> Result<RiccatiSolution, LqrError> {
    validate(a, b, q, r, Region::Continuous)?;
    solve_validated(a, b, q, r).map_err(|e| explain_failure(a, b, Region::Continuous, e))
}

fn solve_validated(
    a: &Matrix,
    b: &Matrix,
    q: &Matrix,
    r: &Matrix,
) -> Result<RiccatiSolution, LqrError> {
    let n = a.nrows();
    let g = g_matrix(b, r);
    let id = Matrix::identity(n, n);

    // Cayley shift γ > 0: the scale of the problem. A few candidates guard against a γ that
    // happens to sit near an eigenvalue of A (A − γI singular) or makes W ill-conditioned.
    let scale = a.norm().max((g.norm() * q.norm()).sqrt()).max(1e-6);
    let mut last_err = None;
    for factor in [1.0, 2.7, 0.37, 7.3, 0.13] {
        let gamma = scale * factor;
        match cayley_sda(a, &g, q, gamma, &id) {
            Ok((mut p, iterations)) => {
                symmetrize(&mut p);
                let sol = finish(a, b, r, &g, q, p, iterations);
                match sol {
                    Ok(s) if s.residual < 1e-8 => return Ok(s),
                    Ok(s) => {
                        last_err = Some(LqrError::SolverFailed {
                            reason: format!("relative residual {:.3e} too large", s.residual),
                        })
                    }
                    Err(e) => last_err = Some(e),
                }
            }
            Err(e) => last_err = Some(e),
        }
    }
    Err(last_err.expect("at least one candidate tried"))
}

/// SSF of the Cayley-transformed Hamiltonian with A₋ = A − γI, W = A₋ᵀ + Q A₋⁻¹ G:
/// A₀ = I + 2γ W⁻ᵀ, G₀ = 2γ W⁻ᵀ G A₋⁻ᵀ, H₀ = 2γ W⁻¹ Q A₋⁻¹; then doubling.
fn cayley_sda(
    a: &Matrix,
    g: &Matrix,
    q: &Matrix,
    gamma: f64,
    id: &Matrix,
) -> Result<(Matrix, usize), LqrError> {
    let singular = |what: &str| LqrError::SolverFailed {
        reason: format!("{what} is singular for the Cayley shift γ = {gamma:e}"),
    };
    let a_minus = a - id * gamma;
    let a_minus_inv = a_minus
        .clone()
        .try_inverse()
        .ok_or_else(|| singular("A − γI"))?;
    let w = a_minus.transpose() + q * &a_minus_inv * g;
    let w_inv = w
        .try_inverse()
        .ok_or_else(|| singular("W = (A − γI)ᵀ + Q(A − γI)⁻¹G"))?;
    let w_inv_t = w_inv.transpose();
    let a0 = id + &w_inv_t * (2.0 * gamma);
    let mut g0 = &w_inv_t * g * a_minus_inv.transpose() * (2.0 * gamma);
    let mut h0 = &w_inv * q * &a_minus_inv * (2.0 * gamma);
    symmetrize(&mut g0);
    symmetrize(&mut h0);
    doubling(a0, g0, h0)
}

fn finish(
    a: &Matrix,
    b: &Matrix,
    r: &Matrix,
    g: &Matrix,
    q: &Matrix,
    p: Matrix,
    iterations: usize,
) -> Result<RiccatiSolution, LqrError> {
    let chol = r.clone().cholesky().expect("R checked positive definite");
    let k = chol.solve(&(b.transpose() * &p));
    let res = a.transpose() * &p + &p * a - &p * g * &p + q;
    let denom = q.norm() + 2.0 * a.norm() * p.norm() + g.norm() * p.norm() * p.norm();
    let residual = res.norm() / denom.max(f64::MIN_POSITIVE);
    // NaN (not known) when the closed loop's eigenvalues do not converge: refused below.
    let closed_loop = crate::linalg::bounded_eigenvalues(&(a - b * &k)).map_or(f64::NAN, |l| {
        l.iter()
            .map(|l: &Complex<f64>| l.re)
            .fold(f64::NEG_INFINITY, f64::max)
    });
    if closed_loop >= 0.0 || !closed_loop.is_finite() {
        return Err(LqrError::NotStabilizing { value: closed_loop });
    }
    Ok(RiccatiSolution {
        p,
        k,
        iterations,
        residual,
        closed_loop,
    })
}
