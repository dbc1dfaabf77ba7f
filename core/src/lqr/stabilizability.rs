//! Popov–Belevitch–Hautus (PBH) tests for stabilisability of (A, B) and detectability of (Q, A)
//! on the stability boundary.

use nalgebra::{Complex, DMatrix};

use crate::linalg::Matrix;

/// Which half of the spectrum is "stable".
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Region {
    /// Continuous time: Re λ < 0 is stable.
    Continuous,
    /// Discrete time: |λ| < 1 is stable.
    Discrete,
}

impl Region {
    /// Signed distance of λ from the stability boundary (negative = stable).
    fn margin(self, l: Complex<f64>) -> f64 {
        match self {
            Region::Continuous => l.re,
            Region::Discrete => l.norm() - 1.0,
        }
    }
}

/// Relative tolerance of the PBH rank decisions and of "on the boundary".
const PBH_RTOL: f64 = 1e-9;

/// Smallest singular value of [A − λI, M] (`side_by_side`) or [A − λI; M] (stacked).
fn pbh_sigma(a: &Matrix, m: &Matrix, l: Complex<f64>, side_by_side: bool) -> f64 {
    let n = a.nrows();
    let k = if side_by_side { m.ncols() } else { m.nrows() };
    let (rows, cols) = if side_by_side { (n, n + k) } else { (n + k, n) };
    let mut c = DMatrix::<Complex<f64>>::zeros(rows, cols);
    for i in 0..n {
        for j in 0..n {
            c[(i, j)] = Complex::new(a[(i, j)], 0.0);
        }
        c[(i, i)] -= l;
    }
    for i in 0..n {
        for j in 0..k {
            if side_by_side {
                c[(i, n + j)] = Complex::new(m[(i, j)], 0.0);
            } else {
                c[(n + j, i)] = Complex::new(m[(j, i)], 0.0);
            }
        }
    }
    // For a wide matrix the rank deficiency shows in the n-th singular value of C Cᴴ's square
    // root; SVD of the tall orientation gives exactly min(rows, cols) = n values either way.
    let sv = if rows < cols {
        c.adjoint().svd(false, false).singular_values
    } else {
        c.svd(false, false).singular_values
    };
    sv.min()
}

/// An eigenvalue of A outside the stable region (or on its boundary) that B cannot move, with
/// the PBH singular value that shows it: `Some((λ, σ))`, or `None` when (A, B) is stabilisable
/// (or A's eigenvalues do not converge: nothing can be said).
pub fn uncontrollable_mode(a: &Matrix, b: &Matrix, region: Region) -> Option<(Complex<f64>, f64)> {
    let eigenvalues = crate::linalg::bounded_eigenvalues(a)?;
    uncontrollable_among(a, b, region, eigenvalues.as_slice())
}

/// [`uncontrollable_mode`] over given eigenvalues of A.
pub(crate) fn uncontrollable_among(
    a: &Matrix,
    b: &Matrix,
    region: Region,
    eigenvalues: &[Complex<f64>],
) -> Option<(Complex<f64>, f64)> {
    let scale = a.amax().max(b.amax()).max(1.0);
    for l in eigenvalues {
        if region.margin(*l) >= -PBH_RTOL * scale {
            let sigma = pbh_sigma(a, b, *l, true);
            if sigma <= PBH_RTOL * scale.max(1.0) * 1e3 {
                return Some((*l, sigma));
            }
        }
    }
    None
}

/// An eigenvalue of A on the stability boundary that Q does not observe (rank [A − λI; Q] < n):
/// `Some((λ, σ))`, or `None`. Such a mode puts an eigenvalue of the Hamiltonian (or symplectic
/// pencil) on the boundary, and the Riccati equation has no stabilising solution.
/// (`None` also when A's eigenvalues do not converge.)
pub fn unobservable_mode(a: &Matrix, q: &Matrix, region: Region) -> Option<(Complex<f64>, f64)> {
    let eigenvalues = crate::linalg::bounded_eigenvalues(a)?;
    unobservable_among(a, q, region, eigenvalues.as_slice())
}

/// [`unobservable_mode`] over given eigenvalues of A.
pub(crate) fn unobservable_among(
    a: &Matrix,
    q: &Matrix,
    region: Region,
    eigenvalues: &[Complex<f64>],
) -> Option<(Complex<f64>, f64)> {
    let scale = a.amax().max(q.amax()).max(1.0);
    for l in eigenvalues {
        if region.margin(*l).abs() <= 1e-7 * scale {
            // Tight: this check runs before solving and must not refuse a tiny but positive
            // weight (1e-6 on a free cart position is a legitimate design); rounding-level only.
            let sigma = pbh_sigma(a, q, *l, false);
            if sigma <= 1e-12 * scale {
                return Some((*l, sigma));
            }
        }
    }
    None
}

pub(crate) fn describe(region: Region, l: Complex<f64>) -> &'static str {
    let m = region.margin(l);
    match (region, m.abs() <= 1e-7) {
        (Region::Continuous, true) => "on the imaginary axis",
        (Region::Continuous, false) => "unstable (Re λ > 0)",
        (Region::Discrete, true) => "on the unit circle",
        (Region::Discrete, false) => "unstable (|λ| > 1)",
    }
}

pub(crate) fn boundary_name(region: Region) -> &'static str {
    match region {
        Region::Continuous => "imaginary axis",
        Region::Discrete => "unit circle",
    }
}
