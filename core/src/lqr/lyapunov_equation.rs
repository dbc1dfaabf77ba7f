//! The continuous Lyapunov equation AᵀP + PA = −Q, solved exactly through its Kronecker form.

use crate::linalg::Matrix;

/// Why AᵀP + PA = −Q has no positive definite solution P.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LyapunovEquationError {
    /// A or Q is not square of the same size, or has a non-finite entry.
    #[error("Lyapunov equation: {0}")]
    Shape(String),
    /// The equation is singular (A has eigenvalues λᵢ + λⱼ = 0) or its solution is not positive
    /// definite: A is not Hurwitz, so no quadratic Lyapunov function certifies ẋ = Ax.
    #[error(
        "A is not Hurwitz: the solution P of AᵀP + PA = −Q is {reason} (largest real part of \
         an eigenvalue of A: {max_real_part:+.4e})"
    )]
    NotStable {
        /// What went wrong.
        reason: &'static str,
        /// max Re λ(A) \[1/s\].
        max_real_part: f64,
    },
}

/// Largest real part of an eigenvalue of a square A \[1/s for a continuous-time A\]; NaN (not
/// known) when the eigenvalues do not converge ([`crate::linalg::bounded_eigenvalues`]).
pub fn max_real_part(a: &Matrix) -> f64 {
    crate::linalg::bounded_eigenvalues(a).map_or(f64::NAN, |l| {
        l.iter().map(|l| l.re).fold(f64::NEG_INFINITY, f64::max)
    })
}

/// P (n×n, symmetric positive definite) with AᵀP + PA = −Q, for A (n×n) Hurwitz and Q (n×n)
/// symmetric positive definite. The n²×n² Kronecker system (I⊗Aᵀ + Aᵀ⊗I) vec P = −vec Q is
/// solved by LU — exact up to rounding, O(n⁶): meant for n ≲ 40 (n = 18: 324 unknowns, ~1 ms).
pub fn solve_continuous_lyapunov(a: &Matrix, q: &Matrix) -> Result<Matrix, LyapunovEquationError> {
    let n = a.nrows();
    if a.ncols() != n || q.nrows() != n || q.ncols() != n {
        return Err(LyapunovEquationError::Shape(format!(
            "A is {}×{} and Q {}×{}: expected both n×n",
            a.nrows(),
            a.ncols(),
            q.nrows(),
            q.ncols()
        )));
    }
    if a.iter().chain(q.iter()).any(|v| !v.is_finite()) {
        return Err(LyapunovEquationError::Shape(
            "A or Q has a non-finite entry".into(),
        ));
    }
    // vec is column-major: P[(i, j)] ↦ i + n j. (AᵀP)[(i, j)] = Σₖ A[(k, i)] P[(k, j)] and
    // (PA)[(i, j)] = Σₖ P[(i, k)] A[(k, j)].
    let nn = n * n;
    let mut k = Matrix::zeros(nn, nn);
    for j in 0..n {
        for i in 0..n {
            let row = i + n * j;
            for kk in 0..n {
                k[(row, kk + n * j)] += a[(kk, i)];
                k[(row, i + n * kk)] += a[(kk, j)];
            }
        }
    }
    let rhs = crate::linalg::Vector::from_iterator(nn, q.iter().map(|v| -v));
    let stability = || max_real_part(a);
    let Some(sol) = k.lu().solve(&rhs) else {
        return Err(LyapunovEquationError::NotStable {
            reason: "not unique (the equation is singular)",
            max_real_part: stability(),
        });
    };
    let p = Matrix::from_column_slice(n, n, sol.as_slice());
    let p = (&p + p.transpose()) * 0.5;
    if p.iter().any(|v| !v.is_finite()) || p.clone().cholesky().is_none() {
        return Err(LyapunovEquationError::NotStable {
            reason: "not positive definite",
            max_real_part: stability(),
        });
    }
    Ok(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_solution_satisfies_the_equation_for_a_random_hurwitz_matrix() {
        let n = 7;
        let mut s = 12345u64;
        let mut r = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        };
        let m = Matrix::from_fn(n, n, |_, _| r());
        // Shift the spectrum left of the imaginary axis.
        let shift = max_real_part(&m) + 0.5;
        let a = &m - Matrix::identity(n, n) * shift;
        let b = Matrix::from_fn(n, n, |_, _| r());
        let q = &b * b.transpose() + Matrix::identity(n, n);
        let p = solve_continuous_lyapunov(&a, &q).unwrap();
        let res = a.transpose() * &p + &p * &a + &q;
        assert!(res.amax() < 1e-10 * q.amax(), "residual {}", res.amax());
    }

    #[test]
    fn the_scalar_case_is_the_closed_form() {
        // 2ap = −q ⇒ p = −q / (2a)
        let p = solve_continuous_lyapunov(
            &Matrix::from_element(1, 1, -3.0),
            &Matrix::from_element(1, 1, 2.0),
        )
        .unwrap();
        assert!((p[(0, 0)] - 1.0 / 3.0).abs() < 1e-15);
    }

    #[test]
    fn an_unstable_matrix_is_refused_with_its_eigenvalue() {
        let a = Matrix::from_row_slice(2, 2, &[0.5, 1.0, 0.0, -1.0]);
        let e = solve_continuous_lyapunov(&a, &Matrix::identity(2, 2)).unwrap_err();
        match e {
            LyapunovEquationError::NotStable { max_real_part, .. } => {
                assert!((max_real_part - 0.5).abs() < 1e-12)
            }
            other => panic!("{other}"),
        }
    }
}
