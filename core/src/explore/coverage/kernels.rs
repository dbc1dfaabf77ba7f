//! The coverage objective's kernel blocks: whitening, exponents e_jk = −½‖s̃_j − w̃_k‖² (directly
//! for few dimensions, else by one matrix product), their exps and column sums, the gradient's
//! moments, and the exact max-shifted log-sum-exp for samples far from every point. Compiled
//! for AVX-512, AVX2 + FMA and baseline x86-64, chosen at run time.

use crate::fast_exp::{exp, exp_in_place, exp_sum, sum};
use crate::linalg::{Matrix, Vector};

/// Below this an unshifted kernel sum is recomputed with the max shift: terms that underflow
/// (< e^{−708}) are then at most 1e-100 of the sum, and nothing is lost.
pub(super) const TINY: f64 = 1e-200;

/// L⁻¹v (d values, L⁻¹ lower triangular, or its diagonal alone) into `put(i, ·)`; returns ‖L⁻¹v‖².
pub(super) fn whiten(
    d: usize,
    l_inv: &Matrix,
    l_inv_diag: Option<&Vector>,
    v: &Vector,
    mut put: impl FnMut(usize, f64),
) -> f64 {
    let mut sq = 0.0;
    for i in 0..d {
        let s = match l_inv_diag {
            Some(diag) => diag[i] * v[i],
            None => (0..=i).map(|j| l_inv[(i, j)] * v[j]).sum(),
        };
        put(i, s);
        sq += s * s;
    }
    sq
}

/// max(floor, max xs).
#[inline]
pub(super) fn max_of(xs: &[f64], floor: f64) -> f64 {
    xs.iter().fold(floor, |m, &x| m.max(x))
}

/// ln(e^{a} + Σ_parts Σ_x e^{x}) exactly (max-shifted); `a` may be −∞.
pub(super) fn exact_lse(a: f64, parts: [&[f64]; 2]) -> f64 {
    let m = parts.iter().fold(a, |m, p| max_of(p, m));
    if m == f64::NEG_INFINITY {
        return m;
    }
    let mut s = exp(a - m);
    for p in parts {
        s += exp_sum(p, m);
    }
    m + s.ln()
}

/// The exps of a packed block of exponents in place (one pass) and each column's sum (columns
/// of `rows` values).
pub(super) fn exp_columns_in_place(block: &mut [f64], rows: usize, sums: &mut [f64]) {
    if rows == 0 {
        sums.fill(0.0);
        return;
    }
    exp_in_place(block);
    column_sums(block, rows, sums);
}

#[multiversion::multiversion(targets("x86_64+avx512f+avx512dq", "x86_64+avx2+fma"))]
pub(super) fn column_sums(block: &[f64], rows: usize, sums: &mut [f64]) {
    for (s, col) in sums.iter_mut().zip(block.chunks_exact(rows)) {
        *s = sum(col);
    }
}

/// e_jk = −½‖s̃_j − w̃_k‖² for points w̃_k = rows `from..from + out.len()` of `w`, straight from
/// the differences — for the rare sample whose sum needs the shift.
pub(super) fn exponent_column(s: &[f64], w: &Matrix, from: usize, out: &mut [f64]) {
    let (ws, stride) = (w.as_slice(), w.nrows());
    for (k, o) in out.iter_mut().enumerate() {
        let mut acc = 0.0;
        for (i, si) in s.iter().enumerate() {
            let d = si - ws[i * stride + from + k];
            acc += d * d;
        }
        *o = -0.5 * acc;
    }
}

/// Up to this many dimensions the exponents are formed directly from the differences (fewer
/// operations than a matrix product with its packing, and no cancellation); above it, by one
/// matrix product.
pub(super) const DIRECT_DIMS: usize = 8;

