//! The LQR equilibrium policy μ(x) = sat(u₀ − K (x − x₀)) with V(x) = (x − x₀)ᵀP(x − x₀).

use crate::linalg::{Matrix, Vector};
use crate::linear::Linearized;
use crate::plant::{check_len, Bounds, DimensionError, Plant};
use crate::policy::{EquilibriumPolicy, Lyapunov, QuadraticLyapunov};
use crate::small;

use super::care::solve_care;
use super::dare::solve_dare;
use super::error::LqrError;
use super::sda::RiccatiSolution;

/// Which Riccati equation the gain came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LqrKind {
    /// ẋ = Ax + Bu, cost ∫ xᵀQx + uᵀRu dt (CARE).
    Continuous,
    /// x⁺ = Ax + Bu, cost Σ xᵀQx + uᵀRu (DARE).
    Discrete,
}

/// Linear-quadratic regulator about (x₀, u₀), saturated to box bounds:
/// μ(x) = clamp(u₀ − K (x − x₀), u_min, u_max); ∂μ/∂x = −K with zero rows where saturated.
/// Its Lyapunov function is V(x) = (x − x₀)ᵀP(x − x₀) (exact for the unsaturated linear model).
#[derive(Debug, Clone)]
pub struct LqrPolicy {
    kind: LqrKind,
    solution: RiccatiSolution,
    lyapunov: QuadraticLyapunov,
    u0: Vector,
    /// u₀ + K x₀, so that μ(x) = c − K x needs no temporary.
    offset: Vector,
    bounds: Bounds,
    /// K row-major (nu × nx): row i contiguous, for the per-axis products of the hot path.
    k_rows: Vec<f64>,
}

impl LqrPolicy {
    /// Continuous-time LQR for ẋ − ẋ₀ = A (x − x₀) + B (u − u₀); A n×n, B n×m, Q n×n ⪰ 0,
    /// R m×m ≻ 0, x₀ length n, u₀ length m, bounds of length m.
    pub fn continuous(
        a: &Matrix,
        b: &Matrix,
        q: &Matrix,
        r: &Matrix,
        x0: &Vector,
        u0: &Vector,
        bounds: Bounds,
    ) -> Result<Self, LqrError> {
        let sol = solve_care(a, b, q, r)?;
        Self::from_solution(LqrKind::Continuous, sol, x0, u0, bounds)
    }

    /// Discrete-time LQR for x⁺ − x₀ = A (x − x₀) + B (u − u₀); sizes as [`Self::continuous`].
    pub fn discrete(
        a: &Matrix,
        b: &Matrix,
        q: &Matrix,
        r: &Matrix,
        x0: &Vector,
        u0: &Vector,
        bounds: Bounds,
    ) -> Result<Self, LqrError> {
        let sol = solve_dare(a, b, q, r)?;
        Self::from_solution(LqrKind::Discrete, sol, x0, u0, bounds)
    }

    /// Continuous LQR for a plant linearised about (x₀, u₀) ([`Linearized`]), saturated to the
    /// plant's control bounds. (x₀, u₀) should be an equilibrium: f(x₀, u₀) = 0.
    pub fn about<P: Plant + ?Sized>(
        plant: &P,
        x0: &Vector,
        u0: &Vector,
        q: &Matrix,
        r: &Matrix,
    ) -> Result<Self, LqrError> {
        let lin = Linearized::new(plant, x0, u0).map_err(|e| LqrError::SolverFailed {
            reason: format!("linearisation failed: {e}"),
        })?;
        Self::continuous(
            lin.a(),
            lin.b(),
            q,
            r,
            x0,
            u0,
            plant.control_bounds().clone(),
        )
    }

