//! Matrix–vector kernels for the small dimensions of a control cycle (nx, nu ≤ 32), where a
//! general product spends most of its time on loop control: for each length n up to
//! [`MAX_FIXED`] a copy with the length known at compile time, so the inner loops unroll into
//! straight-line code over registers; longer vectors take the same loops with a run-time length.
//! Same summation order in both, so results do not depend on which path ran. Matrices are
//! column-major slices (`cols[j·n + i]` is row i of column j), as nalgebra stores them.
//!
//! Measured on the cart size (n = 6, nu = 1): x⁺ = φ₀ + Φ_x x + Φ_u u in 9 ns against 21 ns
//! for two nalgebra `gemv`s; n = 22, nu = 4: 65 ns against 140 ns.

/// Lengths up to this one get a fixed-size copy of each kernel.
pub const MAX_FIXED: usize = 32;

/// Calls `$f::<N>($args)` with N = `$n` when 1 ≤ n ≤ 32, else `$f::<0>` — for a loop that fixes
/// its length once and calls the `*_fixed` kernels inside (N = 0: their run-time-length loops).
macro_rules! dispatch_len {
    ($n:expr, $f:ident, ($($arg:expr),*)) => {
        $crate::small::with_fixed_len!($n, $f, $f::<0>($($arg),*), ($($arg),*))
    };
}
pub(crate) use dispatch_len;

/// Dispatches `$body` with `const N: usize` bound to `$n` when 1 ≤ n ≤ 32, else to `$dynamic`.
macro_rules! with_fixed_len {
    ($n:expr, $fixed:ident, $dynamic:expr, ($($arg:expr),*)) => {
        match $n {
            1 => $fixed::<1>($($arg),*), 2 => $fixed::<2>($($arg),*),
            3 => $fixed::<3>($($arg),*), 4 => $fixed::<4>($($arg),*),
            5 => $fixed::<5>($($arg),*), 6 => $fixed::<6>($($arg),*),
            7 => $fixed::<7>($($arg),*), 8 => $fixed::<8>($($arg),*),
            9 => $fixed::<9>($($arg),*), 10 => $fixed::<10>($($arg),*),
            11 => $fixed::<11>($($arg),*), 12 => $fixed::<12>($($arg),*),
            13 => $fixed::<13>($($arg),*), 14 => $fixed::<14>($($arg),*),
            15 => $fixed::<15>($($arg),*), 16 => $fixed::<16>($($arg),*),
            17 => $fixed::<17>($($arg),*), 18 => $fixed::<18>($($arg),*),
            19 => $fixed::<19>($($arg),*), 20 => $fixed::<20>($($arg),*),
            21 => $fixed::<21>($($arg),*), 22 => $fixed::<22>($($arg),*),
            23 => $fixed::<23>($($arg),*), 24 => $fixed::<24>($($arg),*),
            25 => $fixed::<25>($($arg),*), 26 => $fixed::<26>($($arg),*),
            27 => $fixed::<27>($($arg),*), 28 => $fixed::<28>($($arg),*),
            29 => $fixed::<29>($($arg),*), 30 => $fixed::<30>($($arg),*),
            31 => $fixed::<31>($($arg),*), 32 => $fixed::<32>($($arg),*),
            _ => $dynamic,
        }
    };
}

pub(crate) use with_fixed_len;

/// [`gemv_tr`] with w's length N known at compile time (N = 0: the run-time-length loop);
/// the same summation order either way.
#[inline(always)]
pub(crate) fn gemv_tr_fixed<const N: usize>(cols: &[f64], w: &[f64], out: &mut [f64]) {
    if N == 0 {
        gemv_tr_dyn(cols, w, out)
    } else {
        gemv_tr_n::<N>(cols, w, out)
    }
}

