//! The `EquilibriumPolicy` role: a stabilising feedback μ(x) with an optional Lyapunov function.

use crate::linalg::{Matrix, Vector};
use crate::plant::Bounds;
use crate::small::{self, bilinear};

/// A Lyapunov function V(x) ≥ 0 for the closed loop ẋ = f(x, μ(x)) (dimensionless energy-like
/// value; V = 0 at the equilibrium).
pub trait Lyapunov: Send + Sync {
    /// V(x).
    fn value(&self, x: &Vector) -> f64;
    /// ∂V/∂x (length nx), written into `grad`.
    fn gradient(&self, x: &Vector, grad: &mut Vector);
    /// V(a) − V(b). The default subtracts two values; a quadratic V overrides it with one pass
    /// that also avoids the cancellation of two nearly equal values.
    fn difference(&self, a: &Vector, b: &Vector) -> f64 {
        self.value(a) - self.value(b)
    }
}

/// A stabilising state feedback u = μ(x) about an equilibrium.
///
/// x has length `nx()`, u length `nu()`, in the units of the plant the policy was built for.
pub trait EquilibriumPolicy: Send + Sync {
    /// State dimension nx.
    fn nx(&self) -> usize;
    /// Control dimension nu.
    fn nu(&self) -> usize;
    /// Writes μ(x) (length nu, saturated to the policy's bounds) into `u`. No allocation.
    fn control(&self, x: &Vector, u: &mut Vector);
    /// Writes ∂μ/∂x (nu×nx) into `mu_x`; zero rows on saturated axes. No allocation.
    fn jacobian(&self, x: &Vector, mu_x: &mut Matrix);
    /// Adds μ_x(x)ᵀ ū (length nx) to `out`, for ū of length nu — the adjoint's pullback through
    /// the policy. The default forms μ_x in the nu×nx scratch `mu_x` and multiplies; a policy
    /// with structure (a gain matrix) may skip forming it.
    fn add_jacobian_transpose_product(
        &self,
        x: &Vector,
        ubar: &Vector,
        mu_x: &mut Matrix,
        out: &mut Vector,
    ) {
        self.jacobian(x, mu_x);
        out.gemv_tr(1.0, mu_x, ubar, 1.0);
    }
    /// The policy's Lyapunov function, if it has one.
    fn lyapunov(&self) -> Option<&dyn Lyapunov>;
    /// μ as an affine map with saturation, when it is one (an LQR): the planner then evaluates
    /// it inline in its loops instead of through this trait, with the same arithmetic. A policy
    /// that returns `Some` must compute [`Self::control`] and
    /// [`Self::add_jacobian_transpose_product`] as [`AffinePolicy`] does. Default `None`.
    fn affine(&self) -> Option<&AffinePolicy> {
        None
    }
}

/// μ(x) = clamp(c − K x, lower, upper) per axis: K nu×nx (stored row-major), c and the bounds
/// length nu, in the plant's units. On a saturated axis μ does not respond to x.
#[derive(Debug, Clone)]
pub struct AffinePolicy {
    /// K row-major (nu × nx): row i contiguous.
    k_rows: Vec<f64>,
    /// c (length nu).
    offset: Vec<f64>,
    bounds: Bounds,
}

impl AffinePolicy {
    /// From the gain K (nu×nx), the offset c (length nu) and the saturation bounds (length nu).
    pub fn new(k: &Matrix, offset: &Vector, bounds: Bounds) -> Self {
        assert_eq!(k.nrows(), offset.len(), "K and c sizes differ");
        assert_eq!(k.nrows(), bounds.len(), "K and bounds sizes differ");
        Self {
            k_rows: k.transpose().as_slice().to_vec(),
            offset: offset.as_slice().to_vec(),
            bounds,
        }
    }

    /// The unsaturated value of axis i, c_i − K_i x (N = nx fixed at compile time, 0: run time).
    #[inline(always)]
    fn raw<const N: usize>(&self, i: usize, row: &[f64], x: &[f64]) -> f64 {
        let mut kx = [0.0];
        small::gemv_tr_fixed::<N>(row, x, &mut kx);
        self.offset[i] - kx[0]
    }

