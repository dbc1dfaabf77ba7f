//! Solves with the joint-space mass matrix by its sparse LᵀL factorisation (Featherstone, RBDA
//! §6.5, Table 6.3): for a tree numbered so that every parent comes before its children, M = LᵀL
//! with L lower triangular and L_ij ≠ 0 only where j is i or an ancestor of i — no fill-in, so
//! factoring costs O(n d²) and each solve O(n d) for a tree of depth d (a quadruped's legs: d = 3
//! of n = 12) instead of the dense O(n³) and O(n²).

use nalgebra::DMatrix;

/// The LᵀL factor of M (n×n SPD; only the entries M_ij with j ⪯ i are read) into `l` (≥ n²,
/// row-major: L_ij at l\[i·n + j\]) and 1/L_ii into `inv_diag` (≥ n). `parent[i]` < i is the
/// parent of i (None for a root). False when a pivot is not positive and finite (M not
/// positive definite); `l` is then unspecified.
pub fn ltl_factor(
    m: &DMatrix<f64>,
    parent: &[Option<usize>],
    l: &mut [f64],
    inv_diag: &mut [f64],
) -> bool {
    let n = m.nrows();
    let l = &mut l[..n * n];
    for i in 0..n {
        let mut j = Some(i);
        while let Some(jj) = j {
            l[i * n + jj] = m[(i, jj)];
            j = parent[jj];
        }
    }
    for k in (0..n).rev() {
        let d = l[k * n + k];
        if !(d > 0.0 && d.is_finite()) {
            return false;
        }
        let a = d.sqrt();
        let mut i = parent[k];
        while let Some(ii) = i {
            l[k * n + ii] /= a;
            i = parent[ii];
        }
        l[k * n + k] = a;
        inv_diag[k] = 1.0 / a;
        let mut i = parent[k];
        while let Some(ii) = i {
            let lki = l[k * n + ii];
            let mut j = Some(ii);
            while let Some(jj) = j {
                l[ii * n + jj] -= lki * l[k * n + jj];
                j = parent[jj];
            }
            i = parent[ii];
        }
    }
    true
}

/// x = M⁻¹b in place (`b`, length n) with the factor of [`ltl_factor`]: Lᵀy = b, then Lx = y.
pub fn ltl_solve(l: &[f64], inv_diag: &[f64], parent: &[Option<usize>], b: &mut [f64]) {
    let n = b.len();
    for i in (0..n).rev() {
        let yi = b[i] * inv_diag[i];
        b[i] = yi;
        let mut j = parent[i];
        while let Some(jj) = j {
            b[jj] -= l[i * n + jj] * yi;
            j = parent[jj];
        }
    }
    for i in 0..n {
        let mut s = b[i];
        let mut j = parent[i];
        while let Some(jj) = j {
            s -= l[i * n + jj] * b[jj];
            j = parent[jj];
        }
        b[i] = s * inv_diag[i];
    }
}

