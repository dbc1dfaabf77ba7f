//! Affine models ẋ ≈ A x + B u + c fitted to recorded data by least squares.

use crate::linalg::{Matrix, Vector};
use crate::plant::{Bounds, Dims, Plant};

/// A least-squares fit y ≈ W z + c of N rows.
#[derive(Debug, Clone, PartialEq)]
pub struct AffineFit {
    /// W (m × p).
    pub w: Matrix,
    /// c (length m).
    pub c: Vector,
    /// The root-mean-square residual of each output over the rows (units of y).
    pub rms_residual: Vec<f64>,
    /// The fraction of each output's variance the fit explains (R², 1 = exact; NaN for an
    /// output that does not vary).
    pub r_squared: Vec<f64>,
    /// Rows used.
    pub rows: usize,
}

/// Why a fit was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    /// Too few rows for the unknowns.
    #[error("least squares: {rows} rows for {unknowns} unknowns per output (p inputs + 1): need at least as many rows")]
    TooFewRows {
        /// Rows given.
        rows: usize,
        /// p + 1.
        unknowns: usize,
    },
    /// A row has the wrong length or a non-finite value.
    #[error("least squares: row {row}: {reason}")]
    BadRow {
        /// The row (0-based).
        row: usize,
        /// What is wrong.
        reason: String,
    },
}

/// Fits y ≈ W z + c to the rows (zᵢ of length p, yᵢ of length m) by least squares (SVD of the
/// centred design matrix: rank-deficient inputs get the minimum-norm W).
pub fn fit_affine(z: &[Vec<f64>], y: &[Vec<f64>]) -> Result<AffineFit, FitError> {
    let n = z.len();
    let p = z.first().map_or(0, |r| r.len());
    let m = y.first().map_or(0, |r| r.len());
    if n < p + 1 || n != y.len() {
        return Err(FitError::TooFewRows {
            rows: n.min(y.len()),
            unknowns: p + 1,
        });
    }
    for (i, (zi, yi)) in z.iter().zip(y).enumerate() {
        if zi.len() != p || yi.len() != m {
            return Err(FitError::BadRow {
                row: i,
                reason: format!(
                    "{} inputs and {} outputs, expected {p} and {m}",
                    zi.len(),
                    yi.len()
                ),
            });
        }
        if let Some(v) = zi.iter().chain(yi).find(|v| !v.is_finite()) {
            return Err(FitError::BadRow {
                row: i,
                reason: format!("value {v} is not finite"),
            });
        }
    }
    // Centring makes c a mean and keeps the SVD well conditioned.
    let zm = Vector::from_fn(p, |j, _| z.iter().map(|r| r[j]).sum::<f64>() / n as f64);
    let ym = Vector::from_fn(m, |j, _| y.iter().map(|r| r[j]).sum::<f64>() / n as f64);
    let zc = Matrix::from_fn(n, p, |i, j| z[i][j] - zm[j]);
    let yc = Matrix::from_fn(n, m, |i, j| y[i][j] - ym[j]);
    // Scale columns to unit spread so the rank decision is relative.
    let scale = Vector::from_fn(p, |j, _| {
        let s = zc.column(j).norm() / (n as f64).sqrt();
        if s > 0.0 {
            s
        } else {
            1.0
        }
    });
    let zs = Matrix::from_fn(n, p, |i, j| zc[(i, j)] / scale[j]);
    let svd = zs.svd(true, true);
    let eps = 1e-10 * svd.singular_values.max();
    let ws = svd.solve(&yc, eps).expect("U and Vᵀ were computed");
    // ws is p × m: W = (ws ⊘ scale)ᵀ.
    let w = Matrix::from_fn(m, p, |o, j| ws[(j, o)] / scale[j]);
    let c = &ym - &w * &zm;
    let resid = &yc - &zc * w.transpose();
    let rms_residual = (0..m)
        .map(|o| (resid.column(o).norm_squared() / n as f64).sqrt())
        .collect();
    let r_squared = (0..m)
        .map(|o| {
            let tot = yc.column(o).norm_squared();
            if tot > 0.0 {
                1.0 - resid.column(o).norm_squared() / tot
            } else {
                f64::NAN
            }
        })
        .collect();
    Ok(AffineFit {
        w,
        c,
        rms_residual,
        r_squared,
        rows: n,
    })
}