    /// Whether axis i (gain row `row`) saturates at x.
    #[inline(always)]
    pub(crate) fn saturated<const N: usize>(&self, i: usize, row: &[f64], x: &[f64]) -> bool {
        let ui = self.raw::<N>(i, row, x);
        ui < self.bounds.lower[i] || ui > self.bounds.upper[i]
    }

    /// μ(x) into `u` (x length nx, u length nu).
    pub fn control(&self, x: &[f64], u: &mut [f64]) {
        small::dispatch_len!(x.len(), affine_control, (self, x, u))
    }

    /// [`Self::control`] with nx = N fixed at compile time (N = 0: run time), for loops that
    /// fix it once. Returns whether every axis is inside its bounds unclamped (false if one
    /// saturated, or on NaN).
    #[inline(always)]
    pub(crate) fn control_fixed<const N: usize>(&self, x: &[f64], u: &mut [f64]) -> bool {
        // The rows of K are the columns of Kᵀ, stored contiguously.
        small::gemv_tr_fixed::<N>(&self.k_rows, x, u);
        for (ui, c) in u.iter_mut().zip(&self.offset) {
            *ui = c - *ui;
        }
        let mut inside = true;
        for (i, ui) in u.iter_mut().enumerate() {
            let (v, free) = self.clamp_axis(i, *ui);
            inside &= free;
            *ui = v;
        }
        inside
    }

    /// Axis i's value v clamped to its bounds, and whether v was inside them (false on NaN).
    #[inline(always)]
    fn clamp_axis(&self, i: usize, v: f64) -> (f64, bool) {
        let (lo, hi) = (self.bounds.lower[i], self.bounds.upper[i]);
        (v.clamp(lo, hi), v >= lo && v <= hi)
    }

    /// One step x⁺ = φ₀ + Φ_x x + Φ_u μ(x) of a linear model under this policy, nx = N > 0 fixed
    /// (φ₀ and the columns of Φ_x as arrays, copied once per run of steps by the caller so that
    /// they are not reloaded through pointers the step's stores might alias; Φ_u nx × nu
    /// column-major): μ(x) into `mu` as [`Self::control_fixed`] computes it, and x⁺ into `next`
    /// as `small::gemv_acc2_fixed` sums it (φ₀, then Φ_x's columns, then Φ_u's, in order) —
    /// identical bits, but each μᵢ enters x⁺'s sum from a register as it is formed instead of
    /// being stored and read back (three store-to-load round trips off the step's dependency
    /// chain). Returns whether every axis of μ is inside its bounds unclamped.
    #[inline(always)]
    pub(crate) fn step_fixed<const N: usize>(
        &self,
        phi_0: &[f64; N],
        phi_x_cols: &[[f64; N]; N],
        phi_u: &[f64],
        x: &[f64; N],
        mu: &mut [f64],
        next: &mut [f64; N],
    ) -> bool {
        let mut acc = *phi_0;
        for (col, xj) in phi_x_cols.iter().zip(x) {
            small::acc_columns_n::<N>(col, &[*xj], &mut acc);
        }
        let mut inside = true;
        for (i, (k_row, col)) in self
            .k_rows
            .chunks_exact(N)
            .zip(phi_u.chunks_exact(N))
            .enumerate()
        {
            // μᵢ = clamp(cᵢ − K_i·x), then its column of Φ_u into x⁺.
            let (v, free) = self.clamp_axis(i, self.raw::<N>(i, k_row, x));
            inside &= free;
            mu[i] = v;
            small::acc_columns_n::<N>(col, &[v], &mut acc);
        }
        *next = acc;
        inside
    }

    /// K (nu × nx) row-major: row i contiguous.
    pub(crate) fn gain_rows(&self) -> &[f64] {
        &self.k_rows
    }

    /// The offset c (length nu).
    pub(crate) fn offset(&self) -> &[f64] {
        &self.offset
    }