/// [`gemv_acc2`] with y's length N known at compile time (N = 0: run time).
#[inline(always)]
pub(crate) fn gemv_acc2_fixed<const N: usize>(
    c: &[f64],
    a: (&[f64], &[f64]),
    b: (&[f64], &[f64]),
    y: &mut [f64],
) {
    if N == 0 {
        y.copy_from_slice(c);
        gemv_acc_dyn(a.0, a.1, y);
        gemv_acc_dyn(b.0, b.1, y);
    } else {
        gemv_acc2_n::<N>(c, a, b, y)
    }
}

/// y = c + A z for A = `cols` (n × z.len(), column-major) and c, y of length N known at compile
/// time (N = 0: run time).
#[inline(always)]
pub(crate) fn gemv_affine_fixed<const N: usize>(c: &[f64], cols: &[f64], z: &[f64], y: &mut [f64]) {
    if N == 0 {
        y.copy_from_slice(c);
        gemv_acc_dyn(cols, z, y);
    } else {
        let y: &mut [f64; N] = y.try_into().expect("length N");
        *y = c.try_into().expect("length N");
        acc_columns_n::<N>(cols, z, y);
    }
}

/// acc += A z for A = `cols` (N × z.len(), column-major), column by column in order: the sum
/// order of every fixed-length affine product here.
#[inline(always)]
pub(crate) fn acc_columns_n<const N: usize>(cols: &[f64], z: &[f64], acc: &mut [f64; N]) {
    for (col, zj) in cols.chunks_exact(N).zip(z) {
        let col: &[f64; N] = col.try_into().expect("length N");
        for i in 0..N {
            acc[i] += col[i] * zj;
        }
    }
}

/// [`axpy`] with the length N known at compile time (N = 0: run time).
#[inline(always)]
pub(crate) fn axpy_fixed<const N: usize>(alpha: f64, x: &[f64], y: &mut [f64]) {
    if N == 0 {
        axpy_dyn(alpha, x, y)
    } else {
        axpy_n::<N>(alpha, x, y)
    }
}

/// y += A z for A = `cols` (n × z.len(), column-major) and y of length n.
pub fn gemv_acc(cols: &[f64], z: &[f64], y: &mut [f64]) {
    let n = y.len();
    debug_assert_eq!(cols.len(), n * z.len());
    with_fixed_len!(n, gemv_acc_n, gemv_acc_dyn(cols, z, y), (cols, z, y))
}

#[inline(always)]
fn gemv_acc_n<const N: usize>(cols: &[f64], z: &[f64], y: &mut [f64]) {
    let y: &mut [f64; N] = y.try_into().expect("length N");
    let mut acc = *y;
    for (col, zj) in cols.chunks_exact(N).zip(z) {
        let col: &[f64; N] = col.try_into().expect("length N");
        for i in 0..N {
            acc[i] += col[i] * zj;
        }
    }
    *y = acc;
}

fn gemv_acc_dyn(cols: &[f64], z: &[f64], y: &mut [f64]) {
    for (col, zj) in cols.chunks_exact(y.len()).zip(z) {
        for (yi, ci) in y.iter_mut().zip(col) {
            *yi += ci * zj;
        }
    }
}

/// y = c + A a + B b for (A, a) = `a`, (B, b) = `b` (A: n × a.len(), B: n × b.len(), both
/// column-major) and c, y of length n: an affine map of two stacked arguments in one pass.
pub fn gemv_acc2(c: &[f64], a: (&[f64], &[f64]), b: (&[f64], &[f64]), y: &mut [f64]) {
    let n = y.len();
    debug_assert_eq!(a.0.len(), n * a.1.len());
    debug_assert_eq!(b.0.len(), n * b.1.len());
    dispatch_len!(n, gemv_acc2_fixed, (c, a, b, y))
}

#[inline(always)]
fn gemv_acc2_n<const N: usize>(c: &[f64], a: (&[f64], &[f64]), b: (&[f64], &[f64]), y: &mut [f64]) {
    let y: &mut [f64; N] = y.try_into().expect("length N");
    let mut acc: [f64; N] = c.try_into().expect("length N");
    for (cols, z) in [a, b] {
        acc_columns_n::<N>(cols, z, &mut acc);
    }
    *y = acc;
}

