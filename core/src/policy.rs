//! The `EquilibriumPolicy` role: a stabilising feedback μ(x) with an optional Lyapunov function.

use crate::linalg::{Matrix, Vector};
use crate::small::bilinear;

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
