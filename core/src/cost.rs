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
    /// Whether ℓ ≡ 0 (the pure-coverage task): the planner then skips the running cost and its
    /// gradient, which would add exact zeros. Default false.
    fn running_is_zero(&self) -> bool {
        false
    }
}

/// ℓ = ½(x − x̄)ᵀQ(x − x̄) + ½(u − ū)ᵀR(u − ū),  m = ½(x − x̄)ᵀQ_f(x − x̄).
#[derive(Debug, Clone)]
pub struct QuadraticCost {
    q: Weight,
    r: Weight,
    qf: Weight,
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
            q: Weight::new(q),
            r: Weight::new(r),
            qf: Weight::new(qf),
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

/// A weight matrix with fast paths for the (common) zero and diagonal cases: a zero weight (no
/// task cost on u, or the pure-coverage task) costs nothing in the rollout and the adjoint.
#[derive(Debug, Clone)]
struct Weight {
    full: Matrix,
    diag: Option<Vec<f64>>,
    zero: bool,
}

impl Weight {
    fn new(m: Matrix) -> Self {
        let n = m.nrows();
        let is_diag = (0..n).all(|i| (0..n).all(|j| i == j || m[(i, j)] == 0.0));
        let diag = is_diag.then(|| (0..n).map(|i| m[(i, i)]).collect());
        let zero = m.iter().all(|w| *w == 0.0);
        Self {
            full: m,
            diag,
            zero,
        }
    }
    /// ½ (v − c)ᵀ W (v − c).
    fn half_quadratic(&self, v: &Vector, c: &Vector) -> f64 {
        if self.zero {
            return 0.0;
        }
        match &self.diag {
            Some(d) => {
                0.5 * d
                    .iter()
                    .zip(v.as_slice().iter().zip(c.as_slice()))
                    .map(|(w, (a, b))| w * (a - b) * (a - b))
                    .sum::<f64>()
            }
            None => half_quadratic(&self.full, v, c),
        }
    }
    /// W (v − c) into `out`.
    fn gradient(&self, v: &Vector, c: &Vector, out: &mut Vector) {
        if self.zero {
            out.fill(0.0);
            return;
        }
        match &self.diag {
            Some(d) => {
                for (o, (w, (a, b))) in out
                    .as_mut_slice()
                    .iter_mut()
                    .zip(d.iter().zip(v.as_slice().iter().zip(c.as_slice())))
                {
                    *o = w * (a - b);
                }
            }
            None => quadratic_gradient(&self.full, v, c, out),
        }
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
        self.q.half_quadratic(x, &self.x_ref) + self.r.half_quadratic(u, &self.u_ref)
    }
    fn running_gradient(&self, x: &Vector, u: &Vector, lx: &mut Vector, lu: &mut Vector) {
        self.q.gradient(x, &self.x_ref, lx);
        self.r.gradient(u, &self.u_ref, lu);
    }
    fn terminal(&self, x: &Vector) -> f64 {
        self.qf.half_quadratic(x, &self.x_ref)
    }
    fn terminal_gradient(&self, x: &Vector, mx: &mut Vector) {
        self.qf.gradient(x, &self.x_ref, mx);
    }
    fn running_is_zero(&self) -> bool {
        self.q.zero && self.r.zero
    }
}

/// ℓ = ℓ₀(x, u) + gᵀx (a cost plus a linear reward or penalty on the state, e.g. −2·v_fwd to
/// reward forward speed), m = m₀(x). g has length nx, in cost units per state unit.
#[derive(Debug, Clone)]
pub struct WithLinearTerm<C> {
    /// ℓ₀, m₀.
    pub cost: C,
    /// g (length nx).
    pub g: Vector,
}

impl<C: TaskCost> TaskCost for WithLinearTerm<C> {
    fn running(&self, x: &Vector, u: &Vector) -> f64 {
        self.cost.running(x, u) + self.g.dot(x)
    }
    fn running_gradient(&self, x: &Vector, u: &Vector, lx: &mut Vector, lu: &mut Vector) {
        self.cost.running_gradient(x, u, lx, lu);
        *lx += &self.g;
    }
    fn terminal(&self, x: &Vector) -> f64 {
        self.cost.terminal(x)
    }
    fn terminal_gradient(&self, x: &Vector, mx: &mut Vector) {
        self.cost.terminal_gradient(x, mx);
    }
}