/// out_j = A[:, j] · w for A = `cols` (n × out.len(), column-major), w of length n: out = Aᵀw.
pub fn gemv_tr(cols: &[f64], w: &[f64], out: &mut [f64]) {
    let n = w.len();
    debug_assert_eq!(cols.len(), n * out.len());
    dispatch_len!(n, gemv_tr_fixed, (cols, w, out))
}

#[inline(always)]
fn gemv_tr_n<const N: usize>(cols: &[f64], w: &[f64], out: &mut [f64]) {
    let w: &[f64; N] = w.try_into().expect("length N");
    for (o, col) in out.iter_mut().zip(cols.chunks_exact(N)) {
        let col: &[f64; N] = col.try_into().expect("length N");
        *o = dot_n(col, w);
    }
}

fn gemv_tr_dyn(cols: &[f64], w: &[f64], out: &mut [f64]) {
    for (o, col) in out.iter_mut().zip(cols.chunks_exact(w.len())) {
        *o = dot_dyn(col, w);
    }
}

/// y += alpha·x (same lengths).
pub fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    dispatch_len!(y.len(), axpy_fixed, (alpha, x, y))
}

#[inline(always)]
fn axpy_n<const N: usize>(alpha: f64, x: &[f64], y: &mut [f64]) {
    let (x, y): (&[f64; N], &mut [f64; N]) = (
        x.try_into().expect("length N"),
        y.try_into().expect("length N"),
    );
    for i in 0..N {
        y[i] += alpha * x[i];
    }
}

fn axpy_dyn(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += alpha * xi;
    }
}

/// aᵀ P b for P = `cols` (n×n, column-major) with aᵢ = `a(i)`, bᵢ = `b(i)`, i < n:
/// Σⱼ bⱼ (P[:, j] · a) — a quadratic or bilinear form without a temporary vector.
pub fn bilinear(cols: &[f64], n: usize, a: impl Fn(usize) -> f64, b: impl Fn(usize) -> f64) -> f64 {
    debug_assert_eq!(cols.len(), n * n);
    with_fixed_len!(n, bilinear_n, bilinear_dyn(cols, n, a, b), (cols, &a, &b))
}

#[inline(always)]
fn bilinear_n<const N: usize>(
    cols: &[f64],
    a: &impl Fn(usize) -> f64,
    b: &impl Fn(usize) -> f64,
) -> f64 {
    let av: [f64; N] = std::array::from_fn(a);
    let bv: [f64; N] = std::array::from_fn(b);
    let mut s = 0.0;
    for (bj, col) in bv.iter().zip(cols.chunks_exact(N)) {
        let col: &[f64; N] = col.try_into().expect("length N");
        s += bj * dot_n(col, &av);
    }
    s
}

fn bilinear_dyn(cols: &[f64], n: usize, a: impl Fn(usize) -> f64, b: impl Fn(usize) -> f64) -> f64 {
    let mut s = 0.0;
    for (j, col) in cols.chunks_exact(n).enumerate() {
        let mut acc = [0.0f64; 4];
        for (i, p) in col.iter().enumerate() {
            acc[i % 4] += p * a(i);
        }
        s += b(j) * ((acc[0] + acc[1]) + (acc[2] + acc[3]));
    }
    s
}

/// Lanes of [`Lanes`]: one AVX-512 vector of f64 (two AVX2 ones, four SSE2 ones).
pub(crate) const LANES: usize = 8;

/// Up to [`LANES`] columns of length n side by side, row-major: row i holds entry i of every
/// column, padded with zeros — so that all the dot products `cols[c] · w` come from one pass
/// over w with the lanes in parallel ([`lanes_tr`]). Empty when the columns do not fit.
#[derive(Debug, Clone, Default)]
pub(crate) struct Lanes {
    rows: Vec<[f64; LANES]>,
}