/// ẋ = A x + B u + c (A nx×nx, B nx×nu, c length nx) with names and control bounds.
#[derive(Debug, Clone)]
pub struct AffinePlant {
    a: Matrix,
    b: Matrix,
    c: Vector,
    dims: Dims,
    bounds: Bounds,
}

impl AffinePlant {
    /// From A, B, c, the names and the bounds (sizes must agree: a programming error otherwise).
    pub fn new(a: Matrix, b: Matrix, c: Vector, dims: Dims, bounds: Bounds) -> Self {
        assert!(
            a.nrows() == dims.nx
                && a.ncols() == dims.nx
                && b.nrows() == dims.nx
                && b.ncols() == dims.nu
                && c.len() == dims.nx
                && bounds.len() == dims.nu,
            "AffinePlant sizes"
        );
        Self {
            a,
            b,
            c,
            dims,
            bounds,
        }
    }
    /// A.
    pub fn a(&self) -> &Matrix {
        &self.a
    }
    /// B.
    pub fn b(&self) -> &Matrix {
        &self.b
    }
    /// c.
    pub fn c(&self) -> &Vector {
        &self.c
    }
}

impl Plant for AffinePlant {
    fn dims(&self) -> &Dims {
        &self.dims
    }
    fn control_bounds(&self) -> &Bounds {
        &self.bounds
    }
    fn dynamics(&self, x: &Vector, u: &Vector, xdot: &mut Vector) {
        xdot.copy_from(&self.c);
        xdot.gemv(1.0, &self.a, x, 1.0);
        xdot.gemv(1.0, &self.b, u, 1.0);
    }
    fn jacobians(&self, _x: &Vector, _u: &Vector, fx: &mut Matrix, fu: &mut Matrix) {
        fx.copy_from(&self.a);
        fu.copy_from(&self.b);
    }
    fn control_matrix(&self, _x: &Vector, h: &mut Matrix) {
        h.copy_from(&self.b);
    }
    fn has_constant_jacobians(&self) -> bool {
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fit_recovers_a_known_affine_system_exactly() {
        let w = Matrix::from_row_slice(2, 3, &[1.0, -2.0, 0.5, 0.0, 3.0, -1.0]);
        let c = Vector::from_vec(vec![0.7, -0.2]);
        let z: Vec<Vec<f64>> = (0..40)
            .map(|i| {
                let t = i as f64;
                vec![(0.3 * t).sin(), (0.71 * t).cos() * 2.0, t * 0.05]
            })
            .collect();
        let y: Vec<Vec<f64>> = z
            .iter()
            .map(|zi| {
                let v = &w * Vector::from_vec(zi.clone()) + &c;
                v.as_slice().to_vec()
            })
            .collect();
        let f = fit_affine(&z, &y).unwrap();
        assert!((&f.w - &w).amax() < 1e-12, "{}", f.w);
        assert!((&f.c - &c).amax() < 1e-12);
        assert!(f.rms_residual.iter().all(|r| *r < 1e-12));
        assert!(f.r_squared.iter().all(|r| (r - 1.0).abs() < 1e-12));
    }

    #[test]
    fn a_constant_input_gets_no_weight_and_too_few_rows_are_refused() {
        let z: Vec<Vec<f64>> = (0..10).map(|i| vec![i as f64, 4.0]).collect();
        let y: Vec<Vec<f64>> = z.iter().map(|r| vec![2.0 * r[0] + 1.0]).collect();
        let f = fit_affine(&z, &y).unwrap();
        assert!((f.w[(0, 0)] - 2.0).abs() < 1e-12 && f.w[(0, 1)].abs() < 1e-12);
        assert!((f.c[0] - 1.0).abs() < 1e-11);
        assert!(matches!(
            fit_affine(&z[..2], &y[..2]),
            Err(FitError::TooFewRows {
                rows: 2,
                unknowns: 3
            })
        ));
    }
}
