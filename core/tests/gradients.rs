//! Every gradient of this crate against central differences: quadratic cost, quadratic Lyapunov
//! function, and the LQR policy's ∂μ/∂x (unsaturated and saturated).

use kle3_core::linalg::diag;
use kle3_core::{
    central_difference, Bounds, EquilibriumPolicy, LqrPolicy, Lyapunov, Matrix, QuadraticCost,
    TaskCost, Vector,
};

fn spd(n: usize, seed: f64) -> Matrix {
    let l = Matrix::from_fn(n, n, |i, j| ((i * 7 + j * 3) as f64 + seed).sin());
    &l * l.transpose() + Matrix::identity(n, n) * 0.1
}

fn scalar_gradient(f: impl Fn(&Vector) -> f64, x: &Vector) -> Vector {
    let mut jac = Matrix::zeros(1, x.len());
    central_difference(|v, out| out[0] = f(v), x, &mut jac);
    jac.row(0).transpose()
}

#[test]
fn quadratic_cost_gradients_match_central_differences() {
    let (nx, nu) = (4, 2);
    let cost = QuadraticCost::new(
        spd(nx, 0.3),
        spd(nu, 1.1),
        spd(nx, 2.0),
        Vector::from_vec(vec![0.1, -0.2, 0.3, 0.0]),
        Vector::from_vec(vec![0.5, -0.5]),
    )
    .unwrap();
    let x = Vector::from_vec(vec![1.0, 2.0, -1.0, 0.5]);
    let u = Vector::from_vec(vec![-0.3, 0.7]);
    let (mut lx, mut lu, mut mx) = (Vector::zeros(nx), Vector::zeros(nu), Vector::zeros(nx));
    cost.running_gradient(&x, &u, &mut lx, &mut lu);
    cost.terminal_gradient(&x, &mut mx);
    let lx_fd = scalar_gradient(|v| cost.running(v, &u), &x);
    let lu_fd = scalar_gradient(|v| cost.running(&x, v), &u);
    let mx_fd = scalar_gradient(|v| cost.terminal(v), &x);
    assert!(
        (&lx - &lx_fd).amax() < 1e-8 * lx.amax().max(1.0),
        "{lx} vs {lx_fd}"
    );
    assert!((&lu - &lu_fd).amax() < 1e-8 * lu.amax().max(1.0));
    assert!((&mx - &mx_fd).amax() < 1e-8 * mx.amax().max(1.0));
}

#[test]
fn lqr_policy_jacobian_and_lyapunov_gradient_match_central_differences() {
    let a = Matrix::from_row_slice(3, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.5, -1.0, 0.2]);
    let b = Matrix::from_row_slice(3, 2, &[0.0, 0.0, 1.0, 0.0, 0.0, 1.0]);
    let bounds = Bounds::symmetric(2, 1.0).unwrap();
    let x0 = Vector::from_vec(vec![0.2, 0.0, -0.1]);
    let u0 = Vector::from_vec(vec![0.1, -0.1]);
    let policy =
        LqrPolicy::continuous(&a, &b, &spd(3, 0.0), &diag(&[0.5, 2.0]), &x0, &u0, bounds).unwrap();
    let v = policy.lyapunov().unwrap();
    for x in [
        Vector::from_vec(vec![0.25, 0.05, -0.12]), // unsaturated
        Vector::from_vec(vec![5.0, -3.0, 2.0]),    // saturated
    ] {
        let mut mu_x = Matrix::zeros(2, 3);
        policy.jacobian(&x, &mut mu_x);
        let mut fd = Matrix::zeros(2, 3);
        central_difference(|xx, out| policy.control(xx, out), &x, &mut fd);
        assert!((&mu_x - &fd).amax() < 1e-7, "∂μ/∂x {mu_x} vs {fd}");
        let mut g = Vector::zeros(3);
        v.gradient(&x, &mut g);
        let g_fd = scalar_gradient(|xx| v.value(xx), &x);
        assert!(
            (&g - &g_fd).amax() < 1e-7 * g.amax().max(1.0),
            "∂V/∂x {g} vs {g_fd}"
        );
        // The adjoint's pullback μ_xᵀū without forming μ_x, against the formed Jacobian.
        let ubar = Vector::from_vec(vec![0.7, -1.3]);
        let start = Vector::from_vec(vec![0.1, 0.2, 0.3]);
        let mut out = start.clone();
        policy.add_jacobian_transpose_product(&x, &ubar, &mut Matrix::zeros(2, 3), &mut out);
        let expected = &start + mu_x.transpose() * &ubar;
        assert!(
            (&out - &expected).amax() < 1e-14,
            "μ_xᵀū {out} vs {expected}"
        );
    }
    // One saturated axis and one free (found along a ray from x₀): only the free axis's gain
    // row enters.
    let mut mu_x = Matrix::zeros(2, 3);
    let free_rows = |m: &Matrix| (0..2).filter(|&i| m.row(i).amax() > 0.0).count();
    let x = (1..400)
        .map(|i| &x0 + Vector::from_vec(vec![1.0, 0.3, -0.5]) * (0.01 * i as f64))
        .find(|x| {
            policy.jacobian(x, &mut mu_x);
            free_rows(&mu_x) == 1
        })
        .expect("a state with exactly one saturated axis");
    policy.jacobian(&x, &mut mu_x);
    let ubar = Vector::from_vec(vec![1.0, 1.0]);
    let mut out = Vector::zeros(3);
    policy.add_jacobian_transpose_product(&x, &ubar, &mut Matrix::zeros(2, 3), &mut out);
    assert!((&out - mu_x.transpose() * &ubar).amax() < 1e-14);
}

#[test]
fn quadratic_lyapunov_difference_equals_the_difference_of_values() {
    let x0 = Vector::from_vec(vec![0.3, -0.2, 0.1, 0.0]);
    let v = kle3_core::QuadraticLyapunov::new(spd(4, 0.4), x0.clone());
    for (a, b) in [
        (vec![1.0, 2.0, -1.0, 0.5], vec![0.9, 2.1, -1.0, 0.4]),
        (vec![0.3, -0.2, 0.1, 0.0], vec![5.0, -3.0, 2.0, 1.0]),
        (vec![0.31, -0.2, 0.1, 0.0], vec![0.3, -0.2, 0.1, 0.0]),
    ] {
        let (a, b) = (Vector::from_vec(a), Vector::from_vec(b));
        let (d, exact) = (v.difference(&a, &b), v.value(&a) - v.value(&b));
        assert!(
            (d - exact).abs() < 1e-13 * v.value(&a).max(v.value(&b)).max(1e-300),
            "V(a) − V(b) = {d} vs {exact}"
        );
    }
}
