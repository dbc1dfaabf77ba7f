//! The inverse of a small symmetric positive-definite matrix by Cholesky, into preallocated
//! storage (the joint-space M⁻¹ of the ABA derivatives: Pinocchio's `Minv`).

use nalgebra::DMatrix;

/// M⁻¹ into `inv` (n×n) for M SPD (n×n; only its lower triangle is read), with `l` (≥ n²) as
/// scratch for the Cholesky factor (row-major lower triangle). False, `inv` unspecified, when a
/// pivot is not positive and finite (M not positive definite).
pub fn spd_inverse(m: &DMatrix<f64>, l: &mut [f64], inv: &mut DMatrix<f64>) -> bool {
    let n = m.nrows();
    let l = &mut l[..n * n];
    // M = L Lᵀ, row by row.
    for i in 0..n {
        for j in 0..=i {
            let (ri, rj) = (i * n, j * n);
            let mut s = m[(i, j)];
            for k in 0..j {
                s -= l[ri + k] * l[rj + k];
            }
            if i == j {
                if !(s > 0.0 && s.is_finite()) {
                    return false;
                }
                l[ri + i] = s.sqrt();
            } else {
                l[ri + j] = s / l[rj + j];
            }
        }
    }
    // Column c of M⁻¹: L y = e_c (y_i = 0 for i < c), then Lᵀ x = y.
    let out = inv.as_mut_slice();
    for c in 0..n {
        let x = &mut out[c * n..(c + 1) * n];
        x[..c].fill(0.0);
        for i in c..n {
            let mut s = if i == c { 1.0 } else { 0.0 };
            for k in c..i {
                s -= l[i * n + k] * x[k];
            }
            x[i] = s / l[i * n + i];
        }
        for i in (0..n).rev() {
            let mut s = x[i];
            for k in i + 1..n {
                s -= l[k * n + i] * x[k];
            }
            x[i] = s / l[i * n + i];
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_inverse_times_the_matrix_is_the_identity_and_indefinite_is_refused() {
        for n in 1..12 {
            let a = DMatrix::from_fn(n, n, |i, j| ((i * 7 + j * 3) as f64 * 0.37).sin());
            let m = &a * a.transpose() + DMatrix::identity(n, n) * 0.1;
            let mut l = vec![0.0; n * n];
            let mut inv = DMatrix::zeros(n, n);
            assert!(spd_inverse(&m, &mut l, &mut inv));
            let err = (&m * &inv - DMatrix::identity(n, n)).amax();
            assert!(err < 1e-10, "n = {n}: |M M⁻¹ − 1| = {err}");
            let reference = m.clone().try_inverse().unwrap();
            assert!((&inv - &reference).amax() < 1e-9 * reference.amax());
            let mut bad = m.clone();
            bad[(n - 1, n - 1)] = -1.0;
            assert!(
                !spd_inverse(&bad, &mut l, &mut inv),
                "n = {n}: indefinite accepted"
            );
        }
    }
}