    fn from_solution(
        kind: LqrKind,
        solution: RiccatiSolution,
        x0: &Vector,
        u0: &Vector,
        bounds: Bounds,
    ) -> Result<Self, LqrError> {
        let (m, n) = solution.k.shape();
        check_len("x0", x0, n)?;
        check_len("u0", u0, m)?;
        if bounds.len() != m {
            return Err(DimensionError {
                what: "control bounds".into(),
                expected: m,
                got: bounds.len(),
            }
            .into());
        }
        let offset = u0 + &solution.k * x0;
        let lyapunov = QuadraticLyapunov::new(solution.p.clone(), x0.clone());
        let k_rows = solution.k.transpose().as_slice().to_vec();
        Ok(Self {
            k_rows,
            kind,
            solution,
            lyapunov,
            u0: u0.clone(),
            offset,
            bounds,
        })
    }

    /// The gain K (m×n).
    pub fn gain(&self) -> &Matrix {
        &self.solution.k
    }
    /// The Riccati solution P (n×n).
    pub fn p(&self) -> &Matrix {
        &self.solution.p
    }
    /// The full Riccati solution (P, K, iterations, residual, closed-loop margin).
    pub fn solution(&self) -> &RiccatiSolution {
        &self.solution
    }
    /// The equilibrium state x₀.
    pub fn x0(&self) -> &Vector {
        self.lyapunov.x0()
    }
    /// The equilibrium control u₀.
    pub fn u0(&self) -> &Vector {
        &self.u0
    }
    /// The saturation bounds.
    pub fn bounds(&self) -> &Bounds {
        &self.bounds
    }
    /// Continuous or discrete.
    pub fn kind(&self) -> LqrKind {
        self.kind
    }
}

impl LqrPolicy {
    /// Whether axis i (gain row `row`) of μ saturates at x.
    #[inline]
    fn saturated(&self, i: usize, row: &[f64], xs: &[f64]) -> bool {
        let mut kx = [0.0];
        small::gemv_tr(row, xs, &mut kx);
        let ui = self.offset[i] - kx[0];
        ui < self.bounds.lower[i] || ui > self.bounds.upper[i]
    }
}

impl EquilibriumPolicy for LqrPolicy {
    fn nx(&self) -> usize {
        self.solution.k.ncols()
    }
    fn nu(&self) -> usize {
        self.solution.k.nrows()
    }
    fn control(&self, x: &Vector, u: &mut Vector) {
        // u = clamp(offset − K x): the rows of K are the columns of Kᵀ, stored contiguously.
        small::gemv_tr(&self.k_rows, x.as_slice(), u.as_mut_slice());
        for (ui, c) in u.as_mut_slice().iter_mut().zip(self.offset.as_slice()) {
            *ui = c - *ui;
        }
        self.bounds.clamp(u);
    }
    fn jacobian(&self, x: &Vector, mu_x: &mut Matrix) {
        // μ_x is column-major nu×nx: entry (i, j) at j·nu + i.
        let (xs, m) = (x.as_slice(), self.k_rows.len() / x.len().max(1));
        let out = mu_x.as_mut_slice();
        for (i, row) in self.k_rows.chunks_exact(xs.len()).enumerate() {
            // Saturated axes do not respond to x.
            let free = !self.saturated(i, row, xs);
            for (o, kij) in out[i..].iter_mut().step_by(m).zip(row) {
                *o = if free { -kij } else { 0.0 };
            }
        }
    }
    fn add_jacobian_transpose_product(
        &self,
        x: &Vector,
        ubar: &Vector,
        _mu_x: &mut Matrix,
        out: &mut Vector,
    ) {
        // μ_xᵀū = −Σ over unsaturated axes i of ūᵢ Kᵢ (Kᵢ the i-th row).
        let xs = x.as_slice();
        for (i, (row, ub)) in self
            .k_rows
            .chunks_exact(xs.len())
            .zip(ubar.as_slice())
            .enumerate()
        {
            if *ub != 0.0 && !self.saturated(i, row, xs) {
                small::axpy(-ub, row, out.as_mut_slice());
            }
        }
    }
    fn lyapunov(&self) -> Option<&dyn Lyapunov> {
        Some(&self.lyapunov)
    }
}