    /// ∂μ/∂x (nu×nx, column-major slice): −K with the rows of saturated axes zero.
    pub fn jacobian(&self, x: &[f64], mu_x: &mut [f64]) {
        let m = self.offset.len();
        for (i, row) in self.k_rows.chunks_exact(x.len()).enumerate() {
            let free = !self.saturated::<0>(i, row, x);
            for (o, kij) in mu_x[i..].iter_mut().step_by(m).zip(row) {
                *o = if free { -kij } else { 0.0 };
            }
        }
    }

    /// Adds μ_x(x)ᵀ ū = −Σ over unsaturated axes i of ūᵢ Kᵢ to `out` (length nx).
    pub fn add_jacobian_transpose_product(&self, x: &[f64], ubar: &[f64], out: &mut [f64]) {
        small::dispatch_len!(x.len(), affine_pullback, (self, x, ubar, out))
    }

    /// [`Self::add_jacobian_transpose_product`] with nx = N fixed at compile time (0: run time).
    #[inline(always)]
    pub(crate) fn add_jacobian_transpose_product_fixed<const N: usize>(
        &self,
        x: &[f64],
        ubar: &[f64],
        out: &mut [f64],
    ) {
        for (i, (row, ub)) in self.k_rows.chunks_exact(x.len()).zip(ubar).enumerate() {
            if *ub != 0.0 && !self.saturated::<N>(i, row, x) {
                small::axpy_fixed::<N>(-ub, row, out);
            }
        }
    }

    /// The saturation bounds.
    pub fn bounds(&self) -> &Bounds {
        &self.bounds
    }
}

/// V(x) = (x − x₀)ᵀ P (x − x₀), with P symmetric positive semidefinite (nx×nx).
#[derive(Debug, Clone)]
pub struct QuadraticLyapunov {
    p: Matrix,
    x0: Vector,
}

impl QuadraticLyapunov {
    /// V from P (nx×nx, symmetric) and the equilibrium x₀ (length nx). Sizes must agree.
    pub fn new(p: Matrix, x0: Vector) -> Self {
        assert_eq!(p.nrows(), x0.len(), "P and x0 sizes differ");
        Self { p, x0 }
    }
    /// P.
    pub fn p(&self) -> &Matrix {
        &self.p
    }
    /// The equilibrium x₀.
    pub fn x0(&self) -> &Vector {
        &self.x0
    }
}

impl Lyapunov for QuadraticLyapunov {
    fn value(&self, x: &Vector) -> f64 {
        // (x − x₀)ᵀP(x − x₀) without a temporary.
        let (xs, x0) = (x.as_slice(), self.x0.as_slice());
        let d = |i: usize| xs[i] - x0[i];
        bilinear(self.p.as_slice(), x0.len(), d, d)
    }
    fn difference(&self, a: &Vector, b: &Vector) -> f64 {
        // V(a) − V(b) = (a − b)ᵀ P (a + b − 2x₀) for symmetric P.
        let (a, b, x0) = (a.as_slice(), b.as_slice(), self.x0.as_slice());
        bilinear(
            self.p.as_slice(),
            x0.len(),
            |i| a[i] - b[i],
            |i| (a[i] - x0[i]) + (b[i] - x0[i]),
        )
    }
    fn gradient(&self, x: &Vector, grad: &mut Vector) {
        // ∂V/∂x = 2 P (x − x₀)
        grad.gemv(2.0, &self.p, x, 0.0);
        grad.gemv(-2.0, &self.p, &self.x0, 1.0);
    }
}

/// [`AffinePolicy::control_fixed`] as a free function, for [`small::dispatch_len`].
fn affine_control<const N: usize>(a: &AffinePolicy, x: &[f64], u: &mut [f64]) {
    a.control_fixed::<N>(x, u);
}

/// [`AffinePolicy::add_jacobian_transpose_product_fixed`] as a free function.
fn affine_pullback<const N: usize>(a: &AffinePolicy, x: &[f64], ubar: &[f64], out: &mut [f64]) {
    a.add_jacobian_transpose_product_fixed::<N>(x, ubar, out)
}
