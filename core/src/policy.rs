//! The `EquilibriumPolicy` role: a stabilising feedback μ(x) with an optional Lyapunov function.

use crate::linalg::{Matrix, Vector};

/// A Lyapunov function V(x) ≥ 0 for the closed loop ẋ = f(x, μ(x)) (dimensionless energy-like
/// value; V = 0 at the equilibrium).
pub trait Lyapunov: Send + Sync {
    /// V(x).
    fn value(&self, x: &Vector) -> f64;
    /// ∂V/∂x (length nx), written into `grad`.
    fn gradient(&self, x: &Vector, grad: &mut Vector);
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
        // (x − x₀)ᵀP(x − x₀) without a temporary: Σᵢⱼ dᵢ Pᵢⱼ dⱼ.
        let n = self.x0.len();
        let (xs, x0) = (x.as_slice(), self.x0.as_slice());
        let mut v = 0.0;
        for (j, col) in self.p.as_slice().chunks_exact(n).enumerate() {
            let dj = xs[j] - x0[j];
            if dj == 0.0 {
                continue;
            }
            let s: f64 = col
                .iter()
                .zip(xs.iter().zip(x0))
                .map(|(p, (a, b))| (a - b) * p)
                .sum();
            v += s * dj;
        }
        v
    }
    fn gradient(&self, x: &Vector, grad: &mut Vector) {
        // ∂V/∂x = 2 P (x − x₀)
        grad.gemv(2.0, &self.p, x, 0.0);
        grad.gemv(-2.0, &self.p, &self.x0, 1.0);
    }
}
