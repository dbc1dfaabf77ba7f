//! Vector and matrix aliases and the input checks every numerical entry point shares.

use nalgebra::{Complex, DMatrix, DVector, SymmetricEigen};

/// A column vector of `f64` (length given by the context: nx, nu, …).
pub type Vector = DVector<f64>;
/// A dense `f64` matrix; `m[(i, j)]` is row i, column j.
pub type Matrix = DMatrix<f64>;

/// Why a matrix given by a user was refused. `name` is the caller's name for it (`"Q"`, `"A"`, …).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MatrixError {
    /// The matrix has the wrong number of rows or columns.
    #[error("{name}: expected a {expected_rows}×{expected_cols} matrix, got {rows}×{cols}")]
    Shape {
        name: String,
        expected_rows: usize,
        expected_cols: usize,
        rows: usize,
        cols: usize,
    },
    /// The matrix must be square and is not.
    #[error("{name}: expected a square matrix, got {rows}×{cols}")]
    NotSquare {
        name: String,
        rows: usize,
        cols: usize,
    },
    /// An entry is NaN or infinite.
    #[error("{name}[{row},{col}] is {value}: every entry must be finite")]
    NonFinite {
        name: String,
        row: usize,
        col: usize,
        value: f64,
    },
    /// The matrix must be symmetric and is not (beyond a relative tolerance of 1e-10).
    #[error(
        "{name} is not symmetric: {name}[{row},{col}] = {a:e} but {name}[{col},{row}] = {b:e}"
    )]
    NotSymmetric {
        name: String,
        row: usize,
        col: usize,
        a: f64,
        b: f64,
    },
    /// The matrix must be positive semidefinite and has a negative eigenvalue.
    #[error("{name} is not positive semidefinite: its smallest eigenvalue is {min_eigenvalue:e}")]
    NotPositiveSemidefinite { name: String, min_eigenvalue: f64 },
    /// The matrix must be positive definite and is not.
    #[error("{name} is not positive definite: its smallest eigenvalue is {min_eigenvalue:e}")]
    NotPositiveDefinite { name: String, min_eigenvalue: f64 },
}

/// Relative tolerance for symmetry and for "zero" eigenvalues in the checks below.
pub const SYMMETRY_RTOL: f64 = 1e-10;

/// Checks that `m` is `rows`×`cols`.
pub fn check_shape(name: &str, m: &Matrix, rows: usize, cols: usize) -> Result<(), MatrixError> {
    if m.nrows() != rows || m.ncols() != cols {
        return Err(MatrixError::Shape {
            name: name.into(),
            expected_rows: rows,
            expected_cols: cols,
            rows: m.nrows(),
            cols: m.ncols(),
        });
    }
    Ok(())
}

/// Checks that `m` is square.
pub fn check_square(name: &str, m: &Matrix) -> Result<(), MatrixError> {
    if m.nrows() != m.ncols() {
        return Err(MatrixError::NotSquare {
            name: name.into(),
            rows: m.nrows(),
            cols: m.ncols(),
        });
    }
    Ok(())
}

/// Checks that every entry of `m` is finite.
pub fn check_finite(name: &str, m: &Matrix) -> Result<(), MatrixError> {
    for j in 0..m.ncols() {
        for i in 0..m.nrows() {
            let v = m[(i, j)];
            if !v.is_finite() {
                return Err(MatrixError::NonFinite {
                    name: name.into(),
                    row: i,
                    col: j,
                    value: v,
                });
            }
        }
    }
    Ok(())
}

/// Checks that a square `m` is symmetric to a relative tolerance of [`SYMMETRY_RTOL`].
pub fn check_symmetric(name: &str, m: &Matrix) -> Result<(), MatrixError> {
    check_square(name, m)?;
    let scale = m.amax().max(f64::MIN_POSITIVE);
    for i in 0..m.nrows() {
        for j in (i + 1)..m.ncols() {
            if (m[(i, j)] - m[(j, i)]).abs() > SYMMETRY_RTOL * scale {
                return Err(MatrixError::NotSymmetric {
                    name: name.into(),
                    row: i,
                    col: j,
                    a: m[(i, j)],
                    b: m[(j, i)],
                });
            }
        }
    }
    Ok(())
}