impl Lanes {
    /// The columns of the column-major blocks `blocks` (each n × mᵢ, n rows), in order, as
    /// lanes; empty if they are more than [`LANES`] in all or n is 0.
    pub fn of_columns(n: usize, blocks: &[&[f64]]) -> Self {
        let cols: Vec<&[f64]> = blocks
            .iter()
            .flat_map(|b| b.chunks_exact(n.max(1)))
            .collect();
        if n == 0 || cols.len() > LANES {
            return Self::default();
        }
        let mut rows = vec![[0.0; LANES]; n];
        for (l, col) in cols.iter().enumerate() {
            for (row, v) in rows.iter_mut().zip(col.iter()) {
                row[l] = *v;
            }
        }
        Self { rows }
    }

    /// The rows, if there are N of them (N > 0).
    #[inline(always)]
    pub fn rows<const N: usize>(&self) -> Option<&[[f64; LANES]; N]> {
        (N > 0)
            .then(|| self.rows.as_slice().try_into().ok())
            .flatten()
    }
}

/// s_c = cols[c] · w for every lane c of `m` ([`Lanes`]), each summed exactly as [`dot_n`]
/// sums it (four partial sums by i mod 4, then (a₀ + a₁) + (a₂ + a₃)): identical bits, one
/// vector operation per row instead of one dot product per column.
#[inline(always)]
pub(crate) fn lanes_tr<const N: usize>(m: &[[f64; LANES]; N], w: &[f64; N]) -> [f64; LANES] {
    let mut acc = [[0.0f64; LANES]; 4];
    for i in 0..N {
        for l in 0..LANES {
            acc[i % 4][l] += m[i][l] * w[i];
        }
    }
    let mut s = [0.0; LANES];
    for l in 0..LANES {
        s[l] = (acc[0][l] + acc[1][l]) + (acc[2][l] + acc[3][l]);
    }
    s
}

/// x · y with four partial sums (the same order for fixed and run-time lengths).
#[inline(always)]
pub(crate) fn dot_n<const N: usize>(x: &[f64; N], y: &[f64; N]) -> f64 {
    let mut acc = [0.0f64; 4];
    for i in 0..N {
        acc[i % 4] += x[i] * y[i];
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3])
}

