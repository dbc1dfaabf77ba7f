//! Central-difference Jacobians: the default [`Plant::jacobians`] and the reference that every
//! analytical Jacobian is tested against.

use crate::linalg::{Matrix, Vector};
use crate::plant::Plant;

/// Step for component value `v`: h = ε^{1/3}·max(1, |v|), which balances truncation
/// (O(h²)) against round-off (O(ε/h)) for central differences.
pub fn central_step(v: f64) -> f64 {
    f64::EPSILON.cbrt() * v.abs().max(1.0)
}

/// Central-difference Jacobian of `f: ℝⁿ → ℝᵐ` at `x`, written into `jac` (m×n).
/// `f(x, out)` writes f(x) (length m) into `out`. Allocates two vectors of length m and one of n.
pub fn central_difference(mut f: impl FnMut(&Vector, &mut Vector), x: &Vector, jac: &mut Matrix) {
    let m = jac.nrows();
    let mut xp = x.clone();
    let mut fp = Vector::zeros(m);
    let mut fm = Vector::zeros(m);
    for j in 0..x.len() {
        let h = central_step(x[j]);
        xp[j] = x[j] + h;
        f(&xp, &mut fp);
        xp[j] = x[j] - h;
        f(&xp, &mut fm);
        xp[j] = x[j];
        for i in 0..m {
            jac[(i, j)] = (fp[i] - fm[i]) / (2.0 * h);
        }
    }
}

/// Central-difference f_x (nx×nx) and f_u (nx×nu) of a plant at (x, u).
pub fn central_difference_jacobians<P: Plant + ?Sized>(
    plant: &P,
    x: &Vector,
    u: &Vector,
    fx: &mut Matrix,
    fu: &mut Matrix,
) {
    central_difference(|xx, out| plant.dynamics(xx, u, out), x, fx);
    central_difference(|uu, out| plant.dynamics(x, uu, out), u, fu);
}