/// Smallest eigenvalue of a symmetric matrix (of its symmetric part, to be exact).
pub fn min_symmetric_eigenvalue(m: &Matrix) -> f64 {
    if m.nrows() == 0 {
        return f64::INFINITY;
    }
    let s = (m + m.transpose()) * 0.5;
    SymmetricEigen::new(s).eigenvalues.min()
}

/// Checks that `m` is finite, symmetric and positive semidefinite (eigenvalues ≥ −1e-10·‖m‖).
pub fn check_psd(name: &str, m: &Matrix) -> Result<(), MatrixError> {
    check_finite(name, m)?;
    check_symmetric(name, m)?;
    let min = min_symmetric_eigenvalue(m);
    if min < -SYMMETRY_RTOL * m.amax().max(1.0) {
        return Err(MatrixError::NotPositiveSemidefinite {
            name: name.into(),
            min_eigenvalue: min,
        });
    }
    Ok(())
}

/// Checks that `m` is finite, symmetric and positive definite (its Cholesky factor exists and
/// the smallest eigenvalue exceeds 1e-14·‖m‖).
pub fn check_pd(name: &str, m: &Matrix) -> Result<(), MatrixError> {
    check_finite(name, m)?;
    check_symmetric(name, m)?;
    let min = min_symmetric_eigenvalue(m);
    if min <= 1e-14 * m.amax() || m.clone().cholesky().is_none() {
        return Err(MatrixError::NotPositiveDefinite {
            name: name.into(),
            min_eigenvalue: min,
        });
    }
    Ok(())
}

/// `(m + mᵀ)/2`, in place.
pub fn symmetrize(m: &mut Matrix) {
    let n = m.nrows();
    for i in 0..n {
        for j in (i + 1)..n {
            let v = 0.5 * (m[(i, j)] + m[(j, i)]);
            m[(i, j)] = v;
            m[(j, i)] = v;
        }
    }
}

/// Builds a diagonal matrix from its diagonal.
pub fn diag(d: &[f64]) -> Matrix {
    Matrix::from_diagonal(&DVector::from_row_slice(d))
}

/// The eigenvalues of a square A, or `None` when its Schur decomposition does not converge
/// within 1000·n QR iterations. nalgebra's own `complex_eigenvalues` iterates without a bound
/// and never returned on one real Jacobian (the quadrotor at its exact hover, found by the
/// mutation property test), so every eigenvalue the crate computes of a user's model goes
/// through this.
pub fn bounded_eigenvalues(a: &Matrix) -> Option<DVector<Complex<f64>>> {
    let n = a.nrows();
    nalgebra::linalg::Schur::try_new(a.clone(), f64::EPSILON, 1000 * n.max(1))
        .map(|schur| schur.complex_eigenvalues())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounded_eigenvalues_are_those_of_the_closed_form() {
        // Block diagonal: a rotation-and-growth block with eigenvalues 0.5 ± 2i, and 3, −1.
        let mut a = Matrix::zeros(4, 4);
        a[(0, 0)] = 0.5;
        a[(0, 1)] = -2.0;
        a[(1, 0)] = 2.0;
        a[(1, 1)] = 0.5;
        a[(2, 2)] = 3.0;
        a[(3, 3)] = -1.0;
        // A similarity transform mixes the blocks (the same eigenvalues).
        let t = Matrix::from_fn(4, 4, |i, j| {
            if i == j {
                2.0
            } else {
                0.1 * (i + 2 * j) as f64
            }
        });
        let m = &t * a * t.clone().try_inverse().unwrap();
        let mut got: Vec<(f64, f64)> = bounded_eigenvalues(&m)
            .unwrap()
            .iter()
            .map(|l| (l.re, l.im))
            .collect();
        got.sort_by(|x, y| x.partial_cmp(y).unwrap());
        let want = [(-1.0, 0.0), (0.5, -2.0), (0.5, 2.0), (3.0, 0.0)];
        for ((re, im), (wr, wi)) in got.iter().zip(want) {
            assert!(
                (re - wr).abs() < 1e-10 && (im - wi).abs() < 1e-10,
                "{got:?}"
            );
        }
        assert!((crate::lqr::max_real_part(&m) - 3.0).abs() < 1e-10);
    }
}