/// X = M⁻¹W in place for many right-hand sides at once: `w` is n×m row-major (row i is
/// w\[i·m..(i + 1)·m\]), so every step of the two substitutions is an axpy over a contiguous
/// row of m values (vectorised) instead of a scalar chain per column.
pub fn ltl_solve_rows(
    l: &[f64],
    inv_diag: &[f64],
    parent: &[Option<usize>],
    w: &mut [f64],
    m: usize,
) {
    let n = inv_diag.len().min(w.len() / m.max(1));
    // Lᵀy = w: rows from the leaves up; row i's value is final once its descendants are done.
    for i in (0..n).rev() {
        let (head, tail) = w.split_at_mut(i * m);
        let yi = &mut tail[..m];
        let s = inv_diag[i];
        yi.iter_mut().for_each(|x| *x *= s);
        let mut j = parent[i];
        while let Some(jj) = j {
            let a = l[i * n + jj];
            for (d, x) in head[jj * m..(jj + 1) * m].iter_mut().zip(yi.iter()) {
                *d -= a * *x;
            }
            j = parent[jj];
        }
    }
    // Lx = y: rows from the roots down.
    for i in 0..n {
        let (head, tail) = w.split_at_mut(i * m);
        let xi = &mut tail[..m];
        let mut j = parent[i];
        while let Some(jj) = j {
            let a = l[i * n + jj];
            for (d, x) in xi.iter_mut().zip(&head[jj * m..(jj + 1) * m]) {
                *d -= a * *x;
            }
            j = parent[jj];
        }
        let s = inv_diag[i];
        xi.iter_mut().for_each(|x| *x *= s);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A random SPD matrix with a tree's sparsity: M_ij = 0 unless one is the other's ancestor.
    fn tree_spd(parent: &[Option<usize>], seed: f64) -> DMatrix<f64> {
        let n = parent.len();
        let related = |i: usize, j: usize| {
            let (lo, hi) = (i.min(j), i.max(j));
            let mut k = Some(hi);
            while let Some(kk) = k {
                if kk == lo {
                    return true;
                }
                k = parent[kk];
            }
            false
        };
        // Lᵀ L with a random L of the tree's pattern is SPD with that pattern.
        let l = DMatrix::from_fn(n, n, |i, j| {
            if related(i, j) && j <= i {
                if i == j {
                    1.0 + 0.3 * (seed + i as f64).sin().abs()
                } else {
                    ((i * 7 + j * 3) as f64 * 0.37 + seed).sin()
                }
            } else {
                0.0
            }
        });
        l.transpose() * l
    }

    #[test]
    fn ltl_solves_equal_dense_solves_on_chains_and_trees_and_indefinite_is_refused() {
        let shapes: Vec<Vec<Option<usize>>> = vec![
            vec![None],
            (0..9usize).map(|i| i.checked_sub(1)).collect(),
            // Four legs of three on a base joint, as a quadruped's.
            std::iter::once(None)
                .chain((0..4).flat_map(|leg| {
                    let s = 1 + 3 * leg;
                    [Some(0), Some(s), Some(s + 1)]
                }))
                .collect(),
            vec![None, None, Some(1), Some(0), Some(3), Some(2), None],
        ];
        for (k, parent) in shapes.iter().enumerate() {
            let n = parent.len();
            let m = tree_spd(parent, k as f64);
            let (mut l, mut inv_d) = (vec![0.0; n * n], vec![0.0; n]);
            assert!(ltl_factor(&m, parent, &mut l, &mut inv_d));
            for c in 0..3 {
                let b: Vec<f64> = (0..n).map(|i| ((i + c) as f64 * 0.9).cos()).collect();
                let mut x = b.clone();
                ltl_solve(&l, &inv_d, parent, &mut x);
                let dense = m
                    .clone()
                    .lu()
                    .solve(&nalgebra::DVector::from_vec(b))
                    .unwrap();
                let err = (nalgebra::DVector::from_vec(x) - &dense).amax();
                assert!(err < 1e-10 * dense.amax(), "shape {k}: |x − dense| = {err}");
            }
            // Many right-hand sides at once, row-major, equal the column solves.
            let cols = 5;
            let mut w: Vec<f64> = (0..n * cols).map(|k| (k as f64 * 0.31).sin()).collect();
            let orig = w.clone();
            ltl_solve_rows(&l, &inv_d, parent, &mut w, cols);
            for c in 0..cols {
                let mut x: Vec<f64> = (0..n).map(|i| orig[i * cols + c]).collect();
                ltl_solve(&l, &inv_d, parent, &mut x);
                for i in 0..n {
                    assert!((w[i * cols + c] - x[i]).abs() < 1e-12 * (1.0 + x[i].abs()));
                }
            }
            let mut bad = m.clone();
            bad[(0, 0)] = -1.0;
            assert!(
                !ltl_factor(&bad, parent, &mut l, &mut inv_d),
                "shape {k}: indefinite accepted"
            );
        }
    }
}
