//! The LQR equilibrium policy μ(x) = sat(u₀ − K (x − x₀)) with V(x) = (x − x₀)ᵀP(x − x₀).

use crate::linalg::{Matrix, Vector};
use crate::linear::Linearized;
use crate::plant::{check_len, Bounds, DimensionError, Plant};
use crate::policy::{AffinePolicy, EquilibriumPolicy, Lyapunov, QuadraticLyapunov};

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
    /// μ(x) = clamp(c − K x) with c = u₀ + K x₀.
    affine: AffinePolicy,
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
        let affine = AffinePolicy::new(&solution.k, &offset, bounds);
        Ok(Self {
            affine,
            kind,
            solution,
            lyapunov,
            u0: u0.clone(),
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
        self.affine.bounds()
    }
    /// Continuous or discrete.
    pub fn kind(&self) -> LqrKind {
        self.kind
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
        self.affine.control(x.as_slice(), u.as_mut_slice());
    }
    fn jacobian(&self, x: &Vector, mu_x: &mut Matrix) {
        self.affine.jacobian(x.as_slice(), mu_x.as_mut_slice());
    }
    fn add_jacobian_transpose_product(
        &self,
        x: &Vector,
        ubar: &Vector,
        _mu_x: &mut Matrix,
        out: &mut Vector,
    ) {
        self.affine.add_jacobian_transpose_product(
            x.as_slice(),
            ubar.as_slice(),
            out.as_mut_slice(),
        );
    }
    fn affine(&self) -> Option<&AffinePolicy> {
        Some(&self.affine)
    }
    fn lyapunov(&self) -> Option<&dyn Lyapunov> {
        Some(&self.lyapunov)
    }
}