#[inline]
fn dot_dyn(x: &[f64], y: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    for (i, (a, b)) in x.iter().zip(y).enumerate() {
        acc[i % 4] += a * b;
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::{Matrix, Vector};

    fn data(rows: usize, cols: usize, seed: f64) -> Matrix {
        Matrix::from_fn(rows, cols, |i, j| {
            ((i * 31 + j * 17) as f64 * 0.37 + seed).sin()
        })
    }

    #[test]
    fn small_kernels_equal_nalgebra_at_every_fixed_length_and_beyond() {
        for n in 1..=MAX_FIXED + 5 {
            for k in [1, 2, 4, n, n + 3] {
                let a = data(n, k, 0.1);
                let z = data(k, 1, 0.7).column(0).into_owned();
                let w = data(n, 1, 1.3).column(0).into_owned();
                let y0 = data(n, 1, 2.1).column(0).into_owned();
                let tol = 1e-13 * (k.max(n) as f64);
                let mut y = y0.clone();
                gemv_acc(a.as_slice(), z.as_slice(), y.as_mut_slice());
                assert!((&y - (&y0 + &a * &z)).amax() < tol, "gemv_acc n={n} k={k}");
                let mut out = Vector::zeros(k);
                gemv_tr(a.as_slice(), w.as_slice(), out.as_mut_slice());
                assert!(
                    (&out - a.transpose() * &w).amax() < tol,
                    "gemv_tr n={n} k={k}"
                );
                let b = data(n, 2, 0.6);
                let zb = data(2, 1, 0.2).column(0).into_owned();
                let mut y = Vector::zeros(n);
                gemv_acc2(
                    y0.as_slice(),
                    (a.as_slice(), z.as_slice()),
                    (b.as_slice(), zb.as_slice()),
                    y.as_mut_slice(),
                );
                let exact = &y0 + &a * &z + &b * &zb;
                assert!((&y - exact).amax() < tol, "gemv_acc2 n={n} k={k}");
                let mut y = y0.clone();
                axpy(-0.3, w.as_slice(), y.as_mut_slice());
                assert!((&y - (&y0 - &w * 0.3)).amax() < tol, "axpy n={n}");
            }
            let p = data(n, n, 0.4);
            let (a, b) = (data(n, 1, 0.9), data(n, 1, 1.7));
            let exact = (a.transpose() * &p * &b)[(0, 0)];
            let got = bilinear(p.as_slice(), n, |i| a[i], |i| b[i]);
            assert!(
                (got - exact).abs() < 1e-13 * n as f64 * n as f64,
                "bilinear n={n}"
            );
        }
    }

    #[test]
    fn lane_parallel_dots_give_the_bits_of_the_dot_products_one_by_one() {
        // Every lane of `lanes_tr` sums as `dot_n` does, including the signs of zero sums.
        fn check<const N: usize>() {
            let blocks = [data(N, N, 0.3), data(N, 1, 0.8), data(N, 1, 1.9)];
            let slices: Vec<&[f64]> = blocks.iter().map(|b| b.as_slice()).collect();
            let fits = N + 2 <= LANES;
            let lanes = Lanes::of_columns(N, &slices);
            assert_eq!(lanes.rows::<N>().is_some(), fits, "N = {N}");
            let Some(m) = lanes.rows::<N>() else {
                return;
            };
            let mut w: [f64; N] = data(N, 1, 2.7).as_slice().try_into().unwrap();
            w[0] = -0.0;
            let s = lanes_tr::<N>(m, &w);
            let cols = slices.iter().flat_map(|b| b.chunks_exact(N));
            for (l, col) in cols.enumerate() {
                let one = dot_n::<N>(col.try_into().unwrap(), &w);
                assert_eq!(s[l].to_bits(), one.to_bits(), "N = {N}, lane {l}");
            }
            // Columns of −0.0 sum to +0.0 as `dot_n` sums them.
            let zeros = vec![-0.0; N];
            let z = Lanes::of_columns(N, &[&zeros]);
            let s = lanes_tr::<N>(z.rows::<N>().unwrap(), &w);
            assert_eq!(s[0].to_bits(), dot_n::<N>(&[-0.0; N], &w).to_bits());
        }
        check::<1>();
        check::<3>();
        check::<5>();
        check::<6>();
        check::<7>();
        assert!(Lanes::of_columns(0, &[]).rows::<1>().is_none());
    }

    #[test]
    fn fixed_and_run_time_lengths_give_identical_bits() {
        // The fixed copy and the general loop sum in the same order.
        for n in [3, 6, 22] {
            let a = data(n, n + 2, 0.3);
            let z = data(n + 2, 1, 0.5);
            let w = data(n, 1, 0.8);
            let (mut y1, mut y2) = (vec![0.5; n], vec![0.5; n]);
            gemv_acc(a.as_slice(), z.as_slice(), &mut y1);
            gemv_acc_dyn(a.as_slice(), z.as_slice(), &mut y2);
            assert_eq!(y1, y2);
            let (mut o1, mut o2) = (vec![0.0; n + 2], vec![0.0; n + 2]);
            gemv_tr(a.as_slice(), w.as_slice(), &mut o1);
            gemv_tr_dyn(a.as_slice(), w.as_slice(), &mut o2);
            assert_eq!(o1, o2);
            let p = data(n, n, 0.2);
            let (fa, fb) = (|i: usize| 0.1 * i as f64 - 0.4, |i: usize| (i as f64).cos());
            assert_eq!(
                bilinear(p.as_slice(), n, fa, fb),
                bilinear_dyn(p.as_slice(), n, fa, fb)
            );
        }
    }
}
