//! Triangular solves and the rank-one Cholesky update on the leading m×m block of a
//! preallocated lower-triangular factor (column-major), the kernels of the sparse GP.

use crate::linalg::{Matrix, Vector};

/// Solves L y = x in place for the leading m×m block of the lower-triangular `l`.
pub(crate) fn forward(l: &Matrix, m: usize, x: &mut Vector) {
    let rows = l.nrows();
    let x = &mut x.as_mut_slice()[..m];
    for c in 0..m {
        let xc = x[c] / l[(c, c)];
        x[c] = xc;
        let col = &l.as_slice()[c * rows + c + 1..c * rows + m];
        for (xr, lv) in x[c + 1..].iter_mut().zip(col) {
            *xr -= lv * xc;
        }
    }
}

/// Solves L Y = B in place for every column of `b` (m rows), blocked: a small triangular solve
/// per block of 16 rows, then one gemm that removes the block from the rows below (most of
/// the flops in the gemm).
pub(crate) fn forward_columns(l: &Matrix, m: usize, b: &mut Matrix) {
    const BLOCK: usize = 16;
    let rows = b.nrows();
    let n = b.ncols();
    let mut k0 = 0;
    while k0 < m {
        let k1 = (k0 + BLOCK).min(m);
        // The diagonal block, four right-hand sides at a time (the loads of L shared).
        let data = b.as_mut_slice();
        let mut j = 0;
        while j < n {
            let w = (n - j).min(4);
            for c in k0..k1 {
                let inv = 1.0 / l[(c, c)];
                let lc = &l.as_slice()[c * l.nrows()..c * l.nrows() + k1];
                let mut xc = [0.0; 4];
                for q in 0..w {
                    let x = &mut data[(j + q) * rows + c];
                    *x *= inv;
                    xc[q] = *x;
                }
                for r in c + 1..k1 {
                    let lv = lc[r];
                    for q in 0..w {
                        data[(j + q) * rows + r] -= lv * xc[q];
                    }
                }
            }
            j += w;
        }
        if k1 < m {
            let x_k = b.view((k0, 0), (k1 - k0, n)).clone_owned();
            let l_rk = l.view((k1, k0), (m - k1, k1 - k0));
            b.view_mut((k1, 0), (m - k1, n))
                .gemm(-1.0, &l_rk, &x_k, 1.0);
        }
        k0 = k1;
    }
}

/// Solves Lᵀ y = x in place for the leading m×m block of the lower-triangular `l`.
pub(crate) fn backward(l: &Matrix, m: usize, x: &mut Vector) {
    let rows = l.nrows();
    for c in (0..m).rev() {
        let col = &l.as_slice()[c * rows + c + 1..c * rows + m];
        let dot = crate::fast_exp::sum_products(col, &x.as_slice()[c + 1..m]);
        x[c] = (x[c] - dot) / l[(c, c)];
    }
}

/// L ← chol(L Lᵀ + x xᵀ) on the trailing block rows/columns `start..m` of the lower-triangular
/// `l`, x = `x[..m − start]` (consumed): Givens-like rotations, O((m − start)²), no subtraction
/// of squares.
pub(crate) fn rank_one_update(l: &mut Matrix, start: usize, m: usize, x: &mut Vector) {
    for k in 0..m - start {
        let kk = start + k;
        let lkk = l[(kk, kk)];
        let r = lkk.hypot(x[k]);
        let (c, s) = (r / lkk, x[k] / lkk);
        l[(kk, kk)] = r;
        for i in k + 1..m - start {
            let ii = start + i;
            let lik = (l[(ii, kk)] + s * x[i]) / c;
            x[i] = c * x[i] - s * lik;
            l[(ii, kk)] = lik;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 9×9 SPD matrix in a 12×12 buffer (the leading block is used), and its factor.
    fn spd() -> (Matrix, Matrix) {
        let a = Matrix::from_fn(9, 9, |i, j| ((i * 7 + j * 3) % 5) as f64 * 0.3 - 0.5);
        let k = &a * a.transpose() + Matrix::identity(9, 9) * 2.0;
        let mut l = Matrix::zeros(12, 12);
        l.view_mut((0, 0), (9, 9))
            .copy_from(&k.clone().cholesky().unwrap().unpack());
        (k, l)
    }

    #[test]
    fn solves_match_nalgebra_and_the_rank_one_update_a_fresh_factor() {
        let (k, l) = spd();
        let lv = l.view((0, 0), (9, 9)).clone_owned();
        let b = Vector::from_fn(12, |i, _| (i as f64 * 0.7).sin());
        let b9 = b.rows(0, 9).clone_owned();
        let mut x = b.clone();
        forward(&l, 9, &mut x);
        let want = lv.solve_lower_triangular(&b9).unwrap();
        assert!((x.rows(0, 9) - &want).amax() < 1e-13);
        backward(&l, 9, &mut x);
        let want = k.clone().cholesky().unwrap().solve(&b9);
        assert!((x.rows(0, 9) - &want).amax() < 1e-12);
        // Several right-hand sides at once equal the one-at-a-time solve (blocks of 16 and a
        // block boundary inside: 9 rows is one partial block; 40 rows would be three).
        let mut bm = Matrix::from_fn(12, 7, |i, j| ((i + 2 * j) as f64).cos());
        let cols: Vec<Vector> = (0..7).map(|j| bm.column(j).clone_owned()).collect();
        forward_columns(&l, 9, &mut bm);
        for (j, c) in cols.into_iter().enumerate() {
            let mut c = c;
            forward(&l, 9, &mut c);
            assert!((bm.column(j).rows(0, 9) - c.rows(0, 9)).amax() < 1e-13);
        }
        // Rank-one update of the trailing block from row 3: chol(L₃₃L₃₃ᵀ + xxᵀ).
        let mut lu = l.clone();
        let mut xs = Vector::from_fn(12, |i, _| 0.3 + 0.1 * i as f64);
        let xv = xs.rows(0, 6).clone_owned();
        rank_one_update(&mut lu, 3, 9, &mut xs);
        let l33 = lv.view((3, 3), (6, 6)).clone_owned();
        let fresh = (&l33 * l33.transpose() + &xv * xv.transpose())
            .cholesky()
            .unwrap()
            .unpack();
        assert!((lu.view((3, 3), (6, 6)) - fresh).amax() < 1e-12);
    }

    #[test]
    fn the_blocked_solve_crosses_block_boundaries_exactly() {
        let n = 40;
        let a = Matrix::from_fn(n, n, |i, j| ((i * 13 + j * 5) % 11) as f64 * 0.1 - 0.5);
        let k = &a * a.transpose() + Matrix::identity(n, n) * 3.0;
        let l = k.cholesky().unwrap().unpack();
        let b = Matrix::from_fn(n, 5, |i, j| ((i * j) as f64 * 0.01).sin() + 1.0);
        let mut x = b.clone();
        forward_columns(&l, n, &mut x);
        let want = l.solve_lower_triangular(&b).unwrap();
        assert!((x - want).amax() < 1e-12);
    }
}
