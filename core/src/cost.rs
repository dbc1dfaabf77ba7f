//! The `TaskCost` role: running cost ℓ(x, u) and terminal cost m(x) with their gradients.

use crate::linalg::{check_psd, check_shape, Matrix, MatrixError, Vector};
use crate::plant::check_len;

/// A task cost: J_task = ∫ ℓ(x, u) dt + m(x(T)). ℓ has units of cost per second, m of cost.
pub trait TaskCost: Send + Sync {
    /// ℓ(x, u).
    fn running(&self, x: &Vector, u: &Vector) -> f64;
    /// ∂ℓ/∂x (length nx) into `lx` and ∂ℓ/∂u (length nu) into `lu`.
    fn running_gradient(&self, x: &Vector, u: &Vector, lx: &mut Vector, lu: &mut Vector);
    /// m(x).
    fn terminal(&self, x: &Vector) -> f64;
    /// ∂m/∂x (length nx) into `mx`.
    fn terminal_gradient(&self, x: &Vector, mx: &mut Vector);
}

/// ℓ = ½(x − x̄)ᵀQ(x − x̄) + ½(u − ū)ᵀR(u − ū),  m = ½(x − x̄)ᵀQ_f(x − x̄).
#[derive(Debug, Clone)]
pub struct QuadraticCost {
    q: Matrix,
    r: Matrix,
    qf: Matrix,
    x_ref: Vector,
    u_ref: Vector,
}

impl QuadraticCost {
    /// From Q (nx×nx ⪰ 0), R (nu×nu ⪰ 0), Q_f (nx×nx ⪰ 0) and the target (x̄, ū).
    pub fn new(
        q: Matrix,
        r: Matrix,
        qf: Matrix,
        x_ref: Vector,
        u_ref: Vector,
    ) -> Result<Self, MatrixError> {
        let (nx, nu) = (x_ref.len(), u_ref.len());
        check_shape("Q", &q, nx, nx)?;
        check_shape("R", &r, nu, nu)?;
        check_shape("Qf", &qf, nx, nx)?;
        check_psd("Q", &q)?;
        check_psd("R", &r)?;
        check_psd("Qf", &qf)?;
        Ok(Self {
            q,
            r,
            qf,
            x_ref,
            u_ref,
        })
    }

    /// Checks the state and control lengths against this cost (for entry points).
    pub fn check(&self, x: &Vector, u: &Vector) -> Result<(), crate::plant::DimensionError> {
        check_len("x", x, self.x_ref.len())?;
        check_len("u", u, self.u_ref.len())
    }
}

/// ½ (v − c)ᵀ W (v − c) without allocation.
fn half_quadratic(w: &Matrix, v: &Vector, c: &Vector) -> f64 {
    let n = v.len();
    let mut s = 0.0;
    for j in 0..n {
        let dj = v[j] - c[j];
        if dj == 0.0 {
            continue;
        }
        let mut t = 0.0;
        for i in 0..n {
            t += (v[i] - c[i]) * w[(i, j)];
        }
        s += t * dj;
    }
    0.5 * s
}

/// W (v − c) into `out` (W symmetric, so this is the gradient of ½(v − c)ᵀW(v − c)).
fn quadratic_gradient(w: &Matrix, v: &Vector, c: &Vector, out: &mut Vector) {
    out.gemv(1.0, w, v, 0.0);
    out.gemv(-1.0, w, c, 1.0);
}

impl TaskCost for QuadraticCost {
    fn running(&self, x: &Vector, u: &Vector) -> f64 {
        half_quadratic(&self.q, x, &self.x_ref) + half_quadratic(&self.r, u, &self.u_ref)
    }
    fn running_gradient(&self, x: &Vector, u: &Vector, lx: &mut Vector, lu: &mut Vector) {
        quadratic_gradient(&self.q, x, &self.x_ref, lx);
        quadratic_gradient(&self.r, u, &self.u_ref, lu);
    }
    fn terminal(&self, x: &Vector) -> f64 {
        half_quadratic(&self.qf, x, &self.x_ref)
    }
    fn terminal_gradient(&self, x: &Vector, mx: &mut Vector) {
        quadratic_gradient(&self.qf, x, &self.x_ref, mx);
    }
}