/// e_jk = −½ Σᵢ (s̃_ji − w̃_ki)², w̃ column-major with column stride `stride` (rows
/// `from..from + rows`), s̃ column-major d×N, into the packed block `out`.
#[multiversion::multiversion(targets("x86_64+avx512f+avx512dq", "x86_64+avx2+fma"))]
pub(super) fn direct_exponents(
    ws: &[f64],
    stride: usize,
    from: usize,
    rows: usize,
    ss: &[f64],
    d: usize,
    out: &mut [f64],
) {
    for (col, s) in out.chunks_exact_mut(rows).zip(ss.chunks_exact(d)) {
        // −½ Σᵢ (s̃_ji − w̃_ki)²: the first dimension assigns, the others accumulate.
        let w0 = &ws[from..from + rows];
        for (e, wk) in col.iter_mut().zip(w0) {
            *e = -0.5 * (s[0] - wk) * (s[0] - wk);
        }
        for (i, si) in s.iter().enumerate().skip(1) {
            let wi = &ws[i * stride + from..i * stride + from + rows];
            for (e, wk) in col.iter_mut().zip(wi) {
                *e -= 0.5 * (si - wk) * (si - wk);
            }
        }
    }
}

/// Rows `from..to` of one column of the kernel block: e^{e_jk} for the sample s̃ (d values)
/// and the points w̃_k (column-major, column stride `stride`, d ≤ [`DIRECT_DIMS`]) into
/// `col[from..to]` — the same operations for whichever thread, and in whatever parts, the
/// column is formed (each entry on its own).
pub(super) fn kernel_rows(
    ws: &[f64],
    stride: usize,
    (from, to): (usize, usize),
    s: &[f64],
    col: &mut [f64],
) {
    let col = &mut col[from..to];
    direct_exponents(ws, stride, from, to - from, s, s.len(), col);
    exp_in_place(col);
}

/// csum_k = Σ_j w_j E_kj and G[k, i] = Σ_j w_j E_kj s̃_ji (G column-major, column stride
/// `stride`) for the kernel columns E_·j (rows ..kp of each) and whitened samples s̃
/// (column-major d×N).
#[allow(clippy::too_many_arguments)]
#[multiversion::multiversion(targets("x86_64+avx512f+avx512dq", "x86_64+avx2+fma"))]
pub(super) fn direct_moments(
    e: &[Vec<f64>],
    kp: usize,
    w: &[f64],
    s: &[f64],
    d: usize,
    csum: &mut [f64],
    g: &mut [f64],
    stride: usize,
) {
    csum.fill(0.0);
    for i in 0..d {
        g[i * stride..i * stride + kp].fill(0.0);
    }
    for ((ecol, wj), sj) in e.iter().zip(w).zip(s.chunks_exact(d)) {
        let ecol = &ecol[..kp];
        for (c, ek) in csum.iter_mut().zip(ecol) {
            *c += wj * ek;
        }
        for (i, sji) in sj.iter().enumerate() {
            let a = wj * sji;
            for (gk, ek) in g[i * stride..i * stride + kp].iter_mut().zip(ecol) {
                *gk += a * ek;
            }
        }
    }
}

/// e_jk = −½‖s̃_j − w̃_k‖² for points w̃_k = rows `from..from + rows` of `w` (points × d) into
/// the packed block `out` (one column of `rows` values per sample); ‖w̃_k‖² in `w_sq[from..]`.
pub(super) fn exponents(
    w: &Matrix,
    from: usize,
    rows: usize,
    w_sq: &[f64],
    s_w: &Matrix,
    s_sq: &[f64],
    out: &mut [f64],
) {
    if rows == 0 {
        return;
    }
    let (d, n, stride) = (s_w.nrows(), s_w.ncols(), w.nrows());
    let out = &mut out[..rows * n];
    if d <= DIRECT_DIMS {
        direct_exponents(w.as_slice(), stride, from, rows, s_w.as_slice(), d, out);
        return;
    }
    // ‖s̃‖² + ‖w̃‖² − 2 s̃·w̃, the products as one matrix product.
    let mut block = nalgebra::DMatrixViewMut::from_slice(out, rows, n);
    block.gemm(1.0, &w.rows(from, rows), s_w, 0.0);
    for (col, sj) in out.chunks_exact_mut(rows).zip(s_sq) {
        for (e, wsq) in col.iter_mut().zip(&w_sq[from..from + rows]) {
            *e = -0.5 * (sj + wsq - 2.0 * *e);
        }
    }
}
